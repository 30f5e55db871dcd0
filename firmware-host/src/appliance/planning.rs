//! The deterministic planning task: belief + planner driven by an ordered stream of inputs. The same
//! inputs always give the same decisions (no clock, no arrival-order dependence), which is what
//! `invigorate replay` checks on a recorded episode.

use invigorate_msg::{Action, Answer, Observation, Question};
use invigorate_planner::{
    Belief, Decision, ObservationModel, PlannerConfig, PlanningState, Policy,
};
use serde::{Deserialize, Serialize};

use super::answer::{parse_reply, Reply};
use crate::runtime::{Context, Recorded, Task, TaskKind};

/// Everything that reaches the planning task, in the order it arrived.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "input")]
pub enum PlanInput {
    /// A complete percept (never a partial one).
    Percept { observation: Observation },
    /// The person's reply to `question`, as said.
    Answer { question: Question, text: String },
    /// The person's reply to the open question ("Which one do you mean?"), as said.
    OpenAnswer { text: String },
    /// An action finished on the robot: for a grasp, whether the object left the table.
    Acted { action: Action, removed: bool },
}

/// What the plan task says to one input.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PlanOutput {
    pub decision: Option<Decision>,
    /// A rejected input (unknown answer word, contradiction): reported, belief unchanged.
    pub rejected: Option<String>,
    /// A reply that was no yes or no: a description to ground on the next percept, or "it isn't
    /// here" (the episode ends).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heard: Option<Heard>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Heard {
    Description(String),
    NotHere,
}

/// One planning step as recorded on `/invigorate/plan`: the input and the plan task's output.
pub type StepRecord = Recorded<PlanInput, PlanOutput>;

/// The plan task: the planner's one planning step ([`PlanningState`]) fed by an ordered stream of
/// inputs, with the person's replies parsed first.
pub struct PlanningTask {
    cfg: PlannerConfig,
    model: ObservationModel,
    pub state: PlanningState,
    /// What the person asked for.
    pub request: String,
    /// The person's descriptions after the request, in order: perception folds them into it.
    pub descriptions: Vec<String>,
}

impl PlanningTask {
    pub fn new(
        cfg: PlannerConfig,
        model: ObservationModel,
        policy: Policy,
        seed: u64,
        expression: &str,
    ) -> Self {
        PlanningTask {
            cfg,
            state: PlanningState::with_model(policy, seed, &model),
            request: expression.to_string(),
            descriptions: vec![],
            model,
        }
    }

    pub fn belief(&self) -> &Belief {
        &self.state.belief
    }

    pub fn questions(&self) -> usize {
        self.state.questions_asked
    }

    fn decide(&mut self) -> (Option<Decision>, Option<String>) {
        match self.state.decide(&self.cfg) {
            Ok(d) => (Some(d), None),
            Err(e) => (None, Some(e.to_string())),
        }
    }

