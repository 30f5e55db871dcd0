//! `invigorate replay`: a recorded episode's plan and act tasks re-run on their recorded inputs.

use std::path::PathBuf;

use invigorate::appliance::replay::replay;

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// An episode log written by `invigorate demo` or `invigorate run`.
    log: PathBuf,
    /// Compare with this log's outputs instead of the log's own (two runs of one episode).
    #[arg(long)]
    against: Option<PathBuf>,
}

pub fn run_replay(a: ReplayArgs) -> anyhow::Result<()> {
    let r = replay(&a.log, a.against.as_deref())?;
    let counts: Vec<String> = r
        .replayed
        .iter()
        .map(|(t, n)| format!("{t} {n} steps"))
        .collect();
    if r.divergences.is_empty() {
        println!(
            "{}: replayed {}; every output identical{}",
            a.log.display(),
            counts.join(", "),
            a.against
                .as_ref()
                .map(|o| format!(" to {}'s", o.display()))
                .unwrap_or_default()
        );
        Ok(())
    } else {
        for d in &r.divergences {
            println!("{d}");
        }
        anyhow::bail!(
            "{} steps differ (replayed {})",
            r.divergences.len(),
            counts.join(", ")
        )
    }
}
