//! One planning step, the same for every caller: the appliance's plan task, `invigorate plan` and the
//! benchmark all drive a [`PlanningState`], so the paper's table measures the loop the robot runs.
//!
//! A step is: fold in what arrived (a percept with its captions' interpretations, an answer, the
//! outcome of a grasp), then [`PlanningState::decide`]. The planner's Monte Carlo seed for decision
//! `k` of an episode is [`decision_seed`]`(episode_seed, k)`, whoever calls.

use std::collections::BTreeMap;

use invigorate_msg::{Answer, Interpretation, ObjectId, Percept, Question};
use serde::{Deserialize, Serialize};

use crate::belief::Belief;
use crate::config::PlannerConfig;
use crate::error::PlanError;
use crate::obs_model::ObservationModel;
use crate::policy::{plan, Decision, PlanRequest, Policy};

/// SplitMix64 of (seed, index): independent streams per case, per step and per decision.
pub fn mix(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The planner seed of decision `k` (0-based) of an episode seeded `episode_seed`. The offset keeps
/// these streams apart from the per-step perception streams `mix(seed, step + 1)`.
pub fn decision_seed(episode_seed: u64, k: u64) -> u64 {
    mix(episode_seed, 1000 + k)
}

/// Everything the planner keeps across the steps of one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningState {
    pub policy: Policy,
    pub episode_seed: u64,
    pub belief: Belief,
    /// Questions put to the person so far (answered or not).
    pub questions_asked: usize,
    /// Decisions made so far; the next one is seeded with `decision_seed(episode_seed, decisions)`.
    pub decisions: u64,
    /// Q-Net's critic on the latest percept: how the person would take each object's caption. Only
    /// the no-pointing policy asks by caption alone, so only it reads them.
    #[serde(default)]
    pub interpretations: BTreeMap<ObjectId, Vec<Interpretation>>,
    /// Open questions the person answered with a description (or with "it isn't here").
    #[serde(default)]
    pub open_questions_asked: usize,
    /// The observation model's P(a second description singles out the target): set where the
    /// model measured it, and only then is the open question an option.
    #[serde(default)]
    pub open_question_resolves: Option<f64>,
}

impl PlanningState {
    pub fn new(policy: Policy, episode_seed: u64) -> Self {
        PlanningState {
            policy,
            episode_seed,
            belief: Belief::default(),
            questions_asked: 0,
            decisions: 0,
            interpretations: BTreeMap::new(),
            open_questions_asked: 0,
            open_question_resolves: None,
        }
    }

    /// A state whose open question is valued with `model`'s measured resolution rate, if it has one.
    pub fn with_model(policy: Policy, episode_seed: u64, model: &ObservationModel) -> Self {
        PlanningState {
            open_question_resolves: model.open_question_resolves(),
            ..Self::new(policy, episode_seed)
        }
    }

    /// Bayes update with one complete percept; the interpretations replace the previous percept's.
    /// A rejected percept leaves the state as it was.
    pub fn observe(
        &mut self,
        cfg: &PlannerConfig,
        model: &ObservationModel,
        percept: &Percept,
        interpretations: BTreeMap<ObjectId, Vec<Interpretation>>,
    ) -> Result<(), PlanError> {
        for (id, list) in &interpretations {
            for (k, e) in list.iter().enumerate() {
                if !percept.objects.contains(&e.object) || !percept.objects.contains(id) {
                    return Err(PlanError::UnknownObject {
                        field: format!("interpretations[{id}][{k}]"),
                        id: e.object,
                    });
                }
            }
        }
        self.belief
            .observe(cfg, model, percept, self.policy.memory())?;
        self.interpretations = interpretations;
        Ok(())
    }

    /// The person's answer (the textual observation model). It counts as a question asked even when
    /// it is rejected. Returns an extra description to re-ground, if the person gave one.
    pub fn answer(
        &mut self,
        cfg: &PlannerConfig,
        answer: &Answer,
    ) -> Result<Option<String>, PlanError> {
        self.questions_asked += 1;
        self.belief.answer(cfg, answer, self.policy.memory())
    }

    /// The person answered the open question with a description (to re-ground with the request) or
    /// with "it isn't here".
    pub fn answered_open(&mut self) {
        self.questions_asked += 1;
        self.open_questions_asked += 1;
    }

    /// A grasp finished: an object that left the table (or that the gripper found nothing behind)
    /// leaves the belief. The next decision waits for a new percept, so the old captions go too.
    pub fn grasped(&mut self, object: ObjectId, gone: bool) {
        if gone {
            self.belief.remove(object);
        }
        self.interpretations.clear();
    }

