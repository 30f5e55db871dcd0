//! Fetch kinematics from `config/fetch.toml`: forward kinematics of torso + 7-joint arm to the gripper
//! frame and of head pan/tilt to the camera, the geometric Jacobian, and damped-least-squares IK.

use nalgebra::{
    Isometry3, Matrix6, Matrix6x1, Point3, SMatrix, Translation3, UnitQuaternion, Vector3, Vector6,
};
use serde::Deserialize;

use crate::MotionError;

pub const ARM_DOF: usize = 7;

/// Restart seeds IK tries after the caller's seeds fail.
const RESTARTS: usize = 24;
/// Fractional parts of square roots of primes: an irrational step per joint for the restart seeds.
const KRONECKER: [f64; ARM_DOF] = [
    0.414_213_562_373_095,
    0.732_050_807_568_877,
    0.236_067_977_499_790,
    0.645_751_311_064_591,
    0.316_624_790_355_400,
    0.605_551_275_463_989,
    0.123_105_625_617_661,
];
pub type ArmConfig = [f64; ARM_DOF];

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    pub name: String,
    pub origin: [f64; 3],
    pub axis: Axis,
    #[serde(default)]
    pub continuous: bool,
    #[serde(default)]
    pub lower: f64,
    #[serde(default)]
    pub upper: f64,
    pub max_velocity: f64,
    pub max_acceleration: f64,
    pub max_jerk: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn unit(self) -> Vector3<f64> {
        match self {
            Axis::X => Vector3::x(),
            Axis::Y => Vector3::y(),
            Axis::Z => Vector3::z(),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorsoSpec {
    pub name: String,
    pub origin: [f64; 3],
    pub lower: f64,
    pub upper: f64,
    pub max_velocity: f64,
    pub max_acceleration: f64,
    pub max_jerk: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperSpec {
    pub offset: [f64; 3],
    /// Goal positions: the gap between the fingers (the sum of the two finger joints), metres.
    pub closed: f64,
    pub open: f64,
    /// The widest gap the gripper controller accepts (each finger 0-0.05 m in the URDF).
    pub max_opening: f64,
    pub max_effort: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadSpec {
    pub pan_origin: [f64; 3],
    pub pan_lower: f64,
    pub pan_upper: f64,
    pub tilt_origin: [f64; 3],
    pub tilt_lower: f64,
    pub tilt_upper: f64,
    pub max_velocity: f64,
    pub camera_offset: [f64; 3],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Poses {
    pub tuck_torso: f64,
    pub tuck: ArmConfig,
    pub ready: ArmConfig,
    pub work_torso: f64,
    pub handover_position: [f64; 3],
    pub aside_position: [f64; 3],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    pub table_height: f64,
    pub table_clearance: f64,
    pub table_front: f64,
    pub pre_grasp_height: f64,
    pub transit_height: f64,
    pub lift_height: f64,
    pub point_height: f64,
}

/// The whole of `config/fetch.toml`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FetchConfig {
    pub base_frame: String,
    pub controller_rate_hz: f64,
    pub torso: TorsoSpec,
    pub arm: Vec<JointSpec>,
    pub gripper: GripperSpec,
    pub head: HeadSpec,
    pub poses: Poses,
    pub grasp: GraspSpec,
}

impl FetchConfig {
    pub fn from_toml(text: &str) -> Result<Self, MotionError> {
        let cfg: FetchConfig =
            toml::from_str(text).map_err(|e| MotionError::Config(format!("fetch config: {e}")))?;
        if cfg.arm.len() != ARM_DOF {
            return Err(MotionError::Config(format!(
                "fetch config: arm has {} joints, expected {ARM_DOF}",
                cfg.arm.len()
            )));
        }
        let g = &cfg.gripper;
        if !(0.0 <= g.closed && g.closed < g.open && g.open <= g.max_opening) {
            return Err(MotionError::Config(format!(
                "fetch config: gripper: closed {} and open {} must lie in 0..={} m (the gripper \
                 controller's range, max_opening), closed below open",
                g.closed, g.open, g.max_opening
            )));
        }
        for j in &cfg.arm {
            if !(j.max_velocity > 0.0 && j.max_acceleration > 0.0 && j.max_jerk > 0.0) {
                return Err(MotionError::Config(format!(
                    "fetch config: {}: limits must be positive",
                    j.name
                )));
            }
            if !j.continuous && j.lower >= j.upper {
                return Err(MotionError::Config(format!(
                    "fetch config: {}: lower >= upper",
                    j.name
                )));
            }
        }
        Ok(cfg)
    }
}

fn translation(v: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::identity(),
    )
}

/// Wraps an angle into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let t =
        (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    if t <= -std::f64::consts::PI {
        t + 2.0 * std::f64::consts::PI
    } else {
        t
    }
}

pub struct Kinematics {
    pub cfg: FetchConfig,
    origins: [Isometry3<f64>; ARM_DOF],
    axes: [Vector3<f64>; ARM_DOF],
    tool: Isometry3<f64>,
}

/// Joint frames of one FK evaluation: where each arm joint's axis is, in the base frame.
struct Frames {
    axis_points: [Vector3<f64>; ARM_DOF],
    axis_dirs: [Vector3<f64>; ARM_DOF],
    tool: Isometry3<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    pub q: ArmConfig,
    pub position_error: f64,
    pub orientation_error: f64,
    pub iterations: usize,
}

impl Kinematics {
    pub fn new(cfg: FetchConfig) -> Self {
        let origins = std::array::from_fn(|i| translation(cfg.arm[i].origin));
        let axes = std::array::from_fn(|i| cfg.arm[i].axis.unit());
        let tool = translation(cfg.gripper.offset);
        Kinematics {
            cfg,
            origins,
            axes,
            tool,
        }
    }

    pub fn joint_names(&self) -> Vec<String> {
        self.cfg.arm.iter().map(|j| j.name.clone()).collect()
    }

    fn torso_frame(&self, torso: f64) -> Isometry3<f64> {
        let o = self.cfg.torso.origin;
        translation([o[0], o[1], o[2] + torso])
    }

    fn frames(&self, torso: f64, q: &ArmConfig) -> Frames {
        let mut t = self.torso_frame(torso);
        let mut axis_points = [Vector3::zeros(); ARM_DOF];
        let mut axis_dirs = [Vector3::zeros(); ARM_DOF];
        for i in 0..ARM_DOF {
            t *= self.origins[i];
            axis_points[i] = t.translation.vector;
            axis_dirs[i] = t.rotation * self.axes[i];
            t *= Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(self.axes[i]), q[i]),
            );
        }
        Frames {
            axis_points,
            axis_dirs,
            tool: t * self.tool,
        }
    }

    /// The arm's skeleton in base_link: each joint's origin, then the gripper frame's.
    pub fn arm_points(&self, torso: f64, q: &ArmConfig) -> Vec<Vector3<f64>> {
        let f = self.frames(torso, q);
        let mut v = f.axis_points.to_vec();
        v.push(f.tool.translation.vector);
        v
    }

    /// The gripper frame (gripper_link: x along the fingers) in base_link.
    pub fn forward(&self, torso: f64, q: &ArmConfig) -> Isometry3<f64> {
        self.frames(torso, q).tool
    }

    /// Geometric Jacobian of the gripper frame for the 7 arm joints: rows vx vy vz wx wy wz.
    pub fn jacobian(&self, torso: f64, q: &ArmConfig) -> SMatrix<f64, 6, ARM_DOF> {
        jacobian_of(&self.frames(torso, q))
    }

    pub fn within_limits(&self, q: &ArmConfig) -> bool {
        self.cfg.arm.iter().zip(q).all(|(j, v)| {
            v.is_finite() && (j.continuous || (*v >= j.lower - 1e-9 && *v <= j.upper + 1e-9))
        })
    }

    fn project_to_limits(&self, q: &mut ArmConfig) {
        for (v, j) in q.iter_mut().zip(&self.cfg.arm) {
            *v = if j.continuous {
                wrap(*v)
            } else {
                v.clamp(j.lower, j.upper)
            };
        }
    }

    /// Damped-least-squares IK for a gripper pose with the torso fixed. Tries each seed in turn (then a
    /// few deterministic spreads of them) and returns the first solution within `pos_tol` metres and
    /// `rot_tol` radians, or `Unreachable` with the best error reached.
    pub fn inverse(
        &self,
        target: &Isometry3<f64>,
        torso: f64,
        seeds: &[ArmConfig],
        pos_tol: f64,
        rot_tol: f64,
    ) -> Result<IkSolution, MotionError> {
        if !target.translation.vector.iter().all(|v| v.is_finite())
            || !target.rotation.coords.iter().all(|v| v.is_finite())
        {
            return Err(MotionError::InvalidTarget(
                "pose has a NaN or infinite component".into(),
            ));
        }
        // A necessary condition first: the wrist-flex joint must be within the arm's reach of the
        // shoulder-pan joint. Poses beyond it are rejected at once instead of after every restart.
        let wrist_back: f64 = self.cfg.arm[5..]
            .iter()
            .skip(1)
            .map(|j| j.origin[0])
            .sum::<f64>()
            + self.cfg.gripper.offset[0];
        let wrist = target.translation.vector - target.rotation * Vector3::x() * wrist_back;
        let pan = self.torso_frame(torso) * Point3::from(Vector3::from(self.cfg.arm[0].origin));
        let reach: f64 = self.cfg.arm[1..=5]
            .iter()
            .map(|j| Vector3::from(j.origin).norm())
            .sum();
        let excess = (wrist - pan.coords).norm() - reach;
        if excess > pos_tol {
            return Err(MotionError::Unreachable {
                position_error: excess,
                orientation_error: 0.0,
            });
        }
        let mut best: Option<IkSolution> = None;
        let mut extra = vec![];
        // Deterministic spreads: each seed with every other joint flipped in sign, a cheap way out of
        // the wrong elbow/wrist branch.
        for s in seeds {
            let mut f = *s;
            for (k, v) in f.iter_mut().enumerate() {
                if k % 2 == 1 {
                    *v = -*v;
                }
            }
            extra.push(f);
        }
        // Then fixed restarts spread over the joint ranges (a Kronecker sequence: deterministic, and
        // no two alike), for poses whose nearest solution lies in another basin.
        for r in 0..RESTARTS {
            extra.push(std::array::from_fn(|k| {
                let u = ((r + 1) as f64 * KRONECKER[k]).fract();
                let j = &self.cfg.arm[k];
                if j.continuous {
                    -std::f64::consts::PI + 2.0 * std::f64::consts::PI * u
                } else {
                    j.lower + (j.upper - j.lower) * u
                }
            }));
        }
        for seed in seeds.iter().chain(extra.iter()) {
            let sol = self.solve_from(target, torso, seed, pos_tol, rot_tol);
            if sol.position_error <= pos_tol && sol.orientation_error <= rot_tol {
                return Ok(sol);
            }
            if best.as_ref().is_none_or(|b| {
                sol.position_error + 0.1 * sol.orientation_error
                    < b.position_error + 0.1 * b.orientation_error
            }) {
                best = Some(sol);
            }
        }
        let b = best.expect("at least one seed");
        Err(MotionError::Unreachable {
            position_error: b.position_error,
            orientation_error: b.orientation_error,
        })
    }

    fn solve_from(
        &self,
        target: &Isometry3<f64>,
        torso: f64,
        seed: &ArmConfig,
        pos_tol: f64,
        rot_tol: f64,
    ) -> IkSolution {
        let mut q = *seed;
        self.project_to_limits(&mut q);
        let mut lambda = 0.05;
        let mut f = self.frames(torso, &q);
        let mut e = pose_error(&f.tool, target);
        let mut cost = e.norm_squared();
        let mut it = 0;
        while it < 150 {
            it += 1;
            if e.fixed_rows::<3>(0).norm() <= pos_tol * 0.5
                && e.fixed_rows::<3>(3).norm() <= rot_tol * 0.5
            {
                break;
            }
            let j = jacobian_of(&f);
            let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
            let Some(chol) = jjt.cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let y: Matrix6x1<f64> = chol.solve(&e);
            let dq = j.transpose() * y;
            let mut trial = q;
            for k in 0..ARM_DOF {
                trial[k] += dq[k];
            }
            self.project_to_limits(&mut trial);
            let tf = self.frames(torso, &trial);
            let te = pose_error(&tf.tool, target);
            let tc = te.norm_squared();
            if tc < cost {
                q = trial;
                f = tf;
                e = te;
                cost = tc;
                lambda = (lambda * 0.5).max(1e-4);
            } else {
                lambda *= 3.0;
                if lambda > 10.0 {
                    break;
                }
            }
        }
        IkSolution {
            q,
            position_error: e.fixed_rows::<3>(0).norm(),
            orientation_error: e.fixed_rows::<3>(3).norm(),
            iterations: it,
        }
    }

    /// A reachable gripper pose over the table, fingers at least 45 degrees below horizontal: FK of
    /// joint configurations drawn by `uniform(lo, hi)` until one lands in the table workspace (the
    /// population the IK test and benchmark use).
    pub fn random_table_pose(
        &self,
        torso: f64,
        uniform: &mut impl FnMut(f64, f64) -> f64,
    ) -> Isometry3<f64> {
        loop {
            let q: ArmConfig = std::array::from_fn(|i| {
                let j = &self.cfg.arm[i];
                if j.continuous {
                    uniform(-std::f64::consts::PI, std::f64::consts::PI)
                } else {
                    uniform(j.lower, j.upper)
                }
            });
            let pose = self.forward(torso, &q);
            let t = pose.translation.vector;
            let fingers = pose.rotation * Vector3::x();
            if (0.5..0.95).contains(&t.x)
                && t.y.abs() <= 0.35
                && (0.75..1.1).contains(&t.z)
                && fingers.z <= -0.7
            {
                return pose;
            }
        }
    }

    /// Head pan and tilt that point the camera's optical axis at `point` (base frame), within limits.
    pub fn look_at(&self, torso: f64, point: [f64; 3]) -> Result<[f64; 2], MotionError> {
        let h = &self.cfg.head;
        let torso_frame = self.torso_frame(torso);
        let pan_pos = torso_frame * Point3::from(Vector3::from(h.pan_origin));
        let d = Vector3::from(point) - pan_pos.coords;
        let pan = d.y.atan2(d.x);
        // In the panned frame the tilt axis sits at tilt_origin; tilt > 0 looks down.
        let horiz = (d.x * d.x + d.y * d.y).sqrt() - h.tilt_origin[0];
        let down = -(d.z - h.tilt_origin[2]);
        let tilt = down.atan2(horiz);
        if !(pan.is_finite() && tilt.is_finite()) {
            return Err(MotionError::InvalidTarget(
                "look-at point coincides with the head".into(),
            ));
        }
        if pan < h.pan_lower || pan > h.pan_upper || tilt < h.tilt_lower || tilt > h.tilt_upper {
            return Err(MotionError::OutOfLimits(format!(
                "head pan {pan:.3} / tilt {tilt:.3} rad to look at {point:?} is outside the head's limits"
            )));
        }
        Ok([pan, tilt])
    }

    /// The pose of the head camera's optical frame (z along the optical axis, x right, y down: the
    /// frame a sensor_msgs/PointCloud2 from the head camera is expressed in) in the base frame.
    pub fn camera_optical_pose(&self, torso: f64, pan: f64, tilt: f64) -> Isometry3<f64> {
        let h = &self.cfg.head;
        let body = self.torso_frame(torso)
            * translation(h.pan_origin)
            * Isometry3::rotation(Vector3::z() * pan)
            * translation(h.tilt_origin)
            * Isometry3::rotation(Vector3::y() * tilt)
            * translation(h.camera_offset);
        // Optical axes in the body frame: x = -y_body, y = -z_body, z = x_body.
        let r = nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        let q = nalgebra::UnitQuaternion::from_matrix(&r);
        body * Isometry3::from_parts(nalgebra::Translation3::identity(), q)
    }

    /// The camera's position and optical axis (unit) in the base frame for a head configuration.
    pub fn camera(&self, torso: f64, pan: f64, tilt: f64) -> (Vector3<f64>, Vector3<f64>) {
        let h = &self.cfg.head;
        let t = self.torso_frame(torso)
            * translation(h.pan_origin)
            * Isometry3::rotation(Vector3::z() * pan)
            * translation(h.tilt_origin)
            * Isometry3::rotation(Vector3::y() * tilt);
        let cam = t * Point3::from(Vector3::from(h.camera_offset));
        (cam.coords, t.rotation * Vector3::x())
    }
}

fn jacobian_of(f: &Frames) -> SMatrix<f64, 6, ARM_DOF> {
    let p = f.tool.translation.vector;
    let mut j = SMatrix::<f64, 6, ARM_DOF>::zeros();
    for i in 0..ARM_DOF {
        let a = f.axis_dirs[i];
        let v = a.cross(&(p - f.axis_points[i]));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&a);
    }
    j
}

/// `[target - current position; rotation vector of target * current^-1]`.
pub fn pose_error(current: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// A top-down grasp frame: gripper x (the fingers) pointing down, the fingers closing across `yaw`.
pub fn top_down(position: [f64; 3], yaw: f64) -> Isometry3<f64> {
    // Rotate about y by +90 deg (x -> -z), then about world z by yaw.
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    Isometry3::from_parts(Translation3::new(position[0], position[1], position[2]), r)
}

/// A grasp frame whose fingers point at `position` from above and from the robot's side: `alpha` is
/// the fingers' angle below horizontal (pi/2: straight down), the fingers lean along the line from the
/// base to the object, and the closing direction is as close to `yaw` as the lean allows (exactly
/// `yaw` when straight down).
pub fn approach_frame(position: [f64; 3], yaw: f64, alpha: f64) -> Isometry3<f64> {
    let phi = position[1].atan2(position[0]);
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), phi)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), alpha)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), phi - yaw);
    Isometry3::from_parts(Translation3::new(position[0], position[1], position[2]), r)
}
