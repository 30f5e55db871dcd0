//! The invigorate appliance binary.

use clap::{Parser, Subcommand};

use invigorate::{
    bench_cmd, demo_cmd, detect_cmd, ground_cmd, latency_cmd, motion_cmd, obs_model_cmd, plan_cmd,
    run_cmd, serve_cmd, weights_cmd,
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
    Demo(demo_cmd::DemoArgs),
    /// The same task graph against a robot's Zenoh endpoints and its real head camera (or, with
    /// --photo, a photo streamed as the camera by an in-process stand-in robot).
    Run(run_cmd::RunArgs),
    /// Run one task of the graph in its own process (the graph file gives it a host): perception on
    /// a GPU box, planning and control on the robot.
    Serve(serve_cmd::ServeArgs),
    /// Show the appliance's monitoring stream (belief, decisions, questions, health) live.
    Monitor(demo_cmd::MonitorArgs),
    /// Latency of the task graph: camera frame in -> action out, per task, and peak memory.
    Latency(latency_cmd::LatencyArgs),
    /// Re-run the planning task on a recorded episode and check every decision is identical.
    Replay(demo_cmd::ReplayArgs),
    /// One planning step: belief update from a percept and/or answer, then the next action (JSON in, JSON out).
    Plan(plan_cmd::PlanArgs),
    /// The paper's results table on simulated cases: every policy, the same cases.
    Bench(bench_cmd::BenchArgs),
    /// Motion planning on the built-in Fetch model.
    #[command(subcommand)]
    Motion(motion_cmd::MotionCmd),
    /// Weight files: check them against weights/manifest.toml, convert registry packages.
    #[command(subcommand)]
    Weights(weights_cmd::WeightsCmd),
    /// The NanoDet detector on photos: draw, evaluate on the real scenes, time.
    #[command(subcommand)]
    Detect(detect_cmd::DetectCmd),
    /// The lexical grounder (the G-Net stand-in) on the real scenes' referring expressions.
    #[command(subcommand)]
    Ground(ground_cmd::GroundCmd),
    /// Observation-model sample files.
    #[command(subcommand)]
    ObsModel(obs_model_cmd::ObsModelCmd),
}

fn main() {
    let cli = Cli::parse();
    let runtime = || {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("a tokio runtime")
    };
    let result = match cli.cmd {
        Cmd::Demo(a) => runtime().block_on(demo_cmd::run_demo(a)),
        Cmd::Ground(c) => ground_cmd::run(c),
        Cmd::Run(a) => runtime().block_on(run_cmd::run(a)),
        Cmd::Serve(a) => runtime().block_on(serve_cmd::run(a)),
        Cmd::Monitor(a) => runtime().block_on(demo_cmd::run_monitor(a)),
        Cmd::Replay(a) => demo_cmd::run_replay(a),
        Cmd::Latency(a) => runtime().block_on(latency_cmd::run(a)),
        Cmd::Weights(c) => weights_cmd::run(c),
        Cmd::Detect(c) => detect_cmd::run(c),
        Cmd::Plan(a) => plan_cmd::run(a),
        Cmd::Bench(a) => bench_cmd::run(a),
        Cmd::Motion(c) => motion_cmd::run(c),
        Cmd::ObsModel(c) => obs_model_cmd::run(c),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
