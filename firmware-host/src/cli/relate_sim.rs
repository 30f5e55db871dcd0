//! `invigorate relate sim`: what lies on what from the depth, on the simulator's rendered tables with
//! their true graphs. The appliance's point-cloud stacking rule (the relation source it boots with)
//! reads the render's cloud (the objects' surfaces and the table plane) and each visible object's box
//! (its visible pixels: a perfect detector); against the all-"none" answer, G-Net's geometry-only
//! pair model (trained on the photos' boxes, no depth), and the depth pair model: the pair network
//! with the depth cues beside the geometry (heights of each box's and the overlap's points), trained on
//! the tables of another seed. R-Net's image half is not in it: the render has no photo.

use std::path::{Path, PathBuf};

use anyhow::Context;
use invigorate_gnet::data::Rel;
use invigorate_gnet::relate::{figures, Figures};
use invigorate_sim::camera::Camera;
use invigorate_sim::scene::Scene;
use rand::{Rng, SeedableRng};

#[derive(clap::Args)]
pub struct RelateSimArgs {
    #[arg(long, default_value_t = 100)]
    scenes: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// G-Net's weights, for its geometry-only pair model.
    #[arg(long, default_value = "weights/gnet.safetensors")]
    gnet: PathBuf,
    /// The depth pair model is trained on this many tables of `--train-seed`.
    #[arg(long, default_value_t = 300)]
    train_scenes: usize,
    #[arg(long, default_value_t = 2)]
    train_seed: u64,
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Metres a depth cue is measured in.
const DEPTH_SCALE: f64 = 0.05;
pub const DEPTH_CUES: usize = 8;

/// Height cues of one box or overlap: median and 90th percentile of its points' heights.
#[derive(Clone, Copy)]
struct Heights {
    median: f64,
    top: f64,
}

/// The depth cues of the ordered pair (a, b): how their heights and their overlap's compare.
fn depth_cues(
    a: Option<Heights>,
    b: Option<Heights>,
    overlap: Option<Heights>,
) -> [f32; DEPTH_CUES] {
    let (Some(a), Some(b)) = (a, b) else {
        return [0.0; DEPTH_CUES];
    };
    let d = |x: f64| (x / DEPTH_SCALE).clamp(-10.0, 10.0) as f32;
    let mut c = [0.0; DEPTH_CUES];
    c[0] = d(b.median - a.median);
    c[1] = d(b.top - a.top);
    if let Some(o) = overlap {
        c[2] = 1.0;
        c[3] = d(o.median - a.median);
        c[4] = d(o.median - b.median);
        c[5] = d(o.top - a.top);
        c[6] = d(o.top - b.top);
        c[7] = d((o.median - a.median).abs() - (o.median - b.median).abs());
    }
    c
}

/// One rendered table as the relation models see it.
struct Table {
    boxes: Vec<[f64; 4]>,
    /// Per ordered pair `[i * n + j]`: geometry and depth cues.
    rows: Vec<Vec<f32>>,
    truth: Vec<Rel>,
    /// The stacking rule's relation per ordered pair.
    rule: Vec<Rel>,
    unseen: usize,
    objects: usize,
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
}

fn percentile(mut v: Vec<f64>, q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[((v.len() - 1) as f64 * q).round() as usize])
}

