//! `invigorate ground`: the lexical grounder (the G-Net stand-in) on the real scenes' referring
//! expressions (`invigorate::ground_eval`), and the camera backend's observation model from it.

use std::path::PathBuf;

use anyhow::Context;
use invigorate::ground_eval::evaluate;
use invigorate_vision::nanodet::Detector;

#[derive(clap::Subcommand)]
pub enum GroundCmd {
    /// Top-1 accuracy of the lexical grounder on shared/data/real-scenes' grounding.json files.
    Eval(EvalArgs),
    /// Observation-model samples for the camera backend: the lexical grounder's (score, truth) pairs on
    /// the real scenes, with the built-in relation samples.
    FitModel {
        #[command(flatten)]
        eval: EvalArgs,
        #[arg(long, default_value = "config/observation-model-camera.json")]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
pub struct EvalArgs {
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    weights: PathBuf,
    #[arg(long, default_value = "../shared/data/real-scenes")]
    data: PathBuf,
}

pub fn run(cmd: GroundCmd) -> anyhow::Result<()> {
    match cmd {
        GroundCmd::FitModel { eval, out } => {
            let detector = Detector::load(&eval.weights)?;
            let results = evaluate(&detector, &eval.data)?;
            let mut s: invigorate_planner::ObservationSamples =
                serde_json::from_str(invigorate::defaults::OBSERVATION_MODEL_JSON)?;
            s.grounding.positive = results.iter().flat_map(|r| r.positive.clone()).collect();
            s.grounding.negative = results.iter().flat_map(|r| r.negative.clone()).collect();
            s.source = format!(
                "measured: `invigorate ground fit-model` ran the lexical grounder (the G-Net stand-in) on \
                 NanoDet's proposals for the {} referring expressions of {}/*/grounding.json; positive = \
                 scores of proposals covering the labelled object (IoU >= 0.5), negative = proposals with \
                 IoU < 0.3 to it. Relation samples: the built-in config/observation-model.json's \
                 (simulated; the photos have no depth for the stacking rule).",
                results.len(),
                eval.data.display()
            );
            invigorate_planner::ObservationModel::fit(&s)?;
            std::fs::write(&out, serde_json::to_string(&s)? + "\n")
                .with_context(|| format!("writing {}", out.display()))?;
            eprintln!(
                "wrote {}: {} positive and {} negative grounding samples",
                out.display(),
                s.grounding.positive.len(),
                s.grounding.negative.len()
            );
            Ok(())
        }
        GroundCmd::Eval(a) => {
            let detector = Detector::load(&a.weights)?;
            let results = evaluate(&detector, &a.data)?;
            println!("| image | expression | proposal covers it | top-1 right | its score | best other |");
            println!("|---|---|---|---|---:|---:|");
            for r in &results {
                println!(
                    "| {} | {} | {} | {} | {:.3} | {:.3} |{}",
                    r.image,
                    r.expr,
                    if r.reachable { "yes" } else { "no" },
                    if r.correct { "yes" } else { "no" },
                    r.target_score,
                    r.best_other,
                    r.error.as_ref().map_or(String::new(), |e| format!(" {e}"))
                );
            }
            let n = results.len();
            let reach = results.iter().filter(|r| r.reachable).count();
            let right = results.iter().filter(|r| r.correct).count();
            println!(
                "\n{n} expressions: top-1 right {right} ({:.1}%); a proposal covers the object in {reach} \
                 ({:.1}%); right when reachable {:.1}%",
                100.0 * right as f64 / n.max(1) as f64,
                100.0 * reach as f64 / n.max(1) as f64,
                100.0 * right as f64 / reach.max(1) as f64
            );
            Ok(())
        }
    }
}
