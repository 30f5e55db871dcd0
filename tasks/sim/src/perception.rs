//! Simulated perception: what O-Net, G-Net and R-Net would report for a scene, wrong in the ways real
//! networks are wrong. The noise model, module by module (parameters in `PerceptionNoise`):
//! - detection: an object is missed with P = miss_visible + miss_occluded * occlusion^2, and never seen
//!   below min_visible; false positives arrive Poisson(false_positives) per image with fresh track ids;
//!   boxes jitter by a Gaussian of box_jitter times their size;
//! - classes: an object is confused with probability class_confusion, once per episode (a detector is
//!   consistently wrong about an object); its true class then scores U(0.1, 0.35) under a wrong name,
//!   else U(0.35, 0.95); other classes score U(0, 0.1). As in O-Net's object pool, the class score
//!   reported for a track is the mean over all its detections so far;
//! - grounding: an object the utterance fits scores like a target, one of the same category like a
//!   distractor, anything else like an unrelated object (Beta distributions); occlusion o moves a fitting
//!   object to the distractor distribution with probability o;
//! - relations: each detected pair's score vector is Dirichlet around the true class, moved to a wrong
//!   class with probability relation_confusion_touching (image boxes overlap) or relation_confusion_apart.
//!
//! Tracking is perfect for real objects (their scene id is the track id).

/// What the simulated object pool remembers across frames of one episode.
#[derive(Clone, Debug, Default)]
pub struct Tracks {
    false_positives: u32,
    /// Per object: confused or not, and the running (sum, count) of its subject-class scores.
    objects: std::collections::BTreeMap<u32, (bool, f64, u32)>,
    /// Frames whose context phrase was grounded (seeds their draws).
    context_frames: u64,
}

use std::collections::BTreeMap;

use invigorate_msg::{
    GroundingScore, Interpretation, ObjectId, Observation, Percept, RelationScore, SeenObject,
    Stacking, StatedRelation,
};
use invigorate_planner::obs_model::synthetic::ScoreNoise;
use rand::Rng;
use rand_distr::{Distribution, Normal, Poisson};
use serde::{Deserialize, Serialize};

use crate::camera::{Camera, Render};
use crate::config::PerceptionNoise;
use crate::language::{Expr, Utterance};
use crate::scene::Scene;

/// Track ids of false positives start here (real objects use their scene ids, which are small).
pub const FALSE_POSITIVE_BASE: ObjectId = 10_000;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub track: ObjectId,
    /// The scene object behind it; None for a false positive.
    pub truth: Option<u32>,
    /// `[x1, y1, x2, y2]` in image pixels.
    pub bbox: [f64; 4],
    /// The detector's most likely class name and its score.
    pub label: String,
    pub label_score: f64,
    /// Fraction hidden by other objects.
    pub occlusion: f64,
    /// Top centre of the object's visible points in the base frame (from its point cloud): where a
    /// grasp or a pointing gesture aims. None for a false positive (no points behind it).
    #[serde(default)]
    pub grasp_point: Option<[f64; 3]>,
}

/// Everything one simulated frame yields: detections with their truth beside, and the planner's
/// percept built from them. What leaves the simulator is [`SimObservation::to_msg`], without truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimObservation {
    pub detections: Vec<Detection>,
    pub percept: Percept,
}

impl SimObservation {
    pub fn truth_of(&self, track: ObjectId) -> Option<u32> {
        self.detections
            .iter()
            .find(|d| d.track == track)
            .and_then(|d| d.truth)
    }

    /// The perceive -> plan message: no truth, no occlusion, a caption per object.
    pub fn to_msg(
        &self,
        captions: &[(ObjectId, Utterance)],
        interpretations: BTreeMap<ObjectId, Vec<Interpretation>>,
    ) -> Observation {
        Observation {
            objects: self
                .detections
                .iter()
                .map(|d| SeenObject {
                    id: d.track,
                    bbox: d.bbox,
                    label: d.label.clone(),
                    label_score: d.label_score,
                    grasp_point: d.grasp_point,
                    grasp: None,
                    no_grasp: None,
                    caption: captions
                        .iter()
                        .find(|c| c.0 == d.track)
                        .map_or_else(|| format!("the {}", d.label), |c| c.1.text()),
                })
                .collect(),
            percept: self.percept.clone(),
            interpretations,
        }
    }
}

pub struct Perception<'a> {
    pub noise: &'a PerceptionNoise,
    pub camera: &'a Camera,
}

