//! `invigorate demo`: the main job, one episode on the built-in simulated table.

use std::path::PathBuf;

use invigorate::appliance::{ApplianceConfig, EpisodeEnd};
use invigorate::runtime::signal::shutdown_on_signal;
use invigorate::standin::sim_episode::{demo_episode, DemoSpec};
use invigorate_planner::Policy;

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Seeds the scene, the person and the perception noise.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// What the person says, e.g. "the cup under the box" (must fit an object of the scene; by default
    /// the simulated person chooses a target and describes it).
    #[arg(long)]
    say: Option<String>,
    #[arg(long, default_value = "full")]
    policy: String,
    /// Test B: the person picks the hardest target.
    #[arg(long)]
    hard: bool,
    /// The episode log (MCAP).
    #[arg(long, default_value = "out/demo/episode.mcap")]
    log: PathBuf,
    /// Appliance config (task graph, Zenoh); default: the built-in config/appliance.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Zenoh port on 127.0.0.1 for this demo's two sessions.
    #[arg(long, default_value_t = 7447)]
    port: u16,
    /// Answer the robot's questions yourself on the terminal.
    #[arg(long)]
    interactive: bool,
    /// Serve the episode live over the Foxglove WebSocket protocol on 127.0.0.1:PORT (open
    /// ws://127.0.0.1:PORT in Foxglove or Lichtblick); the demo then waits --foxglove-wait seconds
    /// before it starts, for a viewer to connect.
    #[arg(long)]
    foxglove: Option<u16>,
    #[arg(long, default_value_t = 0.0)]
    foxglove_wait: f64,
    /// The simulated robot's motions take their trajectory's duration times this (1: real time;
    /// default 0: at once).
    #[arg(long, default_value_t = 0.0)]
    pace: f64,
    /// The simulated robot's login, for a --config with [zenoh.auth] and [zenoh.access] (its user
    /// needs the bridge and speech roles).
    #[command(flatten)]
    login: super::LoginArgs,
}

pub async fn run_demo(a: DemoArgs) -> anyhow::Result<()> {
    let policy: Policy = a.policy.parse()?;
    // Boot: every weight file present and intact, each network loaded and run once.
    let nets = invigorate::boot::boot_and_report()?;
    if nets.detector.is_some() {
        println!("boot: the simulated table has no photographs, so the detector waits; the simulator's perception stands in");
    }
    let config = ApplianceConfig::load(a.config.as_deref())?;
    let mut spec = DemoSpec::new(a.seed, a.port, a.log.clone())?;
    spec.say = a.say.clone();
    spec.policy = policy;
    spec.hard = a.hard;
    spec.config = config;
    spec.print = true;
    spec.png_dir = a.log.parent().map(|p| p.to_path_buf());
    spec.interactive = a.interactive;
    spec.networks = nets.ready.clone();
    spec.robot_auth = a.login.auth();
    anyhow::ensure!(
        a.pace.is_finite() && a.pace >= 0.0,
        "--pace: {} is not a factor >= 0",
        a.pace
    );
    spec.pace = a.pace;
    spec.shutdown = Some(shutdown_on_signal());
    // A monitor started before the demo is still connecting when a simulated episode ends.
    spec.monitor_linger = std::time::Duration::from_millis(1500);
    if let Some(port) = a.foxglove {
        let live = invigorate::appliance::LiveConfig {
            host: "127.0.0.1".into(),
            port,
        }
        .start()
        .await?;
        tokio::time::sleep(std::time::Duration::from_secs_f64(a.foxglove_wait.max(0.0))).await;
        spec.live = Some(live);
    }
    let (report, outcome, target) = demo_episode(spec).await?;
    let verdict = match (&report.end, outcome.handed_over) {
        (EpisodeEnd::HandedOver(_), Some(id)) if id == target => {
            format!("success: handed over object {id}, the person's target")
        }
        (EpisodeEnd::HandedOver(_), got) => {
            format!("failure: handed over {got:?}, the person meant object {target}")
        }
        (end, _) => format!("failure: {end:?} (the person meant object {target})"),
    };
    super::report_end(&verdict, &report)
}
