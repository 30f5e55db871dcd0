//! The ROS 1 codecs against an independent ROS 1 implementation: rosbags (PyPI) serialised each
//! message and derived each type's MD5 sum from its .msg definition (tools/golden/ros1_golden.py,
//! output in data/ros1_golden.json). Each golden message decodes to the values it was made from,
//! and the codec encodes those values to the same bytes.

use invigorate_msg::{JointTrajectory, TrajectoryPoint};
use invigorate_transport::ros1::{self, ActionOutcome, GoalId, GripperState, RosType};
use serde_json::Value;

const GOLDEN: &str = include_str!("data/ros1_golden.json");

fn messages() -> Vec<Value> {
    let v: Value = serde_json::from_str(GOLDEN).expect("golden file parses");
    v["messages"].as_array().expect("messages").clone()
}

fn golden(name: &str) -> (Vec<u8>, Value) {
    let m = messages()
        .into_iter()
        .find(|m| m["name"] == name)
        .unwrap_or_else(|| panic!("{name} in the golden file"));
    let hex = m["hex"].as_str().expect("hex");
    let bytes = (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect();
    (bytes, m["values"].clone())
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect()
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

fn stamp(v: &Value) -> u64 {
    v["stamp_ns"].as_u64().unwrap()
}

#[test]
fn md5_sums_are_the_ones_rosbags_derives_from_the_definitions() {
    let ours: [RosType; 11] = [
        ros1::JOINT_STATE,
        ros1::IMAGE,
        ros1::POINT_CLOUD2,
        ros1::STRING,
        ros1::GOAL_ID,
        ros1::FOLLOW_JOINT_TRAJECTORY_GOAL,
        ros1::FOLLOW_JOINT_TRAJECTORY_RESULT,
        ros1::GRIPPER_COMMAND_GOAL,
        ros1::GRIPPER_COMMAND_RESULT,
        ros1::POINT_HEAD_GOAL,
        ros1::POINT_HEAD_RESULT,
    ];
    let golden = messages();
    for t in ours {
        let m = golden
            .iter()
            .find(|m| m["type"] == t.name)
            .unwrap_or_else(|| panic!("{} in the golden file", t.name));
        assert_eq!(m["md5"], t.md5, "{}", t.name);
    }
}

#[test]
fn joint_state() {
    let (bytes, v) = golden("joint_state");
    let js = ros1::JointState {
        stamp_ns: stamp(&v),
        name: strings(&v["name"]),
        position: f64s(&v["position"]),
        velocity: f64s(&v["velocity"]),
    };
    assert_eq!(ros1::decode_joint_state(&bytes).unwrap(), js);
    assert_eq!(ros1::encode_joint_state(&js), bytes);
}

#[test]
fn image() {
    let (bytes, v) = golden("image");
    let im = ros1::Image {
        seq: v["seq"].as_u64().unwrap() as u32,
        stamp_ns: stamp(&v),
        frame_id: v["frame_id"].as_str().unwrap().into(),
        height: v["height"].as_u64().unwrap() as u32,
        width: v["width"].as_u64().unwrap() as u32,
        encoding: v["encoding"].as_str().unwrap().into(),
        is_bigendian: 0,
        step: v["step"].as_u64().unwrap() as u32,
        data: v["data"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as u8)
            .collect(),
    };
    assert_eq!(ros1::decode_image(&bytes).unwrap(), im);
    assert_eq!(ros1::encode_image(&im), bytes);
}

fn cloud(v: &Value) -> ros1::PointCloud {
    ros1::PointCloud {
        stamp_ns: stamp(v),
        frame_id: v["frame_id"].as_str().unwrap().into(),
        height: v["height"].as_u64().unwrap() as u32,
        width: v["width"].as_u64().unwrap() as u32,
        points: v["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let p = f64s(p);
                [p[0] as f32, p[1] as f32, p[2] as f32]
            })
            .collect(),
    }
}

fn same_points(a: &[[f32; 3]], b: &[[f32; 3]]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(p, q)| {
            p.iter()
                .zip(q)
                .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
        })
}

#[test]
fn point_cloud_as_the_codec_writes_it() {
    let (bytes, v) = golden("point_cloud");
    let c = cloud(&v);
    let got = ros1::decode_point_cloud(&bytes).unwrap();
    assert!(same_points(&got.points, &c.points), "{:?}", got.points);
    assert_eq!(
        (got.stamp_ns, &got.frame_id, got.height, got.width),
        (c.stamp_ns, &c.frame_id, c.height, c.width)
    );
    assert_eq!(ros1::encode_point_cloud(&c), bytes);
}

