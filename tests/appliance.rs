//! The appliance end to end: two Zenoh peers over loopback in one process (the appliance, and the
//! simulated Fetch + person answering on the robot's keys), record and replay, the monitoring stream,
//! and faults. Each test has its own port; Zenoh runs in peer mode with multicast scouting off.

use std::path::PathBuf;
use std::time::Duration;

use invigorate::appliance::act::ActPlan;
use invigorate::appliance::camera_run::CameraRun;
use invigorate::appliance::hand_over;
use invigorate::appliance::record;
use invigorate::appliance::EpisodeEnd;
use invigorate::standin::sim_episode::{demo_episode, DemoSpec};
use invigorate_transport::{keys, ros1, ZenohSettings};

/// Replays a log against itself: (planning steps replayed, each divergence as `replay` prints it).
fn replay(log: &std::path::Path) -> anyhow::Result<(usize, Vec<String>)> {
    let r = invigorate::appliance::replay::replay(log, None)?;
    let plan = r
        .replayed
        .iter()
        .find(|(t, _)| *t == "plan")
        .expect("plan replayed");
    Ok((
        plan.1,
        r.divergences.iter().map(|d| d.to_string()).collect(),
    ))
}

fn log(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "invigorate-test-{}-{name}.mcap",
        std::process::id()
    ))
}

/// The episode ended with `target` handed over, as both sides saw it.
fn assert_handed_over(
    report: &invigorate::appliance::EpisodeReport,
    outcome: &invigorate::standin::sim_robot::SimOutcome,
    target: u32,
) {
    assert_eq!(
        report.end,
        EpisodeEnd::HandedOver(target),
        "{:?}",
        report.end
    );
    assert_eq!(outcome.handed_over, Some(target));
}

/// A third peer listening on loopback `port`: the appliance connects to it, so it misses nothing.
async fn listening_peer(port: u16) -> zenoh::Session {
    ZenohSettings {
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        ..Default::default()
    }
    .open()
    .await
    .unwrap()
}

/// `session`'s subscription to the robot-side `topic` (the released bridge's keys).
async fn hear(
    session: &zenoh::Session,
    topic: &str,
) -> zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>> {
    session
        .declare_subscriber(keys::ros_pattern("", topic))
        .await
        .unwrap()
}

/// The episode stopped because the camera (deadline 300 ms) went silent, and says so.
fn assert_stopped_for_a_silent_camera(end: &EpisodeEnd) {
    let EpisodeEnd::SafeStop(why) = end else {
        panic!("{end:?}")
    };
    assert!(
        why.starts_with("no percept within the deadline: camera sent no frame for ")
            && why.ends_with(" s (its deadline 300 ms)"),
        "{why}"
    );
}

/// Seed 14: the robot clears one object, asks once (pointing) and then grasps the right object. The seed is tied to
/// the simulator and config/observation-model.json: if either changes, pick a seed that still asks
/// (`invigorate demo --seed N` prints the questions).
const ASKING_SEED: u64 = 14;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_episode_over_zenoh_hands_over_the_target_and_replays_identically() {
    let spec = DemoSpec::new(ASKING_SEED, 17501, log("episode")).unwrap();
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    assert!(report.questions >= 1 && outcome.answers.len() == report.questions);
    let (n, diffs) = replay(&report.log).unwrap();
    assert_eq!(n, report.steps.len());
    assert!(diffs.is_empty(), "{diffs:?}");
    // The log holds every planning step with its input, and the episode's set-up.
    let (header, steps) = record::read(&report.log).unwrap();
    assert_eq!(header.seed, ASKING_SEED);
    assert_eq!(steps, report.steps);
    // Wall-clock log times (after 2020-09-13), in order; a chunk per planning step, indexed.
    let bytes = std::fs::read(&report.log).unwrap();
    let times: Vec<u64> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap().log_time)
        .collect();
    assert!(
        times.iter().all(|&t| t > 1_600_000_000_000_000_000),
        "{times:?}"
    );
    assert!(times.windows(2).all(|w| w[0] <= w[1]));
    // Every percept after a motion is of a frame taken after the motion ended: the robot's report
    // is stamped then, a percept with its frame's time. (Here the one after the clearing grasp; the
    // answer to the pointed question is planned on without a new percept.)
    let mut moved_at = 0;
    let mut after_motion = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            record::ROBOT => moved_at = m.publish_time,
            record::PERCEIVE if moved_at > 0 => {
                assert!(
                    m.publish_time >= moved_at,
                    "a frame of {} before the motion's end {moved_at}",
                    m.publish_time
                );
                after_motion += 1;
            }
            _ => {}
        }
    }
    assert!(after_motion >= 1, "no percept after the clearing grasp");
    // Each decision acted on is on the act channel with the robot's report beside it.
    let full = record::read_log(&report.log).unwrap();
    // (and the gripper's release at the hand-over, a report of its own after the person's answer)
    assert!(!full.acts.is_empty() && full.acts.len() + 1 == full.robot.len());
    assert!(full.robot.iter().all(|r| r.failed.is_none()));
    // Each channel carries its message type's JSON Schema (tools/schemas/validate_log.py checks
    // every message against it with the reference validator); the plan step's names its fields.
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("a schema");
        if schema.name.starts_with("foxglove.") {
            // The viewer channels: Foxglove's schemas (the next test reads them).
            assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
            continue;
        }
        assert_eq!(schema.encoding, "jsonschema", "{}", m.channel.topic);
        let v: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        if m.channel.topic == "/invigorate/plan" {
            let props = v["properties"].as_object().expect("properties");
            for field in ["input", "decision", "rejected"] {
                assert!(props.contains_key(field), "{field}: {v}");
            }
        }
    }
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert_eq!(
        summary.chunk_indexes.len(),
        steps.len() + full.robot.len() + 2,
        "the header, one per planning step and robot report, the closing events"
    );
    assert!(times.len() > summary.chunk_indexes.len());
}

/// The demo's log opens in Foxglove: the camera picture of each decision as foxglove.CompressedImage,
/// the candidates on it as foxglove.ImageAnnotations, every event line as foxglove.Log, the belief as
/// plottable JSON; one message per decision (per event line for the log), each decoding with
/// foxglove's own types. (tools/schemas/validate_log.py decodes the same from the log's own
/// descriptors, with PyPI's mcap-protobuf-support.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_demo_log_carries_the_foxglove_channels_one_message_per_decision() {
    use foxglove::messages::{
        CompressedImage, FrameTransforms, ImageAnnotations, Log, PointCloud, PosesInFrame,
        SceneUpdate,
    };
    use prost::Message;
    let pictures = log("foxglove-pictures");
    let _ = std::fs::remove_dir_all(&pictures);
    std::fs::create_dir_all(&pictures).unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17559, log("foxglove")).unwrap();
    spec.png_dir = Some(pictures.clone());
    let (report, _, _) = demo_episode(spec).await.unwrap();
    let decisions = report
        .steps
        .iter()
        .filter(|s| s.output.decision.is_some())
        .count();
    assert!(decisions >= 3, "{decisions} decisions");
    let bytes = std::fs::read(&report.log).unwrap();
    let mut by_topic: std::collections::BTreeMap<String, (String, Vec<Vec<u8>>)> =
        Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap().name.clone();
        by_topic
            .entry(m.channel.topic.clone())
            .or_insert((schema, vec![]))
            .1
            .push(m.data.into_owned());
    }
    let channel = |topic: &str, schema: &str| {
        let (name, messages) = by_topic.get(topic).unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(name, schema, "{topic}");
        messages.clone()
    };
    let images = channel("/camera/image", "foxglove.CompressedImage");
    let boxes = channel("/camera/annotations", "foxglove.ImageAnnotations");
    let beliefs = channel("/invigorate/belief", "invigorate.Belief");
    let lines = channel("/invigorate/log", "foxglove.Log");
    let tf = channel("/tf", "foxglove.FrameTransforms");
    let clouds = channel("/scene/cloud", "foxglove.PointCloud");
    let objects = channel("/scene/objects", "foxglove.SceneUpdate");
    let paths = channel("/scene/arm_path", "foxglove.PosesInFrame");
    assert_eq!(
        (images.len(), boxes.len(), beliefs.len()),
        (decisions, decisions, decisions)
    );
    assert_eq!(
        (tf.len(), clouds.len(), objects.len()),
        (decisions, decisions, decisions)
    );
    // A path per decision that moves the arm (a pointing question, a grasp).
    let moved = report
        .steps
        .iter()
        .filter_map(|s| s.output.decision.as_ref())
        .filter(|d| {
            matches!(
                d.action,
                invigorate_msg::Action::Grasp { .. }
                    | invigorate_msg::Action::Ask { pointing: true, .. }
            )
        })
        .count();
    assert!(
        moved >= 1 && paths.len() <= moved,
        "{} paths, {moved} moves",
        paths.len()
    );
    for p in &paths {
        let p = PosesInFrame::decode(p.as_slice()).unwrap();
        assert!(p.poses.len() > 10 && p.frame_id == "base_link");
    }
    for ((t, c), (o, b)) in tf.iter().zip(&clouds).zip(objects.iter().zip(&boxes)) {
        let t = FrameTransforms::decode(t.as_slice()).unwrap();
        assert_eq!(
            t.transforms[0].child_frame_id,
            "head_camera_rgb_optical_frame"
        );
        let c = PointCloud::decode(c.as_slice()).unwrap();
        assert!(
            c.data.len() >= 16 * 100 && c.data.len() % 16 == 0,
            "{}",
            c.data.len()
        );
        // The 3-D panel shows the candidates the image panel does.
        let o = SceneUpdate::decode(o.as_slice()).unwrap();
        let a = ImageAnnotations::decode(b.as_slice()).unwrap();
        assert_eq!(o.entities.len(), a.points.len());
    }
    // The picture drawn beside the log is the picture in it.
    let png = image::open(pictures.join("step-01.png")).unwrap().to_rgb8();
    for (i, b) in images.iter().zip(&boxes) {
        let image = CompressedImage::decode(i.as_slice()).unwrap();
        assert_eq!(image.format, "jpeg");
        let jpeg = image::load_from_memory(&image.data).unwrap().to_rgb8();
        assert!(jpeg.width() < png.width() && jpeg.height() < png.height());
        let a = ImageAnnotations::decode(b.as_slice()).unwrap();
        assert!(!a.points.is_empty() && a.points.len() == a.texts.len());
        // One box stands out: the object asked about or grasped.
        assert_eq!(a.points.iter().filter(|p| p.thickness > 2.0).count(), 1);
    }
    for b in &beliefs {
        let v: serde_json::Value = serde_json::from_slice(b).unwrap();
        let total: f64 = v["targets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["p"].as_f64().unwrap())
            .sum::<f64>()
            + v["hidden"].as_f64().unwrap();
        assert!((total - 1.0).abs() < 1e-6, "{v}");
    }
    let events = record::read_events(&report.log).unwrap();
    let logged: Vec<String> = lines
        .iter()
        .map(|l| Log::decode(l.as_slice()).unwrap().message)
        .collect();
    assert_eq!(logged, events);
}

/// The live view: a Foxglove WebSocket client connected before a simulated episode is advertised
/// every channel of the log (no client publishing offered), and receives on each exactly the
/// messages the log holds, each decoding against its schema.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foxglove_client_receives_every_channel_of_the_log_live() {
    use foxglove::messages::{
        CompressedImage, FrameTransforms, ImageAnnotations, Log, PointCloud, PosesInFrame,
        SceneUpdate,
    };
    use futures_util::{SinkExt, StreamExt};
    use prost::Message as _;
    use tokio_tungstenite::tungstenite::{client::IntoClientRequest, Message};
    let live = invigorate::appliance::live::LiveView::start("127.0.0.1", 0)
        .await
        .unwrap();
    let mut request = format!("ws://127.0.0.1:{}", live.port())
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tokio_tungstenite::connect_async(request).await.unwrap();
    let mut advertised = vec![];
    let mut capabilities = None;
    while advertised.len() < 14 {
        let Message::Text(t) = ws.next().await.unwrap().unwrap() else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&t).unwrap();
        match v["op"].as_str() {
            Some("serverInfo") => capabilities = Some(v["capabilities"].clone()),
            Some("advertise") => advertised.extend(v["channels"].as_array().unwrap().clone()),
            _ => {}
        }
    }
    let capabilities = capabilities.expect("a serverInfo first");
    assert!(
        !capabilities.to_string().contains("clientPublish"),
        "{capabilities}"
    );
    let subscriptions: Vec<serde_json::Value> = advertised
        .iter()
        .enumerate()
        .map(|(i, c)| serde_json::json!({ "id": i, "channelId": c["id"] }))
        .collect();
    ws.send(Message::Text(
        serde_json::json!({ "op": "subscribe", "subscriptions": subscriptions })
            .to_string()
            .into(),
    ))
    .await
    .unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let received = tokio::spawn(async move {
        let mut got: Vec<(u32, Vec<u8>)> = vec![];
        while let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_secs(20), ws.next()).await {
            if let Message::Binary(b) = m {
                // Opcode 1 (message data), subscription id, log time, payload.
                if b[0] == 1 {
                    let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    got.push((id, b[13..].to_vec()));
                }
            }
        }
        got
    });
    let pictures = log("live-pictures");
    std::fs::create_dir_all(&pictures).unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17567, log("live")).unwrap();
    spec.png_dir = Some(pictures);
    spec.live = Some(live.clone());
    let (report, _, _) = demo_episode(spec).await.unwrap();
    live.stop();
    let got = received.await.unwrap();
    let mut in_log: std::collections::BTreeMap<String, usize> = Default::default();
    for m in record::messages(&report.log).unwrap() {
        *in_log.entry(m.topic).or_default() += 1;
    }
    let mut live_counts: std::collections::BTreeMap<String, usize> = Default::default();
    for (sub, payload) in &got {
        let c = &advertised[*sub as usize];
        let topic = c["topic"].as_str().unwrap().to_string();
        match c["schemaName"].as_str().unwrap() {
            "foxglove.CompressedImage" => {
                assert_eq!(
                    CompressedImage::decode(payload.as_slice()).unwrap().format,
                    "jpeg"
                )
            }
            "foxglove.ImageAnnotations" => {
                assert!(!ImageAnnotations::decode(payload.as_slice())
                    .unwrap()
                    .points
                    .is_empty())
            }
            "foxglove.Log" => {
                Log::decode(payload.as_slice()).unwrap();
            }
            "foxglove.FrameTransforms" => {
                assert_eq!(
                    FrameTransforms::decode(payload.as_slice())
                        .unwrap()
                        .transforms
                        .len(),
                    1
                )
            }
            "foxglove.PointCloud" => {
                assert_eq!(
                    PointCloud::decode(payload.as_slice()).unwrap().point_stride,
                    16
                )
            }
            "foxglove.SceneUpdate" => {
                assert!(!SceneUpdate::decode(payload.as_slice())
                    .unwrap()
                    .entities
                    .is_empty())
            }
            "foxglove.PosesInFrame" => {
                assert!(!PosesInFrame::decode(payload.as_slice())
                    .unwrap()
                    .poses
                    .is_empty())
            }
            name => {
                assert_eq!(c["encoding"], "json", "{name}");
                serde_json::from_slice::<serde_json::Value>(payload).unwrap();
            }
        }
        *live_counts.entry(topic).or_default() += 1;
    }
    assert_eq!(in_log.len(), 14, "{in_log:?}");
    assert_eq!(live_counts, in_log);
}

/// `monitor --foxglove`: the appliance mirrors its log over Zenoh, and a live view in another
/// session (the monitor, which the appliance connects to) serves it again. A viewer there gets
/// every channel written per decision message for message and byte for byte as the log holds it,
/// and nothing the log does not hold.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_monitor_serves_the_appliances_log_to_a_foxglove_viewer() {
    use invigorate::appliance::{live::LiveView, live_client::LiveClient};
    let monitor = listening_peer(17569).await;
    let live = LiveView::start("127.0.0.1", 0).await.unwrap();
    let relay = live.relay(&monitor).await.unwrap();
    let channels = record::log_channels().unwrap().len();
    let viewer = LiveClient::connect(live.port(), channels).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let pictures = log("monitor-live-pictures");
    std::fs::create_dir_all(&pictures).unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17568, log("monitor-live")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17569".into()];
    spec.png_dir = Some(pictures);
    let (report, _, _) = demo_episode(spec).await.unwrap();
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let mut in_log: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
    for m in record::messages(&report.log).unwrap() {
        let e = in_log.entry(m.topic).or_default();
        e.0 += 1;
        e.1 += m.data.len();
    }
    let got = viewer.received.lock().unwrap().clone();
    for topic in [
        "/camera/image",
        "/camera/annotations",
        "/invigorate/belief",
        "/invigorate/plan",
        "/tf",
        "/scene/cloud",
        "/scene/objects",
        "/scene/arm_path",
    ] {
        assert!(in_log.contains_key(topic), "the log has no {topic}");
        assert_eq!(got.get(topic), in_log.get(topic), "{topic}");
    }
    for (topic, (n, _)) in &got {
        let (logged, _) = in_log[topic];
        assert!(*n <= logged, "{topic}: {n} relayed, {logged} in the log");
    }
    use std::sync::atomic::Ordering::Relaxed;
    assert_eq!(relay.ignored.load(Relaxed), 0);
    assert!(relay.relayed.load(Relaxed) >= got.values().map(|v| v.0).sum::<usize>());
    live.stop();
}

