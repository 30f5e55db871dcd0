//! What the appliance publishes on its monitoring stream (`invigorate/monitor/<kind>`, one JSON
//! `MonitorEvent` per message, tagged with its kind): the one type both the appliance and
//! `invigorate monitor` (or any other viewer) read, so neither parses by string keys.

use serde::{Deserialize, Serialize};

use crate::{Action, Goal, ObjectId, SeenObject};

/// A network that passed boot: its file checked, loaded, run once.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct NetworkReady {
    pub name: String,
    pub sha256: String,
    /// The first forward pass (allocations, caches), milliseconds.
    pub warmup_ms: f64,
}

/// P(the target is `goal`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TargetProbability {
    pub goal: Goal,
    pub p: f64,
}

/// What a task's supervisor saw happen to it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum Health {
    /// The task failed (`why`: panicked, exited) and was started again, for the `restart`th time.
    Restarted {
        task: String,
        why: String,
        restart: u32,
    },
    /// The task failed once more than the policy allows: it stays down.
    GaveUp {
        task: String,
        why: String,
        restarts: u32,
    },
}

impl Health {
    pub fn task(&self) -> &str {
        match self {
            Health::Restarted { task, .. } | Health::GaveUp { task, .. } => task,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum MonitorEvent {
    /// Booted and about to start the episode.
    Ready {
        policy: String,
        perception: String,
        networks: Vec<NetworkReady>,
    },
    /// How the request was read: words taken as a known word they resemble, and words left out
    /// (unknown: the grounding is less sure).
    Request {
        text: String,
        resolved: Vec<(String, String)>,
        unknown: Vec<String>,
    },
    /// What perception saw at a step.
    Percept {
        step: u64,
        objects: Vec<SeenObject>,
    },
    /// The target distribution before a decision (objects, then the hidden node).
    Belief {
        targets: Vec<TargetProbability>,
    },
    Decision {
        action: Action,
        value: f64,
    },
    /// A question about `object`, or an open question (`object` null: "Which one do you mean?").
    Question {
        object: Option<ObjectId>,
        text: String,
        pointing: bool,
    },
    Answer {
        object: Option<ObjectId>,
        text: String,
    },
    /// How long the step's perception and planning took.
    Timing {
        perceive_ms: f64,
        plan_ms: f64,
    },
    /// A task failed and was restarted, or given up on.
    Health(Health),
    /// The episode ended (the appliance's `EpisodeEnd`, as text).
    End {
        end: String,
    },
}

impl MonitorEvent {
    /// The last chunk of its key: `invigorate/monitor/<kind>`.
    pub fn kind(&self) -> &'static str {
        match self {
            MonitorEvent::Ready { .. } => "ready",
            MonitorEvent::Request { .. } => "request",
            MonitorEvent::Percept { .. } => "percept",
            MonitorEvent::Belief { .. } => "belief",
            MonitorEvent::Decision { .. } => "decision",
            MonitorEvent::Question { .. } => "question",
            MonitorEvent::Answer { .. } => "answer",
            MonitorEvent::Timing { .. } => "timing",
            MonitorEvent::Health(_) => "health",
            MonitorEvent::End { .. } => "end",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_carry_their_kind_as_the_tag_and_round_trip() {
        let e = MonitorEvent::Health(Health::Restarted {
            task: "camera".into(),
            why: "panicked".into(),
            restart: 1,
        });
        let text = serde_json::to_string(&e).unwrap();
        assert_eq!(
            text,
            r#"{"kind":"health","event":"restarted","task":"camera","why":"panicked","restart":1}"#
        );
        assert_eq!(serde_json::from_str::<MonitorEvent>(&text).unwrap(), e);
        let b = MonitorEvent::Belief {
            targets: vec![TargetProbability {
                goal: Goal::Hidden,
                p: 1.0,
            }],
        };
        let text = serde_json::to_string(&b).unwrap();
        assert_eq!(
            text,
            r#"{"kind":"belief","targets":[{"goal":"hidden","p":1.0}]}"#
        );
        assert_eq!(b.kind(), "belief");
    }
}
