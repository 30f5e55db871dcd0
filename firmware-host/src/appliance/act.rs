//! The act task: one decision becomes what the robot does. A question (after a pointing gesture at
//! the object, when the policy points) or a grasp followed by a hand-over or a put-aside, planned
//! from the arm's measured configuration. A pure function of its input, so `replay` re-plans a
//! recorded episode's motions and compares them command by command.

use std::sync::Arc;
use std::time::Duration;

use invigorate_motion::kinematics::ArmConfig;
use invigorate_motion::{GraspTarget, MotionPlanner};
use invigorate_msg::{Action, ControllerCommand, ObjectId, Observation, SeenObject};
use serde::{Deserialize, Serialize};

use crate::runtime::{Context, Recorded, Task, TaskKind};

/// What act is given: the decided action, the object it is about as the percept saw it, and where
/// the arm and torso are.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ActInput {
    pub action: Action,
    pub object: Option<SeenObject>,
    pub arm: ArmConfig,
    pub torso: f64,
}

impl ActInput {
    /// Whether the plan starts from the arm: then the caller takes a fresh joint state first.
    pub fn moves_the_arm(action: &Action, object: Option<&SeenObject>) -> bool {
        let aimed = object.is_some_and(|o| o.grasp_point.is_some());
        match action {
            Action::Ask { pointing, .. } => *pointing && aimed,
            Action::Grasp { .. } => aimed,
            Action::AskOpen | Action::GiveUp => false,
        }
    }
}

/// What act makes of one decision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "act")]
pub enum ActPlan {
    /// Move through `gesture` (empty: no pointing), then say `question`.
    Ask {
        object: ObjectId,
        pointing: bool,
        caption: String,
        question: String,
        gesture: Vec<ControllerCommand>,
        arm_after: ArmConfig,
        /// Why the gesture was left out, if it was.
        note: Option<String>,
    },
    /// Say `question` (no gesture): the open question, answered with a description.
    AskOpen {
        question: String,
    },
    /// Grasp, then hold the object out at the hand-over pose or put it aside.
    Grasp {
        object: ObjectId,
        hand_over: bool,
        commands: Vec<ControllerCommand>,
        /// At the hand-over pose, the gripper's opening: sent only once the person has it (an answer,
        /// or the hold time over). The Fetch has no wrist force sensor to feel them take it.
        #[serde(default)]
        release: Option<ControllerCommand>,
        arm_after: ArmConfig,
        /// Seconds of arm motion in `commands`.
        motion_s: f64,
    },
    /// The proposal has no points behind it: nothing to grasp, it is dropped from the table.
    NoPoints {
        object: ObjectId,
    },
    /// No motion reaches the object: the episode stops safely with `reason`.
    NoMotion {
        object: ObjectId,
        reason: String,
    },
    GiveUp,
}

/// The open question, as the robot says it.
pub const OPEN_QUESTION: &str = "Which one do you mean? Please tell me more about it.";

/// The grasp of an object known by its grasp point alone (the simulated table's axis-aligned
/// objects), as the motion layer takes it.
pub fn grasp_target(position: [f64; 3]) -> GraspTarget {
    GraspTarget {
        position,
        yaw: 0.0,
        width: 0.05,
    }
}

