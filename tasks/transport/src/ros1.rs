//! ROS 1 wire serialisation of the messages the Fetch's stock controllers speak, as zenoh-bridge-ros1
//! relays them: raw ROS 1 bytes (little-endian, strings and arrays length-prefixed with u32, time as
//! u32 secs + u32 nsecs, duration as i32 + i32), without the 4-byte message-length prefix.
//!
//! Layouts follow the .msg definitions (control_msgs, actionlib_msgs, trajectory_msgs, sensor_msgs,
//! std_msgs); each message type is named with its MD5 sum, which the bridge puts in the key.

use invigorate_msg::{JointTrajectory, TrajectoryPoint};

/// A ROS 1 message type: its name and MD5 sum (both appear in zenoh-bridge-ros1 keys).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RosType {
    pub name: &'static str,
    pub md5: &'static str,
}

pub const FOLLOW_JOINT_TRAJECTORY_GOAL: RosType = RosType {
    name: "control_msgs/FollowJointTrajectoryActionGoal",
    md5: "cff5c1d533bf2f82dd0138d57f4304bb",
};
pub const FOLLOW_JOINT_TRAJECTORY_RESULT: RosType = RosType {
    name: "control_msgs/FollowJointTrajectoryActionResult",
    md5: "c4fb3b000dc9da4fd99699380efcc5d9",
};
pub const GRIPPER_COMMAND_GOAL: RosType = RosType {
    name: "control_msgs/GripperCommandActionGoal",
    md5: "aa581f648a35ed681db2ec0bf7a82bea",
};
pub const GRIPPER_COMMAND_RESULT: RosType = RosType {
    name: "control_msgs/GripperCommandActionResult",
    md5: "143702cb2df0f163c5283cedc5efc6b6",
};
pub const POINT_HEAD_GOAL: RosType = RosType {
    name: "control_msgs/PointHeadActionGoal",
    md5: "b53a8323d0ba7b310ba17a2d3a82a6b8",
};
pub const POINT_HEAD_RESULT: RosType = RosType {
    name: "control_msgs/PointHeadActionResult",
    md5: "1eb06eeff08fa7ea874431638cb52332",
};
pub const GOAL_ID: RosType = RosType {
    name: "actionlib_msgs/GoalID",
    md5: "302881f31927c1df708a2dbab0e80ee8",
};
pub const JOINT_STATE: RosType = RosType {
    name: "sensor_msgs/JointState",
    md5: "3066dcd76a6cfaef579bd0f34173e9fd",
};
pub const IMAGE: RosType = RosType {
    name: "sensor_msgs/Image",
    md5: "060021388200f6f0f447d0fcd9c64743",
};
pub const POINT_CLOUD2: RosType = RosType {
    name: "sensor_msgs/PointCloud2",
    md5: "1158d486dd51d683ce2f1be655c3c181",
};
pub const STRING: RosType = RosType {
    name: "std_msgs/String",
    md5: "992ce8a1687cec8c8bd883ec73ca41d1",
};

/// actionlib_msgs/GoalStatus codes.
/// actionlib_msgs/GoalStatus values.
pub mod status {
    pub const PENDING: u8 = 0;
    pub const ACTIVE: u8 = 1;
    pub const PREEMPTED: u8 = 2;
    pub const SUCCEEDED: u8 = 3;
    pub const ABORTED: u8 = 4;
    pub const REJECTED: u8 = 5;
    pub const PREEMPTING: u8 = 6;
    pub const RECALLING: u8 = 7;
    pub const RECALLED: u8 = 8;
    pub const LOST: u8 = 9;

