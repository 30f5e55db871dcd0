//! How well G-Net grounds what people said, on photos it was not trained on: leave-one-photo-out
//! (retrained without the photo of each expression) or with given weights on photos outside the
//! training set; and how well the objectness keeps the labelled objects among the proposals.

use invigorate_vision::pool::iou;
use serde::Serialize;

use crate::data::Scene;
use crate::features::BoxFeatures;
use crate::query::Query;
use crate::train::{GNet, TrainConfig};
use crate::words::WordVectors;
use crate::GnetError;

#[derive(Clone, Debug, Serialize)]
pub struct ExpressionResult {
    pub photo: String,
    pub expression: String,
    /// Generated from the photo's labels (not said by a person): observation-model samples only.
    pub generated: bool,
    /// What a generated expression says beyond the kind (None for what a person said).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub form: Option<crate::generate::Form>,
    /// The target's label has a COCO class (the detector's hint can help).
    pub coco_noun: bool,
    pub unknown_words: Vec<String>,
    /// Labelled boxes as candidates: the best-scored is the target.
    pub labels_top1: bool,
    /// Each labelled box's score and whether it is the target.
    pub label_scores: Vec<(f32, bool)>,
    /// The best-scored labelled box is of the target's labelled class (right or not).
    pub labels_top1_kind: bool,
    /// Proposals kept by the objectness as candidates: one covers the target (IoU >= 0.5)...
    pub proposals_reachable: bool,
    /// ...and the best-scored one does.
    pub proposals_top1: bool,
    pub candidates: usize,
    /// Each kept proposal's score and its IoU with the target.
    pub proposal_scores: Vec<(f32, f64)>,
    /// The answer to "Which one do you mean?" (`generate::describe`; for the generated expressions
    /// too: the open question on the development figure)...
    #[serde(skip_serializing_if = "Option::is_none")]
    pub second_description: Option<String>,
    /// ...and whether, folded into the request, the best-scored kept proposal covers the target.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub second_top1: Option<bool>,
    /// ...and whether, heard apart and the two listeners' logits added (a product of their choice
    /// distributions), the best kept proposal covers it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub second_product_top1: Option<bool>,
    /// What lies on the target (obr.json, and on that, and so on): to be cleared first...
    pub on_target: Vec<usize>,
    /// ...and whether the kept proposals cover the target and every one of them (IoU >= 0.5): an
    /// episode a planner that knew what lies on what could win at all.
    pub clearable: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct CandidateResult {
    pub photo: String,
    pub labelled: usize,
    /// Labelled objects some kept proposal covers (IoU >= 0.5), and that some proposal at all covers.
    pub recalled: usize,
    pub recalled_by_any_proposal: usize,
    pub candidates: usize,
    pub proposals: usize,
}

/// The candidates the robot grounds among: the proposals the objectness keeps.
pub fn candidates<'a>(net: &GNet, scene: &'a Scene) -> Vec<&'a BoxFeatures> {
    net.objectness
        .keep_scene(scene)
        .into_iter()
        .map(|i| &scene.proposals[i].feat)
        .collect()
}

/// Some box of `boxes` covers `b` (IoU >= 0.5).
fn covered_by(boxes: &[&BoxFeatures], b: &[f64; 4]) -> bool {
    boxes.iter().any(|k| iou(&k.bbox, b) >= 0.5)
}

pub fn candidate_result(net: &GNet, scene: &Scene) -> CandidateResult {
    let kept = candidates(net, scene);
    let all: Vec<&BoxFeatures> = scene.proposals.iter().map(|p| &p.feat).collect();
    CandidateResult {
        photo: scene.name.clone(),
        labelled: scene.objects.len(),
        recalled: scene
            .objects
            .iter()
            .filter(|o| covered_by(&kept, &o.feat.bbox))
            .count(),
        recalled_by_any_proposal: scene
            .objects
            .iter()
            .filter(|o| covered_by(&all, &o.feat.bbox))
            .count(),
        candidates: kept.len(),
        proposals: scene.proposals.len(),
    }
}

