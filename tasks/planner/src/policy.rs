//! One decision: the paper's policy and the rows of its ablation table.

use std::collections::BTreeMap;

use invigorate_msg::{Action, Goal, Interpretation, ObjectId, Question};
use serde::{Deserialize, Serialize};

use crate::belief::{interpretation_vector, Belief, Memory};
use crate::config::PlannerConfig;
use crate::error::{check_range, PlanError};
use crate::grasp_macros::{first_grasp, Exposure, GraphSamples};
use crate::search::{AskOption, OpenOption, TreeSearch};
use crate::targets::target_distribution;

#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Policy {
    /// INVIGORATE: belief tracking with full history, pointed questions, tree search.
    Full,
    /// Never asks; keeps the visual history.
    NoInteraction,
    /// Asks without pointing: the person resolves the caption (see `PlanRequest::interpretations`).
    NoPointing,
    /// Remembers only the latest image and the latest answer.
    NoHistory,
    /// Remembers the answers but only the latest image.
    NoVisualHistory,
    /// Two-class K-means over the grasp macros' values instead of tree search.
    NoTreeSearch,
    /// MAttNet+VMRN: the most likely target by the latest grounding scores, the most likely blocking
    /// order, never asks, never clears.
    Greedy,
}

impl Policy {
    pub const ALL: [Policy; 7] = [
        Policy::Greedy,
        Policy::NoInteraction,
        Policy::NoPointing,
        Policy::NoHistory,
        Policy::NoVisualHistory,
        Policy::NoTreeSearch,
        Policy::Full,
    ];

    pub fn memory(self) -> Memory {
        match self {
            Policy::NoHistory | Policy::Greedy => Memory::Latest,
            Policy::NoVisualHistory => Memory::AnswersOnly,
            _ => Memory::Full,
        }
    }

    pub fn asks(self) -> bool {
        !matches!(self, Policy::NoInteraction | Policy::Greedy)
    }

    pub fn points(self) -> bool {
        self != Policy::NoPointing
    }

    /// The row name of the paper's table.
    pub fn label(self) -> &'static str {
        match self {
            Policy::Full => "INVIGORATE",
            Policy::NoInteraction => "w/o interaction",
            Policy::NoPointing => "w/o pointing",
            Policy::NoHistory => "w/o history",
            Policy::NoVisualHistory => "w/o visual history",
            Policy::NoTreeSearch => "w/o tree search",
            Policy::Greedy => "MAttNet+VMRN",
        }
    }
}

