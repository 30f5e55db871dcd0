//! `invigorate relate eval`: R-Net on every obr.json photo, leave-one-photo-out (or the shipped
//! weights as they are on photos outside their training set), against the all-"none" answer and the
//! geometry-only pair model; with the detector's proposals standing for the labelled boxes; the
//! camera observation model's relation samples and reliability diagrams from the same run.

use std::path::{Path, PathBuf};

use anyhow::Context;
use invigorate_gnet::data::Rel;
use invigorate_gnet::relate::{self, Figures, PairOutcome};
use invigorate_gnet::rnet::{RNet, RNetConfig};
use invigorate_vision::nanodet::Detector;
use plotters::prelude::*;

#[derive(clap::Subcommand)]
pub enum RelateCmd {
    /// Pairwise accuracy and related-pair recall and precision on the labelled boxes and on the
    /// detector's proposals standing for them.
    Eval(RelateEvalArgs),
    /// Time per frame of R-Net over every ordered pair of the detector's 10 best proposals (their
    /// features given, as the appliance has them from G-Net), on every photo; the geometry-only pair
    /// model and the point-cloud stacking rule on the same boxes beside it.
    Speed {
        #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
        detector: PathBuf,
        #[arg(long, default_value = "../shared/data/real-scenes")]
        data: PathBuf,
        #[arg(long, default_value = "weights/rnet.safetensors")]
        rnet: PathBuf,
        #[arg(long, default_value = "weights/gnet.safetensors")]
        gnet: PathBuf,
        #[arg(long, default_value_t = 10)]
        objects: usize,
        #[arg(long, default_value_t = 20)]
        repeats: usize,
    },
    /// What lies on what from the depth on the simulator's rendered tables (true graphs): the
    /// point-cloud stacking rule against the all-"none" answer and the geometry-only pair model.
    Sim(super::relate_sim::RelateSimArgs),
}

