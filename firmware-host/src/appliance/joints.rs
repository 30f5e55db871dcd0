//! joints-in: the robot's joint states, split into the groups the other tasks plan from (the arm;
//! head pan, tilt and torso), each published only when every joint of the group is in the message
//! and finite. Malformed messages are skipped: the next one replaces them.

use std::collections::VecDeque;
use std::sync::Arc;

use invigorate_motion::kinematics::ArmConfig;
use invigorate_transport::{keys, ros1};
use tokio::sync::watch;

/// Where joints-in publishes: the arm's configuration with its joint state's stamp (ns since the
/// epoch: act plans only from a state stamped after the last motion), and the recent `[head pan,
/// head tilt, torso]` states.
#[derive(Clone)]
pub struct JointOutputs {
    pub arm: Arc<watch::Sender<Option<(u64, ArmConfig)>>>,
    pub head: Arc<watch::Sender<HeadStates>>,
    /// The robot's clock against the host's, read from the states' stamps (where the stamps are
    /// compared: in the appliance, not in a host serving perceive).
    pub skew: Option<Arc<super::skew::ClockSkew>>,
}

/// How far back the head's states are kept: a cloud is placed with the head as it was when the
/// cloud was taken, and a camera's frames arrive well within this.
pub const HEAD_HISTORY_NS: u64 = 1_000_000_000;

/// The head and torso joints `[pan, tilt, torso]` of the last `HEAD_HISTORY_NS`, each with its
/// joint state's stamp (the robot's clock; 0 where the message had none), oldest first.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeadStates(VecDeque<(u64, [f64; 3])>);

impl HeadStates {
    /// Adds the newest state. One stamped a little before the newest kept (delivered late) is
    /// dropped; one from more than `HEAD_HISTORY_NS` before it (the robot's clock went back), or
    /// states without stamps, start the history afresh.
    pub fn push(&mut self, stamp_ns: u64, joints: [f64; 3]) {
        if let Some(&(newest, _)) = self.0.back() {
            if stamp_ns == 0 || newest == 0 || stamp_ns + HEAD_HISTORY_NS < newest {
                self.0.clear();
            } else if stamp_ns < newest {
                return;
            } else if stamp_ns == newest {
                // The same moment again (a paused clock): the later report stands for it.
                self.0.pop_back();
            }
        }
        self.0.push_back((stamp_ns, joints));
        while self
            .0
            .front()
            .is_some_and(|f| f.0 + HEAD_HISTORY_NS < stamp_ns)
        {
            self.0.pop_front();
        }
    }

    pub fn newest(&self) -> Option<[f64; 3]> {
        self.0.back().map(|b| b.1)
    }

    /// The head when `t_ns` (a camera message's stamp) was taken: interpolated between the states
    /// on either side; the newest where `t_ns` is after them all, or 0 (not stamped), or the states
    /// are not stamped; the oldest kept where it is before them all.
    pub fn at(&self, t_ns: u64) -> Option<[f64; 3]> {
        let newest = self.0.back()?;
        if t_ns == 0 || newest.0 == 0 || t_ns >= newest.0 {
            return Some(newest.1);
        }
        let after = self.0.iter().position(|s| s.0 >= t_ns)?;
        if after == 0 {
            return Some(self.0[0].1);
        }
        let (a, b) = (self.0[after - 1], self.0[after]);
        let f = (t_ns - a.0) as f64 / (b.0 - a.0) as f64;
        Some(std::array::from_fn(|k| a.1[k] + f * (b.1[k] - a.1[k])))
    }
}