    /// The constant's name, as actionlib_msgs/GoalStatus spells it.
    pub fn name(s: u8) -> &'static str {
        match s {
            PENDING => "PENDING",
            ACTIVE => "ACTIVE",
            PREEMPTED => "PREEMPTED",
            SUCCEEDED => "SUCCEEDED",
            ABORTED => "ABORTED",
            REJECTED => "REJECTED",
            PREEMPTING => "PREEMPTING",
            RECALLING => "RECALLING",
            RECALLED => "RECALLED",
            LOST => "LOST",
            _ => "an unknown status",
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    #[error("{msg}: truncated at byte {at} while reading {field}")]
    Truncated {
        msg: &'static str,
        field: &'static str,
        at: usize,
    },
    #[error("{msg}: {field} is not UTF-8")]
    Utf8 {
        msg: &'static str,
        field: &'static str,
    },
    #[error("{msg}: {extra} bytes left over after the message")]
    Trailing { msg: &'static str, extra: usize },
    #[error("{msg}: {field} has {n} entries, more than the {max} this decoder accepts")]
    TooLong {
        msg: &'static str,
        field: &'static str,
        n: usize,
        max: usize,
    },
    #[error("{msg}: {what}")]
    Inconsistent { msg: &'static str, what: String },
}

#[derive(Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        v.iter().for_each(|x| self.f64(*x));
    }
    /// time: u32 secs, u32 nsecs.
    pub fn time(&mut self, ns: u64) {
        self.u32((ns / 1_000_000_000) as u32);
        self.u32((ns % 1_000_000_000) as u32);
    }
    /// duration: i32 secs, i32 nsecs in [0, 1e9), the nanoseconds rounded and carried into the
    /// seconds (0.9999999999 s is 1 s 0 ns, not 0 s 999999999 ns).
    pub fn duration(&mut self, secs: f64) {
        let ns = (secs * 1e9).round() as i64;
        self.i32(ns.div_euclid(1_000_000_000) as i32);
        self.i32(ns.rem_euclid(1_000_000_000) as i32);
    }
    /// std_msgs/Header.
    pub fn header(&mut self, seq: u32, stamp_ns: u64, frame: &str) {
        self.u32(seq);
        self.time(stamp_ns);
        self.string(frame);
    }
}

/// Arrays longer than this are rejected: no controller message is that long, a corrupt count is.
const MAX_ARRAY: usize = 1 << 20;

pub struct Reader<'a> {
    msg: &'static str,
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub fn new(msg: &'static str, buf: &'a [u8]) -> Self {
        Reader { msg, buf, at: 0 }
    }
    pub fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], DecodeError> {
        if self.buf.len() - self.at < n {
            return Err(DecodeError::Truncated {
                msg: self.msg,
                field,
                at: self.at,
            });
        }
        let s = &self.buf[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    pub fn u8(&mut self, f: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take(1, f)?[0])
    }
    pub fn u32(&mut self, f: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(
            self.take(4, f)?.try_into().expect("4 bytes"),
        ))
    }
    pub fn i32(&mut self, f: &'static str) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(
            self.take(4, f)?.try_into().expect("4 bytes"),
        ))
    }
    pub fn f64(&mut self, f: &'static str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(
            self.take(8, f)?.try_into().expect("8 bytes"),
        ))
    }
    fn count(&mut self, f: &'static str) -> Result<usize, DecodeError> {
        let n = self.u32(f)? as usize;
        if n > MAX_ARRAY {
            return Err(DecodeError::TooLong {
                msg: self.msg,
                field: f,
                n,
                max: MAX_ARRAY,
            });
        }
        Ok(n)
    }
    pub fn string(&mut self, f: &'static str) -> Result<String, DecodeError> {
        let n = self.count(f)?;
        let b = self.take(n, f)?;
        String::from_utf8(b.to_vec()).map_err(|_| DecodeError::Utf8 {
            msg: self.msg,
            field: f,
        })
    }
    pub fn f64s(&mut self, f: &'static str) -> Result<Vec<f64>, DecodeError> {
        let n = self.count(f)?;
        (0..n).map(|_| self.f64(f)).collect()
    }
    pub fn time(&mut self, f: &'static str) -> Result<u64, DecodeError> {
        let s = self.u32(f)? as u64;
        let n = self.u32(f)? as u64;
        Ok(s * 1_000_000_000 + n)
    }
    pub fn duration(&mut self, f: &'static str) -> Result<f64, DecodeError> {
        let s = self.i32(f)? as f64;
        let n = self.i32(f)? as f64;
        Ok(s + n * 1e-9)
    }
    pub fn header(&mut self, f: &'static str) -> Result<(u32, u64, String), DecodeError> {
        Ok((self.u32(f)?, self.time(f)?, self.string(f)?))
    }
    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.at
    }
    pub fn finish(self) -> Result<(), DecodeError> {
        let extra = self.buf.len() - self.at;
        if extra == 0 {
            Ok(())
        } else {
            Err(DecodeError::Trailing {
                msg: self.msg,
                extra,
            })
        }
    }
}

/// The stamp of a message that starts with a std_msgs/Header (Image, PointCloud2, JointState),
/// read without decoding the rest: a camera frame's time of capture, where its bytes are megabytes.
/// `msg` names the message in the error.
pub fn header_stamp(msg: &'static str, b: &[u8]) -> Result<u64, DecodeError> {
    let mut r = Reader::new(msg, b);
    r.u32("header.seq")?;
    r.time("header.stamp")
}

