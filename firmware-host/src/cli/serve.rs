//! `invigorate serve --config FILE --task ID`: one task of the graph in its own process, same
//! binary. The graph file gives that task a `host`; the appliance on the robot then reaches it over
//! Zenoh (`appliance::remote`). The use: perception on a GPU box, planning and control on the robot.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use invigorate_transport::ZenohSettings;

use invigorate::appliance::ApplianceConfig;
use invigorate::appliance::{remote, Backend};
use invigorate::runtime::{RestartPolicy, TaskKind};

#[derive(clap::Args)]
pub struct ServeArgs {
    /// The graph file (the schema of config/appliance.toml); the task must have a `host`.
    #[arg(long)]
    config: PathBuf,
    /// The id of the task to serve.
    #[arg(long)]
    task: String,
    /// Connect to this Zenoh endpoint (the robot's router or the appliance) instead of the config's
    /// `[zenoh]` endpoints.
    #[arg(long)]
    connect: Option<String>,
    /// Perceive the built-in simulated table (the demo's) instead of a real head camera.
    #[arg(long)]
    simulated: bool,
    /// With --connect: the login an appliance with access control grants `graph_hosts`.
    #[command(flatten)]
    login: super::LoginArgs,
}

pub async fn run(a: ServeArgs) -> anyhow::Result<()> {
    let config = ApplianceConfig::load(Some(&a.config))?;
    let graph = config.graph()?;
    let node = graph
        .nodes
        .iter()
        .find(|n| n.id == a.task)
        .with_context(|| format!("--task: the graph has no task '{}'", a.task))?;
    anyhow::ensure!(
        node.kind == TaskKind::Perceive,
        "--task {}: only a perceive task can be served from another process today (it is {})",
        a.task,
        node.kind.name()
    );
    anyhow::ensure!(
        node.host.is_some(),
        "--task {}: the graph gives it no host, so the appliance runs it itself",
        a.task
    );
    let backend = if a.simulated {
        Backend::Simulated {
            world: Arc::new(invigorate::defaults::simulated_world(None, None, None)?),
        }
    } else {
        let nets = invigorate::boot::boot_and_report()?;
        Backend::Camera {
            detector: nets
                .detector
                .context("weights/manifest.toml lists no detector: the camera backend needs one")?,
            grounding: nets.grounding,
        }
    };
    let settings = match &a.connect {
        // A client: whatever it connects to (the robot's router) routes for it.
        Some(e) => ZenohSettings {
            mode: "client".into(),
            bridge_namespace: config.zenoh.bridge_namespace.clone(),
            ..ZenohSettings::peer_connecting_as(e, a.login.auth())
        },
        None => config.zenoh.clone(),
    };
    let session = settings.open().await?;
    println!(
        "serving task '{}' ({}) on host '{}'",
        a.task,
        node.kind.name(),
        node.host.as_deref().unwrap_or_default()
    );
    let policy = RestartPolicy {
        max_restarts: config.max_restarts,
        backoff: Duration::from_millis(100),
    };
    let stop = invigorate::runtime::signal::shutdown_on_signal();
    let served = remote::Served {
        task: a.task.clone(),
        backend,
        policy,
        motion: Arc::new(invigorate_motion::default_planner()),
        namespace: config.zenoh.bridge_namespace.clone(),
    };
    let r = remote::serve_perceive(session.clone(), served, stop).await;
    let _ = session.close().await;
    r
}
