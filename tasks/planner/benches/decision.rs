//! One full decision (belief update with a complete percept + tree search + grasp macros) for N objects.
//! Run: cargo bench -p invigorate-planner --bench decision

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use invigorate_msg::{
    GroundingScore, Interpretation, Percept, RelationScore, Stacking, StatedRelation,
};
use invigorate_planner::obs_model::synthetic::ScoreNoise;
use invigorate_planner::targets::target_distribution_sampled;
use invigorate_planner::{
    plan, target_distribution, Belief, ObservationModel, PlanRequest, PlannerConfig, Policy,
};
use rand::{Rng, SeedableRng};

fn percept(n: usize, seed: u64) -> Percept {
    let noise = ScoreNoise::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let ids: Vec<u32> = (0..n as u32).collect();
    // Two same-category candidates (0 and 1), object 0 the target; a loose stack over the rest.
    let grounding = ids
        .iter()
        .map(|&i| GroundingScore {
            object: i,
            score: noise.grounding_score(&mut rng, i == 0, i == 1),
            subject_class_score: None,
        })
        .collect();
    let mut relations = vec![];
    for a in 0..n as u32 {
        for b in a + 1..n as u32 {
            let truth = if b == a + 1 && rng.gen::<f64>() < 0.4 {
                0
            } else {
                2
            };
            relations.push(RelationScore {
                a,
                b,
                scores: noise.relation_scores(&mut rng, truth),
            });
        }
    }
    Percept {
        objects: ids,
        grounding,
        relations,
        stated: None,
    }
}

fn bench(c: &mut Criterion) {
    let cfg = PlannerConfig::from_toml(include_str!("../../../config/planner.toml")).unwrap();
    let model = ObservationModel::from_json(include_str!("../../../config/observation-model.json"))
        .unwrap();
    let mut g = c.benchmark_group("decision");
    for n in [2usize, 5, 10, 15, 20] {
        // The belief of a previous step, then this step's percept.
        let mut prior = Belief::default();
        prior
            .observe(&cfg, &model, &percept(n, 1), Policy::Full.memory())
            .unwrap();
        let p = percept(n, 2);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                let mut belief = prior.clone();
                belief
                    .observe(&cfg, &model, &p, Policy::Full.memory())
                    .unwrap();
                plan(&cfg, &belief, &PlanRequest::new(Policy::Full, 5)).unwrap()
            })
        });
        let mut observed = prior.clone();
        observed
            .observe(&cfg, &model, &p, Policy::Full.memory())
            .unwrap();
        g.bench_with_input(BenchmarkId::new("observe", n), &n, |b, _| {
            b.iter(|| {
                let mut belief = prior.clone();
                belief
                    .observe(&cfg, &model, &p, Policy::Full.memory())
                    .unwrap();
                belief
            })
        });
        g.bench_with_input(BenchmarkId::new("plan", n), &n, |b, _| {
            b.iter(|| plan(&cfg, &observed, &PlanRequest::new(Policy::Full, 5)).unwrap())
        });
        // "The cup under the box": each object's macro on graphs drawn with the words.
        let mut said = observed.clone();
        said.stated = Some(StatedRelation {
            stacking: Stacking::ContextOnTarget,
            phrase: "box".into(),
            context: (0..n as u32)
                .map(|object| Interpretation {
                    object,
                    p: 1.0 / n as f64,
                })
                .collect(),
        });
        g.bench_with_input(BenchmarkId::new("plan_stated", n), &n, |b, _| {
            b.iter(|| plan(&cfg, &said, &PlanRequest::new(Policy::Full, 5)).unwrap())
        });
    }
    g.finish();

    // The exact target distribution against the original's 100,000-sample estimate, same process.
    let mut g = c.benchmark_group("target_distribution");
    let p: Vec<f64> = (0..10).map(|i| 0.05 + 0.09 * i as f64).collect();
    g.bench_function("exact/10", |b| b.iter(|| target_distribution(&p)));
    g.bench_function("sampled_100k/10", |b| {
        b.iter(|| target_distribution_sampled(&p, 100_000, 1))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
