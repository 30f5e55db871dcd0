//! The robot link: controller commands out as actionlib goals, results back, with a deadline on each.
//! A controller that never answers, or answers with an error, is an error, never a hang.

use std::collections::HashMap;
use std::time::Duration;

use invigorate_msg::ControllerCommand;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use crate::keys::{self, ActionTopics};
use crate::ros1::{self, ActionOutcome, GoalId, GripperState};
use crate::TransportError;

/// How long a goal may take: a trajectory's own duration plus the margin (a long, legitimate motion
/// is never cut short; a controller that stays silent is caught one margin after it should be done).
pub fn deadline_for(cmd: &ControllerCommand, margin: Duration) -> Duration {
    let motion = match cmd {
        ControllerCommand::Arm(t) | ControllerCommand::Torso(t) | ControllerCommand::Head(t) => {
            t.points.last().map_or(0.0, |p| p.time_from_start.max(0.0))
        }
        ControllerCommand::Gripper { .. } => 0.0,
    };
    margin + Duration::from_secs_f64(motion)
}

/// A goal that succeeded: its status, and for the gripper what the fingers did.
#[derive(Clone, Debug, PartialEq)]
pub struct Done {
    pub outcome: ActionOutcome,
    pub gripper: Option<GripperState>,
}

pub struct RobotLink {
    session: zenoh::Session,
    namespace: String,
    timeout: Duration,
    results: HashMap<&'static str, Subscriber<FifoChannelHandler<Sample>>>,
    /// Goal ids are `invigorate-{link}-{n}`, and this is `invigorate-{link}-`: `link` 128 random
    /// bits drawn when the link is made, so a later episode's goals never share an id with an earlier
    /// one's (actionlib tracks goals by id, and a stale result would otherwise match) and no other
    /// peer can guess the next one.
    goal_prefix: String,
    next_goal: u64,
    /// Results for goals this link never sent, already reported (each once).
    strangers: std::collections::HashSet<String>,
    /// Controllers whose malformed results were already reported (each once).
    malformed: std::collections::HashSet<&'static str>,
    /// What was ignored since the caller last asked (`take_ignored`), for its log.
    ignored: Vec<String>,
    /// The goal sent and not yet answered: what `abandon` cancels when its wait is cut short.
    in_flight: Option<(ActionTopics, GoalId)>,
}

/// 128 bits from the operating system's randomness (std's hasher keys are drawn from it), as hex.
fn random_token() -> String {
    use std::hash::{BuildHasher, Hasher};
    (0..2)
        .map(|_| {
            let mut h = std::collections::hash_map::RandomState::new().build_hasher();
            h.write_u64(0);
            format!("{:016x}", h.finish())
        })
        .collect()
}

impl RobotLink {
    /// Subscribes to every controller's result topic before any goal goes out.
    /// `timeout`: the margin each goal gets beyond its trajectory's duration.
    pub async fn new(
        session: zenoh::Session,
        namespace: &str,
        timeout: Duration,
    ) -> Result<Self, TransportError> {
        let mut results = HashMap::new();
        for a in [keys::ARM, keys::TORSO, keys::HEAD, keys::GRIPPER] {
            let sub = session
                .declare_subscriber(keys::ros_key(a.result, namespace, &a.result_topic()))
                .await
                .map_err(|e| {
                    TransportError::Zenoh(format!("subscribing to {}: {e}", a.result_topic()))
                })?;
            results.insert(a.name, sub);
        }
        Ok(RobotLink {
            session,
            namespace: namespace.to_string(),
            timeout,
            results,
            goal_prefix: format!("invigorate-{}-", random_token()),
            next_goal: 0,
            strangers: Default::default(),
            malformed: Default::default(),
            ignored: vec![],
            in_flight: None,
        })
    }

    fn goal_id(&mut self, stamp_ns: u64) -> GoalId {
        self.next_goal += 1;
        GoalId {
            stamp_ns,
            id: format!("{}{}", self.goal_prefix, self.next_goal),
        }
    }

    /// How long `execute` may wait for `cmd`'s result: its motion plus the margin.
    pub fn deadline(&self, cmd: &ControllerCommand) -> Duration {
        deadline_for(cmd, self.timeout)
    }

    /// Sends one command and waits for its controller's result.
    pub async fn execute(
        &mut self,
        cmd: &ControllerCommand,
        stamp_ns: u64,
    ) -> Result<Done, TransportError> {
        let goal = self.goal_id(stamp_ns);
        let (topics, payload) = match cmd {
            ControllerCommand::Arm(t) => (keys::ARM, ros1::encode_trajectory_goal(&goal, t)),
            ControllerCommand::Torso(t) => (keys::TORSO, ros1::encode_trajectory_goal(&goal, t)),
            ControllerCommand::Head(t) => (keys::HEAD, ros1::encode_trajectory_goal(&goal, t)),
            ControllerCommand::Gripper {
                position,
                max_effort,
            } => (
                keys::GRIPPER,
                ros1::encode_gripper_goal(&goal, *position, *max_effort),
            ),
        };
        let key = keys::ros_key(topics.goal, &self.namespace, &topics.goal_topic());
        crate::qos::put_control(&self.session, key, payload)
            .await
            .map_err(|e| TransportError::Zenoh(format!("sending the {} goal: {e}", topics.name)))?;
        let deadline = self.deadline(cmd);
        self.in_flight = Some((topics, goal.clone()));
        let result = tokio::time::timeout(deadline, self.await_result(topics, &goal)).await;
        self.in_flight = None;
        match result {
            Ok(r) => r,
            Err(_) => {
                self.cancel(topics, &goal).await;
                Err(TransportError::Timeout {
                    controller: topics.action.to_string(),
                    after_ms: deadline.as_millis() as u64,
                })
            }
        }
    }

