//! Message types that cross task boundaries in the invigorate appliance.
//!
//! They are shaped after what the real networks output (a score per object, a score vector per object
//! pair, a caption per object with its grounding over all objects), so that a simulated stand-in and a
//! real network are interchangeable behind them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub mod monitor;
pub use monitor::{Health, MonitorEvent, NetworkReady, TargetProbability};

/// A tracked object's id, stable across steps (assigned by the object pool tracker).
pub type ObjectId = u32;

/// Every message on a channel or on the wire travels in an envelope.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Envelope<T> {
    /// Monotonic per source.
    pub seq: u64,
    /// Time of validity in nanoseconds on the appliance's clock (the camera frame's time for percepts).
    pub stamp_ns: u64,
    /// The task id that produced it.
    pub source: String,
    pub body: T,
}

/// G-Net output for one object: how well it fits the referring expression.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GroundingScore {
    pub object: ObjectId,
    /// The grounding network's overall score in [0, 1].
    pub score: f64,
    /// Mean detector score of the expression's subject class for this object, if known; below the
    /// planner's class-filter threshold the object cannot be the target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subject_class_score: Option<f64>,
}

/// R-Net output for one ordered pair (a, b): `[a is parent of b, a is child of b, no relation]`.
/// "a is parent of b" means a lies under b, so b must be grasped before a.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RelationScore {
    pub a: ObjectId,
    pub b: ObjectId,
    pub scores: [f64; 3],
}

/// Index of each relation class inside a `[f64; 3]` relation vector.
pub mod rel {
    pub const PARENT: usize = 0;
    pub const CHILD: usize = 1;
    pub const NONE: usize = 2;
}

/// One complete percept of the scene: every tracked object present now, with the network outputs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Percept {
    /// Ids of all objects present in this frame; objects tracked earlier and missing here are gone.
    pub objects: Vec<ObjectId>,
    #[serde(default)]
    pub grounding: Vec<GroundingScore>,
    #[serde(default)]
    pub relations: Vec<RelationScore>,
    /// What the person's words say lies on what ("the box under the knife"), where they say it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stated: Option<StatedRelation>,
}

/// A relation the person stated between the object they want and a context object they named:
/// "the box under the knife" (`Stacking::ContextOnTarget`), "the knife on top of the banana"
/// (`Stacking::TargetOnContext`). Which object the context phrase names is itself uncertain:
/// `context` is its grounding over the objects present (probabilities summing to at most 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StatedRelation {
    pub stacking: Stacking,
    /// The context phrase as it was read ("black remote"): a different one is a different statement.
    #[serde(default)]
    pub phrase: String,
    pub context: Vec<Interpretation>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Stacking {
    /// The context object lies on the target ("under the knife"): it must be grasped first.
    ContextOnTarget,
    /// The target lies on the context object ("on top of the banana").
    TargetOnContext,
}

/// One object as perception hands it on: where it is, what the detector calls it, where a grasp or
/// a pointing gesture aims, and how the robot would name it. No ground truth: a simulator keeps its
/// truth beside, for scoring only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SeenObject {
    pub id: ObjectId,
    /// `[x1, y1, x2, y2]` in image pixels.
    pub bbox: [f64; 4],
    /// The detector's most likely class name ("object" when it has none) and its score.
    pub label: String,
    pub label_score: f64,
    /// Where a pointing gesture aims (and a grasp, where no grasp was fitted), in the base frame;
    /// None without points behind the box.
    #[serde(default)]
    pub grasp_point: Option<[f64; 3]>,
    /// The grasp fitted to the object's points (absent where perception fits none: see `no_grasp`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspPose>,
    /// Why no grasp fits the object ("the object is 0.140 m across its narrowest side, ...").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_grasp: Option<String>,
    /// Q-Net's caption for a question about this object ("the blue box under the knife").
    pub caption: String,
}

/// A top-down grasp: the finger pads' centre (base frame), the yaw of the direction the fingers
/// close along, and the opening to close from (metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GraspPose {
    pub position: [f64; 3],
    pub yaw: f64,
    pub width: f64,
}

