//! Replay: the graph around the deterministic tasks played back from a log. Each task (the
//! simulated perceive, plan, act) is fed its recorded inputs in order and what it says now is
//! compared with what was recorded, in the same run or in another run of the same episode. The
//! camera backend's perceive is not replayed: its images are not recorded.

use std::path::Path;
use std::sync::Arc;

use super::act::Act;
use super::planning::PlanningTask;
use super::record;
use super::sim_perception::{SimPerceive, SimPerceiveInput};
use crate::runtime::{task, Clock, Context, Divergence, Task};
use anyhow::Context as _;

/// What a replay checked, and where it diverged.
pub struct ReplayReport {
    /// Steps replayed per task: (task, steps).
    pub replayed: Vec<(&'static str, usize)>,
    pub divergences: Vec<Divergence>,
}

/// Stands in for the graph around the perceive (simulated), plan and act tasks: feeds each its
/// recorded inputs, in order, and compares what it says now with the recorded outputs (of
/// `against`, if given).
pub fn replay(log: &Path, against: Option<&Path>) -> anyhow::Result<ReplayReport> {
    let recorded = record::read_log(log)?;
    let expected = match against {
        Some(other) => record::read_log(other)?,
        None => record::read_log(log)?,
    };
    let header = &recorded.header;
    let model = invigorate_planner::ObservationModel::from_json(&header.observation_model)?;
    let mut plan = PlanningTask::new(
        header.planner_config.clone(),
        model,
        header.policy,
        header.seed,
        &header.expression,
    );
    // Replay needs no clock: neither task reads one.
    let ctx = Context {
        clock: Clock::driven(0),
    };
    // The simulated perceive task, on the built-in simulated world the demo runs.
    let perceive_inputs = recorded
        .percepts
        .iter()
        .map(|p| serde_json::from_value::<SimPerceiveInput>(p.input.clone()))
        .collect::<Result<Vec<_>, _>>()
        .context("/invigorate/perceive: an input that is not a simulated frame")?;
    let mut replayed = vec![];
    let mut divergences = vec![];
    if !perceive_inputs.is_empty() {
        let world = Arc::new(crate::defaults::simulated_world(None, None, None)?);
        let mut perceive = SimPerceive::new(world, header.seed);
        divergences.extend(task::replay(
            &mut perceive,
            &ctx,
            &perceive_inputs,
            &outputs_of(&expected.percepts)?,
        )?);
        replayed.push((SimPerceive::KIND.name(), perceive_inputs.len()));
    }
    let plan_inputs: Vec<_> = recorded.steps.iter().map(|s| s.input.clone()).collect();
    divergences.extend(task::replay(
        &mut plan,
        &ctx,
        &plan_inputs,
        &outputs_of(&expected.steps)?,
    )?);
    let mut act = Act {
        motion: Arc::new(invigorate_motion::default_planner()),
    };
    let act_inputs: Vec<_> = recorded.acts.iter().map(|a| a.input.clone()).collect();
    divergences.extend(task::replay(
        &mut act,
        &ctx,
        &act_inputs,
        &outputs_of(&expected.acts)?,
    )?);
    replayed.push((PlanningTask::KIND.name(), plan_inputs.len()));
    replayed.push((Act::KIND.name(), act_inputs.len()));
    Ok(ReplayReport {
        replayed,
        divergences,
    })
}

/// The outputs of recorded steps (`Recorded` without its input), as JSON.
fn outputs_of<T: serde::Serialize>(steps: &[T]) -> anyhow::Result<Vec<serde_json::Value>> {
    steps
        .iter()
        .map(|s| {
            let mut v = serde_json::to_value(s)?;
            if let Some(o) = v.as_object_mut() {
                o.remove("input");
            }
            Ok(v)
        })
        .collect()
}