/// The Fetch's registered cloud: x, y, z and a packed rgb in 32-byte points.
#[test]
fn point_cloud_as_the_fetch_sends_it() {
    let (bytes, v) = golden("point_cloud_fetch");
    let c = cloud(&v);
    let got = ros1::decode_point_cloud(&bytes).unwrap();
    assert!(same_points(&got.points, &c.points), "{:?}", got.points);
    assert_eq!(got.frame_id, "head_camera_rgb_optical_frame");
}

#[test]
fn string() {
    let (bytes, v) = golden("string");
    let text = v["data"].as_str().unwrap();
    assert_eq!(ros1::decode_string(&bytes).unwrap(), text);
    assert_eq!(ros1::encode_string(text), bytes);
}

fn goal(v: &Value) -> GoalId {
    GoalId {
        stamp_ns: stamp(v),
        id: v["id"].as_str().unwrap().into(),
    }
}

#[test]
fn goal_id() {
    let (bytes, v) = golden("goal_id");
    assert_eq!(ros1::decode_goal_id(&bytes).unwrap(), goal(&v));
    assert_eq!(ros1::encode_goal_id(&goal(&v)), bytes);
}

/// Two points, the second 1.999999999 s in: durations keep their nanoseconds.
#[test]
fn trajectory_goal() {
    let (bytes, v) = golden("trajectory_goal");
    let t = JointTrajectory {
        joint_names: strings(&v["joint_names"]),
        points: v["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| TrajectoryPoint {
                positions: f64s(&p["positions"]),
                velocities: f64s(&p["velocities"]),
                accelerations: f64s(&p["accelerations"]),
                time_from_start: p["time_from_start_ns"].as_u64().unwrap() as f64 / 1e9,
            })
            .collect(),
    };
    let (g, got) = ros1::decode_trajectory_goal(&bytes).unwrap();
    assert_eq!(g, goal(&v));
    assert_eq!(got, t);
    assert_eq!(ros1::encode_trajectory_goal(&goal(&v), &t), bytes);
}

#[test]
fn trajectory_result_aborted_with_its_error() {
    let (bytes, v) = golden("trajectory_result");
    let o = ActionOutcome {
        goal: goal(&v),
        status: v["status"].as_u64().unwrap() as u8,
        text: v["text"].as_str().unwrap().into(),
        error_code: v["error_code"].as_i64().unwrap() as i32,
    };
    let got = ros1::decode_trajectory_result(&bytes).unwrap();
    assert_eq!(got, o);
    assert!(!got.succeeded());
    assert_eq!(ros1::encode_trajectory_result(&o), bytes);
}

#[test]
fn gripper_goal() {
    let (bytes, v) = golden("gripper_goal");
    let (p, e) = (
        v["position"].as_f64().unwrap(),
        v["max_effort"].as_f64().unwrap(),
    );
    assert_eq!(ros1::decode_gripper_goal(&bytes).unwrap(), (goal(&v), p, e));
    assert_eq!(ros1::encode_gripper_goal(&goal(&v), p, e), bytes);
}

/// A close that stalls on an object: SUCCEEDED, stalled, not reached. The fingers hold it.
#[test]
fn gripper_result_of_a_stalled_close() {
    let (bytes, v) = golden("gripper_result");
    let o = ActionOutcome {
        goal: goal(&v),
        status: v["status"].as_u64().unwrap() as u8,
        text: String::new(),
        error_code: 0,
    };
    let g = GripperState {
        position: v["position"].as_f64().unwrap(),
        effort: v["effort"].as_f64().unwrap(),
        stalled: v["stalled"].as_bool().unwrap(),
        reached_goal: v["reached_goal"].as_bool().unwrap(),
    };
    let (got_o, got_g) = ros1::decode_gripper_result(&bytes).unwrap();
    assert_eq!((&got_o, got_g), (&o, g));
    assert!(got_o.succeeded() && got_g.holds_something());
    assert_eq!(ros1::encode_gripper_result(&o, &g), bytes);
}

#[test]
fn durations_carry_rounded_nanoseconds_into_the_seconds() {
    let mut w = ros1::Writer::default();
    w.duration(0.9999999999);
    w.duration(2.5);
    let words: Vec<i32> =
        w.0.chunks(4)
            .map(|c| i32::from_le_bytes(c.try_into().unwrap()))
            .collect();
    assert_eq!(words, [1, 0, 2, 500_000_000]);
}
