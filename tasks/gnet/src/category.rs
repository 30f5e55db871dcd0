//! Q-Net's category head: which kind of object a box shows, among the classes of the labelled
//! training objects and the background (linear discriminant analysis with a shrunk covariance on the
//! box's features). It names the kind in the robot's captions, and G-Net's subject module reads its
//! probability of the class a noun names, beside the word-vector match that covers any noun.

use invigorate_vision::pool::iou;
use serde::{Deserialize, Serialize};

use crate::data::Scene;
use invigorate_vision::efficientnet::CropSettings;

use crate::features::{BoxFeatures, Standardise};
use crate::lda;
use crate::nn;
use crate::GnetError;

/// The class of the proposals over no labelled object (IoU under 0.3 with each): no noun names it.
pub const BACKGROUND: &str = "";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Category {
    /// The class names, sorted, then `BACKGROUND` (where the training had background proposals):
    /// the order of the outputs.
    pub classes: Vec<String>,
    pub standardise: Standardise,
    /// `[inputs, classes]`, row-major.
    pub w: Vec<f32>,
    pub b: Vec<f32>,
    /// How the boxes it reads were cropped for the ImageNet encoder, where it reads their
    /// appearance beside the visual vector (every training box had one); None: the visual vector only.
    #[serde(default)]
    pub appearance: Option<CropSettings>,
    /// Whether it reads the detector's region features and the box's place (else the appearance,
    /// the COCO scores and the colours alone).
    #[serde(default = "yes")]
    pub region: bool,
    /// The softmax regression's inverse penalty (scikit-learn's C), chosen by cross-validation over
    /// the training photos (`PENALTIES`); 1 for weights made before the choice, and for LDA.
    #[serde(default = "one")]
    pub c: f64,
}

fn one() -> f64 {
    1.0
}

/// The inverse penalties the softmax regression chooses from: the encoder's 2,560 values on a few
/// hundred boxes want more than scikit-learn's default C = 1.
pub const PENALTIES: [f64; 3] = [0.1, 0.3, 1.0];

/// Folds of the training photos the penalty is chosen over.
const PENALTY_FOLDS: usize = 4;

fn yes() -> bool {
    true
}

/// What the head reads of a box: the visual vector, or without the region features and the place.
fn head_input(f: &BoxFeatures, region: bool) -> Vec<f32> {
    if region {
        f.visual()
    } else {
        [f.coco.as_slice(), f.colour.as_slice()].concat()
    }
}

/// Multinomial logistic regression on standardised rows: mean cross-entropy plus an L2 penalty of
/// 1 / (2 c n) on the weights (scikit-learn's C = c scaled by the rows), full-batch Adam from zero
/// (convex: no seed). `[inputs, classes]` row-major weights and the biases.
fn softmax_regression(
    rows: &[Vec<f32>],
    labels: &[usize],
    classes: usize,
    c: f64,
) -> Result<(Vec<f32>, Vec<f32>), GnetError> {
    let (n, d) = (rows.len(), rows.first().map_or(0, Vec::len));
    let x = nn::matrix(rows)?;
    let mut onehot = vec![0f32; n * classes];
    for (i, &k) in labels.iter().enumerate() {
        onehot[i * classes + k] = 1.0;
    }
    let y = candle_core::Tensor::from_vec(onehot, (n, classes), &candle_core::Device::Cpu)?;
    let mut p = nn::Params::default();
    let mut rng = nn::rng(0);
    let w = p.add("w", &[d, classes], nn::Init::Fill(0.0), &mut rng)?;
    let b = p.add("b", &[classes], nn::Init::Fill(0.0), &mut rng)?;
    let l2 = 0.5 / (c * n as f64);
    nn::fit(&p, 400, 0.01, 0.0, || {
        let z = x.matmul(&w)?.broadcast_add(&b)?;
        let logp = candle_nn::ops::log_softmax(&z, 1)?;
        let ce = ((&logp * &y)?.sum_all()? / -(n as f64))?;
        ce + (w.sqr()?.sum_all()? * l2)?
    })?;
    Ok((nn::flat(&w)?, nn::flat(&b)?))
}

