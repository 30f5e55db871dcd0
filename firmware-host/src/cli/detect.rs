//! `invigorate detect ...`: the NanoDet detector on photos: draw proposals, evaluate on the labelled
//! real scenes, time the forward pass.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};
use image::RgbImage;
use invigorate_vision::colour;
use invigorate_vision::eval::{self, ImageResult};
use invigorate_vision::nanodet::{labels, preprocess, Detector, Frame};
use invigorate_vision::{ObjectPool, Proposal};
use plotters::prelude::*;

#[derive(Subcommand)]
pub enum DetectCmd {
    /// Draw the proposals (track ids, COCO hint, colour names) on a photo into a PNG.
    Draw(DrawArgs),
    /// Class-agnostic recall, COCO AP50 and false positives on the labelled real scenes.
    Eval(EvalArgs),
    /// Forward-pass time at 416x416 and on the photo's border-trimmed input with 1 and 2 threads (and
    /// TF.js wasm at 416x416, when set up), the stages of a whole detect(), peak memory.
    Bench(BenchArgs),
}

#[derive(Args)]
pub struct Common {
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    weights: PathBuf,
    /// Add the three square tiles to the letterboxed pass (4 passes).
    #[arg(long)]
    tiles: bool,
    /// Run the square 416x416 input (the TF.js graph's and the reference evaluation's) instead of the
    /// letterbox with its black border trimmed.
    #[arg(long)]
    square: bool,
}

#[derive(Args)]
pub struct DrawArgs {
    image: PathBuf,
    #[arg(long, default_value = "out/detections.png")]
    out: PathBuf,
    /// How many proposals to draw.
    #[arg(long, default_value_t = 12)]
    top: usize,
    /// Also draw the grasp the robot fits to each object from the cloud `run --photo` sends with
    /// the photo: a flat table under it, no depth, so no grasp is fitted and the robot's fallback
    /// (the box's point on the table, where it points) is marked instead.
    #[arg(long)]
    grasps: bool,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
pub struct EvalArgs {
    #[arg(long, default_value = "../shared/data/real-scenes")]
    data: PathBuf,
    /// Write the report as JSON too.
    #[arg(long)]
    json: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Photo to time on (any size; letterboxed to 416).
    #[arg(
        long,
        default_value = "../shared/data/real-scenes/ycb_single/images/1.jpeg"
    )]
    image: PathBuf,
    #[arg(long, default_value_t = 20)]
    iters: usize,
    /// A folder made by tools/tfjs/setup.sh: times the TF.js wasm runtime on the same input in this run.
    #[arg(long)]
    tfjs: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

pub fn run(cmd: DetectCmd) -> anyhow::Result<()> {
    match cmd {
        DetectCmd::Draw(a) => draw(a),
        DetectCmd::Eval(a) => run_eval(a),
        DetectCmd::Bench(a) => bench(a),
    }
}

fn detector(c: &Common) -> anyhow::Result<Detector> {
    let mut d = Detector::load(&c.weights)?;
    d.cfg.tiles = c.tiles;
    d.cfg.trim_border = !c.square;
    Ok(d)
}

/// The COCO hint of a proposal: best class and score.
fn hint(scores: &[f32]) -> (usize, f32) {
    scores
        .iter()
        .enumerate()
        .fold((0, f32::MIN), |b, (i, &s)| if s > b.1 { (i, s) } else { b })
}