/// Plans one decision.
pub fn plan(motion: &MotionPlanner, input: &ActInput) -> ActPlan {
    let (arm, torso) = (&input.arm, input.torso);
    let point = input.object.as_ref().and_then(|o| o.grasp_point);
    match input.action {
        Action::GiveUp => ActPlan::GiveUp,
        Action::AskOpen => ActPlan::AskOpen {
            question: OPEN_QUESTION.to_string(),
        },
        Action::Ask { object, pointing } => {
            let caption = input
                .object
                .as_ref()
                .map_or_else(|| "this one".to_string(), |o| o.caption.clone());
            let (mut gesture, mut arm_after, mut note) = (vec![], *arm, None);
            if let (true, Some(p)) = (pointing, point) {
                match motion.point_at(arm, torso, p) {
                    Ok(plan) => {
                        gesture = plan.commands;
                        arm_after = *plan.waypoints.last().expect("a pose");
                    }
                    Err(e) => {
                        note = Some(format!(
                            "cannot point at {object}: {e}; asking without the gesture"
                        ))
                    }
                }
            }
            ActPlan::Ask {
                object,
                // What the person sees: a question the arm could not point for is asked by its
                // caption alone, and the answer is read so.
                pointing: !gesture.is_empty(),
                question: format!("Do you mean {caption}?"),
                caption,
                gesture,
                arm_after,
                note,
            }
        }
        Action::Grasp {
            object, hand_over, ..
        } => {
            let fitted = input.object.as_ref().and_then(|o| o.grasp.as_ref());
            let no_grasp = input.object.as_ref().and_then(|o| o.no_grasp.clone());
            let target = match (fitted, point, no_grasp) {
                (Some(g), _, _) => GraspTarget {
                    position: g.position,
                    yaw: g.yaw,
                    width: g.width,
                },
                (None, None, _) => return ActPlan::NoPoints { object },
                // Perception looked for a grasp and none fits: nothing moves.
                (None, Some(_), Some(why)) => {
                    return ActPlan::NoMotion {
                        object,
                        reason: format!("no grasp fits object {object}: {why}"),
                    }
                }
                // The simulated table's objects carry a grasp point alone.
                (None, Some(p), None) => grasp_target(p),
            };
            let plan = match motion.grasp(arm, torso, &target) {
                Ok(plan) => plan,
                Err(e) => {
                    return ActPlan::NoMotion {
                        object,
                        reason: format!("no motion to object {object}: {e}"),
                    }
                }
            };
            let mut commands = plan.commands.clone();
            let mut arm_after = *plan.waypoints.last().expect("hand-over pose");
            let mut motion_s: f64 = plan.arm.iter().map(|a| a.duration()).sum();
            let mut release = None;
            if hand_over {
                release = Some(ControllerCommand::Gripper {
                    position: motion.kin.cfg.gripper.open,
                    max_effort: motion.kin.cfg.gripper.max_effort,
                });
            } else {
                match motion.put_aside(&arm_after, torso) {
                    Ok(aside) => {
                        motion_s += aside.arm.iter().map(|a| a.duration()).sum::<f64>();
                        commands.extend(aside.commands);
                        arm_after = aside.waypoints[0];
                        // The aside point stands in the head camera's view, and a new look comes
                        // next: the empty arm goes back out of it (where a way is found).
                        if let Ok(back) = out_of_view(motion, &arm_after, torso) {
                            motion_s += back.arm.iter().map(|a| a.duration()).sum::<f64>();
                            commands.extend(back.commands);
                            arm_after = back.waypoints[0];
                        }
                    }
                    Err(e) => {
                        return ActPlan::NoMotion {
                            object,
                            reason: format!("no motion to put object {object} aside: {e}"),
                        }
                    }
                }
            }
            ActPlan::Grasp {
                object,
                hand_over,
                commands,
                release,
                arm_after,
                motion_s,
            }
        }
    }
}

/// The arm from `arm` back out of the head camera's view of the table, pointing at nothing: to the
/// ready pose beside the body, or where the way there would sweep through the table, to the tuck
/// pose (from which pointing and grasping reach a little less).
pub fn out_of_view(
    motion: &MotionPlanner,
    arm: &ArmConfig,
    torso: f64,
) -> Result<invigorate_motion::MotionPlan, invigorate_motion::MotionError> {
    let poses = &motion.kin.cfg.poses;
    motion
        .to_config(arm, torso, &poses.ready)
        .or_else(|_| motion.to_config(arm, torso, &poses.tuck))
}

/// Whether the arm rests where the camera does not see it: at the tuck or the ready pose (each joint
/// within 0.05 rad, a continuous one a whole turn or none away).
pub fn at_rest(motion: &MotionPlanner, arm: &ArmConfig) -> bool {
    let poses = &motion.kin.cfg.poses;
    let near = |q: &ArmConfig| {
        arm.iter()
            .zip(q)
            .all(|(a, b)| invigorate_motion::kinematics::wrap(a - b).abs() < 0.05)
    };
    near(&poses.tuck) || near(&poses.ready)
}

/// After a pointed question, whether the arm goes out of the camera's view before `next` (None: a
/// new percept comes first): unless that moves the arm anyway (a grasp, another gesture), a frame
/// would show it standing in front of the table, and a question without the gesture would be
/// taken to be about the object it still points at.
pub fn clear_the_view_after_pointing(next: Option<&Action>, obs: &Observation) -> bool {
    let Some(action) = next else { return true };
    let object = match action {
        Action::Ask { object, .. } | Action::Grasp { object, .. } => obs.object(*object),
        Action::AskOpen | Action::GiveUp => None,
    };
    !ActInput::moves_the_arm(action, object)
}