/// Runs until the subscription ends (the supervisor decides what then). `panic_at`: a fault
/// injected at that message (tests).
pub async fn joints_in(
    session: zenoh::Session,
    namespace: String,
    motion: Arc<invigorate_motion::MotionPlanner>,
    out: JointOutputs,
    panic_at: Option<u64>,
    meter: Arc<crate::runtime::InputMeter>,
) {
    let sub = match session
        .declare_subscriber(keys::ros_key(
            ros1::JOINT_STATE,
            &namespace,
            keys::JOINT_STATES,
        ))
        .await
    {
        Ok(s) => s,
        Err(e) => return eprintln!("joints-in: cannot subscribe: {e}"),
    };
    let arm_names = motion.kin.joint_names();
    let head_names = [
        "head_pan_joint".to_string(),
        "head_tilt_joint".to_string(),
        motion.kin.cfg.torso.name.clone(),
    ];
    let mut n = 0;
    while let Ok(s) = sub.recv_async().await {
        n += 1;
        if panic_at == Some(n) {
            panic!("injected joints-in fault at message {n}");
        }
        // Only a state that decodes is the robot being heard (a stream of garbage is not).
        let Ok(js) = ros1::decode_joint_state(&s.payload().to_bytes()) else {
            meter.refused();
            continue;
        };
        meter.saw();
        if let Some(skew) = &out.skew {
            skew.observe(js.stamp_ns);
        }
        let group = |names: &[String]| -> Option<Vec<f64>> {
            names
                .iter()
                .map(|n| {
                    let i = js.name.iter().position(|m| m == n)?;
                    js.position.get(i).copied().filter(|v| v.is_finite())
                })
                .collect()
        };
        if let Some(h) = group(&head_names) {
            out.head
                .send_modify(|states| states.push(js.stamp_ns, [h[0], h[1], h[2]]));
        }
        if let Some(q) = group(&arm_names) {
            let _ = out
                .arm
                .send(Some((js.stamp_ns, std::array::from_fn(|i| q[i]))));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_cloud_is_placed_with_the_head_as_it_was_when_the_cloud_was_taken() {
        let mut h = HeadStates::default();
        assert_eq!(h.at(5 * MS), None);
        // The head pans from 0 to 0.4 rad over 40 ms, tilt and torso still.
        for k in 0..=4u64 {
            h.push(1000 * MS + k * 10 * MS, [0.1 * k as f64, 0.5, 0.3]);
        }
        // A cloud taken at 1015 ms: halfway between the states at 1010 and 1020 ms.
        let at = h.at(1015 * MS).unwrap();
        assert!(
            (at[0] - 0.15).abs() < 1e-12 && at[1] == 0.5 && at[2] == 0.3,
            "{at:?}"
        );
        assert_eq!(h.at(1020 * MS), Some([0.2, 0.5, 0.3]));
        // After the newest, or not stamped: the newest; before the oldest kept: the oldest.
        assert_eq!(h.at(2000 * MS), Some([0.4, 0.5, 0.3]));
        assert_eq!(h.at(0), Some([0.4, 0.5, 0.3]));
        assert_eq!(h.at(900 * MS), Some([0.0, 0.5, 0.3]));
        assert_eq!(h.newest(), Some([0.4, 0.5, 0.3]));
    }

    #[test]
    fn the_history_keeps_a_second_and_starts_afresh_when_the_clock_goes_back() {
        let mut h = HeadStates::default();
        for k in 0..300u64 {
            h.push(k * 10 * MS, [k as f64, 0.0, 0.0]);
        }
        // 2.99 s of states at 100 Hz: the oldest kept is 1 s before the newest.
        assert_eq!(h.0.front().unwrap().0, 1990 * MS);
        assert_eq!(h.0.len(), 101);
        // A state delivered late is dropped; a clock gone back by more than the second restarts.
        h.push(2985 * MS, [-1.0, 0.0, 0.0]);
        assert_eq!((h.0.len(), h.newest()), (101, Some([299.0, 0.0, 0.0])));
        // The same stamp again replaces the state (a paused clock does not grow the history).
        h.push(2990 * MS, [300.0, 0.0, 0.0]);
        assert_eq!((h.0.len(), h.newest()), (101, Some([300.0, 0.0, 0.0])));
        h.push(5 * MS, [7.0, 0.0, 0.0]);
        assert_eq!(h.0.len(), 1);
        // Unstamped states: only the newest is ever kept.
        h.push(0, [8.0, 0.0, 0.0]);
        h.push(0, [9.0, 0.0, 0.0]);
        assert_eq!(h.0.len(), 1);
        assert_eq!(h.at(123 * MS), Some([9.0, 0.0, 0.0]));
    }
}
