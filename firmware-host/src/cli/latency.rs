//! `invigorate latency`: camera frame in -> action out, per task, through the appliance's own task
//! graph. Whole episodes run as `invigorate run` and `invigorate demo` run them (the same
//! `run_episode`, the graph file's wiring), and a timing probe collects what each task measured of
//! its own work on every planning step: camera-in's decode, perceive's stages, plan, act.
//!
//! By default the camera is the real photos (shared/data/real-scenes) streamed by the photo robot
//! (`standin::photo_robot`, every motion accepted, every question answered "no", the open question
//! by repeating the request), one episode per
//! photo in turn with its first labelled expression, until `--frames` planning steps are in.
//! `--simulated`: demo episodes on generated tables and the simulated networks instead. Prints median
//! and p99 per task, each task's share of the total, and the process's peak memory. Waiting (for a
//! frame newer than the last motion, for the robot, for an answer) is not in any task's figure.
//!
//! `--live`: the same frames three times in this process, without the live view (Foxglove
//! WebSocket), with it served and no client, and with a client subscribed to every channel, and
//! what each costs the control loop against the first.
//!
//! `--monitors N`: the same frames four times, alternating without and with N monitors that keep
//! joining and leaving the appliance (`standin::crowd`), and the decision latency of each run.

use std::path::PathBuf;
use std::sync::Arc;

use invigorate::appliance::camera_run::CameraRun;
use invigorate::appliance::live::LiveView;
use invigorate::appliance::live_client::LiveClient;
use invigorate::appliance::record;
use invigorate::appliance::{ApplianceConfig, StepTiming};
use invigorate::standin::photo_robot::PhotoRobot;
use invigorate::standin::sim_episode::{demo_episode, DemoSpec};
use tokio::sync::mpsc;

#[derive(clap::Args)]
pub struct LatencyArgs {
    /// Planning steps to time (each one camera frame in -> action out).
    #[arg(long, default_value_t = 200)]
    frames: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 7490)]
    port: u16,
    #[command(flatten)]
    photo: PhotoArgs,
    /// The lexical stand-in grounds instead of G-Net.
    #[arg(long)]
    no_gnet: bool,
    /// Demo episodes on generated tables and the simulated networks instead of the photos.
    #[arg(long)]
    simulated: bool,
    /// Where the episodes' logs go (each episode overwrites the last).
    #[arg(long, default_value = "out/latency/episode.mcap")]
    log: PathBuf,
    /// Also time the frames with the live view served, without and with a client watching.
    #[arg(long)]
    live: bool,
    /// The live view's port for --live (0: any free one).
    #[arg(long, default_value_t = 0)]
    live_port: u16,
    /// Also time the frames with this many monitors joining and leaving.
    #[arg(long, default_value_t = 0)]
    monitors: usize,
}

/// The real photos the photo robot streams as the head camera, and the networks that see them
/// (`latency`, `soak`).
#[derive(clap::Args)]
pub struct PhotoArgs {
    #[arg(long, default_value = "../shared/data/real-scenes")]
    pub photos: PathBuf,
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    pub weights: PathBuf,
    /// G-Net's weights and word vectors.
    #[arg(long, default_value = "weights/gnet.safetensors")]
    pub gnet: PathBuf,
    #[arg(long, default_value = "weights/glove-6b-50d-top.safetensors")]
    pub words: PathBuf,
}

impl PhotoArgs {
    pub fn detector(&self) -> anyhow::Result<Arc<invigorate_vision::nanodet::Detector>> {
        Ok(Arc::new(invigorate_vision::nanodet::Detector::load(
            &self.weights,
        )?))
    }

    pub fn grounding(&self) -> anyhow::Result<Arc<invigorate_gnet::Grounding>> {
        Ok(Arc::new(invigorate::boot::with_encoder_if_needed(
            invigorate_gnet::Grounding::new(
                invigorate_gnet::GNet::load(&self.gnet)?,
                invigorate_gnet::WordVectors::load(&self.words)?,
            ),
        )?))
    }

