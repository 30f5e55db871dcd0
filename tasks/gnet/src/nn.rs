//! The small pieces every head here trains with: parameters drawn from a seeded generator (so one
//! seed gives one set of weights), full-batch AdamW, and named tensors to and from safetensors.

use std::collections::BTreeMap;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::GnetError;

/// Named trainable tensors, in a stable order.
#[derive(Default)]
pub struct Params {
    pub vars: BTreeMap<String, Var>,
}

impl Params {
    /// A parameter of `shape`, initialised by `init` (uniform draws from `rng`, a constant, a scaled identity).
    pub fn add(
        &mut self,
        name: &str,
        shape: &[usize],
        init: Init,
        rng: &mut ChaCha8Rng,
    ) -> Result<Tensor, GnetError> {
        let n: usize = shape.iter().product();
        let data: Vec<f32> = match init {
            Init::Uniform(s) => (0..n).map(|_| rng.gen_range(-s..s)).collect(),
            Init::Fill(v) => vec![v; n],
            Init::Identity(v) => (0..n)
                .map(|k| if k / shape[1] == k % shape[1] { v } else { 0.0 })
                .collect(),
        };
        let var = Var::from_tensor(&Tensor::from_vec(data, shape, &Device::Cpu)?)?;
        let t = var.as_tensor().clone();
        self.vars.insert(name.to_string(), var);
        Ok(t)
    }
}

#[derive(Clone, Copy)]
pub enum Init {
    Uniform(f32),
    Fill(f32),
    Identity(f32),
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Full-batch AdamW for `epochs` steps of `loss` (a closure building the graph from the current
/// parameters); returns the last loss.
pub fn fit(
    params: &Params,
    epochs: usize,
    lr: f64,
    weight_decay: f64,
    mut loss: impl FnMut() -> candle_core::Result<Tensor>,
) -> Result<f32, GnetError> {
    let vars: Vec<Var> = params.vars.values().cloned().collect();
    let mut opt = AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            weight_decay,
            ..Default::default()
        },
    )?;
    let mut last = f32::NAN;
    for _ in 0..epochs {
        let l = loss()?;
        last = l.to_scalar::<f32>()?;
        opt.backward_step(&l)?;
    }
    if !last.is_finite() {
        return Err(GnetError::Invalid(format!(
            "training diverged (loss {last})"
        )));
    }
    Ok(last)
}

/// Rows of equal length as a `[rows, cols]` tensor.
pub fn matrix(rows: &[Vec<f32>]) -> Result<Tensor, GnetError> {
    let cols = rows.first().map_or(0, |r| r.len());
    let flat: Vec<f32> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Ok(Tensor::from_vec(flat, (rows.len(), cols), &Device::Cpu)?)
}

pub fn vector(v: &[f32]) -> Result<Tensor, GnetError> {
    Ok(Tensor::from_slice(v, v.len(), &Device::Cpu)?)
}

/// A tensor's values as a flat vector.
pub fn flat(t: &Tensor) -> Result<Vec<f32>, GnetError> {
    Ok(t.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?)
}

/// Softmax of a few logits (one candidate set, one class vector).
pub fn softmax(logits: &[f32]) -> Vec<f32> {
    let m = logits.iter().copied().fold(f32::MIN, f32::max);
    let e: Vec<f32> = logits.iter().map(|&l| (l - m).exp()).collect();
    let z: f32 = e.iter().sum();
    e.into_iter().map(|v| v / z.max(1e-30)).collect()
}

/// Log-softmax over the last axis where `mask` is 1 (masked entries get a large negative logit).
pub fn masked_log_softmax(logits: &Tensor, mask: &Tensor) -> candle_core::Result<Tensor> {
    let big = ((mask - 1.0)? * 1e4)?;
    candle_nn::ops::log_softmax(&(logits + big)?, candle_core::D::Minus1)
}
