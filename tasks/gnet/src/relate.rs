//! R-Net on the labelled real scenes: every obr.json photo's labelled boxes and the detector's
//! proposals standing for them, R-Net's settings chosen by cross-validation inside the training
//! photos, and leave-one-photo-out figures against the all-"none" answer and the geometry-only pair
//! model.

use invigorate_vision::efficientnet::{CropSettings, EfficientNetLite0};
use std::path::Path;

use invigorate_vision::nanodet::Detector;
use invigorate_vision::pool::iou;
use serde::Serialize;

use crate::data::{self, Rel, Scene};
use crate::eval::{training_photos, TrainPhotos};
use crate::pairs::PairModel;
use crate::rnet::{most_likely, PairSet, RNet, RNetConfig};
use crate::GnetError;

/// One photo (or its mirror image) with relations.
#[derive(Clone, Debug)]
pub struct RelPhoto {
    pub name: String,
    pub mirrored: bool,
    pub size: (u32, u32),
    pub labelled: PairSet,
    /// The detector's proposals standing for labelled objects (IoU >= 0.5, each proposal for one
    /// object at most), and which labelled object each stands for.
    pub detected: PairSet,
    pub stands_for: Vec<usize>,
}

/// For each labelled box, the proposal standing for it: greedily by IoU, best first, 0.5 or more.
pub fn match_proposals(labels: &[[f64; 4]], proposals: &[[f64; 4]]) -> Vec<Option<usize>> {
    let mut pairs: Vec<(f64, usize, usize)> = vec![];
    for (i, l) in labels.iter().enumerate() {
        for (k, p) in proposals.iter().enumerate() {
            let v = iou(l, p);
            if v >= 0.5 {
                pairs.push((v, i, k));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out = vec![None; labels.len()];
    let mut taken = vec![false; proposals.len()];
    for (_, i, k) in pairs {
        if out[i].is_none() && !taken[k] {
            out[i] = Some(k);
            taken[k] = true;
        }
    }
    out
}

/// The photos under `root` that obr.json covers (each followed by its mirror image with
/// `mirrored`), and all the scenes (for the geometry-only baseline).
pub fn load(
    detector: &Detector,
    root: &Path,
    mirrored: bool,
) -> Result<(Vec<Scene>, Vec<RelPhoto>), GnetError> {
    load_encoded(detector, None, root, mirrored)
}

/// `load`, every box also encoded by the ImageNet crop encoder where one is given.
pub fn load_encoded(
    detector: &Detector,
    encoder: Option<(&EfficientNetLite0, &CropSettings)>,
    root: &Path,
    mirrored: bool,
) -> Result<(Vec<Scene>, Vec<RelPhoto>), GnetError> {
    let mut photos = vec![];
    let scenes = data::load_encoded(detector, encoder, root, mirrored, |frame, img, s| {
        let Some(rel) = &s.relations else {
            return Ok(());
        };
        let maps = frame
            .features
            .as_ref()
            .ok_or_else(|| GnetError::Invalid("the detector's frame has no feature maps".into()))?;
        let labelled = PairSet::new(
            maps,
            img,
            s.objects.iter().map(|o| o.feat.bbox).collect(),
            s.objects.iter().map(|o| o.feat.visual()).collect(),
            rel.clone(),
        );
        let pboxes: Vec<[f64; 4]> = s.proposals.iter().map(|p| p.feat.bbox).collect();
        let matched = match_proposals(&labelled.boxes, &pboxes);
        let stands_for: Vec<usize> = (0..matched.len())
            .filter(|&i| matched[i].is_some())
            .collect();
        let props: Vec<usize> = stands_for.iter().filter_map(|&i| matched[i]).collect();
        let detected = PairSet::new(
            maps,
            img,
            props.iter().map(|&k| pboxes[k]).collect(),
            props
                .iter()
                .map(|&k| s.proposals[k].feat.visual())
                .collect(),
            stands_for
                .iter()
                .map(|&i| stands_for.iter().map(|&j| rel[i][j]).collect())
                .collect(),
        );
        photos.push(RelPhoto {
            name: s.name.clone(),
            mirrored: s.mirrored,
            size: s.size,
            labelled,
            detected,
            stands_for,
        });
        Ok(())
    })?;
    Ok((scenes, photos))
}

/// Pairwise accuracy over ordered pairs, and recall and precision of the related (on / under) pairs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Figures {
    pub pairs: usize,
    pub pairwise_accuracy: f64,
    pub related_pairs: usize,
    pub related_recall: f64,
    pub related_precision: f64,
}

/// Figures of `(truth, predicted)` ordered pairs.
pub fn figures(outcomes: &[(Rel, Rel)]) -> Figures {
    let n = outcomes.len();
    let right = outcomes.iter().filter(|(t, p)| t == p).count();
    let related = outcomes.iter().filter(|(t, _)| *t != Rel::None).count();
    let found = outcomes
        .iter()
        .filter(|(t, p)| *t != Rel::None && t == p)
        .count();
    let said = outcomes.iter().filter(|(_, p)| *p != Rel::None).count();
    let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    Figures {
        pairs: n,
        pairwise_accuracy: share(right, n),
        related_pairs: related,
        related_recall: share(found, related),
        related_precision: share(found, said),
    }
}

/// What model selection maximises: the mean of pairwise accuracy and related-pair recall (the
/// all-"none" answer scores 0.37 on the real scenes, a perfect one 1).
pub fn selection_score(f: &Figures) -> f64 {
    0.5 * (f.pairwise_accuracy + f.related_recall)
}

/// R-Net's outcome on one ordered pair of labelled objects.
#[derive(Clone, Debug, Serialize)]
pub struct PairOutcome {
    pub photo: String,
    pub a: usize,
    pub b: usize,
    pub truth: String,
    pub predicted: String,
    /// `[P(a on b), P(a under b), P(neither)]`; None where the detector has no proposal for a or b.
    pub scores: Option<[f32; 3]>,
}

pub fn rel_name(r: Rel) -> &'static str {
    match r {
        Rel::On => "on",
        Rel::Under => "under",
        Rel::None => "none",
    }
}

/// Every ordered pair of the photo's labelled objects with R-Net's scores over the labelled boxes.
pub fn on_labelled(net: &RNet, p: &RelPhoto) -> Result<Vec<PairOutcome>, GnetError> {
    let r = net.relations(&p.labelled)?;
    let n = p.labelled.len();
    Ok(ordered(n)
        .map(|(i, j)| {
            let s = r[i * n + j];
            outcome(p, i, j, Some(s))
        })
        .collect())
}

/// The same pairs over the proposals standing for them: a pair with an object the detector has no
/// proposal for is predicted "none" (the robot sees no such pair).
pub fn on_detected(net: &RNet, p: &RelPhoto) -> Result<Vec<PairOutcome>, GnetError> {
    let r = net.relations(&p.detected)?;
    let m = p.detected.len();
    let at = |i: usize| p.stands_for.iter().position(|&k| k == i);
    Ok(ordered(p.labelled.len())
        .map(|(i, j)| {
            let s = match (at(i), at(j)) {
                (Some(a), Some(b)) => Some(r[a * m + b]),
                _ => None,
            };
            outcome(p, i, j, s)
        })
        .collect())
}

fn ordered(n: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..n).flat_map(move |i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
}

fn outcome(p: &RelPhoto, i: usize, j: usize, s: Option<[f32; 3]>) -> PairOutcome {
    PairOutcome {
        photo: p.name.clone(),
        a: i,
        b: j,
        truth: rel_name(p.labelled.truth[i][j]).into(),
        predicted: rel_name(s.map_or(Rel::None, most_likely)).into(),
        scores: s,
    }
}

pub fn parse_rel(s: &str) -> Rel {
    match s {
        "on" => Rel::On,
        "under" => Rel::Under,
        _ => Rel::None,
    }
}

pub fn outcome_figures(o: &[PairOutcome]) -> Figures {
    figures(
        &o.iter()
            .map(|o| (parse_rel(&o.truth), parse_rel(&o.predicted)))
            .collect::<Vec<_>>(),
    )
}

/// The geometry-only baseline (G-Net's pair model) on the photo's labelled boxes.
pub fn geometry_baseline(model: &PairModel, p: &RelPhoto) -> Result<Vec<(Rel, Rel)>, GnetError> {
    let r = model.relations(&p.labelled.boxes, p.size)?;
    let n = p.labelled.len();
    Ok(ordered(n)
        .map(|(i, j)| (p.labelled.truth[i][j], most_likely(r[i * n + j])))
        .collect())
}

/// The settings cross-validation chooses among.
pub fn grid(base: &RNetConfig) -> Vec<RNetConfig> {
    let mut out = vec![];
    for project in [0, 4] {
        for related_weight in [1.0, 3.0] {
            out.push(RNetConfig {
                project,
                related_weight,
                ..base.clone()
            });
        }
    }
    out
}

pub const INNER_FOLDS: usize = 5;

/// Each setting's cross-validation score inside `train` (folds of whole photos, a photo with its
/// mirror image), and the best setting.
pub fn select(
    train: &[&RelPhoto],
    base: &RNetConfig,
) -> Result<(RNetConfig, Vec<(RNetConfig, f64)>), GnetError> {
    let mut names: Vec<&str> = train.iter().map(|p| p.name.as_str()).collect();
    names.sort();
    names.dedup();
    let fold = |p: &RelPhoto| names.iter().position(|n| *n == p.name).unwrap_or(0) % INNER_FOLDS;
    let mut scored = vec![];
    for cfg in grid(base) {
        let mut outcomes = vec![];
        for k in 0..INNER_FOLDS.min(names.len()) {
            let fit: Vec<&PairSet> = train
                .iter()
                .filter(|p| fold(p) != k)
                .map(|p| &p.labelled)
                .collect();
            let net = RNet::train(&fit, &cfg)?;
            for p in train.iter().filter(|p| fold(p) == k && !p.mirrored) {
                outcomes.extend(on_labelled(&net, p)?);
            }
        }
        scored.push((cfg, selection_score(&outcome_figures(&outcomes))));
    }
    let best = scored
        .iter()
        .fold(None::<&(RNetConfig, f64)>, |b, s| match b {
            Some(b) if b.1 >= s.1 => Some(b),
            _ => Some(s),
        })
        .map(|s| s.0.clone())
        .ok_or_else(|| GnetError::Invalid("no R-Net setting to choose from".into()))?;
    Ok((best, scored))
}

/// R-Net trained on `train` with the setting cross-validation inside it chooses.
pub fn train_selected(train: &[&RelPhoto], base: &RNetConfig) -> Result<RNet, GnetError> {
    let (cfg, _) = select(train, base)?;
    let sets: Vec<&PairSet> = train.iter().map(|p| &p.labelled).collect();
    RNet::train(&sets, &cfg)
}

/// One held-out photo's outcomes: R-Net on the labelled boxes and on the proposals, the geometry
/// baseline, and the setting chosen without it.
pub struct HeldOut {
    pub photo: String,
    pub chosen: RNetConfig,
    pub labelled: Vec<PairOutcome>,
    pub detected: Vec<PairOutcome>,
    pub geometry: Vec<(Rel, Rel)>,
    /// The network trained without the photo.
    pub net: RNet,
}

/// Leave-one-photo-out: for every photo `which` picks, R-Net (its setting chosen inside the other
/// photos) and the pair model trained without it and its mirror image, tested on it.
pub fn held_out(
    scenes: &[Scene],
    photos: &[RelPhoto],
    base: &RNetConfig,
    which: impl Fn(&str) -> bool,
    progress: impl FnMut(&str),
) -> Result<Vec<HeldOut>, GnetError> {
    held_out_on(scenes, photos, base, None, which, progress)
}

/// `held_out` with each fold's training photos cut to `sub` (None: all the others): R-Net, its
/// setting search and the geometry baseline see only those.
pub fn held_out_on(
    scenes: &[Scene],
    photos: &[RelPhoto],
    base: &RNetConfig,
    sub: Option<TrainPhotos>,
    which: impl Fn(&str) -> bool,
    mut progress: impl FnMut(&str),
) -> Result<Vec<HeldOut>, GnetError> {
    let names: Vec<&str> = photos.iter().map(|p| p.name.as_str()).collect();
    let mut out = vec![];
    for p in photos.iter().filter(|p| !p.mirrored && which(&p.name)) {
        let keep = training_photos(&names, &p.name, sub)?;
        let train: Vec<&RelPhoto> = photos
            .iter()
            .filter(|t| keep.contains(&t.name.as_str()))
            .collect();
        let (chosen, _) = select(&train, base)?;
        let sets: Vec<&PairSet> = train.iter().map(|t| &t.labelled).collect();
        let net = RNet::train(&sets, &chosen)?;
        let others: Vec<&Scene> = scenes
            .iter()
            .filter(|s| keep.contains(&s.name.as_str()))
            .collect();
        let geometry = PairModel::train(&others, base.seed)?;
        out.push(HeldOut {
            photo: p.name.clone(),
            chosen,
            labelled: on_labelled(&net, p)?,
            detected: on_detected(&net, p)?,
            geometry: geometry_baseline(&geometry, p)?,
            net,
        });
        progress(&p.name);
    }
    Ok(out)
}

/// Observation-model samples from scored pairs: the score vectors `[parent, child, none]` (the
/// planner's order: parent = a under b) of pairs whose truth was parent, child, none.
pub fn observation_samples(o: &[PairOutcome]) -> [Vec<[f64; 3]>; 3] {
    let mut out: [Vec<[f64; 3]>; 3] = Default::default();
    for x in o {
        let Some(s) = x.scores else { continue };
        let v = [s[1] as f64, s[0] as f64, s[2] as f64];
        let k = match parse_rel(&x.truth) {
            Rel::Under => 0,
            Rel::On => 1,
            Rel::None => 2,
        };
        out[k].push(v);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_count_related_pairs_by_their_direction() {
        use Rel::*;
        // 2 related pairs: one found, one called the wrong way; one "none" called related.
        let f = figures(&[
            (On, On),
            (Under, On),
            (None, None),
            (None, Under),
            (None, None),
        ]);
        assert_eq!(f.pairs, 5);
        assert!((f.pairwise_accuracy - 0.6).abs() < 1e-12);
        assert_eq!(f.related_pairs, 2);
        assert!((f.related_recall - 0.5).abs() < 1e-12);
        // 3 pairs said to be related, 1 of them right.
        assert!((f.related_precision - 1.0 / 3.0).abs() < 1e-12);
        let none = figures(&[(On, None), (None, None)]);
        assert_eq!(none.related_recall, 0.0);
        assert_eq!(none.related_precision, 0.0);
    }

    #[test]
    fn proposals_stand_for_one_label_each_best_overlap_first() {
        let labels = [
            [0.0, 0.0, 10.0, 10.0],
            [1.0, 0.0, 11.0, 10.0],
            [50.0, 50.0, 60.0, 60.0],
        ];
        // Proposal 0 is the best for both first labels (IoU 1 and 0.82); label 1 takes it, label 0
        // gets its second best, proposal 1 (IoU 0.7); nothing stands for label 2.
        let props = [
            [1.0, 0.0, 11.0, 10.0],
            [0.0, 0.0, 10.0, 7.0],
            [80.0, 80.0, 90.0, 90.0],
        ];
        assert_eq!(
            match_proposals(&labels, &props),
            vec![Some(1), Some(0), None]
        );
    }
}