fn best(scores: &[f32]) -> Option<usize> {
    scores
        .iter()
        .enumerate()
        .fold(None, |b: Option<(usize, f32)>, (i, &s)| match b {
            Some((_, v)) if v >= s => b,
            _ => Some((i, s)),
        })
        .map(|b| b.0)
}

/// The photo's expressions grounded by `net` (and, with `generated`, the expressions generated from
/// its labels that single out one object).
pub fn expression_results(
    net: &GNet,
    scene: &Scene,
    words: &WordVectors,
    generated: bool,
) -> Result<Vec<ExpressionResult>, GnetError> {
    let labels: Vec<&BoxFeatures> = scene.objects.iter().map(|o| &o.feat).collect();
    let kept = candidates(net, scene);
    let mut out = vec![];
    let said = scene.expressions.iter().map(|(t, i)| (t.clone(), *i, None));
    let made: Vec<(String, usize, Option<crate::generate::Form>)> = if generated {
        crate::generate::generate(scene)
            .into_iter()
            .filter(|g| g.positives.len() == 1)
            .map(|g| (g.text, g.positives[0], Some(g.form)))
            .collect()
    } else {
        vec![]
    };
    for (text, target, form) in said.chain(made) {
        let generated = form.is_some();
        let (text, target) = (&text, &target);
        let q = Query::parse(text, words)?;
        let s = net.scores(&q, &labels, scene.size)?;
        let t = &scene.objects[*target].feat.bbox;
        let heard = net.hear(&q, &kept, scene.size)?;
        let p = &heard.scores;
        let covers: Vec<bool> = kept.iter().map(|k| iou(&k.bbox, t) >= 0.5).collect();
        let on_target = scene.lying_on(*target);
        let clearable = covers.iter().any(|&c| c)
            && on_target
                .iter()
                .all(|&i| covered_by(&kept, &scene.objects[i].feat.bbox));
        let second = crate::generate::describe(scene, *target, text);
        let (second_top1, second_product_top1) = match &second {
            Some(d) => {
                let q2 = Query::parse_merged(&[text.as_str(), d.as_str()], words)?;
                let p2 = net.scores(&q2, &kept, scene.size)?;
                let then = net
                    .hear(&Query::parse(d, words)?, &kept, scene.size)?
                    .logits;
                let sum: Vec<f32> = heard.logits.iter().zip(&then).map(|(a, b)| a + b).collect();
                (
                    Some(best(&p2).is_some_and(|b| covers[b])),
                    Some(best(&sum).is_some_and(|b| covers[b])),
                )
            }
            None => (None, None),
        };
        out.push(ExpressionResult {
            photo: scene.name.clone(),
            expression: text.clone(),
            generated,
            form,
            coco_noun: invigorate_vision::eval::coco_class(&scene.objects[*target].class).is_some(),
            unknown_words: q.unknown.clone(),
            labels_top1: best(&s) == Some(*target),
            labels_top1_kind: best(&s)
                .is_some_and(|b| scene.objects[b].class == scene.objects[*target].class),
            label_scores: s
                .iter()
                .enumerate()
                .map(|(i, &v)| (v, i == *target))
                .collect(),
            proposals_reachable: covers.iter().any(|&c| c),
            proposals_top1: best(p).is_some_and(|b| covers[b]),
            on_target,
            clearable,
            candidates: kept.len(),
            proposal_scores: p
                .iter()
                .zip(&kept)
                .map(|(&s, k)| (s, iou(&k.bbox, t)))
                .collect(),
            second_description: second,
            second_top1,
            second_product_top1,
        });
    }
    Ok(out)
}

/// For each photo `which` picks (its mirror image never a photo of its own), `test` on it with a
/// network trained on all the other photos (and their mirror images); `test` keeps the network.
pub fn held_out<T>(
    scenes: &[Scene],
    words: &WordVectors,
    cfg: &TrainConfig,
    which: impl Fn(&Scene) -> bool,
    progress: impl FnMut(&str),
    test: impl FnMut(GNet, &Scene) -> Result<T, GnetError>,
) -> Result<Vec<T>, GnetError> {
    held_out_on(scenes, words, cfg, None, which, progress, test)
}

/// Fewer training photos than all the others, for a learning curve: `count` of the photos other
/// than the held-out one, drawn by `draw` (the same draw for the same held-out photo every run).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrainPhotos {
    pub count: usize,
    pub draw: u64,
}

