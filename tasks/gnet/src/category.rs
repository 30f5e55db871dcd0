//! Q-Net's category head: which kind of object a box shows, among the classes of the labelled
//! training objects and the background (linear discriminant analysis with a shrunk covariance on the
//! box's features). It names the kind in the robot's captions, and G-Net's subject module reads its
//! probability of the class a noun names, beside the word-vector match that covers any noun.

use invigorate_vision::pool::iou;
use serde::{Deserialize, Serialize};

use crate::data::Scene;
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
}

impl Category {
    /// Trained on every labelled box of `scenes` and every proposal covering one (IoU >= 0.5), and on
    /// the proposals over none (`BACKGROUND`).
    pub fn train(scenes: &[&Scene]) -> Result<Category, GnetError> {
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
                xs.push(o.feat.visual());
                ys.push(k);
                for p in &s.proposals {
                    if iou(&p.feat.bbox, &o.feat.bbox) >= 0.5 {
                        xs.push(p.feat.visual());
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
                    xs.push(p.feat.visual());
                    ys.push(objects);
                }
            }
        }
        if ys.contains(&objects) {
            classes.push(BACKGROUND.to_string());
        }
        let standardise = Standardise::fit(&xs);
        let rows: Vec<Vec<f32>> = xs.iter().map(|x| standardise.apply(x)).collect();
        let lda = lda::fit(&rows, &ys, classes.len())?;
        Ok(Category {
            classes,
            standardise,
            w: lda.w,
            b: lda.b,
        })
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
        let x = self.standardise.apply(&f.visual());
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