impl std::str::FromStr for Policy {
    type Err = PlanError;
    fn from_str(s: &str) -> Result<Self, PlanError> {
        serde_json::from_value(serde_json::Value::String(s.replace('-', "_"))).map_err(|_| {
            PlanError::invalid(
                "policy",
                format!(
                    "unknown policy '{s}' (one of full, no_interaction, no_pointing, no_history, \
                     no_visual_history, no_tree_search, greedy)"
                ),
            )
        })
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanRequest {
    pub policy: Policy,
    /// Seeds the blocking-graph samples; the decision is a pure function of (config, belief, request).
    #[serde(default)]
    pub seed: u64,
    /// Questions already asked in this episode (the budget is `max_questions`).
    #[serde(default)]
    pub questions_asked: usize,
    /// For questions without pointing: how the caption of each object is understood (object -> its
    /// interpretation over the objects). Objects missing here are assumed understood as themselves.
    #[serde(default)]
    pub interpretations: BTreeMap<ObjectId, Vec<Interpretation>>,
    /// P(a second description singles out the target), from the observation model; None: the
    /// open question is not an option.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub open_question_resolves: Option<f64>,
    /// Open questions already asked in this episode (the budget is `max_open_questions`).
    #[serde(default)]
    pub open_questions_asked: usize,
}

impl PlanRequest {
    pub fn new(policy: Policy, seed: u64) -> Self {
        PlanRequest {
            policy,
            seed,
            questions_asked: 0,
            interpretations: BTreeMap::new(),
            open_question_resolves: None,
            open_questions_asked: 0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Choice {
    Ask { object: ObjectId, pointing: bool },
    AskOpen,
    GraspMacro { goal: Goal },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ActionValue {
    #[serde(flatten)]
    pub choice: Choice,
    pub value: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct GoalProbability {
    pub goal: Goal,
    pub p: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct MacroPlan {
    pub goal: Goal,
    /// The macro's first grasp (the one executed if this macro is chosen).
    pub first_grasp: Option<ObjectId>,
    /// P(first_grasp is exposed and blocks the goal, or is the goal).
    pub p: f64,
    /// Sampled graphs the estimate rests on.
    pub samples: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Decision {
    pub policy: Policy,
    pub action: Action,
    /// Expected cumulative reward of `action`.
    pub value: f64,
    pub action_values: Vec<ActionValue>,
    /// pi: objects in id order, then the hidden node.
    pub targets: Vec<GoalProbability>,
    pub macros: Vec<MacroPlan>,
    /// The chosen macro's whole grasp sequence (only its first grasp is executed, then re-plan).
    pub sequence: Vec<ObjectId>,
    pub questions_left: usize,
}

/// Chooses the next action. A pure function: same inputs, bit-identical decision.
pub fn plan(
    cfg: &PlannerConfig,
    belief: &Belief,
    req: &PlanRequest,
) -> Result<Decision, PlanError> {
    cfg.validate()?;
    belief.validate()?;
    if let Some(r) = req.open_question_resolves {
        check_range("request.open_question_resolves", r, 0.0, 1.0)?;
    }
    let ids = belief.ids();
    let n = ids.len();
    let pi = target_distribution(
        &belief
            .objects
            .iter()
            .map(|o| o.target())
            .collect::<Vec<_>>(),
    );
    let goal_of = |t: usize| {
        if t < n {
            Goal::Object(ids[t])
        } else {
            Goal::Hidden
        }
    };
    let targets = (0..=n)
        .map(|t| GoalProbability {
            goal: goal_of(t),
            p: pi[t],
        })
        .collect();
    let questions_left = cfg.max_questions.saturating_sub(req.questions_asked);

    let samples = GraphSamples::draw(belief, cfg.hidden_relation_prior, cfg.mc_samples, req.seed);
    let shared = samples.exposure(0);
    let macro_plan = |t: usize, e: &Exposure| {
        let a = (n > 0).then(|| first_grasp(e, t, n, 0));
        MacroPlan {
            goal: goal_of(t),
            first_grasp: a.map(|a| ids[a]),
            p: a.map_or(0.0, |a| e.p[a]),
            samples: e.accepted,
        }
    };
    let mut macros: Vec<MacroPlan> = (0..=n).map(|t| macro_plan(t, &shared[t])).collect();
    // Where the person said what lies on the target, the words hold only if that object is the
    // target: the macros that are acted on (the likeliest goal's, which `clearing_first` reads,
    // and the chosen one's) are planned on graphs of their own drawn with them; the others are
    // reported as the camera alone has them.
    let mut worded: Vec<(usize, GraphSamples)> = vec![];
    let mut plan_with_words = |t: usize, macros: &mut [MacroPlan]| {
        if n == 0 || worded.iter().any(|(g, _)| *g == t) {
            return;
        }
        if let Some((r, h)) = belief.given_words(t, cfg.hidden_relation_prior[1]) {
            let own = GraphSamples::draw_with(belief, &r, &h, cfg.mc_samples, req.seed);
            macros[t] = macro_plan(t, &own.exposure_of(0, t));
            worded.push((t, own));
        }
    };
    // The greedy baseline follows the camera's scores alone.
    if let Some(t) = likeliest(&pi).filter(|_| req.policy != Policy::Greedy) {
        plan_with_words(t, &mut macros);
    }

    let asks = if req.policy.asks() && questions_left > 0 {
        ask_options(cfg, belief, req)?
    } else {
        vec![]
    };
    // The paper's heuristic (w/o tree search) knows no open question.
    let open = req
        .open_question_resolves
        .filter(|_| {
            req.policy.asks()
                && req.policy != Policy::NoTreeSearch
                && questions_left > 0
                && req.open_questions_asked < cfg.max_open_questions
        })
        .map(|resolves| OpenOption {
            reward: cfg.ask_reward_open,
            resolves,
        });
    let search = TreeSearch {
        asks: &asks,
        open,
        fail_reward: cfg.fail_reward,
        leaf_tolerance: cfg.leaf_tolerance,
    };
    let depth = cfg.depth.min(questions_left);
    let grasp_values: Vec<f64> = pi.iter().map(|p| cfg.fail_reward * (1.0 - p)).collect();
    let mut action_values = Vec::with_capacity(asks.len() + n + 1);
    // Asks come first so that exact ties favour asking (as the original's v6 did).
    for a in &asks {
        let d = if req.policy == Policy::NoTreeSearch {
            1
        } else {
            depth.max(1)
        };
        action_values.push(ActionValue {
            choice: Choice::Ask {
                object: ids[a.object],
                pointing: a.pointed,
            },
            value: search.ask_value(&pi, a, d),
        });
    }
    if let Some(value) = search.open_value(&pi, depth.max(1)) {
        action_values.push(ActionValue {
            choice: Choice::AskOpen,
            value,
        });
    }
    for (t, &v) in grasp_values.iter().enumerate() {
        if t == n && n == 0 {
            break; // nothing to clear
        }
        action_values.push(ActionValue {
            choice: Choice::GraspMacro { goal: goal_of(t) },
            value: v,
        });
    }

    let chosen = match req.policy {
        Policy::Greedy => greedy_choice(belief),
        Policy::NoTreeSearch => kmeans_choice(&grasp_values, &pi, &ids, &asks),
        _ => best(&action_values),
    };
    let chosen = match chosen {
        Some(Choice::Ask { .. } | Choice::AskOpen)
            if cfg.clear_before_asking && !matches!(req.policy, Policy::NoTreeSearch) =>
        {
            clearing_first(cfg, &pi, &macros, belief).or(chosen)
        }
        c => c,
    };
    // A question's value is the one the tree gave it.
    let valued = |c: &Choice| {
        action_values
            .iter()
            .find(|v| v.choice == *c)
            .map_or(0.0, |v| v.value)
    };
    let (action, value, sequence) = match chosen {
        None => (Action::GiveUp, 0.0, vec![]),
        Some(c @ Choice::Ask { object, pointing }) => {
            (Action::Ask { object, pointing }, valued(&c), vec![])
        }
        Some(c @ Choice::AskOpen) => (Action::AskOpen, valued(&c), vec![]),
        Some(Choice::GraspMacro { goal }) => {
            let t = match goal {
                Goal::Object(id) => belief.index_of(id).expect("own id"),
                Goal::Hidden => n,
            };
            let seq: Vec<ObjectId> = if req.policy == Policy::Greedy {
                greedy_sequence(belief, t)
            } else {
                plan_with_words(t, &mut macros);
                let own = worded.iter().find(|(g, _)| *g == t).map(|(_, s)| s);
                own.unwrap_or(&samples)
                    .sequence(t)
                    .into_iter()
                    .map(|a| ids[a])
                    .collect()
            };
            let first = seq[0];
            (
                Action::Grasp {
                    object: first,
                    goal,
                    hand_over: goal == Goal::Object(first),
                },
                grasp_values[t],
                seq,
            )
        }
    };
    Ok(Decision {
        policy: req.policy,
        action,
        value,
        action_values,
        targets,
        macros,
        sequence,
        questions_left,
    })
}

/// The index of the largest pi (the lowest index among equals).
fn likeliest(pi: &[f64]) -> Option<usize> {
    (0..pi.len()).max_by(|&a, &b| pi[a].total_cmp(&pi[b]).then(b.cmp(&a)))
}

/// The most likely goal's macro, when its first grasp only clears an object that is almost surely not
/// the target: a step worth taking before any question.
fn clearing_first(
    cfg: &PlannerConfig,
    pi: &[f64],
    macros: &[MacroPlan],
    belief: &Belief,
) -> Option<Choice> {
    let m = &macros[likeliest(pi)?];
    let first = m.first_grasp?;
    let a = belief.index_of(first)?;
    // p > 0: the sampled graphs put something of `first` over the goal (not the no-evidence fallback).
    (Goal::Object(first) != m.goal && pi[a] <= cfg.clear_max_risk && m.p > 0.0)
        .then_some(Choice::GraspMacro { goal: m.goal })
}

fn ask_options(
    cfg: &PlannerConfig,
    belief: &Belief,
    req: &PlanRequest,
) -> Result<Vec<AskOption>, PlanError> {
    let n = belief.objects.len();
    let pointing = req.policy.points();
    for id in req.interpretations.keys() {
        if belief.index_of(*id).is_none() {
            return Err(PlanError::UnknownObject {
                field: "request.interpretations".into(),
                id: *id,
            });
        }
    }
    (0..n)
        .map(|i| {
            let id = belief.objects[i].id;
            let q = Question {
                object: id,
                pointing,
                interpretation: if pointing {
                    None
                } else {
                    req.interpretations.get(&id).cloned()
                },
                caption: None,
            };
            let mut m = interpretation_vector(belief, &q)?;
            let pointed = m[i] == 1.0;
            m.push(0.0);
            Ok(AskOption {
                object: i,
                m,
                reward: if pointing {
                    cfg.ask_reward_pointing
                } else {
                    cfg.ask_reward_plain
                },
                pointed,
            })
        })
        .collect()
}

fn best(values: &[ActionValue]) -> Option<Choice> {
    let mut best: Option<&ActionValue> = None;
    for v in values {
        if best.is_none_or(|b| v.value > b.value) {
            best = Some(v);
        }
    }
    best.map(|b| b.choice.clone())
}

/// The "w/o tree search" heuristic: split the grasp macros' values into two clusters (exact 1-D
/// 2-means); several macros in the better cluster means the scene is ambiguous, so ask about the most
/// likely object among them, else grasp the best macro.
fn kmeans_choice(
    values: &[f64],
    pi: &[f64],
    ids: &[ObjectId],
    asks: &[AskOption],
) -> Option<Choice> {
    let n = ids.len();
    if n == 0 {
        return None;
    }
    let top = top_cluster(values);
    let best_macro = *top.first().expect("non-empty");
    let goal = |t: usize| {
        if t < n {
            Goal::Object(ids[t])
        } else {
            Goal::Hidden
        }
    };
    if top.len() >= 2 {
        let candidate = top
            .iter()
            .copied()
            .filter(|&t| t < n)
            .max_by(|&a, &b| pi[a].total_cmp(&pi[b]).then(b.cmp(&a)));
        if let Some(a) = candidate.and_then(|t| asks.iter().find(|o| o.object == t)) {
            return Some(Choice::Ask {
                object: ids[a.object],
                pointing: a.pointed,
            });
        }
    }
    Some(Choice::GraspMacro {
        goal: goal(best_macro),
    })
}

/// Indices of the higher cluster of an optimal two-class 1-D k-means, best value first.
pub fn top_cluster(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    let sorted: Vec<f64> = order.iter().map(|&i| values[i]).collect();
    if sorted.len() < 2 || sorted[0] == sorted[sorted.len() - 1] {
        return order; // one cluster: all alike
    }
    let sse = |s: &[f64]| {
        let m = s.iter().sum::<f64>() / s.len() as f64;
        s.iter().map(|v| (v - m) * (v - m)).sum::<f64>()
    };
    let k = (1..sorted.len())
        .min_by(|&a, &b| {
            (sse(&sorted[..a]) + sse(&sorted[a..]))
                .total_cmp(&(sse(&sorted[..b]) + sse(&sorted[b..])))
        })
        .expect("at least two values");
    order.truncate(k);
    order
}

fn greedy_choice(belief: &Belief) -> Option<Choice> {
    let o = belief.objects.iter().max_by(|a, b| {
        let (sa, sb) = (a.last_score.unwrap_or(-1.0), b.last_score.unwrap_or(-1.0));
        sa.total_cmp(&sb).then(b.id.cmp(&a.id))
    })?;
    Some(Choice::GraspMacro {
        goal: Goal::Object(o.id),
    })
}

/// The greedy baseline's order: follow the single most likely relation of every pair.
fn greedy_sequence(belief: &Belief, t: usize) -> Vec<ObjectId> {
    let n = belief.objects.len();
    let mut on_top = vec![0u64; n + 1];
    for r in &belief.relations {
        let s = r.last_scores.unwrap_or(r.p);
        let k = (0..3)
            .max_by(|&a, &b| s[a].total_cmp(&s[b]).then(b.cmp(&a)))
            .expect("3");
        let (a, b) = (belief.index_of(r.a).unwrap(), belief.index_of(r.b).unwrap());
        match k {
            0 => on_top[a] |= 1 << b,
            1 => on_top[b] |= 1 << a,
            _ => {}
        }
    }
    let g = GraphSamples::from_masks(n, on_top);
    let seq = g.sequence(t);
    seq.into_iter().map(|a| belief.objects[a].id).collect()
}
