//! The invigorate appliance binary.

use clap::{Parser, Subcommand};

mod cli;

use cli::{
    bench, demo, detect, grasp, ground, latency, monitor, motion, obs_model, plan, relate, replay,
    run, serve, service, sim_robot, soak, train, weights,
};

#[derive(Parser)]
#[command(
    name = "invigorate",
    version,
    about = "Interactive visual grounding and grasping in clutter, for a Fetch robot"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// The main job: one episode on the built-in simulated table, robot and person (Zenoh on loopback).
    Demo(demo::DemoArgs),
    /// The same task graph against a robot's Zenoh endpoints and its real head camera (or, with
    /// --photo, a photo streamed as the camera by an in-process stand-in robot).
    Run(run::RunArgs),
    /// The appliance as the robot's systemd service: bounded boot waits reported to systemd, READY
    /// once the robot is there, an episode per request on invigorate/request, the watchdog.
    Service(service::ServiceArgs),
    /// Run one task of the graph in its own process (the graph file gives it a host): perception on
    /// a GPU box, planning and control on the robot.
    Serve(serve::ServeArgs),
    /// The demo's simulated Fetch, table and person as a process of its own, for an appliance
    /// elsewhere (motions in real time by default).
    SimRobot(sim_robot::SimRobotArgs),
    /// Show the appliance's monitoring stream (belief, decisions, questions, health) live.
    Monitor(monitor::MonitorArgs),
    /// Latency of the task graph: camera frame in -> action out, per task, and peak memory.
    Latency(latency::LatencyArgs),
    /// A long run on the real photos (camera at 30 Hz, real networks): memory over time and its
    /// slope, latency first half against second.
    Soak(soak::SoakArgs),
    /// Re-run the planning task on a recorded episode and check every decision is identical.
    Replay(replay::ReplayArgs),
    /// One planning step: belief update from a percept and/or answer, then the next action (JSON in, JSON out).
    Plan(plan::PlanArgs),
    /// The paper's results table on simulated cases: every policy, the same cases.
    Bench(bench::BenchArgs),
    /// Motion planning on the built-in Fetch model.
    #[command(subcommand)]
    Motion(motion::MotionCmd),
    /// Weight files: check them against weights/manifest.toml, convert registry packages.
    #[command(subcommand)]
    Weights(weights::WeightsCmd),
    /// The NanoDet detector on photos: draw, evaluate on the real scenes, time.
    #[command(subcommand)]
    Detect(detect::DetectCmd),
    /// G-Net (and the lexical grounder it replaced) on the real scenes' referring expressions.
    #[command(subcommand)]
    Ground(ground::GroundCmd),
    /// Grasps fitted to point clouds, judged on the simulator's tables.
    #[command(subcommand)]
    Grasp(grasp::GraspCmd),
    /// R-Net on the real scenes' relations (obr.json).
    #[command(subcommand)]
    Relate(relate::RelateCmd),
    /// Train the networks that no package ships (G-Net, its objectness, the pair model) on the real scenes.
    #[command(subcommand)]
    Train(train::TrainCmd),
    /// Observation-model sample files.
    #[command(subcommand)]
    ObsModel(obs_model::ObsModelCmd),
}

fn main() {
    invigorate::runtime::malloc::limit_arenas();
    let cli = Cli::parse();
    let runtime = || {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("a tokio runtime")
    };
    let result = match cli.cmd {
        Cmd::Demo(a) => runtime().block_on(demo::run_demo(a)),
        Cmd::Ground(c) => ground::run(c),
        Cmd::Run(a) => runtime().block_on(run::run(a)),
        Cmd::Serve(a) => runtime().block_on(serve::run(a)),
        Cmd::Service(a) => runtime().block_on(service::run(a)),
        Cmd::SimRobot(a) => runtime().block_on(sim_robot::run(a)),
        Cmd::Monitor(a) => runtime().block_on(monitor::run_monitor(a)),
        Cmd::Replay(a) => replay::run_replay(a),
        Cmd::Latency(a) => runtime().block_on(latency::run(a)),
        Cmd::Soak(a) => runtime().block_on(soak::run(a)),
        Cmd::Weights(c) => weights::run(c),
        Cmd::Detect(c) => detect::run(c),
        Cmd::Plan(a) => plan::run(a),
        Cmd::Bench(a) => bench::run(a),
        Cmd::Motion(c) => motion::run(c),
        Cmd::ObsModel(c) => obs_model::run(c),
        Cmd::Train(c) => train::run(c),
        Cmd::Relate(c) => relate::run(c),
        Cmd::Grasp(c) => grasp::run(c),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
