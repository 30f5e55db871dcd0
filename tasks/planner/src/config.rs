use serde::{Deserialize, Serialize};

use crate::error::{check_range, PlanError};

/// The planner's constants. Defaults are the paper's and the original code's values
/// (see ../shared/design/original-code-facts.md); `config/planner.toml` carries them for the appliance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// Look-ahead depth of the policy tree (questions in one plan).
    pub depth: usize,
    /// Reward of a question asked while pointing at its object.
    pub ask_reward_pointing: f64,
    /// Reward of a question asked without pointing.
    pub ask_reward_plain: f64,
    /// Reward of an open question ("Which one do you mean?"). Its value also needs the rate at which
    /// a second description resolves the target, which the observation model carries (measured for
    /// the camera's networks; the simulator's model has none, so the simulated robot never asks one).
    pub ask_reward_open: f64,
    /// Open questions allowed in one episode (within `max_questions`).
    pub max_open_questions: usize,
    /// Reward of a failed task (wrong object handed over, target cleared away).
    pub fail_reward: f64,
    /// Epsilon of the textual observation model: P(yes | i not the target, a question about another object).
    pub epsilon: f64,
    /// Blocking graphs sampled for the grasp macros.
    pub mc_samples: usize,
    /// A target distribution whose largest entry is within this of 1 is a leaf of the policy tree.
    pub leaf_tolerance: f64,
    /// Visual target beliefs are clipped into [clip_min, 1 - clip_min] after each update (the RSS rule).
    pub clip_min: f64,
    /// Target prior of a newly tracked object (before any target is confirmed).
    pub new_object_prior: f64,
    /// Prior of a relation between an object and the hidden target: `[object under it, object on it, none]`.
    pub hidden_relation_prior: [f64; 3],
    /// An object whose detector score for the expression's subject class is below this cannot be the target.
    pub class_filter_threshold: f64,
    /// Questions allowed in one episode.
    pub max_questions: usize,
    /// Tree-search policies: when the best action is a question but the most likely goal's grasp
    /// macro starts by clearing an object that is almost surely not the target
    /// (`pi <= clear_max_risk`), clear it first and decide on the next view.
    pub clear_before_asking: bool,
    pub clear_max_risk: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            depth: 2,
            ask_reward_pointing: -2.0,
            ask_reward_plain: -2.0,
            ask_reward_open: -2.0,
            max_open_questions: 1,
            fail_reward: -10.0,
            epsilon: 0.01,
            mc_samples: 1000,
            leaf_tolerance: 1e-2,
            clip_min: 0.01,
            new_object_prior: 0.5,
            hidden_relation_prior: [0.0, 1.0 / 3.0, 2.0 / 3.0],
            class_filter_threshold: 0.2,
            max_questions: 5,
            clear_before_asking: false,
            clear_max_risk: 0.02,
        }
    }
}

impl PlannerConfig {
    pub fn from_toml(text: &str) -> Result<Self, PlanError> {
        let cfg: PlannerConfig = toml::from_str(text)
            .map_err(|e| PlanError::invalid("planner config", e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn load(path: &std::path::Path) -> Result<Self, PlanError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlanError::Load {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_toml(&text).map_err(|e| PlanError::Load {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    }

    pub fn validate(&self) -> Result<(), PlanError> {
        if self.depth > 6 {
            return Err(PlanError::invalid(
                "depth",
                "at most 6 (the tree grows as N^depth)",
            ));
        }
        check_range("ask_reward_pointing", self.ask_reward_pointing, -1e6, 0.0)?;
        check_range("ask_reward_plain", self.ask_reward_plain, -1e6, 0.0)?;
        check_range("ask_reward_open", self.ask_reward_open, -1e6, 0.0)?;
        check_range("fail_reward", self.fail_reward, -1e6, -1e-9)?;
        check_range("epsilon", self.epsilon, 0.0, 0.5)?;
        if self.mc_samples == 0 {
            return Err(PlanError::invalid("mc_samples", "must be at least 1"));
        }
        check_range("leaf_tolerance", self.leaf_tolerance, 0.0, 0.5)?;
        check_range("clip_min", self.clip_min, 0.0, 0.49)?;
        check_range("new_object_prior", self.new_object_prior, 0.0, 1.0)?;
        crate::error::check_distribution("hidden_relation_prior", &self.hidden_relation_prior)?;
        if self.hidden_relation_prior[0] != 0.0 {
            return Err(PlanError::invalid(
                "hidden_relation_prior",
                "an object cannot lie under the hidden target: the first entry must be 0",
            ));
        }
        check_range(
            "class_filter_threshold",
            self.class_filter_threshold,
            0.0,
            1.0,
        )?;
        check_range("clear_max_risk", self.clear_max_risk, 0.0, 1.0)?;
        Ok(())
    }
}