/// Rewrites the stamp of an encoded message that starts with a std_msgs/Header (a stand-in camera
/// re-sends one encoded frame with each capture's time). False if `b` is too short to hold one.
pub fn set_header_stamp(b: &mut [u8], stamp_ns: u64) -> bool {
    if b.len() < 12 {
        return false;
    }
    let mut w = Writer(Vec::with_capacity(8));
    w.time(stamp_ns);
    b[4..12].copy_from_slice(&w.0);
    true
}

/// An actionlib goal's identity (actionlib_msgs/GoalID).
#[derive(Clone, Debug, PartialEq)]
pub struct GoalId {
    pub stamp_ns: u64,
    pub id: String,
}

/// actionlib_msgs/GoalID: what a cancel carries (stamp 0 and an empty id: every goal).
pub fn encode_goal_id(goal: &GoalId) -> Vec<u8> {
    let mut w = Writer::default();
    w.time(goal.stamp_ns);
    w.string(&goal.id);
    w.0
}

pub fn decode_goal_id(b: &[u8]) -> Result<GoalId, DecodeError> {
    let mut r = Reader::new(GOAL_ID.name, b);
    let goal = GoalId {
        stamp_ns: r.time("stamp")?,
        id: r.string("id")?,
    };
    r.finish()?;
    Ok(goal)
}

/// control_msgs/FollowJointTrajectoryActionGoal (no tolerances: the controller's defaults apply).
pub fn encode_trajectory_goal(goal: &GoalId, t: &JointTrajectory) -> Vec<u8> {
    let mut w = Writer::default();
    w.header(0, goal.stamp_ns, "");
    w.time(goal.stamp_ns);
    w.string(&goal.id);
    // goal.trajectory
    w.header(0, 0, ""); // stamp 0: start now
    w.u32(t.joint_names.len() as u32);
    t.joint_names.iter().for_each(|n| w.string(n));
    w.u32(t.points.len() as u32);
    for p in &t.points {
        w.f64s(&p.positions);
        w.f64s(&p.velocities);
        w.f64s(&p.accelerations);
        w.f64s(&[]); // effort
        w.duration(p.time_from_start);
    }
    w.u32(0); // path_tolerance
    w.u32(0); // goal_tolerance
    w.duration(0.0); // goal_time_tolerance
    w.0
}

pub fn decode_trajectory_goal(b: &[u8]) -> Result<(GoalId, JointTrajectory), DecodeError> {
    let mut r = Reader::new(FOLLOW_JOINT_TRAJECTORY_GOAL.name, b);
    r.header("header")?;
    let goal = GoalId {
        stamp_ns: r.time("goal_id.stamp")?,
        id: r.string("goal_id.id")?,
    };
    r.header("goal.trajectory.header")?;
    let n = r.count("goal.trajectory.joint_names")?;
    let joint_names = (0..n)
        .map(|_| r.string("goal.trajectory.joint_names"))
        .collect::<Result<_, _>>()?;
    let np = r.count("goal.trajectory.points")?;
    // Reserved only for points the bytes left can hold (24 bytes is the smallest: four empty
    // arrays and a duration), so a corrupt count cannot make a tiny message allocate.
    let mut points = Vec::with_capacity(np.min(r.remaining() / 24));
    for _ in 0..np {
        let positions = r.f64s("points.positions")?;
        let velocities = r.f64s("points.velocities")?;
        let accelerations = r.f64s("points.accelerations")?;
        r.f64s("points.effort")?;
        let time_from_start = r.duration("points.time_from_start")?;
        points.push(TrajectoryPoint {
            positions,
            velocities,
            accelerations,
            time_from_start,
        });
    }
    for field in ["goal.path_tolerance", "goal.goal_tolerance"] {
        let n = r.count(field)?;
        for _ in 0..n {
            r.string(field)?;
            r.f64(field)?;
            r.f64(field)?;
            r.f64(field)?;
        }
    }
    r.duration("goal.goal_time_tolerance")?;
    r.finish()?;
    Ok((
        goal,
        JointTrajectory {
            joint_names,
            points,
        },
    ))
}

/// The status part every action result carries, plus the result's own error code and text.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionOutcome {
    pub goal: GoalId,
    pub status: u8,
    pub text: String,
    pub error_code: i32,
}

impl ActionOutcome {
    pub fn succeeded(&self) -> bool {
        self.status == status::SUCCEEDED && self.error_code == 0
    }
}

fn write_status(w: &mut Writer, o: &ActionOutcome) {
    w.header(0, o.goal.stamp_ns, "");
    w.time(o.goal.stamp_ns);
    w.string(&o.goal.id);
    w.u8(o.status);
    w.string(&o.text);
}

