//! The appliance as the robot's system service (`invigorate service`, the Debian package's
//! systemd unit): boot checks, each wait bounded and reported to the service manager, `READY=1`
//! only once the networks are warm, the Zenoh session is open, the bridge is there and the robot's
//! joint states and head camera flow; then one episode per request on `invigorate/request`, each
//! logged under the log folder, which is kept under a size cap by deleting the oldest episodes.
//! The control loop beats a heartbeat that the watchdog thread turns into `WATCHDOG=1`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use invigorate_planner::Policy;
use invigorate_transport::{keys, ros1};
use serde::Deserialize;
use tokio::sync::watch;

use crate::appliance::camera_run::CameraRun;
use crate::appliance::{ApplianceConfig, EpisodeEnd, EpisodeReport};
use crate::runtime::notify::Notifier;
use crate::runtime::watchdog::{spawn_watchdog, Heartbeat, WatchdogTiming};
use crate::runtime::Progress;

/// `[service]` in the robot's config (/etc/invigorate/robot.toml).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceConfig {
    /// Episode logs (one folder per episode: the MCAP log, and pictures if `pictures`).
    pub log_dir: PathBuf,
    /// The log folder's cap: after each episode the oldest episodes go until it holds at most this.
    pub max_log_mb: u64,
    /// How long boot waits for the Zenoh session and a peer or router (zenoh-bridge-ros1).
    pub bridge_wait_ms: u64,
    /// How long boot then waits for the robot's joint states.
    pub joints_wait_ms: u64,
    /// How long boot then waits for the head camera's image.
    pub camera_wait_ms: u64,
    /// The planning policy of every episode ("full" is INVIGORATE).
    pub policy: String,
    /// An annotated PNG per decision beside each episode's log.
    pub pictures: bool,
    /// The weights folder (its manifest.toml); default `boot::default_manifest`.
    pub weights: Option<PathBuf>,
    /// An episode this long past the bound of the stage it is in (a percept, a motion, an answer)
    /// is hung: the robot is stopped and the watchdog pets stop, so systemd restarts the service.
    pub hang_grace_ms: u64,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            log_dir: "/var/log/invigorate".into(),
            max_log_mb: 2048,
            bridge_wait_ms: 120_000,
            joints_wait_ms: 30_000,
            camera_wait_ms: 30_000,
            policy: "full".into(),
            pictures: false,
            weights: None,
            hang_grace_ms: 5_000,
        }
    }
}

/// What the service runs with.
pub struct ServiceSetup {
    pub config: ApplianceConfig,
    pub notifier: Arc<Notifier>,
    /// True on SIGTERM/SIGINT: the running episode stops the robot and closes its log, then the
    /// service ends.
    pub shutdown: watch::Receiver<bool>,
    /// Fault tests: the control loop blocks its thread for `.1`, starting `.0` after READY.
    pub stall_after_ready: Option<(Duration, Duration)>,
    /// Fault tests: what each episode's tasks are made to do.
    pub injected: crate::appliance::InjectedPanics,
}

/// How the service ended: boot failures are errors (systemd restarts on failure).
#[derive(Debug, PartialEq)]
pub struct ServiceEnd {
    pub episodes: usize,
}

