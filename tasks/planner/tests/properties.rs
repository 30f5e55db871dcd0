//! Property tests of the belief maths.

use invigorate_msg::{Answer, GroundingScore, Percept, Question, RelationScore, Response};
use invigorate_planner::obs_model::synthetic::ScoreNoise;
use invigorate_planner::{
    plan, target_distribution, Belief, Memory, ObservationModel, PlanRequest, PlannerConfig, Policy,
};
use proptest::prelude::*;

fn model() -> &'static ObservationModel {
    static M: std::sync::OnceLock<ObservationModel> = std::sync::OnceLock::new();
    M.get_or_init(|| ObservationModel::fit(&ScoreNoise::default().samples(3, 200)).unwrap())
}

fn percept_strategy() -> impl Strategy<Value = Percept> {
    (1usize..8).prop_flat_map(|n| {
        (
            prop::collection::vec(0.0f64..=1.0, n),
            prop::collection::vec(prop::array::uniform3(0.0f64..=1.0), n * (n - 1) / 2),
        )
            .prop_map(move |(scores, rels)| {
                let ids: Vec<u32> = (0..n as u32).map(|i| i * 3 + 1).collect();
                let mut relations = vec![];
                let mut k = 0;
                for i in 0..n {
                    for j in i + 1..n {
                        let mut s = rels[k];
                        k += 1;
                        if s.iter().sum::<f64>() == 0.0 {
                            s[2] = 1.0;
                        }
                        relations.push(RelationScore {
                            a: ids[j],
                            b: ids[i],
                            scores: s,
                        });
                    }
                }
                Percept {
                    objects: ids.clone(),
                    grounding: ids
                        .iter()
                        .zip(scores)
                        .map(|(&object, score)| GroundingScore {
                            object,
                            score,
                            subject_class_score: None,
                        })
                        .collect(),
                    relations,
                    stated: None,
                }
            })
    })
}

fn assert_normalised(b: &Belief) {
    let p: Vec<f64> = b.objects.iter().map(|o| o.target()).collect();
    for v in &p {
        assert!((0.0..=1.0).contains(v), "{p:?}");
    }
    let pi = target_distribution(&p);
    let s: f64 = pi.iter().sum();
    assert!((s - 1.0).abs() < 1e-9, "pi sums to {s}");
    for r in &b.relations {
        let s: f64 = r.p.iter().sum();
        assert!(
            (s - 1.0).abs() < 1e-9 && r.p.iter().all(|v| *v >= 0.0),
            "{r:?}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn belief_stays_normalised(percepts in prop::collection::vec(percept_strategy(), 1..4),
                               answers in prop::collection::vec((0usize..8, any::<bool>()), 0..4)) {
        let cfg = PlannerConfig::default();
        let mut b = Belief::default();
        for p in &percepts {
            b.observe(&cfg, model(), p, Memory::Full).unwrap();
            assert_normalised(&b);
        }
        for (k, yes) in answers {
            let ids = b.ids();
            let a = Answer {
                question: Question { object: ids[k % ids.len()], pointing: true, interpretation: None, caption: None },
                response: if yes { Response::Yes } else { Response::No },
                extra: None,
            };
            let before = b.clone();
            if b.answer(&cfg, &a, Memory::Full).is_err() {
                prop_assert_eq!(&b, &before);
            }
            assert_normalised(&b);
            b.validate().unwrap();
        }
    }

    #[test]
    fn yes_is_one_hot_and_no_keeps_the_order(p in prop::collection::vec(0.01f64..0.99, 2..8), k in 0usize..8) {
        let cfg = PlannerConfig::default();
        let mut b = Belief::default();
        let ids: Vec<u32> = (0..p.len() as u32).collect();
        b.observe(&cfg, model(), &Percept { objects: ids.clone(), ..Default::default() }, Memory::Full).unwrap();
        for (o, v) in b.objects.iter_mut().zip(&p) { o.visual = *v; }
        let k = k % p.len();
        let ask = |r| Answer { question: Question { object: k as u32, pointing: true, interpretation: None, caption: None }, response: r, extra: None };
        let mut no = b.clone();
        no.answer(&cfg, &ask(Response::No), Memory::Full).unwrap();
        for (i, (o, q)) in no.objects.iter().zip(&p).enumerate() {
            if i == k { prop_assert_eq!(o.target(), 0.0); continue; }
            // b' = b / (1 - eps (1 - b)): above b by at most eps, order kept.
            prop_assert!(o.target() >= *q && o.target() - q <= cfg.epsilon + 1e-12);
        }
        for i in 0..p.len() { for j in 0..p.len() {
            if i != k && j != k && p[i] < p[j] { prop_assert!(no.objects[i].target() < no.objects[j].target()); }
        }}
        let mut yes = b.clone();
        yes.answer(&cfg, &ask(Response::Yes), Memory::Full).unwrap();
        let t: Vec<f64> = yes.objects.iter().map(|o| o.target()).collect();
        prop_assert_eq!(t.iter().filter(|v| **v == 1.0).count(), 1);
        prop_assert_eq!(t[k], 1.0);
        prop_assert_eq!(t.iter().filter(|v| **v == 0.0).count(), p.len() - 1);
    }

    #[test]
    fn plan_is_deterministic_and_values_are_consistent(percept in percept_strategy(), seed in any::<u64>()) {
        let cfg = PlannerConfig { mc_samples: 200, ..Default::default() };
        let mut b = Belief::default();
        b.observe(&cfg, model(), &percept, Memory::Full).unwrap();
        for policy in Policy::ALL {
            let req = PlanRequest::new(policy, seed);
            let d1 = plan(&cfg, &b, &req).unwrap();
            let d2 = plan(&cfg, &b, &req).unwrap();
            prop_assert_eq!(serde_json::to_string(&d1).unwrap(), serde_json::to_string(&d2).unwrap());
            for v in &d1.action_values {
                prop_assert!(v.value.is_finite() && v.value <= 0.0 && v.value >= cfg.fail_reward - 2.0 * cfg.max_questions as f64);
            }
            if matches!(policy, Policy::Full | Policy::NoHistory | Policy::NoVisualHistory) {
                let best = d1.action_values.iter().map(|v| v.value).fold(f64::NEG_INFINITY, f64::max);
                prop_assert_eq!(d1.value, best);
            }
        }
    }
}
