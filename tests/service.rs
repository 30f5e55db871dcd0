//! `invigorate service` as systemd runs it: a fake service manager (a Unix datagram socket named by
//! NOTIFY_SOCKET) hears its STATUS lines, READY=1 and WATCHDOG=1. Zenoh on 127.0.0.1, ports
//! 17561-17566 (no other test uses them; 17564 is packaging/check-deb.sh's).

use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use invigorate::appliance::{record, ApplianceConfig, APPLIANCE_TOML};
use invigorate::runtime::notify::Notifier;
use invigorate::service::{ServiceEnd, ServiceSetup};
use invigorate_transport::{keys, ros1};

/// What the fake service manager heard, with when.
#[derive(Clone, Default)]
struct Heard(Arc<Mutex<Vec<(Instant, String)>>>);

impl Heard {
    fn listen(path: &Path) -> Self {
        let _ = std::fs::remove_file(path);
        let socket = UnixDatagram::bind(path).unwrap();
        let heard = Heard::default();
        let h = heard.clone();
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 4096];
            while let Ok(n) = socket.recv(&mut buf) {
                let m = String::from_utf8_lossy(&buf[..n]).to_string();
                h.0.lock().unwrap().push((Instant::now(), m));
            }
        });
        heard
    }

    fn all(&self) -> Vec<(Instant, String)> {
        self.0.lock().unwrap().clone()
    }

    fn first(&self, pred: impl Fn(&str) -> bool) -> Option<Instant> {
        self.all()
            .into_iter()
            .find(|(_, m)| pred(m))
            .map(|(t, _)| t)
    }

    /// Waits up to `within` for a message `pred` accepts.
    fn wait(&self, within: Duration, what: &str, pred: impl Fn(&str) -> bool) -> Instant {
        let t0 = Instant::now();
        loop {
            if let Some(t) = self.first(&pred) {
                return t;
            }
            assert!(
                t0.elapsed() < within,
                "no {what} within {within:?}; heard {:#?}",
                self.all().iter().map(|(_, m)| m).collect::<Vec<_>>()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn pets_between(&self, from: Instant, to: Instant) -> usize {
        self.all()
            .iter()
            .filter(|(t, m)| m == "WATCHDOG=1" && *t >= from && *t < to)
            .count()
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("invigorate-service-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The built-in graph file listening on `port`, with `[service]` logging under `logs`.
fn robot_toml(port: u16, logs: &Path, bridge_wait_ms: u64) -> String {
    let listen = "listen = [\"tcp/127.0.0.1:7447\"]";
    assert!(APPLIANCE_TOML.contains(listen));
    format!(
        "{}\n[service]\nlog_dir = \"{}\"\nbridge_wait_ms = {bridge_wait_ms}\njoints_wait_ms = 20000\ncamera_wait_ms = 20000\n",
        APPLIANCE_TOML.replace(listen, &format!("listen = [\"tcp/127.0.0.1:{port}\"]")),
        logs.display()
    )
}

/// What a speech-to-text node would put: the person's request.
async fn request(robot: &zenoh::Session, text: &str) {
    robot
        .put(
            keys::ros_key(ros1::STRING, "", keys::REQUEST),
            ros1::encode_string(text),
        )
        .await
        .unwrap();
}

/// A plain grey photo: the camera and joint states flow, and NanoDet sees no object on it.
fn grey() -> image::RgbImage {
    image::RgbImage::from_pixel(640, 480, image::Rgb([128, 128, 128]))
}

#[test]
fn under_a_service_manager_ready_comes_after_the_boot_checks_and_sigterm_stops_it_cleanly() {
    use std::io::BufRead;
    let dir = scratch("binary");
    let heard = Heard::listen(&dir.join("notify.sock"));
    let logs = dir.join("logs");
    std::fs::write(dir.join("robot.toml"), robot_toml(17561, &logs, 120_000)).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_invigorate"))
        .args(["service", "--config"])
        .arg(dir.join("robot.toml"))
        .env("NOTIFY_SOCKET", dir.join("notify.sock"))
        .env("WATCHDOG_USEC", "600000")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let lines = Arc::new(Mutex::new(Vec::<String>::new()));
    let l = lines.clone();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            l.lock().unwrap().push(line);
        }
    });

    // No bridge yet: it says what it waits for, and is not ready.
    let waiting = heard.wait(Duration::from_secs(300), "bridge status", |m| {
        m.starts_with("STATUS=waiting for the bridge: no Zenoh peer or router yet")
            && m.contains("tcp/127.0.0.1:17561")
    });
    std::thread::sleep(Duration::from_millis(1500));
    assert!(heard.first(|m| m == "READY=1").is_none());
    assert_eq!(heard.pets_between(waiting, Instant::now()), 0);
    let booting = heard
        .first(|m| m.starts_with("STATUS=booting: verifying"))
        .expect("a boot status");
    assert!(booting < waiting);

    // The robot comes up: joint states and the camera flow, then READY.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let robot_up = Instant::now();
    // Controllers that take 60 s per goal: the episode is still getting ready when SIGTERM comes.
    let mut slow = invigorate::standin::photo_robot::PhotoRobot::new(grey(), Some(vec![]));
    slow.result_delay = Duration::from_secs(60);
    let (robot, stop, task) = rt.block_on(slow.spawn(17561, String::new())).unwrap();
    let ready = heard.wait(Duration::from_secs(60), "READY=1", |m| m == "READY=1");
    assert!(ready > robot_up);
    let joints = heard
        .first(|m| m.starts_with("STATUS=waiting for joint states on joint_states"))
        .expect("a joint-state status");
    let camera = heard
        .first(|m| m.starts_with("STATUS=waiting for the head camera on head_camera/rgb/image_raw"))
        .expect("a camera status");
    assert!(waiting < joints && joints < camera && camera < ready);
    heard.wait(Duration::from_secs(5), "the idle status", |m| {
        m == "STATUS=ready: waiting for a request on invigorate/request"
    });
    // Pets every 300 ms (half of WATCHDOG_USEC) from READY on.
    std::thread::sleep(Duration::from_millis(2000));
    let pets = heard.pets_between(ready, ready + Duration::from_millis(2000));
    assert!((4..=8).contains(&pets), "{pets} pets in 2 s");

    // A request starts an episode, logged under [service] log_dir.
    rt.block_on(request(&robot, "the red cup"));
    let t0 = Instant::now();
    while !lines
        .lock()
        .unwrap()
        .iter()
        .any(|l| l.starts_with("service: episode 1: \"the red cup\""))
    {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no episode: {:#?}",
            lines.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    heard.wait(Duration::from_secs(5), "the episode status", |m| {
        m == "STATUS=running an episode: \"the red cup\""
    });
    std::thread::sleep(Duration::from_millis(1500));
    let episodes: Vec<PathBuf> = std::fs::read_dir(&logs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(episodes.len(), 1, "{episodes:?}");
    let name = episodes[0]
        .file_name()
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    assert!(
        name.starts_with("episode-") && name.ends_with("Z-1"),
        "{name}"
    );

    // SIGTERM mid-episode (its get-ready motion under way): the robot is stopped, the episode's log
    // closed with the reason, STOPPING=1 said, exit 0.
    let cancels: Vec<_> = [keys::ARM, keys::TORSO, keys::HEAD]
        .iter()
        .map(|c| {
            let key = keys::ros_key(ros1::GOAL_ID, "", &c.cancel_topic());
            rt.block_on(async { robot.declare_subscriber(key).await })
                .unwrap()
        })
        .collect();
    let status = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let exit = child.wait().unwrap();
    assert_eq!(exit.code(), Some(0));
    heard.wait(Duration::from_secs(2), "STOPPING=1", |m| m == "STOPPING=1");
    assert!(heard
        .first(|m| m.starts_with("STATUS=stopping: the running episode stops the robot"))
        .is_some());
    let events = record::read_events(&episodes[0].join("episode.mcap")).unwrap();
    assert_eq!(
        events.last().map(String::as_str),
        Some("end: SafeStop(\"getting ready: shut down (SIGINT/SIGTERM)\")"),
        "{events:#?}"
    );
    // Every controller was told to stop.
    // (Sent before the exit; delivered to this peer within moments, on a loaded machine too.)
    for (c, sub) in [keys::ARM, keys::TORSO, keys::HEAD].iter().zip(&cancels) {
        let got = rt.block_on(async {
            tokio::time::timeout(Duration::from_secs(2), sub.recv_async()).await
        });
        assert!(
            matches!(got, Ok(Ok(_))),
            "no cancel on {}",
            c.cancel_topic()
        );
    }
    std::thread::sleep(Duration::from_millis(200));
    let lines = lines.lock().unwrap().clone();
    assert!(
        lines
            .iter()
            .any(|l| l
                .starts_with("service: episode 1 ended: SafeStop(\"getting ready: shut down")),
        "{lines:#?}"
    );
    assert_eq!(
        lines.last().map(String::as_str),
        Some("service: stopped after 1 episodes")
    );
    rt.block_on(async {
        let _ = stop.send(true);
        let _ = task.await;
        let _ = robot.close().await;
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

fn service_setup(
    dir: &Path,
    port: u16,
    bridge_wait_ms: u64,
    watchdog: Option<Duration>,
    stall: Option<(Duration, Duration)>,
) -> (ServiceSetup, Heard, tokio::sync::watch::Sender<bool>) {
    let socket = dir.join("notify.sock");
    let heard = Heard::listen(&socket);
    let config =
        ApplianceConfig::from_toml(&robot_toml(port, &dir.join("logs"), bridge_wait_ms)).unwrap();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let notifier = Arc::new(Notifier::to_socket(socket.to_str().unwrap(), watchdog).unwrap());
    (
        ServiceSetup {
            config,
            notifier,
            shutdown: stop_rx,
            stall_after_ready: stall,
            injected: Default::default(),
        },
        heard,
        stop_tx,
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_control_loop_stops_the_watchdog_pets_until_it_turns_again() {
    let dir = scratch("stall");
    // Pets every 200 ms; the loop stalls 1.5 s from READY for 1.5 s.
    let (setup, heard, stop) = service_setup(
        &dir,
        17562,
        60_000,
        Some(Duration::from_millis(400)),
        Some((Duration::from_millis(1500), Duration::from_millis(1500))),
    );
    let service = tokio::spawn(invigorate::service::run(setup));
    let (robot, robot_stop, robot_task) = invigorate::standin::photo_robot::spawn_photo_robot(
        grey(),
        17562,
        String::new(),
        Some(vec![]),
    )
    .await
    .unwrap();
    let h = heard.clone();
    let ready = tokio::task::spawn_blocking(move || {
        h.wait(Duration::from_secs(300), "READY=1", |m| m == "READY=1")
    })
    .await
    .unwrap();
    tokio::time::sleep(Duration::from_millis(3500)).await;
    let ms = |n| ready + Duration::from_millis(n);
    let running = heard.pets_between(ready, ms(1400));
    // The stall starts at 1.5 s; one pet may still fall within the 200 ms the beat stays fresh.
    let stalled = heard.pets_between(ms(1800), ms(3000));
    let after = heard.pets_between(ms(3100), ms(3500));
    assert!(running >= 5, "{running} pets before the stall");
    assert_eq!(stalled, 0, "pets while the control loop stalled");
    assert!(after >= 1, "no pets once the loop turned again");
    // Then a request: a whole episode (nothing on the grey table) and back to waiting.
    request(&robot, "the red cup").await;
    let h = heard.clone();
    tokio::task::spawn_blocking(move || {
        h.wait(Duration::from_secs(120), "the return to waiting", |m| {
            m == "STATUS=running an episode: \"the red cup\""
        });
        let t0 = Instant::now();
        while h
            .all()
            .iter()
            .filter(|(_, m)| m == "STATUS=ready: waiting for a request on invigorate/request")
            .count()
            < 2
        {
            assert!(
                t0.elapsed() < Duration::from_secs(120),
                "the episode never ended"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    })
    .await
    .unwrap();
    let folder = std::fs::read_dir(dir.join("logs"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let events = record::read_events(&folder.join("episode.mcap")).unwrap();
    assert_eq!(events.last().map(String::as_str), Some("end: NothingSeen"));
    stop.send(true).unwrap();
    let end = service.await.unwrap().unwrap();
    assert_eq!(end, ServiceEnd { episodes: 1 });
    assert!(heard.first(|m| m == "STOPPING=1").is_some());
    let _ = robot_stop.send(true);
    let _ = robot_task.await;
    let _ = robot.close().await;
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The service under test with the grey photo's stand-in robot on its port, from READY on.
struct Served {
    service: tokio::task::JoinHandle<anyhow::Result<ServiceEnd>>,
    heard: Heard,
    stop: tokio::sync::watch::Sender<bool>,
    robot: zenoh::Session,
    robot_stop: tokio::sync::watch::Sender<bool>,
    robot_task: tokio::task::JoinHandle<anyhow::Result<()>>,
    /// What the service says to the person, as the robot's speaker hears it.
    said: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl Served {
    async fn start(
        setup: ServiceSetup,
        heard: Heard,
        stop: tokio::sync::watch::Sender<bool>,
        port: u16,
    ) -> Self {
        let service = tokio::spawn(invigorate::service::run(setup));
        let (robot, robot_stop, robot_task) = invigorate::standin::photo_robot::spawn_photo_robot(
            grey(),
            port,
            String::new(),
            Some(vec![]),
        )
        .await
        .unwrap();
        let said = robot
            .declare_subscriber(keys::ros_key(ros1::STRING, "", keys::SAY))
            .await
            .unwrap();
        let served = Served {
            service,
            heard,
            stop,
            robot,
            robot_stop,
            robot_task,
            said,
        };
        served
            .wait(Duration::from_secs(300), "READY=1", |m| m == "READY=1")
            .await;
        served
    }

    /// When the service manager heard a message `pred` accepts, waiting up to `within`.
    async fn wait(
        &self,
        within: Duration,
        what: &'static str,
        pred: impl Fn(&str) -> bool + Send + 'static,
    ) -> Instant {
        let h = self.heard.clone();
        tokio::task::spawn_blocking(move || h.wait(within, what, pred))
            .await
            .unwrap()
    }

    /// The next thing the service says to the person is `text` (within 5 s).
    async fn says(&self, text: &str) {
        let s = tokio::time::timeout(Duration::from_secs(5), self.said.recv_async())
            .await
            .expect("the robot says why")
            .unwrap();
        assert_eq!(ros1::decode_string(&s.payload().to_bytes()).unwrap(), text);
    }

    /// A subscription of the robot's to `key`.
    async fn robot_hears(
        &self,
        key: String,
    ) -> zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>> {
        self.robot.declare_subscriber(key).await.unwrap()
    }

    /// Stops the service (its end, within 30 s), then the robot.
    async fn end(self) -> ServiceEnd {
        self.stop.send(true).unwrap();
        let end = tokio::time::timeout(Duration::from_secs(30), self.service)
            .await
            .expect("the service stops")
            .unwrap()
            .unwrap();
        let _ = self.robot_stop.send(true);
        let _ = self.robot_task.await;
        let _ = self.robot.close().await;
        end
    }
}

/// A hung episode: its perceive task stops answering (as a deadlock in a network would) and the
/// graph file says to wait for it, so the episode itself never moves on, while the control loop
/// keeps turning. Past the percept's bound (perceive's deadline, 1 s) and the grace (1 s) the
/// service names the hang, cancels every arm, torso and head goal (seen by a peer, as the bridge
/// would relay them) and stops petting the watchdog, so systemd would restart it. Port 17587.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hung_episode_stops_the_robot_and_the_watchdog_pets() {
    let dir = scratch("hung");
    let port = 17587;
    let (mut setup, heard, stop) =
        service_setup(&dir, port, 60_000, Some(Duration::from_millis(400)), None);
    setup.config.on_stale_percept = invigorate::appliance::StalePercept::Wait;
    for t in &mut setup.config.tasks {
        if t.kind == "perceive" {
            t.deadline_ms = 1000;
        }
    }
    setup.config.service.hang_grace_ms = 1000;
    setup.injected.perceive_stalls_at = Some(1);
    let served = Served::start(setup, heard, stop, port).await;
    let mut cancels = vec![];
    for a in [keys::ARM, keys::TORSO, keys::HEAD] {
        let key = keys::ros_key(ros1::GOAL_ID, "", &a.cancel_topic());
        cancels.push(served.robot_hears(key).await);
    }
    request(&served.robot, "the red cup").await;
    let asked = Instant::now();
    let hung = served
        .wait(Duration::from_secs(60), "the hang", |m| {
            m.starts_with("STATUS=episode 1 hung: a percept overdue by ")
        })
        .await;
    let heard = served.heard.clone();
    // Not before the percept's bound and the grace.
    assert!(hung - asked >= Duration::from_secs(2), "{:?}", hung - asked);
    let status = heard
        .all()
        .into_iter()
        .find(|(_, m)| m.starts_with("STATUS=episode 1 hung"))
        .unwrap()
        .1;
    assert!(
        status.ends_with("(hang_grace_ms 1000); robot stopped, watchdog pets stopped"),
        "{status}"
    );
    for c in &cancels {
        let s = tokio::time::timeout(Duration::from_secs(5), c.recv_async())
            .await
            .expect("a cancel of every goal")
            .unwrap();
        let id = ros1::decode_goal_id(&s.payload().to_bytes()).unwrap();
        assert_eq!(id.id, "", "an empty goal id cancels every goal");
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    // One pet may still fall within the 200 ms the last beat stays fresh.
    let pets = heard.pets_between(
        hung + Duration::from_millis(300),
        hung + Duration::from_millis(1500),
    );
    assert_eq!(pets, 0, "pets after the hang");
    assert!(heard.pets_between(hung - Duration::from_millis(1000), hung) >= 3);
    served.end().await;
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The log folder gone after boot (a file in its place: as root, permissions would not stop the
/// service): the request is declined, said so, and nothing moves; the service stays up, and once
/// the folder is back the next request runs. Port 17588.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_log_folder_that_cannot_be_made_declines_the_request_and_the_service_stays_up() {
    let dir = scratch("no-log-folder");
    let port = 17588;
    let (setup, heard, stop) = service_setup(&dir, port, 60_000, None, None);
    let logs = setup.config.service.log_dir.clone();
    let served = Served::start(setup, heard, stop, port).await;
    let arm_goals = served
        .robot_hears(keys::ros_key(keys::ARM.goal, "", &keys::ARM.goal_topic()))
        .await;
    std::fs::remove_dir_all(&logs).unwrap();
    std::fs::write(&logs, "not a folder").unwrap();
    request(&served.robot, "the red cup").await;
    served
        .wait(Duration::from_secs(30), "the declined episode", |m| {
            m.starts_with("STATUS=episode 1 not started: its log folder ")
        })
        .await;
    served.says(invigorate::service::CANNOT_LOG).await;
    assert!(arm_goals.try_recv().unwrap().is_none(), "nothing moves");
    assert!(!served.service.is_finished(), "the service ended");
    // The folder back: the next request is an episode, logged.
    std::fs::remove_file(&logs).unwrap();
    std::fs::create_dir_all(&logs).unwrap();
    request(&served.robot, "the red cup").await;
    served
        .wait(Duration::from_secs(120), "the second episode", |m| {
            m == "STATUS=running an episode: \"the red cup\""
        })
        .await;
    let t0 = Instant::now();
    while std::fs::read_dir(&logs).unwrap().count() == 0 {
        assert!(t0.elapsed() < Duration::from_secs(10), "no episode folder");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(served.end().await, ServiceEnd { episodes: 2 });
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The robot link lost while the service waits between requests (the robot's joint states stop):
/// the service says so, and a request that comes meanwhile is declined, said so, and starts no
/// episode. Port 17592.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_while_the_robot_link_is_lost_is_declined() {
    let dir = scratch("link-lost");
    let port = 17592;
    let (setup, heard, stop) = service_setup(&dir, port, 60_000, None, None);
    let logs = setup.config.service.log_dir.clone();
    let served = Served::start(setup, heard, stop, port).await;
    // The robot's drivers stop (its Zenoh session stays: the bridge is up, the robot is not).
    let _ = served.robot_stop.send(true);
    served
        .wait(Duration::from_secs(10), "the lost link", |m| {
            m == "STATUS=robot link lost: no joint state on joint_states for 2 s"
        })
        .await;
    request(&served.robot, "the red cup").await;
    served
        .wait(Duration::from_secs(10), "the declined request", |m| {
            m == "STATUS=request \"the red cup\" declined: the robot link is lost (no joint state on joint_states)"
        })
        .await;
    served.says(invigorate::service::NO_ROBOT).await;
    assert_eq!(
        std::fs::read_dir(&logs).unwrap().count(),
        0,
        "an episode was started"
    );
    assert_eq!(served.end().await, ServiceEnd { episodes: 0 });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_no_bridge_the_boot_wait_ends_failed_naming_what_it_waited_for() {
    let dir = scratch("no-bridge");
    let (setup, heard, _stop) = service_setup(&dir, 17563, 1500, None, None);
    let e = invigorate::service::run(setup)
        .await
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("no bridge within 1500 ms: no Zenoh peer or router")
            && e.contains("tcp/127.0.0.1:17563"),
        "{e}"
    );
    assert!(heard.first(|m| m == "READY=1").is_none());
    let failed = heard
        .first(|m| m.starts_with("STATUS=boot failed: no bridge within 1500 ms"))
        .expect("a failed status");
    let waited = heard
        .first(|m| m.starts_with("STATUS=waiting for the bridge"))
        .expect("a waiting status");
    assert!(waited < failed);
    std::fs::remove_dir_all(&dir).unwrap();

    // As on the robot: a client of the bridge, which is not there, so the session cannot open.
    let dir = scratch("no-bridge-client");
    let (mut setup, heard, _stop) = service_setup(&dir, 17565, 2500, None, None);
    setup.config.zenoh.mode = "client".into();
    setup.config.zenoh.connect = std::mem::take(&mut setup.config.zenoh.listen);
    let e = invigorate::service::run(setup)
        .await
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("no bridge within 2500 ms: "), "{e}");
    let retries = heard
        .all()
        .iter()
        .filter(|(_, m)| m.starts_with("STATUS=waiting for the bridge: zenoh: opening a session"))
        .count();
    // One attempt a second for 2.5 s.
    assert!((2..=4).contains(&retries), "{retries} attempts");
    assert!(heard.first(|m| m == "READY=1").is_none());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn joint_states_without_a_camera_end_the_boot_naming_the_camera() {
    let dir = scratch("no-camera");
    let (mut setup, heard, _stop) = service_setup(&dir, 17566, 60_000, None, None);
    setup.config.service.camera_wait_ms = 1500;
    let service = tokio::spawn(invigorate::service::run(setup));
    // A robot whose driver runs but whose camera does not: joint states only.
    let robot = invigorate_transport::ZenohSettings::peer_connecting_to("tcp/127.0.0.1:17566")
        .open()
        .await
        .unwrap();
    let js = ros1::JointState {
        stamp_ns: 0,
        name: vec!["torso_lift_joint".into()],
        position: vec![0.1],
        velocity: vec![0.0],
    };
    let key = keys::ros_key(ros1::JOINT_STATE, "", keys::JOINT_STATES);
    let e = loop {
        if service.is_finished() {
            break service.await.unwrap().unwrap_err().to_string();
        }
        robot
            .put(&key, ros1::encode_joint_state(&js))
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert_eq!(
        e,
        "no head camera image on head_camera/rgb/image_raw within 1500 ms"
    );
    let joints = heard
        .first(|m| m.starts_with("STATUS=waiting for joint states"))
        .unwrap();
    let camera = heard
        .first(|m| m.starts_with("STATUS=waiting for the head camera"))
        .unwrap();
    let failed = heard
        .first(|m| m == "STATUS=boot failed: no head camera image on head_camera/rgb/image_raw within 1500 ms")
        .unwrap();
    assert!(joints < camera && camera < failed);
    assert!(heard.first(|m| m == "READY=1").is_none());
    let _ = robot.close().await;
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A Zenoh config that cannot work (access control on, its users file missing) fails the boot at
/// once, naming the file, rather than waiting out the bridge's bound as if the bridge were late.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_missing_users_file_fails_the_boot_at_once_and_names_it() {
    let dir = scratch("no-users");
    let (mut setup, heard, _stop) = service_setup(&dir, 17563, 120_000, None, None);
    let missing = dir.join("zenoh/users");
    setup.config.zenoh.auth.users_file = Some(missing.clone());
    setup.config.zenoh.access.monitors = vec!["monitor".into()];
    let t0 = Instant::now();
    let err = invigorate::service::run(setup)
        .await
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("zenoh.auth.users_file") && err.contains(&missing.display().to_string()),
        "{err}"
    );
    // Well inside the bridge's 120 s bound (the boot's weight checks come first).
    assert!(t0.elapsed() < Duration::from_secs(60), "{:?}", t0.elapsed());
    let h = heard.clone();
    tokio::task::spawn_blocking(move || {
        h.wait(Duration::from_secs(5), "the boot failure", |m| {
            m.starts_with("STATUS=boot failed: the Zenoh config: ")
        })
    })
    .await
    .unwrap();
    assert!(heard.first(|m| m == "READY=1").is_none());
    std::fs::remove_dir_all(&dir).unwrap();
}
