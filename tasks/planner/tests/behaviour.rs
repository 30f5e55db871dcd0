//! Behaviour of the belief and the policies, with asserted numbers.

use invigorate_msg::{
    Action, Answer, Goal, GroundingScore, Interpretation, Percept, Question, RelationScore,
    Response, Stacking, StatedRelation,
};
use invigorate_planner::obs_model::synthetic::ScoreNoise;
use invigorate_planner::{
    plan, Belief, Choice, Memory, ObjectBelief, ObservationModel, PairBelief, PlanError,
    PlanRequest, PlannerConfig, Policy,
};

fn model() -> ObservationModel {
    ObservationModel::fit(&ScoreNoise::default().samples(7, 400)).unwrap()
}

/// A belief with given target probabilities and relations (unlisted pairs: no relation).
fn belief(targets: &[f64], rels: &[(u32, u32, [f64; 3])]) -> Belief {
    let n = targets.len() as u32;
    let objects = targets
        .iter()
        .enumerate()
        .map(|(i, &p)| ObjectBelief {
            id: i as u32,
            visual: p,
            answers: [1.0, 1.0],
            last_score: Some(p),
        })
        .collect();
    let mut relations = vec![];
    for a in 0..n {
        for b in a + 1..n {
            let p = rels
                .iter()
                .find(|r| (r.0, r.1) == (a, b))
                .map(|r| r.2)
                .unwrap_or([0.0, 0.0, 1.0]);
            relations.push(PairBelief {
                a,
                b,
                p,
                last_scores: None,
            });
        }
    }
    Belief {
        objects,
        relations,
        ..Default::default()
    }
}

fn pointed(object: u32, response: Response) -> Answer {
    Answer {
        question: Question {
            object,
            pointing: true,
            interpretation: None,
            caption: None,
        },
        response,
        extra: None,
    }
}

/// The decision grasps `object` for itself and hands it over.
fn assert_hands_over(d: &invigorate_planner::Decision, object: u32) {
    assert_eq!(
        d.action,
        Action::Grasp {
            object,
            goal: Goal::Object(object),
            hand_over: true
        }
    );
}

/// The decision grasps `object` aside on the way to `goal`.
fn assert_clears(d: &invigorate_planner::Decision, object: u32, goal: Goal) {
    let want = Action::Grasp {
        object,
        goal,
        hand_over: false,
    };
    assert_eq!(d.action, want, "{:?}", d.policy);
}

fn decide(b: &Belief, policy: Policy) -> invigorate_planner::Decision {
    plan(&PlannerConfig::default(), b, &PlanRequest::new(policy, 11)).unwrap()
}

#[test]
fn yes_makes_the_asked_object_the_only_target() {
    let cfg = PlannerConfig::default();
    let mut b = belief(&[0.6, 0.7, 0.2], &[]);
    b.answer(&cfg, &pointed(1, Response::Yes), Memory::Full)
        .unwrap();
    let t: Vec<f64> = b.objects.iter().map(|o| o.target()).collect();
    assert_eq!(t, vec![0.0, 1.0, 0.0]);
    assert_eq!(b.confirmed, Some(1));
    let d = decide(&b, Policy::Full);
    assert_hands_over(&d, 1);
    assert_eq!(d.value, 0.0);
}

#[test]
fn no_eliminates_the_object_and_matches_hand_computed_bayes() {
    let cfg = PlannerConfig::default();
    let mut b = belief(&[0.6, 0.7, 0.2], &[]);
    b.answer(&cfg, &pointed(1, Response::No), Memory::Full)
        .unwrap();
    let t: Vec<f64> = b.objects.iter().map(|o| o.target()).collect();
    // Others: b' = b / (b + (1 - eps)(1 - b)) with eps = 0.01.
    let e = |p: f64| p / (p + 0.99 * (1.0 - p));
    assert_eq!(t[1], 0.0);
    assert!((t[0] - e(0.6)).abs() < 1e-12, "{t:?}");
    assert!((t[2] - e(0.2)).abs() < 1e-12, "{t:?}");
}

#[test]
fn no_with_zero_epsilon_leaves_others_unchanged() {
    let cfg = PlannerConfig {
        epsilon: 0.0,
        ..Default::default()
    };
    let mut b = belief(&[0.6, 0.7, 0.2], &[]);
    b.answer(&cfg, &pointed(1, Response::No), Memory::Full)
        .unwrap();
    assert_eq!(b.objects[0].target(), 0.6);
    assert_eq!(b.objects[2].target(), 0.2);
}