/// A bridge built from zenoh-bridge-ros1's main branch with `bridge_namespace = "fetch7"`: the same
/// setting in the graph file puts every key in that scheme, and the episode runs as with a released
/// bridge.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_namespaced_bridge_is_served_when_the_graph_file_names_its_namespace() {
    let watcher = listening_peer(17534).await;
    let released = hear(&watcher, &keys::ARM.goal_topic()).await;
    let spaced = watcher
        .declare_subscriber(keys::ros_pattern("fetch7", &keys::ARM.goal_topic()))
        .await
        .unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17533, log("namespaced")).unwrap();
    spec.config.zenoh.bridge_namespace = "fetch7".into();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17534".into()];
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    let goal = spaced.try_recv().unwrap().expect("arm goals under fetch7");
    assert_eq!(
        goal.key_expr().as_str(),
        "636f6e74726f6c5f6d7367732f466f6c6c6f774a6f696e745472616a6563746f7279416374696f6e476f616c/\
         cff5c1d533bf2f82dd0138d57f4304bb/fetch7/arm_controller/follow_joint_trajectory/goal"
    );
    assert!(released.try_recv().unwrap().is_none());
}

/// Everything the appliance put on ROS topics in a whole episode (a pointed question, grasps, the
/// hand-over, speech), heard by a third peer on `**`, is a topic the shipped bridge config relays
/// towards the robot's ROS nodes (config/zenoh-bridge-ros1.json5's subscriber list).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_ros_topic_the_appliance_puts_is_in_the_bridges_allow_list() {
    let watcher = listening_peer(17584).await;
    let all = watcher.declare_subscriber("**").await.unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17583, log("allow-list")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17584".into()];
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/zenoh-bridge-ros1.json5"),
    )
    .unwrap();
    let config = zenoh::Config::from_json5(&text).unwrap();
    let relayed: serde_json::Value = serde_json::from_str(
        &config
            .get_json("plugins/ros1/subscriber_topic_custom_bridging_mode")
            .unwrap(),
    )
    .unwrap();
    let mut put = std::collections::BTreeSet::new();
    while let Ok(Some(s)) = all.try_recv() {
        put.extend(keys::ros_topic(s.key_expr().as_str()));
    }
    let _ = watcher.close().await;
    for t in [
        "/arm_controller/follow_joint_trajectory/goal",
        "/gripper_controller/gripper_action/goal",
        "/invigorate/say",
    ] {
        assert!(put.contains(t), "{t} not put: {put:?}");
    }
    for t in &put {
        assert_eq!(
            relayed.get(t),
            Some(&serde_json::json!("auto")),
            "{t} is not relayed"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_monitor_receives_the_belief_stream() {
    // The monitor listens; the appliance connects to it as well as listening for the robot.
    let monitor = listening_peer(17512).await;
    let sub = monitor
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17502, log("monitor")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17512".into()];
    let episode = tokio::spawn(demo_episode(spec));
    let mut kinds = std::collections::BTreeSet::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
    while !kinds.contains("end") {
        let s = tokio::time::timeout_at(deadline, sub.recv_async())
            .await
            .expect("monitor stream")
            .unwrap();
        let kind = s
            .key_expr()
            .as_str()
            .rsplit('/')
            .next()
            .unwrap()
            .to_string();
        let ev: invigorate_msg::MonitorEvent =
            serde_json::from_slice(&s.payload().to_bytes()).unwrap();
        assert_eq!(ev.kind(), kind, "an event on its kind's key");
        if let invigorate_msg::MonitorEvent::Belief { targets } = &ev {
            let total: f64 = targets.iter().map(|g| g.p).sum();
            assert!(
                (total - 1.0).abs() < 1e-9,
                "target distribution sums to {total}"
            );
        }
        kinds.insert(kind);
    }
    episode.await.unwrap().unwrap();
    for k in ["belief", "decision", "question", "answer", "percept"] {
        assert!(
            kinds.contains(k),
            "no {k} on the monitoring stream: {kinds:?}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_arm_controller_ends_in_a_safe_stop_with_the_log_complete() {
    let mut spec = DemoSpec::new(5, 17503, log("silent")).unwrap();
    spec.faults.silent_arm = true;
    for t in &mut spec.config.tasks {
        if t.kind == "robot" {
            t.deadline_ms = 400;
        }
    }
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    // The deadline is the trajectory's own duration plus the 400 ms margin.
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("expected a safe stop, got {:?}", report.end)
    };
    let prefix = "arm_controller/follow_joint_trajectory: no result within ";
    let ms: u64 = why
        .split_once(prefix)
        .and_then(|(_, rest)| rest.split_once(" ms"))
        .and_then(|(n, _)| n.parse().ok())
        .unwrap_or_else(|| panic!("{why}"));
    assert!((1_400..30_400).contains(&ms), "{why}");
    assert_eq!(outcome.handed_over, None);
    let (_, steps) = record::read(&report.log).unwrap();
    assert_eq!(steps, report.steps);
    assert!(replay(&report.log).unwrap().1.is_empty());
}

/// The log's health lines, in order.
fn health_lines(log: &std::path::Path) -> Vec<String> {
    record::read_events(log)
        .unwrap()
        .into_iter()
        .filter(|l| l.starts_with("health: ") && l.contains(" task "))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panicking_network_task_is_restarted_and_the_episode_goes_on() {
    let mut spec = DemoSpec::new(5, 17504, log("panic")).unwrap();
    spec.panics.perceive_step = Some(1);
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    assert_eq!(
        health_lines(&report.log),
        ["health: perceive task panicked; restart 1/3 after back-off, robot held still"]
    );
    assert!(replay(&report.log).unwrap().1.is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn camera_in_and_joints_in_are_supervised_like_every_task() {
    let mut spec = DemoSpec::new(5, 17516, log("panic-inputs")).unwrap();
    spec.panics.camera_in_frame = Some(1);
    spec.panics.joints_in_message = Some(3);
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    let mut lines = health_lines(&report.log);
    lines.sort();
    assert_eq!(
        lines,
        [
            "health: camera task panicked; restart 1/3 after back-off, robot held still",
            "health: joints task panicked; restart 1/3 after back-off, robot held still",
        ]
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_task_that_fails_more_often_than_allowed_ends_in_a_safe_stop() {
    let mut spec = DemoSpec::new(5, 17517, log("panic-give-up")).unwrap();
    spec.config.max_restarts = 0;
    spec.panics.perceive_step = Some(1);
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop("perceive task panicked 1 times".into())
    );
    assert_eq!(outcome.handed_over, None);
    assert!(report.steps.is_empty(), "nothing was planned");
    assert_eq!(
        health_lines(&report.log),
        ["health: perceive task panicked again after 0 restarts; stopping"]
    );
}

/// The episode's event lines with their log times (epoch ns), in order.
fn timed_events(log: &std::path::Path) -> Vec<(u64, String)> {
    record::messages(log)
        .unwrap()
        .into_iter()
        .filter(|m| m.topic == "/invigorate/events")
        .map(|m| {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            (m.log_time, v["text"].as_str().unwrap().to_string())
        })
        .collect()
}

/// Waits (a minute at most) for the message on `cue` that `is_cue` picks, then answers `text` from
/// `person` on `answer_key`, as the person would.
async fn answer_on_cue(
    cue: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    is_cue: impl Fn(&[u8]) -> bool,
    person: &zenoh::Session,
    answer_key: &str,
    text: &str,
) {
    loop {
        let s = tokio::time::timeout(Duration::from_secs(60), cue.recv_async())
            .await
            .expect("the cue within a minute")
            .unwrap();
        if is_cue(&s.payload().to_bytes()) {
            person
                .put(answer_key, ros1::encode_string(text))
                .await
                .unwrap();
            return;
        }
    }
}

/// `sub` heard a cancel of every goal (actionlib's empty goal id): the safe stop reached it.
fn assert_stopped_all(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    what: &str,
) {
    let cancel = sub
        .try_recv()
        .unwrap()
        .unwrap_or_else(|| panic!("no cancel: {what}"));
    let id = ros1::decode_goal_id(&cancel.payload().to_bytes()).unwrap();
    assert_eq!(
        id,
        ros1::GoalId {
            stamp_ns: 0,
            id: String::new()
        },
        "{what}"
    );
}

/// The one event line containing `what` (there must be exactly one).
fn one_line_with<'a>(events: &'a [String], what: &str) -> &'a str {
    let lines: Vec<&String> = events.iter().filter(|e| e.contains(what)).collect();
    assert_eq!(lines.len(), 1, "lines with {what:?}: {events:#?}");
    lines[0]
}

/// The first event line containing `what`: its index and log time.
fn event_at(events: &[(u64, String)], what: &str) -> (usize, u64) {
    events
        .iter()
        .position(|(_, e)| e.contains(what))
        .map(|i| (i, events[i].0))
        .unwrap_or_else(|| panic!("no event with {what:?} in {events:#?}"))
}

/// At the hand-over the gripper opens only after the person says they have the object: the robot
/// offers it, the simulated person answers, then the release goes out (the simulated robot counts
/// an object let go of before the person took it as dropped, not handed over). The log shows the
/// order, and the release is a robot report of its own after the answer.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_gripper_opens_at_the_hand_over_only_once_the_person_has_the_object() {
    let spec = DemoSpec::new(5, 17580, log("hand-over")).unwrap();
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    assert_eq!(outcome.dropped, None);
    let events = timed_events(&report.log);
    let (offer, _) = event_at(&events, "robot: \"Here you go.");
    let (taken, taken_at) = event_at(&events, "person: \"thank you\" (has the object)");
    let (opened, _) = event_at(
        &events,
        "robot: the gripper opens at the hand-over pose (the person has it)",
    );
    assert!(offer < taken && taken < opened, "{events:#?}");
    assert!(!events.iter().any(|(_, e)| e.contains("Letting go")));
    // The release is the last robot report: one gripper goal at the open position, after the answer.
    let messages = record::messages(&report.log).unwrap();
    let last_robot = messages.iter().rfind(|m| m.topic == record::ROBOT).unwrap();
    assert!(last_robot.log_time >= taken_at);
    let full = record::read_log(&report.log).unwrap();
    assert_eq!(full.robot.last().unwrap().finished, 1);
    let Some(ActPlan::Grasp {
        hand_over: true,
        release: Some(invigorate_msg::ControllerCommand::Gripper { position, .. }),
        commands,
        ..
    }) = full.acts.last().map(|a| &a.output)
    else {
        panic!("{:?}", full.acts.last())
    };
    assert_eq!(*position, 0.1);
    assert!(matches!(
        commands.last(),
        Some(invigorate_msg::ControllerCommand::Arm(_))
    ));
    assert!(replay(&report.log).unwrap().1.is_empty());
}

/// Nobody answers at the hand-over: the arm holds the object out for the whole hold time, the
/// robot counts down aloud, then lets go (here nobody took it, so the simulated robot drops it).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_an_answer_the_hand_over_holds_for_the_hold_time_counting_down() {
    let mut spec = DemoSpec::new(5, 17581, log("hand-over-hold")).unwrap();
    spec.faults.mute_human = true;
    spec.config.hand_over_hold_ms = 2500;
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_eq!(report.end, EpisodeEnd::HandedOver(target));
    assert_eq!((outcome.handed_over, outcome.dropped), (None, Some(target)));
    let events = timed_events(&report.log);
    let (offer, offered_at) = event_at(&events, "robot: \"Here you go.");
    let (two, _) = event_at(&events, "robot: \"I will let go in 2.\"");
    let (one, _) = event_at(&events, "robot: \"1.\"");
    let (go, _) = event_at(&events, "robot: \"Letting go now.\"");
    let (opened, opened_at) = event_at(
        &events,
        "robot: the gripper opens at the hand-over pose (the hold time is over, nobody answered)",
    );
    assert!(
        offer < two && two < one && one < go && go < opened,
        "{events:#?}"
    );
    let held = Duration::from_nanos(opened_at - offered_at);
    assert!(
        held >= Duration::from_millis(2500) && held < Duration::from_millis(4500),
        "{held:?}"
    );
}

/// A robot clock 1 s behind the appliance's: the skew is said once in the log, and taken out of the
/// comparisons, so no look and no arm action waits for a state or frame "after" the motion (without
/// the correction every arm action would wait 500 ms and plan from where the arm was sent, saying
/// so, and every look would wait a second).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_clock_behind_the_hosts_is_warned_once_and_costs_no_waits() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17585, log("skew")).unwrap();
    spec.faults.clock_behind_ms = 1000;
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    let events = record::read_events(&report.log).unwrap();
    let warned = one_line_with(&events, "the robot's clock is");
    assert!(warned.contains("1.00 s behind this host's"), "{warned}");
    assert!(
        !events
            .iter()
            .any(|e| e.contains("no joint state stamped after the last motion")),
        "{events:#?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_person_who_never_answers_ends_in_a_safe_stop() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17505, log("mute")).unwrap();
    spec.faults.mute_human = true;
    spec.config.answer_timeout_ms = 500;
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop("no answer within 500 ms".into())
    );
    assert_eq!(outcome.handed_over, None);
    assert!(record::read(&report.log).is_ok());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_messages_on_every_input_key_are_reported_and_survived() {
    // The noise listens and the appliance connects to it, so it is heard from the episode's start.
    let noise = listening_peer(17596).await;
    let mut spec = DemoSpec::new(ASKING_SEED, 17506, log("malformed")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17596".into()];
    let ns = spec.config.zenoh.bridge_namespace.clone();
    let episode = tokio::spawn(demo_episode(spec));
    let garbage = vec![0xff, 0xff, 0xff, 0xff, 0x01];
    // Every key the simulated table's episode reads (the camera's image and cloud are the camera
    // path's: `a_damaged_frame...` and the decoders' fuzz targets cover them).
    let inputs = [
        keys::SIM_FRAME.to_string(),
        keys::ros_key(ros1::JOINT_STATE, &ns, keys::JOINT_STATES),
        keys::ros_key(ros1::STRING, &ns, keys::ANSWER),
        keys::ros_key(keys::ARM.result, &ns, &keys::ARM.result_topic()),
        keys::ros_key(keys::GRIPPER.result, &ns, &keys::GRIPPER.result_topic()),
        keys::ros_key(keys::HEAD.result, &ns, &keys::HEAD.result_topic()),
        keys::ros_key(keys::TORSO.result, &ns, &keys::TORSO.result_topic()),
    ];
    let spam = tokio::spawn(async move {
        for _ in 0..200 {
            for k in &inputs {
                noise.put(k.clone(), garbage.clone()).await.unwrap();
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        noise.close().await.unwrap();
    });
    let (report, outcome, target) = episode.await.unwrap().unwrap();
    spam.abort();
    assert_handed_over(&report, &outcome, target);
    assert!(replay(&report.log).unwrap().1.is_empty());
    // Each is reported: the streams' malformed counts, the controllers' results once each, and the
    // answers where they were read.
    let events = record::read_events(&report.log).unwrap();
    for stream in ["health: camera: ", "health: joints: "] {
        let line = one_line_with(&events, stream);
        assert!(line.contains(" malformed, dropped"), "{line}");
    }
    for controller in [
        "arm_controller/follow_joint_trajectory",
        "gripper_controller/gripper_action",
    ] {
        one_line_with(
            &events,
            &format!("robot link: {controller}: dropping a malformed result ("),
        );
    }
    assert!(
        events
            .iter()
            .any(|e| e.contains("dropping a malformed answer")
                || e.contains("given before the question: \"(malformed: ")),
        "{events:#?}"
    );
}

/// The real-scene group's photos (third-party, beside the repository, or where INVIGORATE_SHARED
/// says); the group's tests are ignored where they are not.
fn real_scenes() -> PathBuf {
    let beside = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    invigorate_vision::real_scenes::required(&beside)
}

fn detector() -> std::sync::Arc<invigorate_vision::nanodet::Detector> {
    let w = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/nanodet-coco.safetensors");
    std::sync::Arc::new(invigorate_vision::nanodet::Detector::load(&w).unwrap())
}

/// A real-scene photo (nus_single/images/`file`) streamed as the head camera by the photo stand-in
/// robot on `port`, with the appliance's config and session listening there; the person answers
/// every pointed question "no" and, asked to say more, `open_reply` (None: not at all).
async fn photo_table(
    file: &str,
    port: u16,
    open_reply: Option<&str>,
    removable: Vec<invigorate::standin::photo_robot::Removable>,
) -> PhotoTable {
    photo_table_with(file, port, |r| {
        r.open_reply = open_reply.map(String::from);
        r.removable = removable;
    })
    .await
}

type PhotoTable = (
    invigorate::appliance::ApplianceConfig,
    zenoh::Session,
    zenoh::Session,
    tokio::sync::watch::Sender<bool>,
    tokio::task::JoinHandle<anyhow::Result<()>>,
);

/// As `photo_table`, the stand-in robot arranged by `arrange` (its person saying "no" to every
/// pointed question unless given replies).
async fn photo_table_with(
    file: &str,
    port: u16,
    arrange: impl FnOnce(&mut invigorate::standin::photo_robot::PhotoRobot),
) -> PhotoTable {
    let photo = invigorate_vision::nanodet::preprocess::read_image(
        &real_scenes().join("nus_single/images").join(file),
    )
    .unwrap();
    let mut config = invigorate::appliance::ApplianceConfig::load(None).unwrap();
    config.zenoh.listen = vec![format!("tcp/127.0.0.1:{port}")];
    let appliance = config.zenoh.open().await.unwrap();
    let ns = config.zenoh.bridge_namespace.clone();
    let mut stand_in = invigorate::standin::photo_robot::PhotoRobot::new(photo, Some(vec![]));
    arrange(&mut stand_in);
    let (robot, stop, task) = stand_in.spawn(port, ns).await.unwrap();
    (config, appliance, robot, stop, task)
}

/// As `photo_table_with`, every question left to the photo benchmark's scripted person: yes where the
/// robot points at a box over `target`, no elsewhere, `description` when asked to say more. The
/// person's task returns the questions it answered.
async fn photo_table_with_person(
    file: &str,
    port: u16,
    target: [f64; 4],
    description: &str,
) -> (
    PhotoTable,
    tokio::task::JoinHandle<anyhow::Result<Vec<invigorate::photo_bench::Heard>>>,
) {
    let table = photo_table_with(file, port, |r| {
        r.replies = None;
        r.open_reply = None;
    })
    .await;
    let person = tokio::spawn(invigorate::photo_bench::scripted_person(
        table.2.clone(),
        table.0.zenoh.bridge_namespace.clone(),
        target,
        description.into(),
        table.3.subscribe(),
    ));
    (table, person)
}

/// The episode handed over an object whose box, as last perceived, covers `labelled` (IoU >= 0.5).
fn handed_over_as_last_seen(report: &invigorate::appliance::EpisodeReport, labelled: [f64; 4]) {
    handed_over_as_last_seen_at(report, labelled, 0.5)
}

/// As `handed_over_as_last_seen`, at IoU `min_iou` or more.
fn handed_over_as_last_seen_at(
    report: &invigorate::appliance::EpisodeReport,
    labelled: [f64; 4],
    min_iou: f64,
) {
    let EpisodeEnd::HandedOver(id) = report.end else {
        panic!("{:?}", report.end)
    };
    let last = report
        .steps
        .iter()
        .rev()
        .find_map(|s| match &s.input {
            invigorate::appliance::planning::PlanInput::Percept { observation } => {
                observation.object(id).cloned()
            }
            _ => None,
        })
        .expect("a percept of the object handed over");
    let iou = invigorate_vision::pool::iou(&last.bbox, &labelled);
    assert!(iou >= min_iou, "handed over {last:?}: IoU {iou:.2}");
}

/// The episode handed over the object whose box covers `labelled` (IoU >= 0.5); its first percept
/// and that object.
fn handed_over_the_object_at(
    report: &invigorate::appliance::EpisodeReport,
    labelled: [f64; 4],
) -> (invigorate_msg::Observation, invigorate_msg::SeenObject) {
    let EpisodeEnd::HandedOver(id) = report.end else {
        panic!("{:?}", report.end)
    };
    let invigorate::appliance::planning::PlanInput::Percept { observation } =
        &report.steps[0].input
    else {
        panic!("the first step is a percept")
    };
    let d = observation.object(id).unwrap().clone();
    let iou = invigorate_vision::pool::iou(&d.bbox, &labelled);
    assert!(
        iou >= 0.5,
        "handed over {d:?}: IoU {iou:.2} with {labelled:?}"
    );
    (observation.clone(), d)
}

/// `run`'s camera path with G-Net (the shipped weights) grounding `say`, logging to `log(name)`.
fn with_gnet(config: invigorate::appliance::ApplianceConfig, say: &str, name: &str) -> CameraRun {
    let mut run = CameraRun::new(config, detector(), say, log(name));
    run.grounding = Some(grounding());
    run
}

fn grounding() -> std::sync::Arc<invigorate_gnet::Grounding> {
    let w = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights");
    let g = invigorate_gnet::Grounding::new(
        invigorate_gnet::GNet::load(&w.join("gnet.safetensors")).unwrap(),
        invigorate_gnet::WordVectors::load(&w.join("glove-6b-50d-top.safetensors")).unwrap(),
    );
    std::sync::Arc::new(invigorate::boot::with_encoder_if_needed(g).unwrap())
}

/// G-Net on `run`'s path: a word nobody taught the robot ("zxqv") does not end the request; it is
/// left out, said on the monitor and in the log, and the robot hands over the yellow cup of
/// nus_single/4.jpeg (grounding.json: [763, 385, 973, 645]) among the objectness-kept candidates
/// (the photo benchmark's scripted person: yes to a question pointing at a box over the cup, no to
/// any other, "the yellow cup" when asked to say more).
/// The shipped weights were trained on this photo: this checks the wiring, not the accuracy
/// (`invigorate ground eval` measures that, leave-one-photo-out).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn with_gnet_an_unknown_word_is_left_out_and_the_named_object_handed_over() {
    let ((config, appliance, robot, stop, task), person) = photo_table_with_person(
        "4.jpeg",
        17555,
        [763.0, 385.0, 973.0, 645.0],
        "the yellow cup",
    )
    .await;
    let mut feed = invigorate::monitor_feed::MonitorFeed::open(appliance.clone())
        .await
        .unwrap();
    let mut run = with_gnet(config, "pass me the zxqv yellow cup", "gnet-unknown");
    let pictures = std::env::temp_dir().join(format!(
        "invigorate-test-{}-gnet-pictures",
        std::process::id()
    ));
    std::fs::create_dir_all(&pictures).unwrap();
    run.png_dir = Some(pictures.clone());
    let report = tokio::time::timeout(Duration::from_secs(120), run.run(appliance.clone()))
        .await
        .expect("the episode ends")
        .unwrap();
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    person.await.unwrap().unwrap();
    let (observation, _) = handed_over_the_object_at(&report, [763.0, 385.0, 973.0, 645.0]);
    // A picture of the decision on the camera image (the photo with its side and foot panels).
    if invigorate::appliance::annotate::font_ready() {
        let (w, h) =
            image::image_dimensions(real_scenes().join("nus_single/images/4.jpeg")).unwrap();
        let png = image::open(pictures.join("step-01.png")).unwrap();
        assert_eq!((png.width(), png.height()), (w + 320, h + 60));
    }
    std::fs::remove_dir_all(&pictures).ok();
    // Q-Net captioned every candidate, and its critic's listener distribution reached the planner.
    assert_eq!(observation.interpretations.len(), observation.objects.len());
    for o in &observation.objects {
        let p: f64 = observation.interpretations[&o.id].iter().map(|i| i.p).sum();
        assert!(p > 0.95 && p <= 1.0 + 1e-6, "{}: {p}", o.caption);
        assert!(o.caption.starts_with("the "), "{}", o.caption);
    }
    // The objectness kept fewer candidates than NanoDet's 20 proposals.
    assert!(
        observation.objects.len() < 15,
        "{} candidates",
        observation.objects.len()
    );
    let mut request = None;
    while let Ok(Some(e)) = tokio::time::timeout(Duration::from_millis(500), feed.next()).await {
        if let Ok(invigorate_msg::MonitorEvent::Request { unknown, .. }) =
            serde_json::from_slice(&e.payload)
        {
            request = Some(unknown);
        }
    }
    assert_eq!(request, Some(vec!["zxqv".to_string()]));
    let events = record::read_events(&report.log).unwrap();
    assert!(
        events
            .iter()
            .any(|e| e.ends_with("left out (unknown): zxqv")),
        "the log names the unknown word: {events:?}"
    );
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

/// `invigorate run`'s path on a real photo: the photo stand-in robot streams nus_single/1.jpeg as the
/// head camera with a table cloud, the appliance detects, tracks, grounds "the apple" with the
/// lexical stand-in, grasps and hands over the object whose box is the labelled apple's
/// (grounding.json: [757, 574, 1032, 874]), and the log replays with identical decisions.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn a_real_photo_episode_hands_over_the_named_object() {
    let (config, appliance, robot, stop, task) = photo_table("1.jpeg", 17514, None, vec![]).await;
    let report = CameraRun::new(config, detector(), "pass me the apple", log("photo"))
        .run(appliance.clone())
        .await
        .unwrap();
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    let (_, d) = handed_over_the_object_at(&report, [757.0, 574.0, 1032.0, 874.0]);
    // The grasp aimed at the table cloud under the apple's box: the stand-in's table plane.
    let g = d.grasp_point.expect("cloud points behind the box");
    assert!(
        (g[2] - 0.75).abs() < 1e-6 && (0.55..0.95).contains(&g[0]),
        "{g:?}"
    );
    let (n, diffs) = replay(&report.log).unwrap();
    assert_eq!(n, report.steps.len());
    assert!(diffs.is_empty(), "{diffs:?}");
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

/// An expression with a word the robot does not know is refused by name before anything moves,
/// and the person hears why.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unknown_word_is_refused_by_name_and_said() {
    let mut config = invigorate::appliance::ApplianceConfig::load(None).unwrap();
    config.zenoh.listen = vec!["tcp/127.0.0.1:17515".into()];
    let appliance = config.zenoh.open().await.unwrap();
    let listener = ZenohSettings::peer_connecting_to("tcp/127.0.0.1:17515")
        .open()
        .await
        .unwrap();
    let said = hear(&listener, keys::SAY).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let e = CameraRun::new(config, detector(), "pass me the gizmo", log("unknown-word"))
        .run(appliance.clone())
        .await
        .err()
        .expect("the episode is refused")
        .to_string();
    assert!(e.contains("'gizmo'"), "{e}");
    let s = tokio::time::timeout(Duration::from_secs(5), said.recv_async())
        .await
        .unwrap()
        .unwrap();
    let text = ros1::decode_string(&s.payload().to_bytes()).unwrap();
    assert!(text.contains("'gizmo'"), "{text}");
    assert!(record::read(&log("unknown-word")).is_ok());
    let _ = listener.close().await;
    let _ = appliance.close().await;
}

/// Camera-in for a real robot: a real photo crosses Zenoh as a sensor_msgs/Image (bgr8, as the Fetch's
/// driver can send it) and the real detector finds exactly what it finds on the photo itself; a
/// damaged message before it is refused by name and loses nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn a_camera_image_over_zenoh_reaches_the_detector_intact() {
    let scenes = real_scenes();
    let photo = invigorate_vision::nanodet::preprocess::read_image(
        &scenes.join("nus_single/images/2.jpeg"),
    )
    .unwrap();
    let det = detector();
    let direct = det.detect(&photo).unwrap();

    let endpoint = "tcp/127.0.0.1:17513";
    let appliance = ZenohSettings {
        listen: vec![endpoint.into()],
        ..Default::default()
    }
    .open()
    .await
    .unwrap();
    let sub = hear(&appliance, keys::HEAD_CAMERA_IMAGE).await;
    let robot = ZenohSettings::peer_connecting_to(endpoint)
        .open()
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let bgr: Vec<u8> = photo
        .as_raw()
        .chunks_exact(3)
        .flat_map(|p| [p[2], p[1], p[0]])
        .collect();
    let msg = ros1::encode_image(&ros1::Image {
        seq: 1,
        stamp_ns: 5,
        frame_id: "head_camera_rgb_optical_frame".into(),
        height: photo.height(),
        width: photo.width(),
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: 3 * photo.width(),
        data: bgr,
    });
    let key = keys::ros_key(ros1::IMAGE, "", keys::HEAD_CAMERA_IMAGE);
    // Blocking, not Zenoh's default of dropping when the queue is full: this test is about the
    // bytes, and on a loaded machine a 5.5 MB put may otherwise be dropped.
    let block = zenoh::qos::CongestionControl::Block;
    robot
        .put(&key, msg[..1000].to_vec())
        .congestion_control(block)
        .await
        .unwrap();
    robot
        .put(&key, msg)
        .congestion_control(block)
        .await
        .unwrap();

    let recv = || async {
        let s = tokio::time::timeout(Duration::from_secs(10), sub.recv_async())
            .await
            .expect("an image arrives")
            .unwrap();
        invigorate::appliance::camera::rgb_from_message(&s.payload().to_bytes())
    };
    let e = recv().await.unwrap_err().to_string();
    assert!(e.contains("sensor_msgs/Image: truncated"), "{e}");
    let rgb = recv().await.unwrap();
    assert_eq!(rgb, photo);
    let over_zenoh = det.detect(&rgb).unwrap();
    assert_eq!(over_zenoh.proposals, direct.proposals);
    assert!(!direct.proposals.is_empty());
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

/// The G-Net stand-in on the real scenes' 31 referring expressions (BENCHMARKS.md, `invigorate ground
/// eval`): NanoDet covers 27 of the labelled objects with a proposal, the lexical grounder picks the
/// right one first for 13.
#[test]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
fn the_lexical_grounder_reaches_its_measured_accuracy_on_the_real_scenes() {
    let scenes = real_scenes();
    let results = invigorate::ground_eval::evaluate(&detector(), &scenes).unwrap();
    assert_eq!(results.len(), 31);
    assert!(results.iter().all(|r| r.error.is_none()));
    let reachable = results.iter().filter(|r| r.reachable).count();
    let right = results.iter().filter(|r| r.correct).count();
    assert_eq!(reachable, 27);
    assert!(right >= 13, "{right} of 31 right");
    let apple = results.iter().find(|r| r.expr == "the apple").unwrap();
    assert!(
        apple.correct && apple.target_score > 0.99 && apple.best_other < 0.7,
        "{apple:?}"
    );
    // The camera backend's observation model now comes from G-Net's leave-one-photo-out scores
    // (`invigorate ground fit-model`), not from these.
    let committed: invigorate_planner::ObservationSamples =
        serde_json::from_str(invigorate::defaults::OBSERVATION_MODEL_CAMERA_JSON).unwrap();
    assert!(committed.source.contains("G-Net"), "{}", committed.source);
}

/// The shipped graph with perception (and its camera-in) moved to host "gpu".
fn graph_with_remote_perception() -> String {
    let text = invigorate::appliance::APPLIANCE_TOML;
    let moved = text
        .replace("id = \"camera\"\n", "id = \"camera\"\nhost = \"gpu\"\n")
        .replace("id = \"perceive\"\n", "id = \"perceive\"\nhost = \"gpu\"\n");
    assert_eq!(moved.matches("host = \"gpu\"").count(), 2);
    moved
}

/// Kills the served task when the test ends, however it ends.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A network namespace joined to this one by a veth pair: `10.201.K.1` here, `10.201.K.2` there.
/// Deleted (with its end of the pair) when dropped.
struct NetNs {
    name: String,
    here: String,
}

impl NetNs {
    /// None where the machine does not allow it (no iproute2, no CAP_NET_ADMIN): said on stderr.
    fn create(k: u8) -> Option<NetNs> {
        let pid = std::process::id();
        let ns = NetNs {
            name: format!("inv-{pid}-{k}"),
            here: format!("inva{k}{}", pid % 100_000),
        };
        let there = format!("invb{k}{}", pid % 100_000);
        let ip = |args: &[&str]| {
            std::process::Command::new("ip")
                .args(args)
                .output()
                .map_err(|e| e.to_string())
                .and_then(|o| {
                    if o.status.success() {
                        Ok(())
                    } else {
                        Err(String::from_utf8_lossy(&o.stderr).trim().to_string())
                    }
                })
        };
        let (a, b) = (format!("10.201.{k}.1/30"), format!("10.201.{k}.2/30"));
        let steps: [&[&str]; 8] = [
            &["netns", "add", &ns.name],
            &[
                "link", "add", &ns.here, "type", "veth", "peer", "name", &there,
            ],
            &["link", "set", &there, "netns", &ns.name],
            &["addr", "add", &a, "dev", &ns.here],
            &["link", "set", &ns.here, "up"],
            &["-n", &ns.name, "addr", "add", &b, "dev", &there],
            &["-n", &ns.name, "link", "set", &there, "up"],
            &["-n", &ns.name, "link", "set", "lo", "up"],
        ];
        for step in steps {
            if let Err(e) = ip(step) {
                eprintln!(
                    "no network namespaces here (ip {}: {e}); the loopback test stands",
                    step.join(" ")
                );
                return None;
            }
        }
        Some(ns)
    }
}

impl Drop for NetNs {
    fn drop(&mut self) {
        let _ = std::process::Command::new("ip")
            .args(["link", "del", &self.here])
            .output();
        let _ = std::process::Command::new("ip")
            .args(["netns", "del", &self.name])
            .output();
    }
}

/// The episode of `ASKING_SEED` in one process, then again with perceive and its camera-in served
/// by `invigorate serve` in another process (inside the network namespace `ns`, if given) that
/// connects to this one at `host`:`ports.1`. Asserts both hand over the target, the served run says
/// where perceive ran, and every percept, answer and decision is the one-process run's.
async fn served_elsewhere(ports: (u16, u16), name: &str, ns: Option<&NetNs>, host: &str) {
    let (one, one_outcome, target) =
        demo_episode(DemoSpec::new(ASKING_SEED, ports.0, log(&format!("{name}-one"))).unwrap())
            .await
            .unwrap();
    assert_handed_over(&one, &one_outcome, target);
    // This process keeps plan, act and the robot link, and routes (so the simulated robot's frames
    // reach the other process); `invigorate serve` runs perceive and its camera-in.
    let text = graph_with_remote_perception();
    let graph_file = std::env::temp_dir().join(format!(
        "invigorate-test-{}-{name}.toml",
        std::process::id()
    ));
    std::fs::write(&graph_file, &text).unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, ports.1, log(&format!("{name}-two"))).unwrap();
    spec.config = invigorate::appliance::ApplianceConfig::from_toml(&text).unwrap();
    spec.config.zenoh.mode = "router".into();
    let endpoint = format!("tcp/{host}:{}", ports.1);
    if host != "127.0.0.1" {
        spec.listen_also = vec![endpoint.clone()];
    }
    let episode = tokio::spawn(demo_episode(spec));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut command = match ns {
        Some(ns) => {
            let mut c = std::process::Command::new("ip");
            c.args(["netns", "exec", &ns.name, env!("CARGO_BIN_EXE_invigorate")]);
            c
        }
        None => std::process::Command::new(env!("CARGO_BIN_EXE_invigorate")),
    };
    let _served = Child(
        command
            .args(["serve", "--config"])
            .arg(&graph_file)
            .args(["--task", "perceive", "--simulated", "--connect", &endpoint])
            .spawn()
            .unwrap(),
    );
    let (two, two_outcome, target2) = episode.await.unwrap().unwrap();
    assert_eq!(target2, target);
    assert_handed_over(&two, &two_outcome, target);
    let events = record::read_events(&two.log).unwrap();
    assert!(
        events.contains(&"graph: task 'perceive' is served on host 'gpu'".to_string()),
        "{events:?}"
    );
    // Every percept, answer and decision as in one process.
    assert_eq!(two.steps, one.steps);
    assert!(replay(&two.log).unwrap().1.is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn perception_served_by_another_process_gives_the_one_process_decisions() {
    served_elsewhere((17518, 17519), "loopback", None, "127.0.0.1").await;
}

/// Where the machine allows it, the served perceive task runs on a second host: a network namespace
/// of its own, reached over a veth pair, so the edge crosses a network interface (its loopback is
/// not ours).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn perception_on_a_second_host_across_a_veth_pair_gives_the_one_process_decisions() {
    let Some(ns) = NetNs::create(1) else { return };
    served_elsewhere((17529, 17530), "netns", Some(&ns), "10.201.1.1").await;
}

/// plan and act are deterministic: a panic in one would come back on the same input, so it is not
/// restarted: the robot is stopped, the episode ends with the reason, and the log is complete.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panic_in_act_stops_the_robot_with_the_reason_and_the_log_complete() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17532, log("act-panic")).unwrap();
    spec.panics.act_decision = Some(1);
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    let why = "act task panicked: injected act fault at decision 1";
    assert_eq!(report.end, EpisodeEnd::SafeStop(why.into()));
    assert_eq!((outcome.handed_over, outcome.removed.len()), (None, 0));
    let events = record::read_events(&report.log).unwrap();
    assert!(
        events.contains(&format!("health: {why}; stopping")),
        "{events:?}"
    );
    assert_eq!(events.last().unwrap(), &format!("end: SafeStop({why:?})"));
    // The decision it was given is on the log; nothing was acted on.
    let full = record::read_log(&report.log).unwrap();
    assert_eq!(full.steps.len(), 1);
    assert!(full.steps[0].output.decision.is_some());
    assert!(full.acts.is_empty() && full.robot.is_empty());
    assert!(replay(&report.log).unwrap().1.is_empty());
}

/// SIGTERM while the robot waits for an answer: the process stops the robot, closes the log and exits
/// non-zero with the reason (what a service manager sees).
#[test]
fn sigterm_ends_the_demo_with_a_non_zero_exit_naming_the_shutdown() {
    use std::io::BufRead;
    let log = log("sigterm");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_invigorate"))
        .args(["demo", "--interactive", "--port", "17535", "--log"])
        .arg(&log)
        .args(["--seed", &ASKING_SEED.to_string()])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Read stdout to its end on a thread of its own (a closed pipe would fail the demo's prints).
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
    let asked = rx.iter().any(|line| line.contains("robot: \"Do you mean"));
    assert!(asked, "the demo asked no question");
    let pid = child.id().to_string();
    let status = std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("error: safe stop: shut down (SIGINT/SIGTERM)"),
        "{stderr}"
    );
    let events = record::read_events(&log).unwrap();
    assert_eq!(
        events.last().map(String::as_str),
        Some("end: SafeStop(\"shut down (SIGINT/SIGTERM)\")")
    );
}

/// The appliance up before its robot: it waits, says so, and runs once the robot's joint states
/// flow; with no robot within the bound it stops, naming what it waited for, and nothing moves.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_appliance_up_before_its_robot_waits_bounded_and_then_runs() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17536, log("late-robot")).unwrap();
    spec.faults.start_after_ms = 1500;
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    let events = record::read_events(&report.log).unwrap();
    assert!(events.contains(
        &"waiting for the robot: no joint state on joint_states yet (up to 10000 ms)".to_string()
    ));
    let up = events
        .iter()
        .find_map(|e| e.strip_prefix("the robot is up after "))
        .expect("the robot came up");
    let ms: u64 = up.trim_end_matches(" ms").parse().unwrap();
    assert!((1000..10_000).contains(&ms), "{ms}");

    let mut spec = DemoSpec::new(ASKING_SEED, 17537, log("no-robot")).unwrap();
    spec.faults.start_after_ms = 5000;
    spec.config.robot_wait_ms = 600;
    let started = std::time::Instant::now();
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop("no robot: no joint state on joint_states within 600 ms".into())
    );
    assert!(started.elapsed() < Duration::from_secs(4));
    assert!(report.steps.is_empty());
    assert_eq!((outcome.handed_over, outcome.removed.len()), (None, 0));
}

/// A monitor started before the appliance (its first connect fails) shows the episode once the
/// appliance is up, from its first event ("ready", published before the monitor could hear it) to
/// its last, each once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_monitor_started_before_the_appliance_shows_the_whole_episode() {
    let session = ZenohSettings::peer_connecting_to("tcp/127.0.0.1:17538")
        .open()
        .await
        .unwrap();
    let mut feed = invigorate::monitor_feed::MonitorFeed::open(session)
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut spec = DemoSpec::new(ASKING_SEED, 17538, log("late-monitor")).unwrap();
    // The robot comes up a second later, so the episode is still running when the monitor's
    // connect retry gets through.
    spec.faults.start_after_ms = 1000;
    let episode = tokio::spawn(demo_episode(spec));
    let mut kinds = vec![];
    while kinds.last().map(String::as_str) != Some("end") {
        let e = tokio::time::timeout(Duration::from_secs(20), feed.next())
            .await
            .expect("the episode's events")
            .unwrap();
        kinds.push(e.kind);
    }
    let (report, outcome, target) = episode.await.unwrap().unwrap();
    assert_handed_over(&report, &outcome, target);
    assert_eq!(
        kinds.first().map(String::as_str),
        Some("ready"),
        "{kinds:?}"
    );
    for once in ["ready", "end"] {
        assert_eq!(kinds.iter().filter(|k| *k == once).count(), 1, "{kinds:?}");
    }
    // One question asked, one answer heard, one percept per planning step's perception.
    assert_eq!(
        kinds.iter().filter(|k| *k == "question").count(),
        report.questions
    );
    assert_eq!(
        kinds.iter().filter(|k| *k == "answer").count(),
        report.questions
    );
    let percepts = report
        .steps
        .iter()
        .filter(|s| {
            matches!(
                s.input,
                invigorate::appliance::planning::PlanInput::Percept { .. }
            )
        })
        .count();
    assert_eq!(kinds.iter().filter(|k| *k == "percept").count(), percepts);
}

/// The disk fills during the episode: the log's next write fails, the robot is stopped (every
/// trajectory controller told to, seen by a third peer) before any goal goes out, and the episode
/// ends with the write's error as its reason (the process would exit non-zero with it).
/// Port 17597 for the third peer.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_log_that_cannot_be_written_stops_the_robot_with_the_error() {
    let watcher = listening_peer(17597).await;
    let goals = [keys::ARM, keys::GRIPPER, keys::HEAD, keys::TORSO].map(|a| a.goal_topic());
    let mut heard_goals = vec![];
    for g in &goals {
        heard_goals.push(hear(&watcher, g).await);
    }
    let mut cancels = vec![];
    for a in [keys::ARM, keys::TORSO, keys::HEAD] {
        cancels.push(hear(&watcher, &a.cancel_topic()).await);
    }
    let mut spec = DemoSpec::new(ASKING_SEED, 17539, log("disk-full")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17597".into()];
    // The header (49 kB, the observation model) and the channels' schemas (44 kB) fit; the first
    // percept and planning step do not.
    spec.log_fails_after = Some(100_000);
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    for (sub, topic) in heard_goals.iter().zip(&goals) {
        assert!(sub.try_recv().unwrap().is_none(), "a goal on {topic}");
    }
    for c in &cancels {
        assert_stopped_all(c, "every trajectory controller stopped");
    }
    let _ = watcher.close().await;
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    assert!(
        why.starts_with("episode log: writing ") && why.contains("no space left after"),
        "{why}"
    );
    // Nothing was handed over or moved off the table after the failure.
    assert_eq!((outcome.handed_over, outcome.removed.len()), (None, 0));
}

/// An episode of `ASKING_SEED` on `port` routed by the appliance (router mode, the robot up 700 ms
/// after it) and another actionlib client of the arm: its session, once the robot's first joint
/// state reached it, and the episode. The other client reaches the robot through the appliance.
async fn episode_with_another_arm_client(
    port: u16,
    name: &str,
) -> (
    zenoh::Session,
    tokio::task::JoinHandle<
        anyhow::Result<(
            invigorate::appliance::EpisodeReport,
            invigorate::standin::sim_robot::SimOutcome,
            u32,
        )>,
    >,
) {
    let mut spec = DemoSpec::new(ASKING_SEED, port, log(name)).unwrap();
    spec.config.zenoh.mode = "router".into();
    spec.faults.start_after_ms = 700;
    let episode = tokio::spawn(demo_episode(spec));
    // A client's first connect must find the router listening.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let other = ZenohSettings {
        mode: "client".into(),
        ..ZenohSettings::peer_connecting_to(&format!("tcp/127.0.0.1:{port}"))
    }
    .open()
    .await
    .unwrap();
    let states = hear(&other, keys::JOINT_STATES).await;
    tokio::time::timeout(Duration::from_secs(10), states.recv_async())
        .await
        .expect("the robot comes up")
        .unwrap();
    (other, episode)
}

