//! `invigorate run`: the task graph against a robot's Zenoh endpoints, on its real head camera.
//!
//! Perception is NanoDet with the object pool, G-Net, Q-Net and R-Net as the weights manifest boots
//! them (`appliance::real_perception::NETWORKS*`). With `--photo` the robot is a
//! stand-in too (`standin::photo_robot`): one photo streamed as the head camera over loopback, every
//! motion accepted, questions answered on the terminal: the whole real-camera path without a robot.
//! On a robot the terminal answers too, beside any speech-to-text node.

use std::path::PathBuf;

use anyhow::Context;
use invigorate_planner::Policy;

use invigorate::appliance::camera_run::CameraRun;
use invigorate::appliance::{ApplianceConfig, EpisodeEnd};
use invigorate::runtime::signal::shutdown_on_signal;
use invigorate::standin::photo_robot::PhotoRobot;

#[derive(clap::Args)]
pub struct RunArgs {
    /// Appliance config naming the robot's Zenoh endpoints (the schema of config/appliance.toml:
    /// `[zenoh] mode = "client"`, `connect = ["tcp/ROBOT:7447"]` for a zenoh-bridge-ros1 on the robot).
    #[arg(long)]
    config: PathBuf,
    /// What the person asks for, e.g. "the black remote under the book".
    #[arg(long)]
    say: String,
    #[arg(long, default_value = "full")]
    policy: String,
    /// The episode log (MCAP).
    #[arg(long, default_value = "out/run/episode.mcap")]
    log: PathBuf,
    /// Seeds the planner's sampled blocking graphs.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// No robot: stream this photo as the head camera from an in-process stand-in on loopback, and
    /// answer the robot's questions on the terminal.
    #[arg(long)]
    photo: Option<PathBuf>,
    /// With --photo: the loopback port of the two sessions.
    #[arg(long, default_value_t = 7448)]
    port: u16,
    /// With --photo and a config with [zenoh.auth]: the stand-in robot's login (its user needs the
    /// bridge and speech roles).
    #[command(flatten)]
    login: super::LoginArgs,
}

pub async fn run(a: RunArgs) -> anyhow::Result<()> {
    let policy: Policy = a.policy.parse()?;
    // Boot: every weight file present and intact, each network loaded and run once.
    let nets = invigorate::boot::boot_and_report()?;
    let detector = nets
        .detector
        .clone()
        .context("weights/manifest.toml lists no detector: the camera backend needs one")?;
    let mut config = ApplianceConfig::load(Some(&a.config))?;
    let photo = match &a.photo {
        Some(p) => {
            config.zenoh.listen = vec![format!("tcp/127.0.0.1:{}", a.port)];
            config.zenoh.connect = vec![];
            println!(
                "no robot: {} streams as the head camera over loopback; answer questions on the terminal",
                p.display()
            );
            Some(invigorate_vision::nanodet::preprocess::read_image(p)?)
        }
        None => None,
    };
    let session = config.zenoh.open().await?;
    let mut stand_in = None;
    if let Some(rgb) = photo {
        let ns = config.zenoh.bridge_namespace.clone();
        let mut stand_in_robot = PhotoRobot::new(rgb, None);
        stand_in_robot.login = a.login.auth();
        let (s, stop, task) = stand_in_robot.spawn(a.port, ns).await?;
        invigorate::standin::answers_from_terminal(s.clone(), &config.zenoh.bridge_namespace);
        stand_in = Some((s, stop, task));
    } else {
        // Beside a speech-to-text node (or without one), the terminal speaks for the person.
        invigorate::standin::answers_from_terminal(session.clone(), &config.zenoh.bridge_namespace);
        println!("answer the robot's questions here (a line each), or by speech");
    }
    let live = match &config.live {
        Some(l) => Some(l.start().await?),
        None => None,
    };
    let mut episode = CameraRun::new(config, detector, &a.say, a.log.clone());
    episode.live = live;
    episode.grounding = nets.grounding.clone();
    episode.policy = policy;
    episode.seed = a.seed;
    episode.print = true;
    episode.shutdown = shutdown_on_signal();
    episode.monitor_linger = std::time::Duration::from_millis(1500);
    episode.networks = nets.ready.clone();
    // What the demo draws, on the camera image: a picture per decision beside the log.
    episode.png_dir = a.log.parent().map(|p| p.to_path_buf());
    let report = episode.run(session.clone()).await;
    if let Some((s, stop, task)) = stand_in {
        let _ = stop.send(true);
        let _ = task.await;
        let _ = s.close().await;
    }
    let _ = session.close().await;
    let report = report?;
    let verdict = match &report.end {
        EpisodeEnd::HandedOver(id) => format!("handed over object {id}"),
        end => format!("ended: {end:?}"),
    };
    super::report_end(&verdict, &report)
}