#[test]
fn grounding_update_matches_hand_computed_kde_bayes() {
    let cfg = PlannerConfig::default();
    let m = model();
    let mut b = Belief::default();
    let percept = Percept {
        objects: vec![4, 9],
        grounding: vec![
            GroundingScore {
                object: 4,
                score: 0.8,
                subject_class_score: None,
            },
            GroundingScore {
                object: 9,
                score: 0.1,
                subject_class_score: Some(0.05),
            },
        ],
        relations: vec![],
        stated: None,
    };
    b.observe(&cfg, &m, &percept, Memory::Full).unwrap();
    let r = m.grounding_log_ratio(0.8).exp();
    let expect = (0.5 * r / (0.5 * r + 0.5)).clamp(0.01, 0.99);
    assert!((b.objects[0].visual - expect).abs() < 1e-12);
    // Object 9 fails the class filter: clipped to the floor.
    assert_eq!(b.objects[1].visual, 0.01);
    // A second identical observation compounds the evidence.
    b.observe(&cfg, &m, &percept, Memory::Full).unwrap();
    let expect2 = (expect * r / (expect * r + (1.0 - expect))).clamp(0.01, 0.99);
    assert!((b.objects[0].visual - expect2).abs() < 1e-12);
    // Without visual history only the latest observation counts.
    b.observe(&cfg, &m, &percept, Memory::AnswersOnly).unwrap();
    assert!((b.objects[0].visual - expect).abs() < 1e-12);
}

#[test]
fn relation_update_is_bayes_with_the_kde_likelihoods() {
    let cfg = PlannerConfig::default();
    let m = model();
    let mut b = Belief::default();
    let scores = [0.7, 0.2, 0.1];
    let percept = Percept {
        objects: vec![2, 1],
        grounding: vec![],
        // Reported as (2, 1): stored oriented as (1, 2), so parent and child swap.
        relations: vec![RelationScore { a: 2, b: 1, scores }],
        stated: None,
    };
    b.observe(&cfg, &m, &percept, Memory::Full).unwrap();
    let l = m.relation_log_likelihoods(scores).map(f64::exp);
    let s: f64 = l.iter().sum();
    let p = b.relation(2, 1).unwrap();
    for k in 0..3 {
        assert!((p[k] - l[k] / s).abs() < 1e-12, "{p:?}");
    }
    assert_eq!(b.relation(1, 2).unwrap(), [p[1], p[0], p[2]]);
    assert!(p[0] > 0.8, "2 lies under 1 with high belief: {p:?}");
}

#[test]
fn objects_appear_and_disappear() {
    let cfg = PlannerConfig::default();
    let m = model();
    let mut b = Belief::default();
    let objs = |ids: &[u32]| Percept {
        objects: ids.to_vec(),
        ..Default::default()
    };
    b.observe(&cfg, &m, &objs(&[1, 2, 3]), Memory::Full)
        .unwrap();
    assert_eq!(b.relations.len(), 3);
    b.answer(&cfg, &pointed(2, Response::Yes), Memory::Full)
        .unwrap();
    b.observe(&cfg, &m, &objs(&[2, 3, 8]), Memory::Full)
        .unwrap();
    assert_eq!(b.ids(), vec![2, 3, 8]);
    assert_eq!(b.relations.len(), 3);
    assert_eq!(b.relation(3, 8), Some([1.0 / 3.0; 3]));
    // A new object after a confirmation cannot be the target.
    assert_eq!(b.object(8).unwrap().target(), 0.0);
    assert_eq!(b.object(2).unwrap().target(), 1.0);
    b.remove(2);
    assert_eq!(b.confirmed, None);
    assert!(b.relation(2, 3).is_none());
}