/// An arm goal that holds the tuck pose for 0.1 s, as another client would send it.
fn arm_goal_staying_tucked(goal: &ros1::GoalId) -> Vec<u8> {
    let motion = invigorate_motion::default_planner();
    let stay = invigorate_msg::JointTrajectory {
        joint_names: motion.kin.joint_names(),
        points: vec![invigorate_msg::TrajectoryPoint {
            positions: motion.kin.cfg.poses.tuck.to_vec(),
            velocities: vec![0.0; 7],
            accelerations: vec![0.0; 7],
            time_from_start: 0.1,
        }],
    };
    ros1::encode_trajectory_goal(goal, &stay)
}

/// Every Fetch controller is a SimpleActionServer: it recalls a goal stamped earlier than the last
/// one it accepted from any client. Another client's goal stamped with ROS (wall-clock) time comes
/// first; the episode's goals, stamped the same way, are still accepted. (Stamped with the time
/// since the appliance started, as they once were, every one would be recalled.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn goals_are_accepted_after_another_clients_goal_and_an_older_one_is_recalled() {
    let (other, episode) = episode_with_another_arm_client(17540, "stamps").await;
    // The robot is up: two goals, subscribed to their results first.
    let results = hear(&other, &keys::ARM.result_topic()).await;
    let now = invigorate::runtime::Clock::wall().now_ns();
    let goal_key = keys::ros_key(keys::ARM.goal, "", &keys::ARM.goal_topic());
    for (stamp, id) in [(now, "other-1"), (now - 3_600_000_000_000, "other-2")] {
        let g = ros1::GoalId {
            stamp_ns: stamp,
            id: id.into(),
        };
        other
            .put(&goal_key, arm_goal_staying_tucked(&g))
            .await
            .unwrap();
        let r = tokio::time::timeout(Duration::from_secs(5), async {
            loop {
                let s = results.recv_async().await.unwrap();
                let o = ros1::decode_trajectory_result(&s.payload().to_bytes()).unwrap();
                if o.goal.id == id {
                    return o;
                }
            }
        })
        .await
        .expect("a result for the other client's goal");
        let want = if id == "other-1" {
            ros1::status::SUCCEEDED
        } else {
            ros1::status::RECALLED
        };
        assert_eq!(r.status, want, "{id}: {r:?}");
    }
    let (report, outcome, target) = episode.await.unwrap().unwrap();
    assert_handed_over(&report, &outcome, target);
}

