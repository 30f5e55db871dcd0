//! The built-in configuration: the files under config/, compiled in so the binary runs anywhere.
//! A path given on the command line replaces the built-in copy.

use std::path::Path;

use anyhow::Context;
use invigorate_planner::{ObservationModel, PlannerConfig};

pub const PLANNER_TOML: &str = include_str!("../../config/planner.toml");
pub const OBSERVATION_MODEL_JSON: &str = include_str!("../../config/observation-model.json");
pub const SIM_TOML: &str = include_str!("../../config/sim.toml");
/// The camera backend's samples: the lexical grounder measured on the real scenes
/// (`invigorate ground fit-model`).
pub const OBSERVATION_MODEL_CAMERA_JSON: &str =
    include_str!("../../config/observation-model-camera.json");
/// The relation samples of R-Net's depth half, measured on held-out simulated tables
/// (`invigorate relate sim --relation-samples`).
pub const RELATION_SAMPLES_DEPTH_JSON: &str =
    include_str!("../../config/relation-samples-depth.json");

/// Relation samples with where they came from: what `relate sim --relation-samples` writes.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RelationSamplesFile {
    pub source: String,
    pub relation: invigorate_planner::RelationSamples,
}

/// The relation samples of R-Net's depth half (built in).
pub fn depth_relation_samples() -> anyhow::Result<invigorate_planner::RelationSamples> {
    let f: RelationSamplesFile = serde_json::from_str(RELATION_SAMPLES_DEPTH_JSON)
        .context("built-in config/relation-samples-depth.json")?;
    Ok(f.relation)
}

/// Observation-model samples for the camera backend: these grounding scores of proposals covering
/// the meant object (`positive`) and clearly on something else (`negative`), and R-Net's score
/// vectors of pairs truly parent / child / none (`relation`; None: the built-in simulated samples,
/// what the stacking rule stands in with); checked to fit.
/// `open`: (asked, resolved) of the open question (`invigorate_gnet::eval::open_question_counts`).
pub fn camera_observation_samples(
    positive: Vec<f64>,
    negative: Vec<f64>,
    open: Option<(usize, usize)>,
    relation: Option<[Vec<[f64; 3]>; 3]>,
    source: String,
) -> anyhow::Result<invigorate_planner::ObservationSamples> {
    let mut s: invigorate_planner::ObservationSamples =
        serde_json::from_str(OBSERVATION_MODEL_JSON)
            .context("built-in config/observation-model.json")?;
    s.grounding.positive = positive;
    s.grounding.negative = negative;
    if let Some([parent, child, none]) = relation {
        s.relation.parent = parent;
        s.relation.child = child;
        s.relation.none = none;
    }
    s.open_question =
        open.map(|(asked, resolved)| invigorate_planner::OpenQuestionSamples { asked, resolved });
    s.source = source;
    ObservationModel::fit(&s)?;
    Ok(s)
}

/// The world the camera backend plans in: the built-in planner and simulator config, and the
/// observation model measured on the real scenes.
pub fn camera_world() -> anyhow::Result<invigorate_sim::World> {
    let model = ObservationModel::from_json(OBSERVATION_MODEL_CAMERA_JSON)
        .context("built-in config/observation-model-camera.json")?;
    Ok(invigorate_sim::World::new(
        sim_config(None)?,
        planner_config(None)?,
        model,
    ))
}

pub fn planner_config(path: Option<&Path>) -> anyhow::Result<PlannerConfig> {
    match path {
        Some(p) => Ok(PlannerConfig::load(p)?),
        None => PlannerConfig::from_toml(PLANNER_TOML).context("built-in config/planner.toml"),
    }
}

pub fn observation_model(path: Option<&Path>) -> anyhow::Result<ObservationModel> {
    match path {
        Some(p) => Ok(ObservationModel::load(p)?),
        None => ObservationModel::from_json(OBSERVATION_MODEL_JSON)
            .context("built-in config/observation-model.json"),
    }
}

pub fn sim_config(path: Option<&Path>) -> anyhow::Result<invigorate_sim::SimConfig> {
    let text = match path {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?
        }
        None => SIM_TOML.to_string(),
    };
    invigorate_sim::SimConfig::from_toml(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: {e}",
            path.map_or("built-in config/sim.toml".into(), |p| p
                .display()
                .to_string())
        )
    })
}

/// The simulated world: the simulator's config, the planner's and the observation model (each the
/// built-in copy unless a path is given).
pub fn simulated_world(
    sim: Option<&Path>,
    config: Option<&Path>,
    obs: Option<&Path>,
) -> anyhow::Result<invigorate_sim::World> {
    Ok(invigorate_sim::World::new(
        sim_config(sim)?,
        planner_config(config)?,
        observation_model(obs)?,
    ))
}
