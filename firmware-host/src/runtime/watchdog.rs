//! systemd's watchdog, petted from a supervision thread only while the control loop beats: a
//! control loop that stalls (a deadlock, a blocked runtime) stops the pets, and systemd restarts
//! the service after `WatchdogSec=`. The thread is an OS thread, so a runtime whose every worker is
//! stuck cannot keep it petting.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::notify::Notifier;

/// The control loop's heartbeat: the time of its latest turn.
#[derive(Clone)]
pub struct Heartbeat {
    origin: Instant,
    last_ms: Arc<AtomicU64>,
}

impl Default for Heartbeat {
    fn default() -> Self {
        Heartbeat {
            origin: Instant::now(),
            last_ms: Arc::new(AtomicU64::new(0)),
        }
    }
}

impl Heartbeat {
    pub fn beat(&self) {
        let ms = self.origin.elapsed().as_millis() as u64;
        self.last_ms.store(ms, Ordering::SeqCst);
    }

    /// Since the latest beat (or since the heartbeat was made, before the first).
    pub fn age(&self) -> Duration {
        let now = self.origin.elapsed().as_millis() as u64;
        Duration::from_millis(now.saturating_sub(self.last_ms.load(Ordering::SeqCst)))
    }
}

/// How the supervision thread paces itself for a watchdog timeout: pet at half the timeout (as
/// sd_watchdog_enabled(3) advises), and count the loop stalled once its beat is older than that.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WatchdogTiming {
    pub pet_every: Duration,
    pub stalled_after: Duration,
    /// How often the control loop must beat to stay well inside `stalled_after`.
    pub beat_every: Duration,
}

impl WatchdogTiming {
    pub fn for_timeout(timeout: Duration) -> Self {
        let half = timeout / 2;
        WatchdogTiming {
            pet_every: half,
            stalled_after: half,
            beat_every: (half / 4).clamp(Duration::from_millis(10), Duration::from_millis(500)),
        }
    }
}

/// The supervision thread; ends when `stop` turns true. Says once on stderr when it stops petting
/// and why, and again if the loop recovers before systemd acts.
pub fn spawn_watchdog(
    notifier: Arc<Notifier>,
    heartbeat: Heartbeat,
    timing: WatchdogTiming,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::Builder::new()
        .name("watchdog".into())
        .spawn(move || {
            let mut stalled = false;
            while !stop.load(Ordering::SeqCst) {
                let age = heartbeat.age();
                if age <= timing.stalled_after {
                    if stalled {
                        eprintln!("watchdog: the control loop beats again; petting resumes");
                        stalled = false;
                    }
                    notifier.watchdog();
                } else if !stalled {
                    eprintln!(
                        "watchdog: the control loop has not turned for {} ms (limit {} ms): \
                         no more WATCHDOG=1, the service manager restarts the appliance",
                        age.as_millis(),
                        timing.stalled_after.as_millis()
                    );
                    stalled = true;
                }
                // Short sleeps, so that a stop is heard within one beat.
                let until = Instant::now() + timing.pet_every;
                while Instant::now() < until && !stop.load(Ordering::SeqCst) {
                    std::thread::sleep(timing.beat_every.min(until - Instant::now()));
                }
            }
        })
        .expect("the watchdog thread")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::net::UnixDatagram;

    #[test]
    fn timing_follows_sd_watchdog_enabled_advice() {
        let t = WatchdogTiming::for_timeout(Duration::from_secs(10));
        assert_eq!(t.pet_every, Duration::from_secs(5));
        assert_eq!(t.stalled_after, Duration::from_secs(5));
        assert_eq!(t.beat_every, Duration::from_millis(500));
        let t = WatchdogTiming::for_timeout(Duration::from_millis(400));
        assert_eq!(
            (t.pet_every, t.beat_every),
            (Duration::from_millis(200), Duration::from_millis(50))
        );
    }

    #[test]
    fn pets_stop_when_the_beat_goes_stale_and_resume_when_it_returns() {
        let path = std::env::temp_dir().join(format!("watchdog-{}.sock", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let listener = UnixDatagram::bind(&path).unwrap();
        listener.set_nonblocking(true).unwrap();
        let n = Arc::new(Notifier::to_socket(path.to_str().unwrap(), None).unwrap());
        let hb = Heartbeat::default();
        let timing = WatchdogTiming::for_timeout(Duration::from_millis(200));
        let stop = Arc::new(AtomicBool::new(false));
        let count = |l: &UnixDatagram| {
            let mut buf = [0u8; 64];
            let mut n = 0;
            while let Ok(k) = l.recv(&mut buf) {
                assert_eq!(&buf[..k], b"WATCHDOG=1");
                n += 1;
            }
            n
        };
        let beating = |for_ms: u64| {
            let t = Instant::now();
            while t.elapsed() < Duration::from_millis(for_ms) {
                hb.beat();
                std::thread::sleep(Duration::from_millis(10));
            }
        };
        let thread = spawn_watchdog(n, hb.clone(), timing, stop.clone());
        beating(1000);
        // Every 100 ms for a second: about 10 (a loaded machine's sleeps run long).
        let live = count(&listener);
        assert!((5..=11).contains(&live), "{live} pets in a beating second");
        // The loop stalls: one pet at most while the beat is still fresh, then none.
        std::thread::sleep(Duration::from_millis(1000));
        let stalled = count(&listener);
        assert!(stalled <= 1, "{stalled} pets while the loop stalled");
        beating(500);
        assert!(count(&listener) >= 2, "petting did not resume");
        stop.store(true, Ordering::SeqCst);
        thread.join().unwrap();
        std::fs::remove_file(&path).unwrap();
    }
}
