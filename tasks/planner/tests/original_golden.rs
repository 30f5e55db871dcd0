//! Our planner against the original INVIGORATE planner (RSS 2021 code, AdaCompNUS/INVIGORATE,
//! src/invigorate/invigorate.py, `Invigorate._decision_making_pomdp`), run on the same synthetic
//! belief states. Golden file made by tools/golden/planner_golden.py, which imports the original
//! (nothing of it is copied here or there) and documents every choice below in its docstring.
//!
//! ## The mapping
//!
//! A state is N objects (2..6) with a per-object target probability p_i (the original's p_cand, our
//! `visual` with `answers = [1, 1]`; an object denied by an earlier pointed "no" is the original's
//! p_cand = 0 and our `answers = [0, 1]`) and per pair a < b the triple [a under b, a on b, none]
//! (the original's rel_prob[:, a, b] = [parent, child, none]; a parent lies under its child).
//!
//! The original plans on an (N + 1)-vector target_prob, the last entry the virtual "not detected"
//! node: E[s_i / sum(s)] over Bernoulli(p) target sets, estimated from 100,000 samples, each object's
//! entry clipped to [0.01, 0.99], the virtual node taking what is left. Ours derives the same
//! expectation exactly (`target_distribution`, pi_hidden = prod(1 - b_i)) without that clip. So the
//! golden file has, per state:
//! - `exact`: the original planner fed the exact expectation, i.e. the very distribution our planner
//!   derives from the Belief: the planners alone, on every state. Its action values do not depend on
//!   any seed (the original's grasp value is -10 (1 - max target_prob) and its tree works on
//!   target_prob alone; the sampled graphs only pick which object the grasp macro grasps first).
//! - `pipeline`: the original end to end from p_cand (its own target_prob estimator, then the
//!   planner), repeated with 8 torch seeds: mean and standard deviation of every action value.
//!   States where the original's clip changes the distribution (`clip_binds`: a denied object,
//!   which the clip lifts to 0.01, or an entry within 4 standard errors of 0.01 or 0.99) differ by
//!   design and are left out of the pipeline comparison (counted in the summary).
//!
//! Actions: the original's values are [grasp macro of argmax target_prob, ask object 0 .. N-1];
//! its grasp value is our best `GraspMacro` value (ours lists one per goal, all of the form
//! fail (1 - pi_goal)), its ask i is our `Ask { object: i }`. Its action index a is "grasp object a
//! and end" (a < N, ours `Grasp { object: a, goal: Object(a), hand_over: true }`), "grasp object
//! a - N and continue" (N <= a < 2N, ours `Grasp { object: a - N, hand_over: false }`) or "ask
//! object a - 2N".
//!
//! ## Look-ahead depth: a disagreement in config/planner.toml
//!
//! The original's POLICY_TREE_MAX_DEPTH = 3 counts tree levels: its estimate_q_vec asks at levels 0
//! and 1 and only grasps at level 2, so its tree holds at most 2 questions. Our `depth` counts
//! questions. config/planner.toml shipped `depth = 3` until this golden file showed that it looked
//! one question further than the original (the action values of 186 of the 300 states and the
//! chosen action of 3 differed); it now ships `depth = 2`, and `shipped_depth_matches_the_original`
//! runs the shipped file unchanged against the golden file.
//!
//! ## Differences by design (excluded, with counts in the summary)
//!
//! 1. The clip of the target distribution (above): pipeline comparisons skip `clip_binds` states.
//! 2. The original means to reject, at the top level, sampled graphs in which nothing lies on the
//!    virtual node, but that test is dead code (`removed` is set to `[]` just before
//!    `if removed is None and ...`). Its macro for the virtual goal then counts the virtual node as
//!    exposed when nothing lies on it, may start with the virtual node itself, and
//!    `_decision_making_pomdp` returns that as action index N, which the original's own
//!    `parse_action` reads as "grasp object 0 and continue": an index accident, not a decision.
//!    Ours applies the rejection. The exposure estimates are compared through the exact relation
//!    between the two (ours = original / (1 - original's virtual-node entry), the golden's
//!    `hidden_cond`); where the original's chosen action is that accident, only the choice of the
//!    grasp macro (the hidden goal) is compared, not the object.
//! 3. After its first grasp the original's macro for the virtual goal stops as soon as the virtual
//!    node is the likeliest exposed node; ours clears until nothing is left. Only the first grasp
//!    is executed before re-planning, so sequences are reported, not asserted.
//!
//! ## Tolerances
//!
//! - 1e-5 absolute on action values: the original rounds them to float32 (`torch.tensor([x])` and
//!   `torch.Tensor(list)` default to float32) at each of the <= 3 tree levels; values are at most 10
//!   in magnitude, float32's relative step is 6e-8, so the rounding is below 2e-6.
//! - pipeline: |ours - original mean| <= 4 sigma + 1e-5, sigma the standard deviation of one
//!   original run (the brief's 4 sigma; ours has no noise in its values, so this is generous by
//!   sqrt(8) against the standard error of the mean; the summary reports both).
//! - exposure estimates (both sides sample 1000 graphs): 4 combined standard errors (ours binomial
//!   on its accepted count, the original's mean over 9 runs) plus one sample's worth (1 / accepted)
//!   for the discreteness of counts near 0 and 1; the first grasp must agree where the original's
//!   two best candidates differ by more than 4 combined standard deviations of one run (both sides
//!   are noisy here, and there are N + 1 macros per state: 3 sigma would flip about once in
//!   700 checks by chance alone).
//! - action choice: where the original's best two values differ by more than 3 times their combined
//!   noise (pipeline) or by more than 2e-5 (exact, float32 rounding), ours chooses the same action.