/// Boot checks, then episodes until shutdown.
pub async fn run(setup: ServiceSetup) -> anyhow::Result<ServiceEnd> {
    let ServiceSetup {
        config,
        notifier,
        mut shutdown,
        stall_after_ready,
        injected,
    } = setup;
    let svc = config.service.clone();
    let policy: Policy = svc
        .policy
        .parse()
        .map_err(|e| anyhow::anyhow!("[service] policy: {e}"))?;
    std::fs::create_dir_all(&svc.log_dir)
        .with_context(|| format!("[service] log_dir {}", svc.log_dir.display()))?;

    let manifest = svc
        .weights
        .as_ref()
        .map(|w| w.join("manifest.toml"))
        .unwrap_or_else(crate::boot::default_manifest);
    notifier.status(&format!(
        "booting: verifying {} and warming up the networks",
        manifest.display()
    ));
    let nets = {
        let m = manifest.clone();
        let booted = tokio::task::spawn_blocking(move || crate::boot::boot_and_report_from(&m))
            .await
            .context("boot panicked")?;
        match booted {
            Ok(n) => n,
            Err(e) => {
                notifier.status(&format!("boot failed: {e:#}"));
                return Err(e);
            }
        }
    };
    let detector = nets
        .detector
        .clone()
        .with_context(|| format!("{} lists no detector", manifest.display()))?;

    let live = match &config.live {
        Some(l) => {
            notifier.status(&format!("starting the live view on {}:{}", l.host, l.port));
            match l.start().await {
                Ok(v) => Some(v),
                Err(e) => {
                    notifier.status(&format!("boot failed: {e:#}"));
                    return Err(e);
                }
            }
        }
        None => None,
    };
    let Some(session) = open_and_find_bridge(&config, &notifier, &shutdown).await? else {
        return Ok(ServiceEnd { episodes: 0 });
    };
    let ns = config.zenoh.bridge_namespace.clone();
    // Ring channels of one: only whether (and when) a sample came matters, and a full queue would
    // hold up the session's receiving thread.
    let latest = |topic: &'static str, ty: ros1::RosType| {
        let key = keys::ros_key(ty, &ns, topic);
        let session = session.clone();
        async move {
            session
                .declare_subscriber(key)
                .with(zenoh::handlers::RingChannel::new(1))
                .await
                .map_err(|e| anyhow::anyhow!("subscribing to {topic}: {e}"))
        }
    };
    let joints = latest(keys::JOINT_STATES, ros1::JOINT_STATE).await?;
    let camera = latest(keys::HEAD_CAMERA_IMAGE, ros1::IMAGE).await?;
    // (subscriber, topic, what is awaited, what is missing past the bound, who sends it, bound)
    let waits = [
        (
            &joints,
            keys::JOINT_STATES,
            "joint states",
            "no joint state",
            "the robot's driver",
            svc.joints_wait_ms,
        ),
        (
            &camera,
            keys::HEAD_CAMERA_IMAGE,
            "the head camera",
            "no head camera image",
            "the camera's driver",
            svc.camera_wait_ms,
        ),
    ];
    for (sub, topic, what, missing, who, within) in waits {
        let seen = wait_for_first(
            sub,
            &notifier,
            &shutdown,
            Duration::from_millis(within),
            |s| format!("waiting for {what} on {topic} (the bridge is up; is {who} running?): {s}"),
        )
        .await;
        match seen {
            Waited::Seen => println!("service: {what} on {topic}"),
            Waited::Shutdown => return close(session, &notifier, 0).await,
            Waited::TimedOut => {
                let why = format!("{missing} on {topic} within {within} ms");
                notifier.status(&format!("boot failed: {why}"));
                let _ = session.close().await;
                anyhow::bail!("{why}");
            }
        }
    }

    drop(camera);
    let requests = session
        .declare_subscriber(keys::ros_key(ros1::STRING, &ns, keys::REQUEST))
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to {}: {e}", keys::REQUEST))?;
    let idle = format!("ready: waiting for a request on {}", keys::REQUEST);
    notifier.ready();
    notifier.status(&idle);
    println!("service: {idle}");

    let heartbeat = Heartbeat::default();
    heartbeat.beat();
    let timing = notifier.watchdog_timeout().map(WatchdogTiming::for_timeout);
    let watchdog_stop = Arc::new(AtomicBool::new(false));
    let watchdog = timing.map(|t| {
        spawn_watchdog(
            notifier.clone(),
            heartbeat.clone(),
            t,
            watchdog_stop.clone(),
        )
    });
    let mut tick =
        tokio::time::interval(timing.map_or(Duration::from_millis(250), |t| t.beat_every));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let stall_at = stall_after_ready.map(|(after, span)| (Instant::now() + after, span));
    let mut stalled = false;

    let mut episodes = 0usize;
    let mut running: Option<tokio::task::JoinHandle<anyhow::Result<EpisodeReport>>> = None;
    let mut last_joints = Instant::now();
    let mut link_lost = false;
    // The running episode's promised progress, and whether it was found hung.
    let mut progress: Option<Progress> = None;
    let mut hung = false;
    loop {
        tokio::select! {
            r = shutdown.changed() => {
                if r.is_err() || *shutdown.borrow() {
                    break;
                }
            }
            Ok(_) = joints.recv_async() => {
                last_joints = Instant::now();
                if link_lost {
                    link_lost = false;
                    notifier.status(if running.is_some() { "running an episode" } else { &idle });
                    println!("service: joint states are back");
                }
            }
            Ok(s) = requests.recv_async() => {
                let text = match ros1::decode_string(&s.payload().to_bytes()) {
                    Ok(t) if !t.trim().is_empty() => t,
                    Ok(_) => continue,
                    Err(e) => {
                        eprintln!("service: a request that is no std_msgs/String ({e}): ignored");
                        continue;
                    }
                };
                // An episode would only wait for the robot and stop: nothing starts without it.
                if link_lost {
                    let why = format!("request \"{text}\" declined: the robot link is lost (no joint state on {})", keys::JOINT_STATES);
                    decline(&notifier, &session, &ns, &why, NO_ROBOT).await;
                    continue;
                }
                if running.is_some() {
                    println!("service: busy, request \"{text}\" declined");
                    say(&session, &ns, "I am still on the last request; ask me again when I am done.").await;
                    continue;
                }
                episodes += 1;
                let dir = svc.log_dir.join(episode_folder(std::time::SystemTime::now(), episodes));
                // Nothing moves without its log; the service stays up for the next request.
                if let Err(e) = std::fs::create_dir_all(&dir) {
                    let why = format!("episode {episodes} not started: its log folder {}: {e}", dir.display());
                    decline(&notifier, &session, &ns, &why, CANNOT_LOG).await;
                    continue;
                }
                println!("service: episode {episodes}: \"{text}\" (log {})", dir.display());
                notifier.status(&format!("running an episode: \"{text}\""));
                let mut episode = CameraRun::new(config.clone(), detector.clone(), &text, dir.join("episode.mcap"));
                episode.grounding = nets.grounding.clone();
                episode.policy = policy;
                episode.seed = episodes as u64;
                episode.print = true;
                episode.shutdown = shutdown.clone();
                episode.networks = nets.ready.clone();
                episode.png_dir = svc.pictures.then(|| dir.clone());
                episode.live = live.clone();
                episode.panics = injected;
                let promised = Progress::new(Duration::from_millis(svc.hang_grace_ms));
                episode.progress = Some(promised.clone());
                progress = Some(promised);
                running = Some(tokio::spawn(episode.run(session.clone())));
            }
            r = async { running.as_mut().expect("guarded").await }, if running.is_some() => {
                running = None;
                progress = None;
                // (an episode found hung that ended after all: the next one is watched afresh)
                hung = false;
                println!("service: episode {episodes} {}", outcome(r));
                match prune_logs(&svc.log_dir, svc.max_log_mb.saturating_mul(1 << 20)) {
                    Ok(gone) => {
                        for g in gone {
                            println!("service: log cap {} MB: removed {}", svc.max_log_mb, g.display());
                        }
                    }
                    Err(e) => eprintln!("service: log cap: {e:#}"),
                }
                notifier.status(&idle);
            }
            _ = tick.tick() => {
                // A hung episode (past its stage's bound and the grace) is not progress: the robot
                // stops, and so do the pets; without a watchdog the episode is given up on here.
                match progress.as_ref().and_then(|p| p.overdue(Instant::now())) {
                    None => heartbeat.beat(),
                    Some((late, what)) if !hung => {
                        hung = true;
                        let why = format!(
                            "episode {episodes} hung: {what} overdue by {} ms (hang_grace_ms {}); robot stopped{}",
                            late.as_millis(),
                            svc.hang_grace_ms,
                            if watchdog.is_some() { ", watchdog pets stopped" } else { ", episode aborted" }
                        );
                        println!("service: {why}");
                        notifier.status(&why);
                        invigorate_transport::link::safe_stop(&session, &ns).await;
                        if watchdog.is_none() {
                            if let Some(r) = running.take() {
                                r.abort();
                            }
                            progress = None;
                            hung = false;
                            notifier.status(&idle);
                        }
                    }
                    Some(_) => {}
                }
                if !link_lost && last_joints.elapsed() > Duration::from_secs(2) {
                    link_lost = true;
                    let why = format!("robot link lost: no joint state on {} for 2 s", keys::JOINT_STATES);
                    println!("service: {why}");
                    notifier.status(&why);
                }
                if let Some((at, span)) = stall_at {
                    if !stalled && Instant::now() >= at {
                        stalled = true;
                        // The injected fault: this thread stops turning the loop, as a deadlock would.
                        std::thread::sleep(span);
                    }
                }
            }
        }
    }
    if let Some(mut episode) = running.take() {
        notifier.status("stopping: the running episode stops the robot and closes its log");
        match tokio::time::timeout(Duration::from_secs(10), &mut episode).await {
            Ok(r) => println!("service: episode {episodes} {}", outcome(r)),
            Err(_) => {
                episode.abort();
                println!("service: episode {episodes} did not stop within 10 s: aborted");
            }
        }
    }
    watchdog_stop.store(true, Ordering::SeqCst);
    if let Some(w) = watchdog {
        let _ = w.join();
    }
    close(session, &notifier, episodes).await
}