fn read_status(r: &mut Reader) -> Result<(GoalId, u8, String), DecodeError> {
    r.header("header")?;
    let goal = GoalId {
        stamp_ns: r.time("status.goal_id.stamp")?,
        id: r.string("status.goal_id.id")?,
    };
    Ok((goal, r.u8("status.status")?, r.string("status.text")?))
}

/// control_msgs/FollowJointTrajectoryActionResult.
pub fn encode_trajectory_result(o: &ActionOutcome) -> Vec<u8> {
    let mut w = Writer::default();
    write_status(&mut w, o);
    w.i32(o.error_code);
    w.string(if o.error_code == 0 { "" } else { &o.text });
    w.0
}

pub fn decode_trajectory_result(b: &[u8]) -> Result<ActionOutcome, DecodeError> {
    let mut r = Reader::new(FOLLOW_JOINT_TRAJECTORY_RESULT.name, b);
    let (goal, status, text) = read_status(&mut r)?;
    let error_code = r.i32("result.error_code")?;
    r.string("result.error_string")?;
    r.finish()?;
    Ok(ActionOutcome {
        goal,
        status,
        text,
        error_code,
    })
}

/// control_msgs/GripperCommandActionGoal.
pub fn encode_gripper_goal(goal: &GoalId, position: f64, max_effort: f64) -> Vec<u8> {
    let mut w = Writer::default();
    w.header(0, goal.stamp_ns, "");
    w.time(goal.stamp_ns);
    w.string(&goal.id);
    w.f64(position);
    w.f64(max_effort);
    w.0
}

pub fn decode_gripper_goal(b: &[u8]) -> Result<(GoalId, f64, f64), DecodeError> {
    let mut r = Reader::new(GRIPPER_COMMAND_GOAL.name, b);
    r.header("header")?;
    let goal = GoalId {
        stamp_ns: r.time("goal_id.stamp")?,
        id: r.string("goal_id.id")?,
    };
    let p = r.f64("goal.command.position")?;
    let e = r.f64("goal.command.max_effort")?;
    r.finish()?;
    Ok((goal, p, e))
}

/// What control_msgs/GripperCommandResult reports besides the status.
#[derive(
    Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
pub struct GripperState {
    /// Finger opening at the end, metres.
    pub position: f64,
    pub effort: f64,
    /// The fingers stopped on something before the goal: the Fetch's answer to a close on an object.
    pub stalled: bool,
    pub reached_goal: bool,
}

impl GripperState {
    /// Openings below this after a close mean the fingers met nothing (the Fetch closes to ~0).
    pub const EMPTY_BELOW: f64 = 0.005;

    /// After a close: whether the fingers hold something. The Fetch's controller answers a close
    /// on an object with SUCCEEDED, stalled, not reached; an empty close reaches (about) zero.
    pub fn holds_something(&self) -> bool {
        self.stalled || self.position >= Self::EMPTY_BELOW
    }
}

/// control_msgs/GripperCommandActionResult: position, effort, stalled, reached_goal after the status.
pub fn encode_gripper_result(o: &ActionOutcome, g: &GripperState) -> Vec<u8> {
    let mut w = Writer::default();
    write_status(&mut w, o);
    w.f64(g.position);
    w.f64(g.effort);
    w.u8(g.stalled as u8);
    w.u8(g.reached_goal as u8);
    w.0
}

/// The result's status, and the gripper's state. `reached_goal = false` is not an error: a close
/// that stops on an object never reaches its goal position.
pub fn decode_gripper_result(b: &[u8]) -> Result<(ActionOutcome, GripperState), DecodeError> {
    let mut r = Reader::new(GRIPPER_COMMAND_RESULT.name, b);
    let (goal, status, text) = read_status(&mut r)?;
    let position = r.f64("result.position")?;
    let effort = r.f64("result.effort")?;
    let stalled = r.u8("result.stalled")? != 0;
    let reached_goal = r.u8("result.reached_goal")? != 0;
    r.finish()?;
    Ok((
        ActionOutcome {
            goal,
            status,
            text,
            error_code: 0,
        },
        GripperState {
            position,
            effort,
            stalled,
            reached_goal,
        },
    ))
}

/// std_msgs/String (speech out, answers in).
pub fn encode_string(s: &str) -> Vec<u8> {
    let mut w = Writer::default();
    w.string(s);
    w.0
}

pub fn decode_string(b: &[u8]) -> Result<String, DecodeError> {
    let mut r = Reader::new(STRING.name, b);
    let s = r.string("data")?;
    r.finish()?;
    Ok(s)
}