use invigorate_msg::{Action, Goal};
use invigorate_planner::grasp_macros::{Exposure, GraphSamples};
use invigorate_planner::{
    plan, target_distribution, Belief, Choice, Decision, ObjectBelief, PairBelief, PlanRequest,
    PlannerConfig, Policy,
};
use serde::Deserialize;

const GOLDEN: &str = include_str!("data/original_planner_golden.json");
const VALUE_TOL: f64 = 1e-5;

#[derive(Deserialize)]
struct Golden {
    original: Original,
    seeds_per_state: usize,
    states: Vec<State>,
}

#[derive(Deserialize)]
#[allow(non_snake_case)]
struct Original {
    commit: Option<String>,
    POLICY_TREE_MAX_DEPTH: usize,
    PENALTY_FOR_ASKING: f64,
    PENALTY_FOR_FAIL: f64,
    graph_samples: usize,
}

#[derive(Deserialize)]
struct Rel {
    a: u32,
    b: u32,
    p: [f64; 3],
}

#[derive(Deserialize)]
struct Exact {
    q: Vec<f64>,
    action: usize,
}

#[derive(Deserialize)]
struct Pipeline {
    target_prob_mean: Vec<f64>,
    target_prob_std: Vec<f64>,
    q_mean: Vec<f64>,
    q_std: Vec<f64>,
    actions: Vec<usize>,
}

#[derive(Deserialize)]
struct Seq {
    seq: Vec<usize>,
    count: usize,
}

#[derive(Deserialize)]
struct State {
    id: u64,
    n: usize,
    p: Vec<f64>,
    denied: Vec<bool>,
    relations: Vec<Rel>,
    target_exact: Vec<f64>,
    clip_binds: bool,
    exact: Exact,
    pipeline: Pipeline,
    leaf_desc_mean: Vec<Vec<f64>>,
    leaf_desc_std: Vec<Vec<f64>>,
    hidden_cond_mean: Vec<f64>,
    hidden_cond_std: Vec<f64>,
    seq: Vec<Seq>,
}

fn golden() -> Golden {
    serde_json::from_str(GOLDEN).expect("golden file parses")
}

/// config/planner.toml with our `clear_before_asking` off (not the paper's) and the look-ahead set
/// to the original's: see `depth_counts_questions_not_tree_levels`.
fn config(g: &Golden) -> PlannerConfig {
    let mut cfg = PlannerConfig::from_toml(include_str!("../../../config/planner.toml"))
        .expect("shipped config");
    cfg.clear_before_asking = false;
    cfg.depth = original_questions(g);
    cfg
}

/// Questions the original's tree can ask: its estimate_q_vec asks at levels 0 .. MAX_DEPTH - 2 and
/// only grasps at level MAX_DEPTH - 1.
fn original_questions(g: &Golden) -> usize {
    g.original.POLICY_TREE_MAX_DEPTH - 1
}

