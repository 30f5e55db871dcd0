//! One episode: a case (scene, target, expression) played by one policy against the simulated person
//! and robot, with every percept, decision, answer and grasp logged.

use std::collections::BTreeMap;

use invigorate_msg::{Action, Interpretation, ObjectId, Question, Response};
use invigorate_planner::{ObservationModel, PlannerConfig, PlanningState, Policy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::config::{BlockedGrasp, SimConfig};
use crate::human::{choose_target, Human, Split};
use crate::language::{Expr, Utterance};
use crate::perception::{Detection, Perception, SimObservation};
use crate::scene::Scene;

/// Everything fixed about the simulated world for a run.
pub struct World {
    pub sim: SimConfig,
    pub camera: Camera,
    pub planner: PlannerConfig,
    pub model: ObservationModel,
}

impl World {
    pub fn new(sim: SimConfig, planner: PlannerConfig, model: ObservationModel) -> World {
        World {
            camera: Camera::new(&sim.camera),
            sim,
            planner,
            model,
        }
    }

    pub fn perception(&self) -> Perception<'_> {
        Perception {
            noise: &self.sim.perception,
            camera: &self.camera,
        }
    }

    /// Q-Net's simulated stand-in on one frame: a caption per detection (drawn from the frame's
    /// stream) and the critic's interpretation of each caption (from its own stream, `critic_stream`).
    pub fn describe(
        &self,
        rng: &mut impl Rng,
        critic_stream: u64,
        scene: &Scene,
        obs: &SimObservation,
    ) -> (Vec<(ObjectId, Utterance)>, Interpretations) {
        let captions: Vec<(ObjectId, Utterance)> = obs
            .detections
            .iter()
            .map(|d| {
                (
                    d.track,
                    caption(rng, scene, d, self.sim.human.caption_quality),
                )
            })
            .collect();
        let mut critic = ChaCha8Rng::seed_from_u64(critic_stream);
        let interpretations = captions
            .iter()
            .map(|(track, c)| {
                (
                    *track,
                    self.perception().interpretation(
                        &mut critic,
                        scene,
                        c,
                        &obs.detections,
                        &self.model,
                    ),
                )
            })
            .collect();
        (captions, interpretations)
    }
}

/// The critic's reading of each object's caption: object -> P(the listener takes it to mean each).
pub type Interpretations = BTreeMap<ObjectId, Vec<Interpretation>>;

/// A test case: the same for every policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    pub index: u64,
    pub seed: u64,
    pub split: Split,
    pub scene: Scene,
    pub human: Human,
}

impl Case {
    pub fn generate(world: &World, seed: u64, index: u64, split: Split) -> Case {
        let case_seed = mix(seed, index);
        let mut rng = ChaCha8Rng::seed_from_u64(case_seed);
        let sc = &world.sim.scene;
        let n = rng.gen_range(sc.min_objects..=sc.max_objects);
        let scene = Scene::generate(&mut rng, &world.sim.table, n, sc.stack_rate);
        let render = world.camera.render(&scene);
        let target = choose_target(&mut rng, &scene, &render, &world.sim.perception, split);
        let human = Human::new(&mut rng, &scene, target, &world.sim.human);
        Case {
            index,
            seed: case_seed,
            split,
            scene,
            human,
        }
    }

    /// A case from a given scene and expression ("the cup under the box"); the target is the first
    /// object the expression fits.
    pub fn with_expression(world: &World, seed: u64, scene: Scene, expr: Expr) -> Option<Case> {
        let target = *expr.fits(&scene).first()?;
        Some(Case {
            index: 0,
            seed,
            split: Split::A,
            scene,
            human: Human {
                target,
                utterance: Utterance::new(expr),
                cfg: world.sim.human.clone(),
            },
        })
    }
}

/// SplitMix64 of (seed, index), the planner's: one mixing rule for every stream.
pub use invigorate_planner::step::mix;

