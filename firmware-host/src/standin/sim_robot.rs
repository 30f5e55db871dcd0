//! The simulated Fetch, table and person as a Zenoh peer answering on the same keys as a real robot
//! behind zenoh-bridge-ros1: it executes arm and gripper goals (the arm's final configuration, through
//! the Fetch kinematics, decides what the gripper closes on or points at), publishes camera frames of
//! the simulated table, and the person answers spoken questions truthfully.

use std::sync::{Arc, Mutex};
use std::time::Duration;

pub use crate::appliance::sim_perception::SimFrame;
use invigorate_motion::kinematics::ArmConfig;
use invigorate_motion::Kinematics;
use invigorate_sim::human::Human;
use invigorate_sim::language::Expr;
use invigorate_sim::scene::Scene;
use invigorate_transport::ros1::{self, status, ActionOutcome};
use invigorate_transport::{keys, qos};
use nalgebra::Vector3;

type Inbox = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// What a robot-side peer (simulated or stand-in) listens to: the controllers' goals and the speech.
pub struct RobotInputs {
    pub arm: Inbox,
    pub gripper: Inbox,
    pub head: Inbox,
    pub torso: Inbox,
    pub say: Inbox,
}

impl RobotInputs {
    /// Exactly the keys and types zenoh-bridge-ros1 relays to the controllers (an appliance with
    /// access control lets a bridge subscribe to nothing else).
    pub async fn subscribe(session: &zenoh::Session, namespace: &str) -> anyhow::Result<Self> {
        let sub = |key: String| {
            let s = session.clone();
            async move {
                s.declare_subscriber(key)
                    .await
                    .map_err(|e| anyhow::anyhow!("{e}"))
            }
        };
        let goal = |a: keys::ActionTopics| keys::ros_key(a.goal, namespace, &a.goal_topic());
        Ok(RobotInputs {
            arm: sub(goal(keys::ARM)).await?,
            gripper: sub(goal(keys::GRIPPER)).await?,
            head: sub(goal(keys::HEAD)).await?,
            torso: sub(goal(keys::TORSO)).await?,
            say: sub(keys::ros_key(ros1::STRING, namespace, keys::SAY)).await?,
        })
    }
}

/// Faults the simulated robot can be told to show (for the fault tests).
#[derive(Clone, Debug, Default)]
pub struct SimFaults {
    /// The arm controller takes goals and never replies.
    pub silent_arm: bool,
    /// The person never answers.
    pub mute_human: bool,
    /// The first this many closes on an object find nothing (it slipped away).
    pub empty_closes: u32,
    /// The head camera sends nothing.
    pub camera_off: bool,
    /// The robot comes up this long after the appliance (it neither listens nor publishes before).
    pub start_after_ms: u64,
    /// The arm controller aborts every goal (PATH_TOLERANCE_VIOLATED).
    pub abort_arm: bool,
    /// The gripper controller takes goals and never replies.
    pub silent_gripper: bool,
    /// The head controller aborts every goal (GOAL_TOLERANCE_VIOLATED).
    pub abort_head: bool,
    /// The robot dies (its Zenoh session closes, nothing more is sent) on receiving its n-th arm
    /// goal, mid-motion.
    pub die_at_arm_goal: Option<u32>,
    /// The robot's clock runs this far behind the appliance's: every stamp it sends (joint states,
    /// camera frames) is that much earlier than the time it was taken.
    pub clock_behind_ms: u64,
}

/// actionlib's SimpleActionServer rule, which every Fetch controller runs: a goal stamped earlier
/// than the last one it accepted, from any client, is not executed but RECALLED; a zero stamp is
/// replaced by the server's own time.
#[derive(Debug, Default)]
struct Admission {
    last_ns: u64,
}

impl Admission {
    fn admit(&mut self, goal: &ros1::GoalId, now_ns: u64) -> bool {
        let stamp = if goal.stamp_ns == 0 {
            now_ns
        } else {
            goal.stamp_ns
        };
        let ok = stamp >= self.last_ns;
        if ok {
            self.last_ns = stamp;
        }
        ok
    }
}