    async fn await_result(
        &mut self,
        topics: ActionTopics,
        goal: &GoalId,
    ) -> Result<Done, TransportError> {
        let sub = &self.results[topics.name];
        loop {
            let sample = sub.recv_async().await.map_err(|e| {
                TransportError::Zenoh(format!("{} result stream closed: {e}", topics.name))
            })?;
            let bytes = sample.payload().to_bytes();
            let outcome = if topics.name == keys::GRIPPER.name {
                ros1::decode_gripper_result(&bytes).map(|(o, g)| (o, Some(g)))
            } else {
                ros1::decode_trajectory_result(&bytes).map(|o| (o, None))
            };
            let (outcome, gripper) = match outcome {
                Ok(o) => o,
                // A malformed result is reported (once per controller) and skipped: the deadline
                // still bounds the wait.
                Err(e) => {
                    if self.malformed.insert(topics.name) {
                        let what = format!(
                            "{}: dropping a malformed result ({e}); later ones are dropped unsaid",
                            topics.action
                        );
                        eprintln!("warning: {what}");
                        self.ignored.push(what);
                    }
                    continue;
                }
            };
            if outcome.goal.id != goal.id {
                // Another client's goal (the controller answers every client on one topic), an
                // earlier goal of ours, or a forgery: never taken as this goal's result.
                let ours = outcome.goal.id.starts_with(&self.goal_prefix);
                let first = !ours && self.strangers.insert(outcome.goal.id.clone());
                if first {
                    let what = format!(
                        "{}: ignoring a result (status {}) for goal '{}', which this appliance did not send",
                        topics.action,
                        ros1::status::name(outcome.status),
                        outcome.goal.id
                    );
                    eprintln!("warning: {what}");
                    self.ignored.push(what);
                }
                continue;
            }
            return if outcome.succeeded() {
                Ok(Done { outcome, gripper })
            } else {
                Err(TransportError::ControllerFailed {
                    controller: topics.action.to_string(),
                    status: outcome.status,
                    code: outcome.error_code,
                    text: outcome.text,
                })
            };
        }
    }

    /// The results ignored since the last call (forged, stale or another client's), each said once.
    pub fn take_ignored(&mut self) -> Vec<String> {
        std::mem::take(&mut self.ignored)
    }

    /// The robot fell silent while `execute` waited (its future dropped): cancels the goal that was
    /// in flight, and says what is known of it. None if no goal was in flight.
    pub async fn abandon(&mut self, silent: Duration) -> Option<TransportError> {
        let (topics, goal) = self.in_flight.take()?;
        self.cancel(topics, &goal).await;
        let info = self.session.info();
        let delivered =
            info.peers_zid().await.next().is_some() || info.routers_zid().await.next().is_some();
        Some(TransportError::LinkLost {
            controller: topics.action.to_string(),
            silent_ms: silent.as_millis() as u64,
            delivered,
        })
    }

    /// Asks the controller to drop a goal (actionlib cancel).
    pub async fn cancel(&self, topics: ActionTopics, goal: &GoalId) {
        cancel_on(&self.session, &self.namespace, topics, goal).await;
    }

    /// Safe stop: cancel whatever the arm, torso and head are doing (the gripper keeps its state).
    pub async fn safe_stop(&self) {
        safe_stop(&self.session, &self.namespace).await;
    }
}

/// Safe stop from any session (the service's, when an episode hangs): an empty goal id cancels
/// every goal of the arm, torso and head controllers (actionlib); the gripper keeps its state.
pub async fn safe_stop(session: &zenoh::Session, namespace: &str) {
    let all = GoalId {
        stamp_ns: 0,
        id: String::new(),
    };
    for t in [keys::ARM, keys::TORSO, keys::HEAD] {
        cancel_on(session, namespace, t, &all).await;
    }
}

/// An actionlib cancel of `goal` on `topics`' controller, from `session`.
async fn cancel_on(session: &zenoh::Session, namespace: &str, topics: ActionTopics, goal: &GoalId) {
    let key = keys::ros_key(ros1::GOAL_ID, namespace, &topics.cancel_topic());
    let _ = crate::qos::put_control(session, key, ros1::encode_goal_id(goal)).await;
}

#[cfg(test)]
mod tests {
    use super::*;
    use invigorate_msg::{JointTrajectory, TrajectoryPoint};

    #[test]
    fn a_goal_gets_its_trajectory_s_duration_plus_the_margin() {
        let point = |t: f64| TrajectoryPoint {
            positions: vec![0.0],
            velocities: vec![0.0],
            accelerations: vec![0.0],
            time_from_start: t,
        };
        let long = ControllerCommand::Arm(JointTrajectory {
            joint_names: vec!["j".into()],
            points: vec![point(0.0), point(12.5), point(25.0)],
        });
        let margin = Duration::from_millis(400);
        assert_eq!(deadline_for(&long, margin), Duration::from_millis(25_400));
        let close = ControllerCommand::Gripper {
            position: 0.0,
            max_effort: 60.0,
        };
        assert_eq!(deadline_for(&close, margin), margin);
    }
}