/// sensor_msgs/JointState.
#[derive(Clone, Debug, PartialEq)]
pub struct JointState {
    pub stamp_ns: u64,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
}

pub fn encode_joint_state(s: &JointState) -> Vec<u8> {
    let mut w = Writer::default();
    w.header(0, s.stamp_ns, "");
    w.u32(s.name.len() as u32);
    s.name.iter().for_each(|n| w.string(n));
    w.f64s(&s.position);
    w.f64s(&s.velocity);
    w.f64s(&[]);
    w.0
}

pub fn decode_joint_state(b: &[u8]) -> Result<JointState, DecodeError> {
    let mut r = Reader::new(JOINT_STATE.name, b);
    let (_, stamp_ns, _) = r.header("header")?;
    let n = r.count("name")?;
    let name = (0..n).map(|_| r.string("name")).collect::<Result<_, _>>()?;
    let position = r.f64s("position")?;
    let velocity = r.f64s("velocity")?;
    r.f64s("effort")?;
    r.finish()?;
    Ok(JointState {
        stamp_ns,
        name,
        position,
        velocity,
    })
}

/// A camera image (sensor_msgs/Image); `data` is `height` rows of `step` bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub seq: u32,
    pub stamp_ns: u64,
    pub frame_id: String,
    pub height: u32,
    pub width: u32,
    /// "rgb8", "bgr8", "rgba8", "bgra8", "mono8", ...
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    pub data: Vec<u8>,
}

/// The largest image accepted (a 4K RGBA frame is 33 MB).
const MAX_IMAGE_BYTES: usize = 64 << 20;

pub fn encode_image(im: &Image) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(im.data.len() + 64));
    w.header(im.seq, im.stamp_ns, &im.frame_id);
    w.u32(im.height);
    w.u32(im.width);
    w.string(&im.encoding);
    w.u8(im.is_bigendian);
    w.u32(im.step);
    w.u32(im.data.len() as u32);
    w.0.extend_from_slice(&im.data);
    w.0
}

pub fn decode_image(b: &[u8]) -> Result<Image, DecodeError> {
    let mut r = Reader::new(IMAGE.name, b);
    let (seq, stamp_ns, frame_id) = r.header("header")?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let encoding = r.string("encoding")?;
    let is_bigendian = r.u8("is_bigendian")?;
    let step = r.u32("step")?;
    let n = r.u32("data")? as usize;
    if n > MAX_IMAGE_BYTES {
        return Err(DecodeError::TooLong {
            msg: IMAGE.name,
            field: "data",
            n,
            max: MAX_IMAGE_BYTES,
        });
    }
    let data = r.take(n, "data")?.to_vec();
    r.finish()?;
    if data.len() as u64 != height as u64 * step as u64 {
        return Err(DecodeError::Inconsistent {
            msg: IMAGE.name,
            what: format!(
                "data holds {} bytes, height {height} x step {step} needs {}",
                data.len(),
                height as u64 * step as u64
            ),
        });
    }
    Ok(Image {
        seq,
        stamp_ns,
        frame_id,
        height,
        width,
        encoding,
        is_bigendian,
        step,
        data,
    })
}

/// An organised point cloud's xyz (sensor_msgs/PointCloud2 with float32 x, y, z fields), row-major,
/// NaN where the sensor saw nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloud {
    pub stamp_ns: u64,
    pub frame_id: String,
    pub height: u32,
    pub width: u32,
    pub points: Vec<[f32; 3]>,
}

const FLOAT32: u8 = 7;

