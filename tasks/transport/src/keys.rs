//! Key expressions for everything that crosses the appliance boundary.
//!
//! Controller traffic uses zenoh-bridge-ros1's scheme, so a stock (ROS 1) Fetch is reached through
//! the bridge with no extra code. Every released bridge (0.10.x up to 1.0.0-rc) relays a topic on
//! `{hex(ros type)}/{md5}/{topic}`; the bridge's main branch, run with its `bridge_namespace` setting,
//! puts the namespace between md5 and topic: `{hex(ros type)}/{md5}/{namespace}/{topic}`. An empty
//! `namespace` here means the released scheme. The appliance's own streams live under `invigorate/`.

use crate::ros1::{self, RosType};

fn hex(s: &str) -> String {
    s.bytes().map(|b| format!("{b:02x}")).collect()
}

/// The key the bridge uses for a ROS topic of type `ty`: the released scheme when `namespace` is
/// empty, the namespaced one otherwise.
pub fn ros_key(ty: RosType, namespace: &str, topic: &str) -> String {
    let topic = topic.trim_matches('/');
    match namespace.trim_matches('/') {
        "" => format!("{}/{}/{topic}", hex(ty.name), ty.md5),
        ns => format!("{}/{}/{ns}/{topic}", hex(ty.name), ty.md5),
    }
}

/// The ROS topic (with its leading '/', as the bridge names it) of a key in the released bridges'
/// scheme, `ros_key`'s inverse; None for any other key (the appliance's own streams).
pub fn ros_topic(key: &str) -> Option<String> {
    let mut parts = key.splitn(3, '/');
    let (ty, md5, topic) = (parts.next()?, parts.next()?, parts.next()?);
    let hex_type = !ty.is_empty() && ty.len() % 2 == 0 && ty.bytes().all(|b| b.is_ascii_hexdigit());
    (hex_type && md5.len() == 32).then(|| format!("/{topic}"))
}

/// A subscription matching a ROS topic whatever its type and checksum chunks, in the scheme
/// `namespace` selects (as `ros_key`).
pub fn ros_pattern(namespace: &str, topic: &str) -> String {
    let topic = topic.trim_matches('/');
    match namespace.trim_matches('/') {
        "" => format!("*/*/{topic}"),
        ns => format!("*/*/{ns}/{topic}"),
    }
}

/// An actionlib controller: its goal, result and cancel topics and their types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActionTopics {
    pub name: &'static str,
    pub action: &'static str,
    pub goal: RosType,
    pub result: RosType,
}

impl ActionTopics {
    pub fn goal_topic(&self) -> String {
        format!("{}/goal", self.action)
    }
    pub fn result_topic(&self) -> String {
        format!("{}/result", self.action)
    }
    pub fn cancel_topic(&self) -> String {
        format!("{}/cancel", self.action)
    }
}

pub const ARM: ActionTopics = ActionTopics {
    name: "arm",
    action: "arm_controller/follow_joint_trajectory",
    goal: ros1::FOLLOW_JOINT_TRAJECTORY_GOAL,
    result: ros1::FOLLOW_JOINT_TRAJECTORY_RESULT,
};
pub const TORSO: ActionTopics = ActionTopics {
    name: "torso",
    action: "torso_controller/follow_joint_trajectory",
    goal: ros1::FOLLOW_JOINT_TRAJECTORY_GOAL,
    result: ros1::FOLLOW_JOINT_TRAJECTORY_RESULT,
};
pub const HEAD: ActionTopics = ActionTopics {
    name: "head",
    action: "head_controller/follow_joint_trajectory",
    goal: ros1::FOLLOW_JOINT_TRAJECTORY_GOAL,
    result: ros1::FOLLOW_JOINT_TRAJECTORY_RESULT,
};
pub const POINT_HEAD: ActionTopics = ActionTopics {
    name: "point_head",
    action: "head_controller/point_head",
    goal: ros1::POINT_HEAD_GOAL,
    result: ros1::POINT_HEAD_RESULT,
};
pub const GRIPPER: ActionTopics = ActionTopics {
    name: "gripper",
    action: "gripper_controller/gripper_action",
    goal: ros1::GRIPPER_COMMAND_GOAL,
    result: ros1::GRIPPER_COMMAND_RESULT,
};

/// ROS topics of the stock robot the appliance reads or writes directly.
pub const JOINT_STATES: &str = "joint_states";
/// The head camera's colour image (sensor_msgs/Image).
pub const HEAD_CAMERA_IMAGE: &str = "head_camera/rgb/image_raw";
/// The head camera's registered depth cloud (sensor_msgs/PointCloud2), organised like the image.
pub const HEAD_CAMERA_POINTS: &str = "head_camera/depth_registered/points";
/// Speech out (std_msgs/String; a sound_play or TTS node on the robot speaks it).
pub const SAY: &str = "invigorate/say";
/// The person's answers in (std_msgs/String from a speech-to-text node, or typed).
pub const ANSWER: &str = "invigorate/answer";
/// What the person asks for, which starts an episode of `invigorate service` (std_msgs/String,
/// e.g. "pass me the remote under the book").
pub const REQUEST: &str = "invigorate/request";

/// The appliance's own streams (JSON payloads).
pub const MONITOR_PREFIX: &str = "invigorate/monitor";

