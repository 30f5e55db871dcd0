//! `invigorate grasp eval`: grasps fitted to the simulator's rendered point clouds, judged against
//! the objects' true boxes (not the points the grasp saw): a grasp holds when the object lies across
//! the pads' strip and fits inside the opening there, the pads' height band meets the object's
//! height, neither finger's volume enters any object's box or the table, and no other object stands
//! between the fingers.

use std::path::PathBuf;

use anyhow::Context;
use invigorate_sim::camera::Camera;
use invigorate_sim::scene::{Scene, SceneObject};
use invigorate_vision::grasp::{self, Grasp, Gripper, Plane};
use plotters::prelude::*;
use rand::SeedableRng;

#[derive(clap::Subcommand)]
pub enum GraspCmd {
    /// Grasp quality on simulated tables: the share of unblocked objects whose grasp holds.
    Eval {
        #[arg(long, default_value_t = 100)]
        scenes: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Draw the first scene's grasps on its render.
        #[arg(long)]
        png: Option<PathBuf>,
        #[arg(long)]
        json: Option<PathBuf>,
        /// Also time the grasp of every unblocked object (median ms per grasp).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Override the gripper's `hidden_depth` (metres; to choose it on other seeds than reported).
        #[arg(long)]
        hidden_depth: Option<f64>,
    },
}

/// Why a grasp does not hold, by the objects' true boxes.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Judged {
    Holds,
    /// The pads' strip misses the object, or the object is wider than the opening there.
    NotBetweenPads,
    /// The pads' height band does not meet the object.
    TooHighOrLow,
    /// A finger's volume enters an object's box (this one or a neighbour) or the table, or another
    /// object stands between the fingers.
    Collides,
}

fn inside(o: &SceneObject, p: [f64; 3]) -> bool {
    let (lo, hi) = (o.min(), o.max());
    (0..3).all(|k| p[k] > lo[k] && p[k] < hi[k])
}

/// The grasp against the true boxes; `g` the gripper it was fitted for.
pub fn judge(scene: &Scene, k: usize, grasp: &Grasp, g: &Gripper) -> Judged {
    let o = &scene.objects[k];
    let (c, s) = (grasp.yaw.cos(), grasp.yaw.sin());
    let at = |a: f64, b: f64, h: f64| {
        [
            grasp.position[0] + a * c - b * s,
            grasp.position[1] + a * s + b * c,
            grasp.position[2] + h,
        ]
    };
    let bottom = -g.pad_height / 2.0;
    // The object's extent along the closing axis inside the pads' strip and band, sampled at 2 mm.
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    let n = 60;
    for i in 0..=n {
        let a = -0.1 + 0.2 * i as f64 / n as f64;
        for j in 0..=4 {
            let b = -g.pad_length / 2.0 + g.pad_length * j as f64 / 4.0;
            for l in 0..=6 {
                let h = bottom + g.pad_height * l as f64 / 6.0;
                if inside(o, at(a, b, h)) {
                    lo = lo.min(a);
                    hi = hi.max(a);
                }
            }
        }
    }
    if lo > hi {
        // Nothing of the object between the pads: too high or low when it is under the strip.
        let under = (0..=4).any(|j| {
            let b = -g.pad_length / 2.0 + g.pad_length * j as f64 / 4.0;
            let p = at(0.0, b, 0.0);
            p[0] > o.min()[0] && p[0] < o.max()[0] && p[1] > o.min()[1] && p[1] < o.max()[1]
        });
        return if under {
            Judged::TooHighOrLow
        } else {
            Judged::NotBetweenPads
        };
    }
    if lo < -grasp.width / 2.0 || hi > grasp.width / 2.0 {
        return Judged::NotBetweenPads;
    }
    // Finger volumes, sampled at about 3 mm.
    let table = scene.table.height;
    for side in [-1.0, 1.0] {
        for i in 0..=4 {
            let a = side * (grasp.width / 2.0 + g.finger_thickness * i as f64 / 4.0);
            for j in 0..=6 {
                let b = -g.pad_length / 2.0 + g.pad_length * j as f64 / 6.0;
                for l in 0..=40 {
                    let h = bottom + g.body_height * l as f64 / 40.0;
                    let p = at(a, b, h);
                    if p[2] < table || scene.objects.iter().any(|x| inside(x, p)) {
                        return Judged::Collides;
                    }
                }
            }
        }
    }
    // Between the fingers, up to the gripper's body: no other object (closing would take or push it).
    for i in 0..=20 {
        let a = -grasp.width / 2.0 + grasp.width * i as f64 / 20.0;
        for j in 0..=6 {
            let b = -g.pad_length / 2.0 + g.pad_length * j as f64 / 6.0;
            for l in 0..=40 {
                let h = bottom + g.body_height * l as f64 / 40.0;
                let p = at(a, b, h);
                if scene
                    .objects
                    .iter()
                    .enumerate()
                    .any(|(x, o)| x != k && inside(o, p))
                {
                    return Judged::Collides;
                }
            }
        }
    }
    Judged::Holds
}