    /// Every labelled photo with its first expression; none is an error naming the folder.
    pub fn photos(&self) -> anyhow::Result<Vec<(image::RgbImage, String)>> {
        let photos = photos_with_expressions(&self.photos).map_err(|e| {
            anyhow::anyhow!("the real photos under {}: {e:#}", self.photos.display())
        })?;
        anyhow::ensure!(
            !photos.is_empty(),
            "no photos under {}",
            self.photos.display()
        );
        Ok(photos)
    }
}

/// The built-in config listening on loopback `port` only, and its session open.
pub async fn loopback_appliance(port: u16) -> anyhow::Result<(ApplianceConfig, zenoh::Session)> {
    let mut config = ApplianceConfig::load(None)?;
    config.zenoh.listen = vec![format!("tcp/127.0.0.1:{port}")];
    config.zenoh.connect = vec![];
    let session = config.zenoh.open().await?;
    Ok((config, session))
}

pub fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((s.len() - 1) as f64 * q).round() as usize]
}

pub async fn run(a: LatencyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.frames >= 1, "--frames: at least 1");
    let (steps, episodes, source) = collect(&a, None).await?;
    report(&a, episodes, &steps);
    println!("frames: {source}.");
    if a.monitors > 0 {
        let endpoint = format!("tcp/127.0.0.1:{}", a.port);
        let mut runs = vec![("no monitors".to_string(), steps.clone())];
        let mut joined = (0, 0);
        for round in 0..2 {
            if round > 0 {
                runs.push(("no monitors (again)".into(), collect(&a, None).await?.0));
            }
            let crowd = invigorate::standin::crowd::Crowd::start(a.monitors, &endpoint);
            let loaded = collect(&a, None).await?.0;
            let (j, e) = crowd.stop().await;
            joined = (joined.0 + j, joined.1 + e);
            runs.push((
                format!(
                    "{} monitors joining and leaving{}",
                    a.monitors,
                    if round > 0 { " (again)" } else { "" }
                ),
                loaded,
            ));
        }
        let named: Vec<(&str, &Vec<StepTiming>)> =
            runs.iter().map(|(n, s)| (n.as_str(), s)).collect();
        compare(&named);
        println!(
            "\nthe monitors joined {} times and received {} monitoring events",
            joined.0, joined.1
        );
    }
    if !a.live {
        return Ok(());
    }
    let live = LiveView::start("127.0.0.1", a.live_port).await?;
    let (served, _, _) = collect(&a, Some(live.clone())).await?;
    let client = LiveClient::connect(live.port(), record::log_channels()?.len()).await?;
    let (watched, _, _) = collect(&a, Some(live.clone())).await?;
    // The last messages are on their way when the episode ends.
    tokio::time::sleep(std::time::Duration::from_millis(500)).await;
    let received = client.received.lock().expect("client counts lock").clone();
    live.stop();
    compare(&[
        ("no live view", &steps),
        ("live view served, no client", &served),
        ("live view, one client on every channel", &watched),
    ]);
    let (n, bytes) = received
        .values()
        .fold((0, 0), |(n, b), v| (n + v.0, b + v.1));
    println!(
        "\nthe client received {n} messages ({:.1} MB) on {} channels while its frames ran",
        bytes as f64 / 1e6,
        received.len()
    );
    Ok(())
}