/// How long a command keeps the robot busy: a trajectory its duration, a gripper move one second
/// (the Fetch's gripper takes about that from open to closed). A driven clock moves on by this.
pub fn command_duration(c: &ControllerCommand) -> Duration {
    match c {
        ControllerCommand::Arm(t) | ControllerCommand::Torso(t) | ControllerCommand::Head(t) => {
            Duration::from_secs_f64(t.points.last().map_or(0.0, |p| p.time_from_start).max(0.0))
        }
        ControllerCommand::Gripper { .. } => Duration::from_secs(1),
    }
}

/// The act task for the runtime and for `replay`.
pub struct Act {
    pub motion: Arc<MotionPlanner>,
}

impl Task for Act {
    const KIND: TaskKind = TaskKind::Act;
    type Input = ActInput;
    type Output = ActPlan;
    fn step(&mut self, _: &Context, input: &ActInput) -> ActPlan {
        plan(&self.motion, input)
    }
}

/// One act step as recorded on `/invigorate/act`.
pub type ActRecord = Recorded<ActInput, ActPlan>;

/// What the robot task reported for one act step's commands, as recorded on `/invigorate/robot`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RobotReport {
    /// Commands the robot finished, in order.
    pub finished: usize,
    /// Why the rest were not (a controller's refusal or timeout, a shutdown).
    pub failed: Option<String>,
    /// The gripper's state after the last close, if there was one.
    pub gripper: Option<invigorate_transport::ros1::GripperState>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(id: ObjectId, grasp_point: Option<[f64; 3]>) -> SeenObject {
        SeenObject {
            id,
            bbox: [0.0, 0.0, 10.0, 10.0],
            label: "cup".into(),
            label_score: 0.9,
            grasp_point,
            grasp: None,
            no_grasp: None,
            caption: "the red cup".into(),
        }
    }

    fn input(action: Action, object: Option<SeenObject>) -> (Arc<MotionPlanner>, ActInput) {
        let motion = Arc::new(invigorate_motion::default_planner());
        let cfg = &motion.kin.cfg.poses;
        let i = ActInput {
            action,
            object,
            arm: cfg.tuck,
            torso: cfg.work_torso,
        };
        (motion, i)
    }

    /// Pixels of the arm's skeleton (each link sampled every centimetre or so) inside the head
    /// camera's 640 x 480 image, the head looking at the table's centre from the work height; the
    /// intrinsics are the simulator's head camera's.
    fn arm_pixels_in_view(motion: &MotionPlanner, torso: f64, q: &ArmConfig) -> usize {
        let cam = invigorate_sim::config::CameraConfig::default();
        let [pan, tilt] = motion.kin.look_at(torso, [0.75, 0.0, 0.72]).unwrap();
        let optical = motion.kin.camera_optical_pose(torso, pan, tilt).inverse();
        let joints = motion.kin.arm_points(torso, q);
        let mut seen = 0;
        for w in joints.windows(2) {
            for k in 0..=50 {
                let p = w[0] + (w[1] - w[0]) * (k as f64 / 50.0);
                let c = optical * nalgebra::Point3::from(p);
                let (u, v) = (cam.fx * c.x / c.z + cam.cx, cam.fy * c.y / c.z + cam.cy);
                let inside =
                    (0.0..cam.width as f64).contains(&u) && (0.0..cam.height as f64).contains(&v);
                seen += usize::from(c.z > 0.05 && inside);
            }
        }
        seen
    }

    /// The plan of a grasp of object 3 at [0.75, 0.05, 0.78] from the tuck pose, handed over or put
    /// aside: its commands and the arm after them (the motion time checked to be the arm
    /// trajectories' own).
    fn grasp_of_3(
        hand_over: bool,
    ) -> (
        Arc<MotionPlanner>,
        ActInput,
        Vec<ControllerCommand>,
        ArmConfig,
    ) {
        let goal = invigorate_msg::Goal::Object(if hand_over { 3 } else { 9 });
        let (motion, i) = input(
            Action::Grasp {
                object: 3,
                goal,
                hand_over,
            },
            Some(seen(3, Some([0.75, 0.05, 0.78]))),
        );
        let ActPlan::Grasp {
            commands,
            arm_after,
            motion_s,
            ..
        } = plan(&motion, &i)
        else {
            panic!("{:?}", plan(&motion, &i))
        };
        let arm_s: f64 = commands
            .iter()
            .filter(|c| matches!(c, ControllerCommand::Arm(_)))
            .map(|c| command_duration(c).as_secs_f64())
            .sum();
        assert!((arm_s - motion_s).abs() < 1e-6, "{arm_s} vs {motion_s}");
        (motion, i, commands, arm_after)
    }

    #[test]
    fn a_blocker_put_aside_leaves_the_arm_out_of_the_cameras_view() {
        let (motion, _, commands, arm_after) = grasp_of_3(false);
        let poses = &motion.kin.cfg.poses;
        let torso = poses.work_torso;
        // The aside point itself is in view (64 samples of the skeleton here): the arm goes on
        // to the ready pose after the gripper opens there.
        let target = GraspTarget {
            position: [0.75, 0.05, 0.78],
            yaw: 0.0,
            width: 0.05,
        };
        let lifted = *motion
            .grasp(&poses.tuck, torso, &target)
            .unwrap()
            .waypoints
            .last()
            .unwrap();
        let aside = motion.put_aside(&lifted, torso).unwrap().waypoints[0];
        assert!(arm_pixels_in_view(&motion, torso, &aside) > 20);
        assert_eq!(arm_pixels_in_view(&motion, torso, &arm_after), 0);
        let open = motion.kin.cfg.gripper.open;
        let opened = commands
            .iter()
            .rposition(
                |c| matches!(c, ControllerCommand::Gripper { position, .. } if *position == open),
            )
            .unwrap();
        assert!(matches!(commands.last(), Some(ControllerCommand::Arm(_))));
        assert_eq!(opened, commands.len() - 2);
    }

    #[test]
    fn the_arm_leaves_the_view_unless_the_next_action_moves_it() {
        let obs = Observation {
            objects: vec![seen(1, Some([0.8, 0.0, 0.76])), seen(2, None)],
            percept: Default::default(),
            interpretations: Default::default(),
        };
        let ask = |object, pointing| Action::Ask { object, pointing };
        let grasp = |object| Action::Grasp {
            object,
            goal: invigorate_msg::Goal::Object(object),
            hand_over: true,
        };
        // A new percept, the open question, a question by caption, giving up: out of the view.
        for next in [
            None,
            Some(Action::AskOpen),
            Some(ask(1, false)),
            Some(Action::GiveUp),
        ] {
            assert!(
                clear_the_view_after_pointing(next.as_ref(), &obs),
                "{next:?}"
            );
        }
        // Pointing at an object with no point to aim at is a question by caption too.
        assert!(clear_the_view_after_pointing(Some(&ask(2, true)), &obs));
        // Another gesture, a grasp: they move the arm themselves.
        assert!(!clear_the_view_after_pointing(Some(&ask(1, true)), &obs));
        assert!(!clear_the_view_after_pointing(Some(&grasp(1)), &obs));
    }

    #[test]
    fn after_pointing_the_arm_goes_back_out_of_the_cameras_view() {
        let motion = invigorate_motion::default_planner();
        let poses = &motion.kin.cfg.poses;
        let torso = poses.work_torso;
        // The tuck pose the episode starts from shows nothing of the arm.
        assert_eq!(arm_pixels_in_view(&motion, torso, &poses.tuck), 0);
        // Nor does the ready pose it goes back to after pointing.
        assert_eq!(arm_pixels_in_view(&motion, torso, &poses.ready), 0);
        assert!(at_rest(&motion, &poses.tuck) && at_rest(&motion, &poses.ready));
        // The table every 20 cm (x 0.6-1.0 m, y -0.3-0.3 m).
        let table = (0..3).flat_map(|i| {
            (0..4).map(move |j| [0.6 + 0.2 * f64::from(i), -0.3 + 0.2 * f64::from(j), 0.75])
        });
        for object in table {
            let (m, i) = input(
                Action::Ask {
                    object: 2,
                    pointing: true,
                },
                Some(seen(2, Some(object))),
            );
            let ActPlan::Ask {
                gesture,
                arm_after,
                note,
                ..
            } = plan(&m, &i)
            else {
                panic!("a question")
            };
            if gesture.is_empty() {
                // The far left corner, which the arm does not reach from the tuck pose.
                assert!(object[0] > 0.95 && object[1] > 0.15, "{object:?}: {note:?}");
                continue;
            }
            // Pointing, the arm stands in front of the table: the next frame would show it.
            let shown = arm_pixels_in_view(&motion, torso, &arm_after);
            assert!(shown > 20, "{object:?}: {shown}");
            assert!(!at_rest(&motion, &arm_after));
            let back = out_of_view(&motion, &arm_after, torso).unwrap();
            let ControllerCommand::Arm(t) = &back.commands[0] else {
                panic!("an arm trajectory")
            };
            // The ready pose (or the tuck pose), continuous joints a whole turn or none away.
            let end = &t.points.last().unwrap().positions;
            let wrap = invigorate_motion::kinematics::wrap;
            let at = |q: &ArmConfig| end.iter().zip(q).all(|(a, b)| wrap(a - b).abs() < 1e-9);
            assert!(at(&poses.ready) || at(&poses.tuck), "{end:?}");
            assert!(at(&back.waypoints[0]));
            assert_eq!(arm_pixels_in_view(&motion, torso, &back.waypoints[0]), 0);
        }
    }

    #[test]
    fn a_hand_over_grasp_holds_the_object_out_and_opens_only_as_its_release() {
        let (motion, i, commands, arm_after) = grasp_of_3(true);
        let open = motion.kin.cfg.gripper.open;
        // The motion ends with the arm at the hand-over pose, the gripper still closed on it.
        assert!(matches!(commands.last(), Some(ControllerCommand::Arm(_))));
        let ActPlan::Grasp { release, .. } = plan(&motion, &i) else {
            panic!()
        };
        assert!(
            matches!(release, Some(ControllerCommand::Gripper { position, .. }) if position == open)
        );
        // The gripper opens before the approach and closes once on the object.
        let grips: Vec<f64> = commands
            .iter()
            .filter_map(|c| match c {
                ControllerCommand::Gripper { position, .. } => Some(*position),
                _ => None,
            })
            .collect();
        assert_eq!(grips, [open, 0.0]);
        // Put aside, nothing is left to release.
        let (motion, i) = input(
            Action::Grasp {
                object: 3,
                goal: invigorate_msg::Goal::Object(9),
                hand_over: false,
            },
            Some(seen(3, Some([0.75, 0.05, 0.78]))),
        );
        assert!(matches!(
            plan(&motion, &i),
            ActPlan::Grasp { release: None, .. }
        ));
        // It ends where the hand-over pose is, through the same kinematics the robot runs.
        let at = motion.kin.forward(i.torso, &arm_after).translation.vector;
        let h = motion.kin.cfg.poses.handover_position;
        assert!(
            (at - nalgebra::Vector3::from(h)).norm() < 0.01,
            "{at:?} vs {h:?}"
        );
    }

    /// Every gripper goal of a hand-over, a put-aside and a pointing gesture lies in the range
    /// the Fetch's gripper controller accepts: the gap between two fingers of 0-0.05 m each
    /// (fetch.urdf's finger joints; the Fetch's own gripper_keyboard.py: 0.1 is maximum).
    #[test]
    fn no_gripper_goal_lies_outside_the_controllers_range() {
        const WIDEST: f64 = 2.0 * 0.05;
        let mut goals = vec![];
        for (hand_over, at) in [
            (true, [0.75, 0.05, 0.78]),
            (false, [0.75, 0.05, 0.78]),
            (true, [0.62, -0.2, 0.76]),
            (false, [0.9, 0.25, 0.8]),
        ] {
            let (motion, i) = input(
                Action::Grasp {
                    object: 3,
                    goal: invigorate_msg::Goal::Object(if hand_over { 3 } else { 9 }),
                    hand_over,
                },
                Some(seen(3, Some(at))),
            );
            let ActPlan::Grasp {
                commands, release, ..
            } = plan(&motion, &i)
            else {
                panic!("{:?}", plan(&motion, &i))
            };
            goals.extend(commands.into_iter().chain(release));
        }
        let positions: Vec<f64> = goals
            .iter()
            .filter_map(|c| match c {
                ControllerCommand::Gripper { position, .. } => Some(*position),
                _ => None,
            })
            .collect();
        assert!(positions.len() >= 8, "{positions:?}");
        assert!(
            positions.iter().all(|p| (0.0..=WIDEST).contains(p)),
            "{positions:?}"
        );
        // A config that would command past it is refused at load, naming the gripper.
        let text = invigorate_motion::FETCH_TOML.replace("open = 0.1\n", "open = 0.115\n");
        let e = invigorate_motion::kinematics::FetchConfig::from_toml(&text).unwrap_err();
        assert!(
            e.to_string().contains("gripper: closed 0 and open 0.115"),
            "{e}"
        );
    }

    #[test]
    fn a_question_without_points_is_asked_without_a_gesture_and_a_grasp_without_them_drops_it() {
        let (motion, i) = input(
            Action::Ask {
                object: 4,
                pointing: true,
            },
            Some(seen(4, None)),
        );
        let ActPlan::Ask {
            gesture,
            question,
            arm_after,
            ..
        } = plan(&motion, &i)
        else {
            panic!()
        };
        assert!(gesture.is_empty());
        // Asked by its caption alone, and read as such.
        assert!(matches!(
            plan(&motion, &i),
            ActPlan::Ask {
                pointing: false,
                ..
            }
        ));
        assert_eq!(question, "Do you mean the red cup?");
        assert_eq!(arm_after, i.arm);
        assert!(!ActInput::moves_the_arm(&i.action, i.object.as_ref()));
        let (motion, i) = input(
            Action::Grasp {
                object: 4,
                goal: invigorate_msg::Goal::Object(4),
                hand_over: false,
            },
            Some(seen(4, None)),
        );
        assert_eq!(plan(&motion, &i), ActPlan::NoPoints { object: 4 });
    }

    #[test]
    fn an_object_out_of_reach_is_no_motion_with_the_reason() {
        let (motion, i) = input(
            Action::Grasp {
                object: 5,
                goal: invigorate_msg::Goal::Object(5),
                hand_over: true,
            },
            Some(seen(5, Some([3.0, 0.0, 0.78]))),
        );
        match plan(&motion, &i) {
            ActPlan::NoMotion { object: 5, reason } => {
                assert!(reason.starts_with("no motion to object 5: "), "{reason}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_fitted_grasp_is_the_one_planned_and_an_object_no_grasp_fits_moves_nothing() {
        let grasp = |o: SeenObject| {
            input(
                Action::Grasp {
                    object: 6,
                    goal: invigorate_msg::Goal::Object(6),
                    hand_over: false,
                },
                Some(o),
            )
        };
        // The fitted grasp's point, not the grasp point, is where the gripper goes.
        let mut o = seen(6, Some([0.75, 0.05, 0.78]));
        o.grasp = Some(invigorate_msg::GraspPose {
            position: [0.75, 0.10, 0.76],
            yaw: 0.6,
            width: 0.03,
        });
        let (motion, i) = grasp(o.clone());
        let ActPlan::Grasp { commands, .. } = plan(&motion, &i) else {
            panic!("{:?}", plan(&motion, &i))
        };
        let want = motion
            .grasp(
                &i.arm,
                i.torso,
                &GraspTarget {
                    position: [0.75, 0.10, 0.76],
                    yaw: 0.6,
                    width: 0.03,
                },
            )
            .unwrap();
        assert_eq!(&commands[..want.commands.len()], &want.commands[..]);
        let point = motion
            .grasp(&i.arm, i.torso, &grasp_target([0.75, 0.05, 0.78]))
            .unwrap();
        assert_ne!(
            &commands[..point.commands.len().min(commands.len())],
            &point.commands[..point.commands.len().min(commands.len())]
        );
        // No grasp fits (too wide): nothing moves, and the reason names the object and why.
        o.grasp = None;
        o.no_grasp = Some(
            "the object is 0.140 m across its narrowest side, the gripper opens to 0.100 m".into(),
        );
        let (motion, i) = grasp(o.clone());
        match plan(&motion, &i) {
            ActPlan::NoMotion { object: 6, reason } => assert_eq!(
                reason,
                "no grasp fits object 6: the object is 0.140 m across its narrowest side, the gripper opens to 0.100 m"
            ),
            other => panic!("{other:?}"),
        }
        // No cloud points at all: no points, whatever else is said.
        o.grasp_point = None;
        let (motion, i) = grasp(o);
        assert_eq!(plan(&motion, &i), ActPlan::NoPoints { object: 6 });
    }

    #[test]
    fn a_recorded_act_step_reads_back_as_it_was_written() {
        let (motion, i) = input(
            Action::Ask {
                object: 3,
                pointing: true,
            },
            Some(seen(3, Some([0.75, 0.05, 0.78]))),
        );
        let r = ActRecord {
            output: plan(&motion, &i),
            input: i,
        };
        let text = serde_json::to_string(&r).unwrap();
        let back: ActRecord = serde_json::from_str(&text).unwrap();
        assert_eq!(back, r);
        assert!(matches!(&back.output, ActPlan::Ask { gesture, .. } if !gesture.is_empty()));
    }
}
