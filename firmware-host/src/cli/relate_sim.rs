//! `invigorate relate sim`: what lies on what from the depth, on the simulator's rendered tables with
//! their true graphs. The appliance's point-cloud stacking rule reads the render's cloud (the
//! objects' surfaces and the table plane) and each visible object's box (its visible pixels: a
//! perfect detector); against the all-"none" answer, G-Net's geometry-only pair model (trained on
//! the photos' boxes, no depth), and R-Net's depth half as shipped (`invigorate train rnet-depth`,
//! trained here on the tables of another seed). R-Net's image half is not in it: the render has no
//! photo.

use std::path::{Path, PathBuf};

use anyhow::Context;
use invigorate::appliance::real_perception::heights_in;
use invigorate_gnet::data::Rel;
use invigorate_gnet::depth_relations::{self, DepthRelations, Heights};
use invigorate_gnet::relate::{figures, Figures};
use invigorate_sim::camera::Camera;
use invigorate_sim::scene::Scene;
use invigorate_transport::ros1::PointCloud;
use rand::{Rng, SeedableRng};

#[derive(clap::Args, Clone)]
pub struct RelateSimArgs {
    #[arg(long, default_value_t = 100)]
    scenes: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// G-Net's weights, for its geometry-only pair model.
    #[arg(long, default_value = "weights/gnet.safetensors")]
    gnet: PathBuf,
    /// R-Net's depth half (`invigorate train rnet-depth`), trained on tables of another seed.
    #[arg(long, default_value = "weights/rnet-depth.safetensors")]
    depth_weights: PathBuf,
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the depth half's scores of this run as relation samples (config/relation-samples-depth.json
    /// is what the appliance plans with where the depth half is booted).
    #[arg(long)]
    relation_samples: Option<PathBuf>,
}

/// One rendered table as the relation models see it.
struct Table {
    boxes: Vec<[f64; 4]>,
    truth: Vec<Rel>,
    /// The stacking rule's relation per ordered pair.
    rule: Vec<Rel>,
    unseen: usize,
    objects: usize,
    cloud: PointCloud,
}

/// The simulator's `relation` class as the pair's relation.
fn truth(scene: &Scene, a: u32, b: u32) -> Rel {
    match scene.relation(a, b) {
        0 => Rel::Under,
        1 => Rel::On,
        _ => Rel::None,
    }
}

/// `[i under j, i on j, none]` (the stacking rule's order) as the relation of (i, j) and of (j, i).
fn from_rule(s: &[f64; 3]) -> (Rel, Rel) {
    let k = (0..3).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(2);
    match k {
        0 => (Rel::Under, Rel::On),
        1 => (Rel::On, Rel::Under),
        _ => (Rel::None, Rel::None),
    }
}

/// `[on, under, none]` (the pair model's order) as the relation.
fn from_pairs(s: &[f32; 3]) -> Rel {
    let k = (0..3).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(2);
    [Rel::On, Rel::Under, Rel::None][k]
}

#[derive(serde::Serialize)]
struct Report {
    how: String,
    scenes: usize,
    seed: u64,
    objects: usize,
    objects_unseen: usize,
    all_none: Figures,
    geometry_only: Figures,
    stacking_rule: Figures,
    depth_pair_model: Figures,
    /// R-Net's depth half on every pair of a table of 10 or more visible objects, from the cloud
    /// (heights read as the appliance reads them, then the network): median ms and tables timed.
    depth_ms_10_objects: f64,
    depth_timed_tables: usize,
    /// The depth half's `[parent, child, none]` scores by the pair's true relation (parent: the
    /// first object lies under the second), for the observation model.
    #[serde(skip)]
    samples: [Vec<[f64; 3]>; 3],
}