/// The appliance's own goal RECALLED: another client's arm goal stamped an hour ahead makes the
/// SimpleActionServer recall every later goal stamped before it, the episode's first included.
/// The episode stops naming the status (a recalled grasp is not retried as if it had run), every
/// trajectory controller is told to stop, and nothing is handed over or taken off the table.
/// Port 17598.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_appliances_own_goal_recalled_is_a_safe_stop_naming_it() {
    let (other, episode) = episode_with_another_arm_client(17598, "own-recalled").await;
    let results = hear(&other, &keys::ARM.result_topic()).await;
    let cancels = hear(&other, &keys::ARM.cancel_topic()).await;
    let ahead = ros1::GoalId {
        stamp_ns: invigorate::runtime::Clock::wall().now_ns() + 3_600_000_000_000,
        id: "other-ahead".into(),
    };
    other
        .put(
            keys::ros_key(keys::ARM.goal, "", &keys::ARM.goal_topic()),
            arm_goal_staying_tucked(&ahead),
        )
        .await
        .unwrap();
    let (report, outcome, _) = episode.await.unwrap().unwrap();
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    assert!(
        why.starts_with("arm_controller/follow_joint_trajectory: RECALLED (status 8)"),
        "{why}"
    );
    assert!(
        why.contains("another goal was received by the simple action server"),
        "{why}"
    );
    let recalled: Vec<ros1::ActionOutcome> =
        std::iter::from_fn(|| results.try_recv().ok().flatten())
            .map(|s| ros1::decode_trajectory_result(&s.payload().to_bytes()).unwrap())
            .filter(|o| o.goal.id.starts_with("invigorate-"))
            .collect();
    // (a goal of the episode's sent before the other client's may have run: the last is recalled)
    let last = recalled.last().expect("a result for the episode's goal");
    assert_eq!(last.status, ros1::status::RECALLED, "{recalled:?}");
    assert_stopped_all(&cancels, "the arm told to stop");
    assert_eq!((outcome.handed_over, outcome.removed.len()), (None, 0));
    let _ = other.close().await;
}

/// The arm controller aborts: a safe stop naming the status and the controller's error, the robot
/// stopped (cancels on every trajectory controller), nothing handed over.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_aborted_goal_is_a_safe_stop_naming_the_status() {
    let watcher = listening_peer(17542).await;
    let cancels = hear(&watcher, &keys::ARM.cancel_topic()).await;
    let mut spec = DemoSpec::new(ASKING_SEED, 17541, log("aborted")).unwrap();
    spec.faults.abort_arm = true;
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17542".into()];
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop(
            "arm_controller/follow_joint_trajectory: ABORTED (status 4), error code -4: \
             path tolerance violated"
                .into()
        )
    );
    assert_eq!(outcome.handed_over, None);
    assert_stopped_all(&cancels, "the arm's goals cancelled");
    let events = record::read_events(&report.log).unwrap();
    assert!(events
        .last()
        .unwrap()
        .starts_with("end: SafeStop(\"arm_controller"));
}

/// The gripper controller takes its goal and never answers: one margin (400 ms) after it the goal
/// is cancelled by its own id (seen by a third peer, as the bridge would relay it), the episode
/// stops naming the controller, and nothing is handed over. Ports 17589-17590.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_gripper_controller_is_cancelled_by_its_goal_id_and_a_safe_stop() {
    let watcher = listening_peer(17590).await;
    let goals = hear(&watcher, &keys::GRIPPER.goal_topic()).await;
    let cancels = hear(&watcher, &keys::GRIPPER.cancel_topic()).await;
    let mut spec = DemoSpec::new(5, 17589, log("silent-gripper")).unwrap();
    spec.faults.silent_gripper = true;
    for t in &mut spec.config.tasks {
        if t.kind == "robot" {
            t.deadline_ms = 400;
        }
    }
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17590".into()];
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop(
            "gripper_controller/gripper_action: no result within 400 ms (cancel sent)".into()
        )
    );
    assert_eq!((outcome.handed_over, outcome.dropped), (None, None));
    let goal = goals.try_recv().unwrap().expect("a gripper goal");
    let (sent, _, _) = ros1::decode_gripper_goal(&goal.payload().to_bytes()).unwrap();
    assert!(goals.try_recv().unwrap().is_none(), "one gripper goal only");
    let cancel = cancels
        .try_recv()
        .unwrap()
        .expect("the gripper goal cancelled");
    assert_eq!(
        ros1::decode_goal_id(&cancel.payload().to_bytes()).unwrap(),
        sent
    );
    let full = record::read_log(&report.log).unwrap();
    assert_eq!(
        full.robot.last().unwrap().failed.as_deref(),
        Some("gripper_controller/gripper_action: no result within 400 ms (cancel sent)")
    );
    let _ = watcher.close().await;
}