impl Category {
    /// Trained on every labelled box of `scenes` and every proposal covering one (IoU >= 0.5), and on
    /// the proposals over none (`BACKGROUND`).
    pub fn train(scenes: &[&Scene]) -> Result<Category, GnetError> {
        Self::train_with(scenes, None, true)
    }

    /// `train`, reading each box's appearance too where `appearance` says how the scenes' boxes
    /// were encoded (every box must have its vector), and the region features and place where
    /// `region`. With the appearance, the penalty is chosen by cross-validation over the photos.
    pub fn train_with(
        scenes: &[&Scene],
        appearance: Option<&CropSettings>,
        region: bool,
    ) -> Result<Category, GnetError> {
        let c = match appearance {
            Some(_) => Self::choose_penalty(scenes, appearance, region)?.0,
            None => 1.0,
        };
        Self::fit(scenes, appearance, region, c)
    }

    /// The inverse penalty of `PENALTIES` whose heads, each trained without a fold of the photos
    /// (and every composed scene holding one of them), name the most of that fold's labelled boxes;
    /// ties go to the stronger penalty. With the right answers per penalty. Fewer than
    /// `PENALTY_FOLDS` photos: C = 1, nothing counted.
    pub fn choose_penalty(
        scenes: &[&Scene],
        appearance: Option<&CropSettings>,
        region: bool,
    ) -> Result<(f64, Vec<usize>), GnetError> {
        let mut photos: Vec<&str> = scenes
            .iter()
            .filter(|s| !s.is_composed())
            .map(|s| s.name.as_str())
            .collect();
        photos.sort();
        photos.dedup();
        if photos.len() < PENALTY_FOLDS {
            return Ok((1.0, vec![]));
        }
        let fold = |p: &str| photos.iter().position(|q| *q == p).unwrap_or(0) % PENALTY_FOLDS;
        let mut right = vec![0usize; PENALTIES.len()];
        for f in 0..PENALTY_FOLDS {
            let train: Vec<&Scene> = scenes
                .iter()
                .copied()
                .filter(|s| s.built_from().iter().all(|p| fold(p) != f))
                .collect();
            let test: Vec<&Scene> = scenes
                .iter()
                .copied()
                .filter(|s| s.is_photo() && fold(&s.name) == f)
                .collect();
            for (k, &c) in PENALTIES.iter().enumerate() {
                let head = Self::fit(&train, appearance, region, c)?;
                right[k] += test
                    .iter()
                    .flat_map(|s| &s.objects)
                    .filter(|o| head.ranked(&o.feat).first().map(|r| r.0) == Some(o.class.as_str()))
                    .count();
            }
        }
        let best = (0..PENALTIES.len())
            .max_by(|&a, &b| right[a].cmp(&right[b]).then(b.cmp(&a)))
            .unwrap_or(0);
        Ok((PENALTIES[best], right))
    }