/// Runs episodes until `a.frames` planning steps are timed: the steps, the episodes, what the
/// frames were.
async fn collect(
    a: &LatencyArgs,
    live: Option<Arc<LiveView>>,
) -> anyhow::Result<(Vec<StepTiming>, usize, String)> {
    let (tx, mut rx) = mpsc::unbounded_channel::<StepTiming>();
    let mut steps = vec![];
    let mut episodes = 0usize;
    let source = if a.simulated {
        while steps.len() < a.frames {
            let mut spec = DemoSpec::new(a.seed + episodes as u64, a.port, a.log.clone())?;
            spec.probe = Some(tx.clone());
            // With --live the table is rendered for the viewer channels in every run, the first too.
            spec.pictures = a.live;
            spec.live = live.clone();
            demo_episode(spec).await?;
            episodes += 1;
            while let Ok(t) = rx.try_recv() {
                steps.push(t);
            }
        }
        "demo episodes on generated tables; perception is the simulated networks' stand-in (--simulated)"
            .to_string()
    } else {
        let detector = a.photo.detector()?;
        let grounding = if a.no_gnet {
            None
        } else {
            Some(a.photo.grounding()?)
        };
        let photos = a.photo.photos()?;
        let (config, session) = loopback_appliance(a.port).await?;
        let ns = config.zenoh.bridge_namespace.clone();
        let mut refused = vec![];
        while steps.len() < a.frames {
            let (photo, expression) = &photos[episodes % photos.len()];
            // The person repeats the request when asked to say more (no answer would stall the
            // episode for the answer timeout).
            let mut stand_in = PhotoRobot::new(photo.clone(), Some(vec![]));
            stand_in.open_reply = Some(expression.clone());
            let (robot, stop, task) = stand_in.spawn(a.port, ns.clone()).await?;
            let mut run =
                CameraRun::new(config.clone(), detector.clone(), expression, a.log.clone());
            run.seed = a.seed + episodes as u64;
            run.grounding = grounding.clone();
            run.probe = Some(tx.clone());
            run.live = live.clone();
            let report = run.run(session.clone()).await;
            let _ = stop.send(true);
            let _ = task.await;
            let _ = robot.close().await;
            if let Err(e) = report {
                refused.push(format!("\"{expression}\": {e:#}"));
                anyhow::ensure!(
                    refused.len() <= photos.len(),
                    "every expression was refused: {}",
                    refused.join("; ")
                );
            }
            episodes += 1;
            while let Ok(t) = rx.try_recv() {
                steps.push(t);
            }
        }
        let _ = session.close().await;
        for r in &refused {
            println!("refused: {r}");
        }
        format!(
            "{} real photos from {} streamed by the photo robot, each with its first labelled \
             expression; {}",
            photos.len(),
            a.photo.photos.display(),
            if a.no_gnet {
                "grounding and relations are the stand-ins (--no-gnet)"
            } else {
                "G-Net grounds, Q-Net captions; the stacking rule stands in for R-Net"
            }
        )
    };
    steps.truncate(a.frames);
    Ok((steps, episodes, source))
}

fn median_p99(steps: &[StepTiming], f: impl Fn(&StepTiming) -> f64) -> (f64, f64) {
    let v: Vec<f64> = steps.iter().map(f).collect();
    (percentile(&v, 0.5), percentile(&v, 0.99))
}

/// A planning step's frame in -> action out: every task's own time and the runtime's.
pub fn total_ms(s: &StepTiming) -> f64 {
    s.perceive.iter().map(|p| p.1).sum::<f64>() + s.plan_ms + s.act_ms.unwrap_or(0.0) + s.runtime_ms
}

/// The control loop's own time (the runtime row) and the whole frame in -> action out per run,
/// against the first run.
fn compare(runs: &[(&str, &Vec<StepTiming>)]) {
    let (base_rt, _) = median_p99(runs[0].1, |s| s.runtime_ms);
    let (base_total, base_p99) = median_p99(runs[0].1, total_ms);
    println!("\nsame frames, same process, one run after the other (milliseconds):\n");
    println!("| run | control loop (runtime) median | p99 | median vs first | frame in -> action out median | p99 | median vs first | p99 vs first |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, steps) in runs {
        let (rt, rt99) = median_p99(steps, |s| s.runtime_ms);
        let (t, t99) = median_p99(steps, total_ms);
        println!(
            "| {name} | {rt:.3} | {rt99:.3} | {:+.3} | {t:.2} | {t99:.2} | {:.3}x | {:.3}x |",
            rt - base_rt,
            t / base_total,
            t99 / base_p99
        );
    }
}