fn draw(a: DrawArgs) -> anyhow::Result<()> {
    let det = detector(&a.common)?;
    let img = preprocess::read_image(&a.image)?;
    let frame = det.detect(&img)?;
    let mut pool = ObjectPool::new(Default::default());
    let props: Vec<Proposal> = frame
        .proposals
        .iter()
        .take(a.top)
        .map(Proposal::from)
        .collect();
    let ids = pool.update(&props, None)?;
    if let Some(dir) = a.out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let (w, h) = (img.width(), img.height());
    let mut buf = img.clone().into_raw();
    let mut fitted = None;
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let text = invigorate::appliance::annotate::font_ready();
        for (k, (p, id)) in frame.proposals.iter().take(a.top).zip(&ids).enumerate() {
            let c = Palette99::pick(k * 7 + 3).to_rgba();
            let col = RGBColor(c.0, c.1, c.2);
            let b = p.bbox.map(|v| v as i32);
            root.draw(&Rectangle::new(
                [(b[0], b[1]), (b[2], b[3])],
                col.stroke_width(4),
            ))?;
            if text {
                let (cls, s) = hint(&p.class_scores);
                let names: Vec<String> = colour::colours(&img, p.bbox, 0.2)
                    .into_iter()
                    .take(2)
                    .map(|c| c.name)
                    .collect();
                let label = format!(
                    "#{id} object ({} {:.2}) {}",
                    labels::COCO[cls],
                    s,
                    names.join("/")
                );
                root.draw(&Rectangle::new(
                    [(b[0], b[1]), (b[0] + 13 * label.len() as i32, b[1] + 30)],
                    col.filled(),
                ))?;
                root.draw(&Text::new(
                    label,
                    (b[0] + 4, b[1] + 4),
                    ("sans-serif", 24).into_font().color(&WHITE),
                ))?;
            }
        }
        if a.grasps {
            let boxes: Vec<[f64; 4]> = frame.proposals.iter().take(a.top).map(|p| p.bbox).collect();
            fitted = Some(draw_grasps(&root, &boxes, (w, h), text)?);
        }
        root.present()?;
    }
    let out = RgbImage::from_raw(w, h, buf).context("drawing buffer")?;
    out.save(&a.out)
        .with_context(|| format!("{}", a.out.display()))?;
    println!(
        "{}: {} proposals drawn ({} passes); {}",
        a.out.display(),
        ids.len(),
        frame.passes,
        summary(&frame, a.top)
    );
    if let Some((fit, of)) = fitted {
        println!(
            "grasps: {fit} of {of} objects fitted from the photo's cloud (a flat table under the photo, \
             not depth: nothing stands above it, so the robot falls back to the box's point on the \
             table, marked +; the grasp's yaw, width and height need a depth camera's cloud)"
        );
    }
    Ok(())
}

/// Each box's grasp from the photo robot's cloud, drawn: the pads where one is fitted, else the
/// point the robot falls back to (the box's median cloud point) and why. Returns (fitted, boxes).
fn draw_grasps<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    boxes: &[[f64; 4]],
    size: (u32, u32),
    text: bool,
) -> anyhow::Result<(usize, usize)>
where
    DB::ErrorType: 'static,
{
    use invigorate::appliance::real_perception::{fit_grasps, to_cloud_px};
    use invigorate::standin::photo_robot::{photo_cloud, TablePlane};
    let table = TablePlane::default();
    let cloud = photo_cloud(&table, size);
    let fitted = fit_grasps(&cloud, boxes, size, None);
    let px = |p: [f64; 3]| {
        let (u, v) = table.pixel_of(p[0], p[1], size);
        (u as i32, v as i32)
    };
    let mut count = 0;
    for (b, f) in boxes.iter().zip(&fitted) {
        if let Some(g) = &f.grasp {
            count += 1;
            let (c, s) = (g.yaw.cos(), g.yaw.sin());
            for side in [-1.0, 1.0] {
                let a = side * g.width / 2.0;
                let ends: Vec<(i32, i32)> = [-0.01, 0.01]
                    .iter()
                    .map(|&l| {
                        px([
                            g.position[0] + a * c - l * s,
                            g.position[1] + a * s + l * c,
                            0.0,
                        ])
                    })
                    .collect();
                root.draw(&PathElement::new(ends, GREEN.stroke_width(5)))?;
            }
            continue;
        }
        let centre = cloud.box_centre(to_cloud_px(*b, size, &cloud));
        let Some(p) = centre else { continue };
        let (u, v) = px(p);
        for (d0, d1) in [((-12, 0), (12, 0)), ((0, -12), (0, 12))] {
            root.draw(&PathElement::new(
                vec![(u + d0.0, v + d0.1), (u + d1.0, v + d1.1)],
                RED.stroke_width(4),
            ))?;
        }
        if text {
            let why = f
                .no_grasp
                .as_ref()
                .map_or("nothing above the table".to_string(), |e| e.to_string());
            root.draw(&Text::new(
                format!("no grasp: {why}"),
                (u + 14, v - 10),
                ("sans-serif", 20).into_font().color(&RED),
            ))?;
        }
    }
    Ok((count, boxes.len()))
}