/// What the SimpleActionServer says of a goal it would not take.
const RECALLED_TEXT: &str =
    "This goal was canceled because another goal was received by the simple action server";

/// What happened on the simulated side, for tests and the demo's summary.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct SimOutcome {
    /// The object the gripper let go of at the hand-over pose into the person's hand.
    pub handed_over: Option<u32>,
    /// One it let go of there before the person had taken it (it fell).
    #[serde(default)]
    pub dropped: Option<u32>,
    pub removed: Vec<u32>,
    pub answers: Vec<String>,
}

pub struct SimRobot {
    pub scene: Scene,
    pub human: Human,
    pub kin: Kinematics,
    pub torso: f64,
    pub arm: ArmConfig,
    pub held: Option<u32>,
    /// The object is held out to the person (the robot offered it).
    pub offered: bool,
    /// The person has taken hold of the object held out (they, or someone at a terminal, said so).
    pub taken: bool,
    pub faults: SimFaults,
    pub outcome: Arc<Mutex<SimOutcome>>,
    pub clock: crate::appliance::Clock,
    /// Arm and head results come this many times their trajectory's duration after the goal (0: at
    /// once; 1: in real time, as on the robot).
    pub pace: f64,
}

impl SimRobot {
    /// The robot of `case` at the work height with the arm tucked, its controllers answering at once.
    pub fn new(
        case: &invigorate_sim::episode::Case,
        faults: SimFaults,
        clock: crate::appliance::Clock,
    ) -> Self {
        let kin = invigorate_motion::default_planner().kin;
        SimRobot {
            scene: case.scene.clone(),
            human: case.human.clone(),
            torso: kin.cfg.poses.work_torso,
            arm: kin.cfg.poses.tuck,
            kin,
            held: None,
            offered: false,
            taken: false,
            faults,
            outcome: Default::default(),
            clock,
            pace: 0.0,
        }
    }

    fn gripper_pose(&self) -> nalgebra::Isometry3<f64> {
        self.kin.forward(self.torso, &self.arm)
    }

    /// The object whose top centre is nearest the gripper frame, within 6 cm.
    fn object_at_gripper(&self) -> Option<u32> {
        let p = self.gripper_pose().translation.vector;
        self.scene
            .objects
            .iter()
            .map(|o| (o.id, (Vector3::new(o.x, o.y, o.top()) - p).norm()))
            .filter(|(_, d)| *d < 0.06)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    }

    /// The object the fingers point at: nearest to the finger ray, within 8 cm of it.
    fn pointed_object(&self) -> Option<u32> {
        let g = self.gripper_pose();
        let origin = g.translation.vector;
        let dir = g.rotation * Vector3::x();
        self.scene
            .objects
            .iter()
            .filter_map(|o| {
                let c = Vector3::new(o.x, o.y, o.top());
                let t = (c - origin).dot(&dir);
                (t > 0.0).then(|| (o.id, ((c - origin) - dir * t).norm()))
            })
            .filter(|(_, d)| *d < 0.08)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    }

    /// What the person takes a question to be about: the pointed object, else the objects whose own
    /// descriptions include the spoken caption.
    fn answer(&mut self, question: &str) -> String {
        let caption = question
            .trim()
            .trim_start_matches("Do you mean ")
            .trim_end_matches('?')
            .to_string();
        let referent = self.pointed_object().or_else(|| {
            self.scene
                .objects
                .iter()
                .find(|o| {
                    Expr::candidates(&self.scene, o.id)
                        .iter()
                        .any(|e| e.text() == caption)
                })
                .map(|o| o.id)
        });
        if referent == Some(self.human.target) {
            "yes".into()
        } else {
            "no".into()
        }
    }

    /// Now on the robot's own clock.
    fn stamp_ns(&self) -> u64 {
        self.clock
            .now_ns()
            .saturating_sub(self.faults.clock_behind_ms * 1_000_000)
    }

    fn frame(&self) -> SimFrame {
        SimFrame {
            stamp_ns: self.stamp_ns(),
            scene: self.scene.clone(),
            human: self.human.clone(),
        }
    }