#[test]
fn contradicting_answers_are_rejected_and_lose_nothing() {
    let cfg = PlannerConfig::default();
    let mut b = belief(&[0.5, 0.5, 0.5], &[]);
    b.answer(&cfg, &pointed(0, Response::No), Memory::Full)
        .unwrap();
    let before = b.clone();
    let e = b
        .answer(&cfg, &pointed(0, Response::Yes), Memory::Full)
        .unwrap_err();
    assert!(
        matches!(e, PlanError::Contradiction { object: 0, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("no to 0"), "{e}");
    assert_eq!(b, before);
    b.answer(&cfg, &pointed(1, Response::Yes), Memory::Full)
        .unwrap();
    let e = b
        .answer(&cfg, &pointed(2, Response::Yes), Memory::Full)
        .unwrap_err();
    assert!(matches!(e, PlanError::Contradiction { object: 2, .. }));
    let e = b
        .answer(&cfg, &pointed(1, Response::No), Memory::Full)
        .unwrap_err();
    assert!(matches!(e, PlanError::Contradiction { object: 1, .. }));
    // Without history the robot forgets, so the same answers are no contradiction.
    b.answer(&cfg, &pointed(2, Response::Yes), Memory::Latest)
        .unwrap();
    assert_eq!(b.confirmed, Some(2));
}

#[test]
fn extra_description_is_returned_for_regrounding() {
    let cfg = PlannerConfig::default();
    let mut b = belief(&[0.5, 0.5], &[]);
    let mut a = pointed(0, Response::No);
    a.extra = Some("  the one on the left ".into());
    let extra = b.answer(&cfg, &a, Memory::Full).unwrap();
    assert_eq!(extra.as_deref(), Some("the one on the left"));
    assert_eq!(b.expressions, vec!["the one on the left".to_string()]);
}

#[test]
fn unknown_ids_and_bad_numbers_are_named() {
    let cfg = PlannerConfig::default();
    let m = model();
    let mut b = belief(&[0.5, 0.5], &[]);
    let before = b.clone();
    let e = b
        .answer(&cfg, &pointed(7, Response::Yes), Memory::Full)
        .unwrap_err();
    assert_eq!(e.to_string(), "answer.question.object: unknown object id 7");
    let bad = Percept {
        objects: vec![0, 1],
        grounding: vec![GroundingScore {
            object: 1,
            score: f64::NAN,
            subject_class_score: None,
        }],
        relations: vec![],
        stated: None,
    };
    let e = b.observe(&cfg, &m, &bad, Memory::Full).unwrap_err();
    assert!(
        e.to_string().starts_with("percept.grounding[0].score"),
        "{e}"
    );
    let bad = Percept {
        objects: vec![0, 1],
        grounding: vec![],
        relations: vec![RelationScore {
            a: 0,
            b: 5,
            scores: [0.2, 0.3, 0.5],
        }],
        stated: None,
    };
    let e = b.observe(&cfg, &m, &bad, Memory::Full).unwrap_err();
    assert_eq!(e.to_string(), "percept.relations[0].b: unknown object id 5");
    assert_eq!(b, before);
    let mut neg = b.clone();
    neg.objects[1].visual = -0.1;
    let e = plan(&cfg, &neg, &PlanRequest::new(Policy::Full, 0)).unwrap_err();
    assert!(e.to_string().starts_with("belief.objects[1].visual"), "{e}");
    let mut missing = b.clone();
    missing.relations.clear();
    assert!(plan(&cfg, &missing, &PlanRequest::new(Policy::Full, 0)).is_err());
}

#[test]
fn one_unambiguous_object_is_grasped_without_asking() {
    let d = decide(&belief(&[0.99, 0.01, 0.01], &[]), Policy::Full);
    assert_hands_over(&d, 0);
}

#[test]
fn two_equally_likely_candidates_make_it_ask() {
    let d = decide(&belief(&[0.9, 0.9, 0.01], &[]), Policy::Full);
    assert!(
        matches!(
            d.action,
            Action::Ask {
                object: 0 | 1,
                pointing: true
            }
        ),
        "{:?}",
        d.action
    );
    assert!(d.value > -5.0);
    // Every action's value is reported: 3 asks + 3 object macros + clearing.
    assert_eq!(d.action_values.len(), 7);
}

#[test]
fn a_target_under_another_object_makes_it_grasp_the_blocker_first() {
    // Object 0 is the target and lies under object 1.
    let b = belief(&[0.99, 0.01], &[(0, 1, [0.95, 0.02, 0.03])]);
    let d = decide(&b, Policy::Full);
    assert_eq!(
        d.action,
        Action::Grasp {
            object: 1,
            goal: Goal::Object(0),
            hand_over: false
        }
    );
    assert_eq!(d.sequence, vec![1, 0]);
}

#[test]
fn with_clear_before_asking_a_safe_clearing_grasp_comes_before_the_question() {
    // Two candidates (0 and 1); the likelier one, 0, lies under object 2, which is no candidate.
    let b = belief(&[0.9, 0.7, 0.01], &[(0, 2, [0.95, 0.02, 0.03])]);
    let paper = decide(&b, Policy::Full);
    assert!(
        matches!(paper.action, Action::Ask { object: 0, .. }),
        "{:?}",
        paper.action
    );
    let pi: Vec<f64> = paper.targets.iter().map(|t| t.p).collect();
    assert!(pi[2] < 0.02 && pi[0] > pi[1], "{pi:?}");
    let cfg = PlannerConfig {
        clear_before_asking: true,
        ..PlannerConfig::default()
    };
    let ours = plan(&cfg, &b, &PlanRequest::new(Policy::Full, 11)).unwrap();
    assert_eq!(
        ours.action,
        Action::Grasp {
            object: 2,
            goal: Goal::Object(0),
            hand_over: false
        }
    );
    // Clearing a likelier candidate is never "safe": with object 2 a candidate too, it asks.
    let risky = belief(&[0.9, 0.7, 0.5], &[(0, 2, [0.95, 0.02, 0.03])]);
    let d = plan(&cfg, &risky, &PlanRequest::new(Policy::Full, 11)).unwrap();
    assert!(matches!(d.action, Action::Ask { .. }), "{:?}", d.action);
    // The heuristic row keeps the paper's behaviour.
    let h = plan(&cfg, &b, &PlanRequest::new(Policy::NoTreeSearch, 11)).unwrap();
    let h0 = decide(&b, Policy::NoTreeSearch);
    assert_eq!(h.action, h0.action);
}

#[test]
fn a_target_believed_undetected_makes_it_clear() {
    // Nothing fits; object 2 lies on object 1.
    let b = belief(&[0.01, 0.01, 0.01], &[(1, 2, [0.9, 0.05, 0.05])]);
    let d = decide(&b, Policy::Full);
    assert!(d.targets.last().unwrap().p > 0.97);
    match d.action {
        Action::Grasp {
            goal: Goal::Hidden,
            hand_over: false,
            object,
        } => assert!(object == 0 || object == 2, "an exposed object: {object}"),
        a => panic!("expected clearing, got {a:?}"),
    }
}

#[test]
fn without_interaction_it_never_asks() {
    let d = decide(&belief(&[0.9, 0.9, 0.01], &[]), Policy::NoInteraction);
    assert!(matches!(d.action, Action::Grasp { .. }));
    assert!(d
        .action_values
        .iter()
        .all(|v| matches!(v.choice, Choice::GraspMacro { .. })));
}

#[test]
fn kmeans_heuristic_asks_when_top_macros_are_alike() {
    let d = decide(&belief(&[0.9, 0.85, 0.01], &[]), Policy::NoTreeSearch);
    assert!(
        matches!(d.action, Action::Ask { object: 0, .. }),
        "{:?}",
        d.action
    );
    let d = decide(&belief(&[0.9, 0.1, 0.05], &[]), Policy::NoTreeSearch);
    assert!(matches!(d.action, Action::Grasp { object: 0, .. }));
    assert_eq!(
        invigorate_planner::policy::top_cluster(&[-1.0, -9.0, -1.2, -8.5]),
        vec![0, 2]
    );
}

#[test]
fn greedy_baseline_takes_the_best_score_and_never_clears() {
    // Low scores everywhere (the target is hidden), object 1 scores best and lies under object 0.
    let mut b = belief(&[0.05, 0.1, 0.02], &[]);
    b.relations[0].last_scores = Some([0.1, 0.8, 0.1]); // 0 lies on 1
    let d = decide(&b, Policy::Greedy);
    assert_eq!(
        d.action,
        Action::Grasp {
            object: 0,
            goal: Goal::Object(1),
            hand_over: false
        }
    );
    assert_eq!(d.sequence, vec![0, 1]);
    assert!(decide(&b, Policy::Full).action != d.action);
}

#[test]
fn without_pointing_the_caption_interpretation_drives_the_update() {
    let cfg = PlannerConfig::default();
    let mut b = belief(&[0.5, 0.5, 0.5], &[]);
    let q = Question {
        object: 0,
        pointing: false,
        interpretation: Some(vec![
            Interpretation { object: 0, p: 0.5 },
            Interpretation { object: 1, p: 0.5 },
        ]),
        caption: Some("the cup".into()),
    };
    b.answer(
        &cfg,
        &Answer {
            question: q.clone(),
            response: Response::Yes,
            extra: None,
        },
        Memory::Full,
    )
    .unwrap();
    // Yes: targets 0 and 1 stay possible, 2 is out; no object is confirmed.
    let t: Vec<f64> = b.objects.iter().map(|o| o.target()).collect();
    assert!(
        t[0] > 0.4 && (t[0] - t[1]).abs() < 1e-12 && t[2] < 0.02,
        "{t:?}"
    );
    assert_eq!(b.confirmed, None);
    let mut req = PlanRequest::new(Policy::NoPointing, 1);
    req.interpretations
        .insert(0, q.interpretation.clone().unwrap());
    let d = plan(&cfg, &b, &req).unwrap();
    assert!(d.action_values.iter().any(|v| v.choice
        == Choice::Ask {
            object: 0,
            pointing: false
        }));
}

#[test]
fn question_budget_stops_asking() {
    let cfg = PlannerConfig::default();
    let b = belief(&[0.9, 0.9, 0.01], &[]);
    let mut req = PlanRequest::new(Policy::Full, 3);
    req.questions_asked = cfg.max_questions;
    let d = plan(&cfg, &b, &req).unwrap();
    assert_eq!(d.questions_left, 0);
    assert!(matches!(d.action, Action::Grasp { .. }));
}

#[test]
fn empty_scene_gives_up() {
    let d = decide(&Belief::default(), Policy::Full);
    assert_eq!(d.action, Action::GiveUp);
}

#[test]
fn decisions_are_bit_identical_for_the_same_seed() {
    let b = belief(
        &[0.4, 0.5, 0.3, 0.2, 0.6],
        &[
            (0, 1, [0.3, 0.3, 0.4]),
            (1, 2, [0.5, 0.2, 0.3]),
            (3, 4, [0.2, 0.6, 0.2]),
        ],
    );
    let a = serde_json::to_string(&decide(&b, Policy::Full)).unwrap();
    let c = serde_json::to_string(&decide(&b, Policy::Full)).unwrap();
    assert_eq!(a, c);
}

fn with_open(policy: Policy, resolves: Option<f64>) -> PlanRequest {
    let mut req = PlanRequest::new(policy, 5);
    req.open_question_resolves = resolves;
    req
}

#[test]
fn a_belief_spread_over_many_objects_asks_the_open_question_when_its_rate_is_measured() {
    let cfg = PlannerConfig::default();
    // Eight look-alikes: no pointed question narrows that down much.
    let b = belief(&[0.5; 8], &[]);
    let open = plan(&cfg, &b, &with_open(Policy::Full, Some(0.5))).unwrap();
    assert_eq!(open.action, Action::AskOpen);
    let q_open = open
        .action_values
        .iter()
        .find(|v| v.choice == Choice::AskOpen)
        .unwrap()
        .value;
    assert!(open
        .action_values
        .iter()
        .all(|v| v.choice == Choice::AskOpen || v.value < q_open));
    assert_eq!(open.value, q_open);
    // Without a measured rate (the simulator's model), it is no option at all.
    let closed = plan(&cfg, &b, &with_open(Policy::Full, None)).unwrap();
    assert!(closed
        .action_values
        .iter()
        .all(|v| v.choice != Choice::AskOpen));
    assert_ne!(closed.action, Action::AskOpen);
    // Asked once already (the budget is one), or by policies that do not ask it.
    let mut again = with_open(Policy::Full, Some(0.5));
    again.open_questions_asked = cfg.max_open_questions;
    for (req, why) in [
        (again, "budget spent"),
        (with_open(Policy::NoInteraction, Some(0.5)), "never asks"),
        (with_open(Policy::Greedy, Some(0.5)), "never asks"),
        (
            with_open(Policy::NoTreeSearch, Some(0.5)),
            "the paper's heuristic",
        ),
    ] {
        let d = plan(&cfg, &b, &req).unwrap();
        assert!(
            d.action_values.iter().all(|v| v.choice != Choice::AskOpen),
            "{why}"
        );
    }
}

#[test]
fn the_open_question_is_worth_its_cost_plus_the_unresolved_share_of_grasping_now() {
    // One question of look-ahead: Q(open) = reward + r * 0 + (1 - r) * (fail * (1 - max pi)).
    let cfg = PlannerConfig {
        depth: 1,
        ..PlannerConfig::default()
    };
    let b = belief(&[0.5, 0.4, 0.3, 0.3, 0.2], &[]);
    for r in [0.0, 0.3, 0.9] {
        let d = plan(&cfg, &b, &with_open(Policy::Full, Some(r))).unwrap();
        let max_pi = d.targets.iter().map(|t| t.p).fold(0.0, f64::max);
        let expect = cfg.ask_reward_open + (1.0 - r) * cfg.fail_reward * (1.0 - max_pi);
        let got = d
            .action_values
            .iter()
            .find(|v| v.choice == Choice::AskOpen)
            .unwrap()
            .value;
        assert!((got - expect).abs() < 1e-12, "r {r}: {got} vs {expect}");
    }
    // A confident belief grasps: nothing is worth asking.
    let sure = belief(&[0.97, 0.02, 0.02], &[]);
    let d = plan(&cfg, &sure, &with_open(Policy::Full, Some(0.9))).unwrap();
    assert!(matches!(d.action, Action::Grasp { .. }), "{:?}", d.action);
    // A rate outside [0, 1] is refused by name.
    let e = plan(&cfg, &b, &with_open(Policy::Full, Some(1.5))).unwrap_err();
    assert!(e.to_string().contains("open_question_resolves"), "{e}");
}

/// Three objects (a box, a knife, a bottle) the camera sees lying on nothing (a flat cloud).
fn seen_flat(targets: &[f64]) -> Belief {
    let flat = [0.05, 0.05, 0.9];
    belief(targets, &[(0, 1, flat), (0, 2, flat), (1, 2, flat)])
}

/// "The box under the knife": the context phrase grounded on `context` (object, p).
fn stated(stacking: Stacking, context: &[(u32, f64)]) -> Option<StatedRelation> {
    Some(StatedRelation {
        stacking,
        phrase: "knife".into(),
        context: context
            .iter()
            .map(|&(object, p)| Interpretation { object, p })
            .collect(),
    })
}

#[test]
fn the_stated_relation_is_folded_into_the_targets_pairs_by_jeffreys_rule() {
    // Box 0, knife 1, bottle 2; the camera: 0-1 [0.1, 0.1, 0.8], the rest no relation.
    let mut b = belief(&[0.9, 0.05, 0.05], &[(0, 1, [0.1, 0.1, 0.8])]);
    b.stated = stated(Stacking::ContextOnTarget, &[(1, 0.6), (2, 0.2), (0, 0.2)]);
    // The box the target: the knife named with 0.6, the bottle 0.2 (the 0.2 on the box itself is
    // not handed to them).
    let (wk, wb) = (0.6, 0.2);
    let r = b.relations_given_target(0).unwrap();
    let want = [
        [(1.0 - wk) * 0.1 + wk, (1.0 - wk) * 0.1, (1.0 - wk) * 0.8], // 0 under 1
        [wb, 0.0, 1.0 - wb],                                         // 0 under 2
        [0.0, 0.0, 1.0],                                             // 1-2: not the target's
    ];
    for (got, want) in r.iter().zip(&want) {
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-12, "{r:?}");
        }
    }
    // The bottle the target: the knife lies on it with 0.6 (pair (1, 2) stored as [1 under 2,
    // 1 on 2, none]: the knife on it is index 1), the box with 0.2.
    let r = b.relations_given_target(2).unwrap();
    assert!((r[2][1] - 0.6).abs() < 1e-12, "{r:?}");
    assert!((r[1][1] - 0.2).abs() < 1e-12, "{r:?}"); // box on bottle
    assert_eq!(r[0], [0.1, 0.1, 0.8]);
    // "On top of": the target lies on the context.
    b.stated = stated(Stacking::TargetOnContext, &[(1, 1.0)]);
    let r = b.relations_given_target(0).unwrap();
    assert_eq!(r[0], [0.0, 1.0, 0.0]);
    // A phrase grounded almost wholly on the target itself says little of the others.
    b.stated = stated(Stacking::ContextOnTarget, &[(0, 0.98), (1, 0.02)]);
    let r = b.relations_given_target(0).unwrap();
    let want = [0.98 * 0.1 + 0.02, 0.98 * 0.1, 0.98 * 0.8];
    assert!((0..3).all(|k| (r[0][k] - want[k]).abs() < 1e-12), "{r:?}");
    // Nothing stated, or the context phrase sure to name the target itself: nothing to fold in.
    b.stated = stated(Stacking::ContextOnTarget, &[(0, 1.0)]);
    assert_eq!(b.relations_given_target(0), None);
    b.stated = None;
    assert_eq!(b.relations_given_target(0), None);
}