fn summary(frame: &Frame, top: usize) -> String {
    frame
        .proposals
        .iter()
        .take(top)
        .map(|p| {
            let (cls, s) = hint(&p.class_scores);
            let c = &p.colours;
            format!(
                "\n  [{:.0} {:.0} {:.0} {:.0}] score {:.2}, hint {} {:.2}, colours {}",
                p.bbox[0],
                p.bbox[1],
                p.bbox[2],
                p.bbox[3],
                p.score,
                labels::COCO[cls],
                s,
                c.iter()
                    .map(|c| format!("{} {:.0}%", c.name, 100.0 * c.share))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect()
}

fn run_eval(a: EvalArgs) -> anyhow::Result<()> {
    let mut det = detector(&a.common)?;
    det.cfg.decode.max_proposals = 100;
    let data = eval::load_dataset(&a.data)?;
    let mut results = Vec::new();
    let mut ms = Vec::new();
    for d in &data {
        let img = preprocess::read_image(&d.path)?;
        let t = Instant::now();
        let f = det.detect(&img)?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        results.push(ImageResult {
            proposals: f.proposals,
            detections: f.detections,
        });
    }
    let r = eval::evaluate(&data, &results);
    ms.sort_by(|x, y| x.total_cmp(y));
    println!(
        "NanoDet-g-416, {} ({} images, {} objects: {} COCO-class, {} without a COCO class); median {:.0} ms per image",
        if a.common.tiles { "letterbox + 3 tiles, drop-edge" } else { "letterbox-aa / BGR mean-std / GFL" },
        r.images, r.objects, r.coco_objects, r.objects - r.coco_objects, ms[ms.len() / 2]
    );
    println!("\n| class-agnostic recall @ IoU 0.5 | all | COCO | non-COCO |\n|---|---|---|---|");
    for (k, all, coco, non) in &r.recall_at {
        println!(
            "| top {k} | {:.1} % | {:.1} % | {:.1} % |",
            100.0 * all,
            100.0 * coco,
            100.0 * non
        );
    }
    println!(
        "\nclass-agnostic AP50 {:.1}; COCO-class recall (one-to-one, correct class) {:.1} %; mAP50 ({} classes) {:.1}; false positives per image at score >= 0.3: {:.2}",
        100.0 * r.agnostic_ap50, 100.0 * r.class_recall, r.per_class.len(), 100.0 * r.map50, r.fp_per_image_03
    );
    println!(
        "false positives per image at score >= 0.3 by what they lie on: {:.2} on objects without a COCO class (a confident wrong name), {:.2} on COCO-class objects (wrong class or duplicate), {:.2} on background",
        r.fp_split_03[0], r.fp_split_03[1], r.fp_split_03[2]
    );
    println!("\n| COCO class | objects | AP50 |\n|---|---|---|");
    for c in &r.per_class {
        println!("| {} | {} | {:.1} |", c.class, c.objects, 100.0 * c.ap50);
    }
    if let Some(c) = eval::colour_accuracy(&a.data)? {
        println!(
            "\ncolour names on the \"<colour> <noun>\" expressions of nus_single/grounding.json: {}/{n} first name, {}/{n} in the first two",
            c.first,
            c.first_two,
            n = c.expressions
        );
        for (e, names) in &c.misses {
            println!("  missed: {e} -> {}", names.join(", "));
        }
    }
    if let Some(p) = a.json {
        std::fs::write(&p, serde_json::to_string_pretty(&r)?)?;
    }
    Ok(())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn time_forward(
    det: &Detector,
    input: &[f32],
    dims: (usize, usize),
    iters: usize,
    threads: usize,
) -> anyhow::Result<Vec<f64>> {
    // The detector's kernels take the count explicitly; the pool bounds everything else.
    invigorate_vision::nanodet::nhwc::set_threads(threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        det.raw(input, dims)?;
        let mut v = Vec::with_capacity(iters);
        for _ in 0..iters {
            let t = Instant::now();
            det.raw(input, dims)?;
            v.push(t.elapsed().as_secs_f64() * 1e3);
        }
        Ok(v)
    })
}

fn bench(a: BenchArgs) -> anyhow::Result<()> {
    let det = detector(&a.common)?;
    let img = preprocess::read_image(&a.image)?;
    let (input, _) = preprocess::letterbox(&img, 416, 0)?;
    println!(
        "NanoDet-g-416 forward pass (candle, CPU), {} timed passes after one warm-up, input {}",
        a.iters,
        a.image.display()
    );
    println!("\n| runtime | threads | median ms | min | max |\n|---|---|---|---|---|");
    let mut medians = vec![];
    // The square input (the TF.js graph's) and the photo's own with the black border trimmed (what
    // the appliance runs), alternated in one process.
    let (trimmed, lb) = preprocess::letterbox(&img, 416, det.border_block())?;
    let trimmed_dims = (lb.input_h, lb.input_w);
    for threads in [1, 2] {
        for (name, inp, dims) in [
            ("candle", &input, (416, 416)),
            ("candle, border trimmed", &trimmed, trimmed_dims),
        ] {
            let v = time_forward(&det, inp, dims, a.iters, threads)?;
            let m = median(v.clone());
            if dims == (416, 416) {
                medians.push(m);
            }
            println!(
                "| {name} ({}x{}) | {threads} | {m:.1} | {:.1} | {:.1} |",
                dims.1,
                dims.0,
                v.iter().cloned().fold(f64::MAX, f64::min),
                v.iter().cloned().fold(0.0, f64::max)
            );
        }
    }
    invigorate_vision::nanodet::nhwc::set_threads(0);
    if let Some(dir) = &a.tfjs {
        match tfjs_times(dir, &input, a.iters) {
            Ok(v) => {
                let m = median(v.clone());
                println!(
                    "| TF.js 4.22 wasm (XNNPACK, SIMD) | 1 | {m:.1} | {:.1} | {:.1} |",
                    v.iter().cloned().fold(f64::MAX, f64::min),
                    v.iter().cloned().fold(0.0, f64::max)
                );
                println!(
                    "\ncandle / TF.js wasm, single thread: {:.2}x the time",
                    medians[0] / m
                );
            }
            Err(e) => println!("\nTF.js wasm not timed: {e:#}"),
        }
    }
    // Where a whole detect() goes, stage by stage (median of the same passes).
    let mut stages: [Vec<f64>; 4] = Default::default();
    let pool2 = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    for _ in 0..a.iters.min(10) {
        let body = || -> anyhow::Result<()> {
            let t0 = Instant::now();
            let (inp, lb) = det.input(&img)?;
            let t1 = Instant::now();
            let raw = det.raw(&inp, (lb.input_h, lb.input_w))?;
            let t2 = Instant::now();
            let mut f = det.frame(det.cells(&raw, &lb)?, img.width(), img.height(), 1);
            let t3 = Instant::now();
            for p in &mut f.proposals {
                p.colours = colour::colours(&img, p.bbox, 0.2);
            }
            let t4 = Instant::now();
            for (i, (x, y)) in [(t0, t1), (t1, t2), (t2, t3), (t3, t4)]
                .into_iter()
                .enumerate()
            {
                stages[i].push((y - x).as_secs_f64() * 1e3);
            }
            Ok(())
        };
        pool2.install(body)?;
    }
    println!("\n| detect() stage (2 threads) | median ms |\n|---|---|");
    for (n, v) in [
        "letterbox (resize 1920x960 -> 416x208, normalise)",
        "forward",
        "decode + NMS",
        "colour names",
    ]
    .iter()
    .zip(stages)
    {
        println!("| {n} | {:.1} |", median(v));
    }
    time_encoder(&img, a.iters)?;
    let t = Instant::now();
    let f = det.detect(&img)?;
    println!("\nwhole detect() (letterbox, forward, decode, NMS; {} pass(es)) on the photo: {:.1} ms, {} proposals", f.passes, t.elapsed().as_secs_f64() * 1e3, f.proposals.len());
    if let Some(mb) = super::peak_rss_mb() {
        println!("peak memory (VmHWM): {mb:.0} MB");
    }
    Ok(())
}

/// The ImageNet crop encoder's time per crop (square crop of a 200-pixel box, resize, forward, mean)
/// at the side it was trained at and two smaller ones, with 1 and 2 threads.
fn time_encoder(img: &image::RgbImage, iters: usize) -> anyhow::Result<()> {
    use invigorate_vision::efficientnet::{square_crop, EfficientNetLite0};
    let dir = invigorate::boot::default_manifest();
    let path = dir.with_file_name("efficientnet-lite0.safetensors");
    let net = EfficientNetLite0::from_bytes(
        std::fs::read(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
    )?;
    let (cx, cy) = (img.width() as f64 / 2.0, img.height() as f64 / 2.0);
    let b = [cx - 100.0, cy - 100.0, cx + 100.0, cy + 100.0];
    println!("\n| EfficientNet-Lite0 crop encoder, per crop | threads | median ms | min | max |\n|---|---|---|---|---|");
    for threads in [1, 2] {
        invigorate_vision::nanodet::nhwc::set_threads(threads);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        for side in [224u32, 160, 128] {
            let v = pool.install(|| -> anyhow::Result<Vec<f64>> {
                net.pooled(&square_crop(img, b, 0.1, side))?;
                let mut v = Vec::with_capacity(iters);
                for _ in 0..iters {
                    let t = Instant::now();
                    net.pooled(&square_crop(img, b, 0.1, side))?;
                    v.push(t.elapsed().as_secs_f64() * 1e3);
                }
                Ok(v)
            })?;
            println!(
                "| {side}x{side} | {threads} | {:.1} | {:.1} | {:.1} |",
                median(v.clone()),
                v.iter().cloned().fold(f64::MAX, f64::min),
                v.iter().cloned().fold(0.0, f64::max)
            );
        }
    }
    invigorate_vision::nanodet::nhwc::set_threads(0);
    Ok(())
}

/// Runs tools/tfjs/time_nanodet.js on the same preprocessed input; returns its per-pass times.
fn tfjs_times(dir: &Path, input: &[f32], iters: usize) -> anyhow::Result<Vec<f64>> {
    let inp =
        std::env::temp_dir().join(format!("invigorate-tfjs-input-{}.f32", std::process::id()));
    std::fs::write(
        &inp,
        input
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>(),
    )?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/tfjs/time_nanodet.js");
    let out = std::process::Command::new("node")
        .arg(&script)
        .arg(dir)
        .arg(&inp)
        .arg(iters.to_string())
        .output()
        .context("running node")?;
    let _ = std::fs::remove_file(&inp);
    if !out.status.success() {
        anyhow::bail!("{}", String::from_utf8_lossy(&out.stderr));
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("time_nanodet.js output")?;
    Ok(v["ms"]
        .as_array()
        .context("no ms")?
        .iter()
        .filter_map(|x| x.as_f64())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_photos_flat_cloud_fits_no_grasp_and_marks_where_the_robot_points() {
        let (w, h) = (640u32, 480u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        let boxes = [[100.0, 100.0, 300.0, 200.0], [400.0, 240.0, 560.0, 420.0]];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            assert_eq!(draw_grasps(&root, &boxes, (w, h), false).unwrap(), (0, 2));
            root.present().unwrap();
        }
        let img = RgbImage::from_raw(w, h, buf).unwrap();
        // The + sits on each box's median table point: its middle, in the photo robot's table.
        for b in boxes {
            let (u, v) = (((b[0] + b[2]) / 2.0) as u32, ((b[1] + b[3]) / 2.0) as u32);
            let near_red = (u - 3..=u + 3)
                .flat_map(|x| (v - 3..=v + 3).map(move |y| (x, y)))
                .any(|(x, y)| img.get_pixel(x, y).0 == [255, 0, 0]);
            assert!(near_red, "no mark at ({u}, {v})");
        }
    }
}