    /// The request with every later description after it ("the box, the blue one"), as said.
    pub fn expression(&self) -> String {
        std::iter::once(&self.request)
            .chain(&self.descriptions)
            .map(String::as_str)
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// A description the person gave: perception grounds it with the request from the next percept.
    fn described(&mut self, d: String) -> Heard {
        self.descriptions.push(d.clone());
        Heard::Description(d)
    }

    /// Applies one input; returns the next decision, if the input calls for one.
    pub fn on_input(&mut self, input: &PlanInput) -> StepRecord {
        let mut heard = None;
        let (decision, rejected) = match input {
            PlanInput::Percept { observation } => match self.state.observe(
                &self.cfg,
                &self.model,
                &observation.percept,
                observation.interpretations.clone(),
            ) {
                Ok(()) => self.decide(),
                Err(e) => (None, Some(e.to_string())),
            },
            PlanInput::Answer { question, text } => match parse_reply(text) {
                Err(e) => {
                    // Asked and not understood: it still spent a question.
                    self.state.questions_asked += 1;
                    (None, Some(e))
                }
                Ok(Reply::NotHere) => {
                    self.state.questions_asked += 1;
                    heard = Some(Heard::NotHere);
                    (None, None)
                }
                Ok(Reply::Describes(d)) => {
                    // No yes or no: nothing for the belief until the description is grounded.
                    self.state.questions_asked += 1;
                    heard = Some(self.described(d));
                    (None, None)
                }
                Ok(Reply::YesNo(response, extra)) => {
                    let a = Answer {
                        question: question.clone(),
                        response,
                        extra,
                    };
                    match self.state.answer(&self.cfg, &a) {
                        Ok(reground) => {
                            if let Some(r) = reground {
                                heard = Some(self.described(r));
                            }
                            self.decide()
                        }
                        Err(e) => (None, Some(e.to_string())),
                    }
                }
            },
            PlanInput::OpenAnswer { text } => match parse_reply(text) {
                Ok(Reply::NotHere) => {
                    self.state.answered_open();
                    heard = Some(Heard::NotHere);
                    (None, None)
                }
                // "That one, the red cup": a description, with or without a yes in front.
                Ok(Reply::Describes(d)) | Ok(Reply::YesNo(_, Some(d))) => {
                    self.state.answered_open();
                    heard = Some(self.described(d));
                    (None, None)
                }
                // A bare yes or no says nothing about which one: asked again, never guessed.
                Ok(Reply::YesNo(_, None)) => {
                    self.state.questions_asked += 1;
                    (
                        None,
                        Some(format!(
                            "\"{text}\" answers no open question: a description of the object was expected"
                        )),
                    )
                }
                Err(e) => {
                    self.state.questions_asked += 1;
                    (None, Some(e))
                }
            },
            PlanInput::Acted { action, removed } => {
                if let Action::Grasp { object, .. } = action {
                    self.state.grasped(*object, *removed);
                }
                (None, None)
            }
        };
        StepRecord {
            input: input.clone(),
            output: PlanOutput {
                decision,
                rejected,
                heard,
            },
        }
    }
}

impl Task for PlanningTask {
    const KIND: TaskKind = TaskKind::Plan;
    type Input = PlanInput;
    type Output = PlanOutput;
    /// No clock inside: the same inputs give the same decisions, whenever they arrive.
    fn step(&mut self, _: &Context, input: &PlanInput) -> PlanOutput {
        self.on_input(input).output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(model: ObservationModel) -> PlanningTask {
        let cfg = crate::defaults::planner_config(None).unwrap();
        PlanningTask::new(cfg, model, Policy::Full, 1, "the cup")
    }

    fn open(t: &mut PlanningTask, said: &str) -> PlanOutput {
        t.on_input(&PlanInput::OpenAnswer { text: said.into() })
            .output
    }

    #[test]
    fn a_reply_to_the_open_question_is_a_description_for_the_request_or_the_end() {
        let mut t = task(crate::defaults::observation_model(None).unwrap());
        // The simulator's model measures no resolution rate: the planner is offered none.
        assert_eq!(t.state.open_question_resolves, None);
        let out = open(&mut t, "The red one, please.");
        assert_eq!(
            out.heard,
            Some(Heard::Description("the red one please".into()))
        );
        assert_eq!((out.decision, out.rejected), (None, None));
        assert_eq!(t.expression(), "the cup, the red one please");
        assert_eq!(
            (t.state.questions_asked, t.state.open_questions_asked),
            (1, 1)
        );
        // A yes or no in front of a description: the description counts.
        let out = open(&mut t, "no, the one on the left");
        assert_eq!(
            out.heard,
            Some(Heard::Description("the one on the left".into()))
        );
        // A bare yes says nothing about which one: refused, and it spends no open question.
        let out = open(&mut t, "yes");
        assert!(out.rejected.unwrap().contains("description"));
        assert_eq!(out.heard, None);
        assert_eq!(
            (t.state.questions_asked, t.state.open_questions_asked),
            (3, 2)
        );
        assert_eq!(t.descriptions.len(), 2);
        // "It isn't here" ends the episode, as after any question.
        assert_eq!(open(&mut t, "It isn't here.").heard, Some(Heard::NotHere));
    }

    #[test]
    fn the_camera_model_offers_the_open_question_at_its_measured_rate() {
        let text = crate::defaults::OBSERVATION_MODEL_CAMERA_JSON;
        let samples: invigorate_planner::ObservationSamples = serde_json::from_str(text).unwrap();
        let o = samples.open_question.expect("measured by ground fit-model");
        let t = task(ObservationModel::from_json(text).unwrap());
        let r = t.state.open_question_resolves.unwrap();
        assert!(
            (r - (o.resolved as f64 + 1.0) / (o.asked as f64 + 2.0)).abs() < 1e-12,
            "{r}"
        );
        assert_eq!(t.state.request().open_question_resolves, Some(r));
    }
}