fn render_table(cfg: &invigorate_sim::SimConfig, camera: &Camera, scene: &Scene) -> Table {
    let s = cfg.camera.render_scale;
    let eye = cfg.camera.position;
    let image = (cfg.camera.width, cfg.camera.height);
    let render = camera.render(scene);
    let (w, h) = (render.width, render.height);
    // The view's cloud: each pixel's object surface, or the table plane under the ray.
    let mut cloud: Vec<(f64, f64, f64)> = vec![];
    let mut bbox = vec![[f64::MAX, f64::MAX, f64::MIN, f64::MIN]; scene.objects.len()];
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
            cloud.push((u, v, eye[2] + t * d[2]));
        }
    }
    let seen: Vec<usize> = (0..scene.objects.len())
        .filter(|&k| bbox[k][2] > bbox[k][0])
        .collect();
    let boxes: Vec<[f64; 4]> = seen.iter().map(|&k| bbox[k]).collect();
    let inside = |b: [f64; 4]| -> Vec<f64> {
        cloud
            .iter()
            .filter(|(u, v, _)| *u >= b[0] && *u < b[2] && *v >= b[1] && *v < b[3])
            .map(|p| p.2)
            .collect()
    };
    let cues_in = |b: [f64; 4]| {
        let z = inside(b);
        Some(Heights {
            median: percentile(z.clone(), 0.5)?,
            top: percentile(z, 0.9)?,
        })
    };
    let per_box: Vec<Option<Heights>> = boxes.iter().map(|&b| cues_in(b)).collect();
    // As the appliance reads a box: the median height of the cloud's points inside it.
    let height_in = |b: [f64; 4]| percentile(inside(b), 0.5);
    let heights: Vec<Option<f64>> = per_box.iter().map(|c| c.map(|c| c.median)).collect();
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
    let mut rows = vec![];
    let mut truth_of = vec![];
    for i in 0..n {
        for j in 0..n {
            let overlap =
                invigorate_vision::stacking::intersection(&boxes[i], &boxes[j]).and_then(cues_in);
            let mut row = invigorate_gnet::pairs::pair_features(boxes[i], boxes[j], image).to_vec();
            row.extend(depth_cues(per_box[i], per_box[j], overlap));
            rows.push(row);
            truth_of.push(if i == j {
                Rel::None
            } else {
                truth(scene, id(i), id(j))
            });
        }
    }
    Table {
        boxes,
        rows,
        truth: truth_of,
        rule,
        unseen: scene.objects.len() - n,
        objects: scene.objects.len(),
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

/// The figures of every relation source on `a.scenes` tables of `a.seed`, the depth pair model
/// trained on `a.train_scenes` tables of `a.train_seed`.
fn evaluate(
    a: &RelateSimArgs,
    pairs: &invigorate_gnet::pairs::PairModel,
) -> anyhow::Result<Report> {
    anyhow::ensure!(
        a.train_seed != a.seed,
        "--train-seed {} is the evaluated --seed: the depth pair model must not see these tables",
        a.seed
    );
    let cfg = invigorate::defaults::sim_config(None)?;
    let camera = Camera::new(&cfg.camera);
    let image = (cfg.camera.width, cfg.camera.height);
    let t0 = std::time::Instant::now();
    let train = tables(&cfg, &camera, a.train_scenes, a.train_seed);
    let (mut xs, mut ys) = (vec![], vec![]);
    for t in &train {
        let n = t.boxes.len();
        for k in 0..n * n {
            if k / n != k % n {
                xs.push(t.rows[k].clone());
                ys.push(invigorate_gnet::pairs::class(t.truth[k]));
            }
        }
    }
    let depth = invigorate_gnet::pairs::fit_mlp(
        &xs,
        &ys,
        invigorate_gnet::pairs::FEATURES + DEPTH_CUES,
        1,
    )?;
    let trained_s = t0.elapsed().as_secs_f64();
    let test = tables(&cfg, &camera, a.scenes, a.seed);
    let (mut none, mut geometry, mut rule, mut learned) = (vec![], vec![], vec![], vec![]);
    let (mut objects, mut unseen) = (0, 0);
    for t in &test {
        objects += t.objects;
        unseen += t.unseen;
        let n = t.boxes.len();
        let geo = pairs.relations(&t.boxes, image)?;
        let swapped: Vec<usize> = (0..n * n).map(|k| (k % n) * n + k / n).collect();
        let dep = depth.symmetric(&t.rows, &swapped)?;
        for k in 0..n * n {
            if k / n == k % n {
                continue;
            }
            let truth = t.truth[k];
            none.push((truth, Rel::None));
            rule.push((truth, t.rule[k]));
            geometry.push((truth, from_pairs(&geo[k])));
            learned.push((truth, from_pairs(&dep[k])));
        }
    }
    Ok(Report {
        how: format!(
            "the simulator's tables rendered by the head camera; boxes from each object's visible \
             pixels; every ordered pair of visible objects against the true graph; the depth pair \
             model trained on {} tables of seed {} ({} ordered pairs, {trained_s:.1} s)",
            a.train_scenes,
            a.train_seed,
            xs.len()
        ),
        scenes: a.scenes,
        seed: a.seed,
        objects,
        objects_unseen: unseen,
        all_none: figures(&none),
        geometry_only: figures(&geometry),
        stacking_rule: figures(&rule),
        depth_pair_model: figures(&learned),
    })
}

pub fn run(a: RelateSimArgs) -> anyhow::Result<()> {
    let pairs = invigorate_gnet::GNet::load(&a.gnet)
        .with_context(|| format!("G-Net weights {}", a.gnet.display()))?
        .pairs;
    let report = evaluate(&a, &pairs)?;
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
            "depth pair model (geometry + depth cues, trained on other tables)",
            &report.depth_pair_model,
        ),
    ] {
        println!(
            "| {name} | {} | {} | {:.3} | {:.3} | {:.3} |",
            f.pairs, f.related_pairs, f.pairwise_accuracy, f.related_recall, f.related_precision
        );
    }
    if let Some(p) = &a.json {
        write_json(p, &report)?;
    }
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
    fn the_overlap_showing_the_upper_object_is_what_the_cues_say() {
        let low = Heights {
            median: 0.75,
            top: 0.78,
        };
        let high = Heights {
            median: 0.82,
            top: 0.85,
        };
        // b lies on a: the overlap shows b's height.
        let c = depth_cues(Some(low), Some(high), Some(high));
        assert_eq!(c[2], 1.0);
        assert!((c[0] - 0.07 / DEPTH_SCALE as f32).abs() < 1e-5, "{c:?}");
        assert!(c[7] > 0.0 && c[4].abs() < 1e-6, "{c:?}");
        // Apart: no overlap cues; missing heights: nothing at all.
        assert_eq!(depth_cues(Some(low), Some(high), None)[2..], [0.0; 6]);
        assert_eq!(depth_cues(None, Some(high), Some(high)), [0.0; DEPTH_CUES]);
    }

    #[test]
    fn depth_cues_learned_on_other_tables_find_what_lies_on_what() {
        let gnet = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/gnet.safetensors");
        let pairs = invigorate_gnet::GNet::load(&gnet).unwrap().pairs;
        let a = RelateSimArgs {
            scenes: 30,
            seed: 1,
            gnet,
            train_scenes: 150,
            train_seed: 2,
            json: None,
        };
        let r = evaluate(&a, &pairs).unwrap();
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
        // The same seed is refused for training.
        let same = RelateSimArgs { train_seed: 1, ..a };
        assert!(run(same).is_err());
    }
}
