//! `invigorate grasp eval`: grasps fitted to the simulator's rendered point clouds, judged against
//! the objects' true boxes (not the points the grasp saw): a grasp holds when the object lies across
//! the pads' strip and fits inside the opening there, the pads' height band meets the object's
//! height, neither finger's volume enters any object's box or the table, and no other object stands
//! between the fingers.

use std::path::PathBuf;

use anyhow::Context;
use invigorate::appliance::real_perception::{every_second_pixel, fit_grasps_with, Segmentation};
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

/// Whether any top-down grasp holds the object by `judge` (the true boxes): the pads' centre on a
/// 1 cm grid over its footprint, yaw in 15 degree steps, the opening from 0.1 m down in 1 cm steps,
/// the pads' height at five levels from the table up to the object's top. An object walled in by
/// neighbours closer than a finger, or under another's overhang, has none: no planner could hold it.
pub fn some_grasp_holds(scene: &Scene, k: usize, g: &Gripper) -> bool {
    let o = &scene.objects[k];
    let (lo, hi) = (o.min(), o.max());
    let table = scene.table.height;
    let steps = |a: f64, b: f64, d: f64| {
        let n = ((b - a) / d).floor().max(0.0) as usize;
        (0..=n).map(move |i| a + (b - a) * (i as f64 + 0.5) / (n + 1) as f64)
    };
    let low = table + g.table_clearance + g.pad_height / 2.0;
    let heights: Vec<f64> = (0..5)
        .map(|i| low + (o.top() - low).max(0.0) * i as f64 / 4.0)
        .collect();
    for yaw in (0..12).map(|i| (i as f64 * 15.0).to_radians()) {
        for x in steps(lo[0], hi[0], 0.01) {
            for y in steps(lo[1], hi[1], 0.01) {
                for &z in &heights {
                    for width in (2..=10).rev().map(|w| w as f64 / 100.0) {
                        let grasp = Grasp {
                            position: [x, y, z],
                            yaw,
                            width,
                            held: 0,
                            held_share: 0.0,
                        };
                        if judge(scene, k, &grasp, g) == Judged::Holds {
                            return true;
                        }
                    }
                }
            }
        }
    }
    false
}

#[derive(Default, serde::Serialize)]
struct Tally {
    objects: usize,
    holds: usize,
    no_grasp: usize,
    not_between_pads: usize,
    too_high_or_low: usize,
    collides: usize,
    /// Objects whose narrowest footprint side is wider than the gripper opens (the judge may still
    /// find one held across a corner).
    wider_than_the_gripper: usize,
    /// Holds among the objects no wider than the gripper opens: the headline share's numerator.
    graspable_holds: usize,
    /// Of the objects no wider than the gripper whose grasp did not hold, those no grasp holds at all
    /// (`some_grasp_holds`): walled in by neighbours or under another's overhang.
    no_grasp_holds: usize,
}

/// Whether the object's narrowest footprint side is within the gripper's opening (the headline
/// share's objects).
fn fits(o: &SceneObject, g: &Gripper) -> bool {
    o.size[0].min(o.size[1]) <= g.max_width
}

/// The appliance's grasp as the judge reads it (the points it held are not the judge's business).
fn as_grasp(p: &invigorate_msg::GraspPose) -> Grasp {
    Grasp {
        position: p.position,
        yaw: p.yaw,
        width: p.width,
        held: 0,
        held_share: 0.0,
    }
}

impl Tally {
    /// The table's cells from the count to the collisions.
    fn columns(&self) -> String {
        format!(
            "{} | {} ({:.1}%) | {} | {} | {} | {}",
            self.objects,
            self.holds,
            100.0 * self.holds as f64 / self.objects.max(1) as f64,
            self.no_grasp,
            self.not_between_pads,
            self.too_high_or_low,
            self.collides
        )
    }

