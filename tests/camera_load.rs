//! The head camera under load, in a process of its own (so that its peak memory is this test's
//! alone): a stand-in camera at 200 Hz with full-size frames (640 x 480 rgb8, the Fetch head
//! camera's, and a registered cloud) while every controller takes 100 ms to answer. Zenoh peer mode
//! on loopback, multicast scouting off, its own port.

use std::path::PathBuf;
use std::time::Duration;

use invigorate::appliance::camera_run::CameraRun;
use invigorate::appliance::planning::{PlanInput, StepRecord};
use invigorate::appliance::record;
use invigorate::appliance::EpisodeEnd;
use invigorate::standin::photo_robot::{CameraTiming, PhotoRobot};

fn vm_kb(field: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap_or(0)
}

/// No controller result is held up by the camera (the act margin is cut to 600 ms, six times the
/// controllers' 100 ms), memory stays bounded (no queue grows), and no percept is made from a frame
/// taken before the motion before it ended: each frame is sent 40 ms after it was taken, so the
/// frames that arrive just after a motion ends were taken during it, and must be skipped.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn a_camera_at_200_hz_delays_no_controller_and_no_frame_from_before_a_motion_is_used() {
    // A real photo: the real-scene group's (ignored where the data is not beside the repo).
    let beside = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    let scenes = invigorate_vision::real_scenes::required(&beside);
    let path = scenes.join("nus_single/images/1.jpeg");
    let photo = invigorate_vision::nanodet::preprocess::read_image(&path).unwrap();
    let photo = image::imageops::resize(&photo, 640, 480, image::imageops::FilterType::Triangle);
    let w = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/nanodet-coco.safetensors");
    let detector = std::sync::Arc::new(invigorate_vision::nanodet::Detector::load(&w).unwrap());

    let mut config = invigorate::appliance::ApplianceConfig::load(None).unwrap();
    config.zenoh.listen = vec!["tcp/127.0.0.1:17560".into()];
    // The controllers' margin (the robot task's): a goal whose result the camera's load delayed by
    // more than 600 ms past its motion would end the episode with a timeout.
    for t in &mut config.tasks {
        if t.kind.as_str() == "robot" {
            t.deadline_ms = 600;
        }
    }
    let appliance = config.zenoh.open().await.unwrap();
    let ns = config.zenoh.bridge_namespace.clone();
    let mut robot = PhotoRobot::new(photo, Some(vec![]));
    robot.camera = CameraTiming {
        period: Duration::from_millis(5),
        age: Duration::from_millis(40),
        frames: None,
    };
    robot.result_delay = Duration::from_millis(100);
    let frames_sent = robot.frames_sent.clone();
    let (robot_session, stop, task) = robot.spawn(17560, ns).await.unwrap();
    // What the process holds with the detector loaded and the camera streaming, before the episode.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let before_kb = vm_kb("VmRSS:");
    let log = std::env::temp_dir().join(format!(
        "invigorate-test-{}-camera-200hz.mcap",
        std::process::id()
    ));
    let started = std::time::Instant::now();
    let report = CameraRun::new(config, detector, "pass me the apple", log.clone())
        .run(appliance.clone())
        .await
        .unwrap();
    let took = started.elapsed();
    let peak_kb = vm_kb("VmHWM:");
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    let _ = robot_session.close().await;
    let _ = appliance.close().await;

    assert!(
        matches!(report.end, EpisodeEnd::HandedOver(_)),
        "{:?}",
        report.end
    );
    // Every frame before a motion's end skipped, every percept after it.
    let mut motion_end = None;
    let mut percepts_after_a_motion = 0;
    let mut motions = 0;
    for m in record::messages(&log).unwrap() {
        if m.topic == record::ROBOT {
            motion_end = Some(m.publish_time);
            motions += 1;
        } else if m.topic == record::PLAN {
            let step: StepRecord = serde_json::from_slice(&m.data).unwrap();
            if let PlanInput::Percept { .. } = step.input {
                let end = motion_end.expect("the robot got ready before the first percept");
                assert!(
                    m.publish_time >= end,
                    "a percept valid from {} ns, {} ms before the motion ended",
                    m.publish_time,
                    (end - m.publish_time) as f64 / 1e6
                );
                // The stamp is a capture time the camera sent, not when the frame arrived.
                assert!(
                    frames_sent.lock().unwrap().contains(&m.publish_time),
                    "a percept stamped {} ns, no frame's capture time",
                    m.publish_time
                );
                percepts_after_a_motion += 1;
            }
        }
    }
    assert!(motions >= 2 && percepts_after_a_motion >= 1);
    let events = record::read_events(&log).unwrap();
    assert!(
        !events.iter().any(|e| e.contains("no result within")),
        "{events:?}"
    );
    let growth_mb = peak_kb.saturating_sub(before_kb) as f64 / 1024.0;
    let rate = events.iter().find(|e| e.starts_with("health: camera: "));
    println!(
        "{}",
        rate.map_or("(no camera rate reported)", String::as_str)
    );
    println!(
        "camera at 200 Hz (640x480 rgb8 + 160x120 cloud), controllers at 100 ms: episode {:.1} s, \
         {} motions, {} steps; memory {:.0} MB before the episode, peak {:.0} MB (+{growth_mb:.0} MB)",
        took.as_secs_f64(),
        motions,
        report.steps.len(),
        before_kb as f64 / 1024.0,
        peak_kb as f64 / 1024.0,
    );
    // Frames are 1.2 MB: a queue that grew with the camera would add hundreds of them.
    assert!(growth_mb < 150.0, "peak memory grew by {growth_mb:.0} MB");
}
