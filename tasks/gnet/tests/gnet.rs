//! G-Net's contract on synthetic scenes (no photos needed): deterministic training, scores in [0, 1]
//! independent of the candidates' order, what it learns carries to a scene it never saw, unknown words
//! lower confidence without ending the request, and the weights file gives back the same network.

use std::path::PathBuf;

use invigorate_gnet::data::{Object, Proposal, Rel, Scene};
use invigorate_gnet::features::BoxFeatures;
use invigorate_gnet::{GNet, Query, TrainConfig, WordVectors};
use rand::{Rng, SeedableRng};

fn words() -> WordVectors {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../weights/glove-6b-50d-top.safetensors");
    WordVectors::load(&p).unwrap()
}

const CLASSES: [&str; 4] = ["cup", "box", "banana", "knife"];

/// A box whose region features carry its class (a fixed random pattern per class plus noise) and
/// whose colour shares carry its colour.
fn object(
    class: usize,
    colour: usize,
    bbox: [f64; 4],
    rng: &mut rand_chacha::ChaCha8Rng,
) -> BoxFeatures {
    let mut pattern = rand_chacha::ChaCha8Rng::seed_from_u64(100 + class as u64);
    let region: Vec<f32> = (0..32)
        .map(|_| pattern.gen_range(-1.0..1.0) + rng.gen_range(-0.3..0.3))
        .collect();
    let mut col = [0f32; 11];
    col[colour] = 0.8;
    col[1] = 0.2;
    BoxFeatures {
        bbox,
        region,
        coco: vec![0.0; 4],
        colour: col,
        geometry: [
            (bbox[0] / 640.0) as f32,
            (bbox[1] / 480.0) as f32,
            (bbox[2] / 640.0) as f32,
            (bbox[3] / 480.0) as f32,
            0.05,
        ],
        appearance: vec![],
    }
}

fn scene(seed: u64) -> Scene {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut objects = vec![];
    for k in 0..5 {
        let class = rng.gen_range(0..CLASSES.len());
        let colour = [3, 7, 5][rng.gen_range(0..3)];
        let x = 20.0 + 120.0 * k as f64;
        let y = rng.gen_range(100.0..300.0);
        objects.push(Object {
            class: CLASSES[class].into(),
            feat: object(class, colour, [x, y, x + 90.0, y + 80.0], &mut rng),
        });
    }
    let proposals = objects
        .iter()
        .map(|o| Proposal {
            score: 0.6,
            feat: o.feat.clone(),
        })
        .chain((0..3).map(|k| {
            let x = 40.0 + 150.0 * k as f64;
            Proposal {
                score: 0.2,
                feat: object(0, 2, [x, 10.0, x + 30.0, 40.0], &mut rng),
            }
        }))
        .collect();
    scene_of(&format!("synthetic/{seed}"), objects, proposals)
}

/// A 640 x 480 scene named `name` with nothing lying on anything.
fn scene_of(name: &str, objects: Vec<Object>, proposals: Vec<Proposal>) -> Scene {
    let n = objects.len();
    Scene {
        name: name.into(),
        path: PathBuf::from(format!("{name}.jpeg")),
        mirrored: false,
        size: (640, 480),
        objects,
        proposals,
        relations: Some(vec![vec![Rel::None; n]; n]),
        expressions: vec![],
        sources: vec![],
    }
}

fn quick() -> TrainConfig {
    TrainConfig {
        epochs: 150,
        ..Default::default()
    }
}

