//! The robot's motions as controller commands: grasp (pre-grasp above the object, straight descent,
//! close, lift, hand-over), pointing, tuck/ready, and looking at a table point.

use invigorate_msg::ControllerCommand;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::kinematics::{approach_frame, wrap, ArmConfig, Kinematics, ARM_DOF};
use crate::trajectory::{plan_segments, Limits, Planned};
use crate::MotionError;

/// IK tolerances for every motion (the bar: 1 mm, 0.01 rad).
pub const POS_TOL: f64 = 1e-3;
pub const ROT_TOL: f64 = 1e-2;

/// Finger angles below horizontal tried in turn: straight down first, then leaning in from the robot's
/// side (a Fetch reaches straight down only to about 0.7 m in front of its base at table height).
pub const APPROACH_ANGLES_DEG: [f64; 5] = [90.0, 75.0, 60.0, 45.0, 30.0];

/// What to grasp: the grasp point (top centre of the object, base frame), the closing direction's yaw
/// and the object's width across the fingers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspTarget {
    pub position: [f64; 3],
    pub yaw: f64,
    pub width: f64,
}

#[derive(Clone, Debug)]
pub struct MotionPlan {
    pub commands: Vec<ControllerCommand>,
    /// The arm trajectories in `commands`, with ruckig's reported segment durations.
    pub arm: Vec<Planned>,
    /// Key configurations: for a grasp, [pre-grasp, grasp, lift, hand-over] (after a transit point).
    pub waypoints: Vec<ArmConfig>,
}

pub struct MotionPlanner {
    pub kin: Kinematics,
    arm_limits: Limits,
}

impl MotionPlanner {
    pub fn new(kin: Kinematics) -> Self {
        let c = &kin.cfg;
        let arm_limits = Limits {
            names: kin.joint_names(),
            lower: c
                .arm
                .iter()
                .map(|j| if j.continuous { -1e9 } else { j.lower })
                .collect(),
            upper: c
                .arm
                .iter()
                .map(|j| if j.continuous { 1e9 } else { j.upper })
                .collect(),
            velocity: c.arm.iter().map(|j| j.max_velocity).collect(),
            acceleration: c.arm.iter().map(|j| j.max_acceleration).collect(),
            jerk: c.arm.iter().map(|j| j.max_jerk).collect(),
        };
        MotionPlanner { kin, arm_limits }
    }

    pub fn arm_limits(&self) -> &Limits {
        &self.arm_limits
    }

    fn ik(
        &self,
        pose: &Isometry3<f64>,
        torso: f64,
        seeds: &[ArmConfig],
    ) -> Result<ArmConfig, MotionError> {
        let mut all = seeds.to_vec();
        all.push(self.kin.cfg.poses.ready);
        all.push(self.kin.cfg.poses.tuck);
        Ok(self.kin.inverse(pose, torso, &all, POS_TOL, ROT_TOL)?.q)
    }

    /// A trajectory through `configs`, continuous joints unwrapped onto the shortest turn.
    fn arm_trajectory(&self, torso: f64, configs: &[ArmConfig]) -> Result<Planned, MotionError> {
        let mut way: Vec<Vec<f64>> = vec![configs[0].to_vec()];
        for c in &configs[1..] {
            let prev = way.last().expect("non-empty").clone();
            let next = (0..ARM_DOF)
                .map(|k| {
                    if self.kin.cfg.arm[k].continuous {
                        prev[k] + wrap(c[k] - prev[k])
                    } else {
                        c[k]
                    }
                })
                .collect();
            way.push(next);
        }
        let planned = plan_segments(&self.arm_limits, &way, self.kin.cfg.controller_rate_hz)?;
        self.check_above_table(torso, &planned)?;
        Ok(planned)
    }

    /// A trajectory from `current` through `rest`; if the direct way dips under the table plane, the
    /// gripper first rises straight up by the transit height and goes from there.
    fn transit(
        &self,
        torso: f64,
        current: &ArmConfig,
        rest: &[ArmConfig],
    ) -> Result<Planned, MotionError> {
        let mut way = vec![*current];
        way.extend_from_slice(rest);
        match self.arm_trajectory(torso, &way) {
            Err(direct @ MotionError::OutOfLimits(_)) => {
                let mut up = self.kin.forward(torso, current);
                up.translation.vector.z += self.kin.cfg.grasp.transit_height;
                let Ok(lifted) = self.ik(&up, torso, &[*current]) else {
                    return Err(direct);
                };
                way.insert(1, lifted);
                self.arm_trajectory(torso, &way)
            }
            other => other,
        }
    }

