//! The command line: one file per command, each a thin layer over the library.

pub mod bench;
pub mod bench_photos;
pub mod demo;
pub mod detect;
pub mod grasp;
pub mod ground;
pub mod latency;
pub mod monitor;
pub mod motion;
pub mod obs_model;
pub mod plan;
pub mod relate;
pub mod relate_sim;
pub mod replay;
pub mod run;
pub mod serve;
pub mod service;
pub mod sim_robot;
pub mod soak;
pub mod train;
pub mod weights;

/// The process's peak resident memory (VmHWM), in MB, where /proc tells it.
/// A login for an appliance that requires authentication (`[zenoh.auth] users_file`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct LoginArgs {
    /// The Zenoh user to log in as (a line of the appliance's users file, e.g. "monitor").
    #[arg(long, requires = "password_file")]
    pub user: Option<String>,
    /// A file holding that user's password on its first line.
    #[arg(long, requires = "user")]
    pub password_file: Option<std::path::PathBuf>,
}

impl LoginArgs {
    pub fn auth(&self) -> invigorate_transport::ZenohAuth {
        invigorate_transport::ZenohAuth {
            user: self.user.clone().unwrap_or_default(),
            password_file: self.password_file.clone(),
            users_file: None,
        }
    }
}

pub fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Prints how an episode ended; a safe stop (a shutdown signal, a fault) is the process's failure
/// too, with its reason, so a service manager or a script sees it in the exit status.
pub fn report_end(
    verdict: &str,
    report: &invigorate::appliance::EpisodeReport,
) -> anyhow::Result<()> {
    println!(
        "{verdict}; {} questions; log {}",
        report.questions,
        report.log.display()
    );
    if let invigorate::appliance::EpisodeEnd::SafeStop(why) = &report.end {
        anyhow::bail!("safe stop: {why}");
    }
    Ok(())
}