/// The photos to train on when `held_out` is tested: every other name in `names`, or `sub.count`
/// of them drawn by `sub.draw` (an error where fewer are there).
pub fn training_photos<'a>(
    names: &[&'a str],
    held_out: &str,
    sub: Option<TrainPhotos>,
) -> Result<Vec<&'a str>, GnetError> {
    use rand::seq::SliceRandom;
    let mut others: Vec<&str> = names.iter().copied().filter(|n| *n != held_out).collect();
    others.sort();
    others.dedup();
    let Some(sub) = sub else {
        return Ok(others);
    };
    if sub.count == 0 || sub.count > others.len() {
        return Err(GnetError::Invalid(format!(
            "{} training photos asked for, {} other than {held_out} are there",
            sub.count,
            others.len()
        )));
    }
    // One stream per held-out photo and draw: a photo's subset does not depend on the others'
    // (a fixed hash of the name: std's hasher may change between Rust releases).
    let salt = held_out
        .bytes()
        .fold(0u64, |h, b| h.wrapping_mul(131).wrapping_add(b as u64));
    others.shuffle(&mut crate::nn::rng(sub.draw ^ salt));
    others.truncate(sub.count);
    others.sort();
    Ok(others)
}

/// `held_out` with the training photos of each fold cut to `sub` (None: all the others).
pub fn held_out_on<T>(
    scenes: &[Scene],
    words: &WordVectors,
    cfg: &TrainConfig,
    sub: Option<TrainPhotos>,
    which: impl Fn(&Scene) -> bool,
    mut progress: impl FnMut(&str),
    mut test: impl FnMut(GNet, &Scene) -> Result<T, GnetError>,
) -> Result<Vec<T>, GnetError> {
    let names: Vec<&str> = scenes
        .iter()
        .filter(|s| !s.is_composed())
        .map(|s| s.name.as_str())
        .collect();
    let mut out = vec![];
    for s in scenes.iter().filter(|s| s.is_photo() && which(s)) {
        // The photo and its mirror image both stay out, and every composed scene holding its pixels.
        let keep = training_photos(&names, &s.name, sub)?;
        let train: Vec<&Scene> = scenes
            .iter()
            .filter(|t| t.built_from().iter().all(|p| keep.contains(p)))
            .collect();
        let net = GNet::train(&train, words, cfg)?;
        out.push(test(net, s)?);
        progress(&s.name);
    }
    Ok(out)
}

/// `test` on every photo: with `as_is`, those weights as they are (photos outside their training
/// set); without, leave-one-photo-out (`held_out`).
pub fn per_photo<T>(
    scenes: &[Scene],
    words: &WordVectors,
    cfg: &TrainConfig,
    as_is: Option<&GNet>,
    sub: Option<TrainPhotos>,
    progress: impl FnMut(&str),
    mut test: impl FnMut(&GNet, &Scene) -> Result<T, GnetError>,
) -> Result<Vec<T>, GnetError> {
    match as_is {
        Some(net) => scenes
            .iter()
            .filter(|s| s.is_photo())
            .map(|s| test(net, s))
            .collect(),
        None => held_out_on(
            scenes,
            words,
            cfg,
            sub,
            |_| true,
            progress,
            |net, s| test(&net, s),
        ),
    }
}

/// The open question's samples: what people said that has a second description, and how often the
/// request with it folded in singles out the target (the best-scored kept proposal covers it). All
/// of them, not only those the request alone missed: the open question is asked where the belief is
/// spread thin, mostly after a request that names little, and the requests G-Net missed are the
/// harder objects, whatever is said of them.
pub fn open_question_counts(exprs: &[ExpressionResult]) -> (usize, usize) {
    let asked: Vec<&ExpressionResult> = exprs
        .iter()
        .filter(|e| !e.generated && e.second_top1.is_some())
        .collect();
    let resolved = asked.iter().filter(|e| e.second_top1 == Some(true)).count();
    (asked.len(), resolved)
}