/// The photos and an expression for each (its split's grounding.json, else "the cup").
fn photos_with_expressions(
    root: &std::path::Path,
) -> anyhow::Result<Vec<(image::RgbImage, String)>> {
    let mut said = std::collections::BTreeMap::<std::path::PathBuf, String>::new();
    for d in std::fs::read_dir(root)?.filter_map(|e| e.ok()) {
        let g = d.path().join("grounding.json");
        if let Ok(text) = std::fs::read_to_string(&g) {
            let v: serde_json::Value = serde_json::from_str(&text)?;
            for e in v.as_array().into_iter().flatten() {
                if let (Some(f), Some(x)) = (e["file_name"].as_str(), e["expr"].as_str()) {
                    said.entry(d.path().join("images").join(f))
                        .or_insert_with(|| x.to_string());
                }
            }
        }
    }
    invigorate_vision::eval::load_dataset(root)?
        .iter()
        .map(|d| {
            let rgb = invigorate_vision::nanodet::preprocess::read_image(&d.path)?;
            let e = said
                .get(&d.path)
                .cloned()
                .unwrap_or_else(|| "the cup".into());
            Ok((rgb, e))
        })
        .collect()
}

/// Median and p99 per task over the steps; the total is each step's sum.
fn report(a: &LatencyArgs, episodes: usize, steps: &[StepTiming]) {
    let mut names: Vec<&str> = vec![];
    let mut t: Vec<Vec<f64>> = vec![];
    let mut total = vec![];
    for s in steps {
        let mut sum = 0.0;
        let rows = s.perceive.iter().copied().chain([
            ("plan", s.plan_ms),
            ("act", s.act_ms.unwrap_or(0.0)),
            (
                "runtime (recording, logging, monitor, hand-offs)",
                s.runtime_ms,
            ),
        ]);
        for (name, ms) in rows {
            let i = names.iter().position(|n| *n == name).unwrap_or_else(|| {
                names.push(name);
                t.push(vec![]);
                names.len() - 1
            });
            t[i].push(ms);
            sum += ms;
        }
        total.push(sum);
    }
    let tm = percentile(&total, 0.5);
    println!(
        "camera frame in -> action out over {} planning steps of {episodes} episodes (seed {}), \
         milliseconds, each task's own time:\n",
        steps.len(),
        a.seed
    );
    println!("| task | median | p99 | share of the median total |");
    println!("|---|---:|---:|---:|");
    for (n, v) in names.iter().zip(&t) {
        let m = percentile(v, 0.5);
        println!(
            "| {n} | {m:.2} | {:.2} | {:.0}% |",
            percentile(v, 0.99),
            100.0 * m / tm
        );
    }
    println!(
        "| **total** | **{tm:.2}** | **{:.2}** | |",
        percentile(&total, 0.99)
    );
    // Plan's cost follows the belief: an episode's first percept (every candidate about equally
    // likely) against the later ones.
    let (first, later): (Vec<&StepTiming>, Vec<&StepTiming>) =
        steps.iter().partition(|s| s.step == 1);
    let plan =
        |v: &[&StepTiming]| percentile(&v.iter().map(|s| s.plan_ms).collect::<Vec<_>>(), 0.5);
    if !first.is_empty() && !later.is_empty() {
        println!(
            "\nplan on an episode's first percept: median {:.2} ms over {}; on later percepts: {:.2} ms over {}",
            plan(&first),
            first.len(),
            plan(&later),
            later.len()
        );
    }
    if let Some(mb) = super::peak_rss_mb() {
        println!("\npeak memory (VmHWM): {mb:.0} MB");
    }
}
