//! `invigorate service --config /etc/invigorate/robot.toml`: the appliance as the robot's systemd
//! service (`invigorate::service`). Under systemd (`Type=notify`) it reports its boot waits and
//! readiness and pets the watchdog; from a shell it runs the same, saying it all on stdout.

use std::path::PathBuf;
use std::sync::Arc;

use invigorate::appliance::ApplianceConfig;
use invigorate::runtime::notify::Notifier;
use invigorate::runtime::signal::shutdown_on_signal;
use invigorate::service::{run as run_service, ServiceSetup};

#[derive(clap::Args)]
pub struct ServiceArgs {
    /// The robot's config: config/appliance.toml's schema plus `[service]` (config/robot.toml).
    #[arg(long, default_value = "/etc/invigorate/robot.toml")]
    config: PathBuf,
}

pub async fn run(a: ServiceArgs) -> anyhow::Result<()> {
    let config = ApplianceConfig::load(Some(&a.config))?;
    let notifier = Arc::new(Notifier::from_env()?);
    if notifier.is_active() {
        println!(
            "service: reporting to the service manager (watchdog {})",
            notifier
                .watchdog_timeout()
                .map_or("off".to_string(), |t| format!("{} ms", t.as_millis()))
        );
    }
    run_service(ServiceSetup {
        config,
        notifier,
        shutdown: shutdown_on_signal(),
        stall_after_ready: None,
        injected: Default::default(),
    })
    .await
    .map(|_| ())
}