/// The view's cloud, organised as the head camera's (the render's size): each pixel's object surface,
/// or the table plane under the ray; and each object's box in the image (the bounding box of its
/// visible pixels: a perfect detector; `x0 >= x1` where none is visible).
pub fn view_cloud(
    cfg: &invigorate_sim::SimConfig,
    camera: &Camera,
    render: &invigorate_sim::camera::Render,
    objects: usize,
) -> (PointCloud, Vec<[f64; 4]>) {
    let s = cfg.camera.render_scale;
    let eye = cfg.camera.position;
    let (w, h) = (render.width, render.height);
    let mut points = vec![[f32::NAN; 3]; w * h];
    let mut bbox = vec![[f64::MAX, f64::MAX, f64::MIN, f64::MIN]; objects];
    for py in 0..h {
        for px in 0..w {
            let i = py * w + px;
            let (u, v) = ((px as f64 + 0.5) / s, (py as f64 + 0.5) / s);
            let d = camera.ray(u, v);
            let t = match render.ids[i] {
                u16::MAX if d[2] < 0.0 => (cfg.table.height - eye[2]) / d[2],
                u16::MAX => continue,
                k => {
                    let b = &mut bbox[k as usize];
                    *b = [
                        b[0].min(px as f64 / s),
                        b[1].min(py as f64 / s),
                        b[2].max((px + 1) as f64 / s),
                        b[3].max((py + 1) as f64 / s),
                    ];
                    render.depth[i] as f64
                }
            };
            points[i] = [0, 1, 2].map(|k| (eye[k] + t * d[k]) as f32);
        }
    }
    let cloud = PointCloud {
        stamp_ns: 0,
        frame_id: "base_link".into(),
        height: h as u32,
        width: w as u32,
        points,
    };
    (cloud, bbox)
}

fn render_table(cfg: &invigorate_sim::SimConfig, camera: &Camera, scene: &Scene) -> Table {
    let image = (cfg.camera.width, cfg.camera.height);
    let render = camera.render(scene);
    let (cloud, bbox) = view_cloud(cfg, camera, &render, scene.objects.len());
    let seen: Vec<usize> = (0..scene.objects.len())
        .filter(|&k| bbox[k][2] > bbox[k][0])
        .collect();
    let boxes: Vec<[f64; 4]> = seen.iter().map(|&k| bbox[k]).collect();
    // As the appliance reads a box: the heights of the cloud's points behind it, their median for
    // the stacking rule.
    let inside = |b: [f64; 4]| heights_in(&cloud, b, image);
    let height_in = |b: [f64; 4]| Heights::of(inside(b)).map(|h| h.median);
    let heights: Vec<Option<f64>> = boxes.iter().map(|&b| height_in(b)).collect();
    let n = seen.len();
    let ids: Vec<u32> = (0..n as u32).collect();
    let mut rule = vec![Rel::None; n * n];
    for r in invigorate_vision::stacking::stacked_relations(&ids, &boxes, &heights, &height_in) {
        let (i, j) = (r.a as usize, r.b as usize);
        let (ij, ji) = from_rule(&r.scores);
        rule[i * n + j] = ij;
        rule[j * n + i] = ji;
    }
    let id = |k: usize| scene.objects[seen[k]].id;
    let truth_of = (0..n * n)
        .map(|k| {
            let (i, j) = (k / n, k % n);
            if i == j {
                Rel::None
            } else {
                truth(scene, id(i), id(j))
            }
        })
        .collect();
    Table {
        boxes,
        truth: truth_of,
        rule,
        unseen: scene.objects.len() - n,
        objects: scene.objects.len(),
        cloud,
    }
}

fn tables(cfg: &invigorate_sim::SimConfig, camera: &Camera, count: usize, seed: u64) -> Vec<Table> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let n = rng.gen_range(cfg.scene.min_objects..=cfg.scene.max_objects);
            let scene = Scene::generate(&mut rng, &cfg.table, n, cfg.scene.stack_rate);
            render_table(cfg, camera, &scene)
        })
        .collect()
}