fn belief(s: &State) -> Belief {
    let objects = (0..s.n)
        .map(|i| ObjectBelief {
            id: i as u32,
            visual: s.p[i],
            answers: if s.denied[i] { [0.0, 1.0] } else { [1.0, 1.0] },
            last_score: None,
        })
        .collect();
    let relations = s
        .relations
        .iter()
        .map(|r| PairBelief {
            a: r.a,
            b: r.b,
            p: r.p,
            last_scores: None,
        })
        .collect();
    let b = Belief {
        objects,
        relations,
        ..Default::default()
    };
    b.validate().expect("golden state is a valid belief");
    b
}

struct Ours {
    decision: Decision,
    /// [grasp (best macro), ask 0, .., ask N-1], the original's order.
    q: Vec<f64>,
    exposure: Vec<Exposure>,
    samples: GraphSamples,
}

fn ours(cfg: &PlannerConfig, s: &State) -> Ours {
    let b = belief(s);
    let req = PlanRequest::new(Policy::Full, s.id);
    let decision = plan(cfg, &b, &req).expect("plans");
    let mut q = vec![f64::NEG_INFINITY; s.n + 1];
    for v in &decision.action_values {
        match v.choice {
            Choice::GraspMacro { .. } => q[0] = q[0].max(v.value),
            Choice::Ask { object, pointing } => {
                assert!(pointing, "policy Full points");
                q[1 + object as usize] = v.value;
            }
            Choice::AskOpen => {
                panic!("the original has no open question, nor a request that offers one")
            }
        }
    }
    assert!(q.iter().all(|v| v.is_finite()), "state {}: {q:?}", s.id);
    // The same draw as plan's (same belief, prior, sample count and seed).
    let samples = GraphSamples::draw(&b, cfg.hidden_relation_prior, cfg.mc_samples, s.id);
    let exposure = samples.exposure(0);
    Ours {
        decision,
        q,
        exposure,
        samples,
    }
}

/// The original's action in our terms. `None` for the virtual-node accident (difference 2).
#[derive(Debug, PartialEq)]
enum Orig {
    GraspEnd(u32),
    GraspContinue(u32),
    Ask(u32),
}

fn original_action(s: &State, a: usize) -> Option<Orig> {
    let n = s.n;
    let hidden_first = argmax(&s.target_exact) == n && s.seq[n].seq.first() == Some(&n);
    if a == n && hidden_first {
        return None;
    }
    Some(if a < n {
        Orig::GraspEnd(a as u32)
    } else if a < 2 * n {
        Orig::GraspContinue((a - n) as u32)
    } else {
        Orig::Ask((a - 2 * n) as u32)
    })
}

fn ours_as_orig(a: &Action) -> Orig {
    match *a {
        Action::Ask { object, .. } => Orig::Ask(object),
        Action::Grasp {
            object, hand_over, ..
        } => {
            if hand_over {
                Orig::GraspEnd(object)
            } else {
                Orig::GraspContinue(object)
            }
        }
        Action::GiveUp => panic!("gave up with objects present"),
        Action::AskOpen => panic!("no open question without a measured resolution rate"),
    }
}

/// Index of the largest value, the first on ties (torch.argmax / numpy.argmax).
fn argmax(v: &[f64]) -> usize {
    let mut b = 0;
    for i in 1..v.len() {
        if v[i] > v[b] {
            b = i;
        }
    }
    b
}

/// (best, second best) indices.
fn top_two(v: &[f64]) -> (usize, usize) {
    let b = argmax(v);
    let mut s = if b == 0 { 1 } else { 0 };
    for i in 0..v.len() {
        if i != b && v[i] > v[s] {
            s = i;
        }
    }
    (b, s)
}

#[test]
fn constants_match_the_original() {
    let g = golden();
    let cfg = PlannerConfig::from_toml(include_str!("../../../config/planner.toml")).unwrap();
    assert_eq!(cfg.fail_reward, g.original.PENALTY_FOR_FAIL);
    assert_eq!(cfg.ask_reward_pointing, g.original.PENALTY_FOR_ASKING);
    assert_eq!(cfg.mc_samples, g.original.graph_samples);
    // The original's one-hot test |v - 1| < 1e-2, and its virtual-node prior [parent 0, child 1/3,
    // none 2/3].
    assert_eq!(cfg.leaf_tolerance, 0.01);
    for (x, y) in cfg
        .hidden_relation_prior
        .iter()
        .zip([0.0, 1.0 / 3.0, 2.0 / 3.0])
    {
        assert!((x - y).abs() < 1e-15, "{:?}", cfg.hidden_relation_prior);
    }
    // The original has no per-episode question budget; ours caps the look-ahead at the questions
    // left, which binds only once max_questions - depth questions have been asked.
    assert!(cfg.max_questions >= original_questions(&g));
    assert!(g.original.commit.is_some());
}

