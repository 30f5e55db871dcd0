//! `invigorate obs-model generate`: writes observation-model samples collected from the simulated
//! perception (the default config/observation-model.json is made this way until the networks are measured).

use std::path::PathBuf;

use anyhow::Context;

#[derive(clap::Subcommand)]
pub enum ObsModelCmd {
    /// Collect (score, truth) samples from simulated scenes and write them as JSON.
    Generate {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Scenes to observe.
        #[arg(long, default_value_t = 3000)]
        scenes: usize,
        /// At most this many samples per truth class.
        #[arg(long, default_value_t = 300)]
        samples: usize,
        #[arg(long, default_value = "config/observation-model.json")]
        out: PathBuf,
        #[arg(long)]
        sim_config: Option<PathBuf>,
    },
}

pub fn run(cmd: ObsModelCmd) -> anyhow::Result<()> {
    match cmd {
        ObsModelCmd::Generate {
            seed,
            scenes,
            samples,
            out,
            sim_config,
        } => {
            // Only the simulated perception runs here; the planner config and model are not used.
            let world = invigorate::defaults::simulated_world(sim_config.as_deref(), None, None)?;
            let s = invigorate_sim::obs_data::collect(&world, seed, scenes, samples);
            invigorate_planner::ObservationModel::fit(&s)?;
            let text = serde_json::to_string(&s)?;
            std::fs::write(&out, text + "\n")
                .with_context(|| format!("writing {}", out.display()))?;
            eprintln!(
                "wrote {}: {} positive and {} negative grounding samples, {}/{}/{} relation samples",
                out.display(),
                s.grounding.positive.len(),
                s.grounding.negative.len(),
                s.relation.parent.len(),
                s.relation.child.len(),
                s.relation.none.len()
            );
            Ok(())
        }
    }
}