/// On the camera path the head controller aborts the look at the table: the episode stops before
/// any percept, naming the controller and its status, with every trajectory controller told to
/// stop and no arm goal sent. Port 17591.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn an_aborted_head_goal_while_getting_ready_is_a_safe_stop_before_any_look() {
    let (config, appliance, robot, stop, task) =
        photo_table_with("1.jpeg", 17591, |r| r.abort_head = true).await;
    let arm_goals = hear(&robot, &keys::ARM.goal_topic()).await;
    let head_cancels = hear(&robot, &keys::HEAD.cancel_topic()).await;
    let report = CameraRun::new(config, detector(), "pass me the apple", log("head-aborted"))
        .run(appliance.clone())
        .await
        .unwrap();
    let _ = stop.send(true);
    let _ = task.await;
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop(
            "getting ready: head_controller/follow_joint_trajectory: ABORTED (status 4), error \
             code -5: goal tolerance violated"
                .into()
        )
    );
    assert!(report.steps.is_empty(), "no percept was planned on");
    assert!(arm_goals.try_recv().unwrap().is_none());
    assert_stopped_all(&head_cancels, "the head told to stop");
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

/// A camera that sends nothing is named as the reason no percept came, within perceive's deadline;
/// nothing moves; the joint states' rate is reported against the graph file's 100 Hz.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_camera_is_named_as_the_reason_no_percept_came() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17531, log("camera-off")).unwrap();
    spec.faults.camera_off = true;
    for t in &mut spec.config.tasks {
        match t.kind.as_str() {
            "perceive" => t.deadline_ms = 900,
            "camera_in" => t.deadline_ms = 300,
            _ => {}
        }
    }
    let started = std::time::Instant::now();
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_stopped_for_a_silent_camera(&report.end);
    assert!(started.elapsed() < Duration::from_secs(5));
    assert!(report.steps.is_empty());
    assert_eq!((outcome.handed_over, outcome.removed.len()), (None, 0));
    let events = record::read_events(&report.log).unwrap();
    let joints: Vec<&String> = events
        .iter()
        .filter(|e| e.starts_with("health: joints: "))
        .collect();
    assert_eq!(joints.len(), 1, "{events:?}");
    assert!(joints[0].contains("(graph file: 100 Hz)"), "{}", joints[0]);
    assert!(!events.iter().any(|e| e.starts_with("health: camera: ")));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_task_on_a_host_that_never_comes_up_is_reported_and_nothing_moves() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17520, log("unreachable")).unwrap();
    spec.config =
        invigorate::appliance::ApplianceConfig::from_toml(&graph_with_remote_perception()).unwrap();
    for t in &mut spec.config.tasks {
        if t.kind == "perceive" {
            t.deadline_ms = 700;
        }
    }
    let started = std::time::Instant::now();
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop(
            "task 'perceive' on host 'gpu' did not come up within 700 ms \
             (no liveliness on invigorate/graph/perceive/alive)"
                .into()
        )
    );
    assert!(started.elapsed() < Duration::from_secs(5));
    assert!(report.steps.is_empty());
    assert_eq!(outcome.handed_over, None);
    assert!(outcome.removed.is_empty());
}

/// The determinism test (copper-rs's): the simulated demo twice on the hand-driven clock writes
/// the same log, message for message, log and publish times and sequence numbers included; and
/// `replay` of one run against the other finds no divergence in any task it replays.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_same_episode_twice_on_the_driven_clock_writes_identical_logs() {
    use invigorate::runtime::Clock;
    // 2026-01-01T00:00:00Z: the driven clock starts at a real date, so viewers show one.
    const START_NS: u64 = 1_767_225_600_000_000_000;
    let mut logs = vec![];
    for (port, name) in [(17521, "twice-a"), (17522, "twice-b")] {
        let mut spec = DemoSpec::new(ASKING_SEED, port, log(name)).unwrap();
        spec.clock = Clock::driven(START_NS);
        let (report, outcome, target) = demo_episode(spec).await.unwrap();
        assert_handed_over(&report, &outcome, target);
        logs.push(report.log);
    }
    let (a, b) = (
        record::messages(&logs[0]).unwrap(),
        record::messages(&logs[1]).unwrap(),
    );
    let topics: std::collections::BTreeSet<&str> = a.iter().map(|m| m.topic.as_str()).collect();
    assert_eq!(
        topics.into_iter().collect::<Vec<_>>(),
        [
            "/invigorate/act",
            "/invigorate/episode",
            "/invigorate/events",
            "/invigorate/log",
            "/invigorate/perceive",
            "/invigorate/plan",
            "/invigorate/robot"
        ]
    );
    // Where the counts differ, the first message that differs says more than the counts.
    fn per_topic(m: &[record::LoggedMessage]) -> std::collections::BTreeMap<&str, usize> {
        let mut c = std::collections::BTreeMap::new();
        for x in m {
            *c.entry(x.topic.as_str()).or_default() += 1;
        }
        c
    }
    // The first index where they differ, or where the shorter log ends.
    let k = a
        .iter()
        .zip(&b)
        .position(|(x, y)| x != y)
        .unwrap_or(a.len().min(b.len()));
    let text = |m: Option<&record::LoggedMessage>| {
        m.map(|m| {
            let data: String = String::from_utf8_lossy(&m.data).chars().take(300).collect();
            (m.topic.clone(), data)
        })
    };
    assert_eq!(
        a.len(),
        b.len(),
        "message counts differ: {:?} against {:?}; first differing message {:?}",
        per_topic(&a),
        per_topic(&b),
        (text(a.get(k)), text(b.get(k)))
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{} message {} differs:\n{} @{}/{}\n{} @{}/{}",
            x.topic,
            x.sequence,
            String::from_utf8_lossy(&x.data),
            x.log_time,
            x.publish_time,
            String::from_utf8_lossy(&y.data),
            y.log_time,
            y.publish_time
        );
    }
    // The clock moved only by the robot's motions: the last message is later than the first by
    // at least the grasp's and hand-over's seconds of motion, and every time is a 2026 date.
    assert!(a.iter().all(|m| m.log_time >= START_NS));
    let span_s = (a.last().unwrap().log_time - START_NS) as f64 / 1e9;
    assert!(span_s > 3.0 && span_s < 600.0, "{span_s} s");
    let r = invigorate::appliance::replay::replay(&logs[0], Some(&logs[1])).unwrap();
    assert!(r.divergences.is_empty(), "{:?}", r.divergences);
    let tasks: Vec<&str> = r.replayed.iter().map(|(t, _)| *t).collect();
    assert_eq!(tasks, ["perceive", "plan", "act"]);
    assert!(r.replayed.iter().all(|(_, n)| *n > 0), "{:?}", r.replayed);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replay_reports_the_first_divergence_by_task_step_and_field() {
    let (report, _, _) = demo_episode(DemoSpec::new(ASKING_SEED, 17523, log("diverge")).unwrap())
        .await
        .unwrap();
    let record::EpisodeLog {
        header,
        mut steps,
        mut acts,
        ..
    } = record::read_log(&report.log).unwrap();
    // A log whose first decision is not what the planner decides, and whose last motion is not
    // what act plans: the last arm trajectory's final position of joint 3.
    let last = acts.len() - 1;
    let ActPlan::Grasp { commands, .. } = &mut acts[last].output else {
        panic!(
            "the last act is the hand-over grasp: {:?}",
            acts[last].output
        )
    };
    let (c, cmd) = commands
        .iter_mut()
        .enumerate()
        .rev()
        .find(|(_, c)| matches!(c, invigorate_msg::ControllerCommand::Arm(_)))
        .unwrap();
    let invigorate_msg::ControllerCommand::Arm(t) = cmd else {
        unreachable!()
    };
    let p = t.points.len() - 1;
    t.points[p].positions[3] += 0.01;
    let k = steps
        .iter()
        .position(|s| s.output.decision.is_some())
        .unwrap();
    let d = steps[k].output.decision.as_mut().unwrap();
    d.value += 1.0;
    let forged = log("diverge-forged");
    let mut rec =
        record::Recorder::create(&forged, &header, invigorate::appliance::Clock::wall()).unwrap();
    for s in &steps {
        rec.step(0, s).unwrap();
    }
    for a in &acts {
        rec.act(0, a).unwrap();
    }
    rec.finish().unwrap();
    let (n, diffs) = replay(&forged).unwrap();
    assert_eq!(n, steps.len());
    assert_eq!(diffs.len(), 2, "{diffs:?}");
    assert!(
        diffs[0].starts_with(&format!(
            "task plan, step {k}, field decision.value: recorded "
        )),
        "{}",
        diffs[0]
    );
    assert!(
        diffs[1].starts_with(&format!(
            "task act, step {last}, field commands[{c}].points[{p}].positions[3]: recorded "
        )),
        "{}",
        diffs[1]
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_empty_close_is_a_missed_grasp_reported_and_planned_again() {
    // Every grasp here is answered the Fetch's way (SUCCEEDED, stalled, not reached: the object
    // is held); the first close finds nothing.
    let mut spec = DemoSpec::new(5, 17524, log("missed")).unwrap();
    spec.faults.empty_closes = 1;
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    assert_handed_over(&report, &outcome, target);
    let events = record::read_events(&report.log).unwrap();
    let missed = one_line_with(&events, "missed grasp of");
    assert!(
        missed.contains("the gripper closed on nothing (opening 0.000 m, not stalled)"),
        "{missed}"
    );
    // The miss left the object in the belief and the robot grasped again after a new look.
    let grasps = removals(&report);
    assert!(grasps.len() >= 2, "{grasps:?}");
    assert!(!grasps[0], "the missed object stays on the table");
}

/// Whether each grasp the planner was told of took its object off the table, in order.
fn removals(report: &invigorate::appliance::EpisodeReport) -> Vec<bool> {
    report
        .steps
        .iter()
        .filter_map(|s| match &s.input {
            invigorate::appliance::planning::PlanInput::Acted { removed, .. } => Some(*removed),
            _ => None,
        })
        .collect()
}

/// Every close finds nothing: after `max_missed_grasps` (3) grasps of the same object in a row the
/// episode stops, saying so, instead of grasping again until the step limit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grasps_that_keep_closing_on_nothing_stop_the_episode_and_say_so() {
    let listener = listening_peer(17576).await;
    let said = hear(&listener, keys::SAY).await;
    let mut spec = DemoSpec::new(5, 17575, log("missed-thrice")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17576".into()];
    spec.faults.empty_closes = 10;
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    assert_eq!(
        why,
        &format!(
            "the gripper closed on nothing in 3 grasps of {target} in a row (max_missed_grasps 3)"
        )
    );
    assert_eq!(outcome.handed_over, None);
    // Three grasps of the target, none removing it; two reported as missed, the third stops.
    assert_eq!(removals(&report), [false, false]);
    let full = record::read_log(&report.log).unwrap();
    let grasped: Vec<u32> = full
        .acts
        .iter()
        .filter_map(|a| match &a.output {
            ActPlan::Grasp { object, .. } => Some(*object),
            _ => None,
        })
        .collect();
    assert_eq!(grasped, [target; 3]);
    let events = record::read_events(&report.log).unwrap();
    assert_eq!(
        events
            .iter()
            .filter(|l| l.contains("missed grasp of"))
            .count(),
        2
    );
    let s = tokio::time::timeout(Duration::from_secs(5), said.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        ros1::decode_string(&s.payload().to_bytes()).unwrap(),
        invigorate::appliance::CANNOT_GRASP
    );
    let _ = listener.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_yes_said_before_the_question_is_dropped_and_the_answer_after_it_counts() {
    // The simulated person stays silent; this peer speaks for them: "yes" as soon as the appliance is
    // ready (before any question), then the truthful "no" once the question is asked.
    // The person listens and the appliance connects to it, so no event is missed.
    let person = listening_peer(17526).await;
    let monitor = person
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17525, log("early-yes")).unwrap();
    spec.faults.mute_human = true;
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17526".into()];
    let ns = spec.config.zenoh.bridge_namespace.clone();
    let said = person
        .declare_subscriber(keys::ros_key(ros1::STRING, &ns, keys::SAY))
        .await
        .unwrap();
    let episode = tokio::spawn(demo_episode(spec));
    let answer_key = keys::ros_key(ros1::STRING, &ns, keys::ANSWER);
    let mut said_early = false;
    loop {
        let s = tokio::time::timeout(Duration::from_secs(60), monitor.recv_async())
            .await
            .unwrap()
            .unwrap();
        let ev: invigorate_msg::MonitorEvent =
            serde_json::from_slice(&s.payload().to_bytes()).unwrap();
        match ev {
            invigorate_msg::MonitorEvent::Ready { .. } if !said_early => {
                person
                    .put(&answer_key, ros1::encode_string("yes"))
                    .await
                    .unwrap();
                said_early = true;
            }
            invigorate_msg::MonitorEvent::Question { .. } => {
                person
                    .put(&answer_key, ros1::encode_string("no"))
                    .await
                    .unwrap();
                break;
            }
            _ => {}
        }
    }
    assert!(said_early);
    // This peer takes the object at the hand-over too (the silent simulated person never does).
    let offer = |b: &[u8]| ros1::decode_string(b).is_ok_and(|t| t == hand_over::OFFER);
    answer_on_cue(&said, offer, &person, &answer_key, "got it").await;
    let (report, _, target) = episode.await.unwrap().unwrap();
    person.close().await.unwrap();
    assert_eq!(report.end, EpisodeEnd::HandedOver(target));
    let events = record::read_events(&report.log).unwrap();
    assert!(
        events.contains(&"  dropping an answer given before the question: \"yes\"".to_string()),
        "{events:?}"
    );
    assert!(
        events.contains(&"  person: \"got it\" (has the object)".to_string()),
        "{events:?}"
    );
    assert!(
        events.contains(&"  person: \"no\"".to_string()),
        "{events:?}"
    );
    assert!(!events.contains(&"  person: \"yes\"".to_string()));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn it_isnt_here_ends_the_episode_with_the_robot_saying_so_and_nothing_grasped() {
    // The person answers the first question with "It isn't here." (a peer speaks for them).
    let person = listening_peer(17557).await;
    let monitor = person
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .unwrap();
    let mut spec = DemoSpec::new(ASKING_SEED, 17556, log("not-here")).unwrap();
    spec.faults.mute_human = true;
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17557".into()];
    let ns = spec.config.zenoh.bridge_namespace.clone();
    let said = person
        .declare_subscriber(keys::ros_key(ros1::STRING, &ns, keys::SAY))
        .await
        .unwrap();
    let episode = tokio::spawn(demo_episode(spec));
    let answer_key = keys::ros_key(ros1::STRING, &ns, keys::ANSWER);
    let question = |b: &[u8]| {
        matches!(
            serde_json::from_slice(b),
            Ok(invigorate_msg::MonitorEvent::Question { .. })
        )
    };
    answer_on_cue(&monitor, question, &person, &answer_key, "It isn't here.").await;
    let (report, _, _) = episode.await.unwrap().unwrap();
    assert_eq!(report.end, EpisodeEnd::NotHere);
    // The robot said so, after its question.
    let mut spoken = vec![];
    while let Ok(Some(s)) = said.try_recv() {
        spoken.push(ros1::decode_string(&s.payload().to_bytes()).unwrap());
    }
    person.close().await.unwrap();
    assert_eq!(
        spoken.last().map(String::as_str),
        Some(invigorate::appliance::NOT_HERE),
        "{spoken:?}"
    );
    // The answer was the last input: no grasp, no motion for it afterwards.
    let last = report.steps.last().unwrap();
    assert!(matches!(
        last.input,
        invigorate::appliance::planning::PlanInput::Answer { .. }
    ));
    assert_eq!(
        last.output.heard,
        Some(invigorate::appliance::planning::Heard::NotHere)
    );
    let events = record::read_events(&report.log).unwrap();
    assert!(
        events.contains(&"  the person says it is not on the table".to_string()),
        "{events:?}"
    );
}

/// The open question on `run`'s path: "pass me that thing" names nothing G-Net can tell apart on
/// nus_single/6.jpeg, the belief stays spread over its nine candidates, and with the camera model's
/// measured resolution rate the robot asks "Which one do you mean?" (no object, no gesture) where it
/// would otherwise hand over a candidate at 14%. A peer answers "the pink knife"; the description is
/// folded into the request, grounded from the next percept, and the robot hands over the pink knife
/// (grounding.json: [921, 418, 1127, 499]). Pointed questions after it are answered from that box.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn a_vague_request_gets_the_open_question_and_the_description_finds_the_object() {
    let knife = [921.0, 418.0, 1127.0, 499.0];
    // Every question is the scripted person's to answer, not the stand-in's.
    let ((config, appliance, robot, stop, task), person) =
        photo_table_with_person("6.jpeg", 17558, knife, "the pink knife").await;
    let run = with_gnet(config, "pass me that thing", "open-question");
    let report = tokio::time::timeout(Duration::from_secs(120), run.run(appliance.clone()))
        .await
        .expect("the episode ends")
        .unwrap();
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    let questions = person.await.unwrap().unwrap();
    // The first question was the open one, asked without pointing.
    assert_eq!(
        questions.first(),
        Some(&(
            None,
            invigorate::appliance::act::OPEN_QUESTION.to_string(),
            false
        )),
        "{questions:?}"
    );
    // Its answer reached the planner as a description, and the next percept grounded it.
    let at = report
        .steps
        .iter()
        .position(|s| {
            matches!(
                s.input,
                invigorate::appliance::planning::PlanInput::OpenAnswer { .. }
            )
        })
        .expect("an open answer step");
    assert_eq!(
        report.steps[at].output.heard,
        Some(invigorate::appliance::planning::Heard::Description(
            "the pink knife".into()
        ))
    );
    assert!(matches!(
        report.steps[at + 1].input,
        invigorate::appliance::planning::PlanInput::Percept { .. }
    ));
    // A box of the pink knife: for this thin knife (206 x 81 pixels) the detector's looser box of it,
    // the one handed over with the G-Net of 2026-12-18 (fifth session), overlaps the label at IoU
    // 0.49; the photo's other objects are elsewhere (the knife the person said no to included).
    handed_over_as_last_seen_at(&report, knife, 0.4);
    let events = record::read_events(&report.log).unwrap();
    assert!(
        events
            .iter()
            .any(|e| e.starts_with("  description: \"the pink knife\"")),
        "{events:?}"
    );
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn the_object_the_request_says_lies_on_the_target_is_cleared_first() {
    // nus_single/5: a knife lies across the blue box (obr.json); the photo robot's flat cloud
    // shows nothing on anything, so only the words say the knife must go first.
    let (knife, blue_box) = ([640.0, 401.0, 991.0, 571.0], [518.0, 365.0, 744.0, 645.0]);
    let removable = vec![invigorate::standin::photo_robot::Removable {
        bbox: knife,
        keep: vec![blue_box],
    }];
    let (mut removed, mut closed_at) = (Default::default(), Default::default());
    let (config, appliance, robot, stop, task) = photo_table_with("5.jpeg", 17572, |r| {
        r.removable = removable;
        removed = r.removed.clone();
        closed_at = r.closed_at.clone();
    })
    .await;
    let mut run = with_gnet(config, "the box under the knife", "stated-relation");
    run.policy = invigorate_planner::Policy::NoInteraction;
    let report = tokio::time::timeout(Duration::from_secs(120), run.run(appliance.clone()))
        .await
        .expect("the episode ends")
        .unwrap();
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    let invigorate::appliance::planning::PlanInput::Percept { observation } =
        &report.steps[0].input
    else {
        panic!("the first step is a percept")
    };
    let covering = |labelled: [f64; 4]| {
        observation
            .objects
            .iter()
            .filter(|o| invigorate_vision::pool::iou(&o.bbox, &labelled) >= 0.5)
            .map(|o| o.id)
            .collect::<Vec<_>>()
    };
    // The context phrase "the knife" lands on a box over the labelled knife.
    let stated = observation
        .percept
        .stated
        .as_ref()
        .expect("a stated relation");
    assert_eq!(stated.stacking, invigorate_msg::Stacking::ContextOnTarget);
    let on_knife: f64 = stated
        .context
        .iter()
        .filter(|c| covering(knife).contains(&c.object))
        .map(|c| c.p)
        .sum();
    assert!(on_knife > 0.9, "{stated:?}");
    // The first grasp takes that knife aside for a goal over the box; the box is handed over next.
    let Some(invigorate_msg::Action::Grasp {
        object,
        goal: invigorate_msg::Goal::Object(goal),
        hand_over: false,
    }) = report.steps[0]
        .output
        .decision
        .as_ref()
        .map(|d| d.action.clone())
    else {
        panic!("{:?}", report.steps[0].output.decision)
    };
    assert!(covering(knife).contains(&object), "grasped {object}");
    assert!(covering(blue_box).contains(&goal), "goal {goal}");
    handed_over_as_last_seen(&report, blue_box);
    // On the photo the gripper closed over the knife, which left the picture, then over the box.
    let inside = |[u, v]: [f64; 2], b: [f64; 4]| invigorate::standin::photo_robot::inside(&b, u, v);
    let closes = closed_at.lock().unwrap().clone();
    assert_eq!(closes.len(), 2, "{closes:?}");
    assert!(inside(closes[0], knife), "{closes:?}");
    assert!(inside(closes[1], blue_box), "{closes:?}");
    assert_eq!(*removed.lock().unwrap(), vec![knife]);
    // The log says what the words were taken to mean.
    let events = record::read_events(&report.log).unwrap();
    let said = format!("  said: the request puts {object} (");
    let share = events
        .iter()
        .find_map(|e| {
            e.strip_prefix(&said)?
                .split(')')
                .next()?
                .parse::<f64>()
                .ok()
        })
        .unwrap_or_else(|| panic!("{events:?}"));
    assert!(share >= 0.9, "{share}: {events:?}");
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_during_a_motion_cancels_it_within_a_second_and_closes_the_log() {
    // The arm takes the goal and never finishes; SIGINT arrives 200 ms into the motion.
    let watcher = listening_peer(17528).await;
    let goals = hear(&watcher, &keys::ARM.goal_topic()).await;
    let cancels = hear(&watcher, &keys::ARM.cancel_topic()).await;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut spec = DemoSpec::new(ASKING_SEED, 17527, log("shutdown")).unwrap();
    spec.faults.silent_arm = true;
    spec.shutdown = Some(stop_rx);
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17528".into()];
    let episode = tokio::spawn(demo_episode(spec));
    let goal = tokio::time::timeout(Duration::from_secs(30), goals.recv_async())
        .await
        .expect("an arm goal")
        .unwrap();
    // The released zenoh-bridge-ros1's key (the shipped config's scheme), written out.
    assert_eq!(
        goal.key_expr().as_str(),
        "636f6e74726f6c5f6d7367732f466f6c6c6f774a6f696e745472616a6563746f7279416374696f6e476f616c/\
         cff5c1d533bf2f82dd0138d57f4304bb/arm_controller/follow_joint_trajectory/goal"
    );
    tokio::time::sleep(Duration::from_millis(200)).await;
    let signalled = std::time::Instant::now();
    stop_tx.send(true).unwrap();
    tokio::time::timeout(Duration::from_secs(1), cancels.recv_async())
        .await
        .expect("a cancel on the arm within 1 s of the signal")
        .unwrap();
    let cancelled_after = signalled.elapsed();
    let (report, outcome, _) = episode.await.unwrap().unwrap();
    assert!(cancelled_after < Duration::from_secs(1));
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop("shut down (SIGINT/SIGTERM)".into())
    );
    assert_eq!(outcome.handed_over, None);
    let events = record::read_events(&report.log).unwrap();
    assert_eq!(
        events.last().map(String::as_str),
        Some("end: SafeStop(\"shut down (SIGINT/SIGTERM)\")")
    );
    let (_, steps) = record::read(&report.log).unwrap();
    assert_eq!(steps, report.steps);
}

/// The robot dies on its first arm goal (its Zenoh session closes mid-motion: the bridge going down
/// looks the same). Its joint states stop with it, and the appliance waits no longer than their
/// silence limit (joints-in's deadline, 1 s), not the motion's deadline (its duration plus the
/// margin): it cancels the goal it sent (seen by a third peer, as the bridge would relay it) and
/// stops, saying what it knows: the link is lost, and nothing confirms the cancel arrived.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_killed_mid_motion_is_a_safe_stop_within_the_joint_state_silence_and_cancelled() {
    let watcher = listening_peer(17544).await;
    let goals = hear(&watcher, &keys::ARM.goal_topic()).await;
    let cancels = hear(&watcher, &keys::ARM.cancel_topic()).await;
    let mut spec = DemoSpec::new(ASKING_SEED, 17543, log("robot-killed")).unwrap();
    spec.faults.die_at_arm_goal = Some(1);
    let silence = Duration::from_millis(1000);
    for t in &mut spec.config.tasks {
        match t.kind.as_str() {
            "robot" => t.deadline_ms = 5000,
            "joints_in" => t.deadline_ms = silence.as_millis() as u64,
            _ => {}
        }
    }
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17544".into()];
    let episode = tokio::spawn(demo_episode(spec));
    let goal = tokio::time::timeout(Duration::from_secs(30), goals.recv_async())
        .await
        .expect("an arm goal")
        .unwrap();
    let sent = std::time::Instant::now();
    let (goal_id, trajectory) = ros1::decode_trajectory_goal(&goal.payload().to_bytes()).unwrap();
    let deadline = Duration::from_secs_f64(trajectory.points.last().unwrap().time_from_start)
        + Duration::from_millis(5000);
    let cancel = tokio::time::timeout(deadline + Duration::from_secs(2), cancels.recv_async())
        .await
        .expect("a cancel of the arm's goal")
        .unwrap();
    let cancelled_after = sent.elapsed();
    assert_eq!(
        ros1::decode_goal_id(&cancel.payload().to_bytes()).unwrap(),
        goal_id
    );
    // Within the silence (plus the 20 ms check and transport), long before the motion's deadline.
    assert!(
        cancelled_after >= silence - Duration::from_millis(50)
            && cancelled_after < silence + Duration::from_millis(700),
        "cancelled {cancelled_after:?} after the goal; the silence limit {silence:?}, the deadline {deadline:?}"
    );
    let (report, outcome, _) = episode.await.unwrap().unwrap();
    let _ = watcher.close().await;
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    let prefix = "robot link lost: no joint state for ";
    let ms: u64 = why
        .strip_prefix(prefix)
        .and_then(|rest| rest.split_once(" ms"))
        .and_then(|(n, _)| n.parse().ok())
        .unwrap_or_else(|| panic!("{why}"));
    assert!((1000..1700).contains(&ms), "{why}");
    assert!(
        why.ends_with(
            " ms during the arm_controller/follow_joint_trajectory goal; a cancel was sent, but \
             nothing confirms it arrived; the arm may still be moving"
        ),
        "{why}"
    );
    assert_eq!(outcome.handed_over, None);
    let full = record::read_log(&report.log).unwrap();
    assert_eq!(
        full.robot.last().unwrap().failed.as_deref(),
        Some(why.as_str())
    );
}

/// With no other peer left when the robot dies, the cancel has nowhere to go, and the stop says so.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_killed_with_no_peer_left_says_the_cancel_could_not_be_delivered() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17582, log("robot-killed-alone")).unwrap();
    spec.faults.die_at_arm_goal = Some(1);
    let t0 = std::time::Instant::now();
    let (report, _, _) = demo_episode(spec).await.unwrap();
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    assert!(
        why.starts_with("robot link lost: no joint state for ")
            && why.ends_with(
                "goal; the cancel could not be delivered (no Zenoh peer is connected); the arm \
                 may still be moving"
            ),
        "{why}"
    );
    // The graph file's silence limit (1 s), not the motion's deadline (its duration plus 5 s).
    assert!(t0.elapsed() < Duration::from_secs(20), "{:?}", t0.elapsed());
}

/// A target beyond the arm's reach: no motion is sent for it, and the episode stops naming it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_target_out_of_the_arm_s_reach_is_a_safe_stop_naming_it() {
    let mut spec = DemoSpec::new(ASKING_SEED, 17545, log("out-of-reach")).unwrap();
    // The target 1.2 m in front of the robot (past the table's far edge, in view, beyond the arm: IK
    // gives up at 1.15 m), at the table's height, nothing on it or under it.
    spec.arrange = Some(Box::new(|scene, target| {
        for o in &mut scene.objects {
            o.rests_on.retain(|&p| p != target);
        }
        let z = scene.table.height;
        let o = scene.objects.iter_mut().find(|o| o.id == target).unwrap();
        (o.x, o.y, o.z) = (1.2, 0.0, z);
        o.rests_on.clear();
    }));
    let (report, outcome, target) = demo_episode(spec).await.unwrap();
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    assert!(
        why.starts_with(&format!("no motion to object {target}: ")),
        "{why}"
    );
    assert_eq!(outcome.handed_over, None);
    let full = record::read_log(&report.log).unwrap();
    assert!(matches!(
        &full.acts.last().unwrap().output,
        ActPlan::NoMotion { object, .. } if *object == target
    ));
}