/// What a perceive task hands the planner for one frame: every object present now, the networks'
/// scores, and the critic's reading of each caption.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Observation {
    pub objects: Vec<SeenObject>,
    pub percept: Percept,
    /// For each object's caption: the probability a listener takes it to mean each object (the
    /// no-pointing policy asks by caption alone). Absent: the caption is taken to mean its object.
    #[serde(
        default,
        skip_serializing_if = "BTreeMap::is_empty",
        with = "interpretation_list"
    )]
    #[schemars(with = "Vec<interpretation_list::Entry>")]
    pub interpretations: BTreeMap<ObjectId, Vec<Interpretation>>,
}

/// The interpretations as a list of `{"object": id, "means": [...]}`: a map with integer keys does
/// not survive serde's buffering inside a tagged enum (the recorded plan inputs are one).
mod interpretation_list {
    use super::*;

    #[derive(Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(deny_unknown_fields)]
    pub(super) struct Entry {
        object: ObjectId,
        means: Vec<Interpretation>,
    }

    pub fn serialize<S: serde::Serializer>(
        m: &BTreeMap<ObjectId, Vec<Interpretation>>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        s.collect_seq(m.iter().map(|(object, means)| Entry {
            object: *object,
            means: means.clone(),
        }))
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(
        d: D,
    ) -> Result<BTreeMap<ObjectId, Vec<Interpretation>>, D::Error> {
        let list = Vec::<Entry>::deserialize(d)?;
        let mut m = BTreeMap::new();
        for e in list {
            if m.insert(e.object, e.means).is_some() {
                return Err(serde::de::Error::custom(format!(
                    "interpretations: object {} twice",
                    e.object
                )));
            }
        }
        Ok(m)
    }
}

impl Observation {
    pub fn object(&self, id: ObjectId) -> Option<&SeenObject> {
        self.objects.iter().find(|o| o.id == id)
    }
}

/// How a question is put to the person.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Question {
    pub object: ObjectId,
    /// True when the robot points at `object` while asking.
    #[serde(default = "yes")]
    pub pointing: bool,
    /// For a question without pointing: the probability that the person takes the caption to mean each
    /// object (the critic's grounding of the caption). Absent: the caption is taken to mean `object` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interpretation: Option<Vec<Interpretation>>,
    /// The caption spoken ("Do you mean {caption}?"), if one was generated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub caption: Option<String>,
}

fn yes() -> bool {
    true
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Interpretation {
    pub object: ObjectId,
    pub p: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Response {
    Yes,
    No,
}

/// The person's answer to a question, already split into the yes/no phrase and any extra description
/// ("no, the one on the left" -> No + "the one on the left").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Answer {
    pub question: Question,
    pub response: Response,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra: Option<String>,
}

/// What a grasp macro is after: a detected object, or the hidden target (the clearing macro).
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Goal {
    Object(ObjectId),
    /// "The target is not detected: under or behind the others."
    Hidden,
}

/// The next thing the robot does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Action {
    Ask {
        object: ObjectId,
        pointing: bool,
    },
    /// Grasp `object` (the first grasp of the macro for `goal`); `hand_over` when it is the goal itself.
    Grasp {
        object: ObjectId,
        goal: Goal,
        hand_over: bool,
    },
    /// An open question ("Which one do you mean?"): no object pointed at, the answer is a
    /// description to ground with the request.
    AskOpen,
    /// Nothing is left to grasp and nothing to ask: the episode ends without a hand-over.
    GiveUp,
}

/// One sampled point of a joint trajectory (trajectory_msgs/JointTrajectoryPoint without effort).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    /// Seconds from the trajectory's start.
    pub time_from_start: f64,
}

/// A joint trajectory for one controller (trajectory_msgs/JointTrajectory).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct JointTrajectory {
    pub joint_names: Vec<String>,
    pub points: Vec<TrajectoryPoint>,
}

/// What the motion layer sends to the robot's controllers, in order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "controller")]
pub enum ControllerCommand {
    /// arm_controller/follow_joint_trajectory.
    Arm(JointTrajectory),
    /// torso_controller/follow_joint_trajectory.
    Torso(JointTrajectory),
    /// head_controller/follow_joint_trajectory (head_pan_joint, head_tilt_joint).
    Head(JointTrajectory),
    /// gripper_controller/gripper_action: the gap between the fingers, 0.0 closed, 0.1 open (the
    /// controller's widest).
    Gripper { position: f64, max_effort: f64 },
}