    /// Puts a held object aside: the gripper to the configured aside point, fingers forward.
    pub fn put_aside(&self, current: &ArmConfig, torso: f64) -> Result<MotionPlan, MotionError> {
        let p = self.kin.cfg.poses.aside_position;
        let pose = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::identity(),
        );
        let q = self.ik(&pose, torso, &[*current])?;
        let t = self.transit(torso, current, &[q])?;
        Ok(MotionPlan {
            commands: vec![
                ControllerCommand::Arm(t.trajectory.clone()),
                self.gripper(true),
            ],
            arm: vec![t],
            waypoints: vec![q],
        })
    }

    /// The gripper frame never goes below the table plane plus clearance while over the table.
    fn check_above_table(&self, torso: f64, p: &Planned) -> Result<(), MotionError> {
        let g = &self.kin.cfg.grasp;
        let floor = g.table_height + g.table_clearance;
        for (k, pt) in p.trajectory.points.iter().enumerate() {
            let q: ArmConfig = std::array::from_fn(|i| pt.positions[i]);
            let t = self.kin.forward(torso, &q).translation;
            let z = t.z;
            if t.x >= g.table_front && z < floor - 1e-6 {
                return Err(MotionError::OutOfLimits(format!(
                    "point {k} at {:.2} s: gripper at z = {z:.3} m, below the table plane + clearance ({floor:.3} m)",
                    pt.time_from_start
                )));
            }
        }
        Ok(())
    }

    fn gripper(&self, open: bool) -> ControllerCommand {
        let g = &self.kin.cfg.gripper;
        ControllerCommand::Gripper {
            position: if open { g.open } else { g.closed },
            max_effort: g.max_effort,
        }
    }

    /// Open, move above the object, descend straight, close, lift straight, move to the hand-over pose.
    /// A parallel gripper grasps the same at yaw and yaw + pi: the other is tried when one is unreachable.
    pub fn grasp(
        &self,
        current: &ArmConfig,
        torso: f64,
        target: &GraspTarget,
    ) -> Result<MotionPlan, MotionError> {
        let g = &self.kin.cfg.grasp;
        if target.width > self.kin.cfg.gripper.open {
            return Err(MotionError::InvalidTarget(format!(
                "object is {:.3} m wide, the gripper opens to {:.3} m",
                target.width, self.kin.cfg.gripper.open
            )));
        }
        let [x, y, z] = target.position;
        let z_grasp = z.max(g.table_height + g.table_clearance);
        let mut last_err = None;
        for alpha in APPROACH_ANGLES_DEG.map(f64::to_radians) {
            for yaw in [target.yaw, target.yaw + std::f64::consts::PI] {
                let grasp = approach_frame([x, y, z_grasp], yaw, alpha);
                // Pre-grasp: backed off along the fingers; lift: straight up.
                let back = grasp.rotation * nalgebra::Vector3::x() * g.pre_grasp_height;
                let mut pre = grasp;
                pre.translation.vector -= back;
                let mut lift = grasp;
                lift.translation.vector.z += g.lift_height;
                // Transit via a point high above the pre-grasp, so the arm comes over the table from above.
                let mut above = pre;
                above.translation.vector.z += g.transit_height;
                let attempt = (|| {
                    let q_above = self.ik(&above, torso, &[*current])?;
                    let q_pre = self.ik(&pre, torso, &[q_above])?;
                    let q_grasp = self.ik(&grasp, torso, &[q_pre])?;
                    let q_lift = self.ik(&lift, torso, &[q_grasp])?;
                    let q_hand = self.ik(&self.handover_pose(), torso, &[q_lift])?;
                    Ok::<_, MotionError>([q_above, q_pre, q_grasp, q_lift, q_hand])
                })();
                let w = match attempt {
                    Ok(w) => w,
                    Err(e) => {
                        last_err = Some(e);
                        continue;
                    }
                };
                let approach = match self.transit(torso, current, &[w[0], w[1], w[2]]) {
                    Ok(t) => t,
                    Err(e) => {
                        last_err = Some(e);
                        continue;
                    }
                };
                let retreat = self.arm_trajectory(torso, &[w[2], w[3], w[4]])?;
                let commands = vec![
                    self.gripper(true),
                    ControllerCommand::Arm(approach.trajectory.clone()),
                    self.gripper(false),
                    ControllerCommand::Arm(retreat.trajectory.clone()),
                ];
                return Ok(MotionPlan {
                    commands,
                    arm: vec![approach, retreat],
                    waypoints: w[1..].to_vec(),
                });
            }
        }
        Err(last_err.expect("tried at least once"))
    }

    /// The hand-over pose: fingers forward (gripper x along base x) at the configured point.
    pub fn handover_pose(&self) -> Isometry3<f64> {
        let p = self.kin.cfg.poses.handover_position;
        Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::identity(),
        )
    }

    /// The gripper at a safe distance from the object, fingers pointing at it (straight down if the arm
    /// reaches, else leaning in from the robot's side).
    pub fn point_at(
        &self,
        current: &ArmConfig,
        torso: f64,
        object: [f64; 3],
    ) -> Result<MotionPlan, MotionError> {
        let h = self.kin.cfg.grasp.point_height;
        let ready = self.kin.cfg.poses.ready;
        let mut last_err = None;
        for alpha in APPROACH_ANGLES_DEG.map(f64::to_radians) {
            let mut pose = approach_frame(object, 0.0, alpha);
            pose.translation.vector -= pose.rotation * nalgebra::Vector3::x() * h;
            let q = match self.ik(&pose, torso, &[*current]) {
                Ok(q) => q,
                Err(e) => {
                    last_err = Some(e);
                    continue;
                }
            };
            // From the tuck pose (below the table's edge, close to the body) the direct way sweeps
            // through the table: then, as a grasp does, by a point high above, coming down on it.
            let mut above = pose;
            above.translation.vector.z += self.kin.cfg.grasp.transit_height;
            let from_above = self
                .ik(&above, torso, &[*current, ready])
                .and_then(|a| Ok(vec![a, self.ik(&pose, torso, &[a])?]));
            let mut ways = vec![vec![q]];
            match from_above {
                Ok(w) => {
                    // Unfolded to the ready pose first where even that way sweeps through it.
                    ways.push(w.clone());
                    ways.push([vec![ready], w].concat());
                }
                Err(e) => last_err = Some(e),
            }
            for way in &ways {
                match self.transit(torso, current, way) {
                    Ok(t) => {
                        return Ok(MotionPlan {
                            commands: vec![ControllerCommand::Arm(t.trajectory.clone())],
                            arm: vec![t],
                            waypoints: way.clone(),
                        })
                    }
                    Err(e) => last_err = Some(e),
                }
            }
        }
        Err(last_err.expect("tried at least once"))
    }

    /// Back to a named configuration (tuck or ready).
    pub fn to_config(
        &self,
        current: &ArmConfig,
        torso: f64,
        goal: &ArmConfig,
    ) -> Result<MotionPlan, MotionError> {
        let t = self.transit(torso, current, &[*goal])?;
        Ok(MotionPlan {
            commands: vec![ControllerCommand::Arm(t.trajectory.clone())],
            arm: vec![t],
            waypoints: vec![*goal],
        })
    }

    /// Head pan/tilt trajectory to look at a table point.
    /// The torso from `current` to `goal` (metres of lift), within its limits.
    pub fn torso_to(&self, current: f64, goal: f64) -> Result<Planned, MotionError> {
        let t = &self.kin.cfg.torso;
        if !(t.lower..=t.upper).contains(&goal) || !current.is_finite() {
            return Err(MotionError::OutOfLimits(format!(
                "torso {current:.3} -> {goal:.3} m: the lift moves within [{}, {}]",
                t.lower, t.upper
            )));
        }
        let limits = Limits {
            names: vec![t.name.clone()],
            lower: vec![t.lower],
            upper: vec![t.upper],
            velocity: vec![t.max_velocity],
            acceleration: vec![t.max_acceleration],
            jerk: vec![t.max_jerk],
        };
        plan_segments(
            &limits,
            &[vec![current.clamp(t.lower, t.upper)], vec![goal]],
            self.kin.cfg.controller_rate_hz,
        )
    }

    pub fn look_at(
        &self,
        current: [f64; 2],
        torso: f64,
        point: [f64; 3],
    ) -> Result<(Planned, [f64; 2]), MotionError> {
        let goal = self.kin.look_at(torso, point)?;
        let h = &self.kin.cfg.head;
        let limits = Limits {
            names: vec!["head_pan_joint".into(), "head_tilt_joint".into()],
            lower: vec![h.pan_lower, h.tilt_lower],
            upper: vec![h.pan_upper, h.tilt_upper],
            velocity: vec![h.max_velocity; 2],
            acceleration: vec![3.0; 2],
            jerk: vec![15.0; 2],
        };
        let planned = plan_segments(
            &limits,
            &[current.to_vec(), goal.to_vec()],
            self.kin.cfg.controller_rate_hz,
        )?;
        Ok((planned, goal))
    }
}
