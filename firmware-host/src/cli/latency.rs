//! `invigorate latency`: camera frame in -> action out, per task, over many frames.
//!
//! By default the frames are the real photos (shared/data/real-scenes) as the head camera sends them:
//! a sensor_msgs/Image and a registered PointCloud2 over Zenoh between two loopback peers, then what
//! `invigorate run` does with them: decode, detect + track (NanoDet, object pool), relate + ground (the
//! stand-ins for R-Net and G-Net), plan (belief update + POMDP), act (motion planning of the chosen
//! action). Ten consecutive frames per photo, as a camera watching one table, each photo with one of
//! its labelled expressions. `--simulated`: generated scenes and the simulated networks instead.
//! Prints median and p99 per task, each task's share of the total, and the process's peak memory.

use std::time::Instant;

use invigorate_planner::Policy;
use invigorate_sim::episode::{critic_seed, mix, Case};
use invigorate_sim::perception::Tracks;
use invigorate_transport::{keys, ZenohSettings};
use rand::SeedableRng;

use invigorate::appliance::planning::{PlanInput, PlanningTask};
use invigorate::standin::sim_robot::SimFrame;

#[derive(clap::Args)]
pub struct LatencyArgs {
    #[arg(long, default_value_t = 200)]
    frames: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 7490)]
    port: u16,
    /// Real photos for the detector stage: each frame also carries one of them as a sensor_msgs/Image.
    #[arg(long, default_value = "../shared/data/real-scenes")]
    photos: std::path::PathBuf,
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    weights: std::path::PathBuf,
    /// Generated scenes and the simulated networks instead of the photos and the real pipeline.
    #[arg(long)]
    simulated: bool,
}

/// The appliance's session listening on loopback `port` and a robot-side peer connected to it.
async fn loopback_pair(port: u16) -> anyhow::Result<(zenoh::Session, zenoh::Session)> {
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let appliance = ZenohSettings {
        listen: vec![endpoint.clone()],
        ..Default::default()
    }
    .open()
    .await?;
    let robot = ZenohSettings::peer_connecting_to(&endpoint).open().await?;
    Ok((appliance, robot))
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((s.len() - 1) as f64 * q).round() as usize]
}