#[derive(Default, serde::Serialize)]
struct Tally {
    objects: usize,
    holds: usize,
    no_grasp: usize,
    not_between_pads: usize,
    too_high_or_low: usize,
    collides: usize,
    /// Objects whose narrowest footprint side is wider than the gripper opens (no grasp can hold them).
    wider_than_the_gripper: usize,
}

pub fn run(cmd: GraspCmd) -> anyhow::Result<()> {
    let GraspCmd::Eval {
        scenes,
        seed,
        png,
        json,
        repeats,
        hidden_depth,
    } = cmd;
    let cfg = invigorate::defaults::sim_config(None)?;
    let camera = Camera::new(&cfg.camera);
    let table = Plane::level(cfg.table.height);
    let mut g = Gripper::default();
    if let Some(d) = hidden_depth {
        anyhow::ensure!(
            (0.0..=0.2).contains(&d),
            "--hidden-depth {d}: expected metres in 0..0.2"
        );
        g.hidden_depth = d;
    }
    let eye = Some(cfg.camera.position);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut unblocked, mut blocked) = (Tally::default(), Tally::default());
    let mut times = vec![];
    let mut reasons: std::collections::BTreeMap<String, usize> = Default::default();
    for si in 0..scenes {
        let n = rand::Rng::gen_range(&mut rng, cfg.scene.min_objects..=cfg.scene.max_objects);
        let scene = Scene::generate(&mut rng, &cfg.table, n, cfg.scene.stack_rate);
        let render = camera.render(&scene);
        let clouds: Vec<Vec<[f64; 3]>> = (0..scene.objects.len())
            .map(|k| {
                camera
                    .point_cloud(&render, k)
                    .into_iter()
                    .map(|p| p.map(f64::from))
                    .collect()
            })
            .collect();
        let mut drawn = vec![];
        for (k, o) in scene.objects.iter().enumerate() {
            let others: Vec<[f64; 3]> = clouds
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != k)
                .flat_map(|(_, c)| c.iter().copied())
                .collect();
            let is_blocked = !scene.resting_on(o.id).is_empty();
            let t = if is_blocked {
                &mut blocked
            } else {
                &mut unblocked
            };
            t.objects += 1;
            if o.size[0].min(o.size[1]) > g.max_width {
                t.wider_than_the_gripper += 1;
            }
            let fitted = grasp::plan_grasp(&clouds[k], &others, &table, &g, eye);
            if !is_blocked {
                for _ in 0..repeats {
                    let t0 = std::time::Instant::now();
                    std::hint::black_box(
                        grasp::plan_grasp(&clouds[k], &others, &table, &g, eye).ok(),
                    );
                    times.push(t0.elapsed().as_secs_f64() * 1e3);
                }
            }
            match fitted {
                Err(e) => {
                    t.no_grasp += 1;
                    let kind = match e {
                        grasp::NoGrasp::NoPoints => "no points above the table",
                        grasp::NoGrasp::TooWide(..) => "wider than the gripper opens",
                        grasp::NoGrasp::Blocked => "every grasp puts a finger on something",
                    };
                    *reasons
                        .entry(format!(
                            "{}{}: {kind}",
                            if is_blocked { "blocked " } else { "" },
                            o.category
                        ))
                        .or_default() += 1;
                }
                Ok(gr) => {
                    let j = judge(&scene, k, &gr, &g);
                    match j {
                        Judged::Holds => t.holds += 1,
                        Judged::NotBetweenPads => t.not_between_pads += 1,
                        Judged::TooHighOrLow => t.too_high_or_low += 1,
                        Judged::Collides => t.collides += 1,
                    }
                    if j != Judged::Holds {
                        *reasons
                            .entry(format!(
                                "{}{}: {j:?}",
                                if is_blocked { "blocked " } else { "" },
                                o.category
                            ))
                            .or_default() += 1;
                    }
                    drawn.push((gr, j));
                }
            }
        }
        if si == 0 {
            if let Some(path) = &png {
                draw(&camera, &render, &drawn, &g, path)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                println!("wrote {}", path.display());
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let share = |t: &Tally| t.holds as f64 / t.objects.max(1) as f64;
    println!("grasps on {scenes} simulated tables (seed {seed}), judged against the true boxes:\n");
    println!("| objects | count | holds | no grasp | not between the pads | too high or low | collides | wider than the gripper opens |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, t) in [("unblocked", &unblocked), ("something on them", &blocked)] {
        println!(
            "| {name} | {} | {} ({:.1}%) | {} | {} | {} | {} | {} |",
            t.objects,
            t.holds,
            100.0 * share(t),
            t.no_grasp,
            t.not_between_pads,
            t.too_high_or_low,
            t.collides,
            t.wider_than_the_gripper
        );
    }
    let median = times.get(times.len() / 2).copied().unwrap_or(f64::NAN);
    println!("\nmedian {median:.3} ms per grasp ({} timed)", times.len());
    let graspable = unblocked.objects - unblocked.wider_than_the_gripper;
    println!(
        "unblocked and no wider than the gripper opens: {} of {graspable} hold ({:.1}%)",
        unblocked.holds,
        100.0 * unblocked.holds as f64 / graspable.max(1) as f64
    );
    println!("\nwhat did not hold, by category (\"blocked\": something on them): {reasons:?}");
    if let Some(path) = json {
        let v = serde_json::json!({
            "scenes": scenes, "seed": seed, "unblocked": unblocked, "blocked": blocked,
            "unblocked_hold_share": share(&unblocked),
            "unblocked_graspable_hold_share": unblocked.holds as f64 / graspable.max(1) as f64,
            "median_ms_per_grasp": median,
            "not_holding": reasons,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&v)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The render (one colour per object) with each grasp's pads: green where it holds, red otherwise.
fn draw(
    camera: &Camera,
    render: &invigorate_sim::camera::Render,
    grasps: &[(Grasp, Judged)],
    g: &Gripper,
    out: &std::path::Path,
) -> Result<(), Box<dyn std::error::Error>> {
    // At the camera's resolution: each render pixel a block of 1 / render_scale pixels.
    let s = camera.config().render_scale;
    let (w, h) = (camera.config().width, camera.config().height);
    let block = (1.0 / s).round().max(1.0) as i32;
    let root = BitMapBackend::new(out, (w, h)).into_drawing_area();
    root.fill(&RGBColor(235, 235, 235))?;
    for py in 0..render.height {
        for px in 0..render.width {
            let id = render.ids[py * render.width + px];
            if id != u16::MAX {
                let c = Palette99::pick(id as usize).mix(0.55).filled();
                let (x, y) = (px as i32 * block, py as i32 * block);
                root.draw(&Rectangle::new([(x, y), (x + block, y + block)], c))?;
            }
        }
    }
    let to_px = |p: [f64; 3]| camera.project(p).map(|(u, v, _)| (u as i32, v as i32));
    for (gr, j) in grasps {
        let colour = if *j == Judged::Holds { GREEN } else { RED };
        let (c, sn) = (gr.yaw.cos(), gr.yaw.sin());
        for side in [-1.0, 1.0] {
            let corners: Vec<(i32, i32)> = [
                (0.0, -1.0),
                (1.0, -1.0),
                (1.0, 1.0),
                (0.0, 1.0),
                (0.0, -1.0),
            ]
            .iter()
            .filter_map(|&(t, b)| {
                let a = side * (gr.width / 2.0 + g.finger_thickness * t);
                let bb = b * g.pad_length / 2.0;
                to_px([
                    gr.position[0] + a * c - bb * sn,
                    gr.position[1] + a * sn + bb * c,
                    gr.position[2],
                ])
            })
            .collect();
            root.draw(&PathElement::new(corners, colour.stroke_width(2)))?;
        }
        let ends: Vec<(i32, i32)> = [-1.0, 1.0]
            .iter()
            .filter_map(|&e| {
                let a = e * gr.width / 2.0;
                to_px([
                    gr.position[0] + a * c,
                    gr.position[1] + a * sn,
                    gr.position[2],
                ])
            })
            .collect();
        root.draw(&PathElement::new(ends, colour.stroke_width(1)))?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn object(id: u32, category: &str, x: f64, y: f64, z: f64, size: [f64; 3]) -> SceneObject {
        SceneObject {
            id,
            category: category.into(),
            colour: "red".into(),
            x,
            y,
            z,
            size,
            rests_on: vec![],
        }
    }

    /// A cup whose near half a box in front hides from the head camera (the simulator's ray caster
    /// renders both): the cup goes on under what hides it, and the grasp holds all of it.
    #[test]
    fn a_cup_half_hidden_behind_a_box_is_held_whole() {
        let cfg = invigorate::defaults::sim_config(None).unwrap();
        let camera = Camera::new(&cfg.camera);
        let z = cfg.table.height;
        let scene = Scene {
            table: cfg.table.clone(),
            objects: vec![
                object(1, "cup", 0.80, 0.0, z, [0.08, 0.08, 0.09]),
                // In front of the cup (towards the camera), as wide, taller than it.
                object(2, "box", 0.725, 0.0, z, [0.05, 0.12, 0.13]),
            ],
        };
        let render = camera.render(&scene);
        let cloud = |k| -> Vec<[f64; 3]> {
            camera
                .point_cloud(&render, k)
                .into_iter()
                .map(|p| p.map(f64::from))
                .collect()
        };
        let (cup, others) = (cloud(0), cloud(1));
        // What the camera sees of the cup: its far part only.
        let seen_x = cup.iter().map(|p| p[0]).fold(f64::MAX, f64::min);
        assert!(seen_x > 0.80, "the near half is seen from x = {seen_x}");
        let g = Gripper::default();
        let table = Plane::level(z);
        let grasp =
            grasp::plan_grasp(&cup, &others, &table, &g, Some(cfg.camera.position)).unwrap();
        assert_eq!(judge(&scene, 0, &grasp, &g), Judged::Holds, "{grasp:?}");
        // The pads' centre is nearer the cup's true middle than the part seen is.
        let seen_mid = cup.iter().map(|p| p[0]).sum::<f64>() / cup.len() as f64;
        assert!(
            (grasp.position[0] - 0.80).abs() < (seen_mid - 0.80).abs(),
            "{grasp:?}, seen middle x {seen_mid}"
        );
    }
}