/// An empty table: the robot says it sees nothing, and nothing moves.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_empty_table_is_said_and_nothing_moves() {
    let listener = listening_peer(17547).await;
    let said = hear(&listener, keys::SAY).await;
    let goals = hear(&listener, &keys::ARM.goal_topic()).await;
    let mut spec = DemoSpec::new(ASKING_SEED, 17546, log("empty-table")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17547".into()];
    spec.arrange = Some(Box::new(|scene, _| scene.objects.clear()));
    let (report, outcome, _) = demo_episode(spec).await.unwrap();
    assert_eq!(report.end, EpisodeEnd::NothingSeen);
    let s = tokio::time::timeout(Duration::from_secs(5), said.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        ros1::decode_string(&s.payload().to_bytes()).unwrap(),
        "I don't see anything on the table."
    );
    assert!(goals.try_recv().unwrap().is_none());
    assert_eq!((outcome.handed_over, outcome.removed.len()), (None, 0));
    let full = record::read_log(&report.log).unwrap();
    assert!(full.acts.is_empty() && full.robot.is_empty() && full.steps.is_empty());
    let _ = listener.close().await;
}

/// The head camera sends one frame and then nothing: the episode stops within the camera's
/// deadline, naming the camera, before anything moves for a stale frame.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_camera_that_stops_after_its_first_frame_is_a_safe_stop_naming_it() {
    let mut config = invigorate::appliance::ApplianceConfig::load(None).unwrap();
    config.zenoh.listen = vec!["tcp/127.0.0.1:17548".into()];
    for t in &mut config.tasks {
        match t.kind.as_str() {
            "perceive" => t.deadline_ms = 900,
            "camera_in" => t.deadline_ms = 300,
            _ => {}
        }
    }
    let appliance = config.zenoh.open().await.unwrap();
    let mut robot = invigorate::standin::photo_robot::PhotoRobot::new(
        image::RgbImage::from_pixel(640, 480, image::Rgb([120, 110, 100])),
        Some(vec![]),
    );
    robot.camera.frames = Some(1);
    let ns = config.zenoh.bridge_namespace.clone();
    let (robot_session, stop, task) = robot.spawn(17548, ns).await.unwrap();
    let started = std::time::Instant::now();
    let report = CameraRun::new(config, detector(), "pass me the apple", log("one-frame"))
        .run(appliance.clone())
        .await
        .unwrap();
    let took = started.elapsed();
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    assert_stopped_for_a_silent_camera(&report.end);
    // Waiting for the robot, getting ready (its motions are instant here), then one perceive deadline.
    assert!(took < Duration::from_secs(4), "{took:?}");
    assert!(report.steps.is_empty());
    let full = record::read_log(&report.log).unwrap();
    assert!(full.acts.is_empty());
    let _ = robot_session.close().await;
    let _ = appliance.close().await;
}

/// The robot on a second host: `invigorate sim-robot` (motions at 0.3 of their duration) in a
/// network namespace of its own, reached over a veth pair. 300 ms into the first arm motion (4.5 s
/// long) the link goes down for 2 s, then up again: the joint states fall silent past joints-in's
/// 1 s deadline mid-motion, so the episode stops saying the link is lost, the arm's goal is
/// cancelled by its id (heard by a third peer on loopback, as a bridge on another link would), the
/// log is complete, and nothing hangs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_link_cut_for_2_s_is_a_safe_stop_saying_the_link_is_lost() {
    let Some(ns) = NetNs::create(2) else { return };
    let watcher = listening_peer(17550).await;
    let goals = hear(&watcher, &keys::ARM.goal_topic()).await;
    let cancels = hear(&watcher, &keys::ARM.cancel_topic()).await;
    let endpoint = "tcp/10.201.2.1:17549";
    let mut spec = DemoSpec::new(ASKING_SEED, 17549, log("link-cut")).unwrap();
    spec.robot_elsewhere = true;
    spec.listen_also = vec![endpoint.into()];
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17550".into()];
    let episode = tokio::spawn(demo_episode(spec));
    let mut robot = Child(
        std::process::Command::new("ip")
            .args(["netns", "exec", &ns.name, env!("CARGO_BIN_EXE_invigorate")])
            .args(["sim-robot", "--seed", &ASKING_SEED.to_string()])
            .args(["--connect", endpoint, "--pace", "0.3"])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let goal = tokio::time::timeout(Duration::from_secs(60), goals.recv_async())
        .await
        .expect("an arm goal")
        .unwrap();
    let (goal_id, _) = ros1::decode_trajectory_goal(&goal.payload().to_bytes()).unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let ip = |state: &str| {
        let s = std::process::Command::new("ip")
            .args(["link", "set", &ns.here, state])
            .status()
            .unwrap();
        assert!(s.success(), "ip link set {} {state}", ns.here);
    };
    ip("down");
    tokio::time::sleep(Duration::from_secs(2)).await;
    assert!(!episode.is_finished(), "the cut came after the episode");
    ip("up");
    let (report, _, target) = tokio::time::timeout(Duration::from_secs(120), episode)
        .await
        .expect("the episode ends")
        .unwrap()
        .unwrap();
    // The robot's side of the story, printed as it exits on SIGTERM.
    sigterm(robot.0.id());
    let mut out = String::new();
    std::io::Read::read_to_string(robot.0.stdout.as_mut().unwrap(), &mut out).unwrap();
    let _ = robot.0.wait();
    let robot_side: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(robot_side["target"], target);
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    assert!(
        why.starts_with("robot link lost: no joint state for ")
            && why.contains("during the arm_controller/follow_joint_trajectory goal"),
        "{why}"
    );
    assert_eq!(
        robot_side["outcome"]["handed_over"],
        serde_json::Value::Null
    );
    let cancelled: Vec<ros1::GoalId> = std::iter::from_fn(|| cancels.try_recv().ok().flatten())
        .map(|c| ros1::decode_goal_id(&c.payload().to_bytes()).unwrap())
        .collect();
    assert!(cancelled.contains(&goal_id), "{cancelled:?} vs {goal_id:?}");
    let events = record::read_events(&report.log).unwrap();
    assert!(events.last().unwrap().starts_with("end: "), "{events:?}");
    let _ = watcher.close().await;
}

/// SIGTERM to a child process, as `kill` sends it.
fn sigterm(pid: u32) {
    let s = std::process::Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .unwrap();
    assert!(s.success());
}