pub async fn run(a: LatencyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.frames >= 1, "--frames: at least 1");
    if a.simulated {
        run_simulated(a).await
    } else {
        run_camera(a).await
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

async fn run_camera(a: LatencyArgs) -> anyhow::Result<()> {
    use invigorate::appliance::real_perception::{CameraFrame, RealPerception};
    use invigorate_transport::ros1;
    // The camera backend's observation model, as `invigorate run` plans with it.
    let world = invigorate::defaults::camera_world()?;
    let motion = invigorate_motion::default_planner();
    let detector = std::sync::Arc::new(invigorate_vision::nanodet::Detector::load(&a.weights)?);
    let photos = photos_with_expressions(&a.photos)?;
    anyhow::ensure!(!photos.is_empty(), "no photos under {}", a.photos.display());
    let (appliance, robot) = loopback_pair(a.port).await?;
    let ns = ZenohSettings::default().bridge_namespace;
    let image_key = keys::ros_key(ros1::IMAGE, &ns, keys::HEAD_CAMERA_IMAGE);
    let cloud_key = keys::ros_key(ros1::POINT_CLOUD2, &ns, keys::HEAD_CAMERA_POINTS);
    let sub = |k: &str| appliance.declare_subscriber(keys::ros_pattern(k));
    let image_sub = sub(keys::HEAD_CAMERA_IMAGE)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let cloud_sub = sub(keys::HEAD_CAMERA_POINTS)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let names = [
        "transport (camera image + point cloud)",
        "decode (sensor_msgs/Image, PointCloud2)",
        "detect + track (NanoDet, object pool)",
        "relate + ground (stand-ins for R-Net, G-Net)",
        "plan",
        "act",
    ];
    let mut t: [Vec<f64>; 6] = Default::default();
    let mut total = vec![];
    let torso = motion.kin.cfg.poses.work_torso;
    let tuck = motion.kin.cfg.poses.tuck;
    let mut perception = None;
    let mut task = None;
    let mut messages = (vec![], vec![]);
    let mut dropped = 0usize;
    for k in 0..a.frames {
        let (photo, expression) = &photos[(k / 10) % photos.len()];
        if k % 10 == 0 {
            messages =
                invigorate::standin::photo_robot::camera_messages(photo, &Default::default());
            let e = invigorate_language::Expression::parse(expression)?;
            perception = Some(RealPerception::new(detector.clone(), e, 1));
            task = Some(PlanningTask::new(
                world.planner.clone(),
                world.model.clone(),
                Policy::Full,
                a.seed,
                expression,
            ));
        }
        let (p, task) = (
            perception.as_mut().expect("set"),
            task.as_mut().expect("set"),
        );
        let (image, cloud) = &messages;
        // Zenoh drops a put its queues cannot take (the right thing for a camera: the next frame
        // replaces it); the bench re-sends a dropped frame and counts it.
        let (start, c, i) = loop {
            let start = Instant::now();
            robot
                .put(&cloud_key, cloud.clone())
                .await
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            robot
                .put(&image_key, image.clone())
                .await
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let wait = std::time::Duration::from_secs(2);
            let c = tokio::time::timeout(wait, cloud_sub.recv_async()).await;
            let i = tokio::time::timeout(wait, image_sub.recv_async()).await;
            match (c, i) {
                (Ok(Ok(c)), Ok(Ok(i))) => break (start, c, i),
                _ => {
                    dropped += 1;
                    anyhow::ensure!(
                        dropped <= 20,
                        "the transport dropped 20 frames: is something else using port {}?",
                        a.port
                    );
                    while cloud_sub.try_recv().ok().flatten().is_some() {}
                    while image_sub.try_recv().ok().flatten().is_some() {}
                }
            }
        };
        let t1 = Instant::now();
        let cloud = ros1::decode_point_cloud(&c.payload().to_bytes())?;
        let rgb = invigorate::appliance::camera::rgb_from_message(&i.payload().to_bytes())?;
        let t2 = Instant::now();
        let frame = CameraFrame {
            stamp_ns: k as u64,
            rgb: std::sync::Arc::new(rgb),
            cloud: Some(std::sync::Arc::new(cloud)),
            cloud_stamp_ns: k as u64,
        };
        let obs = p.observe(&frame)?;
        let t4 = Instant::now();
        let t3 = t2 + std::time::Duration::from_secs_f64(p.last_ms[0] / 1e3);
        let rec = task.on_input(&PlanInput::Percept {
            observation: obs.clone(),
        });
        let t5 = Instant::now();
        act(&motion, &tuck, torso, &rec, &obs);
        let t6 = Instant::now();
        for (n, (x, y)) in [
            (start, t1),
            (t1, t2),
            (t2, t3),
            (t3, t4),
            (t4, t5),
            (t5, t6),
        ]
        .into_iter()
        .enumerate()
        {
            t[n].push((y.max(x) - x).as_secs_f64() * 1e3);
        }
        total.push((t6 - start).as_secs_f64() * 1e3);
    }
    report(&a, &names, &t, &total);
    println!("frames dropped by the transport and sent again: {dropped}");
    println!(
        "frames: {} real photos from {} (10 frames each), each photo's first labelled expression; \
         grounding and relations are the stand-ins until their networks land.",
        photos.len(),
        a.photos.display()
    );
    let _ = robot.close().await;
    let _ = appliance.close().await;
    Ok(())
}

/// The act task on the decision (from the tuck pose), as the appliance runs it before sending.
fn act(
    motion: &invigorate_motion::MotionPlanner,
    tuck: &invigorate_motion::kinematics::ArmConfig,
    torso: f64,
    rec: &invigorate::appliance::planning::StepRecord,
    obs: &invigorate_msg::Observation,
) {
    use invigorate::appliance::act::{plan, ActInput};
    use invigorate_msg::Action;
    let Some(d) = &rec.output.decision else {
        return;
    };
    let object = match d.action {
        Action::Ask { object, .. } | Action::Grasp { object, .. } => obs.object(object).cloned(),
        Action::GiveUp => None,
    };
    let input = ActInput {
        action: d.action.clone(),
        object,
        arm: *tuck,
        torso,
    };
    std::hint::black_box(plan(motion, &input));
}

fn report(a: &LatencyArgs, names: &[&str], t: &[Vec<f64>], total: &[f64]) {
    let tm = percentile(total, 0.5);
    println!(
        "camera frame in -> action out over {} frames (seed {}), milliseconds:\n",
        a.frames, a.seed
    );
    println!("| task | median | p99 | share of the median total |");
    println!("|---|---:|---:|---:|");
    for (i, n) in names.iter().enumerate() {
        let m = percentile(&t[i], 0.5);
        println!(
            "| {n} | {m:.2} | {:.2} | {:.0}% |",
            percentile(&t[i], 0.99),
            100.0 * m / tm
        );
    }
    println!(
        "| **total** | **{tm:.2}** | **{:.2}** | |",
        percentile(total, 0.99)
    );
    if let Some(mb) = super::peak_rss_mb() {
        println!("\npeak memory (VmHWM): {mb:.0} MB");
    }
}

async fn run_simulated(a: LatencyArgs) -> anyhow::Result<()> {
    let world = invigorate::defaults::simulated_world(None, None, None)?;
    let motion = invigorate_motion::default_planner();
    let (appliance, robot) = loopback_pair(a.port).await?;
    let sub = appliance
        .declare_subscriber(keys::SIM_FRAME)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let names = [
        "transport (scene frame)",
        "perceive (simulated O-Net, G-Net, R-Net, Q-Net)",
        "plan",
        "act",
    ];
    let mut t: [Vec<f64>; 4] = Default::default();
    let mut total = vec![];
    let torso = motion.kin.cfg.poses.work_torso;
    let tuck = motion.kin.cfg.poses.tuck;
    for k in 0..a.frames {
        let case = Case::generate(
            &world,
            a.seed,
            k as u64,
            if k % 2 == 0 {
                invigorate_sim::Split::A
            } else {
                invigorate_sim::Split::B
            },
        );
        let frame = SimFrame {
            seq: k as u64,
            stamp_ns: 0,
            scene: case.scene.clone(),
            human: case.human.clone(),
        };
        let start = Instant::now();
        robot
            .put(keys::SIM_FRAME, serde_json::to_vec(&frame)?)
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let got = sub.recv_async().await.map_err(|e| anyhow::anyhow!("{e}"))?;
        let frame: SimFrame = serde_json::from_slice(&got.payload().to_bytes())?;
        let t1 = Instant::now();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix(a.seed, k as u64));
        let sim = world.perception().observe(
            &mut rng,
            &frame.scene,
            &frame.human.utterance,
            &mut Tracks::default(),
        );
        let (captions, interpretations) =
            world.describe(&mut rng, critic_seed(a.seed, k as u64), &frame.scene, &sim);
        let obs = sim.to_msg(&captions, interpretations);
        let t2 = Instant::now();
        let mut task = PlanningTask::new(
            world.planner.clone(),
            world.model.clone(),
            Policy::Full,
            a.seed,
            &frame.human.utterance.text(),
        );
        let rec = task.on_input(&PlanInput::Percept {
            observation: obs.clone(),
        });
        let t3 = Instant::now();
        act(&motion, &tuck, torso, &rec, &obs);
        let t4 = Instant::now();
        for (i, (x, y)) in [(start, t1), (t1, t2), (t2, t3), (t3, t4)]
            .into_iter()
            .enumerate()
        {
            t[i].push((y - x).as_secs_f64() * 1e3);
        }
        total.push((t4 - start).as_secs_f64() * 1e3);
    }
    report(&a, &names, &t, &total);
    println!("perception is the simulated networks' stand-in (--simulated).");
    let _ = robot.close().await;
    let _ = appliance.close().await;
    Ok(())
}
