//! How two objects stand from their boxes alone (the relation module's input until R-Net lands): for
//! the ordered pair (a, b), P(a on b), P(a under b), P(neither), from the pair's geometry by a small
//! network trained on obr.json. The pair is scored both ways and averaged, so (a, b) and (b, a) agree
//! by construction: P(a on b) = P(b under a).

use candle_core::{Device, Tensor, D};
use serde::{Deserialize, Serialize};

use crate::data::{Rel, Scene};
use crate::nn::{self, Init, Params};
use crate::GnetError;

pub const FEATURES: usize = 10;
const HIDDEN: usize = 16;

/// The geometry of the ordered pair (a, b), boxes in image pixels.
pub fn pair_features(a: [f64; 4], b: [f64; 4], image: (u32, u32)) -> [f32; FEATURES] {
    let (w, h) = ((a[2] - a[0]).max(1.0), (a[3] - a[1]).max(1.0));
    let (wb, hb) = ((b[2] - b[0]).max(1.0), (b[3] - b[1]).max(1.0));
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let union = w * h + wb * hb - inter;
    let ih = image.1.max(1) as f64;
    [
        (((b[0] + b[2]) - (a[0] + a[2])) / 2.0 / w) as f32,
        (((b[1] + b[3]) - (a[1] + a[3])) / 2.0 / h) as f32,
        (wb / w).ln() as f32,
        (hb / h).ln() as f32,
        (inter / union) as f32,
        (inter / (w * h)) as f32,
        (inter / (wb * hb)) as f32,
        ((a[3] - b[3]) / ih * 4.0) as f32,
        ((a[1] - b[1]) / ih * 4.0) as f32,
        ((w * h) / (wb * hb)).ln() as f32,
    ]
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PairModel {
    /// `[FEATURES, HIDDEN]`, `[HIDDEN]`, `[HIDDEN, 3]`, `[3]`; classes on, under, none.
    pub w1: Vec<f32>,
    pub b1: Vec<f32>,
    pub w2: Vec<f32>,
    pub b2: Vec<f32>,
}

fn forward(
    x: &Tensor,
    w1: &Tensor,
    b1: &Tensor,
    w2: &Tensor,
    b2: &Tensor,
) -> candle_core::Result<Tensor> {
    x.matmul(w1)?
        .broadcast_add(b1)?
        .tanh()?
        .matmul(w2)?
        .broadcast_add(b2)
}

pub fn class(r: Rel) -> u32 {
    match r {
        Rel::On => 0,
        Rel::Under => 1,
        Rel::None => 2,
    }
}

/// The pair network fitted to `xs` (rows of `inputs` features) and their classes (`class`).
pub fn fit_mlp(
    xs: &[Vec<f32>],
    ys: &[u32],
    inputs: usize,
    seed: u64,
) -> Result<PairModel, GnetError> {
    let x = nn::matrix(xs)?;
    let y = Tensor::from_vec(ys.to_vec(), ys.len(), &Device::Cpu)?;
    let mut rng = nn::rng(seed);
    let mut p = Params::default();
    let w1 = p.add("w1", &[inputs, HIDDEN], Init::Uniform(0.5), &mut rng)?;
    let b1 = p.add("b1", &[HIDDEN], Init::Fill(0.0), &mut rng)?;
    let w2 = p.add("w2", &[HIDDEN, 3], Init::Uniform(0.5), &mut rng)?;
    let b2 = p.add("b2", &[3], Init::Fill(0.0), &mut rng)?;
    nn::fit(&p, 600, 0.02, 1e-3, || {
        let logits = forward(&x, &w1, &b1, &w2, &b2)?;
        candle_nn::loss::cross_entropy(&logits, &y)
    })?;
    Ok(PairModel {
        w1: nn::flat(&w1)?,
        b1: nn::flat(&b1)?,
        w2: nn::flat(&w2)?,
        b2: nn::flat(&b2)?,
    })
}

impl PairModel {
    /// Trained on every ordered pair of labelled objects in `scenes` that have relations.
    pub fn train(scenes: &[&Scene], seed: u64) -> Result<PairModel, GnetError> {
        let (mut xs, mut ys) = (vec![], vec![]);
        for s in scenes {
            let Some(rel) = &s.relations else { continue };
            for (i, a) in s.objects.iter().enumerate() {
                for (j, b) in s.objects.iter().enumerate() {
                    if i != j {
                        xs.push(pair_features(a.feat.bbox, b.feat.bbox, s.size).to_vec());
                        ys.push(class(rel[i][j]));
                    }
                }
            }
        }
        if xs.is_empty() {
            return Err(GnetError::Invalid(
                "no labelled relations to train on (obr.json)".into(),
            ));
        }
        fit_mlp(&xs, &ys, FEATURES, seed)
    }

    fn logits(&self, x: &Tensor) -> Result<Tensor, GnetError> {
        let inputs = self.w1.len() / HIDDEN;
        let t = |v: &[f32], s: &[usize]| Tensor::from_slice(v, s, &Device::Cpu);
        Ok(forward(
            x,
            &t(&self.w1, &[inputs, HIDDEN])?,
            &t(&self.b1, &[HIDDEN])?,
            &t(&self.w2, &[HIDDEN, 3])?,
            &t(&self.b2, &[3])?,
        )?)
    }

    /// `[P(a on b), P(a under b), P(neither)]` of every row (`rows[k]`: the ordered pair's inputs);
    /// `swapped[k]`: the row of the same pair the other way round, whose answer is averaged in
    /// (P(a on b) = P(b under a) by construction).
    pub fn symmetric(
        &self,
        rows: &[Vec<f32>],
        swapped: &[usize],
    ) -> Result<Vec<[f32; 3]>, GnetError> {
        if rows.is_empty() {
            return Ok(vec![]);
        }
        let p = nn::flat(&candle_nn::ops::softmax(
            &self.logits(&nn::matrix(rows)?)?,
            D::Minus1,
        )?)?;
        Ok((0..rows.len())
            .map(|k| {
                let (ij, ji) = (&p[k * 3..], &p[swapped[k] * 3..]);
                let on = 0.5 * (ij[0] + ji[1]);
                let under = 0.5 * (ij[1] + ji[0]);
                [on, under, (1.0 - on - under).max(0.0)]
            })
            .collect())
    }

    /// `[n * n]` rows of `[P(i on j), P(i under j), P(neither)]` for every ordered pair of `boxes`
    /// (zeros on the diagonal).
    pub fn relations(
        &self,
        boxes: &[[f64; 4]],
        image: (u32, u32),
    ) -> Result<Vec<[f32; 3]>, GnetError> {
        let n = boxes.len();
        self.every_pair(n, &|| {
            (0..n * n)
                .map(|k| pair_features(boxes[k / n], boxes[k % n], image).to_vec())
                .collect()
        })
    }

    /// The symmetric scores of every ordered pair of `n` objects, `[i * n + j]`, from `rows()` (the
    /// inputs of every ordered pair in that order, asked for only where there is a pair); zeros on
    /// the diagonal.
    pub fn every_pair(
        &self,
        n: usize,
        rows: &dyn Fn() -> Vec<Vec<f32>>,
    ) -> Result<Vec<[f32; 3]>, GnetError> {
        let mut out = vec![[0f32; 3]; n * n];
        if n < 2 {
            return Ok(out);
        }
        let swapped: Vec<usize> = (0..n * n).map(|k| (k % n) * n + k / n).collect();
        let p = self.symmetric(&rows(), &swapped)?;
        for k in 0..n * n {
            if k / n != k % n {
                out[k] = p[k];
            }
        }
        Ok(out)
    }
}
