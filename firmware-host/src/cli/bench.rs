//! `invigorate bench`: the paper's results table on simulated cases.

use std::path::PathBuf;

use anyhow::Context;
use invigorate_planner::Policy;
use invigorate_sim::bench::{self, BenchSpec};
use invigorate_sim::Split;

use invigorate::defaults;

#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(flatten)]
    crops: super::CropArgs,
    #[arg(long, default_value_t = 2000)]
    cases: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// With --photos: G-Net members retrained per photo (seeds `seed`, `seed + 1`, ...).
    #[arg(long, default_value_t = invigorate_gnet::TrainConfig::default().members)]
    members: usize,
    /// A, B or all (alternating A and B).
    #[arg(long, default_value = "all")]
    split: String,
    /// Comma-separated policies (default: every row of the paper's table).
    #[arg(long, value_delimiter = ',')]
    policies: Vec<String>,
    /// Worker threads (the table is the same for any count).
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    threads: usize,
    /// Output folder for table.md, table.json and table.svg.
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
    #[arg(long)]
    sim_config: Option<PathBuf>,
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    obs_model: Option<PathBuf>,
    /// Whole episodes on the labelled real photos under this folder (the real-scenes layout) instead
    /// of the simulated cases: one per person's expression and policy, through `run`'s graph with a
    /// scripted person (default policies: full, no_interaction, greedy).
    #[arg(long)]
    photos: Option<PathBuf>,
    /// With --photos: these G-Net weights as they are, instead of leave-one-photo-out retraining.
    #[arg(long)]
    weights_as_is: Option<PathBuf>,
    /// With --photos: R-Net for what lies on what (retrained per photo, or --rnet-weights as they
    /// are), instead of the stacking rule the appliance boots with.
    #[arg(long)]
    rnet: bool,
    /// With --photos, --rnet and --weights-as-is: R-Net's weights, as they are.
    #[arg(long, default_value = "weights/rnet.safetensors")]
    rnet_weights: PathBuf,
    /// With --photos: the figures and every episode's outcome as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// With --photos: the loopback port of the appliance and the photo robot.
    #[arg(long, default_value_t = 7494)]
    port: u16,
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    detector: PathBuf,
    #[arg(long, default_value = "weights/glove-6b-50d-top.safetensors")]
    words: PathBuf,
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    if let Some(photos) = a.photos.clone() {
        let names = if a.policies.is_empty() {
            vec!["full".to_string(), "no_interaction".into(), "greedy".into()]
        } else {
            a.policies.clone()
        };
        let policies = names
            .iter()
            .map(|p| p.parse())
            .collect::<Result<Vec<Policy>, _>>()?;
        let args = super::bench_photos::PhotoBenchArgs {
            photos,
            policies,
            detector: a.detector,
            words: a.words,
            rnet: a.rnet,
            rnet_as_is: a.weights_as_is.is_some().then(|| a.rnet_weights.clone()),
            weights_as_is: a.weights_as_is,
            json: a.json,
            port: a.port,
            seed: a.seed,
            members: a.members,
            crops: a.crops,
            log: a.out.join("photo-episode.mcap"),
        };
        return tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()?
            .block_on(super::bench_photos::run(args));
    }
    let splits = match a.split.to_ascii_uppercase().as_str() {
        "A" => vec![Split::A],
        "B" => vec![Split::B],
        "ALL" => vec![Split::A, Split::B],
        s => anyhow::bail!("--split: '{s}' is not A, B or all"),
    };
    let policies = if a.policies.is_empty() {
        Policy::ALL.to_vec()
    } else {
        a.policies
            .iter()
            .map(|p| p.parse())
            .collect::<Result<Vec<Policy>, _>>()?
    };
    let world = defaults::simulated_world(
        a.sim_config.as_deref(),
        a.config.as_deref(),
        a.obs_model.as_deref(),
    )?;
    let spec = BenchSpec {
        cases: a.cases,
        seed: a.seed,
        splits,
        policies: policies.clone(),
        threads: a.threads,
    };
    let bar = indicatif::ProgressBar::new((spec.cases * policies.len()) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes, {per_sec}, eta {eta}",
        )
        .expect("valid template"),
    );
    let start = std::time::Instant::now();
    let results = bench::run(&world, &spec, &|_, _| bar.inc(1));
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    let rows = bench::table(&results, &policies);
    let mut md = bench::markdown(&rows, &spec);
    md.push_str("\nHow episodes ended:\n\n");
    md.push_str(&bench::end_reasons(&results, &policies));
    md.push_str("\nCalibration of INVIGORATE's first-frame target belief:\n\n");
    md.push_str(&bench::calibration(&results));
    println!("{md}");
    println!(
        "{} episodes in {:.1} s on {} threads: {:.0} episodes per minute per thread",
        results.len(),
        secs,
        spec.threads,
        results.len() as f64 / secs * 60.0 / spec.threads as f64
    );
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    std::fs::write(a.out.join("table.md"), &md)?;
    std::fs::write(
        a.out.join("table.json"),
        serde_json::to_string_pretty(&rows)?,
    )?;
    std::fs::write(a.out.join("table.svg"), bench::svg(&rows))?;
    eprintln!("wrote {}/table.{{md,json,svg}}", a.out.display());
    Ok(())
}