async fn close(
    session: zenoh::Session,
    notifier: &Notifier,
    episodes: usize,
) -> anyhow::Result<ServiceEnd> {
    notifier.status("stopping: closing the Zenoh session");
    notifier.stopping();
    let _ = session.close().await;
    println!("service: stopped after {episodes} episodes");
    Ok(ServiceEnd { episodes })
}

/// How a finished episode task went, as the service's line says it.
fn outcome(r: Result<anyhow::Result<EpisodeReport>, tokio::task::JoinError>) -> String {
    match r {
        Ok(Ok(report)) => verdict(&report),
        Ok(Err(e)) => format!("failed: {e:#}"),
        Err(e) => format!("panicked: {e}"),
    }
}

fn verdict(report: &EpisodeReport) -> String {
    let end = match &report.end {
        EpisodeEnd::HandedOver(id) => format!("handed over object {id}"),
        end => format!("ended: {end:?}"),
    };
    format!(
        "{end}; {} questions; log {}",
        report.questions,
        report.log.display()
    )
}

/// Said to a request while the robot's joint states are not heard.
pub const NO_ROBOT: &str = "I cannot reach my arm's controllers right now, so I will not start.";

/// Said when an episode cannot keep its log (a full disk, a log folder gone).
pub const CANNOT_LOG: &str = "I cannot keep a record of what I do right now, so I will not move.";

