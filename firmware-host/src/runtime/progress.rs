//! An episode's promise of progress: at each stage (a percept, a motion, a question, the hand-over)
//! the episode says by when it will move on, the stage's own bound (its deadline in the graph file,
//! the motion's duration plus the margin, the answer timeout). Past that bound and a grace the
//! episode is hung: the service stops the robot and stops petting systemd's watchdog, which
//! restarts it. Every stage that waits is bounded, so a working episode is never overdue.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub struct Progress {
    grace: Duration,
    due: Arc<Mutex<Option<(Instant, String)>>>,
}

impl Progress {
    pub fn new(grace: Duration) -> Self {
        Progress {
            grace,
            due: Arc::default(),
        }
    }

    /// The episode enters a stage (`what`, for the report) that ends within `within`.
    pub fn expect(&self, within: Duration, what: impl Into<String>) {
        let at = Instant::now() + within + self.grace;
        *self.due.lock().expect("progress lock") = Some((at, what.into()));
    }

    /// The episode is over: nothing more is owed.
    pub fn finish(&self) {
        *self.due.lock().expect("progress lock") = None;
    }

    /// How long past its promise the episode is at `now`, and in which stage; None while on time.
    pub fn overdue(&self, now: Instant) -> Option<(Duration, String)> {
        let due = self.due.lock().expect("progress lock");
        let (at, what) = due.as_ref()?;
        (now > *at).then(|| (now - *at, what.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stage_is_overdue_only_past_its_bound_and_the_grace() {
        let p = Progress::new(Duration::from_millis(100));
        let t0 = Instant::now();
        assert_eq!(p.overdue(t0 + Duration::from_secs(3600)), None);
        p.expect(Duration::from_millis(200), "a percept");
        assert_eq!(p.overdue(t0 + Duration::from_millis(250)), None);
        let (late, what) = p
            .overdue(Instant::now() + Duration::from_millis(400))
            .unwrap();
        assert!(
            late >= Duration::from_millis(90) && late <= Duration::from_millis(110),
            "{late:?}"
        );
        assert_eq!(what, "a percept");
        // The next stage's promise replaces it; a finished episode owes nothing.
        p.expect(Duration::from_secs(30), "an answer");
        assert_eq!(p.overdue(Instant::now() + Duration::from_secs(1)), None);
        p.finish();
        assert_eq!(p.overdue(Instant::now() + Duration::from_secs(3600)), None);
    }
}