/// The original's POLICY_TREE_MAX_DEPTH = 3 counts tree levels: questions at levels 0 and 1, only
/// the grasp at level 2, so at most 2 questions. Our `depth` counts questions. This pins the
/// difference on one hand-computed state (four equally likely objects, 0.225 each, hidden 0.1):
/// asking is worth -6.8 with two questions (the original's logged value) and -5.66... with three.
#[test]
fn depth_counts_questions_not_tree_levels() {
    let g = golden();
    use invigorate_planner::search::{AskOption, TreeSearch};
    let pi = [0.225, 0.225, 0.225, 0.225, 0.1];
    let asks: Vec<AskOption> = (0..4)
        .map(|i| {
            let mut m = vec![0.0; 5];
            m[i] = 1.0;
            AskOption {
                object: i,
                m,
                reward: -2.0,
                pointed: true,
            }
        })
        .collect();
    let t = TreeSearch {
        asks: &asks,
        open: None,
        fail_reward: -10.0,
        leaf_tolerance: 0.01,
    };
    let two = t.ask_value(&pi, &asks[0], original_questions(&g));
    assert!((two - -6.8).abs() < 1e-9, "{two}");
    let three = t.ask_value(&pi, &asks[0], 3);
    assert!(three > two + 1.0, "{three}");
    assert_eq!(config(&g).depth, 2);
}

/// The shipped config/planner.toml, unchanged but for `clear_before_asking` (ours, off in the
/// original), chooses the original's actions with its values: it once said depth = 3 (three
/// questions, one more than the original's POLICY_TREE_MAX_DEPTH = 3 levels allow).
#[test]
fn shipped_depth_matches_the_original() {
    let g = golden();
    let mut cfg = PlannerConfig::from_toml(include_str!("../../../config/planner.toml")).unwrap();
    cfg.clear_before_asking = false;
    let (mut values, mut actions) = (vec![], vec![]);
    for s in &g.states {
        let o = ours(&cfg, s);
        if o.q
            .iter()
            .zip(&s.exact.q)
            .any(|(x, y)| (x - y).abs() > VALUE_TOL)
        {
            values.push(s.id);
        }
        let (b, sb) = top_two(&s.exact.q);
        if s.exact.q[b] - s.exact.q[sb] > 2.0 * VALUE_TOL {
            let same = if b == 0 {
                matches!(o.decision.action, Action::Grasp { .. })
            } else {
                ours_as_orig(&o.decision.action) == Orig::Ask((b - 1) as u32)
            };
            if !same {
                actions.push(s.id);
            }
        }
    }
    assert!(
        values.is_empty() && actions.is_empty(),
        "with depth {}: {} of {} states have other action values (ids {values:?}), {} another \
         action (ids {actions:?})",
        cfg.depth,
        values.len(),
        g.states.len(),
        actions.len()
    );
}

#[test]
fn the_exact_target_distribution_is_ours() {
    let g = golden();
    for s in &g.states {
        let b = belief(s);
        let pi = target_distribution(&b.objects.iter().map(|o| o.target()).collect::<Vec<_>>());
        for (x, y) in pi.iter().zip(&s.target_exact) {
            assert!(
                (x - y).abs() < 1e-12,
                "state {}: {pi:?} vs {:?}",
                s.id,
                s.target_exact
            );
        }
    }
}

#[test]
fn the_originals_target_estimate_agrees_where_its_clip_does_not_bind() {
    let g = golden();
    let k = (g.seeds_per_state as f64).sqrt();
    for s in g.states.iter().filter(|s| !s.clip_binds) {
        for t in 0..=s.n {
            let (m, sd) = (
                s.pipeline.target_prob_mean[t],
                s.pipeline.target_prob_std[t],
            );
            // Standard error of the mean of 8 runs of 100,000 samples; 5 of them for the
            // estimated sigma (8 runs) and the ~1,500 entries checked.
            let se = (sd / k).max((s.target_exact[t] * (1.0 - s.target_exact[t]) / 8e5).sqrt());
            assert!(
                (m - s.target_exact[t]).abs() <= 5.0 * se + 1e-12,
                "state {} entry {t}: original {m} +- {sd}, exact {}",
                s.id,
                s.target_exact[t]
            );
        }
    }
}