    /// Serves goals, questions and camera frames until `stop` is set.
    pub async fn run(
        mut self,
        session: zenoh::Session,
        namespace: String,
        mut stop: tokio::sync::watch::Receiver<bool>,
    ) -> anyhow::Result<()> {
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_millis(self.faults.start_after_ms)) => {}
            _ = stop.changed() => return Ok(()),
        }
        let RobotInputs {
            arm,
            gripper,
            head,
            say,
            ..
        } = RobotInputs::subscribe(&session, &namespace).await?;
        // What is said back to the robot (this person's words, or a terminal's: `demo
        // --interactive`): at the hand-over, whoever answers has the object.
        let answers = session
            .declare_subscriber(keys::ros_key(ros1::STRING, &namespace, keys::ANSWER))
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let result_key =
            |a: keys::ActionTopics| keys::ros_key(a.result, &namespace, &a.result_topic());
        // The camera at 20 Hz, joint states at 100 Hz (what the Fetch's drivers publish at).
        let mut ticker = tokio::time::interval(Duration::from_millis(50));
        let mut joint_ticker = tokio::time::interval(Duration::from_millis(10));
        let (mut arm_admission, mut head_admission, mut gripper_admission) = (
            Admission::default(),
            Admission::default(),
            Admission::default(),
        );
        let mut arm_goals = 0u32;
        // A result `pace` times the motion's duration after its goal; camera, joint states and the
        // person go on meanwhile.
        let pace = self.pace;
        let paced = |key: String, payload: Vec<u8>, motion_s: f64| {
            let s = session.clone();
            async move {
                if pace <= 0.0 {
                    return qos::put_control(&s, key, payload)
                        .await
                        .map_err(|e| anyhow::anyhow!("{e}"));
                }
                super::reply_after(&s, key, payload, Duration::from_secs_f64(motion_s * pace));
                Ok(())
            }
        };
        let recalled = |goal| ActionOutcome {
            goal,
            status: status::RECALLED,
            text: RECALLED_TEXT.into(),
            error_code: 0,
        };
        loop {
            tokio::select! {
                _ = stop.changed() => break,
                _ = ticker.tick(), if !self.faults.camera_off => {
                    let f = serde_json::to_vec(&self.frame())?;
                    session.put(keys::SIM_FRAME, f).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                }
                _ = joint_ticker.tick() => {
                    let mut name = self.kin.joint_names();
                    name.push(self.kin.cfg.torso.name.clone());
                    let mut position = self.arm.to_vec();
                    position.push(self.torso);
                    let js = ros1::JointState { stamp_ns: self.stamp_ns(), velocity: vec![0.0; name.len()], name, position };
                    let key = keys::ros_key(ros1::JOINT_STATE, &namespace, keys::JOINT_STATES);
                    session.put(key, ros1::encode_joint_state(&js)).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                }
                Ok(s) = arm.recv_async() => {
                    let Ok((goal, traj)) = ros1::decode_trajectory_goal(&s.payload().to_bytes()) else { continue };
                    arm_goals += 1;
                    if self.faults.die_at_arm_goal == Some(arm_goals) {
                        let _ = session.close().await;
                        return Ok(());
                    }
                    if self.faults.silent_arm {
                        continue;
                    }
                    if !arm_admission.admit(&goal, self.clock.now_ns()) {
                        qos::put_control(&session, result_key(keys::ARM), ros1::encode_trajectory_result(&recalled(goal))).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                        continue;
                    }
                    if self.faults.abort_arm {
                        let o = ActionOutcome { goal, status: status::ABORTED, text: "path tolerance violated".into(), error_code: -4 };
                        qos::put_control(&session, result_key(keys::ARM), ros1::encode_trajectory_result(&o)).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                        continue;
                    }
                    if let Some(last) = traj.points.last() {
                        self.arm = std::array::from_fn(|i| last.positions[i]);
                    }
                    // Whatever the closed gripper holds leaves the table with the arm.
                    if let Some(id) = self.held {
                        if self.scene.get(id).is_some() {
                            self.scene.remove(id);
                            self.outcome.lock().expect("lock").removed.push(id);
                        }
                    }
                    let o = ActionOutcome { goal, status: status::SUCCEEDED, text: String::new(), error_code: 0 };
                    let motion_s = traj.points.last().map_or(0.0, |p| p.time_from_start);
                    paced(result_key(keys::ARM), ros1::encode_trajectory_result(&o), motion_s).await?;
                }
                Ok(s) = head.recv_async() => {
                    let Ok((goal, traj)) = ros1::decode_trajectory_goal(&s.payload().to_bytes()) else { continue };
                    let motion_s = traj.points.last().map_or(0.0, |p| p.time_from_start);
                    let o = if self.faults.abort_head {
                        ActionOutcome { goal, status: status::ABORTED, text: "goal tolerance violated".into(), error_code: -5 }
                    } else if head_admission.admit(&goal, self.clock.now_ns()) {
                        ActionOutcome { goal, status: status::SUCCEEDED, text: String::new(), error_code: 0 }
                    } else {
                        recalled(goal)
                    };
                    paced(result_key(keys::HEAD), ros1::encode_trajectory_result(&o), motion_s).await?;
                }
                Ok(s) = gripper.recv_async() => {
                    let Ok((goal, position, _)) = ros1::decode_gripper_goal(&s.payload().to_bytes()) else { continue };
                    if self.faults.silent_gripper {
                        continue;
                    }
                    if !gripper_admission.admit(&goal, self.clock.now_ns()) {
                        let g = ros1::GripperState { position: 0.0, effort: 0.0, stalled: false, reached_goal: false };
                        qos::put_control(&session, result_key(keys::GRIPPER), ros1::encode_gripper_result(&recalled(goal), &g)).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                        continue;
                    }
                    let closing = position < 0.05;
                    if closing {
                        self.held = self.object_at_gripper();
                        if self.held.is_some() && self.faults.empty_closes > 0 {
                            self.faults.empty_closes -= 1;
                            self.held = None; // it slipped away
                        }
                    } else if let Some(id) = self.held.take() {
                        // Released at the hand-over pose: the person takes it; elsewhere: put aside.
                        let at = self.gripper_pose().translation.vector;
                        let h = self.kin.cfg.poses.handover_position;
                        if (at - Vector3::from(h)).norm() < 0.05 {
                            let mut outcome = self.outcome.lock().expect("lock");
                            self.offered = false;
                            if std::mem::take(&mut self.taken) {
                                outcome.handed_over = Some(id);
                            } else {
                                outcome.dropped = Some(id);
                            }
                        }
                    }
                    let o = ActionOutcome { goal, status: status::SUCCEEDED, text: String::new(), error_code: 0 };
                    // The Fetch's gripper controller: a close on an object stalls short of its goal
                    // (SUCCEEDED, stalled, not reached); an empty one reaches it.
                    let holding = closing && self.held.is_some();
                    let g = ros1::GripperState { position: if holding { 0.04 } else { position }, effort: if holding { 60.0 } else { 0.0 }, stalled: holding, reached_goal: !holding };
                    qos::put_control(&session, result_key(keys::GRIPPER), ros1::encode_gripper_result(&o, &g)).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                }
                Ok(_) = answers.recv_async() => {
                    if self.offered && self.held.is_some() {
                        self.taken = true;
                    }
                }
                Ok(s) = say.recv_async() => {
                    let Ok(text) = ros1::decode_string(&s.payload().to_bytes()) else { continue };
                    if text == crate::appliance::hand_over::OFFER {
                        self.offered = true;
                    }
                    if self.faults.mute_human {
                        continue;
                    }
                    // Held out to them, the person takes it and says so.
                    let reply = if text == crate::appliance::hand_over::OFFER && self.held.is_some() {
                        self.taken = true;
                        "thank you".to_string()
                    } else if text.starts_with("Do you mean") {
                        let reply = self.answer(&text);
                        self.outcome.lock().expect("lock").answers.push(reply.clone());
                        reply
                    } else {
                        continue;
                    };
                    let key = keys::ros_key(ros1::STRING, &namespace, keys::ANSWER);
                    qos::put_control(&session, key, ros1::encode_string(&reply)).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                }
            }
        }
        Ok(())
    }
}