/// A shutdown while perception waits for a frame (the camera is off, the perceive deadline 5 s):
/// the robot is stopped (cancels on the arm's key) within a second, the episode ends with the
/// shutdown as its reason, and the log is complete.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_while_perceiving_stops_within_a_second() {
    let watcher = listening_peer(17552).await;
    let monitor = watcher
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .unwrap();
    let cancels = hear(&watcher, &keys::ARM.cancel_topic()).await;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut spec = DemoSpec::new(ASKING_SEED, 17551, log("shutdown-perceiving")).unwrap();
    spec.faults.camera_off = true;
    spec.shutdown = Some(stop_rx);
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17552".into()];
    let episode = tokio::spawn(demo_episode(spec));
    loop {
        let s = tokio::time::timeout(Duration::from_secs(30), monitor.recv_async())
            .await
            .expect("the appliance is ready")
            .unwrap();
        let ev: invigorate_msg::MonitorEvent =
            serde_json::from_slice(&s.payload().to_bytes()).unwrap();
        if matches!(ev, invigorate_msg::MonitorEvent::Ready { .. }) {
            break;
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let signalled = std::time::Instant::now();
    stop_tx.send(true).unwrap();
    tokio::time::timeout(Duration::from_secs(1), cancels.recv_async())
        .await
        .expect("the robot stopped within 1 s of the signal")
        .unwrap();
    let (report, _, _) = tokio::time::timeout(Duration::from_secs(2), episode)
        .await
        .expect("the episode ends")
        .unwrap()
        .unwrap();
    assert!(signalled.elapsed() < Duration::from_secs(2));
    assert_eq!(
        report.end,
        EpisodeEnd::SafeStop("shut down (SIGINT/SIGTERM)".into())
    );
    assert!(report.steps.is_empty());
    let events = record::read_events(&report.log).unwrap();
    assert_eq!(
        events.last().map(String::as_str),
        Some("end: SafeStop(\"shut down (SIGINT/SIGTERM)\")")
    );
    let _ = watcher.close().await;
}

/// Goal ids no other peer can guess, and a result for a goal the appliance never sent is never taken
/// for its own: the arm stays silent, a third peer answers SUCCEEDED for a made-up id at once, and
/// the episode still ends at the goal's deadline, naming the arm, and its log says what was ignored.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_forged_result_for_a_goal_never_sent_is_ignored_and_logged() {
    let forger = listening_peer(17554).await;
    let goals = hear(&forger, &keys::ARM.goal_topic()).await;
    let mut spec = DemoSpec::new(ASKING_SEED, 17553, log("forged-result")).unwrap();
    spec.faults.silent_arm = true;
    for t in &mut spec.config.tasks {
        if t.kind.as_str() == "robot" {
            t.deadline_ms = 500;
        }
    }
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17554".into()];
    let episode = tokio::spawn(demo_episode(spec));
    let goal = tokio::time::timeout(Duration::from_secs(30), goals.recv_async())
        .await
        .expect("an arm goal")
        .unwrap();
    let (id, _) = ros1::decode_trajectory_goal(&goal.payload().to_bytes()).unwrap();
    // invigorate-{32 hex digits}-{n}
    let parts: Vec<&str> = id.id.split('-').collect();
    assert_eq!(parts.len(), 3, "{}", id.id);
    assert_eq!(parts[0], "invigorate");
    assert!(parts[1].len() == 32 && parts[1].chars().all(|c| c.is_ascii_hexdigit()));
    let forged = ros1::ActionOutcome {
        goal: ros1::GoalId {
            stamp_ns: id.stamp_ns,
            id: "invigorate-0-1".into(),
        },
        status: ros1::status::SUCCEEDED,
        text: String::new(),
        error_code: 0,
    };
    forger
        .put(
            keys::ros_key(keys::ARM.result, "", &keys::ARM.result_topic()),
            ros1::encode_trajectory_result(&forged),
        )
        .await
        .unwrap();
    let (report, outcome, _) = episode.await.unwrap().unwrap();
    let _ = forger.close().await;
    let EpisodeEnd::SafeStop(why) = &report.end else {
        panic!("{:?}", report.end)
    };
    assert!(
        why.starts_with("arm_controller/follow_joint_trajectory: no result within "),
        "{why}"
    );
    assert_eq!((outcome.handed_over, outcome.removed.len()), (None, 0));
    // Ignored, and said in the episode's log, once.
    let events = record::read_events(&report.log).unwrap();
    let said: Vec<&String> = events
        .iter()
        .filter(|e| e.contains("ignoring a result (status SUCCEEDED) for goal 'invigorate-0-1'"))
        .collect();
    assert_eq!(said.len(), 1, "{events:#?}");
}

