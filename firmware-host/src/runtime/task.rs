//! The one shape every deterministic task of the graph has: a typed input in, a typed output out,
//! with a context that carries the runtime's clock. What is recorded of a task is exactly that pair
//! (`Recorded`), so `replay` can stand in for the rest of the graph: feed a task its recorded
//! inputs, in order, and compare what it says now with what it said then.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::Clock;

/// What the runtime hands a task with each input.
#[derive(Clone, Debug)]
pub struct Context {
    pub clock: Clock,
}

pub trait Task {
    /// The graph file's kind of this task (its channel in the log is named after it).
    const KIND: super::TaskKind;
    type Input: Serialize + DeserializeOwned;
    type Output: Serialize + DeserializeOwned;
    fn step(&mut self, ctx: &Context, input: &Self::Input) -> Self::Output;
}

/// One step of a task as the log holds it: its input and, beside it, its output's fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Recorded<I, O> {
    pub input: I,
    #[serde(flatten)]
    pub output: O,
}

/// Where a replayed task first said something else than it did when recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub task: String,
    /// Index of the step among the task's recorded steps (0-based).
    pub step: usize,
    /// Dotted path into the output (`[i]` for list items).
    pub field: String,
    pub recorded: String,
    pub replayed: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "task {}, step {}, field {}: recorded {}, replayed {}",
            self.task, self.step, self.field, self.recorded, self.replayed
        )
    }
}

/// Feeds `task` the recorded inputs in order and compares each output with `expected` (the same
/// run's outputs, or another run's). Returns every step that differs; a missing or extra step is
/// a divergence too.
pub fn replay<T: Task>(
    task: &mut T,
    ctx: &Context,
    inputs: &[T::Input],
    expected: &[serde_json::Value],
) -> anyhow::Result<Vec<Divergence>> {
    let name = T::KIND.name().to_string();
    let mut out = vec![];
    for (k, input) in inputs.iter().enumerate() {
        let again = serde_json::to_value(task.step(ctx, input))?;
        let Some(was) = expected.get(k) else {
            out.push(Divergence {
                task: name.clone(),
                step: k,
                field: "(whole)".into(),
                recorded: "(absent)".into(),
                replayed: again.to_string(),
            });
            continue;
        };
        if let Some((field, recorded, replayed)) = first_difference(was, &again, String::new()) {
            out.push(Divergence {
                task: name.clone(),
                step: k,
                field,
                recorded,
                replayed,
            });
        }
    }
    for (k, was) in expected.iter().enumerate().skip(inputs.len()) {
        out.push(Divergence {
            task: name.clone(),
            step: k,
            field: "(whole)".into(),
            recorded: was.to_string(),
            replayed: "(absent)".into(),
        });
    }
    Ok(out)
}

/// The first place (a dotted path, `[i]` for list items) where two JSON values differ.
pub fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    path: String,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    let here = || {
        let p = if path.is_empty() {
            "(whole)".into()
        } else {
            path.clone()
        };
        Some((p, a.to_string(), b.to_string()))
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| {
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => first_difference(u, v, sub),
                    (u, v) => Some((
                        sub,
                        u.map_or("(absent)".into(), |u| u.to_string()),
                        v.map_or("(absent)".into(), |v| v.to_string()),
                    )),
                }
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(u, v, format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => here(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::TaskKind;

    #[test]
    fn replay_names_the_first_field_that_differs() {
        let a = serde_json::json!({"decision": {"action": {"kind": "ask", "object": 2}, "values": [1.0, 2.0]}});
        let b = serde_json::json!({"decision": {"action": {"kind": "ask", "object": 3}, "values": [1.0, 2.5]}});
        assert_eq!(
            first_difference(&a, &b, String::new()),
            Some(("decision.action.object".into(), "2".into(), "3".into()))
        );
        let c = serde_json::json!({"decision": {"action": {"kind": "ask", "object": 2}, "values": [1.0, 2.5]}});
        assert_eq!(
            first_difference(&a, &c, String::new()),
            Some(("decision.values[1]".into(), "2.0".into(), "2.5".into()))
        );
        assert_eq!(first_difference(&a, &a, String::new()), None);
    }

    /// A running sum: its output depends on every earlier input, as the planner's does.
    struct Sum(i64);
    #[derive(Serialize, Deserialize, Debug, PartialEq, schemars::JsonSchema)]
    struct Total {
        total: i64,
    }
    impl Task for Sum {
        const KIND: TaskKind = TaskKind::Plan;
        type Input = i64;
        type Output = Total;
        fn step(&mut self, _: &Context, x: &i64) -> Total {
            self.0 += x;
            Total { total: self.0 }
        }
    }

    #[test]
    fn replay_reports_the_step_where_a_task_diverges_and_missing_steps() {
        let ctx = Context {
            clock: Clock::driven(0),
        };
        let expected: Vec<serde_json::Value> = [1, 3, 7]
            .iter()
            .map(|t| serde_json::json!({ "total": t }))
            .collect();
        let same = replay(&mut Sum(0), &ctx, &[1, 2, 4], &expected).unwrap();
        assert!(same.is_empty(), "{same:?}");
        let d = replay(&mut Sum(0), &ctx, &[1, 2, 5], &expected).unwrap();
        assert_eq!(d.len(), 1);
        assert_eq!(
            d[0].to_string(),
            "task plan, step 2, field total: recorded 7, replayed 8"
        );
        let short = replay(&mut Sum(0), &ctx, &[1, 2], &expected).unwrap();
        assert_eq!(short.len(), 1);
        assert_eq!((short[0].step, short[0].replayed.as_str()), (2, "(absent)"));
    }

    #[test]
    fn a_recorded_step_is_its_input_beside_its_outputs_fields() {
        let r = Recorded {
            input: 5i64,
            output: Total { total: 9 },
        };
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v, serde_json::json!({"input": 5, "total": 9}));
        let back: Recorded<i64, Total> = serde_json::from_value(v).unwrap();
        assert_eq!(back, r);
    }
}