#[test]
fn the_object_said_to_lie_on_the_target_is_cleared_first() {
    // "The box under the knife" where the camera sees nothing on anything (a flat cloud).
    let mut b = seen_flat(&[0.95, 0.01, 0.01]);
    let d = decide(&b, Policy::NoInteraction);
    assert_hands_over(&d, 0);
    b.stated = stated(Stacking::ContextOnTarget, &[(1, 0.9), (2, 0.05)]);
    b.validate().unwrap();
    for policy in [Policy::Full, Policy::NoInteraction] {
        let d = decide(&b, policy);
        assert_clears(&d, 1, Goal::Object(0));
        assert_eq!(d.sequence, vec![1, 0]);
        // P(the knife is exposed and on the box): given the box, the knife is on it with
        // 0.9 + 0.1 * 0.05 = 0.905, less the graphs where the box is on the knife or something
        // lies on the knife.
        assert!((0.8..0.905).contains(&d.macros[0].p), "{:?}", d.macros[0]);
    }
    // The greedy baseline follows the camera's scores alone, macros and all.
    let d = decide(&b, Policy::Greedy);
    assert!(matches!(d.action, Action::Grasp { object: 0, .. }), "{d:?}");
    let unsaid = Belief {
        stated: None,
        ..b.clone()
    };
    assert_eq!(d.macros, decide(&unsaid, Policy::Greedy).macros);
    // "The knife on top of the box", the knife asked for: nothing lies on it, it is handed over.
    let mut b = seen_flat(&[0.01, 0.95, 0.01]);
    b.stated = stated(Stacking::TargetOnContext, &[(0, 0.9)]);
    let d = decide(&b, Policy::NoInteraction);
    assert_eq!(d.sequence, vec![1]);
}

