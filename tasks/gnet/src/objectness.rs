//! Which of the detector's proposals are whole objects on the table: a logistic regression on each
//! proposal's features (region, COCO distribution, colours, place, the detector's score), trained on
//! the labelled photos (a proposal is a whole object when it covers a labelled box at IoU >= 0.5),
//! then greedy suppression of the boxes that cover a kept one (duplicates and parts).

use candle_core::{Device, Tensor};
use invigorate_vision::pool::iou;
use serde::{Deserialize, Serialize};

use crate::data::Scene;
use crate::features::{BoxFeatures, Standardise};
use crate::nn::{self, Init, Params};
use crate::GnetError;

/// The thresholds the training chooses from, and the rule it chooses by (fixed before any figure was
/// seen): the highest recall of labelled objects, in cross-validation inside the training photos,
/// whose candidates per photo stay within `MAX_CANDIDATE_RATIO` times the labelled objects per photo.
pub const THRESHOLDS: [f32; 10] = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5];
pub const MAX_CANDIDATE_RATIO: f64 = 1.5;
/// Inner folds (photos split by index) for choosing the threshold.
pub const INNER_FOLDS: usize = 4;
/// A kept proposal suppresses the less likely ones overlapping it this much.
pub const SUPPRESS_IOU: f64 = 0.5;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Objectness {
    pub standardise: Standardise,
    pub w: Vec<f32>,
    pub b: f32,
    /// Proposals are kept at this probability or more.
    pub keep: f32,
}

fn input(f: &BoxFeatures, score: f32) -> Vec<f32> {
    let mut v = f.visual();
    v.push(score);
    v
}

impl Objectness {
    /// Trained on every proposal of `scenes`, its threshold chosen by cross-validation inside them.
    pub fn train(scenes: &[&Scene], seed: u64) -> Result<Objectness, GnetError> {
        let mut net = Objectness::fit(scenes, seed)?;
        net.keep = Objectness::choose_threshold(scenes, seed)?;
        Ok(net)
    }

    fn choose_threshold(scenes: &[&Scene], seed: u64) -> Result<f32, GnetError> {
        let folds = INNER_FOLDS.min(scenes.len());
        if folds < 2 {
            return Ok(0.5);
        }
        // (recalled, candidates) per threshold, summed over the held-out photos.
        let mut tally = vec![(0usize, 0usize); THRESHOLDS.len()];
        let mut labelled = 0;
        // Folds by photo: a photo's mirror image falls in the photo's fold.
        let mut names: Vec<&str> = vec![];
        for s in scenes {
            if !names.contains(&s.name.as_str()) {
                names.push(&s.name);
            }
        }
        let fold = |s: &Scene| names.iter().position(|n| *n == s.name).unwrap_or(0) % folds;
        for f in 0..folds {
            let train: Vec<&Scene> = scenes.iter().copied().filter(|s| fold(s) != f).collect();
            let mut net = Objectness::fit(&train, seed)?;
            for s in scenes
                .iter()
                .copied()
                .filter(|s| fold(s) == f && !s.mirrored)
            {
                labelled += s.objects.len();
                for (t, &th) in THRESHOLDS.iter().enumerate() {
                    net.keep = th;
                    let kept = net.keep_scene(s);
                    let recalled = s
                        .objects
                        .iter()
                        .filter(|o| {
                            kept.iter()
                                .any(|&k| iou(&s.proposals[k].feat.bbox, &o.feat.bbox) >= 0.5)
                        })
                        .count();
                    tally[t].0 += recalled;
                    tally[t].1 += kept.len();
                }
            }
        }
        let best = THRESHOLDS
            .iter()
            .zip(&tally)
            .filter(|(_, (_, c))| *c as f64 <= MAX_CANDIDATE_RATIO * labelled as f64)
            .max_by(|a, b| a.1 .0.cmp(&b.1 .0).then(a.0.total_cmp(b.0)))
            .map(|(t, _)| *t);
        Ok(best.unwrap_or(*THRESHOLDS.last().expect("thresholds")))
    }