#[test]
fn action_values_equal_the_originals_on_the_same_distribution() {
    let g = golden();
    let cfg = config(&g);
    let mut worst = (0.0f64, 0u64, 0usize);
    for s in &g.states {
        let o = ours(&cfg, s);
        for (j, (x, y)) in o.q.iter().zip(&s.exact.q).enumerate() {
            let d = (x - y).abs();
            if d > worst.0 {
                worst = (d, s.id, j);
            }
            assert!(
                d <= VALUE_TOL,
                "state {} value {j}: ours {x}, original {y} (ours {:?}, original {:?})",
                s.id,
                o.q,
                s.exact.q
            );
        }
    }
    eprintln!(
        "exact: largest |ours - original| = {:.2e} (state {}, value {})",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn action_values_within_the_originals_noise_end_to_end() {
    let g = golden();
    let cfg = config(&g);
    let k = (g.seeds_per_state as f64).sqrt();
    let (mut worst_sigma, mut worst_se, mut at) = (0.0f64, 0.0f64, (0u64, 0usize));
    let mut compared = 0;
    for s in g.states.iter().filter(|s| !s.clip_binds) {
        let o = ours(&cfg, s);
        compared += 1;
        for j in 0..=s.n {
            let (m, sd) = (s.pipeline.q_mean[j], s.pipeline.q_std[j]);
            let d = (o.q[j] - m).abs();
            assert!(
                d <= 4.0 * sd + VALUE_TOL,
                "state {} value {j}: ours {}, original {m} +- {sd}",
                s.id,
                o.q[j]
            );
            if sd > 0.0 && d / sd > worst_sigma {
                worst_sigma = d / sd;
                worst_se = d / (sd / k);
                at = (s.id, j);
            }
        }
    }
    eprintln!(
        "pipeline: {compared} states compared, {} left out (clip binds); largest difference \
         {worst_sigma:.2} sigma of one run = {worst_se:.2} standard errors of the mean \
         (state {}, value {})",
        g.states.len() - compared,
        at.0,
        at.1
    );
}

#[test]
fn chosen_action_is_the_originals_where_the_margin_is_clear() {
    let g = golden();
    let cfg = config(&g);
    let (mut exact_checked, mut exact_same, mut accident) = (0, 0, vec![]);
    let (mut pipe_checked, mut pipe_modal_other) = (0, vec![]);
    let mut other_index = vec![];
    for s in &g.states {
        let o = ours(&cfg, s);
        let mine = ours_as_orig(&o.decision.action);
        let theirs = original_action(s, s.exact.action);
        if theirs.as_ref() != Some(&mine) {
            other_index.push(s.id);
        }
        // Exact values: no seed noise, float32 rounding only.
        let (b, sb) = top_two(&s.exact.q);
        if s.exact.q[b] - s.exact.q[sb] > 2.0 * VALUE_TOL {
            exact_checked += 1;
            let kind_ok = if b == 0 {
                matches!(o.decision.action, Action::Grasp { .. })
            } else {
                mine == Orig::Ask((b - 1) as u32)
            };
            assert!(
                kind_ok,
                "state {}: original chose {:?} (values {:?}), ours {:?} (values {:?})",
                s.id, theirs, s.exact.q, o.decision.action, o.q
            );
            if b == 0 {
                // The grasp macro is the most likely goal's.
                let t = argmax(&s.target_exact);
                let goal = if t < s.n {
                    Goal::Object(t as u32)
                } else {
                    Goal::Hidden
                };
                assert!(
                    matches!(o.decision.action, Action::Grasp { goal: g, .. } if g == goal),
                    "state {}: {:?}, goal {goal:?}",
                    s.id,
                    o.decision.action
                );
                match &theirs {
                    None => accident.push(s.id),
                    Some(t) if *t == mine => {}
                    Some(t) => {
                        // Which object the macro grasps first is Monte Carlo on both sides;
                        // asserted where clear in `grasp_macros_...`.
                        eprintln!(
                            "state {}: same macro, first grasp differs: original {t:?}, ours {mine:?}",
                            s.id
                        );
                    }
                }
            }
            exact_same += 1;
        }
        // End to end, where the clip does not bind: margin against the runs' noise.
        if !s.clip_binds {
            let q = &s.pipeline.q_mean;
            let (b, sb) = top_two(q);
            let noise = (s.pipeline.q_std[b].powi(2) + s.pipeline.q_std[sb].powi(2)).sqrt();
            if q[b] - q[sb] > 3.0 * noise + 2.0 * VALUE_TOL {
                pipe_checked += 1;
                let kind_ok = if b == 0 {
                    matches!(o.decision.action, Action::Grasp { .. })
                } else {
                    mine == Orig::Ask((b - 1) as u32)
                };
                assert!(
                    kind_ok,
                    "state {}: original (end to end) {:?} +- {:?}, actions {:?}; ours {:?}",
                    s.id, q, s.pipeline.q_std, s.pipeline.actions, o.decision.action
                );
                let modal = {
                    let mut c: Vec<(usize, usize)> = vec![];
                    for &a in &s.pipeline.actions {
                        match c.iter_mut().find(|e| e.0 == a) {
                            Some(e) => e.1 += 1,
                            None => c.push((a, 1)),
                        }
                    }
                    c.into_iter().max_by_key(|e| e.1).unwrap().0
                };
                if original_action(s, modal).as_ref() != Some(&mine) {
                    pipe_modal_other.push(s.id);
                }
            }
        }
    }
    eprintln!(
        "actions: {} states; same action (index) as the original's exact run: {}, other: \
         {other_index:?}; clear margin (exact): {exact_checked}, same kind and goal: \
         {exact_same}, the original's virtual-node accident in {accident:?}; clear margin (end \
         to end): {pipe_checked}, another action than the original's most frequent in \
         {pipe_modal_other:?}",
        g.states.len(),
        g.states.len() - other_index.len()
    );
}

#[test]
fn grasp_macros_first_grasps_and_exposures_agree() {
    let g = golden();
    let cfg = config(&g);
    let runs = (g.seeds_per_state + 1) as f64; // the pipeline runs and the exact one
    let (mut checked, mut entries, mut worst) = (0, 0, 0.0f64);
    let (mut seq_stable, mut seq_same) = (0, 0);
    for s in &g.states {
        let o = ours(&cfg, s);
        let n = s.n;
        for t in 0..=n {
            let e = &o.exposure[t];
            let acc = e.accepted as f64;
            assert!(e.accepted > 0, "state {} goal {t}: nothing accepted", s.id);
            // The original's estimate for goal t over the objects (difference 2 for the hidden one).
            let (m, sd): (Vec<f64>, Vec<f64>) = if t < n {
                (
                    (0..n).map(|a| s.leaf_desc_mean[a][t]).collect(),
                    (0..n).map(|a| s.leaf_desc_std[a][t]).collect(),
                )
            } else {
                (s.hidden_cond_mean.clone(), s.hidden_cond_std.clone())
            };
            for a in 0..n {
                let ours_se = (m[a] * (1.0 - m[a]) / acc).sqrt();
                let se = (ours_se.powi(2) + sd[a].powi(2) / runs).sqrt();
                let d = (e.p[a] - m[a]).abs();
                entries += 1;
                if se > 0.0 {
                    worst = worst.max(d / se);
                }
                assert!(
                    d <= 4.0 * se + 1.0 / acc,
                    "state {} goal {t} object {a}: ours {} ({} accepted), original {} +- {}",
                    s.id,
                    e.p[a],
                    e.accepted,
                    m[a],
                    sd[a]
                );
            }
            let (b, sb) = top_two(&m);
            if m[b] - m[sb] > 4.0 * (sd[b].powi(2) + sd[sb].powi(2)).sqrt() + 1.0 / acc {
                checked += 1;
                let first = o.decision.macros[t].first_grasp.expect("objects present");
                assert_eq!(
                    first as usize, b,
                    "state {} goal {t}: original first grasp {b} ({m:?} +- {sd:?}), ours {first} ({:?})",
                    s.id, e.p
                );
            }
            // Whole sequences (reported only, difference 3).
            if t < n && s.seq[t].count == g.seeds_per_state + 1 {
                seq_stable += 1;
                if o.samples.sequence(t) == s.seq[t].seq {
                    seq_same += 1;
                }
            }
        }
    }
    eprintln!(
        "macros: {entries} exposure estimates, largest {worst:.2} combined standard errors; \
         {checked} first grasps with a clear margin, all agree; object-goal sequences the same in \
         every original run: {seq_stable}, ours the same: {seq_same}"
    );
}
