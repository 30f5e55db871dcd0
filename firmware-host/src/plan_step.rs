//! `invigorate plan`'s input and its one planning step: the JSON a script or a person writes,
//! parsed with the path of any bad field, and the robot's own planning step run on it.

use std::collections::BTreeMap;

use invigorate_msg::{Answer, Interpretation, ObjectId, Percept};
use invigorate_planner::{Belief, Decision, PlanningState, Policy};
use serde::{Deserialize, Serialize};

/// `invigorate plan`'s input file (the appliance's plan task takes `appliance::planning::PlanInput`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    pub policy: Policy,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub decisions: u64,
    #[serde(default)]
    pub questions_asked: usize,
    /// Open questions already answered in the episode.
    #[serde(default)]
    pub open_questions_asked: usize,
    #[serde(default)]
    pub belief: Option<Belief>,
    #[serde(default)]
    pub percept: Option<Percept>,
    #[serde(default)]
    pub answer: Option<Answer>,
    #[serde(default)]
    pub interpretations: BTreeMap<ObjectId, Vec<Interpretation>>,
}

#[derive(Debug, Serialize)]
pub struct PlanOutput {
    pub decision: Decision,
    pub belief: Belief,
    pub questions_asked: usize,
    pub decisions: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reground: Option<String>,
}

pub fn parse_input(text: &str) -> anyhow::Result<PlanFile> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        anyhow::anyhow!("input.{path}: {}", e.into_inner())
    })
}

/// One planning step through the robot's own [`PlanningState`]: percept, then answer, then decide.
pub fn run_step(
    input: PlanFile,
    cfg: &invigorate_planner::PlannerConfig,
    model: &invigorate_planner::ObservationModel,
) -> anyhow::Result<PlanOutput> {
    let belief = input.belief.unwrap_or_default();
    belief.validate()?;
    let mut state = PlanningState {
        belief,
        questions_asked: input.questions_asked,
        open_questions_asked: input.open_questions_asked,
        decisions: input.decisions,
        ..PlanningState::with_model(input.policy, input.seed, model)
    };
    match &input.percept {
        Some(p) => state.observe(cfg, model, p, input.interpretations)?,
        None => state.interpretations = input.interpretations,
    }
    let reground = match &input.answer {
        Some(a) => state.answer(cfg, a)?,
        None => None,
    };
    let decision = state.decide(cfg)?;
    Ok(PlanOutput {
        decision,
        belief: state.belief,
        questions_asked: state.questions_asked,
        decisions: state.decisions,
        reground,
    })
}
