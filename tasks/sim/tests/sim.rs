//! The simulated world's promises: physics, language, honesty, logging and determinism.

use invigorate_msg::{Action, Question, Response};
use invigorate_planner::{ObservationModel, PlannerConfig, Policy};
use invigorate_sim::bench::{self, BenchSpec};
use invigorate_sim::camera::Camera;
use invigorate_sim::config::TableConfig;
use invigorate_sim::episode::{run_episode, Case, Event, World};
use invigorate_sim::language::{Expr, Relation, Side};
use invigorate_sim::scene::{Scene, SceneObject};
use invigorate_sim::{SimConfig, Split};
use proptest::prelude::*;
use rand::SeedableRng;

fn world() -> World {
    World::new(
        SimConfig::default(),
        PlannerConfig {
            mc_samples: 300,
            ..Default::default()
        },
        ObservationModel::from_json(include_str!("../../../config/observation-model.json"))
            .unwrap(),
    )
}

fn overlaps(a: &SceneObject, b: &SceneObject) -> bool {
    let (a0, a1, b0, b1) = (a.min(), a.max(), b.min(), b.max());
    a0[0] < b1[0] && b0[0] < a1[0] && a0[1] < b1[1] && b0[1] < a1[1]
}

/// Nothing floats: each object rests exactly on the earlier objects under its footprint whose top is
/// highest, or on the table; so every support precedes it and the blocking graph is acyclic.
fn assert_physical(scene: &Scene) {
    for (k, o) in scene.objects.iter().enumerate() {
        let under: Vec<&SceneObject> = scene.objects[..k]
            .iter()
            .filter(|p| overlaps(p, o))
            .collect();
        let z = under
            .iter()
            .map(|p| p.top())
            .fold(scene.table.height, f64::max);
        assert!(
            (o.z - z).abs() < 1e-9,
            "object {} floats at {} over {z}",
            o.id,
            o.z
        );
        let mut supports: Vec<u32> = under
            .iter()
            .filter(|p| (p.top() - z).abs() < 1e-9)
            .map(|p| p.id)
            .collect();
        let mut rests = o.rests_on.clone();
        supports.sort_unstable();
        rests.sort_unstable();
        assert_eq!(rests, supports, "object {}", o.id);
        for later in &scene.objects[k + 1..] {
            assert!(
                !o.rests_on.contains(&later.id),
                "support placed after its load"
            );
        }
        for p in &scene.objects {
            let r = scene.relation(p.id, o.id);
            assert_eq!(r == 0, o.rests_on.contains(&p.id));
            assert_eq!(r == 1, p.rests_on.contains(&o.id));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn scenes_are_physical_before_and_after_grasps(seed in any::<u64>(), n in 3usize..13, picks in prop::collection::vec(any::<prop::sample::Index>(), 0..4)) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut scene = Scene::generate(&mut rng, &TableConfig::default(), n, 0.5);
        prop_assert_eq!(scene.objects.len(), n);
        assert_physical(&scene);
        for p in picks {
            if scene.objects.is_empty() { break; }
            let id = scene.objects[p.index(scene.objects.len())].id;
            scene.remove(id);
            prop_assert!(scene.get(id).is_none());
            assert_physical(&scene);
        }
    }

    #[test]
    fn expressions_fit_their_target_and_the_person_never_lies(seed in any::<u64>(), b in any::<bool>(), ask in any::<prop::sample::Index>()) {
        let w = world();
        let case = Case::generate(&w, seed, 0, if b { Split::B } else { Split::A });
        let fits = case.human.utterance.fits(&case.scene);
        prop_assert!(fits.contains(&case.human.target));
        for id in &fits {
            prop_assert_eq!(&case.scene.get(*id).unwrap().category, case.human.utterance.expr.category());
        }
        let asked = case.scene.objects[ask.index(case.scene.objects.len())].id;
        let mut human = case.human.clone();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let q = Question { object: asked, pointing: true, interpretation: None, caption: None };
        let (a, referent) = human.answer(&mut rng, &case.scene, &q, None);
        prop_assert_eq!(referent, Some(asked));
        prop_assert_eq!(a.response == Response::Yes, asked == case.human.target);
    }
}

/// A hand-built scene: a box with a knife on it, a red cup on the left and a blue cup on the right.
fn table_scene() -> Scene {
    let obj = |id, category: &str, colour: &str, x, y, z, size, rests_on: Vec<u32>| SceneObject {
        id,
        category: category.into(),
        colour: colour.into(),
        x,
        y,
        z,
        size,
        rests_on,
    };
    Scene {
        table: TableConfig::default(),
        objects: vec![
            obj(
                1,
                "box",
                "brown",
                0.75,
                0.0,
                0.72,
                [0.2, 0.15, 0.08],
                vec![],
            ),
            obj(
                2,
                "knife",
                "black",
                0.75,
                0.0,
                0.80,
                [0.2, 0.03, 0.02],
                vec![1],
            ),
            obj(3, "cup", "red", 0.7, 0.25, 0.72, [0.08, 0.08, 0.1], vec![]),
            obj(
                4,
                "cup",
                "blue",
                0.7,
                -0.25,
                0.72,
                [0.08, 0.08, 0.1],
                vec![],
            ),
            obj(5, "box", "red", 0.9, 0.2, 0.72, [0.1, 0.1, 0.04], vec![]),
        ],
    }
}

#[test]
fn grammar_fits_exactly_what_it_says() {
    let s = table_scene();
    let fits = |e: Expr| (e.text(), e.fits(&s));
    let cup = || "cup".to_string();
    assert_eq!(
        fits(Expr::Bare { category: cup() }),
        ("the cup".into(), vec![3, 4])
    );
    assert_eq!(
        fits(Expr::Colour {
            colour: "red".into(),
            category: cup()
        })
        .1,
        vec![3]
    );
    assert_eq!(
        fits(Expr::Location {
            side: Side::Left,
            category: cup()
        }),
        ("the left cup".into(), vec![3])
    );
    assert_eq!(
        fits(Expr::Location {
            side: Side::Right,
            category: cup()
        })
        .1,
        vec![4]
    );
    assert_eq!(
        fits(Expr::Relational {
            category: "box".into(),
            relation: Relation::Under,
            other: "knife".into()
        }),
        ("the box under the knife".into(), vec![1])
    );
    assert_eq!(
        fits(Expr::Relational {
            category: "knife".into(),
            relation: Relation::On,
            other: "box".into()
        })
        .1,
        vec![2]
    );
    assert_eq!(
        fits(Expr::Top {
            category: "box".into()
        })
        .1,
        vec![1]
    );
    assert_eq!(
        fits(Expr::Relational {
            category: cup(),
            relation: Relation::LeftOf,
            other: "knife".into()
        }),
        ("the cup to the left of the knife".into(), vec![3])
    );
    // The best caption of each object identifies it uniquely here.
    for o in &s.objects {
        let c = Expr::best_caption(&s, o.id).unwrap();
        assert_eq!(c.fits(&s), vec![o.id], "{}", c.text());
    }
}

#[test]
fn camera_centre_ray_hits_the_principal_point() {
    let cfg = SimConfig::default().camera;
    let cam = Camera::new(&cfg);
    let d = cam.ray(cfg.cx, cfg.cy);
    let p = [
        cfg.position[0] + d[0],
        cfg.position[1] + d[1],
        cfg.position[2] + d[2],
    ];
    let (u, v, z) = cam.project(p).unwrap();
    assert!((u - cfg.cx).abs() < 1e-9 && (v - cfg.cy).abs() < 1e-9 && (z - 1.0).abs() < 1e-12);
    // The whole table is in view.
    let t = TableConfig::default();
    for (x, y) in [
        (t.x_min, t.y_min),
        (t.x_max, t.y_max),
        (t.x_min, t.y_max),
        (t.x_max, t.y_min),
    ] {
        let (u, v, _) = cam.project([x, y, t.height]).unwrap();
        assert!(
            (0.0..640.0).contains(&u) && (0.0..480.0).contains(&v),
            "({x}, {y}) -> ({u}, {v})"
        );
    }
}

#[test]
fn occlusion_and_point_clouds_come_from_the_render() {
    let s = table_scene();
    let cam = Camera::new(&SimConfig::default().camera);
    let r = cam.render(&s);
    // The knife lies on the box: the box is partly hidden, the knife not at all.
    assert!(
        r.occlusion(0) > 0.02 && r.occlusion(0) < 0.9,
        "{}",
        r.occlusion(0)
    );
    assert!(r.occlusion(1) < 1e-9);
    let pts = cam.point_cloud(&r, 1);
    assert!(!pts.is_empty());
    for p in pts {
        // Every point of the knife lies on its box, up to float rounding.
        assert!(
            (p[2] as f64 - 0.82).abs() < 0.021 && (p[1] as f64).abs() < 0.02,
            "{p:?}"
        );
    }
}

#[test]
fn episode_log_holds_every_action_and_answer() {
    let w = world();
    for k in 0..20 {
        let case = Case::generate(&w, 5, k, if k % 2 == 0 { Split::A } else { Split::B });
        let r = run_episode(&w, &case, Policy::Full);
        let decided: Vec<&Action> = r
            .log
            .iter()
            .filter_map(|e| match e {
                Event::Decided { action, .. } => Some(action),
                _ => None,
            })
            .collect();
        let asks = decided
            .iter()
            .filter(|a| matches!(a, Action::Ask { .. }))
            .count();
        let grasps = decided
            .iter()
            .filter(|a| matches!(a, Action::Grasp { .. }))
            .count();
        let asked = r
            .log
            .iter()
            .filter(|e| matches!(e, Event::Asked { .. }))
            .count();
        let grasped = r
            .log
            .iter()
            .filter(|e| matches!(e, Event::Grasped { .. }))
            .count();
        assert_eq!((asks, grasps), (asked, grasped));
        assert_eq!((r.questions, r.grasps), (asks, grasps));
        assert!(
            matches!(r.log.last(), Some(Event::Ended { success, .. }) if *success == r.success)
        );
        assert!(matches!(
            r.log.first(),
            Some(Event::Observed { step: 0, .. })
        ));
        let expected = -2.0 * r.questions as f64 + if r.success { 0.0 } else { -10.0 };
        assert_eq!(r.reward, expected);
    }
}

#[test]
fn same_seed_same_table_whatever_the_thread_count() {
    let w = world();
    let spec = |threads| BenchSpec {
        cases: 24,
        seed: 9,
        splits: vec![Split::A, Split::B],
        policies: vec![Policy::Full, Policy::Greedy, Policy::NoPointing],
        threads,
    };
    let one = bench::run(&w, &spec(1), &|_, _| {});
    let two = bench::run(&w, &spec(2), &|_, _| {});
    assert_eq!(
        serde_json::to_string(&one).unwrap(),
        serde_json::to_string(&two).unwrap()
    );
    let rows = bench::table(&one, &spec(1).policies);
    assert_eq!(rows.len(), 3);
    assert!(bench::markdown(&rows, &spec(1)).contains("| **INVIGORATE** |"));
}

#[test]
fn the_context_phrase_is_grounded_apart_from_every_other_draw() {
    use invigorate_sim::perception::{Perception, Tracks};
    let s = table_scene();
    let camera = Camera::new(&SimConfig::default().camera);
    let said = invigorate_sim::language::Utterance::new(Expr::Relational {
        category: "box".into(),
        relation: Relation::Under,
        other: "knife".into(),
    });
    let off = SimConfig::default().perception;
    let on = invigorate_sim::config::PerceptionNoise {
        ground_context: true,
        ..off.clone()
    };
    let (mut tracks_off, mut tracks_on) = (Tracks::default(), Tracks::default());
    let (mut knife, mut others, mut frames) = (0.0, 0.0, 0);
    for seed in 0..200u64 {
        // A frame, and the episode's generator's next draw after it.
        let see = |noise, tracks: &mut Tracks| {
            use rand::Rng;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let seen = Perception {
                noise,
                camera: &camera,
            }
            .observe(&mut rng, &s, &said, tracks);
            (seen, rng.gen::<u64>())
        };
        let ((a, next_off), (b, next_on)) = (see(&off, &mut tracks_off), see(&on, &mut tracks_on));
        assert_eq!(a.percept.stated, None);
        // The episode's own generator is where it would be without the words.
        assert_eq!(next_off, next_on);
        // The same detections, grounding and relations with it as without.
        assert_eq!(
            (&a.detections, &a.percept.grounding, &a.percept.relations),
            (&b.detections, &b.percept.grounding, &b.percept.relations)
        );
        let stated = b.percept.stated.expect("a stated relation");
        assert_eq!(stated.stacking, invigorate_msg::Stacking::ContextOnTarget);
        assert_eq!(stated.phrase, "knife");
        let sum: f64 = stated.context.iter().map(|c| c.p).sum();
        assert!(
            (sum - 1.0).abs() < 1e-9 || stated.context.is_empty(),
            "{sum}"
        );
        for c in &stated.context {
            if c.object == 2 {
                knife += c.p;
                frames += 1;
            } else {
                others += c.p / (stated.context.len() - 1).max(1) as f64;
            }
        }
    }
    // The knife (seen in most frames) takes most of the phrase; each other object little.
    assert!(frames > 150, "{frames}");
    let (knife, other) = (knife / frames as f64, others / 200.0);
    assert!(
        knife > 0.5 && other < 0.2,
        "knife {knife:.2}, others {other:.2} each"
    );
}