/// R-Net's depth half trained on `scenes` rendered tables of `seed` (every ordered pair of visible
/// objects against the true graph), the network initialised from `fit_seed`.
pub fn train(scenes: usize, seed: u64, fit_seed: u64) -> anyhow::Result<DepthRelations> {
    anyhow::ensure!(scenes > 0, "--scenes 0: nothing to train on");
    let cfg = invigorate::defaults::sim_config(None)?;
    let camera = Camera::new(&cfg.camera);
    let image = (cfg.camera.width, cfg.camera.height);
    let (mut xs, mut ys) = (vec![], vec![]);
    for t in &tables(&cfg, &camera, scenes, seed) {
        let n = t.boxes.len();
        let rows = depth_relations::pair_rows(&t.boxes, image, &|b| heights_in(&t.cloud, b, image));
        for (k, row) in rows.into_iter().enumerate() {
            if k / n != k % n {
                xs.push(row);
                ys.push(invigorate_gnet::pairs::class(t.truth[k]));
            }
        }
    }
    let related = ys.iter().filter(|&&y| y != 2).count();
    let meta = std::collections::BTreeMap::from([
        (
            "data".to_string(),
            format!(
                "the simulator's tables (config/sim.toml) rendered by the head camera: {scenes} of seed {seed}, boxes from each object's visible pixels, the true graphs"
            ),
        ),
        ("train_seed".to_string(), seed.to_string()),
        ("fit_seed".to_string(), fit_seed.to_string()),
        (
            "counts".to_string(),
            format!("{} ordered pairs, {related} related", xs.len()),
        ),
    ]);
    Ok(DepthRelations::fit(&xs, &ys, fit_seed, meta)?)
}

