//! Authentication and access control on loopback, with Zenoh's own sessions: who gets in, and what
//! each role's puts reach. Ports 17603-17604 (no other test uses them).

use std::path::PathBuf;
use std::time::Duration;

use invigorate_transport::{keys, ros1, ZenohAccess, ZenohAuth, ZenohSettings};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("invigorate-acl-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn password_file(user: &str, password: &str) -> PathBuf {
    let p = dir().join(format!("{user}.password"));
    std::fs::write(&p, format!("{password}\n")).unwrap();
    p
}

fn as_user(port: u16, user: &str, password: &str) -> ZenohSettings {
    ZenohSettings::peer_connecting_as(
        &format!("tcp/127.0.0.1:{port}"),
        ZenohAuth {
            user: user.into(),
            password_file: Some(password_file(user, password)),
            users_file: None,
        },
    )
}

/// Waits until `session` has a peer (its connection was accepted), or `within` passes.
async fn connected(session: &zenoh::Session, within: Duration) -> bool {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < within {
        if session.info().peers_zid().await.count() > 0 {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    false
}

fn drain(sub: &Subscriber<FifoChannelHandler<Sample>>) -> Vec<String> {
    let mut got = vec![];
    while let Ok(Some(s)) = sub.try_recv() {
        got.push(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned());
    }
    got
}

/// Puts `what` on `key` from `from` until `sub` hears it (each put is distinct), or panics.
async fn until_heard(
    from: &zenoh::Session,
    key: &str,
    what: &str,
    sub: &Subscriber<FifoChannelHandler<Sample>>,
) -> Vec<String> {
    let mut heard = vec![];
    for _ in 0..100 {
        from.put(key, what).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
        heard.extend(drain(sub));
        if heard.iter().any(|h| h == what) {
            return heard;
        }
    }
    panic!("{what} on {key} never arrived: heard {heard:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_authenticated_peers_get_in_and_each_role_reaches_only_its_keys() {
    let port = 17603;
    let users = dir().join("users");
    std::fs::write(&users, "robot:r0b0t\nspeech:5peech\nmonitor:m0n1tor\n").unwrap();
    let hub = ZenohSettings {
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        auth: ZenohAuth {
            users_file: Some(users),
            ..Default::default()
        },
        access: ZenohAccess {
            bridge: vec!["robot".into()],
            speech: vec!["speech".into()],
            monitors: vec!["monitor".into()],
            graph_hosts: vec![],
        },
        ..Default::default()
    }
    .open()
    .await
    .unwrap();
    let answer_key = keys::ros_key(ros1::STRING, "", keys::ANSWER);
    let result_key = keys::ros_key(keys::ARM.result, "", &keys::ARM.result_topic());
    let answers = hub.declare_subscriber(&answer_key).await.unwrap();
    let results = hub.declare_subscriber(&result_key).await.unwrap();

    // No credentials, and a known user with the wrong password: refused at the handshake.
    let anonymous = ZenohSettings::peer_connecting_to(&format!("tcp/127.0.0.1:{port}"))
        .open()
        .await
        .unwrap();
    let impostor = as_user(port, "speech", "guess").open().await.unwrap();
    for (who, s) in [("anonymous", &anonymous), ("impostor", &impostor)] {
        assert!(!connected(s, Duration::from_secs(2)).await, "{who} got in");
        s.put(&answer_key, format!("yes from {who}")).await.unwrap();
    }

    let monitor = as_user(port, "monitor", "m0n1tor").open().await.unwrap();
    let speech = as_user(port, "speech", "5peech").open().await.unwrap();
    let robot = as_user(port, "robot", "r0b0t").open().await.unwrap();
    for (who, s) in [
        ("monitor", &monitor),
        ("speech", &speech),
        ("robot", &robot),
    ] {
        assert!(
            connected(s, Duration::from_secs(10)).await,
            "{who} was refused"
        );
    }
    // A monitor hears the monitor stream ...
    let watched = monitor
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .unwrap();
    let heard = until_heard(&hub, &keys::monitor("state"), "step 1", &watched).await;
    assert!(heard.iter().all(|h| h == "step 1"), "{heard:?}");
    // ... and puts nothing that reaches the appliance: not an answer, not a controller's result.
    tokio::time::sleep(Duration::from_millis(300)).await;
    for i in 0..5 {
        monitor
            .put(&answer_key, format!("yes from the monitor {i}"))
            .await
            .unwrap();
        monitor
            .put(&result_key, format!("result from the monitor {i}"))
            .await
            .unwrap();
        // The speech peer may answer, and may not forge a result.
        speech
            .put(&result_key, format!("result from speech {i}"))
            .await
            .unwrap();
    }
    let answered = until_heard(&speech, &answer_key, "yes from speech", &answers).await;
    let resulted = until_heard(&robot, &result_key, "result from the robot", &results).await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let answered: Vec<String> = answered.into_iter().chain(drain(&answers)).collect();
    let resulted: Vec<String> = resulted.into_iter().chain(drain(&results)).collect();
    assert!(
        answered.iter().all(|a| a == "yes from speech"),
        "the appliance heard answers from others: {answered:?}"
    );
    assert!(
        resulted.iter().all(|r| r == "result from the robot"),
        "the appliance heard results from others: {resulted:?}"
    );
    for s in [anonymous, impostor, monitor, speech, robot, hub] {
        let _ = s.close().await;
    }
}

/// The development profile (no auth, no access control) lets any peer in: what the test above
/// refuses is refused by the configuration, not by something else of these sessions.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_access_control_any_peer_is_heard() {
    let port = 17604;
    let hub = ZenohSettings {
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        ..Default::default()
    }
    .open()
    .await
    .unwrap();
    let answer_key = keys::ros_key(ros1::STRING, "", keys::ANSWER);
    let answers = hub.declare_subscriber(&answer_key).await.unwrap();
    let anyone = ZenohSettings::peer_connecting_to(&format!("tcp/127.0.0.1:{port}"))
        .open()
        .await
        .unwrap();
    assert!(connected(&anyone, Duration::from_secs(10)).await);
    until_heard(&anyone, &answer_key, "yes from anyone", &answers).await;
    let _ = anyone.close().await;
    let _ = hub.close().await;
}

/// The on-robot profile as shipped: config/robot.toml's `[zenoh]`, and the logins the Debian
/// package's postinst makes (packaging/zenoh-credentials.sh, run here into a scratch folder) with
/// the bridge's config from config/zenoh-bridge-ros1.json5. The bridge logs in with its generated
/// password and its joint states reach the appliance; a monitor's login is accepted and its answer
/// is not heard. Port 17605.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_shipped_robot_profile_lets_the_bridge_in_with_its_generated_login() {
    let port = 17605;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let logins = dir().join("robot-logins");
    let _ = std::fs::remove_dir_all(&logins);
    let made = std::process::Command::new("sh")
        .arg(root.join("packaging/zenoh-credentials.sh"))
        .arg(&logins)
        .arg(root.join("config/zenoh-bridge-ros1.json5"))
        .status()
        .unwrap();
    assert!(made.success());
    let robot: toml::Value =
        toml::from_str(&std::fs::read_to_string(root.join("config/robot.toml")).unwrap()).unwrap();
    let mut hub: ZenohSettings = robot["zenoh"].clone().try_into().unwrap();
    assert_eq!(hub.listen, ["tcp/0.0.0.0:7447"]);
    assert_eq!(hub.access.bridge, ["bridge"]);
    hub.listen = vec![format!("tcp/127.0.0.1:{port}")];
    hub.auth.users_file = Some(logins.join("users"));
    let hub = hub.open().await.unwrap();
    let joints_key = keys::ros_key(ros1::JOINT_STATE, "", keys::JOINT_STATES);
    let answer_key = keys::ros_key(ros1::STRING, "", keys::ANSWER);
    let joints = hub.declare_subscriber(&joints_key).await.unwrap();
    let answers = hub.declare_subscriber(&answer_key).await.unwrap();

    let bridge_json5 = std::fs::read_to_string(logins.join("bridge.json5"))
        .unwrap()
        .replace("tcp/127.0.0.1:7447", &format!("tcp/127.0.0.1:{port}"));
    let bridge = zenoh::open(zenoh::Config::from_json5(&bridge_json5).unwrap())
        .await
        .unwrap();
    assert!(
        connected(&bridge, Duration::from_secs(10)).await,
        "the bridge was refused"
    );
    until_heard(&bridge, &joints_key, "joint state", &joints).await;

    let users = std::fs::read_to_string(logins.join("users")).unwrap();
    let monitor_password = users
        .lines()
        .find_map(|l| l.strip_prefix("monitor:"))
        .unwrap();
    let monitor = as_user(port, "monitor", monitor_password)
        .open()
        .await
        .unwrap();
    assert!(connected(&monitor, Duration::from_secs(10)).await);
    for _ in 0..5 {
        monitor
            .put(&answer_key, "yes from the monitor")
            .await
            .unwrap();
    }
    // The bridge may answer (a speech-to-text ROS node behind it).
    let heard = until_heard(&bridge, &answer_key, "yes from speech-to-text", &answers).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let heard: Vec<String> = heard.into_iter().chain(drain(&answers)).collect();
    assert!(
        heard.iter().all(|h| h == "yes from speech-to-text"),
        "{heard:?}"
    );
    for s in [monitor, bridge, hub] {
        let _ = s.close().await;
    }
}

/// config/zenoh-bridge-ros1.json5 relays exactly the ROS topics the appliance uses, each in its
/// direction, and nothing by default: the bridge's four global modes are "disabled" and its two
/// per-topic lists name the topics of the appliance's access-control grants (ROS publishers: joint
/// states, camera, controller results, answers, requests; ROS subscribers: goals, cancels, speech).
/// Read through Zenoh's own config parser, as the bridge reads it.
#[test]
fn the_shipped_bridge_relays_exactly_the_appliances_topics() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("config/zenoh-bridge-ros1.json5")).unwrap();
    let config = zenoh::Config::from_json5(&text).unwrap();
    let get = |key: &str| -> serde_json::Value {
        serde_json::from_str(&config.get_json(&format!("plugins/ros1/{key}")).unwrap()).unwrap()
    };
    for mode in ["publisher", "subscriber", "service", "client"] {
        assert_eq!(get(&format!("{mode}_bridging_mode")), "disabled", "{mode}");
    }
    let listed = |key: &str| -> Vec<String> {
        let v = get(key);
        let map = v.as_object().unwrap_or_else(|| panic!("{key}: {v}"));
        assert!(map.values().all(|m| m == "auto"), "{key}: {v}");
        let mut topics: Vec<String> = map.keys().cloned().collect();
        topics.sort();
        topics
    };
    let (published, subscribed) = invigorate_transport::access::bridged_ros_topics();
    assert_eq!(listed("publisher_topic_custom_bridging_mode"), published);
    assert_eq!(listed("subscriber_topic_custom_bridging_mode"), subscribed);
    // What the appliance decodes and sends, written out (README's topic table).
    assert_eq!(
        published,
        [
            "/arm_controller/follow_joint_trajectory/result",
            "/gripper_controller/gripper_action/result",
            "/head_camera/depth_registered/points",
            "/head_camera/rgb/image_raw",
            "/head_controller/follow_joint_trajectory/result",
            "/invigorate/answer",
            "/invigorate/request",
            "/joint_states",
            "/torso_controller/follow_joint_trajectory/result",
        ]
    );
    assert_eq!(subscribed.len(), 9, "{subscribed:?}");
    assert!(subscribed.contains(&"/invigorate/say".to_string()));
    assert!(!published
        .iter()
        .chain(&subscribed)
        .any(|t| t.contains("point_head")));
}