/// A request not taken: `why` on the service's output and status, `spoken` to the person.
async fn decline(notifier: &Notifier, session: &zenoh::Session, ns: &str, why: &str, spoken: &str) {
    println!("service: {why}");
    notifier.status(why);
    say(session, ns, spoken).await;
}

async fn say(session: &zenoh::Session, ns: &str, text: &str) {
    let key = keys::ros_key(ros1::STRING, ns, keys::SAY);
    if let Err(e) =
        invigorate_transport::qos::put_control(session, key, ros1::encode_string(text)).await
    {
        eprintln!("service: speech out: {e}");
    }
}

/// Opens the session and waits for a peer or router on it (the bridge), both bounded by
/// `bridge_wait_ms`. None: shut down while waiting.
async fn open_and_find_bridge(
    config: &ApplianceConfig,
    notifier: &Notifier,
    shutdown: &watch::Receiver<bool>,
) -> anyhow::Result<Option<zenoh::Session>> {
    let within = Duration::from_millis(config.service.bridge_wait_ms);
    let z = &config.zenoh;
    let t0 = Instant::now();
    let waited = |t0: Instant| {
        format!(
            "{} s of {} s",
            t0.elapsed().as_secs(),
            within.as_millis() / 1000
        )
    };
    notifier.status("opening the Zenoh session");
    // A config that cannot work (a missing users file, a role naming an unknown user) is said at
    // once: waiting would not mend it.
    if let Err(e) = z.to_config() {
        let why = format!("the Zenoh config: {e}");
        notifier.status(&format!("boot failed: {why}"));
        anyhow::bail!("{why}");
    }
    let session = loop {
        match z.open().await {
            Ok(s) => break s,
            Err(e) => {
                notifier.status(&format!("waiting for the bridge: {e} ({})", waited(t0)));
                if t0.elapsed() >= within {
                    let why = format!("no bridge within {} ms: {e}", within.as_millis());
                    notifier.status(&format!("boot failed: {why}"));
                    anyhow::bail!("{why}");
                }
            }
        }
        if pause(shutdown, Duration::from_secs(1)).await {
            return Ok(None);
        }
    };
    let mut reported = None;
    loop {
        let info = session.info();
        let found = info.peers_zid().await.count() + info.routers_zid().await.count();
        if found > 0 {
            println!("service: the bridge is up ({found} Zenoh peers or routers)");
            return Ok(Some(session));
        }
        let secs = t0.elapsed().as_secs();
        if reported != Some(secs) {
            reported = Some(secs);
            notifier.status(&format!(
                "waiting for the bridge: no Zenoh peer or router yet (listen {:?}, connect {:?}; {})",
                z.listen,
                z.connect,
                waited(t0)
            ));
        }
        if t0.elapsed() >= within {
            let why = format!(
                "no bridge within {} ms: no Zenoh peer or router (listen {:?}, connect {:?})",
                within.as_millis(),
                z.listen,
                z.connect
            );
            notifier.status(&format!("boot failed: {why}"));
            let _ = session.close().await;
            anyhow::bail!("{why}");
        }
        if pause(shutdown, Duration::from_millis(100)).await {
            let _ = session.close().await;
            return Ok(None);
        }
    }
}