/// Every message of the running episode's log, as written: `invigorate/log/<topic>` (the topic's
/// leading '/' dropped: `invigorate/log/camera/image`), the log time (u64, little-endian epoch
/// nanoseconds) as the attachment. `invigorate monitor --foxglove` serves them again.
pub const LOG_PREFIX: &str = "invigorate/log";

/// The key a log topic ("/camera/image") goes out on.
pub fn log_key(topic: &str) -> String {
    format!("{LOG_PREFIX}/{}", topic.trim_start_matches('/'))
}

/// The log topic of a key under `LOG_PREFIX`, or None.
pub fn log_topic(key: &str) -> Option<String> {
    key.strip_prefix(LOG_PREFIX)?
        .strip_prefix('/')
        .map(|t| format!("/{t}"))
}
pub fn monitor(kind: &str) -> String {
    format!("{MONITOR_PREFIX}/{kind}")
}
/// Simulated camera frames (the built-in simulated table; a real robot sends images instead).
pub const SIM_FRAME: &str = "invigorate/sim/frame";
/// A graph edge that crosses processes: what flows into (`in`) or out of (`out`) task `task`
/// (JSON `Envelope`s).
pub fn graph_edge(task: &str, direction: &str) -> String {
    format!("invigorate/graph/{task}/{direction}")
}
/// The liveliness token of a task served by another process (`invigorate serve`).
pub fn graph_alive(task: &str) -> String {
    format!("invigorate/graph/{task}/alive")
}

#[cfg(test)]
mod tests {
    use super::*;

    // Golden strings: the type names hex-encoded and the md5 sums as ROS 1 publishes them
    // (`rosmsg md5`), written out here rather than computed.
    const ARM_GOAL_TYPE: &str = "636f6e74726f6c5f6d7367732f466f6c6c6f774a6f696e745472616a6563746f7279416374696f6e476f616c/cff5c1d533bf2f82dd0138d57f4304bb";
    const IMAGE_TYPE: &str = "73656e736f725f6d7367732f496d616765/060021388200f6f0f447d0fcd9c64743";
    const JOINT_STATE_TYPE: &str =
        "73656e736f725f6d7367732f4a6f696e745374617465/3066dcd76a6cfaef579bd0f34173e9fd";

    #[test]
    fn released_bridge_keys_are_hex_type_md5_and_topic() {
        assert_eq!(
            ros_key(ARM.goal, "", &ARM.goal_topic()),
            format!("{ARM_GOAL_TYPE}/arm_controller/follow_joint_trajectory/goal")
        );
        assert_eq!(
            ros_key(ros1::IMAGE, "", HEAD_CAMERA_IMAGE),
            format!("{IMAGE_TYPE}/head_camera/rgb/image_raw")
        );
        assert_eq!(
            ros_key(ros1::JOINT_STATE, "", "/joint_states"),
            format!("{JOINT_STATE_TYPE}/joint_states")
        );
        assert_eq!(
            ros_pattern("", &GRIPPER.result_topic()),
            "*/*/gripper_controller/gripper_action/result"
        );
        // And back: the topic of a golden key, none of the appliance's own streams.
        assert_eq!(
            ros_topic(&format!("{IMAGE_TYPE}/head_camera/rgb/image_raw")).as_deref(),
            Some("/head_camera/rgb/image_raw")
        );
        assert_eq!(ros_topic("invigorate/monitor/belief"), None);
        assert_eq!(ros_topic(SIM_FRAME), None);
    }

    #[test]
    fn namespaced_bridge_keys_put_the_namespace_between_md5_and_topic() {
        assert_eq!(
            ros_key(ARM.goal, "fetch7", &ARM.goal_topic()),
            format!("{ARM_GOAL_TYPE}/fetch7/arm_controller/follow_joint_trajectory/goal")
        );
        assert_eq!(
            ros_key(ros1::IMAGE, "/fetch7/", HEAD_CAMERA_IMAGE),
            format!("{IMAGE_TYPE}/fetch7/head_camera/rgb/image_raw")
        );
        assert_eq!(
            ros_key(ros1::JOINT_STATE, "fetch7", JOINT_STATES),
            format!("{JOINT_STATE_TYPE}/fetch7/joint_states")
        );
        assert_eq!(
            ros_pattern("fetch7", JOINT_STATES),
            "*/*/fetch7/joint_states"
        );
    }

    /// What a subscription of one scheme hears from a publisher of the other: nothing, as with a
    /// real bridge of the other version. Checked with Zenoh's own key-expression matching.
    #[test]
    fn each_scheme_matches_only_its_own_keys() {
        use zenoh::key_expr::KeyExpr;
        let released = KeyExpr::try_from(ros_key(ros1::JOINT_STATE, "", JOINT_STATES)).unwrap();
        let spaced = KeyExpr::try_from(ros_key(ros1::JOINT_STATE, "fetch7", JOINT_STATES)).unwrap();
        let p_released = KeyExpr::try_from(ros_pattern("", JOINT_STATES)).unwrap();
        let p_spaced = KeyExpr::try_from(ros_pattern("fetch7", JOINT_STATES)).unwrap();
        assert!(p_released.intersects(&released) && !p_released.intersects(&spaced));
        assert!(p_spaced.intersects(&spaced) && !p_spaced.intersects(&released));
    }
}