    /// One judged grasp; `graspable`: the object is no wider than the gripper opens.
    fn count(&mut self, j: &Judged, graspable: bool) {
        match j {
            Judged::Holds => {
                self.holds += 1;
                self.graspable_holds += usize::from(graspable);
            }
            Judged::NotBetweenPads => self.not_between_pads += 1,
            Judged::TooHighOrLow => self.too_high_or_low += 1,
            Judged::Collides => self.collides += 1,
        }
    }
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
    // Through the appliance's own path: the view's cloud and each visible object's box.
    let mut through = [(); 2].map(|_| (Tally::default(), Tally::default()));
    let mut view_times: Vec<(f64, f64)> = vec![];
    let mut table_times: Vec<f64> = vec![];
    let mut through_reasons: [std::collections::BTreeMap<String, usize>; 2] = Default::default();
    let cuts = [Segmentation::Surface, Segmentation::BoxOnly];
    let image = (cfg.camera.width, cfg.camera.height);
    // The head camera's cloud at its own resolution, as the Fetch's driver sends it (the per-object
    // clouds above come from the simulator's half-resolution render).
    let mut full_cfg = cfg.clone();
    full_cfg.camera.render_scale = 1.0;
    let full_camera = Camera::new(&full_cfg.camera);
    let mut times = vec![];
    let mut reasons: std::collections::BTreeMap<String, usize> = Default::default();
    // Every unblocked object no wider than the gripper whose grasp does not hold (own cloud): the
    // headline figure's misses, each with its box and grasp, for whoever looks next.
    let mut failures: Vec<serde_json::Value> = vec![];
    // The same through the appliance's surface cut (scene, object, why).
    let mut through_failures: Vec<serde_json::Value> = vec![];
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
        let full = full_camera.render(&scene);
        let (view, bbox) =
            super::relate_sim::view_cloud(&full_cfg, &full_camera, &full, scene.objects.len());
        let seen: Vec<usize> = (0..scene.objects.len())
            .filter(|&k| bbox[k][2] > bbox[k][0])
            .collect();
        // Asked only of the misses: a grasp that holds shows that one does.
        let mut memo: Vec<Option<bool>> = vec![None; scene.objects.len()];
        let mut holdable =
            |k: usize| *memo[k].get_or_insert_with(|| some_grasp_holds(&scene, k, &g));
        let boxes: Vec<[f64; 4]> = seen.iter().map(|&k| bbox[k]).collect();
        for ((cut, tallies), why) in cuts
            .iter()
            .zip(through.iter_mut())
            .zip(&mut through_reasons)
        {
            let fitted = fit_grasps_with(&view, &boxes, image, eye, *cut);
            // Each view timed once (with any --repeats): a view's fit is tens of grasps already.
            if *cut == Segmentation::Surface && !boxes.is_empty() {
                for _ in 0..repeats.min(1) {
                    let t0 = std::time::Instant::now();
                    std::hint::black_box(fit_grasps_with(&view, &boxes, image, eye, *cut));
                    let ms = t0.elapsed().as_secs_f64() * 1e3;
                    view_times.push((ms, ms / boxes.len() as f64));
                    // Its first step alone: the table fitted to every second pixel's point.
                    let pts: Vec<[f64; 3]> =
                        every_second_pixel(&view).2.into_iter().flatten().collect();
                    let t0 = std::time::Instant::now();
                    std::hint::black_box(grasp::fit_table(&pts, 0.01));
                    table_times.push(t0.elapsed().as_secs_f64() * 1e3);
                }
            }
            for (k, o) in scene.objects.iter().enumerate() {
                let is_blocked = !scene.resting_on(o.id).is_empty();
                let graspable = fits(o, &g);
                let mut note = |what: String| {
                    if !is_blocked {
                        if graspable && *cut == Segmentation::Surface {
                            through_failures.push(serde_json::json!({
                                "scene": si, "object": k, "category": o.category, "why": what,
                            }));
                        }
                        *why.entry(format!("{}: {what}", o.category)).or_default() += 1;
                    }
                };
                let t = if !is_blocked {
                    &mut tallies.0
                } else {
                    &mut tallies.1
                };
                t.objects += 1;
                if !graspable {
                    t.wider_than_the_gripper += 1;
                }
                let fit = seen.iter().position(|&s| s == k).map(|i| &fitted[i]);
                let missed = match fit.and_then(|f| f.grasp.as_ref()) {
                    None => {
                        t.no_grasp += 1;
                        Some(match fit.and_then(|f| f.no_grasp.as_ref()) {
                            Some(grasp::NoGrasp::TooWide(..)) => {
                                "wider than the gripper opens".into()
                            }
                            Some(why) => why.to_string(),
                            None if fit.is_some() => {
                                "no points of the object above the table".into()
                            }
                            None => "not seen".into(),
                        })
                    }
                    Some(pose) => {
                        let j = judge(&scene, k, &as_grasp(pose), &g);
                        t.count(&j, graspable);
                        (j != Judged::Holds).then(|| format!("{j:?}"))
                    }
                };
                if let Some(what) = missed {
                    note(what);
                    if !is_blocked && graspable && !holdable(k) {
                        t.no_grasp_holds += 1;
                    }
                }
            }
        }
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
            let graspable = fits(o, &g);
            if !graspable {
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
            let failure = |why: String, grasp: Option<&Grasp>, holdable: bool| {
                // What stands within a gripper's reach of the object's footprint (gaps along x
                // and y; negative: the footprints overlap there), to read the failure by.
                let near: Vec<serde_json::Value> = scene
                    .objects
                    .iter()
                    .filter(|n| n.id != o.id)
                    .filter_map(|n| {
                        let gap = |a: usize| (n.min()[a] - o.max()[a]).max(o.min()[a] - n.max()[a]);
                        let (gx, gy) = (gap(0), gap(1));
                        (gx.max(gy) < g.max_width).then(|| {
                            serde_json::json!({
                                "category": n.category, "centre": [n.x, n.y, n.z], "size": n.size,
                                "gap": [gx, gy], "on": n.rests_on.contains(&o.id),
                            })
                        })
                    })
                    .collect();
                serde_json::json!({
                    "some_grasp_holds": holdable,
                    "scene": si, "object": k, "category": o.category, "why": why,
                    "centre": [o.x, o.y, o.z], "size": o.size, "points": clouds[k].len(),
                    "near": near,
                    "grasp": grasp.map(|g| serde_json::json!({
                        "position": g.position, "yaw": g.yaw, "width": g.width, "held": g.held,
                    })),
                })
            };
            match fitted {
                Err(e) => {
                    if !is_blocked && graspable {
                        let h = holdable(k);
                        t.no_grasp_holds += usize::from(!h);
                        failures.push(failure(e.to_string(), None, h));
                    }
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
                    t.count(&j, graspable);
                    if j != Judged::Holds && !is_blocked && graspable {
                        let h = holdable(k);
                        t.no_grasp_holds += usize::from(!h);
                        failures.push(failure(format!("{j:?}"), Some(&gr), h));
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
            "| {name} | {} | {} |",
            t.columns(),
            t.wider_than_the_gripper
        );
    }
    println!(
        "\nthrough the appliance (`fit_grasps`: the table fitted to the view's cloud, the head camera's {}x{}, \
         every second pixel of it; each visible object's box):\n",
        cfg.camera.width,
        cfg.camera.height
    );
    println!("| the object's points | objects | count | holds | no grasp | not between the pads | too high or low | collides | unblocked and no wider than the gripper opens: hold |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for (cut, (u, b)) in cuts.iter().zip(&through) {
        let name = match cut {
            Segmentation::Surface => "the surface filling the box",
            Segmentation::BoxOnly => "every point in the box",
        };
        for (which, t) in [("unblocked", u), ("something on them", b)] {
            let hold = if which == "unblocked" {
                let n = t.objects - t.wider_than_the_gripper;
                let m = n - t.no_grasp_holds;
                format!(
                    "{} of {n} ({:.1}%); of the {m} some grasp holds, {:.1}%",
                    t.graspable_holds,
                    100.0 * t.graspable_holds as f64 / n.max(1) as f64,
                    100.0 * t.graspable_holds as f64 / m.max(1) as f64
                )
            } else {
                String::new()
            };
            println!("| {name} | {which} | {} | {hold} |", t.columns());
        }
    }
    println!(
        "\nunblocked objects that did not hold through the appliance, the surface's points (those wider than the gripper too): {:?}",
        through_reasons[0]
    );
    let median_of = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let view_ms = median_of(view_times.iter().map(|t| t.0).collect());
    let view_ms_per_object = median_of(view_times.iter().map(|t| t.1).collect());
    println!(
        "the view through `fit_grasps` (table, surfaces, a grasp per visible object): median {view_ms:.2} ms per view, \
         {view_ms_per_object:.2} ms per object ({} views timed); of it the table fit {:.2} ms",
        view_times.len(),
        median_of(table_times)
    );
    let median = times.get(times.len() / 2).copied().unwrap_or(f64::NAN);
    println!("\nmedian {median:.3} ms per grasp ({} timed)", times.len());
    let graspable = unblocked.objects - unblocked.wider_than_the_gripper;
    let holdable = graspable - unblocked.no_grasp_holds;
    println!(
        "unblocked and no wider than the gripper opens: {} of {graspable} hold ({:.1}%); \
         of the {holdable} that some grasp holds by the judge, {:.1}%",
        unblocked.graspable_holds,
        100.0 * unblocked.graspable_holds as f64 / graspable.max(1) as f64,
        100.0 * unblocked.graspable_holds as f64 / holdable.max(1) as f64
    );
    println!("\nwhat did not hold, by category (\"blocked\": something on them): {reasons:?}");
    if let Some(path) = json {
        let v = serde_json::json!({
            "scenes": scenes, "seed": seed, "unblocked": unblocked, "blocked": blocked,
            "unblocked_hold_share": share(&unblocked),
            "unblocked_graspable_hold_share": unblocked.graspable_holds as f64 / graspable.max(1) as f64,
            "unblocked_holdable_hold_share": unblocked.graspable_holds as f64 / holdable.max(1) as f64,
            "median_ms_per_grasp": median,
            "median_ms_per_view_through_the_appliance": view_ms,
            "median_ms_per_object_through_the_appliance": view_ms_per_object,
            "not_holding": reasons,
            "unblocked_failures": failures,
            "through_the_appliance": {
                "surface": {"unblocked": &through[0].0, "blocked": &through[0].1, "not_holding": &through_reasons[0], "unblocked_failures": through_failures},
                "box_only": {"unblocked": &through[1].0, "blocked": &through[1].1, "not_holding": &through_reasons[1]},
            },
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

    /// The judge holds a box too wide for the gripper where the pads close across one of its
    /// corners, so the headline share counts holds among the objects no wider than the gripper only.
    #[test]
    fn a_wide_box_held_across_a_corner_holds_but_is_not_counted_as_graspable() {
        let cfg = invigorate::defaults::sim_config(None).unwrap();
        let z = cfg.table.height;
        let scene = Scene {
            table: cfg.table.clone(),
            objects: vec![object(1, "box", 0.70, 0.0, z, [0.12, 0.12, 0.05])],
        };
        let g = Gripper::default();
        // Along the diagonal 3 cm in from the corner (0.76, 0.06), closing across it (yaw -45 deg):
        // the chord there is 4-8 cm over the pads' 2 cm, inside a 10 cm opening.
        let d = 0.03 / std::f64::consts::SQRT_2;
        let corner = Grasp {
            position: [0.76 - d, 0.06 - d, z + 0.05 - g.pad_height / 2.0],
            yaw: -std::f64::consts::FRAC_PI_4,
            width: 0.1,
            held: 0,
            held_share: 0.0,
        };
        let j = judge(&scene, 0, &corner, &g);
        assert_eq!(j, Judged::Holds);
        // Closed along x over the middle, the same box does not fit.
        let across = Grasp {
            position: [0.70, 0.0, corner.position[2]],
            yaw: 0.0,
            ..corner.clone()
        };
        assert_ne!(judge(&scene, 0, &across, &g), Judged::Holds);
        let mut t = Tally::default();
        t.count(&j, false);
        t.count(&Judged::Holds, true);
        assert_eq!((t.holds, t.graspable_holds), (2, 1));
    }

    /// Whether any grasp could hold an object, by the judge: a can alone yes; walled in on all four
    /// sides by boxes 5 mm off (thinner than a finger) no; a low box under a plank's overhang 1 cm
    /// above it no; with the plank 3 cm shorter, its far half free, yes.
    #[test]
    fn some_grasp_holds_unless_walled_in_or_under_an_overhang() {
        let cfg = invigorate::defaults::sim_config(None).unwrap();
        let z = cfg.table.height;
        let g = Gripper::default();
        let scene = |objects| Scene {
            table: cfg.table.clone(),
            objects,
        };
        let can = object(1, "can", 0.70, 0.0, z, [0.066, 0.066, 0.12]);
        assert!(some_grasp_holds(&scene(vec![can.clone()]), 0, &g));
        // Walls 5 mm from each side of the can: a 12 mm finger fits nowhere.
        let gap = 0.033 + 0.005;
        let walled = scene(vec![
            can.clone(),
            object(2, "box", 0.70 + gap + 0.02, 0.0, z, [0.04, 0.2, 0.15]),
            object(3, "box", 0.70 - gap - 0.02, 0.0, z, [0.04, 0.2, 0.15]),
            object(4, "box", 0.70, gap + 0.02, z, [0.2, 0.04, 0.15]),
            object(5, "box", 0.70, -gap - 0.02, z, [0.2, 0.04, 0.15]),
        ]);
        assert!(!some_grasp_holds(&walled, 0, &g));
        // One wall gone: the fingers close from opposite sides, and one of each pair is still walled.
        let mut open = walled.clone();
        open.objects.remove(1);
        assert!(!some_grasp_holds(&open, 0, &g));
        // Both walls along x gone: closed across x, it is held.
        open.objects.remove(1);
        assert!(some_grasp_holds(&open, 0, &g));
        // A flat box 4 cm high under a plank resting on two posts 1 cm over it.
        let low = object(1, "box", 0.70, 0.0, z, [0.06, 0.06, 0.04]);
        let posts = [
            object(2, "box", 0.70, 0.09, z, [0.04, 0.04, 0.05]),
            object(3, "box", 0.70, -0.09, z, [0.04, 0.04, 0.05]),
        ];
        let plank = |len: f64, y: f64| object(4, "box", 0.70, y, z + 0.05, [0.12, len, 0.01]);
        let mut under = vec![low.clone()];
        under.extend(posts.iter().cloned());
        under.push(plank(0.22, 0.0));
        assert!(!some_grasp_holds(&scene(under.clone()), 0, &g));
        // The plank from the +y post only, ending 1.5 cm past the box's middle: the -y half free.
        under[3] = plank(0.095, 0.0625);
        assert!(some_grasp_holds(&scene(under), 0, &g));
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

    /// The appliance's path: the view's cloud at the head camera's resolution and each object's box.
    fn through_the_appliance(
        scene: &Scene,
        cut: Segmentation,
    ) -> Vec<(Option<[f64; 3]>, Option<Judged>)> {
        let mut cfg = invigorate::defaults::sim_config(None).unwrap();
        cfg.camera.render_scale = 1.0;
        let camera = Camera::new(&cfg.camera);
        let render = camera.render(scene);
        let (view, bbox) =
            super::super::relate_sim::view_cloud(&cfg, &camera, &render, scene.objects.len());
        let image = (cfg.camera.width, cfg.camera.height);
        let fitted = fit_grasps_with(&view, &bbox, image, Some(cfg.camera.position), cut);
        let g = Gripper::default();
        fitted
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let judged = f.grasp.as_ref().map(|p| judge(scene, k, &as_grasp(p), &g));
                (f.extent.map(|e| e.0), judged)
            })
            .collect()
    }

    /// A low box in front of a can hides the can's lower corner, inside the can's image box: cut by
    /// the box alone, its points are the can's (the can reaches forward into the box); as the surface
    /// that fills the box, the can is only itself, and it is held.
    #[test]
    fn what_stands_in_front_inside_the_box_is_not_the_object() {
        let z = invigorate::defaults::sim_config(None).unwrap().table.height;
        let scene = Scene {
            table: invigorate::defaults::sim_config(None).unwrap().table,
            objects: vec![
                object(1, "can", 0.80, 0.0, z, [0.066, 0.066, 0.12]),
                object(2, "box", 0.70, 0.045, z, [0.06, 0.06, 0.07]),
            ],
        };
        let surface = through_the_appliance(&scene, Segmentation::Surface);
        let box_only = through_the_appliance(&scene, Segmentation::BoxOnly);
        assert_eq!(surface[0].1, Some(Judged::Holds), "{surface:?}");
        // The nearest point of the can (its true front at x = 0.767).
        let front = |r: &[(Option<[f64; 3]>, Option<Judged>)]| r[0].0.unwrap()[0];
        assert!(front(&surface) > 0.767 - 0.005, "{surface:?}");
        assert!(front(&box_only) < 0.73, "{box_only:?}");
        assert_eq!(surface[1].1, Some(Judged::Holds), "{surface:?}");
    }

    /// A toy and a mouse on a notebook lying on an apple (seed 2's table 6 of `grasp eval`, the
    /// rest of it left out): the notebook's top around the toy joins the toy's surface, 12 cm and
    /// more across every way inside the toy's box; without the cells the notebook's and the mouse's
    /// boxes hold too, what is left is the toy's upper part, narrow enough, and it is held.
    #[test]
    fn a_neighbour_joined_into_the_surface_is_parted_by_its_box() {
        let table = invigorate::defaults::sim_config(None).unwrap().table;
        let on = |id: u32, o: SceneObject| SceneObject {
            rests_on: vec![id],
            ..o
        };
        let scene = Scene {
            table,
            objects: vec![
                object(1, "apple", 0.760, -0.226, 0.720, [0.077, 0.07, 0.072]),
                on(
                    1,
                    object(4, "notebook", 0.761, -0.218, 0.792, [0.247, 0.15, 0.011]),
                ),
                on(
                    4,
                    object(5, "mouse", 0.730, -0.143, 0.803, [0.109, 0.068, 0.03]),
                ),
                on(
                    4,
                    object(8, "toy", 0.778, -0.232, 0.803, [0.095, 0.063, 0.09]),
                ),
            ],
        };
        let surface = through_the_appliance(&scene, Segmentation::Surface);
        assert_eq!(surface[3].1, Some(Judged::Holds), "{surface:?}");
        // Nothing lies on the mouse either, and it is held too.
        assert_eq!(surface[2].1, Some(Judged::Holds), "{surface:?}");
    }

    /// A small box lying on a wide one: the two touch, so one surface holds both; the support's top
    /// around the small box is left out of it, and the small box is held.
    #[test]
    fn an_object_on_another_is_held_without_the_others_top() {
        let table = invigorate::defaults::sim_config(None).unwrap().table;
        let z = table.height;
        let scene = Scene {
            table,
            objects: vec![
                object(1, "book", 0.85, 0.2, z, [0.22, 0.26, 0.04]),
                SceneObject {
                    rests_on: vec![1],
                    ..object(2, "toy", 0.85, 0.2, z + 0.04, [0.06, 0.06, 0.06])
                },
            ],
        };
        let surface = through_the_appliance(&scene, Segmentation::Surface);
        assert_eq!(surface[1].1, Some(Judged::Holds), "{surface:?}");
        // Seen from the side, the book's top shows in the corners of the toy's box; none of it (nor
        // the toy's lowest centimetre, in the same layer) is the toy's.
        let lowest = surface[1].0.unwrap()[2];
        assert!(lowest > z + 0.04 + 0.005, "{surface:?}");
    }
}