pub fn decode_point_cloud(b: &[u8]) -> Result<PointCloud, DecodeError> {
    let msg = POINT_CLOUD2.name;
    let mut r = Reader::new(msg, b);
    let (_, stamp_ns, frame_id) = r.header("header")?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let nfields = r.count("fields")?;
    let mut offsets: [Option<usize>; 3] = [None; 3];
    for _ in 0..nfields {
        let name = r.string("fields.name")?;
        let offset = r.u32("fields.offset")? as usize;
        let datatype = r.u8("fields.datatype")?;
        let _count = r.u32("fields.count")?;
        if let Some(i) = ["x", "y", "z"].iter().position(|n| *n == name) {
            if datatype != FLOAT32 {
                return Err(DecodeError::Inconsistent {
                    msg,
                    what: format!("field {name} has datatype {datatype}, not FLOAT32 (7)"),
                });
            }
            offsets[i] = Some(offset);
        }
    }
    let big = r.u8("is_bigendian")?;
    let point_step = r.u32("point_step")? as usize;
    let row_step = r.u32("row_step")? as usize;
    let n = r.u32("data")? as usize;
    if n > MAX_IMAGE_BYTES {
        return Err(DecodeError::TooLong {
            msg,
            field: "data",
            n,
            max: MAX_IMAGE_BYTES,
        });
    }
    let data = r.take(n, "data")?;
    r.u8("is_dense")?;
    r.finish()?;
    let [Some(ox), Some(oy), Some(oz)] = offsets else {
        return Err(DecodeError::Inconsistent {
            msg,
            what: "no x, y and z fields".into(),
        });
    };
    if big != 0 {
        return Err(DecodeError::Inconsistent {
            msg,
            what: "big-endian clouds are not supported".into(),
        });
    }
    let (h, w) = (height as usize, width as usize);
    // The bytes the points occupy; none for an empty cloud (0 rows or 0 columns), whatever its
    // steps. In u128: the product of two u32 fields and their sum may not fit a usize.
    let needed = if h == 0 || w == 0 {
        0
    } else {
        (h as u128 - 1) * row_step as u128 + w as u128 * point_step as u128
    };
    if ox.max(oy).max(oz) + 4 > point_step
        || (w as u128) * (point_step as u128) > row_step as u128
        || (data.len() as u128) < needed
    {
        return Err(DecodeError::Inconsistent {
            msg,
            what: format!("{h}x{w} points of {point_step} bytes, rows of {row_step}: {} data bytes cannot hold them", data.len()),
        });
    }
    let f = |at: usize| f32::from_le_bytes(data[at..at + 4].try_into().expect("4 bytes"));
    let mut points = Vec::with_capacity(h * w);
    for y in 0..h {
        for x in 0..w {
            let p = y * row_step + x * point_step;
            points.push([f(p + ox), f(p + oy), f(p + oz)]);
        }
    }
    Ok(PointCloud {
        stamp_ns,
        frame_id,
        height,
        width,
        points,
    })
}

/// Encodes an organised xyz cloud (x, y, z float32 at offsets 0, 4, 8; 16-byte points).
pub fn encode_point_cloud(c: &PointCloud) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(c.points.len() * 16 + 128));
    w.header(0, c.stamp_ns, &c.frame_id);
    w.u32(c.height);
    w.u32(c.width);
    w.u32(3);
    for (i, n) in ["x", "y", "z"].iter().enumerate() {
        w.string(n);
        w.u32(4 * i as u32);
        w.u8(FLOAT32);
        w.u32(1);
    }
    w.u8(0);
    w.u32(16);
    w.u32(16 * c.width);
    w.u32(16 * c.points.len() as u32);
    for p in &c.points {
        for v in p {
            w.0.extend(v.to_le_bytes());
        }
        w.0.extend([0u8; 4]);
    }
    w.u8(0);
    w.0
}