/// Sleeps `d`; true if shut down meanwhile.
async fn pause(shutdown: &watch::Receiver<bool>, d: Duration) -> bool {
    let mut s = shutdown.clone();
    tokio::select! {
        _ = tokio::time::sleep(d) => *shutdown.borrow(),
        _ = s.wait_for(|v| *v) => true,
    }
}

type Latest = zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

enum Waited {
    Seen,
    TimedOut,
    Shutdown,
}

/// Waits for a first sample, saying each second how long it has waited.
async fn wait_for_first(
    sub: &Latest,
    notifier: &Notifier,
    shutdown: &watch::Receiver<bool>,
    within: Duration,
    status: impl Fn(String) -> String,
) -> Waited {
    let t0 = Instant::now();
    loop {
        notifier.status(&status(format!(
            "{} s of {} s",
            t0.elapsed().as_secs(),
            within.as_millis() / 1000
        )));
        let left = within.saturating_sub(t0.elapsed());
        if left.is_zero() {
            return Waited::TimedOut;
        }
        let mut s = shutdown.clone();
        tokio::select! {
            r = tokio::time::timeout(left.min(Duration::from_secs(1)), sub.recv_async()) => {
                if let Ok(Ok(_)) = r {
                    return Waited::Seen;
                }
            }
            _ = s.wait_for(|v| *v) => return Waited::Shutdown,
        }
    }
}

/// `episode-20261217T034600Z-3`: when it started (UTC) and its number since boot.
pub fn episode_folder(at: std::time::SystemTime, n: usize) -> String {
    let secs = at
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "episode-{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z-{n}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Keeps `dir` under `cap` bytes: removes the oldest episode folders (by modification time, then
/// name) until the rest fit, never the newest one. Returns what it removed.
pub fn prune_logs(dir: &Path, cap: u64) -> anyhow::Result<Vec<PathBuf>> {
    let mut episodes = vec![];
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let e = e?;
        let path = e.path();
        let is_episode = e.file_type()?.is_dir()
            && path
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("episode-"));
        if !is_episode {
            continue;
        }
        let modified = e.metadata()?.modified()?;
        episodes.push((modified, path.clone(), tree_size(&path)?));
    }
    episodes.sort();
    let mut total: u64 = episodes.iter().map(|e| e.2).sum();
    let mut removed = vec![];
    let keep_newest = episodes.len().saturating_sub(1);
    for (_, path, size) in episodes.into_iter().take(keep_newest) {
        if total <= cap {
            break;
        }
        std::fs::remove_dir_all(&path).with_context(|| format!("removing {}", path.display()))?;
        total -= size;
        removed.push(path);
    }
    Ok(removed)
}