#[test]
fn the_category_evidence_g_net_trains_on_comes_from_heads_that_never_saw_the_photo() {
    use invigorate_gnet::category::Category;
    let mut scenes: Vec<Scene> = (0..6).map(scene).collect();
    // One photo holds the only plant: a head trained without that photo has no such class.
    scenes[2].objects[0].class = "plant".into();
    let refs: Vec<&Scene> = scenes.iter().collect();
    let full = Category::train(&refs).unwrap();
    let plant = full.classes.iter().position(|c| c == "plant").unwrap();
    let rows = invigorate_gnet::train::held_out_classes(&refs, &refs, &full).unwrap();
    let per_scene: Vec<usize> = scenes
        .iter()
        .map(|s| s.objects.len() + s.proposals.len())
        .collect();
    assert_eq!(rows.len(), per_scene.iter().sum::<usize>());
    let first = per_scene[..2].iter().sum::<usize>();
    let floor = 0.02f32.ln();
    // Held out, the plant's box gets the floor; the head trained on it is sure of it.
    assert!(
        (rows[first][plant] - floor).abs() < 1e-6,
        "{}",
        rows[first][plant]
    );
    let seen = full.log_evidence(&scenes[2].objects[0].feat, &full.classes)[plant];
    assert!(seen > 0.5f32.ln(), "in-sample {seen}");
    // Every other box's evidence is a log-probability (with the floor), over the full head's classes.
    assert!(rows.iter().all(|r| r.len() == full.classes.len()));
    assert!(rows
        .iter()
        .flatten()
        .all(|&v| v >= floor - 1e-6 && v <= 1.02f32.ln() + 1e-6));
    // The proposals over no object (the three small boxes along the top) are the background class,
    // which the head knows but never names.
    use invigorate_gnet::category::BACKGROUND;
    assert_eq!(full.classes.last().map(String::as_str), Some(BACKGROUND));
    let top = &scenes[0].proposals[5].feat;
    let p = full.probabilities(top);
    assert!(p[full.classes.len() - 1] > 0.5, "{p:?}");
    assert!(full.ranked(top).iter().all(|(c, _)| *c != BACKGROUND));
}

#[test]
fn a_composed_scene_joins_only_the_category_heads_that_saw_none_of_its_photos() {
    use invigorate_gnet::category::Category;
    let scenes: Vec<Scene> = (0..6).map(scene).collect();
    // Two composed plants: one holding pixels of photo 2, one of photos 3 and 4 only.
    let plant = |sources: &[usize], seed: u64| {
        let mut c = scene(seed);
        c.name = format!("composed/{seed}");
        c.objects[0].class = "plant".into();
        // It looks like photo 5's first object (which photo 5 calls something else).
        c.objects[0].feat = scenes[5].objects[0].feat.clone();
        c.sources = sources.iter().map(|&k| scenes[k].name.clone()).collect();
        c
    };
    let composed = [plant(&[2, 3], 40), plant(&[3, 4], 41)];
    let photos: Vec<&Scene> = scenes.iter().collect();
    let all: Vec<&Scene> = scenes.iter().chain(&composed).collect();
    let full = Category::train(&all).unwrap();
    let k = full.classes.iter().position(|c| c == "plant").unwrap();
    let rows = invigorate_gnet::train::held_out_classes(&photos, &all, &full).unwrap();
    let per_scene: Vec<usize> = scenes
        .iter()
        .map(|s| s.objects.len() + s.proposals.len())
        .collect();
    assert_eq!(
        rows.len(),
        per_scene.iter().sum::<usize>(),
        "rows for the photos alone"
    );
    let start = |i: usize| per_scene[..i].iter().sum::<usize>();
    let floor = 0.02f32.ln();
    // Photo i's fold is i % 5 among the sorted names (photo 5 shares fold 0). The plant of photos
    // 2 and 3 joins the heads of folds 0, 1 and 4; that of photos 3 and 4, folds 0, 1 and 2. Fold 3's
    // head saw no plant at all: the floor on every box of photo 3 ...
    assert!(rows[start(3)..start(3) + per_scene[3]]
        .iter()
        .all(|r| (r[k] - floor).abs() < 1e-6));
    // ... while fold 0's head (photos 0 and 5 held out) saw both plants, and knows photo 5's first
    // object for one.
    assert!(rows[start(5)][k] > 0.3f32.ln(), "{}", rows[start(5)][k]);
}