#[test]
fn a_hidden_target_said_to_lie_under_an_object_is_uncovered_there_first() {
    // "The remote under the knife", no remote seen: the box, the knife and the bottle fit nothing.
    let mut b = seen_flat(&[0.01, 0.01, 0.01]);
    let unsaid = decide(&b, Policy::NoInteraction);
    let hidden = unsaid.targets.len() - 1;
    assert!(unsaid.targets[hidden].p > 0.97);
    b.stated = stated(Stacking::ContextOnTarget, &[(1, 0.9), (2, 0.05)]);
    for policy in [Policy::Full, Policy::NoInteraction] {
        let d = decide(&b, policy);
        assert_clears(&d, 1, Goal::Hidden);
        // The knife lies on the hidden remote with 0.1 / 3 + 0.9 = 0.933 (the box and the bottle
        // with 1/3 and 0.95 / 3 + 0.05), counted over graphs with something on it, less those
        // with something on the knife: P(knife exposed and over it) between 0.8 and 0.95.
        let m = &d.macros[hidden];
        assert_eq!(m.first_grasp, Some(1));
        assert!((0.8..0.95).contains(&m.p), "{m:?}");
        assert!(
            m.p > unsaid.macros[hidden].p + 0.3,
            "{m:?} against {:?}",
            unsaid.macros[hidden]
        );
    }
    // Without the words every object is as likely to hide it (1/3 each, given at least one does).
    let m = &unsaid.macros[hidden];
    assert!((0.4..0.6).contains(&m.p), "{m:?}");
    // "The remote on the knife" says nothing of what hides it, and spent words push no more.
    b.stated = stated(Stacking::TargetOnContext, &[(1, 0.9)]);
    assert_eq!(b.hidden_on_given_words(1.0 / 3.0), None);
    assert_eq!(decide(&b, Policy::NoInteraction).macros, unsaid.macros);
    b.stated = stated(Stacking::ContextOnTarget, &[(1, 1.0)]);
    b.stated_spent = 1.0;
    b.spent_on = Some((Stacking::ContextOnTarget, "knife".into()));
    assert_eq!(b.hidden_on_given_words(1.0 / 3.0), None);
    // Jeffrey's rule by hand, half the words spent: w = 0.5 * 0.6 on the knife, 0 elsewhere.
    b.stated = stated(Stacking::ContextOnTarget, &[(1, 0.6)]);
    b.stated_spent = 0.5;
    let h = b.hidden_on_given_words(0.25).unwrap();
    let w = 0.5 * 0.6;
    assert_eq!(h.len(), 3);
    assert!((h[1] - ((1.0 - w) * 0.25 + w)).abs() < 1e-12, "{h:?}");
    assert_eq!((h[0], h[2]), (0.25, 0.25));
}