fn tree_size(path: &Path) -> anyhow::Result<u64> {
    let mut n = 0;
    for e in std::fs::read_dir(path)? {
        let e = e?;
        let t = e.file_type()?;
        n += if t.is_dir() {
            tree_size(&e.path())?
        } else {
            e.metadata()?.len()
        };
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{SystemTime, UNIX_EPOCH};

    #[test]
    fn episode_folders_are_named_by_their_utc_start() {
        // `date -u -d @1797478560 +%Y%m%dT%H%M%SZ` gives 20261217T033600Z.
        let at = UNIX_EPOCH + Duration::from_secs(1_797_478_560);
        assert_eq!(episode_folder(at, 3), "episode-20261217T033600Z-3");
        assert_eq!(episode_folder(UNIX_EPOCH, 1), "episode-19700101T000000Z-1");
        // A leap day: `date -u -d 2024-02-29T23:59:59Z +%s` is 1709251199.
        let leap = UNIX_EPOCH + Duration::from_secs(1_709_251_199);
        assert_eq!(episode_folder(leap, 7), "episode-20240229T235959Z-7");
    }

    #[test]
    fn the_log_cap_removes_the_oldest_episodes_and_never_the_newest() {
        let dir = std::env::temp_dir().join(format!("prune-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let now = SystemTime::now();
        for (i, kb) in [(1, 300), (2, 300), (3, 300), (4, 500)] {
            let e = dir.join(format!("episode-x-{i}"));
            std::fs::create_dir_all(e.join("pictures")).unwrap();
            std::fs::write(e.join("episode.mcap"), vec![0u8; kb * 1000 - 100]).unwrap();
            std::fs::write(e.join("pictures/step-01.png"), vec![0u8; 100]).unwrap();
            // Older episodes have older times.
            let t = now - Duration::from_secs(100 - i as u64);
            std::fs::File::options()
                .write(true)
                .open(e.join("episode.mcap"))
                .unwrap()
                .set_modified(t)
                .unwrap();
            std::fs::File::open(&e).unwrap().set_modified(t).unwrap();
        }
        // Not an episode: never counted, never removed.
        std::fs::write(dir.join("notes.txt"), vec![0u8; 5000]).unwrap();
        // 1.4 MB in episodes, a 0.9 MB cap: the two oldest go (1.4 -> 1.1 -> 0.8).
        let gone = prune_logs(&dir, 900_000).unwrap();
        let names: Vec<_> = gone
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
            .collect();
        assert_eq!(names, ["episode-x-1", "episode-x-2"]);
        assert!(dir.join("episode-x-3").is_dir() && dir.join("notes.txt").is_file());
        // A cap below the newest alone still keeps the newest.
        let gone = prune_logs(&dir, 1).unwrap();
        assert_eq!(gone, [dir.join("episode-x-3")]);
        assert!(dir.join("episode-x-4/episode.mcap").is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The unit's start timeout must outlast the boot waits robot.toml allows, or systemd kills a
    /// boot that is still within its bounds; and it must start the config the package installs.
    #[test]
    fn the_units_timeouts_hold_the_robots_boot_waits() {
        let unit = include_str!("../../packaging/invigorate.service");
        let key = |k: &str| {
            unit.lines()
                .find_map(|l| l.strip_prefix(&format!("{k}=")))
                .unwrap_or_else(|| panic!("the unit has no {k}="))
        };
        let secs = |k: &str| key(k).parse::<u64>().unwrap();
        let c = ApplianceConfig::from_toml(include_str!("../../config/robot.toml")).unwrap();
        let s = &c.service;
        let waits_ms = s.bridge_wait_ms + s.joints_wait_ms + s.camera_wait_ms;
        // A minute for the networks' verification and warm-up on the robot's CPU.
        assert!(
            secs("TimeoutStartSec") * 1000 >= waits_ms + 60_000,
            "TimeoutStartSec {} s < boot waits {waits_ms} ms + 60 s",
            secs("TimeoutStartSec")
        );
        assert_eq!(key("Type"), "notify");
        assert!(secs("WatchdogSec") >= 2);
        assert_eq!(
            key("ExecStart"),
            "/usr/bin/invigorate service --config /etc/invigorate/robot.toml"
        );
        let conffiles = include_str!("../../packaging/debian/conffiles");
        assert_eq!(conffiles.trim(), "/etc/invigorate/robot.toml");
        assert_eq!(s.log_dir, PathBuf::from("/var/log/invigorate"));
        assert_eq!(key("LogsDirectory"), "invigorate");
    }

    #[test]
    fn the_robots_config_reads_with_its_service_section() {
        let text = include_str!("../../config/robot.toml");
        let c = ApplianceConfig::from_toml(text).unwrap();
        // The hub of the robot's peers, every one of them logged in.
        assert_eq!(c.zenoh.mode, "peer");
        assert_eq!(
            c.zenoh.auth.users_file.as_deref(),
            Some(std::path::Path::new("/etc/invigorate/zenoh/users"))
        );
        assert!(c.zenoh.access.is_enabled());
        assert_eq!(c.service.log_dir, PathBuf::from("/var/log/invigorate"));
        assert!(c.service.bridge_wait_ms >= 60_000);
        // The built-in graph file needs no [service] section.
        let built_in = ApplianceConfig::load(None).unwrap();
        assert_eq!(built_in.service, ServiceConfig::default());
        let e = format!(
            "{:#}",
            ApplianceConfig::from_toml(&text.replace("max_log_mb", "max_log_megs")).unwrap_err()
        );
        assert!(e.contains("max_log_megs"), "{e}");
        // Both files bound the grasps that close on nothing; none allowed at all is refused.
        assert_eq!((c.max_missed_grasps, built_in.max_missed_grasps), (3, 3));
        let e = ApplianceConfig::from_toml(
            &text.replace("max_missed_grasps = 3", "max_missed_grasps = 0"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("max_missed_grasps must be at least 1"), "{e}");
    }
}