impl Perception<'_> {
    fn scores(&self, confusion: f64) -> ScoreNoise {
        let n = self.noise;
        ScoreNoise {
            target: n.grounding_target,
            distractor: n.grounding_distractor,
            other: n.grounding_other,
            distractor_share: 0.0,
            relation_true: n.relation_true,
            relation_other: n.relation_other,
            relation_confusion: confusion,
        }
    }

    /// One frame: render, detect, ground `utterance`, relate every detected pair.
    pub fn observe(
        &self,
        rng: &mut impl Rng,
        scene: &Scene,
        utterance: &Utterance,
        tracks: &mut Tracks,
    ) -> SimObservation {
        let render = self.camera.render(scene);
        self.observe_render(rng, scene, &render, utterance, tracks)
    }

    pub fn observe_render(
        &self,
        rng: &mut impl Rng,
        scene: &Scene,
        render: &Render,
        utterance: &Utterance,
        tracks: &mut Tracks,
    ) -> SimObservation {
        let n = self.noise;
        let fits = utterance.fits(scene);
        let subject = utterance.expr.category();
        let mut detections = vec![];
        let mut grounding = vec![];
        let ground = self.scores(0.0);
        for (k, o) in scene.objects.iter().enumerate() {
            let occ = render.occlusion(k);
            if 1.0 - occ < n.min_visible
                || rng.gen::<f64>() < n.miss_visible + n.miss_occluded * occ * occ
            {
                continue;
            }
            let Some(b) = self.camera.image_box(o.min(), o.max()) else {
                continue;
            };
            let bbox = jitter(rng, b, n.box_jitter);
            let draw_confusion = rng.gen::<f64>() < n.class_confusion;
            let entry = tracks
                .objects
                .entry(o.id)
                .or_insert((draw_confusion, 0.0, 0));
            let confused = entry.0;
            let true_score = if confused {
                rng.gen_range(0.1..0.35)
            } else {
                rng.gen_range(0.35..0.95)
            };
            let label = if confused {
                crate::scene::CATEGORIES[rng.gen_range(0..crate::scene::CATEGORIES.len())]
                    .name
                    .to_string()
            } else {
                o.category.clone()
            };
            let frame_score = if o.category == subject {
                true_score
            } else {
                rng.gen_range(0.0..0.1)
            };
            entry.1 += frame_score;
            entry.2 += 1;
            let subject_score = entry.1 / entry.2 as f64;
            let fitting =
                fits.contains(&o.id) && !(n.occlusion_degrades_grounding && rng.gen::<f64>() < occ);
            let score = ground.grounding_score(rng, fitting, o.category == subject);
            let cloud = self.camera.point_cloud(render, k);
            let grasp_point = (!cloud.is_empty()).then(|| {
                let top = cloud
                    .iter()
                    .map(|p| p[2] as f64)
                    .fold(f64::NEG_INFINITY, f64::max);
                let n = cloud.len() as f64;
                let cx = cloud.iter().map(|p| p[0] as f64).sum::<f64>() / n;
                let cy = cloud.iter().map(|p| p[1] as f64).sum::<f64>() / n;
                [cx, cy, top]
            });
            detections.push(Detection {
                track: o.id,
                truth: Some(o.id),
                bbox,
                label,
                label_score: true_score,
                occlusion: occ,
                grasp_point,
            });
            grounding.push(GroundingScore {
                object: o.id,
                score,
                subject_class_score: Some(subject_score),
            });
        }
        let fps = if n.false_positives > 0.0 {
            Poisson::new(n.false_positives)
                .expect("positive rate")
                .sample(rng) as usize
        } else {
            0
        };
        let cam = self.camera.config();
        for _ in 0..fps {
            let w = rng.gen_range(20.0..120.0);
            let h = rng.gen_range(20.0..120.0);
            let x = rng.gen_range(0.0..cam.width as f64 - w);
            let y = rng.gen_range(cam.height as f64 * 0.3..cam.height as f64 - h);
            tracks.false_positives += 1;
            let track = FALSE_POSITIVE_BASE + tracks.false_positives;
            detections.push(Detection {
                track,
                truth: None,
                bbox: [x, y, x + w, y + h],
                label: "object".into(),
                label_score: rng.gen_range(0.1..0.4),
                occlusion: 0.0,
                grasp_point: None,
            });
            grounding.push(GroundingScore {
                object: track,
                score: ground.grounding_score(rng, false, false),
                subject_class_score: Some(rng.gen_range(0.0..0.2)),
            });
        }
        let touching_noise = self.scores(n.relation_confusion_touching);
        let apart_noise = self.scores(n.relation_confusion_apart);
        let mut relations = vec![];
        for i in 0..detections.len() {
            for j in i + 1..detections.len() {
                let (a, b) = (&detections[i], &detections[j]);
                let truth = match (a.truth, b.truth) {
                    (Some(x), Some(y)) => scene.relation(x, y),
                    _ => 2,
                };
                let noise = if boxes_overlap(&a.bbox, &b.bbox) {
                    &touching_noise
                } else {
                    &apart_noise
                };
                relations.push(RelationScore {
                    a: a.track,
                    b: b.track,
                    scores: noise.relation_scores(rng, truth),
                });
            }
        }
        let stated = n
            .ground_context
            .then(|| self.stated(scene, utterance, &detections, tracks))
            .flatten();
        let percept = Percept {
            objects: detections.iter().map(|d| d.track).collect(),
            grounding,
            relations,
            stated,
        };
        SimObservation {
            detections,
            percept,
        }
    }

    /// What "the box under the knife" says lies on what, its context phrase grounded over the
    /// detections: an object of the named kind scores like a target, anything else like an
    /// unrelated object (the grounding's Beta models), normalised. Drawn from a generator of its
    /// own, seeded by the scene and the frame, so that turning it on leaves every other draw as it
    /// was (the same cases, the same noise, with and without).
    fn stated(
        &self,
        scene: &Scene,
        utterance: &Utterance,
        detections: &[Detection],
        tracks: &mut Tracks,
    ) -> Option<StatedRelation> {
        use rand::SeedableRng;
        let Expr::Relational {
            relation, other, ..
        } = &utterance.expr
        else {
            return None;
        };
        let stacking = match relation {
            crate::language::Relation::Under => Stacking::ContextOnTarget,
            crate::language::Relation::On => Stacking::TargetOnContext,
            _ => return None,
        };
        tracks.context_frames += 1;
        let seed = scene.objects.iter().fold(tracks.context_frames, |h, o| {
            (h ^ u64::from(o.id) ^ o.x.to_bits() ^ o.y.to_bits().rotate_left(17))
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let ground = self.scores(0.0);
        let scores: Vec<f64> = detections
            .iter()
            .map(|d| {
                let named = d
                    .truth
                    .and_then(|t| scene.get(t))
                    .is_some_and(|o| &o.category == other);
                ground.grounding_score(&mut rng, named, false)
            })
            .collect();
        let sum: f64 = scores.iter().sum();
        Some(StatedRelation {
            stacking,
            phrase: other.clone(),
            context: detections
                .iter()
                .zip(&scores)
                .filter(|_| sum > 0.0)
                .map(|(d, s)| Interpretation {
                    object: d.track,
                    p: s / sum,
                })
                .collect(),
        })
    }

    /// The critic's view of a caption without pointing: how likely the person takes it to mean each
    /// detected object. G-Net grounds the caption; the observation model turns each score into
    /// P(the caption fits that object); the person picks among fitting objects uniformly, so the
    /// interpretation is that probability normalised.
    pub fn interpretation(
        &self,
        rng: &mut impl Rng,
        scene: &Scene,
        caption: &Utterance,
        detections: &[Detection],
        model: &invigorate_planner::ObservationModel,
    ) -> Vec<Interpretation> {
        let fits = caption.fits(scene);
        let ground = self.scores(0.0);
        let subject = caption.expr.category();
        let raw: Vec<(ObjectId, f64)> = detections
            .iter()
            .map(|d| {
                let (fit, same) = d.truth.map_or((false, false), |t| {
                    (
                        fits.contains(&t),
                        scene.get(t).is_some_and(|o| o.category == subject),
                    )
                });
                let score = ground.grounding_score(rng, fit, same);
                (
                    d.track,
                    1.0 / (1.0 + (-model.grounding_log_ratio(score)).exp()),
                )
            })
            .collect();
        let total: f64 = raw.iter().map(|r| r.1).sum();
        raw.into_iter()
            .map(|(object, s)| Interpretation {
                object,
                p: if total > 0.0 { s / total } else { 0.0 },
            })
            .collect()
    }
}

fn jitter(rng: &mut impl Rng, b: [f64; 4], sigma: f64) -> [f64; 4] {
    if sigma <= 0.0 {
        return b;
    }
    let (w, h) = (b[2] - b[0], b[3] - b[1]);
    let g = Normal::new(0.0, sigma).expect("sigma > 0");
    let mut j = [
        b[0] + g.sample(rng) * w,
        b[1] + g.sample(rng) * h,
        b[2] + g.sample(rng) * w,
        b[3] + g.sample(rng) * h,
    ];
    if j[2] < j[0] + 1.0 {
        j[2] = j[0] + 1.0;
    }
    if j[3] < j[1] + 1.0 {
        j[3] = j[1] + 1.0;
    }
    j
}

fn boxes_overlap(a: &[f64; 4], b: &[f64; 4]) -> bool {
    a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]
}
