//! `invigorate latency`: camera frame in -> action out, per task, over many frames.
//!
//! Each frame of a generated scene goes through what the appliance does with it: Zenoh transport of the
//! frame (two peers on loopback), perceive (the simulated networks until the real ones land), plan
//! (belief update + POMDP), act (motion planning of the chosen action). Prints median and p99 per task,
//! each task's share of the total, and the process's peak memory.

use std::time::Instant;

use invigorate_planner::Policy;
use invigorate_sim::episode::{mix, Case};
use invigorate_sim::perception::Tracks;
use invigorate_transport::{keys, ZenohSettings};
use rand::SeedableRng;

use crate::appliance::planning::{PlanInput, PlanningTask};
use crate::appliance::sim_robot::SimFrame;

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
    /// Leave the real detector out (simulated perception only).
    #[arg(long)]
    no_detector: bool,
}

/// The detector stage: real photos, NanoDet, the object pool with re-scoring.
struct DetectStage {
    detector: invigorate_vision::nanodet::Detector,
    photos: Vec<image::RgbImage>,
    pool: invigorate_vision::ObjectPool,
}

impl DetectStage {
    fn load(a: &LatencyArgs) -> anyhow::Result<Self> {
        let detector = invigorate_vision::nanodet::Detector::load(&a.weights)?;
        let photos = invigorate_vision::eval::load_dataset(&a.photos)?
            .iter()
            .map(|d| invigorate_vision::nanodet::preprocess::read_image(&d.path))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(DetectStage {
            detector,
            photos,
            pool: invigorate_vision::ObjectPool::new(Default::default()),
        })
    }

    fn image_message(&self, k: usize) -> Vec<u8> {
        let p = &self.photos[k % self.photos.len()];
        invigorate_transport::ros1::encode_image(&invigorate_transport::ros1::Image {
            seq: k as u32,
            stamp_ns: 0,
            frame_id: "head_camera_rgb_optical_frame".into(),
            height: p.height(),
            width: p.width(),
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 3 * p.width(),
            data: p.as_raw().clone(),
        })
    }

    /// Decode, detect, re-score the tracked boxes, update the pool; returns the number of tracks.
    fn run(&mut self, msg: &[u8]) -> anyhow::Result<usize> {
        let rgb = crate::appliance::camera::rgb_from_message(msg)?;
        let frame = self.detector.detect(&rgb)?;
        let tracked: Vec<[f64; 4]> = self.pool.tracks.iter().map(|t| t.bbox).collect();
        let rescored: Vec<Vec<f64>> = invigorate_vision::nanodet::rescore(&frame, &tracked)
            .into_iter()
            .map(|v| v.into_iter().map(f64::from).collect())
            .collect();
        let proposals: Vec<invigorate_vision::Proposal> = frame
            .proposals
            .iter()
            .map(|p| invigorate_vision::Proposal {
                bbox: p.bbox,
                scores: p.class_scores.iter().map(|&v| f64::from(v)).collect(),
            })
            .collect();
        let ids = self.pool.update(&proposals, Some(&rescored))?;
        Ok(ids.len())
    }
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((s.len() - 1) as f64 * q).round() as usize]
}

pub fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub async fn run(a: LatencyArgs) -> anyhow::Result<()> {
    let world = crate::bench_cmd::world(None, None, None)?;
    let motion = invigorate_motion::default_planner();
    let endpoint = format!("tcp/127.0.0.1:{}", a.port);
    let appliance = ZenohSettings {
        listen: vec![endpoint.clone()],
        ..Default::default()
    }
    .open()
    .await?;
    let robot = ZenohSettings::peer_connecting_to(&endpoint).open().await?;
    let sub = appliance
        .declare_subscriber(keys::SIM_FRAME)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let image_key = keys::ros_key(
        invigorate_transport::ros1::IMAGE,
        &ZenohSettings::default().bridge_namespace,
        keys::HEAD_CAMERA_IMAGE,
    );
    let image_sub = appliance
        .declare_subscriber(keys::ros_pattern(keys::HEAD_CAMERA_IMAGE))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut detect = if a.no_detector {
        None
    } else {
        Some(DetectStage::load(&a)?)
    };
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let names = [
        "transport (scene frame)",
        "transport (camera image)",
        "detect + track (NanoDet, object pool)",
        "perceive (simulated G-Net/R-Net)",
        "plan",
        "act",
    ];
    let mut t: [Vec<f64>; 6] = Default::default();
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
        let (mut t1a, mut t1b) = (t1, t1);
        if let Some(d) = detect.as_mut() {
            robot
                .put(&image_key, d.image_message(k))
                .await
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let img = image_sub
                .recv_async()
                .await
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let bytes = img.payload().to_bytes();
            t1a = Instant::now();
            d.run(&bytes)?;
            t1b = Instant::now();
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix(a.seed, k as u64));
        let obs = world.perception().observe(
            &mut rng,
            &frame.scene,
            &frame.human.utterance,
            &mut Tracks::default(),
        );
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
        if let Some(d) = &rec.decision {
            let object = match d.action {
                invigorate_msg::Action::Ask { object, .. }
                | invigorate_msg::Action::Grasp { object, .. } => Some(object),
                invigorate_msg::Action::GiveUp => None,
            };
            if let Some(p) = object
                .and_then(|o| obs.detections.iter().find(|d| d.track == o))
                .and_then(|d| d.grasp_point)
            {
                let _ = match d.action {
                    invigorate_msg::Action::Ask { .. } => {
                        motion.point_at(&tuck, torso, p).map(|_| ())
                    }
                    _ => motion
                        .grasp(
                            &tuck,
                            torso,
                            &invigorate_motion::GraspTarget {
                                position: p,
                                yaw: 0.0,
                                width: 0.05,
                            },
                        )
                        .map(|_| ()),
                };
            }
        }
        let t4 = Instant::now();
        for (i, (x, y)) in [
            (start, t1),
            (t1, t1a),
            (t1a, t1b),
            (t1b, t2),
            (t2, t3),
            (t3, t4),
        ]
        .into_iter()
        .enumerate()
        {
            t[i].push((y - x).as_secs_f64() * 1e3);
        }
        total.push((t4 - start).as_secs_f64() * 1e3);
    }
    let tm = percentile(&total, 0.5);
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
        percentile(&total, 0.99)
    );
    if let Some(mb) = peak_rss_mb() {
        println!("\npeak memory (VmHWM): {mb:.0} MB");
    }
    if detect.is_some() {
        println!("detect + track runs the real NanoDet on a real 1920x960 photo per frame (cycling through {}); grounding and relations are still the simulated stand-in (their networks are later issues).", a.photos.display());
    } else {
        println!("perception is the simulated networks' stand-in (--no-detector).");
    }
    let _ = robot.close().await;
    let _ = appliance.close().await;
    Ok(())
}
