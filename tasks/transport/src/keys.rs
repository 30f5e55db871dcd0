//! Key expressions for everything that crosses the appliance boundary.
//!
//! Controller traffic uses zenoh-bridge-ros1's scheme, `{hex(ros type)}/{md5}/{namespace}/{topic}`, so a
//! stock (ROS 1) Fetch is reached through the bridge with no extra code; the appliance's own streams
//! live under `invigorate/`.

use crate::ros1::{self, RosType};

fn hex(s: &str) -> String {
    s.bytes().map(|b| format!("{b:02x}")).collect()
}

/// The key the bridge uses for a ROS topic of type `ty` (published under `namespace`).
pub fn ros_key(ty: RosType, namespace: &str, topic: &str) -> String {
    format!(
        "{}/{}/{}/{}",
        hex(ty.name),
        ty.md5,
        namespace,
        topic.trim_matches('/')
    )
}

/// A subscription matching a ROS topic whatever the type, checksum and namespace chunks.
pub fn ros_pattern(topic: &str) -> String {
    format!("*/*/*/{}", topic.trim_matches('/'))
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

/// The appliance's own streams (JSON payloads).
pub const MONITOR_PREFIX: &str = "invigorate/monitor";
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

    #[test]
    fn bridge_keys_have_hex_type_md5_namespace_and_topic() {
        let k = ros_key(
            ARM.goal,
            "*",
            "/arm_controller/follow_joint_trajectory/goal",
        );
        assert_eq!(
            k,
            "636f6e74726f6c5f6d7367732f466f6c6c6f774a6f696e745472616a6563746f7279416374696f6e476f616c/\
             cff5c1d533bf2f82dd0138d57f4304bb/*/arm_controller/follow_joint_trajectory/goal"
        );
        assert_eq!(
            ros_pattern(&GRIPPER.result_topic()),
            "*/*/*/gripper_controller/gripper_action/result"
        );
    }
}