    /// `train_with` at the inverse penalty `c` (the softmax regression's; LDA has none).
    pub fn fit(
        scenes: &[&Scene],
        appearance: Option<&CropSettings>,
        region: bool,
        c: f64,
    ) -> Result<Category, GnetError> {
        if let Some(a) = appearance {
            let boxes = scenes.iter().flat_map(|s| {
                let objects = s.objects.iter().map(|o| &o.feat);
                objects
                    .chain(s.proposals.iter().map(|p| &p.feat))
                    .map(move |f| (s, f))
            });
            for (s, f) in boxes {
                if f.appearance.len() != a.len() {
                    return Err(GnetError::Invalid(format!(
                        "{}: a box with {} appearance values where the crops give {}",
                        s.name,
                        f.appearance.len(),
                        a.len()
                    )));
                }
            }
        }
        let input = |f: &BoxFeatures| match appearance {
            Some(_) => [head_input(f, region), f.appearance.clone()].concat(),
            None => head_input(f, region),
        };
        let mut classes: Vec<String> = scenes
            .iter()
            .flat_map(|s| s.objects.iter().map(|o| o.class.clone()))
            .collect();
        classes.sort();
        classes.dedup();
        let objects = classes.len();
        if classes.is_empty() {
            return Err(GnetError::Invalid(
                "no labelled objects to train the category head on".into(),
            ));
        }
        let (mut xs, mut ys) = (vec![], vec![]);
        for s in scenes {
            for o in &s.objects {
                let k = classes.iter().position(|c| *c == o.class).unwrap_or(0);
                xs.push(input(&o.feat));
                ys.push(k);
                for p in &s.proposals {
                    if iou(&p.feat.bbox, &o.feat.bbox) >= 0.5 {
                        xs.push(input(&p.feat));
                        ys.push(k);
                    }
                }
            }
            // The background as a class of its own: without it every box is some labelled kind, and
            // a patch of table or a part of an object can be the likeliest of the kind asked for.
            for p in &s.proposals {
                if s.objects
                    .iter()
                    .all(|o| iou(&p.feat.bbox, &o.feat.bbox) < 0.3)
                {
                    xs.push(input(&p.feat));
                    ys.push(objects);
                }
            }
        }
        if ys.contains(&objects) {
            classes.push(BACKGROUND.to_string());
        }
        let standardise = Standardise::fit(&xs);
        let rows: Vec<Vec<f32>> = xs.iter().map(|x| standardise.apply(x)).collect();
        // LDA's shared covariance does not fit the encoder's thousands of sparse, non-Gaussian
        // values on a few hundred boxes; a regularised softmax regression does (BENCHMARKS.md).
        let (w, b) = match appearance {
            None => {
                let lda = lda::fit(&rows, &ys, classes.len())?;
                (lda.w, lda.b)
            }
            Some(_) => softmax_regression(&rows, &ys, classes.len(), c)?,
        };
        Ok(Category {
            classes,
            standardise,
            w,
            b,
            appearance: appearance.cloned(),
            region,
            c: if appearance.is_some() { c } else { 1.0 },
        })
    }

    /// What the head reads of a box. A box without the appearance the head reads gets the training
    /// mean in its place (no evidence either way); the appliance encodes every candidate it shows.
    fn input(&self, f: &BoxFeatures) -> Vec<f32> {
        let mut x = head_input(f, self.region);
        if let Some(a) = &self.appearance {
            if f.appearance.len() == a.len() {
                x.extend(&f.appearance);
            } else {
                x.extend(self.standardise.mean.iter().skip(x.len()).take(a.len()));
            }
        }
        x
    }

    /// The shapes agree (a weights file read back).
    pub fn check(&self) -> Result<(), GnetError> {
        let (d, c) = (self.standardise.mean.len(), self.classes.len());
        if c == 0 || self.w.len() != d * c || self.b.len() != c || self.standardise.scale.len() != d
        {
            return Err(GnetError::Invalid(format!(
                "category head: {} classes, {} weights and {} biases for {d} inputs",
                c,
                self.w.len(),
                self.b.len()
            )));
        }
        Ok(())
    }

    /// P(class) of one box, in the order of `classes`.
    pub fn probabilities(&self, f: &BoxFeatures) -> Vec<f32> {
        let x = self.standardise.apply(&self.input(f));
        let c = self.classes.len();
        let z: Vec<f32> = (0..c)
            .map(|k| {
                x.iter()
                    .enumerate()
                    .map(|(i, v)| v * self.w.get(i * c + k).copied().unwrap_or(0.0))
                    .sum::<f32>()
                    + self.b[k]
            })
            .collect();
        nn::softmax(&z)
    }

    /// log(P(class) + 0.02) of one box for each of `classes` (a class this head lacks has P = 0):
    /// G-Net's category term, bounded as its COCO term is.
    pub fn log_evidence(&self, f: &BoxFeatures, classes: &[String]) -> Vec<f32> {
        let p = self.probabilities(f);
        classes
            .iter()
            .map(|c| {
                let share = self
                    .classes
                    .iter()
                    .position(|k| k == c)
                    .map_or(0.0, |i| p[i]);
                (share + 0.02).ln()
            })
            .collect()
    }

    /// The classes of one box, most likely first, with their probabilities (never the background).
    pub fn ranked(&self, f: &BoxFeatures) -> Vec<(&str, f32)> {
        let mut r: Vec<(&str, f32)> = self
            .classes
            .iter()
            .map(String::as_str)
            .zip(self.probabilities(f))
            .collect();
        r.retain(|c| c.0 != BACKGROUND);
        r.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(b.0)));
        r
    }
}
