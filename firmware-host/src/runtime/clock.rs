//! The clock every task reads its time from, injected so that a test can drive it by hand.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Nanoseconds since the Unix epoch: the time of validity on every message and the log time of
/// every record. Stamps from two processes (or two hosts with synchronised clocks) compare, and log
/// viewers show the real date.
///
/// `Clock::wall()` advances with the wall clock (monotonically from the moment it was made).
/// `Clock::driven(epoch_ns)` stands still until somebody calls `advance`: in the simulated demo the
/// robot task advances it by each motion's duration, so two runs read the same times at the same
/// points and write the same log byte for byte.
#[derive(Clone, Debug)]
pub struct Clock(Source);

#[derive(Clone, Debug)]
enum Source {
    Wall { start: Instant, epoch_ns: u64 },
    Driven(Arc<AtomicU64>),
}

impl Clock {
    pub fn wall() -> Self {
        let epoch_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Clock(Source::Wall {
            start: Instant::now(),
            epoch_ns,
        })
    }

    /// A clock that reads `epoch_ns` until advanced by hand. Clones share the time.
    pub fn driven(epoch_ns: u64) -> Self {
        Clock(Source::Driven(Arc::new(AtomicU64::new(epoch_ns))))
    }

    pub fn is_driven(&self) -> bool {
        matches!(self.0, Source::Driven(_))
    }

    pub fn now_ns(&self) -> u64 {
        match &self.0 {
            Source::Wall { start, epoch_ns } => epoch_ns + start.elapsed().as_nanos() as u64,
            Source::Driven(t) => t.load(Ordering::SeqCst),
        }
    }

    /// Moves a driven clock on by `d`; a wall clock moves by itself and ignores this.
    pub fn advance(&self, d: Duration) {
        if let Source::Driven(t) = &self.0 {
            t.fetch_add(d.as_nanos() as u64, Ordering::SeqCst);
        }
    }

    /// Milliseconds from `since_ns` (a reading of this clock) to now.
    pub fn ms_since(&self, since_ns: u64) -> f64 {
        self.now_ns().saturating_sub(since_ns) as f64 / 1e6
    }
}

impl Default for Clock {
    fn default() -> Self {
        Self::wall()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_driven_clock_moves_only_when_advanced_and_clones_share_it() {
        let c = Clock::driven(1_000);
        let other = c.clone();
        assert_eq!(c.now_ns(), 1_000);
        std::thread::sleep(Duration::from_millis(2));
        assert_eq!(c.now_ns(), 1_000);
        other.advance(Duration::from_millis(3));
        assert_eq!(c.now_ns(), 3_001_000);
        assert_eq!(c.ms_since(1_000), 3.0);
    }

    #[test]
    fn the_wall_clock_reads_epoch_time_and_ignores_advance() {
        let c = Clock::wall();
        let t0 = c.now_ns();
        // 2020-01-01 in epoch nanoseconds: a log time before it would show 1970 in a viewer.
        assert!(t0 > 1_577_836_800_000_000_000, "{t0}");
        c.advance(Duration::from_secs(3600));
        assert!(c.now_ns() - t0 < 3_600_000_000_000);
    }
}
