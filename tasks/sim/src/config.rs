//! The simulator's configuration (`config/sim.toml`); every default is documented where it is defined.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub table: TableConfig,
    pub camera: CameraConfig,
    pub scene: SceneConfig,
    pub perception: PerceptionNoise,
    pub human: HumanConfig,
    pub robot: RobotConfig,
}

impl SimConfig {
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| format!("sim config: {e}"))
    }
}

/// The table in the robot's base frame (metres): in front of a Fetch with the torso up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TableConfig {
    pub height: f64,
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
    /// Tallest pile above the table top.
    pub max_pile: f64,
}

impl Default for TableConfig {
    fn default() -> Self {
        TableConfig {
            height: 0.72,
            x_min: 0.55,
            x_max: 0.95,
            y_min: -0.35,
            y_max: 0.35,
            max_pile: 0.35,
        }
    }
}

/// The Fetch head camera (Primesense Carmine 1.09 intrinsics at 640x480), looking down at the table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Optical centre in the base frame: head_camera_rgb_optical_frame with the torso at 0.15 m, pan 0.
    pub position: [f64; 3],
    /// Downward tilt of the optical axis below horizontal, degrees (the original used 55 with a lower
    /// table; 45 centres this table in the image).
    pub tilt_deg: f64,
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// The occlusion/point-cloud renderer works at this fraction of the image resolution.
    pub render_scale: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            position: [0.15, 0.0, 1.25],
            tilt_deg: 45.0,
            width: 640,
            height: 480,
            fx: 554.3,
            fy: 554.3,
            cx: 320.0,
            cy: 240.0,
            render_scale: 0.25,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    pub min_objects: usize,
    pub max_objects: usize,
    /// Probability that an object is placed over an existing one (it then rests on it if stable).
    pub stack_rate: f64,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            min_objects: 3,
            max_objects: 12,
            stack_rate: 0.4,
        }
    }
}

/// How the simulated networks are wrong. Defaults are plausible for the project's networks until their
/// measured distributions replace them (the detector's from DETECTOR-EVALUATION.md: ~85% recall at 20
/// proposals on real clutter, confident wrong names for non-COCO objects).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionNoise {
    /// P(miss) of a fully visible object.
    pub miss_visible: f64,
    /// Extra P(miss) at full occlusion: P(miss) = miss_visible + miss_occluded * occlusion^2.
    pub miss_occluded: f64,
    /// Objects less visible than this are never detected.
    pub min_visible: f64,
    /// Mean number of false-positive proposals per image (Poisson).
    pub false_positives: f64,
    /// P(the detector's class distribution puts its peak on a wrong class).
    pub class_confusion: f64,
    /// Box corner jitter, as a fraction of the box size (Gaussian sigma).
    pub box_jitter: f64,
    /// Grounding score distributions, and relation score noise (see planner::obs_model::synthetic).
    pub grounding_target: (f64, f64),
    pub grounding_distractor: (f64, f64),
    pub grounding_other: (f64, f64),
    /// At occlusion o the grounding score of a fitting object is drawn from the distractor
    /// distribution with probability o (a hidden object looks less like its description).
    pub occlusion_degrades_grounding: bool,
    pub relation_true: f64,
    pub relation_other: f64,
    /// R-Net's class confusion for pairs whose image boxes overlap, and for pairs apart.
    pub relation_confusion_touching: f64,
    pub relation_confusion_apart: f64,
    /// Ground the context phrase of "the box under the knife" too (`Percept::stated`): the objects
    /// of the named kind score like targets, the rest like unrelated objects, normalised into a
    /// distribution. Off by default: the paper's system reads no relation from the words.
    pub ground_context: bool,
}

impl Default for PerceptionNoise {
    fn default() -> Self {
        let s = invigorate_planner::obs_model::synthetic::ScoreNoise::default();
        PerceptionNoise {
            miss_visible: 0.03,
            miss_occluded: 0.6,
            min_visible: 0.15,
            false_positives: 0.2,
            class_confusion: 0.1,
            box_jitter: 0.04,
            grounding_target: s.target,
            grounding_distractor: s.distractor,
            grounding_other: s.other,
            occlusion_degrades_grounding: true,
            relation_true: s.relation_true,
            relation_other: s.relation_other,
            relation_confusion_touching: 0.15,
            relation_confusion_apart: 0.03,
            ground_context: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HumanConfig {
    /// Weights of the expression kinds the person uses: bare name, colour, location, top, relational.
    pub kind_weights: [f64; 5],
    /// P(an extra description follows a "no", e.g. "no, the one on the left").
    pub extra_description_rate: f64,
    /// P(the robot's caption of an object identifies it uniquely); otherwise it names the category only.
    pub caption_quality: f64,
    /// Multiplies the relational weight when something lies on the target ("the cup under the box"
    /// rather than "the cup" for a covered cup). 1 leaves the choice independent of the scene.
    pub covered_relational_boost: f64,
}

impl Default for HumanConfig {
    fn default() -> Self {
        HumanConfig {
            // People mostly name the object, often with one attribute (the paper's participants were
            // asked to describe "using its name, without further detailed instructions").
            kind_weights: [0.35, 0.25, 0.15, 0.05, 0.2],
            extra_description_rate: 0.0,
            caption_quality: 0.7,
            covered_relational_boost: 1.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// What a grasp of an object with something on it does: "disturb" (it comes out, what lay on it
    /// falls and settles) or "fail" (nothing moves).
    pub blocked_grasp: BlockedGrasp,
    /// P(a grasp fails for other reasons; the experimenter then removes the object, as in the paper).
    pub grasp_failure: f64,
    /// Decisions per episode before it is called a failure.
    pub max_steps: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlockedGrasp {
    Disturb,
    Fail,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            blocked_grasp: BlockedGrasp::Disturb,
            grasp_failure: 0.0,
            max_steps: 20,
        }
    }
}