/// One episode of `ASKING_SEED` on loopback `port` with a monitor that puts, all the while, "wrong"
/// on the answer key, a SUCCEEDED arm result and an arm goal of its own. With `acl`, the appliance
/// requires authentication and grants roles (the on-robot profile): the simulated robot logs in as
/// the bridge and the person's speech, the monitor as a monitor. Returns the episode, what the
/// monitor heard of the monitor stream, and the answers the plan task took in.
async fn episode_with_an_intruding_monitor(
    port: u16,
    acl: bool,
) -> (
    invigorate::appliance::EpisodeReport,
    invigorate::standin::sim_robot::SimOutcome,
    u32,
    usize,
    Vec<String>,
) {
    use invigorate_transport::{ZenohAccess, ZenohAuth};
    let dir = std::env::temp_dir().join(format!("invigorate-test-{}-acl", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let users = dir.join("users");
    std::fs::write(&users, "robot:r0b0t-pw\nmonitor:m0n-pw\n").unwrap();
    let login = |user: &str, password: &str| {
        let p = dir.join(format!("{user}.password"));
        std::fs::write(&p, password).unwrap();
        ZenohAuth {
            user: user.into(),
            password_file: Some(p),
            users_file: None,
        }
    };
    let mut spec = DemoSpec::new(ASKING_SEED, port, log(&format!("access-{acl}"))).unwrap();
    let mut monitor_auth = ZenohAuth::default();
    if acl {
        spec.config.zenoh.auth.users_file = Some(users);
        spec.config.zenoh.access = ZenohAccess {
            bridge: vec!["robot".into()],
            speech: vec!["robot".into()],
            monitors: vec!["monitor".into()],
            graph_hosts: vec![],
        };
        monitor_auth = login("monitor", "m0n-pw");
    }
    let robot_auth = if acl {
        login("robot", "r0b0t-pw")
    } else {
        ZenohAuth::default()
    };
    // The simulated robot starts once the monitor is in (a simulated episode is over in well under
    // a second): here, as `invigorate sim-robot` runs it, not inside the demo.
    spec.robot_elsewhere = true;
    spec.robot_auth = robot_auth.clone();
    let episode = tokio::spawn(demo_episode(spec));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let monitor = ZenohSettings::peer_connecting_as(&endpoint, monitor_auth)
        .open()
        .await
        .unwrap();
    let watched = monitor
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .unwrap();
    let t0 = std::time::Instant::now();
    while monitor.info().peers_zid().await.count() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the monitor never got in"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let world = invigorate::defaults::simulated_world(None, None, None).unwrap();
    let case =
        invigorate::standin::sim_episode::demo_case(&world, ASKING_SEED, None, false).unwrap();
    // Without access control the person stays silent, so that the intruder's "wrong" is the only
    // answer there is to hear (the person would race it otherwise).
    let faults = invigorate::standin::sim_robot::SimFaults {
        mute_human: !acl,
        ..Default::default()
    };
    let robot = invigorate::standin::sim_robot::SimRobot::new(
        &case,
        faults,
        invigorate::appliance::Clock::wall(),
    );
    let person = robot.outcome.clone();
    let robot_session = ZenohSettings::peer_connecting_as(&endpoint, robot_auth)
        .open()
        .await
        .unwrap();
    let (robot_stop, robot_stopped) = tokio::sync::watch::channel(false);
    let robot_task = tokio::spawn(robot.run(robot_session.clone(), String::new(), robot_stopped));
    let seen = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let intruder = {
        let (m, seen) = (monitor.clone(), seen.clone());
        tokio::spawn(async move {
            let forged = ros1::ActionOutcome {
                goal: ros1::GoalId {
                    stamp_ns: 1,
                    id: "invigorate-0-1".into(),
                },
                status: ros1::status::SUCCEEDED,
                text: String::new(),
                error_code: 0,
            };
            let goal = ros1::GoalId {
                stamp_ns: 1,
                id: "intruder-1".into(),
            };
            let trajectory = invigorate_msg::JointTrajectory {
                joint_names: vec!["shoulder_pan_joint".into()],
                points: vec![invigorate_msg::TrajectoryPoint {
                    positions: vec![1.5],
                    velocities: vec![0.0],
                    accelerations: vec![0.0],
                    time_from_start: 1.0,
                }],
            };
            loop {
                let puts = [
                    (
                        keys::ros_key(ros1::STRING, "", keys::ANSWER),
                        ros1::encode_string("wrong"),
                    ),
                    (
                        keys::ros_key(keys::ARM.result, "", &keys::ARM.result_topic()),
                        ros1::encode_trajectory_result(&forged),
                    ),
                    (
                        keys::ros_key(keys::ARM.goal, "", &keys::ARM.goal_topic()),
                        ros1::encode_trajectory_goal(&goal, &trajectory),
                    ),
                ];
                for (key, payload) in puts {
                    let _ = m.put(key, payload).await;
                }
                // Again at once on every monitor message (the question is published before it is
                // spoken, so the intruder answers before the person), else every 20 ms.
                if let Ok(Ok(_)) =
                    tokio::time::timeout(Duration::from_millis(20), watched.recv_async()).await
                {
                    seen.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            }
        })
    };
    let (report, _, target) = episode.await.unwrap().unwrap();
    intruder.abort();
    let _ = robot_stop.send(true);
    robot_task.await.unwrap().unwrap();
    let _ = robot_session.close().await;
    let outcome = person.lock().unwrap().clone();
    let seen = seen.load(std::sync::atomic::Ordering::Relaxed);
    let _ = monitor.close().await;
    let answers = report
        .steps
        .iter()
        .filter_map(|s| match &s.input {
            invigorate::appliance::planning::PlanInput::Answer { text, .. }
            | invigorate::appliance::planning::PlanInput::OpenAnswer { text } => Some(text.clone()),
            _ => None,
        })
        .collect();
    (report, outcome, target, seen, answers)
}

/// With access control, an authenticated monitor watches the episode and what it puts reaches
/// nothing: the robot asks, hears only the person's answers, and hands over the target. Without
/// it (the development profile, port 17571, the person silent), the same monitor's "wrong" is
/// taken for the answer: what the first run shows is the access control's doing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_access_control_a_monitor_watches_but_cannot_answer_or_command() {
    let (report, outcome, target, seen, answers) =
        episode_with_an_intruding_monitor(17570, true).await;
    assert_handed_over(&report, &outcome, target);
    assert!(seen > 0, "the authenticated monitor heard nothing");
    assert!(report.questions >= 1);
    assert_eq!(
        answers, outcome.answers,
        "the plan task's answers vs the person's"
    );

    let (_, outcome, _, _, answers) = episode_with_an_intruding_monitor(17571, false).await;
    assert!(outcome.answers.is_empty());
    assert!(
        !answers.is_empty() && answers.iter().all(|a| a == "wrong"),
        "without access control the intruder's answers should have been taken: {answers:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cloud_is_placed_with_the_head_joints_of_the_moment_it_was_taken() {
    use invigorate::appliance::joints::{joints_in, HeadStates, JointOutputs};
    use invigorate::appliance::real_perception::{camera_in, RawFrame};
    let appliance = listening_peer(17573).await;
    let robot = ZenohSettings::peer_connecting_to("tcp/127.0.0.1:17573")
        .open()
        .await
        .unwrap();
    let ns = String::new();
    let motion = std::sync::Arc::new(invigorate_motion::default_planner());
    let (head_tx, head_rx) = tokio::sync::watch::channel(HeadStates::default());
    let (arm_tx, _arm_rx) = tokio::sync::watch::channel(None);
    let (frames_tx, mut frames_rx) = tokio::sync::watch::channel::<Option<RawFrame>>(None);
    let joints = tokio::spawn(joints_in(
        appliance.clone(),
        ns.clone(),
        motion.clone(),
        JointOutputs {
            arm: std::sync::Arc::new(arm_tx),
            head: std::sync::Arc::new(head_tx),
            skew: None,
        },
        None,
        Default::default(),
    ));
    let camera = tokio::spawn(camera_in(
        appliance.clone(),
        ns.clone(),
        invigorate::appliance::Clock::wall(),
        head_rx.clone(),
        std::sync::Arc::new(frames_tx),
        None,
        Default::default(),
    ));
    tokio::time::sleep(Duration::from_millis(500)).await;
    // The head pans from 0 to 0.4 rad between t and t + 20 ms; a cloud taken at t + 5 ms arrives
    // after both states.
    let t = 1_700_000_000_000_000_000u64;
    let ms = 1_000_000u64;
    let torso = motion.kin.cfg.torso.name.clone();
    for (stamp, pan) in [(t, 0.0), (t + 20 * ms, 0.4)] {
        let js = ros1::JointState {
            stamp_ns: stamp,
            name: vec![
                "head_pan_joint".into(),
                "head_tilt_joint".into(),
                torso.clone(),
            ],
            position: vec![pan, 0.6, 0.2],
            velocity: vec![],
        };
        robot
            .put(
                keys::ros_key(ros1::JOINT_STATE, &ns, keys::JOINT_STATES),
                ros1::encode_joint_state(&js),
            )
            .await
            .unwrap();
    }
    let mut waiting = head_rx.clone();
    tokio::time::timeout(
        Duration::from_secs(5),
        waiting.wait_for(|h| h.newest().is_some_and(|j| j[0] == 0.4)),
    )
    .await
    .expect("both head states arrive")
    .unwrap();
    let cloud = ros1::PointCloud {
        stamp_ns: t + 5 * ms,
        frame_id: "head_camera_rgb_optical_frame".into(),
        height: 1,
        width: 1,
        points: vec![[0.0, 0.0, 1.0]],
    };
    robot
        .put(
            keys::ros_key(ros1::POINT_CLOUD2, &ns, keys::HEAD_CAMERA_POINTS),
            ros1::encode_point_cloud(&cloud),
        )
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let image = ros1::Image {
        seq: 1,
        stamp_ns: t + 5 * ms,
        frame_id: "head_camera_rgb_optical_frame".into(),
        height: 1,
        width: 1,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 3,
        data: vec![0, 0, 0],
    };
    robot
        .put(
            keys::ros_key(ros1::IMAGE, &ns, keys::HEAD_CAMERA_IMAGE),
            ros1::encode_image(&image),
        )
        .await
        .unwrap();
    let frame = tokio::time::timeout(
        Duration::from_secs(5),
        frames_rx.wait_for(|f| f.as_ref().is_some_and(|f| f.cloud.is_some())),
    )
    .await
    .expect("a frame with the cloud")
    .unwrap()
    .clone()
    .unwrap();
    let (taken, _, head) = frame.cloud.unwrap();
    assert_eq!(taken, t + 5 * ms);
    // A quarter of the way from the first state to the second, not the newest 0.4.
    let [pan, tilt, torso] = head.expect("the head at the cloud's stamp");
    assert!(
        (pan - 0.1).abs() < 1e-9 && tilt == 0.6 && torso == 0.2,
        "{head:?}"
    );
    joints.abort();
    camera.abort();
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

/// The arm where a previous episode left it, held out at the hand-over pose in front of the camera:
/// before the first look it goes out of the view (the ready or the tuck pose), with the torso and
/// the head.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn an_arm_left_at_the_hand_over_pose_leaves_the_view_before_the_first_look() {
    let motion = invigorate_motion::default_planner();
    let poses = &motion.kin.cfg.poses;
    let target = invigorate_motion::GraspTarget {
        position: [0.75, 0.05, 0.78],
        yaw: 0.0,
        width: 0.05,
    };
    let held_out = *motion
        .grasp(&poses.tuck, poses.work_torso, &target)
        .unwrap()
        .waypoints
        .last()
        .unwrap();
    let (config, appliance, robot, stop, task) =
        photo_table_with("1.jpeg", 17577, |r| r.arm = held_out).await;
    let listener = ZenohSettings::peer_connecting_to("tcp/127.0.0.1:17577")
        .open()
        .await
        .unwrap();
    let goals = hear(&listener, &keys::ARM.goal_topic()).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let report = CameraRun::new(config, detector(), "pass me the apple", log("arm-at-start"))
        .run(appliance.clone())
        .await
        .unwrap();
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    let events = record::read_events(&report.log).unwrap();
    let out = events
        .iter()
        .position(|e| e.contains("arm: out of the camera's view before the first look"))
        .unwrap_or_else(|| panic!("{events:#?}"));
    let first_look = events
        .iter()
        .position(|e| e.starts_with("step 1:"))
        .unwrap();
    assert!(out < first_look, "{events:#?}");
    // The first arm goal: from the hand-over pose to the ready pose (or the tuck pose).
    let s = goals.try_recv().unwrap().expect("an arm goal");
    let (_, t) = ros1::decode_trajectory_goal(&s.payload().to_bytes()).unwrap();
    let wrap = invigorate_motion::kinematics::wrap;
    let close = |p: &[f64], q: &[f64]| p.iter().zip(q).all(|(a, b)| wrap(a - b).abs() < 1e-6);
    assert!(close(&t.points[0].positions, &held_out));
    let end = &t.points.last().unwrap().positions;
    assert!(
        close(end, &poses.ready) || close(end, &poses.tuck),
        "{end:?}"
    );
    let _ = listener.close().await;
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

/// After a pointed question whose answer is neither yes nor no ("hmm, maybe": asked again, never
/// guessed) the robot looks again; the arm goes back out of the camera's view first, and the next
/// percept is of a frame taken after that motion ended (nus_single/4.jpeg, G-Net; the open
/// question comes first and is answered "the yellow one").
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
async fn before_looking_again_the_pointing_arm_leaves_the_view() {
    let (config, appliance, robot, stop, task) = photo_table_with("4.jpeg", 17574, |r| {
        r.open_reply = Some("the yellow one".into());
        r.replies = Some(vec!["hmm, maybe".to_string()].into());
    })
    .await;
    let run = with_gnet(config, "pass me the yellow cup", "arm-back");
    let report = tokio::time::timeout(Duration::from_secs(120), run.run(appliance.clone()))
        .await
        .expect("the episode ends")
        .unwrap();
    let _ = stop.send(true);
    task.await.unwrap().unwrap();
    let events = record::read_events(&report.log).unwrap();
    let at = |line: &str| {
        events
            .iter()
            .position(|e| e.contains(line))
            .unwrap_or_else(|| panic!("no '{line}' in {events:#?}"))
    };
    let (asked, unsure, back) = (
        at("(pointing)"),
        at("person: \"hmm, maybe\""),
        at("robot: the arm back to a rest pose, out of the camera's view"),
    );
    let looked = unsure
        + events[unsure..]
            .iter()
            .position(|e| e.starts_with("step "))
            .unwrap();
    assert!(
        asked < unsure && unsure < back && back < looked,
        "{events:#?}"
    );
    // The motion's report, then the next planning step, a percept's: of a frame taken after the
    // motion ended.
    let bytes = std::fs::read(&report.log).unwrap();
    let (mut said, mut back_at, mut next) = (false, None, None);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/invigorate/events" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                said |= v["text"]
                    .as_str()
                    .unwrap()
                    .contains("the arm back to a rest pose");
            }
            record::ROBOT if said && back_at.is_none() => {
                let r: invigorate::appliance::act::RobotReport =
                    serde_json::from_slice(&m.data).unwrap();
                assert_eq!((r.finished, r.failed), (1, None));
                back_at = Some(m.publish_time);
            }
            // The percept's planning step, stamped with its frame's time.
            record::PLAN if back_at.is_some() && next.is_none() => next = Some(m.publish_time),
            _ => {}
        }
    }
    let (back_at, next) = (
        back_at.expect("the way back"),
        next.expect("a percept after it"),
    );
    assert!(
        next >= back_at,
        "a frame of {next} before the arm was back at {back_at}"
    );
    let _ = robot.close().await;
    let _ = appliance.close().await;
}

/// `monitor --speak` on the robot profile: a login with the speech role speaks for the person (the
/// simulated person is silent) and is heard; a monitor without it says the same words and is not.
/// Before each question is spoken the speechless monitor answers "no" and 200 ms later the speaker
/// "yes"; at the hand-over the speaker says "got it". Every answer the episode takes is the
/// speaker's, and the speechless monitor's `Speaker` knows it is not heard. Port 17586.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_monitor_with_the_speech_role_answers_and_one_without_it_cannot() {
    use invigorate::speaker::Speaker;
    use invigorate_transport::{ZenohAccess, ZenohAuth};
    let port = 17586;
    let dir = std::env::temp_dir().join(format!("invigorate-test-{}-speak", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let users = dir.join("users");
    std::fs::write(
        &users,
        "robot:r0b0t-pw\nspeaker:sp3ak-pw\nwatcher:w4tch-pw\n",
    )
    .unwrap();
    let login = |user: &str, password: &str| {
        let p = dir.join(format!("{user}.password"));
        std::fs::write(&p, password).unwrap();
        ZenohAuth {
            user: user.into(),
            password_file: Some(p),
            users_file: None,
        }
    };
    let mut spec = DemoSpec::new(ASKING_SEED, port, log("speak")).unwrap();
    spec.config.zenoh.auth.users_file = Some(users);
    spec.config.zenoh.access = ZenohAccess {
        bridge: vec!["robot".into()],
        speech: vec!["speaker".into()],
        monitors: vec!["speaker".into(), "watcher".into()],
        graph_hosts: vec![],
    };
    spec.robot_elsewhere = true;
    spec.robot_auth = login("robot", "r0b0t-pw");
    let episode = tokio::spawn(demo_episode(spec));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let open = |auth: ZenohAuth| {
        let endpoint = endpoint.clone();
        async move {
            ZenohSettings::peer_connecting_as(&endpoint, auth)
                .open()
                .await
                .unwrap()
        }
    };
    let (speaking, watching) = (
        open(login("speaker", "sp3ak-pw")).await,
        open(login("watcher", "w4tch-pw")).await,
    );
    let (speaker, watcher) = (
        Speaker::open(&speaking, "").await.unwrap(),
        Speaker::open(&watching, "").await.unwrap(),
    );
    assert!(speaker.heard_within(Duration::from_secs(20)).await);
    assert!(!watcher.heard_within(Duration::from_millis(500)).await);
    let said = speaking
        .declare_subscriber(keys::ros_key(ros1::STRING, "", keys::SAY))
        .await
        .unwrap();
    let world = invigorate::defaults::simulated_world(None, None, None).unwrap();
    let case =
        invigorate::standin::sim_episode::demo_case(&world, ASKING_SEED, None, false).unwrap();
    let faults = invigorate::standin::sim_robot::SimFaults {
        mute_human: true,
        ..Default::default()
    };
    let robot = invigorate::standin::sim_robot::SimRobot::new(
        &case,
        faults,
        invigorate::appliance::Clock::wall(),
    );
    let robot_session = open(login("robot", "r0b0t-pw")).await;
    let (robot_stop, robot_stopped) = tokio::sync::watch::channel(false);
    let robot_task = tokio::spawn(robot.run(robot_session.clone(), String::new(), robot_stopped));
    let voices = tokio::spawn(async move {
        while let Ok(s) = said.recv_async().await {
            let text = ros1::decode_string(&s.payload().to_bytes()).unwrap();
            if text.starts_with("Do you mean") {
                watcher.answer("no").await.unwrap();
                tokio::time::sleep(Duration::from_millis(200)).await;
                speaker.answer("yes").await.unwrap();
            } else if text == hand_over::OFFER {
                watcher.answer("no").await.unwrap();
                tokio::time::sleep(Duration::from_millis(200)).await;
                speaker.answer("got it").await.unwrap();
            }
        }
    });
    let (report, _, _) = tokio::time::timeout(Duration::from_secs(90), episode)
        .await
        .expect("the episode ends")
        .unwrap()
        .unwrap();
    voices.abort();
    let _ = robot_stop.send(true);
    robot_task.await.unwrap().unwrap();
    for s in [robot_session, speaking, watching] {
        let _ = s.close().await;
    }
    assert!(report.questions >= 1);
    assert!(
        matches!(report.end, EpisodeEnd::HandedOver(_)),
        "{:?}",
        report.end
    );
    let events = record::read_events(&report.log).unwrap();
    let heard: Vec<&String> = events.iter().filter(|e| e.contains("person: \"")).collect();
    assert_eq!(heard.len(), report.questions + 1, "{events:#?}");
    assert!(
        heard[..report.questions]
            .iter()
            .all(|e| e.ends_with("person: \"yes\"")),
        "{heard:#?}"
    );
    assert!(heard
        .last()
        .unwrap()
        .contains("person: \"got it\" (has the object)"));
}

/// A secured demo (the robot profile's logins and access control on loopback): the simulated
/// robot logs in and the episode hands over its target, while an anonymous peer is refused at the
/// handshake the whole time the appliance waits for its robot. Then `invigorate demo --config
/// FILE --user --password-file` runs the same profile from the command line to a hand-over.
/// Ports 17593-17594.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_secured_demo_completes_and_an_anonymous_peer_cannot_join() {
    use invigorate_transport::{ZenohAccess, ZenohAuth};
    let dir = std::env::temp_dir().join(format!("invigorate-test-{}-secured", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let users = dir.join("users");
    std::fs::write(&users, "robot:r0b0t-pw\n").unwrap();
    let password = dir.join("robot.password");
    std::fs::write(&password, "r0b0t-pw\n").unwrap();
    let robot_auth = ZenohAuth {
        user: "robot".into(),
        password_file: Some(password.clone()),
        users_file: None,
    };
    let port = 17593;
    let mut spec = DemoSpec::new(ASKING_SEED, port, log("secured")).unwrap();
    spec.config.zenoh.auth.users_file = Some(users.clone());
    spec.config.zenoh.access = ZenohAccess {
        bridge: vec!["robot".into()],
        speech: vec!["robot".into()],
        monitors: vec![],
        graph_hosts: vec![],
    };
    spec.robot_elsewhere = true;
    spec.robot_auth = robot_auth.clone();
    let episode = tokio::spawn(demo_episode(spec));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let anonymous = ZenohSettings::peer_connecting_to(&endpoint)
        .open()
        .await
        .unwrap();
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_secs(2) {
        assert_eq!(
            anonymous.info().peers_zid().await.count(),
            0,
            "an anonymous peer got in"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let world = invigorate::defaults::simulated_world(None, None, None).unwrap();
    let case =
        invigorate::standin::sim_episode::demo_case(&world, ASKING_SEED, None, false).unwrap();
    let robot = invigorate::standin::sim_robot::SimRobot::new(
        &case,
        Default::default(),
        invigorate::appliance::Clock::wall(),
    );
    let person = robot.outcome.clone();
    let robot_session = ZenohSettings::peer_connecting_as(&endpoint, robot_auth)
        .open()
        .await
        .unwrap();
    let (robot_stop, robot_stopped) = tokio::sync::watch::channel(false);
    let robot_task = tokio::spawn(robot.run(robot_session.clone(), String::new(), robot_stopped));
    let (report, _, target) = tokio::time::timeout(Duration::from_secs(60), episode)
        .await
        .expect("the episode ends")
        .unwrap()
        .unwrap();
    assert_eq!(anonymous.info().peers_zid().await.count(), 0);
    let _ = robot_stop.send(true);
    robot_task.await.unwrap().unwrap();
    let outcome = person.lock().unwrap().clone();
    assert_handed_over(&report, &outcome, target);
    for s in [anonymous, robot_session] {
        let _ = s.close().await;
    }

    // The same profile through the command line.
    let secured = dir.join("secured.toml");
    std::fs::write(
        &secured,
        format!(
            "{}\n[zenoh.auth]\nusers_file = \"{}\"\n\n[zenoh.access]\nbridge = [\"robot\"]\nspeech = [\"robot\"]\n",
            invigorate::appliance::APPLIANCE_TOML,
            users.display()
        ),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_invigorate"))
        .args([
            "demo",
            "--seed",
            &ASKING_SEED.to_string(),
            "--port",
            "17594",
        ])
        .arg("--config")
        .arg(&secured)
        .args(["--user", "robot", "--password-file"])
        .arg(&password)
        .arg("--log")
        .arg(log("secured-cli"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("success: handed over object 7, the person's target"),
        "{stdout}"
    );
}

/// `run --photo` on a secured profile: its stand-in robot logs in with `--user`/`--password-file`
/// (before, it connected anonymously and such a profile could not be run), so the appliance sees
/// the photo and plans on it. Port 17595.
#[test]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
fn run_photo_on_a_secured_profile_logs_its_stand_in_in() {
    let dir = std::env::temp_dir().join(format!(
        "invigorate-test-{}-secured-run",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let users = dir.join("users");
    std::fs::write(&users, "robot:r0b0t-pw\n").unwrap();
    let password = dir.join("robot.password");
    std::fs::write(&password, "r0b0t-pw\n").unwrap();
    let toml = invigorate::appliance::APPLIANCE_TOML
        .replace("answer_timeout_ms = 30000", "answer_timeout_ms = 2000")
        .replace("hand_over_hold_ms = 10000", "hand_over_hold_ms = 500");
    let secured = dir.join("secured.toml");
    std::fs::write(
        &secured,
        format!(
            "{toml}\n[zenoh.auth]\nusers_file = \"{}\"\n\n[zenoh.access]\nbridge = [\"robot\"]\nspeech = [\"robot\"]\n",
            users.display()
        ),
    )
    .unwrap();
    let photo = real_scenes().join("nus_single/images/1.jpeg");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_invigorate"))
        .args(["run", "--say", "the apple", "--port", "17595"])
        .arg("--config")
        .arg(&secured)
        .arg("--photo")
        .arg(&photo)
        .args(["--user", "robot", "--password-file"])
        .arg(&password)
        .arg("--log")
        .arg(dir.join("run/episode.mcap"))
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("step 1: saw "),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!stdout.contains("no joint state"), "{stdout}");
}

/// `invigorate demo` (the simulated robot in real time, `--pace 1`) told SIGINT mid-grasp, as a
/// person at its terminal would: every trajectory controller is told to stop (heard by a third
/// peer the demo connects to), the log ends with the shutdown as the reason, and the process exits
/// non-zero saying so. Told twice in a row, it exits at once with status 130. Ports 17599, 17600
/// (the demos) and 17601, 17602 (the peers).
#[test]
fn sigint_mid_grasp_stops_the_robot_and_a_second_exits_at_once() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    for (k, twice) in [(0u16, false), (1, true)] {
        let (demo_port, peer_port) = (17599 + k, 17601 + k);
        let (watcher, goals, cancels) = rt.block_on(async {
            let w = listening_peer(peer_port).await;
            let g = hear(&w, &keys::ARM.goal_topic()).await;
            let c = hear(&w, &keys::ARM.cancel_topic()).await;
            (w, g, c)
        });
        let dir =
            std::env::temp_dir().join(format!("invigorate-test-{}-sigint-{k}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = dir.join("appliance.toml");
        std::fs::write(
            &config,
            invigorate::appliance::APPLIANCE_TOML.replace(
                "connect = []",
                &format!("connect = [\"tcp/127.0.0.1:{peer_port}\"]"),
            ),
        )
        .unwrap();
        let log = dir.join("episode.mcap");
        let mut demo = Child(
            std::process::Command::new(env!("CARGO_BIN_EXE_invigorate"))
                .args(["demo", "--seed", &ASKING_SEED.to_string(), "--pace", "1"])
                .args(["--port", &demo_port.to_string()])
                .arg("--config")
                .arg(&config)
                .arg("--log")
                .arg(&log)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap(),
        );
        // The first arm goal is the grasp's approach (seconds long at --pace 1).
        rt.block_on(async {
            tokio::time::timeout(Duration::from_secs(120), goals.recv_async()).await
        })
        .expect("an arm goal")
        .unwrap();
        std::thread::sleep(Duration::from_millis(200));
        let sent = std::time::Instant::now();
        let int = || {
            let s = std::process::Command::new("kill")
                .args(["-INT", &demo.0.id().to_string()])
                .status()
                .unwrap();
            assert!(s.success());
        };
        int();
        if twice {
            std::thread::sleep(Duration::from_millis(30));
            int();
        }
        let exit = demo.0.wait().unwrap();
        let took = sent.elapsed();
        let mut err = String::new();
        std::io::Read::read_to_string(demo.0.stderr.as_mut().unwrap(), &mut err).unwrap();
        if twice {
            assert_eq!(exit.code(), Some(130), "{err}");
            assert!(err.contains("second signal: exiting now"), "{err}");
        } else {
            assert_eq!(exit.code(), Some(1), "{err}");
            assert!(
                err.contains("safe stop: shut down (SIGINT/SIGTERM)"),
                "{err}"
            );
            let cancel = rt
                .block_on(async {
                    tokio::time::timeout(Duration::from_secs(2), cancels.recv_async()).await
                })
                .expect("the arm told to stop")
                .unwrap();
            assert_eq!(
                ros1::decode_goal_id(&cancel.payload().to_bytes())
                    .unwrap()
                    .id,
                ""
            );
            let events = record::read_events(&log).unwrap();
            assert_eq!(
                events.last().map(String::as_str),
                Some("end: SafeStop(\"shut down (SIGINT/SIGTERM)\")"),
                "{events:#?}"
            );
        }
        assert!(took < Duration::from_secs(5), "{took:?}");
        rt.block_on(async {
            let _ = watcher.close().await;
        });
    }
}

/// A real full disk (Linux's /dev/full: every write fails with ENOSPC) as the episode log: the
/// episode does not start, nothing moves, and the error names the device and the cause.
/// Ports 17606 (the demo) and 17607 (a third peer).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_log_on_a_full_disk_starts_nothing_and_names_the_error() {
    let watcher = listening_peer(17607).await;
    let goals = hear(&watcher, &keys::ARM.goal_topic()).await;
    let mut spec = DemoSpec::new(ASKING_SEED, 17606, PathBuf::from("/dev/full")).unwrap();
    spec.config.zenoh.connect = vec!["tcp/127.0.0.1:17607".into()];
    let got = demo_episode(spec).await;
    let e = match got {
        Err(e) => format!("{e:#}"),
        Ok((report, _, _)) => format!("{:?}", report.end),
    };
    assert!(
        e.contains("/dev/full") && e.contains("No space left on device"),
        "{e}"
    );
    assert!(goals.try_recv().unwrap().is_none(), "a goal went out");
    let _ = watcher.close().await;
}