#[test]
fn training_twice_with_one_seed_gives_identical_weights() {
    let w = words();
    let scenes: Vec<Scene> = (0..4).map(scene).collect();
    let refs: Vec<&Scene> = scenes.iter().collect();
    let a = GNet::train(&refs, &w, &quick()).unwrap();
    let b = GNet::train(&refs, &w, &quick()).unwrap();
    assert_eq!(a.weights.len(), b.weights.len());
    for ((n, x), (_, y)) in a
        .weights
        .iter()
        .zip(&b.weights)
        .flat_map(|(x, y)| x.named().into_iter().zip(y.named()))
    {
        let (x, y) = (
            x.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            y.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        );
        assert_eq!(x, y, "{n}");
    }
    assert_eq!(a.objectness.w, b.objectness.w);
    assert_eq!(a.pairs.w1, b.pairs.w1);
    assert_eq!(a.category, b.category);
    let c = GNet::train(&refs, &w, &TrainConfig { seed: 2, ..quick() }).unwrap();
    let (x, y) = (
        a.weights[0]
            .wv
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap(),
        c.weights[0]
            .wv
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap(),
    );
    assert_ne!(x, y, "another seed draws other weights");
}

#[test]
fn what_it_learns_carries_to_a_scene_it_never_saw_and_order_does_not_matter() {
    let w = words();
    let train: Vec<Scene> = (0..8).map(scene).collect();
    let refs: Vec<&Scene> = train.iter().collect();
    let net = GNet::train(&refs, &w, &quick()).unwrap();
    let (mut right, mut asked) = (0, 0);
    for seed in 50..56 {
        let s = scene(seed);
        let cands: Vec<&BoxFeatures> = s.objects.iter().map(|o| &o.feat).collect();
        for (i, o) in s.objects.iter().enumerate() {
            // Only objects their class singles out.
            if s.objects.iter().filter(|p| p.class == o.class).count() != 1 {
                continue;
            }
            let q = Query::parse(&format!("the {}", o.class), &w).unwrap();
            let sc = net.scores(&q, &cands, s.size).unwrap();
            assert!(sc.iter().all(|v| (0.0..=1.0).contains(v)), "{sc:?}");
            let best = (0..sc.len())
                .max_by(|a, b| sc[*a].total_cmp(&sc[*b]))
                .unwrap();
            asked += 1;
            right += usize::from(best == i);
            // Reversed candidates: the same scores, reversed.
            let rev: Vec<&BoxFeatures> = cands.iter().rev().copied().collect();
            let sr = net.scores(&q, &rev, s.size).unwrap();
            for (a, b) in sc.iter().zip(sr.iter().rev()) {
                assert!((a - b).abs() < 1e-6, "{sc:?} vs reversed {sr:?}");
            }
        }
    }
    assert!(asked >= 6, "{asked}");
    assert!(
        right as f64 >= 0.9 * asked as f64,
        "{right} of {asked} on unseen scenes"
    );
}

#[test]
fn unknown_words_lower_confidence_and_never_end_a_request() {
    let w = words();
    // A synonym outside the vocabulary reads as the word it resembles.
    let q = Query::parse("the mug", &w).unwrap();
    assert_eq!(q.confidence, 1.0);
    let q = Query::parse("the jar", &w).unwrap();
    assert!(q.subject.noun.is_some() && q.unknown.is_empty(), "{q:?}");
    // Words that resemble nothing known are left out and flatten the scores.
    let q = Query::parse("the zxqv cup", &w).unwrap();
    assert_eq!(q.unknown, vec!["zxqv".to_string()]);
    assert!(q.confidence < 1.0);
    let scenes: Vec<Scene> = (0..4).map(scene).collect();
    let refs: Vec<&Scene> = scenes.iter().collect();
    let net = GNet::train(&refs, &w, &quick()).unwrap();
    let s = scene(60);
    let cands: Vec<&BoxFeatures> = s.objects.iter().map(|o| &o.feat).collect();
    let spread = |t: &str| {
        // The gap between the best and the worst candidate's logit.
        let sc = net
            .scores(&Query::parse(t, &w).unwrap(), &cands, s.size)
            .unwrap();
        let logit: Vec<f32> = sc.iter().map(|p| (p / (1.0 - p)).ln()).collect();
        logit.iter().cloned().fold(f32::MIN, f32::max)
            - logit.iter().cloned().fold(f32::MAX, f32::min)
    };
    let (unsure, sure) = (spread("the zxqv cup"), spread("the cup"));
    // What was said scales by 0.75 per unknown word; the objectness prior does not, so the gap
    // shrinks by about that much, never grows.
    assert!(
        unsure < 0.9 * sure && unsure > 0.5 * sure,
        "{unsure} vs {sure}"
    );
    for bad in ["", "   ", "?!.", "please"] {
        let e = Query::parse(bad, &w).unwrap_err().to_string();
        assert!(e.contains("names no object"), "{bad:?}: {e}");
    }
}