/// The seed of the critic's own random stream for a frame, so describing it never shifts the
/// person's or the detector's draws.
pub fn critic_seed(seed: u64, step: u64) -> u64 {
    mix(seed ^ 0x5145_4E45_5443_5249, step)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    HandedOverTarget,
    HandedOverWrongObject,
    /// The target was removed as a blocker or while clearing.
    TargetCleared,
    GaveUp,
    StepLimit,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum Event {
    Observed {
        step: usize,
        detections: Vec<Detection>,
        /// b(s_i) after the update, by track id, and the hidden node's pi.
        target_belief: Vec<(ObjectId, f64)>,
    },
    Decided {
        step: usize,
        action: Action,
        value: f64,
    },
    Asked {
        step: usize,
        question: String,
        referent: Option<u32>,
        response: Response,
        extra: Option<String>,
        /// Set when the planner rejected the answer (it contradicted earlier ones).
        rejected: Option<String>,
    },
    /// An open question, answered with the request said again.
    AskedOpen { step: usize, said: String },
    Grasped {
        step: usize,
        object: ObjectId,
        truth: Option<u32>,
        /// Objects that fell off it.
        fell: Vec<u32>,
        removed: bool,
    },
    Ended {
        step: usize,
        success: bool,
        reason: EndReason,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    pub case: u64,
    pub split: Split,
    /// The person's target.
    pub target: u32,
    pub policy: Policy,
    pub success: bool,
    pub questions: usize,
    pub grasps: usize,
    pub reward: f64,
    pub reason: EndReason,
    pub log: Vec<Event>,
}

/// The robot's caption of a detected object for a question without pointing: the most specific
/// expression with probability `caption_quality`, else the bare category name.
pub fn caption(rng: &mut impl Rng, scene: &Scene, d: &Detection, quality: f64) -> Utterance {
    let bare = Expr::Bare {
        category: d.label.clone(),
    };
    let e = match d.truth {
        Some(t) if rng.gen::<f64>() < quality => Expr::best_caption(scene, t).unwrap_or(bare),
        _ => bare,
    };
    Utterance::new(e)
}

/// Plays one case with one policy. Deterministic in (world, case, policy).
pub fn run_episode(world: &World, case: &Case, policy: Policy) -> EpisodeResult {
    let mut scene = case.scene.clone();
    let mut human = case.human.clone();
    let mut state = PlanningState::with_model(policy, case.seed, &world.model);
    let perception = world.perception();
    let cfg = &world.planner;
    let mut tracks = crate::perception::Tracks::default();
    let mut log = vec![];
    let (mut grasps, mut reward) = (0usize, 0.0f64);
    let mut observation: Option<SimObservation> = None;
    let mut captions: Vec<(ObjectId, Utterance)> = vec![];
    let mut end = None;
    for step in 0..world.sim.robot.max_steps {
        // The same stream per (case, step) for every policy: paired comparisons share their noise.
        let mut rng = ChaCha8Rng::seed_from_u64(mix(case.seed, step as u64 + 1));
        if observation.is_none() {
            let obs = perception.observe(&mut rng, &scene, &human.utterance, &mut tracks);
            let (c, interpretations) = world.describe(
                &mut rng,
                critic_seed(case.seed, step as u64 + 1),
                &scene,
                &obs,
            );
            captions = c;
            state
                .observe(cfg, &world.model, &obs.percept, interpretations)
                .expect("simulated percepts are well-formed");
            log.push(Event::Observed {
                step,
                detections: obs.detections.clone(),
                target_belief: state
                    .belief
                    .objects
                    .iter()
                    .map(|o| (o.id, o.target()))
                    .collect(),
            });
            observation = Some(obs);
        }
        let obs = observation.as_ref().expect("observed");
        let d = state
            .decide(cfg)
            .expect("the planner accepts its own belief");
        log.push(Event::Decided {
            step,
            action: d.action.clone(),
            value: d.value,
        });
        match d.action {
            Action::Ask { object, pointing } => {
                reward += if pointing {
                    cfg.ask_reward_pointing
                } else {
                    cfg.ask_reward_plain
                };
                let cap = captions.iter().find(|c| c.0 == object).map(|c| &c.1);
                let q = state.question(object, pointing, cap.map(|c| c.text()));
                let q_scene = Question {
                    object: obs.truth_of(object).unwrap_or(u32::MAX),
                    ..q.clone()
                };
                let (mut answer, referent) = human.answer(&mut rng, &scene, &q_scene, cap);
                answer.question = q;
                let rejected = state.answer(cfg, &answer).err().map(|e| e.to_string());
                log.push(Event::Asked {
                    step,
                    question: format!(
                        "Do you mean {}?",
                        cap.map_or_else(|| "this one".to_string(), |c| c.text())
                    ),
                    referent,
                    response: answer.response,
                    extra: answer.extra.clone(),
                    rejected,
                });
            }
            Action::Grasp {
                object, hand_over, ..
            } => {
                grasps += 1;
                let truth = obs.truth_of(object);
                let (fell, removed) = match truth {
                    None => (vec![], false), // a false positive: the gripper closes on nothing
                    Some(t) => {
                        let blocked = !scene.resting_on(t).is_empty();
                        if blocked && world.sim.robot.blocked_grasp == BlockedGrasp::Fail {
                            (vec![], false)
                        } else {
                            (scene.remove(t), true)
                        }
                    }
                };
                log.push(Event::Grasped {
                    step,
                    object,
                    truth,
                    fell,
                    removed,
                });
                if removed && truth == Some(human.target) {
                    end = Some((
                        step,
                        if hand_over {
                            EndReason::HandedOverTarget
                        } else {
                            EndReason::TargetCleared
                        },
                    ));
                } else if removed && hand_over {
                    end = Some((step, EndReason::HandedOverWrongObject));
                }
                state.grasped(object, removed || truth.is_none());
                observation = None;
            }
            Action::AskOpen => {
                // Only a model with a measured resolution rate offers the open question (the
                // simulator's synthetic one has none). The simulated person has no other words for
                // the target: they say the request again, which re-grounds to what it was.
                reward += cfg.ask_reward_open;
                state.answered_open();
                log.push(Event::AskedOpen {
                    step,
                    said: human.utterance.text(),
                });
                observation = None;
            }
            Action::GiveUp => end = Some((step, EndReason::GaveUp)),
        }
        if end.is_some() {
            break;
        }
    }
    let (step, reason) = end.unwrap_or((world.sim.robot.max_steps, EndReason::StepLimit));
    let success = reason == EndReason::HandedOverTarget;
    if !success {
        reward += cfg.fail_reward;
    }
    log.push(Event::Ended {
        step,
        success,
        reason,
    });
    EpisodeResult {
        case: case.index,
        split: case.split,
        target: case.human.target,
        policy,
        success,
        questions: state.questions_asked,
        grasps,
        reward,
        reason,
        log,
    }
}