impl PointCloud {
    /// The finite points of an organised cloud behind `bbox` (cloud pixels, clamped to the cloud);
    /// none for an unorganised cloud or a box that is not finite.
    pub fn points_in(&self, bbox: [f64; 4]) -> impl Iterator<Item = [f32; 3]> + '_ {
        let (w, h) = (self.width as i64, self.height as i64);
        let ok = self.points.len() as i64 == w * h && bbox.iter().all(|v| v.is_finite());
        let (x0, x1, y0, y1) = if ok {
            (
                (bbox[0].floor() as i64).clamp(0, w),
                (bbox[2].ceil() as i64).clamp(0, w),
                (bbox[1].floor() as i64).clamp(0, h),
                (bbox[3].ceil() as i64).clamp(0, h),
            )
        } else {
            (0, 0, 0, 0)
        };
        (y0..y1)
            .flat_map(move |y| (x0..x1).map(move |x| self.points[(y * w + x) as usize]))
            .filter(|p| p.iter().all(|v| v.is_finite()))
    }

    /// The median of the valid points inside an image box (pixels of the organised cloud, which is
    /// registered to the colour image): where a grasp or a pointing gesture aims for that object.
    pub fn box_centre(&self, bbox: [f64; 4]) -> Option<[f64; 3]> {
        let mut axes: [Vec<f32>; 3] = Default::default();
        for p in self.points_in(bbox) {
            for k in 0..3 {
                axes[k].push(p[k]);
            }
        }
        if axes[0].is_empty() {
            return None;
        }
        let med = |v: &mut Vec<f32>| {
            v.sort_by(|a, b| a.total_cmp(b));
            v[v.len() / 2] as f64
        };
        Some([med(&mut axes[0]), med(&mut axes[1]), med(&mut axes[2])])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_cloud_decodes_whatever_its_steps_and_round_trips() {
        // Found by the `ros1` fuzz target: 0 rows of 2 points decoded, and its re-encoding (no data
        // bytes) was refused for lacking a row the cloud does not have.
        for (height, width) in [(0, 2), (3, 0), (0, 0)] {
            let c = PointCloud {
                stamp_ns: 9,
                frame_id: "base_link".into(),
                height,
                width,
                points: vec![],
            };
            let bytes = encode_point_cloud(&c);
            assert_eq!(decode_point_cloud(&bytes).unwrap(), c, "{height}x{width}");
        }
    }

    #[test]
    fn point_clouds_round_trip_and_give_box_centres() {
        let mut points = vec![[f32::NAN; 3]; 4 * 3];
        for (y, x) in [(1, 1), (1, 2), (2, 1)] {
            points[y * 4 + x] = [0.7, -0.1 * x as f32, 0.8 + 0.01 * y as f32];
        }
        let c = PointCloud {
            stamp_ns: 42,
            frame_id: "head_camera_rgb_optical_frame".into(),
            height: 3,
            width: 4,
            points,
        };
        let b = encode_point_cloud(&c);
        let d = decode_point_cloud(&b).unwrap();
        assert_eq!((d.height, d.width, d.stamp_ns), (3, 4, 42));
        assert!(d.points[0][0].is_nan() && d.points[5] == [0.7, -0.1, 0.81]);
        let m = d.box_centre([0.0, 0.0, 4.0, 3.0]).unwrap();
        assert!(
            (m[0] - 0.7).abs() < 1e-6 && (m[1] + 0.1).abs() < 1e-6 && (m[2] - 0.81).abs() < 1e-6,
            "{m:?}"
        );
        assert_eq!(d.box_centre([3.0, 0.0, 4.0, 1.0]), None);
        let e = decode_point_cloud(&b[..b.len() - 20])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sensor_msgs/PointCloud2: truncated"), "{e}");
    }

    #[test]
    fn a_header_stamp_is_read_and_rewritten_in_place() {
        let im = Image {
            seq: 7,
            stamp_ns: 1_765_000_000_123_456_789,
            frame_id: "head_camera_rgb_optical_frame".into(),
            height: 1,
            width: 1,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 3,
            data: vec![1, 2, 3],
        };
        let mut b = encode_image(&im);
        assert_eq!(header_stamp(IMAGE.name, &b).unwrap(), im.stamp_ns);
        assert!(set_header_stamp(&mut b, 1_765_000_001_000_000_001));
        let back = decode_image(&b).unwrap();
        assert_eq!(back.stamp_ns, 1_765_000_001_000_000_001);
        assert_eq!(
            Image {
                stamp_ns: im.stamp_ns,
                ..back
            },
            im
        );
        assert!(matches!(
            header_stamp(IMAGE.name, &b[..10]),
            Err(DecodeError::Truncated {
                field: "header.stamp",
                ..
            })
        ));
        assert!(!set_header_stamp(&mut [0u8; 11], 1));
    }

    #[test]
    fn images_round_trip_and_damage_is_named() {
        let im = Image {
            seq: 7,
            stamp_ns: 1_500_000_123,
            frame_id: "head_camera_rgb_optical_frame".into(),
            height: 2,
            width: 3,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 9,
            data: (0..18).collect(),
        };
        let b = encode_image(&im);
        assert_eq!(decode_image(&b).unwrap(), im);
        let e = decode_image(&b[..b.len() - 1]).unwrap_err().to_string();
        assert!(
            e.contains("sensor_msgs/Image: truncated") && e.contains("data"),
            "{e}"
        );
        let mut bad = im.clone();
        bad.step = 10;
        let e = decode_image(&encode_image(&bad)).unwrap_err().to_string();
        assert!(e.contains("height 2 x step 10 needs 20"), "{e}");
    }

    fn traj() -> JointTrajectory {
        JointTrajectory {
            joint_names: vec!["shoulder_pan_joint".into(), "elbow_flex_joint".into()],
            points: vec![
                TrajectoryPoint {
                    positions: vec![0.0, 1.0],
                    velocities: vec![0.0, 0.0],
                    accelerations: vec![0.0, 0.0],
                    time_from_start: 0.0,
                },
                TrajectoryPoint {
                    positions: vec![0.5, 1.25],
                    velocities: vec![0.1, -0.2],
                    accelerations: vec![0.0, 0.3],
                    time_from_start: 1.5,
                },
            ],
        }
    }

    #[test]
    fn trajectory_goal_round_trips_with_the_ros_layout() {
        let g = GoalId {
            stamp_ns: 5_000_000_123,
            id: "g1".into(),
        };
        let b = encode_trajectory_goal(&g, &traj());
        // Header: seq 0, stamp (5, 123), frame "" -> the first 16 bytes.
        assert_eq!(
            &b[..16],
            &[0, 0, 0, 0, 5, 0, 0, 0, 123, 0, 0, 0, 0, 0, 0, 0]
        );
        let (g2, t2) = decode_trajectory_goal(&b).unwrap();
        assert_eq!(g2, g);
        assert_eq!(t2, traj());
    }

    #[test]
    fn truncated_and_padded_messages_are_named() {
        let b = encode_trajectory_goal(
            &GoalId {
                stamp_ns: 1,
                id: "x".into(),
            },
            &traj(),
        );
        let e = decode_trajectory_goal(&b[..b.len() - 3]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("control_msgs/FollowJointTrajectoryActionGoal: truncated"),
            "{e}"
        );
        let mut padded = b.clone();
        padded.push(0);
        assert!(matches!(
            decode_trajectory_goal(&padded),
            Err(DecodeError::Trailing { extra: 1, .. })
        ));
        // A corrupt array count is refused before anything is allocated.
        let mut bad = encode_string("hi");
        bad[..4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            decode_string(&bad),
            Err(DecodeError::TooLong { .. })
        ));
    }

    /// A GripperCommandActionResult as the Fetch's gripper controller sends it after closing on an
    /// object, laid out by hand from the message definitions (Header, GoalStatus, then
    /// GripperCommandResult: float64 position, float64 effort, bool stalled, bool reached_goal).
    #[test]
    fn a_close_that_stalls_on_an_object_is_a_grasp_not_an_error() {
        let mut b = vec![];
        b.extend(1u32.to_le_bytes()); // header.seq
        b.extend(1_700_000_000u32.to_le_bytes()); // header.stamp.secs
        b.extend(5u32.to_le_bytes()); // header.stamp.nsecs
        b.extend(0u32.to_le_bytes()); // header.frame_id ""
        b.extend(1_700_000_000u32.to_le_bytes()); // status.goal_id.stamp
        b.extend(0u32.to_le_bytes());
        b.extend(3u32.to_le_bytes()); // status.goal_id.id "g-7"
        b.extend(b"g-7");
        b.push(3); // status.status SUCCEEDED
        b.extend(0u32.to_le_bytes()); // status.text ""
        b.extend(0.041f64.to_le_bytes()); // result.position
        b.extend(60.0f64.to_le_bytes()); // result.effort
        b.push(1); // stalled
        b.push(0); // reached_goal
        let (o, g) = decode_gripper_result(&b).unwrap();
        assert!(o.succeeded(), "{o:?}");
        assert_eq!(o.goal.id, "g-7");
        assert_eq!(
            g,
            GripperState {
                position: 0.041,
                effort: 60.0,
                stalled: true,
                reached_goal: false
            }
        );
        assert!(g.holds_something());
        let empty = GripperState {
            position: 0.001,
            effort: 0.0,
            stalled: false,
            reached_goal: true,
        };
        assert!(!empty.holds_something());
    }

    #[test]
    fn results_gripper_and_joint_states_round_trip() {
        let o = ActionOutcome {
            goal: GoalId {
                stamp_ns: 7,
                id: "a".into(),
            },
            status: status::SUCCEEDED,
            text: String::new(),
            error_code: 0,
        };
        assert_eq!(
            decode_trajectory_result(&encode_trajectory_result(&o)).unwrap(),
            o
        );
        let held = GripperState {
            position: 0.02,
            effort: 35.0,
            stalled: true,
            reached_goal: false,
        };
        let (o2, g) = decode_gripper_result(&encode_gripper_result(&o, &held)).unwrap();
        assert_eq!((o2, g), (o.clone(), held));
        let (g, p, e) = decode_gripper_goal(&encode_gripper_goal(&o.goal, 0.115, 100.0)).unwrap();
        assert_eq!((g, p, e), (o.goal.clone(), 0.115, 100.0));
        let js = JointState {
            stamp_ns: 9,
            name: vec!["a".into()],
            position: vec![1.0],
            velocity: vec![0.5],
        };
        assert_eq!(decode_joint_state(&encode_joint_state(&js)).unwrap(), js);
        assert_eq!(
            decode_string(&encode_string("Do you mean the red cup?")).unwrap(),
            "Do you mean the red cup?"
        );
    }
}