#[test]
fn the_weights_file_gives_back_the_same_scores() {
    let w = words();
    let scenes: Vec<Scene> = (0..4).map(scene).collect();
    let refs: Vec<&Scene> = scenes.iter().collect();
    let two = TrainConfig {
        members: 2,
        ..quick()
    };
    let net = GNet::train(&refs, &w, &two).unwrap();
    assert_eq!(net.weights.len(), 2);
    let wv = |k: usize| {
        net.weights[k]
            .wv
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
    };
    assert_ne!(wv(0), wv(1), "the members start from other weights");
    let dir = std::env::temp_dir().join(format!("gnet-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("gnet.safetensors");
    net.to_safetensors(&path, Default::default()).unwrap();
    let back = GNet::load(&path).unwrap();
    assert_eq!(back.weights.len(), 2);
    assert_eq!(back.config, net.config);
    assert_eq!(back.counts, net.counts);
    assert_eq!(back.category, net.category);
    let s = scene(70);
    let cands: Vec<&BoxFeatures> = s.objects.iter().map(|o| &o.feat).collect();
    let q = Query::parse("the red box under the knife", &w).unwrap();
    assert_eq!(
        net.scores(&q, &cands, s.size).unwrap(),
        back.scores(&q, &cands, s.size).unwrap()
    );
    std::fs::write(&path, b"not a weights file").unwrap();
    let e = GNet::load(&path).err().unwrap().to_string();
    assert!(e.contains("gnet.safetensors"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Q-Net on scenes it never saw: every caption's interpretation is a distribution over the
/// candidates, the critic's caption names the object's kind and is heard as its own object, the
/// captions do not depend on the candidates' order, and where two cups differ only in colour the
/// critic says the colour.
#[test]
fn the_critic_picks_the_caption_that_singles_out_its_object() {
    use invigorate_gnet::caption::{captions, critique};
    let w = words();
    let train: Vec<Scene> = (0..8).map(scene).collect();
    let refs: Vec<&Scene> = train.iter().collect();
    let net = GNet::train(&refs, &w, &quick()).unwrap();
    let (mut named, mut heard_right, mut objects) = (0, 0, 0);
    for seed in 50..56 {
        let s = scene(seed);
        let cands: Vec<&BoxFeatures> = s.objects.iter().map(|o| &o.feat).collect();
        let c = captions(&net, &w, &cands, s.size).unwrap();
        assert_eq!(c.len(), cands.len());
        for (i, (o, c)) in s.objects.iter().zip(&c).enumerate() {
            let sum: f32 = c.critiqued.interpretation.iter().sum();
            assert!((sum - 1.0).abs() < 1e-4, "{sum}");
            assert_eq!(c.critiqued.interpretation.len(), cands.len());
            assert!(c.considered >= 2, "{c:?}");
            objects += 1;
            named += usize::from(c.critiqued.text.split(' ').any(|t| t == o.class));
            let best = (0..cands.len())
                .max_by(|a, b| c.critiqued.p(*a).total_cmp(&c.critiqued.p(*b)))
                .unwrap();
            heard_right += usize::from(best == i);
        }
        let rev: Vec<&BoxFeatures> = cands.iter().rev().copied().collect();
        let r = captions(&net, &w, &rev, s.size).unwrap();
        let forward: Vec<&str> = c.iter().map(|c| c.critiqued.text.as_str()).collect();
        let backward: Vec<&str> = r.iter().rev().map(|c| c.critiqued.text.as_str()).collect();
        assert_eq!(forward, backward);
    }
    assert!(
        named as f64 >= 0.8 * objects as f64,
        "{named} of {objects} name the kind"
    );
    assert!(
        heard_right as f64 >= 0.9 * objects as f64,
        "{heard_right} of {objects}"
    );

    // Two cups that differ only in colour (one red-ish, one of another colour), and a knife.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let a = object(0, 3, [40.0, 200.0, 130.0, 280.0], &mut rng);
    let b = object(0, 7, [300.0, 200.0, 390.0, 280.0], &mut rng);
    let k = object(3, 5, [500.0, 100.0, 590.0, 180.0], &mut rng);
    let cands = [&a, &b, &k];
    let colour = |i: usize| invigorate_vision::colour::NAMES[i];
    let options = vec![
        vec!["the cup".to_string(), format!("the {} cup", colour(3))],
        vec!["the cup".to_string(), format!("the {} cup", colour(7))],
        vec!["the knife".to_string()],
    ];
    let c = critique(&net, &w, &cands, (640, 480), &options, None).unwrap();
    assert_eq!(c[0].critiqued.text, format!("the {} cup", colour(3)));
    assert_eq!(c[1].critiqued.text, format!("the {} cup", colour(7)));
    // "the cup" leaves the person guessing between the two (the category head's colour shares tip
    // it a little towards one); the colour settles it.
    assert!(c[0].plain.p(0) < 0.8 && c[0].critiqued.p(0) > 0.95, "{c:?}");
    assert_eq!(c[2].considered, 1);
    assert!(critique(&net, &w, &cands, (640, 480), &options[..2], None).is_err());
}

/// The detector's COCO scores for `class` (0.7 for its own COCO class, where it has one).
fn coco_scores(class: &str) -> Vec<f32> {
    let mut v = vec![0.02f32; 80];
    if let Some(i) = invigorate_vision::nanodet::labels::COCO
        .iter()
        .position(|c| *c == class)
    {
        v[i] = 0.7;
    }
    v
}

/// Five objects of `classes`, region features a fixed random pattern per class, COCO scores from
/// the detector's own class.
fn coco_scene(seed: u64, classes: &[&str]) -> Scene {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let objects: Vec<Object> = (0..5)
        .map(|k| {
            let ci = rng.gen_range(0..classes.len());
            let x = 20.0 + 120.0 * k as f64;
            let mut feat = object(10 + ci, 3, [x, 200.0, x + 90.0, 280.0], &mut rng);
            feat.coco = coco_scores(classes[ci]);
            Object {
                class: classes[ci].into(),
                feat,
            }
        })
        .collect();
    let proposals = objects
        .iter()
        .map(|o| Proposal {
            score: 0.6,
            feat: o.feat.clone(),
        })
        .collect();
    scene_of(&format!("coco/{seed}"), objects, proposals)
}

#[test]
fn the_detectors_word_for_a_kind_never_trained_on_finds_it() {
    let w = words();
    // Trained on cups, bananas and boxes only; asked for a knife whose look it never saw.
    let train: Vec<Scene> = (0..8)
        .map(|s| coco_scene(s, &["cup", "banana", "box"]))
        .collect();
    let refs: Vec<&Scene> = train.iter().collect();
    let net = GNet::train(&refs, &w, &quick()).unwrap();
    let q = Query::parse("the knife", &w).unwrap();
    let mut asked = 0;
    for seed in 60..70 {
        let mut s = coco_scene(seed, &["cup", "banana", "box"]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let k = (seed % 5) as usize;
        let b = s.objects[k].feat.bbox;
        s.objects[k].feat = object(20, 3, b, &mut rng);
        s.objects[k].feat.coco = coco_scores("knife");
        let cands: Vec<&BoxFeatures> = s.objects.iter().map(|o| &o.feat).collect();
        let sc = net.scores(&q, &cands, s.size).unwrap();
        let best = (0..sc.len())
            .max_by(|a, b| sc[*a].total_cmp(&sc[*b]))
            .unwrap();
        assert_eq!(best, k, "seed {seed}: {sc:?}");
        asked += 1;
    }
    assert_eq!(asked, 10);
}
