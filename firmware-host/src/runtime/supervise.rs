//! Supervision, the same for every task: a task that panics or ends while the episode still needs
//! it is reported, restarted after a doubling back-off, and after `max_restarts` given up on, so
//! the episode can stop safely with the reason.

use std::future::Future;
use std::time::Duration;

use tokio::sync::mpsc;
use tokio::task::JoinHandle;

/// How often and how fast a task is restarted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestartPolicy {
    pub max_restarts: u32,
    /// The first back-off; each further restart doubles it (at most 32 times the first).
    pub backoff: Duration,
}

impl RestartPolicy {
    pub fn backoff_before(&self, restart: u32) -> Duration {
        self.backoff * (1u32 << restart.saturating_sub(1).min(5))
    }
}

pub use invigorate_msg::Health;

/// Runs the task that `start(incarnation)` makes (incarnation 0, then 1, 2, ... after each
/// restart) until it returns on its own accord after `done` says so, or the policy gives up.
/// A return while `done()` is false counts as a failure ("exited"); a panic as "panicked".
pub fn supervise<S, F>(
    task: impl Into<String>,
    policy: RestartPolicy,
    health: mpsc::UnboundedSender<Health>,
    done: impl Fn() -> bool + Send + 'static,
    mut start: S,
) -> JoinHandle<()>
where
    S: FnMut(u32) -> F + Send + 'static,
    F: Future<Output = ()> + Send + 'static,
{
    let task = task.into();
    tokio::spawn(async move {
        let mut restarts = 0;
        loop {
            // Aborting the supervisor aborts the running incarnation with it.
            let mut running = AbortOnDrop(tokio::spawn(start(restarts)));
            let result = (&mut running.0).await;
            if done() {
                return;
            }
            let why = match result {
                Err(e) if e.is_panic() => "panicked".to_string(),
                Err(e) => e.to_string(),
                Ok(()) => "exited".to_string(),
            };
            if restarts >= policy.max_restarts {
                let _ = health.send(Health::GaveUp {
                    task,
                    why,
                    restarts,
                });
                return;
            }
            restarts += 1;
            let _ = health.send(Health::Restarted {
                task: task.clone(),
                why,
                restart: restarts,
            });
            tokio::time::sleep(policy.backoff_before(restarts)).await;
        }
    })
}

struct AbortOnDrop(JoinHandle<()>);

impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
    use std::sync::Arc;

    fn policy(max_restarts: u32) -> RestartPolicy {
        RestartPolicy {
            max_restarts,
            backoff: Duration::from_millis(50),
        }
    }

    #[test]
    fn back_off_doubles_from_the_first_and_is_capped() {
        let p = policy(9);
        let ms: Vec<u128> = (1..=8).map(|r| p.backoff_before(r).as_millis()).collect();
        assert_eq!(ms, [50, 100, 200, 400, 800, 1600, 1600, 1600]);
    }

    #[tokio::test(start_paused = true)]
    async fn a_task_that_panics_twice_is_restarted_twice_then_runs_to_its_end() {
        let (tx, mut rx) = mpsc::unbounded_channel();
        let starts = Arc::new(AtomicU32::new(0));
        let finished = Arc::new(AtomicBool::new(false));
        let (s, f) = (starts.clone(), finished.clone());
        let t0 = tokio::time::Instant::now();
        let h = supervise(
            "perceive",
            policy(3),
            tx,
            move || f.load(Ordering::SeqCst),
            {
                let finished = finished.clone();
                move |incarnation| {
                    s.fetch_add(1, Ordering::SeqCst);
                    let finished = finished.clone();
                    async move {
                        if incarnation < 2 {
                            panic!("injected fault {incarnation}");
                        }
                        finished.store(true, Ordering::SeqCst);
                    }
                }
            },
        );
        h.await.unwrap();
        assert_eq!(starts.load(Ordering::SeqCst), 3);
        // Back-offs of 50 and 100 ms on the paused clock.
        assert_eq!(t0.elapsed(), Duration::from_millis(150));
        let mut seen = vec![];
        while let Ok(e) = rx.try_recv() {
            seen.push(e);
        }
        assert_eq!(
            seen,
            [1, 2]
                .map(|r| Health::Restarted {
                    task: "perceive".into(),
                    why: "panicked".into(),
                    restart: r
                })
                .to_vec()
        );
    }

    #[tokio::test(start_paused = true)]
    async fn aborting_the_supervisor_stops_the_running_task() {
        let (tx, _rx) = mpsc::unbounded_channel();
        let alive = Arc::new(AtomicBool::new(false));
        let a = alive.clone();
        let h = supervise(
            "joints",
            policy(1),
            tx,
            || false,
            move |_| {
                let a = a.clone();
                async move {
                    struct Flag(Arc<AtomicBool>);
                    impl Drop for Flag {
                        fn drop(&mut self) {
                            self.0.store(false, Ordering::SeqCst);
                        }
                    }
                    a.store(true, Ordering::SeqCst);
                    let _f = Flag(a);
                    std::future::pending::<()>().await;
                }
            },
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
        assert!(alive.load(Ordering::SeqCst));
        h.abort();
        let _ = h.await;
        for _ in 0..10 {
            tokio::task::yield_now().await;
        }
        assert!(
            !alive.load(Ordering::SeqCst),
            "the incarnation outlived its supervisor"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn after_the_allowed_restarts_the_supervisor_gives_up_and_says_so() {
        let (tx, mut rx) = mpsc::unbounded_channel();
        let h = supervise("camera", policy(2), tx, || false, |_| async {});
        h.await.unwrap();
        let mut seen = vec![];
        while let Ok(e) = rx.try_recv() {
            seen.push(e);
        }
        assert_eq!(seen.len(), 3, "{seen:?}");
        assert_eq!(
            seen[2],
            Health::GaveUp {
                task: "camera".into(),
                why: "exited".into(),
                restarts: 2
            }
        );
    }
}