/// The figures of every relation source on `a.scenes` tables of `a.seed`; `depth` must have been
/// trained on tables of another seed.
fn evaluate(
    a: &RelateSimArgs,
    pairs: &invigorate_gnet::pairs::PairModel,
    depth: &DepthRelations,
) -> anyhow::Result<Report> {
    let trained_on = depth
        .meta
        .get("train_seed")
        .and_then(|s| s.parse::<u64>().ok());
    anyhow::ensure!(
        trained_on.is_some_and(|t| t != a.seed),
        "the depth relations were trained on tables of seed {}: evaluate them on another --seed than {}",
        trained_on.map_or("(not recorded)".to_string(), |t| t.to_string()),
        a.seed
    );
    let cfg = invigorate::defaults::sim_config(None)?;
    let camera = Camera::new(&cfg.camera);
    let image = (cfg.camera.width, cfg.camera.height);
    let test = tables(&cfg, &camera, a.scenes, a.seed);
    let (mut none, mut geometry, mut rule, mut learned) = (vec![], vec![], vec![], vec![]);
    let (mut objects, mut unseen) = (0, 0);
    let mut times = vec![];
    let mut samples: [Vec<[f64; 3]>; 3] = Default::default();
    for t in &test {
        objects += t.objects;
        unseen += t.unseen;
        let n = t.boxes.len();
        let geo = pairs.relations(&t.boxes, image)?;
        let t0 = std::time::Instant::now();
        let dep = depth.relations(&t.boxes, image, &|b| heights_in(&t.cloud, b, image))?;
        if n >= 10 {
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        for k in 0..n * n {
            if k / n == k % n {
                continue;
            }
            let truth = t.truth[k];
            none.push((truth, Rel::None));
            rule.push((truth, t.rule[k]));
            geometry.push((truth, from_pairs(&geo[k])));
            learned.push((truth, from_pairs(&dep[k])));
            let (on, under, none) = (dep[k][0] as f64, dep[k][1] as f64, dep[k][2] as f64);
            let class = match truth {
                Rel::Under => 0,
                Rel::On => 1,
                Rel::None => 2,
            };
            samples[class].push([under, on, none]);
        }
    }
    Ok(Report {
        how: format!(
            "the simulator's tables rendered by the head camera; boxes from each object's visible \
             pixels; every ordered pair of visible objects against the true graph; R-Net's depth \
             half as shipped ({}: {}, {})",
            a.depth_weights.display(),
            depth.meta.get("data").map_or("", |s| s),
            depth.meta.get("counts").map_or("", |s| s),
        ),
        scenes: a.scenes,
        seed: a.seed,
        objects,
        objects_unseen: unseen,
        all_none: figures(&none),
        geometry_only: figures(&geometry),
        stacking_rule: figures(&rule),
        depth_pair_model: figures(&learned),
        depth_ms_10_objects: {
            times.sort_by(f64::total_cmp);
            times.get(times.len() / 2).copied().unwrap_or(f64::NAN)
        },
        depth_timed_tables: times.len(),
        samples,
    })
}

pub fn run(a: RelateSimArgs) -> anyhow::Result<()> {
    let pairs = invigorate_gnet::GNet::load(&a.gnet)
        .with_context(|| format!("G-Net weights {}", a.gnet.display()))?
        .pairs;
    let depth = DepthRelations::load(&a.depth_weights)
        .with_context(|| format!("R-Net's depth half {}", a.depth_weights.display()))?;
    let report = evaluate(&a, &pairs, &depth)?;
    let (objects, unseen) = (report.objects, report.objects_unseen);
    println!(
        "{} simulated tables (seed {}): {} objects, {} hidden from view entirely (not scored); {}\n",
        a.scenes, a.seed, objects, unseen, report.how
    );
    println!(
        "| | ordered pairs | related | pairwise accuracy | related recall | related precision |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    for (name, f) in [
        ("all \"none\"", &report.all_none),
        (
            "geometry only (G-Net's pair model, no depth)",
            &report.geometry_only,
        ),
        ("point-cloud stacking rule (depth)", &report.stacking_rule),
        (
            "R-Net's depth half (geometry + depth cues, trained on other tables)",
            &report.depth_pair_model,
        ),
    ] {
        println!(
            "| {name} | {} | {} | {:.3} | {:.3} | {:.3} |",
            f.pairs, f.related_pairs, f.pairwise_accuracy, f.related_recall, f.related_precision
        );
    }
    println!(
        "\nR-Net's depth half, every pair of a table of 10 or more visible objects from its cloud: median {:.3} ms ({} tables)",
        report.depth_ms_10_objects, report.depth_timed_tables
    );
    if let Some(p) = &a.json {
        write_json(p, &report)?;
    }
    if let Some(p) = &a.relation_samples {
        write_relation_samples(p, &report, &a, &depth)?;
    }
    Ok(())
}

/// At most this many unrelated pairs' samples: the planner evaluates the kernel density at every
/// pair of every frame.
const MAX_NONE_SAMPLES: usize = 1000;

/// The depth half's scores as relation samples, with their provenance; the kernel's bandwidth and
/// clamp are the camera model's.
fn write_relation_samples(
    path: &Path,
    r: &Report,
    a: &RelateSimArgs,
    depth: &DepthRelations,
) -> anyhow::Result<()> {
    let mut s: invigorate_planner::ObservationSamples =
        serde_json::from_str(invigorate::defaults::OBSERVATION_MODEL_CAMERA_JSON)
            .context("built-in config/observation-model-camera.json")?;
    let [parent, child, none] = r.samples.clone();
    let every = none.len().div_ceil(MAX_NONE_SAMPLES).max(1);
    let kept: Vec<[f64; 3]> = none.iter().step_by(every).copied().collect();
    let (np, nc, nn) = (parent.len(), child.len(), kept.len());
    anyhow::ensure!(
        np > 0 && nc > 0 && nn > 0,
        "no related pairs on {} tables of seed {}: nothing to calibrate on",
        a.scenes,
        a.seed
    );
    s.relation.parent = parent;
    s.relation.child = child;
    s.relation.none = kept;
    invigorate_planner::ObservationModel::fit(&s)?;
    let sha = invigorate_vision::nanodet::convert::sha256_hex(
        &std::fs::read(&a.depth_weights)
            .with_context(|| format!("reading {}", a.depth_weights.display()))?,
    );
    let source = format!(
        "measured: `invigorate relate sim` ran R-Net's depth half ({}, sha256 {}, trained on {}) on {} rendered \
         tables of seed {}, never trained on: {np} parent, {nc} child and {nn} unrelated ordered pairs (every \
         {every}th of {}); kernel bandwidth {}, scores clamped at {}.",
        a.depth_weights.display(),
        &sha[..12],
        depth.meta.get("data").map_or("", |s| s),
        a.scenes,
        a.seed,
        none.len(),
        s.relation.bandwidth,
        s.relation.clamp_min
    );
    let file = invigorate::defaults::RelationSamplesFile {
        source,
        relation: s.relation,
    };
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    std::fs::write(path, serde_json::to_string(&file)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {}: relation samples {np} / {nc} / {nn}",
        path.display()
    );
    Ok(())
}

fn write_json(p: &Path, r: &Report) -> anyhow::Result<()> {
    if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    std::fs::write(p, serde_json::to_string_pretty(r)? + "\n")
        .with_context(|| format!("writing {}", p.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_cues_learned_on_other_tables_find_what_lies_on_what() {
        let gnet = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/gnet.safetensors");
        let pairs = invigorate_gnet::GNet::load(&gnet).unwrap().pairs;
        let a = RelateSimArgs {
            scenes: 30,
            seed: 1,
            gnet,
            depth_weights: PathBuf::from("trained here"),
            json: None,
            relation_samples: None,
        };
        let depth = train(150, 2, 1).unwrap();
        let r = evaluate(&a, &pairs, &depth).unwrap();
        assert!(
            r.all_none.related_pairs >= 30,
            "{}",
            r.all_none.related_pairs
        );
        assert_eq!(r.all_none.related_recall, 0.0);
        // Depth carries what the boxes alone cannot: the learned cues find more related pairs than
        // the geometry-only model, say "related" mostly where it is, and beat answering "none".
        let (d, g) = (&r.depth_pair_model, &r.geometry_only);
        assert!(
            d.related_recall >= 0.5 && d.related_recall > g.related_recall,
            "{d:?} vs {g:?}"
        );
        assert!(d.related_precision >= 0.6, "{d:?}");
        assert!(d.pairwise_accuracy > r.all_none.pairwise_accuracy, "{d:?}");
        // The relation samples come from this run's held-out scores, by the pairs' true relation.
        let out =
            std::env::temp_dir().join(format!("relation-samples-{}.json", std::process::id()));
        let b = RelateSimArgs {
            depth_weights: PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../weights/rnet-depth.safetensors"),
            ..a.clone()
        };
        write_relation_samples(&out, &r, &b, &depth).unwrap();
        let f: invigorate::defaults::RelationSamplesFile =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(f.relation.parent.len(), r.samples[0].len());
        assert_eq!(f.relation.child.len(), r.samples[1].len());
        assert!(f.relation.none.len() <= MAX_NONE_SAMPLES && !f.relation.none.is_empty());
        assert!(f.source.contains("R-Net's depth half"), "{}", f.source);
        // Where a pair is truly related the depth half mostly says so: the parents' mean parent score
        // beats their mean "none".
        let mean = |v: &[[f64; 3]], k: usize| v.iter().map(|x| x[k]).sum::<f64>() / v.len() as f64;
        assert!(mean(&f.relation.parent, 0) > mean(&f.relation.parent, 2));
        let _ = std::fs::remove_file(&out);
        // Weights trained on the evaluated tables' seed are refused.
        let same = RelateSimArgs { seed: 2, ..a };
        let e = evaluate(&same, &pairs, &depth).err().unwrap().to_string();
        assert!(e.contains("trained on tables of seed 2"), "{e}");
    }
}
