//! The robot's clock against this host's. Frames and joint states count only if stamped after the
//! last motion ended (a host time), so a robot clock behind the host's by a second would make every
//! look wait a second longer, and one ahead would let stale frames through. The offset is read from
//! the joint states (100 Hz, small, quickly delivered): the least of arrival minus stamp over the
//! last `WINDOW` is the skew plus the quickest delivery. Past `TOLERANCE_NS` it is said once and
//! taken out of every comparison, so what skew costs is bounded by the delivery time, not the skew.

use std::collections::VecDeque;
use std::sync::Mutex;

use crate::runtime::Clock;

/// An offset below this is delivery time and scheduling, not skew: nothing is corrected.
pub const TOLERANCE_NS: i64 = 200_000_000;
/// Joint states the estimate looks back over (one second at the Fetch's 100 Hz).
pub const WINDOW: usize = 100;

pub struct ClockSkew {
    clock: Clock,
    state: Mutex<State>,
}

#[derive(Default)]
struct State {
    recent: VecDeque<i64>,
    /// The correction in force: host time minus robot time, 0 within the tolerance.
    offset_ns: i64,
    warned: bool,
    /// The warning not yet taken by the episode's log.
    pending: Option<String>,
}

impl ClockSkew {
    /// A driven clock (the demo's, compared byte for byte) is shared by both sides: nothing to
    /// estimate, nothing corrected.
    pub fn new(clock: Clock) -> Self {
        ClockSkew {
            clock,
            state: Mutex::default(),
        }
    }

    /// A stamped message arrived now.
    pub fn observe(&self, stamp_ns: u64) {
        if stamp_ns == 0 || self.clock.is_driven() {
            return;
        }
        self.observe_at(stamp_ns, self.clock.now_ns());
    }

    pub fn observe_at(&self, stamp_ns: u64, arrived_ns: u64) {
        let mut s = self.state.lock().expect("skew lock");
        s.recent.push_back(arrived_ns as i64 - stamp_ns as i64);
        if s.recent.len() > WINDOW {
            s.recent.pop_front();
        }
        let least = *s.recent.iter().min().expect("one sample");
        s.offset_ns = if least.abs() > TOLERANCE_NS { least } else { 0 };
        if s.offset_ns != 0 && !s.warned {
            s.warned = true;
            let (secs, way) = (
                s.offset_ns.abs() as f64 / 1e9,
                if s.offset_ns > 0 {
                    "behind"
                } else {
                    "ahead of"
                },
            );
            let text = format!(
                "warning: the robot's clock is {secs:.2} s {way} this host's (joint state stamps \
                 against their arrival): frames and joint states are compared in the robot's time \
                 from now on; synchronise the two clocks (chrony/NTP), as ROS's tf needs"
            );
            eprintln!("{text}");
            s.pending = Some(text);
        }
    }

    /// The correction in force (host minus robot time, ns; 0 within the tolerance).
    pub fn offset_ns(&self) -> i64 {
        self.state.lock().expect("skew lock").offset_ns
    }

    /// A host time (the end of a motion) on the robot's clock, to compare its stamps with.
    pub fn robot_time(&self, host_ns: u64) -> u64 {
        let t = host_ns as i64 - self.offset_ns();
        t.max(0) as u64
    }

    /// The warning, once, for the episode's log.
    pub fn take_warning(&self) -> Option<String> {
        self.state.lock().expect("skew lock").pending.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// Joint states every 10 ms, each delivered 2-7 ms after it was taken, stamped by a robot
    /// clock `behind` the host's: the stamps the skew sees and when they arrive.
    fn states(skew: &ClockSkew, from_ms: u64, n: u64, behind_ms: i64) {
        for k in 0..n {
            let taken = (from_ms + 10 * k) * MS;
            let arrived = taken + (2 + k % 6) * MS;
            let stamp = (taken as i64 - behind_ms * MS as i64) as u64;
            skew.observe_at(stamp, arrived);
        }
    }

    #[test]
    fn a_skewed_robot_clock_is_said_once_and_taken_out_of_the_comparisons() {
        let skew = ClockSkew::new(Clock::wall());
        // In step: delivery alone, nothing corrected, nothing said.
        states(&skew, 1_000_000, 200, 0);
        assert_eq!((skew.offset_ns(), skew.take_warning()), (0, None));
        assert_eq!(skew.robot_time(5_000 * MS), 5_000 * MS);
        // The robot's clock steps 1 s behind: within a window the correction is the skew plus the
        // quickest delivery (2 ms), and the warning comes once, however many states follow.
        let skew = ClockSkew::new(Clock::wall());
        states(&skew, 1_000_000, 300, 1000);
        assert_eq!(skew.offset_ns(), 1_002 * MS as i64);
        let warning = skew.take_warning().expect("a warning");
        assert!(
            warning.contains("the robot's clock is 1.00 s behind this host's"),
            "{warning}"
        );
        states(&skew, 1_003_000, 300, 1000);
        assert_eq!(skew.take_warning(), None);
        // A motion that ended at host time T: a state the robot stamped 1 ms after T (robot clock
        // T + 1 ms - 1 s) counts, one stamped 10 ms before it does not.
        let t = 1_010_000 * MS;
        let after = t + MS - 1000 * MS;
        let before = t - 10 * MS - 1000 * MS;
        assert!(after >= skew.robot_time(t) && before < skew.robot_time(t));
        // Ahead by 1.5 s: corrected the other way.
        let ahead = ClockSkew::new(Clock::wall());
        states(&ahead, 2_000_000, 150, -1500);
        assert_eq!(ahead.offset_ns(), -1_498 * MS as i64);
        assert!(ahead
            .take_warning()
            .unwrap()
            .contains("1.50 s ahead of this host's"));
        assert_eq!(ahead.robot_time(t), t + 1_498 * MS);
    }

    #[test]
    fn a_driven_clock_is_never_corrected() {
        let clock = Clock::driven(5_000 * MS);
        let skew = ClockSkew::new(clock);
        skew.observe(1);
        assert_eq!((skew.offset_ns(), skew.take_warning()), (0, None));
    }
}