/// Observation-model samples: scores of kept proposals covering the meant object (IoU >= 0.5) and of
/// those clearly on something else (IoU < 0.3); boxes in between are neither.
pub fn observation_samples(exprs: &[ExpressionResult]) -> (Vec<f64>, Vec<f64>) {
    let all = || exprs.iter().flat_map(|e| e.proposal_scores.iter());
    (
        all()
            .filter(|p| p.1 >= 0.5)
            .map(|p| f64::from(p.0))
            .collect(),
        all()
            .filter(|p| p.1 < 0.3)
            .map(|p| f64::from(p.0))
            .collect(),
    )
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Summary {
    pub expressions: usize,
    pub top1: usize,
    pub top1_rate: f64,
    /// The paper's metrics on the labelled boxes: accuracy of "score >= t means target" over every
    /// candidate, averaged over t = 0.1 .. 0.9; and the mean |score - truth|.
    pub mean_accuracy: f64,
    pub l1: f64,
    /// The same with all-zero scores, the floor these photos set.
    pub mean_accuracy_all_zero: f64,
    pub l1_all_zero: f64,
}

pub fn summarise(r: &[&ExpressionResult], on_proposals: bool) -> Summary {
    let n = r.len();
    let top1 = r
        .iter()
        .filter(|e| {
            if on_proposals {
                e.proposals_top1
            } else {
                e.labels_top1
            }
        })
        .count();
    let pairs: Vec<(f32, bool)> = r
        .iter()
        .flat_map(|e| e.label_scores.iter().copied())
        .collect();
    let m = pairs.len().max(1) as f64;
    let acc = |f: &dyn Fn(f32) -> f32| {
        (1..=9)
            .map(|k| {
                let t = k as f32 / 10.0;
                pairs.iter().filter(|(s, y)| (f(*s) >= t) == *y).count() as f64 / m
            })
            .sum::<f64>()
            / 9.0
    };
    let l1 = |f: &dyn Fn(f32) -> f32| {
        pairs
            .iter()
            .map(|(s, y)| (f(*s) - if *y { 1.0 } else { 0.0 }).abs() as f64)
            .sum::<f64>()
            / m
    };
    Summary {
        expressions: n,
        top1,
        top1_rate: top1 as f64 / n.max(1) as f64,
        mean_accuracy: acc(&|s| s),
        l1: l1(&|s| s),
        mean_accuracy_all_zero: acc(&|_| 0.0),
        l1_all_zero: l1(&|_| 0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_learning_curves_training_photos_leave_the_held_out_one_out_and_are_drawn_reproducibly() {
        // Each photo twice, as the scenes list it with its mirror image.
        let names: Vec<String> = (1..=20).map(|k| format!("p/{k}.jpeg")).collect();
        let listed: Vec<&str> = names
            .iter()
            .flat_map(|n| [n.as_str(), n.as_str()])
            .collect();
        let all = training_photos(&listed, "p/3.jpeg", None).unwrap();
        assert_eq!(all.len(), 19);
        assert!(!all.contains(&"p/3.jpeg"));
        let sub = |count, draw| TrainPhotos { count, draw };
        let five = training_photos(&listed, "p/3.jpeg", Some(sub(5, 1))).unwrap();
        assert_eq!(five.len(), 5);
        assert!(!five.contains(&"p/3.jpeg"));
        assert!(
            five.windows(2).all(|w| w[0] < w[1]),
            "sorted, no repeats: {five:?}"
        );
        assert_eq!(
            five,
            training_photos(&listed, "p/3.jpeg", Some(sub(5, 1))).unwrap()
        );
        // Another draw, and another held-out photo, draw other subsets.
        assert_ne!(
            five,
            training_photos(&listed, "p/3.jpeg", Some(sub(5, 2))).unwrap()
        );
        assert_ne!(
            five,
            training_photos(&listed, "p/4.jpeg", Some(sub(5, 1))).unwrap()
        );
        assert_eq!(
            training_photos(&listed, "p/3.jpeg", Some(sub(19, 7))).unwrap(),
            all
        );
        let err = training_photos(&listed, "p/3.jpeg", Some(sub(20, 1)))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("20 training photos") && err.contains("19 other"),
            "{err}"
        );
        assert!(training_photos(&listed, "p/3.jpeg", Some(sub(0, 1))).is_err());
    }
}