    fn fit(scenes: &[&Scene], seed: u64) -> Result<Objectness, GnetError> {
        let (mut xs, mut ys) = (vec![], vec![]);
        for s in scenes {
            for p in &s.proposals {
                let whole = s
                    .objects
                    .iter()
                    .any(|o| iou(&o.feat.bbox, &p.feat.bbox) >= 0.5);
                xs.push(input(&p.feat, p.score));
                ys.push(if whole { 1f32 } else { 0.0 });
            }
        }
        if xs.is_empty() {
            return Err(GnetError::Invalid(
                "no proposals to train the objectness on".into(),
            ));
        }
        let standardise = Standardise::fit(&xs);
        let rows: Vec<Vec<f32>> = xs.iter().map(|x| standardise.apply(x)).collect();
        let x = nn::matrix(&rows)?;
        let y = Tensor::from_vec(ys.clone(), (ys.len(), 1), &Device::Cpu)?;
        let d = rows[0].len();
        let mut rng = nn::rng(seed);
        let mut p = Params::default();
        let w = p.add("w", &[d, 1], Init::Uniform(0.01), &mut rng)?;
        let b = p.add("b", &[1], Init::Fill(0.0), &mut rng)?;
        nn::fit(&p, 300, 0.01, 0.0, || {
            let z = x.matmul(&w)?.broadcast_add(&b)?;
            // Mean binary cross-entropy with logits, plus an L2 penalty: 600-odd inputs, 400 photos' boxes.
            let bce =
                (z.relu()? - (&z * &y)? + (z.abs()?.neg()?.exp()? + 1.0)?.log()?)?.mean_all()?;
            bce + (w.sqr()?.sum_all()? * 0.01)?
        })?;
        Ok(Objectness {
            standardise,
            w: nn::flat(&w)?,
            b: nn::flat(&b)?[0],
            keep: 0.5,
        })
    }

    /// P(whole object) of one proposal.
    pub fn probability(&self, f: &BoxFeatures, score: f32) -> f32 {
        1.0 / (1.0 + (-self.logit(f, score)).exp())
    }

    pub fn logit(&self, f: &BoxFeatures, score: f32) -> f32 {
        let x = self.standardise.apply(&input(f, score));
        x.iter().zip(&self.w).map(|(a, b)| a * b).sum::<f32>() + self.b
    }

    /// The log-odds that a box (a proposal, a labelled box, a track) is a whole object, G-Net's prior
    /// over candidates; the detector's score read as its best COCO score for the box.
    pub fn prior(&self, f: &BoxFeatures) -> f32 {
        let score = f.coco.iter().copied().fold(0.0, f32::max);
        self.logit(f, score).clamp(-6.0, 6.0)
    }

    /// Indices of a labelled scene's proposals kept as candidates, most likely first.
    pub fn keep_scene(&self, s: &Scene) -> Vec<usize> {
        let props: Vec<(&BoxFeatures, f32)> =
            s.proposals.iter().map(|p| (&p.feat, p.score)).collect();
        self.keep(&props).into_iter().map(|k| k.0).collect()
    }

    /// The proposals kept as candidates, most likely first, with their probabilities.
    pub fn keep(&self, proposals: &[(&BoxFeatures, f32)]) -> Vec<(usize, f32)> {
        let mut p: Vec<(usize, f32)> = proposals
            .iter()
            .enumerate()
            .map(|(i, (f, s))| (i, self.probability(f, *s)))
            .filter(|x| x.1 >= self.keep)
            .collect();
        p.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let mut kept: Vec<(usize, f32)> = vec![];
        for (i, pr) in p {
            if kept
                .iter()
                .all(|(k, _)| iou(&proposals[*k].0.bbox, &proposals[i].0.bbox) < SUPPRESS_IOU)
            {
                kept.push((i, pr));
            }
        }
        kept
    }
}
