//! `invigorate sim-robot --seed N --connect ENDPOINT`: the demo's simulated Fetch, table and person
//! as a process of its own, answering on the robot's keys (as a real robot behind zenoh-bridge-ros1
//! does) for an appliance elsewhere. Motions take their trajectory's duration times `--pace`. On
//! SIGINT or SIGTERM it prints what happened on its side as one JSON line and exits.

use std::path::PathBuf;

use invigorate::appliance::{ApplianceConfig, Clock};
use invigorate::standin::sim_episode::demo_case;
use invigorate::standin::sim_robot::SimRobot;
use invigorate_transport::ZenohSettings;

#[derive(clap::Args)]
pub struct SimRobotArgs {
    /// The demo's seed: the same table and person as `invigorate demo --seed N`.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// What the person says (must fit an object of the scene), as in `demo --say`.
    #[arg(long)]
    say: Option<String>,
    /// Test B: the person picks the hardest target.
    #[arg(long)]
    hard: bool,
    /// The appliance's (or the robot router's) Zenoh endpoint, e.g. tcp/10.0.0.5:7447.
    #[arg(long)]
    connect: String,
    /// Each arm and head result comes this many times its trajectory's duration after the goal
    /// (1: in real time; 0: at once).
    #[arg(long, default_value_t = 1.0)]
    pace: f64,
    /// Appliance config whose `[zenoh] bridge_namespace` to serve; default: the built-in one.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The login an appliance with access control grants the bridge's and speech's roles.
    #[command(flatten)]
    login: super::LoginArgs,
}

pub async fn run(a: SimRobotArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.pace.is_finite() && a.pace >= 0.0,
        "--pace: {} is not a factor >= 0",
        a.pace
    );
    let config = ApplianceConfig::load(a.config.as_deref())?;
    let world = invigorate::defaults::simulated_world(None, None, None)?;
    let case = demo_case(&world, a.seed, a.say.as_deref(), a.hard)?;
    let mut robot = SimRobot::new(&case, Default::default(), Clock::wall());
    robot.pace = a.pace;
    let outcome = robot.outcome.clone();
    let session = ZenohSettings::peer_connecting_as(&a.connect, a.login.auth())
        .open()
        .await?;
    eprintln!(
        "sim-robot: seed {}, target {} (\"{}\"), connecting to {}",
        a.seed,
        case.human.target,
        case.human.utterance.text(),
        a.connect
    );
    let stop = invigorate::runtime::signal::shutdown_on_signal();
    let r = robot
        .run(session.clone(), config.zenoh.bridge_namespace.clone(), stop)
        .await;
    let _ = session.close().await;
    let out = outcome.lock().expect("lock").clone();
    println!(
        "{}",
        serde_json::json!({ "target": case.human.target, "outcome": out })
    );
    r
}
