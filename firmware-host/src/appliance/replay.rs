//! Replay: the graph around the deterministic tasks played back from a log. Each task (plan, act)
//! is fed its recorded inputs in order and what it says now is compared with what was recorded, in
//! the same run or in another run of the same episode.

use std::path::Path;
use std::sync::Arc;

use super::act::Act;
use super::planning::PlanningTask;
use super::record;
use crate::runtime::{task, Clock, Context, Divergence, Task};

/// What a replay checked, and where it diverged.
pub struct ReplayReport {
    /// Steps replayed per task: (task, steps).
    pub replayed: Vec<(&'static str, usize)>,
    pub divergences: Vec<Divergence>,
}

/// Stands in for the graph around the plan and act tasks: feeds each its recorded inputs, in
/// order, and compares what it says now with the recorded outputs (of `against`, if given).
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
    let plan_inputs: Vec<_> = recorded.steps.iter().map(|s| s.input.clone()).collect();
    let mut divergences =
        task::replay(&mut plan, &ctx, &plan_inputs, &outputs_of(&expected.steps)?)?;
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
    Ok(ReplayReport {
        replayed: vec![
            (PlanningTask::KIND.name(), plan_inputs.len()),
            (Act::KIND.name(), act_inputs.len()),
        ],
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