fn speed(
    detector: &Path,
    data: &Path,
    rnet: &Path,
    gnet: &Path,
    objects: usize,
    repeats: usize,
) -> anyhow::Result<()> {
    let detector = Detector::load(detector)?;
    let rnet = RNet::load(rnet)?;
    let pairs = invigorate_gnet::GNet::load(gnet)?.pairs;
    let images = invigorate_vision::eval::load_dataset(data)?;
    let (mut learned, mut geometry, mut rule) = (vec![], vec![], vec![]);
    let mut sizes = vec![];
    for li in &images {
        let img = invigorate_vision::nanodet::preprocess::read_image(&li.path)?;
        let frame = detector.detect(&img)?;
        let maps = frame
            .features
            .as_ref()
            .context("the detector's frame has no feature maps")?;
        let boxes: Vec<[f64; 4]> = frame
            .proposals
            .iter()
            .take(objects)
            .map(|p| p.bbox)
            .collect();
        let feats = invigorate_gnet::features::box_features(&frame, &img, &boxes)?;
        let n = boxes.len();
        sizes.push(n);
        let ids: Vec<u32> = (1..=n as u32).collect();
        for _ in 0..repeats {
            let t = std::time::Instant::now();
            let set = invigorate_gnet::rnet::PairSet::new(
                maps,
                &img,
                boxes.clone(),
                feats.iter().map(|f| f.visual()).collect(),
                vec![vec![Rel::None; n]; n],
            );
            std::hint::black_box(rnet.relations(&set)?);
            learned.push(t.elapsed().as_secs_f64() * 1e3);
            let t = std::time::Instant::now();
            std::hint::black_box(pairs.relations(&boxes, (img.width(), img.height()))?);
            geometry.push(t.elapsed().as_secs_f64() * 1e3);
            let t = std::time::Instant::now();
            let heights = vec![Some(0.78); n];
            std::hint::black_box(invigorate_vision::stacking::stacked_relations(
                &ids,
                &boxes,
                &heights,
                &|_| Some(0.78),
            ));
            rule.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mean = sizes.iter().sum::<usize>() as f64 / sizes.len().max(1) as f64;
    println!(
        "relations over every ordered pair of up to {objects} proposals ({mean:.1} on average) on {} photos x {repeats}:\n",
        images.len()
    );
    println!("| | median ms per frame |\n|---|---:|");
    println!(
        "| R-Net: pair inputs (overlap and union pooled from the feature maps) + forward | {:.3} |",
        median(&mut learned)
    );
    println!(
        "| geometry-only pair model (G-Net's) | {:.3} |",
        median(&mut geometry)
    );
    println!(
        "| point-cloud stacking rule (heights given) | {:.4} |",
        median(&mut rule)
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct RelateEvalArgs {
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    pub detector: PathBuf,
    #[arg(long, default_value = "../shared/data/real-scenes")]
    pub data: PathBuf,
    /// Evaluate these trained weights as they are (no retraining): for photos outside their training set.
    #[arg(long)]
    pub weights_as_is: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the figures and every pair's outcome as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Replace the relation samples of this observation-model file (its grounding samples stay) with
    /// R-Net's scores of the same run.
    #[arg(long)]
    pub observation_model: Option<PathBuf>,
    /// Write reliability diagrams (one PNG per relation class) into this folder.
    #[arg(long)]
    pub diagrams: Option<PathBuf>,
    /// Leave-one-photo-out on fewer training photos, for a learning curve: each photo is tested by
    /// networks trained on this many of the others (with their mirror images), drawn by `--draw`.
    #[arg(long)]
    pub train_photos: Option<usize>,
    /// Which draw of `--train-photos` photos.
    #[arg(long, default_value_t = 1)]
    pub draw: u64,
}

#[derive(serde::Serialize)]
struct Report<'a> {
    how: String,
    #[serde(flatten)]
    labelled: Figures,
    detected: Figures,
    /// Ordered pairs whose both objects have a proposal standing for them.
    detected_pairs_seen: usize,
    all_none: Figures,
    #[serde(skip_serializing_if = "Option::is_none")]
    geometry: Option<Figures>,
    /// The setting chosen for each held-out photo.
    chosen: Vec<(String, RNetConfig)>,
    outcomes: &'a [PairOutcome],
    detected_outcomes: &'a [PairOutcome],
}

fn row(name: &str, f: &Figures) {
    println!(
        "{name:<34} {:>5} {:>10.3} {:>14.3} {:>17.3}",
        f.pairs, f.pairwise_accuracy, f.related_recall, f.related_precision
    );
}

pub fn eval(a: RelateEvalArgs) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let sub = super::train_photos_arg(a.train_photos, a.draw, a.weights_as_is.is_some())?;
    let detector = Detector::load(&a.detector)?;
    let lopo = a.weights_as_is.is_none();
    let (scenes, photos) = relate::load(&detector, &a.data, lopo)?;
    anyhow::ensure!(
        photos.iter().any(|p| !p.mirrored),
        "no photo under {} has relations (obr.json)",
        a.data.display()
    );
    let base = RNetConfig {
        seed: a.seed,
        ..Default::default()
    };
    let (how, held) = match &a.weights_as_is {
        Some(w) => {
            let net = RNet::load(w)?;
            let held = photos
                .iter()
                .filter(|p| !p.mirrored)
                .map(|p| {
                    Ok(relate::HeldOut {
                        photo: p.name.clone(),
                        chosen: net.config.clone(),
                        labelled: relate::on_labelled(&net, p)?,
                        detected: relate::on_detected(&net, p)?,
                        geometry: vec![],
                        net: net.clone(),
                    })
                })
                .collect::<Result<Vec<_>, invigorate_gnet::GnetError>>()?;
            let note = invigorate::boot::in_sample_note(w, &a.data);
            (format!("weights {} as they are{note}", w.display()), held)
        }
        None => (
            format!(
                "leave-one-photo-out: R-Net (setting chosen by {}-fold cross-validation inside the training \
                 photos among {} settings) and the geometry-only pair model retrained without each photo and \
                 its mirror image{}",
                relate::INNER_FOLDS,
                relate::grid(&base).len(),
                super::train_photos_said(a.train_photos, a.draw)
            ),
            relate::held_out_on(&scenes, &photos, &base, sub, |_| true, |p| {
                eprintln!("  held out {p}")
            })?,
        ),
    };
    let labelled: Vec<PairOutcome> = held.iter().flat_map(|h| h.labelled.clone()).collect();
    let detected: Vec<PairOutcome> = held.iter().flat_map(|h| h.detected.clone()).collect();
    let geometry: Vec<(Rel, Rel)> = held.iter().flat_map(|h| h.geometry.clone()).collect();
    let none: Vec<(Rel, Rel)> = labelled
        .iter()
        .map(|o| (relate::parse_rel(&o.truth), Rel::None))
        .collect();
    let report = Report {
        how: how.clone(),
        labelled: relate::outcome_figures(&labelled),
        detected: relate::outcome_figures(&detected),
        detected_pairs_seen: detected.iter().filter(|o| o.scores.is_some()).count(),
        all_none: relate::figures(&none),
        geometry: (!geometry.is_empty()).then(|| relate::figures(&geometry)),
        chosen: held
            .iter()
            .map(|h| (h.photo.clone(), h.chosen.clone()))
            .collect(),
        outcomes: &labelled,
        detected_outcomes: &detected,
    };
    println!("relations on {} photos ({how})", held.len());
    println!(
        "{:<34} {:>5} {:>10} {:>14} {:>17}",
        "", "pairs", "accuracy", "related recall", "related precision"
    );
    row("all \"none\"", &report.all_none);
    if let Some(g) = &report.geometry {
        row("geometry only (pair model)", g);
    }
    row("R-Net, labelled boxes", &report.labelled);
    row(
        &format!(
            "R-Net, proposals ({} pairs seen)",
            report.detected_pairs_seen
        ),
        &report.detected,
    );
    let mut chosen: std::collections::BTreeMap<String, usize> = Default::default();
    for (_, c) in &report.chosen {
        *chosen
            .entry(format!(
                "project {} related weight {}",
                c.project, c.related_weight
            ))
            .or_default() += 1;
    }
    println!("settings chosen: {chosen:?}");
    if let Some(path) = &a.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &a.observation_model {
        write_relation_samples(path, &labelled, &how, &a)?;
    }
    if let Some(dir) = &a.diagrams {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for (k, name) in ["on", "under", "none"].into_iter().enumerate() {
            let out = dir.join(format!("reliability-{name}.png"));
            reliability_diagram(&labelled, k, name, &out)
                .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
            println!("wrote {}", out.display());
        }
    }
    eprintln!("{:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// The observation-model file with its relation samples replaced by R-Net's scored pairs.
fn write_relation_samples(
    path: &Path,
    labelled: &[PairOutcome],
    how: &str,
    a: &RelateEvalArgs,
) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut s: invigorate_planner::ObservationSamples =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let [parent, child, none] = relate::observation_samples(labelled);
    let (np, nc, nn) = (parent.len(), child.len(), none.len());
    s.relation.parent = parent;
    s.relation.child = child;
    s.relation.none = none;
    let weights = match &a.weights_as_is {
        Some(w) => format!(
            ", weights sha256 {}",
            invigorate_vision::nanodet::convert::sha256_hex(&std::fs::read(w)?)
        ),
        None => String::new(),
    };
    let relation = format!(
        "Relation samples: measured: `invigorate relate eval` ran R-Net ({how}{weights}) on the labelled boxes of \
         every obr.json photo under {}: {np} parent, {nc} child and {nn} unrelated ordered pairs; kernel bandwidth \
         {}, scores clamped at {}.",
        a.data.display(),
        s.relation.bandwidth,
        s.relation.clamp_min
    );
    // The grounding part of the provenance stays; the relation part is this run's.
    let grounding = s
        .source
        .split("Relation samples:")
        .next()
        .unwrap_or("")
        .trim_end()
        .to_string();
    s.source = format!("{grounding} {relation}").trim().to_string();
    invigorate_planner::ObservationModel::fit(&s)?;
    std::fs::write(path, serde_json::to_string(&s)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {}: relation samples {np} / {nc} / {nn}",
        path.display()
    );
    Ok(())
}

/// Predicted P(class) in ten bins against the share of pairs in each bin that truly are of the class.
fn reliability_diagram(
    o: &[PairOutcome],
    class: usize,
    name: &str,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    if !invigorate::appliance::annotate::font_ready() {
        return Err("no font for the diagram's labels".into());
    }
    let want = [Rel::On, Rel::Under, Rel::None][class];
    let mut bins = [(0usize, 0usize, 0f64); 10];
    for x in o {
        let Some(s) = x.scores else { continue };
        let p = s[class] as f64;
        let b = ((p * 10.0) as usize).min(9);
        bins[b].0 += 1;
        bins[b].1 += usize::from(relate::parse_rel(&x.truth) == want);
        bins[b].2 += p;
    }
    let root = BitMapBackend::new(out, (640, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("R-Net reliability: P(a {name} b), held-out pairs"),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("predicted probability")
        .y_desc("observed share")
        .draw()?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, 0.0), (1.0, 1.0)],
        BLACK.stroke_width(1),
    )))?;
    for (b, &(n, hit, sum)) in bins.iter().enumerate() {
        if n == 0 {
            continue;
        }
        let (x0, x1) = (b as f64 / 10.0, (b + 1) as f64 / 10.0);
        let share = hit as f64 / n as f64;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x0 + 0.01, 0.0), (x1 - 0.01, share)],
            BLUE.mix(0.4).filled(),
        )))?;
        chart.draw_series(std::iter::once(Circle::new(
            (sum / n as f64, share),
            4,
            RED.filled(),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("{n}"),
            (x0 + 0.02, (share + 0.03).min(0.97)),
            ("sans-serif", 13),
        )))?;
    }
    root.present()?;
    Ok(())
}

pub fn run(cmd: RelateCmd) -> anyhow::Result<()> {
    match cmd {
        RelateCmd::Eval(a) => eval(a),
        RelateCmd::Speed {
            detector,
            data,
            rnet,
            gnet,
            objects,
            repeats,
        } => speed(&detector, &data, &rnet, &gnet, objects, repeats),
        RelateCmd::Sim(a) => super::relate_sim::run(a),
    }
}
