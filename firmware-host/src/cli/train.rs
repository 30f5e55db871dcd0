//! `invigorate train gnet`: trains G-Net (with its objectness and pair model) on the labelled real
//! scenes and writes the weights with their provenance (`weights/manifest.toml` takes the printed
//! entry).

use std::collections::BTreeMap;
use std::path::PathBuf;

use invigorate_gnet::{data, GNet, TrainConfig, WordVectors};
use invigorate_vision::nanodet::Detector;

#[derive(clap::Subcommand)]
pub enum TrainCmd {
    /// G-Net, its objectness and the pair model, on every photo under --data.
    Gnet(GnetArgs),
}

#[derive(clap::Args)]
pub struct GnetArgs {
    #[arg(long, default_value = "../shared/data/real-scenes")]
    pub data: PathBuf,
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    pub detector: PathBuf,
    #[arg(long, default_value = "weights/glove-6b-50d-top.safetensors")]
    pub words: PathBuf,
    #[arg(long, default_value = "weights/gnet.safetensors")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = TrainConfig::default().epochs)]
    pub epochs: usize,
}

pub fn run(cmd: TrainCmd) -> anyhow::Result<()> {
    match cmd {
        TrainCmd::Gnet(a) => {
            let t0 = std::time::Instant::now();
            let detector = Detector::load(&a.detector)?;
            let words = WordVectors::load(&a.words)?;
            let scenes = data::load(&detector, &a.data, true)?;
            let refs: Vec<&data::Scene> = scenes.iter().collect();
            let cfg = TrainConfig {
                seed: a.seed,
                epochs: a.epochs,
                ..Default::default()
            };
            let net = GNet::train(&refs, &words, &cfg)?;
            let mut meta = BTreeMap::new();
            meta.insert("data".into(), a.data.display().to_string());
            net.to_safetensors(&a.out, meta)?;
            let sha = invigorate_vision::nanodet::convert::sha256_hex(&std::fs::read(&a.out)?);
            eprintln!(
                "trained on {} photos ({} human and {} generated expressions, {} examples, {} relation pairs) in {:.1} s",
                net.counts.photos,
                net.counts.human_expressions,
                net.counts.generated_expressions,
                net.counts.examples,
                net.counts.relation_pairs,
                t0.elapsed().as_secs_f64()
            );
            println!("wrote {} sha256 {sha}", a.out.display());
            Ok(())
        }
    }
}