#[test]
fn a_percept_states_its_own_relation_and_a_bad_one_is_refused() {
    let cfg = PlannerConfig::default();
    let m = model();
    let mut b = Belief::default();
    let mut p = Percept {
        objects: vec![3, 7],
        stated: stated(Stacking::ContextOnTarget, &[(7, 0.7)]),
        ..Default::default()
    };
    b.observe(&cfg, &m, &p, Memory::Full).unwrap();
    assert_eq!(b.stated, p.stated);
    // Words are re-grounded with every frame, not accumulated: a frame without them clears them.
    p.stated = None;
    b.observe(&cfg, &m, &p, Memory::Full).unwrap();
    assert_eq!(b.stated, None);
    // Grasping the context object takes it out of what was said.
    p.stated = stated(Stacking::ContextOnTarget, &[(7, 0.7), (3, 0.2)]);
    b.observe(&cfg, &m, &p, Memory::Full).unwrap();
    b.remove(7);
    assert_eq!(b.stated, stated(Stacking::ContextOnTarget, &[(3, 0.2)]));
    assert!((b.stated_spent - 0.7).abs() < 1e-12);
    b.validate().unwrap();
    // The same words again keep what is spent; an object merely missing from a frame spends
    // nothing; another statement starts unspent.
    p.objects = vec![3, 8];
    p.stated = stated(Stacking::ContextOnTarget, &[(8, 0.6)]);
    b.observe(&cfg, &m, &p, Memory::Full).unwrap();
    p.objects = vec![3];
    p.stated = stated(Stacking::ContextOnTarget, &[]);
    b.observe(&cfg, &m, &p, Memory::Full).unwrap();
    assert!((b.stated_spent - 0.7).abs() < 1e-12);
    p.stated.as_mut().unwrap().phrase = "fork".into();
    b.observe(&cfg, &m, &p, Memory::Full).unwrap();
    assert_eq!(b.stated_spent, 0.0);

    p.objects = vec![3, 7];
    let before = b.clone();
    for (context, err) in [
        (
            vec![(9, 0.5)],
            "percept.stated.context[0].object: unknown object id 9",
        ),
        (
            vec![(3, 0.7), (7, 0.6)],
            "percept.stated.context: probabilities sum to 1.2999999999999998 > 1",
        ),
        (vec![(3, f64::NAN)], "percept.stated.context[0].p"),
    ] {
        p.stated = stated(Stacking::ContextOnTarget, &context);
        let e = b.observe(&cfg, &m, &p, Memory::Full).unwrap_err();
        assert!(e.to_string().starts_with(err), "{e}");
        assert_eq!(b, before, "a refused percept changes nothing");
    }
}

#[test]
fn once_the_named_object_is_grasped_the_words_are_spent() {
    let mut b = seen_flat(&[0.95, 0.01, 0.01]);
    b.stated = stated(Stacking::ContextOnTarget, &[(1, 0.9), (2, 0.05)]);
    b.remove(1);
    assert!((b.stated_spent - 0.9).abs() < 1e-12);
    // The next frame grounds "the knife" over what is left: the bottle is now the likeliest.
    b.stated = stated(Stacking::ContextOnTarget, &[(2, 0.8), (0, 0.2)]);
    let r = b.relations_given_target(0).unwrap();
    // w = 0.1 (not spent) * 0.8.
    let w = 0.1 * 0.8;
    assert!((r[0][0] - ((1.0 - w) * 0.05 + w)).abs() < 1e-12, "{r:?}");
    let d = decide(&b, Policy::NoInteraction);
    assert_hands_over(&d, 0);
    // A second removal spends the rest in proportion.
    b.remove(2);
    assert!((b.stated_spent - (0.9 + 0.1 * 0.8)).abs() < 1e-12);
    b.stated_spent = 1.5;
    assert!(b
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("belief.stated_spent"));
}