    /// The request for the next decision: its seed, the question budget, the interpretations the
    /// policy uses.
    pub fn request(&self) -> PlanRequest {
        let mut req = PlanRequest::new(
            self.policy,
            decision_seed(self.episode_seed, self.decisions),
        );
        req.questions_asked = self.questions_asked;
        req.open_questions_asked = self.open_questions_asked;
        req.open_question_resolves = self.open_question_resolves;
        if !self.policy.points() {
            req.interpretations = self.interpretations.clone();
        }
        req
    }

    /// The next action. Pure in the state: the same state gives a bit-identical decision.
    pub fn decide(&mut self, cfg: &PlannerConfig) -> Result<Decision, PlanError> {
        let d = plan(cfg, &self.belief, &self.request())?;
        self.decisions += 1;
        Ok(d)
    }

    /// The question for `Action::Ask { object, pointing }`, as the person hears it and as the
    /// answer's observation model reads it.
    pub fn question(&self, object: ObjectId, pointing: bool, caption: Option<String>) -> Question {
        Question {
            object,
            pointing,
            interpretation: (!pointing)
                .then(|| self.interpretations.get(&object).cloned())
                .flatten(),
            caption,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use invigorate_msg::{GroundingScore, Response};

    fn percept() -> Percept {
        Percept {
            objects: vec![1, 2],
            grounding: vec![
                GroundingScore {
                    object: 1,
                    score: 0.9,
                    subject_class_score: None,
                },
                GroundingScore {
                    object: 2,
                    score: 0.85,
                    subject_class_score: None,
                },
            ],
            relations: vec![],
            stated: None,
        }
    }

    fn model() -> ObservationModel {
        ObservationModel::from_json(include_str!("../../../config/observation-model.json"))
            .expect("the shipped samples")
    }

    #[test]
    fn split_mix_matches_the_reference_constants() {
        // SplitMix64 (Steele, Lea, Flood 2014) seeded with 0: the first output is 0xE220A8397B1DCDAF.
        assert_eq!(mix(0, 1), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn each_decision_gets_its_own_seed_and_the_counter_advances() {
        let cfg = PlannerConfig::default();
        let mut s = PlanningState::new(Policy::Full, 7);
        s.observe(&cfg, &model(), &percept(), BTreeMap::new())
            .unwrap();
        assert_eq!(s.request().seed, decision_seed(7, 0));
        s.decide(&cfg).unwrap();
        assert_eq!(s.decisions, 1);
        assert_eq!(s.request().seed, decision_seed(7, 1));
        assert_ne!(decision_seed(7, 0), decision_seed(7, 1));
    }

    #[test]
    fn only_the_no_pointing_policy_reads_the_interpretations() {
        let cfg = PlannerConfig::default();
        let interp: BTreeMap<_, _> = [(
            1,
            vec![
                Interpretation { object: 1, p: 0.6 },
                Interpretation { object: 2, p: 0.4 },
            ],
        )]
        .into();
        for (policy, used) in [(Policy::Full, false), (Policy::NoPointing, true)] {
            let mut s = PlanningState::new(policy, 1);
            s.observe(&cfg, &model(), &percept(), interp.clone())
                .unwrap();
            assert_eq!(s.request().interpretations.contains_key(&1), used);
            let q = s.question(1, policy.points(), None);
            assert_eq!(q.interpretation.is_some(), used, "{policy:?}");
        }
    }

    #[test]
    fn an_interpretation_naming_an_absent_object_is_refused_and_changes_nothing() {
        let cfg = PlannerConfig::default();
        let mut s = PlanningState::new(Policy::NoPointing, 1);
        let bad: BTreeMap<_, _> = [(1, vec![Interpretation { object: 9, p: 1.0 }])].into();
        let err = s.observe(&cfg, &model(), &percept(), bad).unwrap_err();
        assert!(err.to_string().contains("interpretations[1][0]"), "{err}");
        assert_eq!(s, PlanningState::new(Policy::NoPointing, 1));
    }

    #[test]
    fn a_rejected_answer_still_counts_as_a_question_and_a_grasp_drops_the_object() {
        let cfg = PlannerConfig::default();
        let mut s = PlanningState::new(Policy::Full, 1);
        s.observe(&cfg, &model(), &percept(), BTreeMap::new())
            .unwrap();
        let about = |s: &PlanningState, object| Answer {
            question: s.question(object, true, None),
            response: Response::Yes,
            extra: None,
        };
        let first = about(&s, 1);
        s.answer(&cfg, &first).unwrap();
        // "yes" to 2 after "yes" to 1 contradicts: rejected, still asked.
        let second = about(&s, 2);
        assert!(s.answer(&cfg, &second).is_err());
        assert_eq!(s.questions_asked, 2);
        s.grasped(1, true);
        assert_eq!(s.belief.ids(), vec![2]);
        s.grasped(2, false);
        assert_eq!(s.belief.ids(), vec![2]);
    }
}
