//! NanoDet-g-416 (legacy v0.x: CustomCspNet with LeakyReLU, PAN neck, one unshared GFL head per level)
//! in candle. Tensor names match the keys `convert-nanodet` writes; `Config::conv_specs` lists them in the
//! source graph's order so the converter and the loader agree by construction.

use candle_core::{DType, Device, Module, Result, Tensor};
use candle_nn::{Conv2d, Conv2dConfig, VarBuilder};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub input_size: usize,
    pub num_classes: usize,
    /// Bins per box side minus one (GFL's `reg_max`).
    pub reg_max: usize,
    pub stem_channels: usize,
    pub stage_widths: Vec<usize>,
    pub stage_blocks: Vec<usize>,
    pub stage_strides: Vec<usize>,
    pub neck_channels: usize,
    pub head_channels: usize,
    /// Output strides of the three levels, finest first.
    pub strides: Vec<usize>,
    pub leaky_slope: f64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            input_size: 416,
            num_classes: 80,
            reg_max: 10,
            stem_channels: 32,
            stage_widths: vec![32, 64, 128, 256],
            stage_blocks: vec![1, 2, 2, 3],
            stage_strides: vec![1, 2, 2, 2],
            neck_channels: 128,
            head_channels: 128,
            strides: vec![8, 16, 32],
            leaky_slope: 0.1,
        }
    }
}

/// One convolution of the network: its key prefix, `[out, in, k, k]` and stride.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvSpec {
    pub key: String,
    pub out_ch: usize,
    pub in_ch: usize,
    pub kernel: usize,
    pub stride: usize,
}

impl Config {
    pub fn head_outputs(&self) -> usize {
        self.num_classes + 4 * (self.reg_max + 1)
    }

    /// Every convolution in the order the TF.js graph numbers them (`convolution`, `convolution_1`, ...).
    pub fn conv_specs(&self) -> Vec<ConvSpec> {
        let spec = |key: String, out_ch, in_ch, kernel, stride| ConvSpec {
            key,
            out_ch,
            in_ch,
            kernel,
            stride,
        };
        let mut v = vec![spec("backbone.stem".into(), self.stem_channels, 3, 3, 2)];
        let mut in_ch = self.stem_channels;
        let mut stage_out = Vec::new();
        for (s, ((&w, &blocks), &stride)) in self
            .stage_widths
            .iter()
            .zip(&self.stage_blocks)
            .zip(&self.stage_strides)
            .enumerate()
        {
            let p = format!("backbone.stage{}", s + 1);
            v.push(spec(format!("{p}.in"), w, in_ch, 3, stride));
            for b in 0..blocks {
                v.push(spec(format!("{p}.block{b}.a"), w / 2, w, 3, 1));
                v.push(spec(format!("{p}.block{b}.b"), w / 2, w / 2, 3, 1));
            }
            v.push(spec(format!("{p}.post"), w, w, 3, 1));
            in_ch = 2 * w;
            stage_out.push(2 * w);
        }
        let levels = self.strides.len();
        for (l, &c) in stage_out[stage_out.len() - levels..].iter().enumerate() {
            v.push(spec(
                format!("neck.lateral{l}"),
                self.neck_channels,
                c,
                1,
                1,
            ));
        }
        for l in 0..levels {
            v.push(spec(
                format!("head{l}.conv"),
                self.head_channels,
                self.neck_channels,
                3,
                1,
            ));
            v.push(spec(
                format!("head{l}.out"),
                self.head_outputs(),
                self.head_channels,
                1,
                1,
            ));
        }
        v
    }
}

fn conv(vb: &VarBuilder, s: &ConvSpec) -> Result<Conv2d> {
    let w = vb.get(
        (s.out_ch, s.in_ch, s.kernel, s.kernel),
        &format!("{}.weight", s.key),
    )?;
    let b = vb.get(s.out_ch, &format!("{}.bias", s.key))?;
    let cfg = Conv2dConfig {
        padding: s.kernel / 2,
        stride: s.stride,
        ..Default::default()
    };
    Ok(Conv2d::new(w, Some(b), cfg))
}

struct Stage {
    input: Conv2d,
    blocks: Vec<(Conv2d, Conv2d)>,
    post: Conv2d,
}

/// The raw outputs per level (finest first): class scores `[1, H*W, classes]` after the sigmoid, and box
/// distribution logits `[1, H*W, 4 * (reg_max + 1)]` (channel = side * bins + bin, sides l, t, r, b).
#[derive(Debug)]
pub struct RawOutputs {
    pub scores: Vec<Tensor>,
    pub boxes: Vec<Tensor>,
}

pub struct NanoDet {
    pub cfg: Config,
    stem: Conv2d,
    stages: Vec<Stage>,
    lateral: Vec<Conv2d>,
    heads: Vec<(Conv2d, Conv2d)>,
}

impl NanoDet {
    pub fn load(vb: VarBuilder, cfg: &Config) -> Result<NanoDet> {
        let specs = cfg.conv_specs();
        let mut it = specs.iter();
        let mut next = || conv(&vb, it.next().expect("conv_specs covers the network"));
        let stem = next()?;
        let mut stages = Vec::new();
        for &blocks in &cfg.stage_blocks {
            let input = next()?;
            let blocks = (0..blocks)
                .map(|_| Ok((next()?, next()?)))
                .collect::<Result<Vec<_>>>()?;
            stages.push(Stage {
                input,
                blocks,
                post: next()?,
            });
        }
        let lateral = (0..cfg.strides.len())
            .map(|_| next())
            .collect::<Result<Vec<_>>>()?;
        let heads = (0..cfg.strides.len())
            .map(|_| Ok((next()?, next()?)))
            .collect::<Result<Vec<_>>>()?;
        Ok(NanoDet {
            cfg: cfg.clone(),
            stem,
            stages,
            lateral,
            heads,
        })
    }

    fn leaky(&self, x: &Tensor) -> Result<Tensor> {
        // max(x, a x) is LeakyReLU for 0 < a < 1.
        x.maximum(&(x * self.cfg.leaky_slope)?)
    }

    /// `x`: `[1, 3, S, S]` f32, BGR or RGB as the caller's preprocessing chose.
    pub fn forward(&self, x: &Tensor) -> Result<RawOutputs> {
        let s = self.cfg.input_size;
        let dims = x.dims();
        if dims != [1, 3, s, s] {
            candle_core::bail!("nanodet input must be [1, 3, {s}, {s}], got {dims:?}");
        }
        let x = self.leaky(&self.stem.forward(x)?)?;
        let mut x = max_pool_3x3_s2_pad1(&x)?;
        let mut features = Vec::new();
        for st in &self.stages {
            let base = self.leaky(&st.input.forward(&x)?)?;
            let mut y = base.clone();
            for (a, b) in &st.blocks {
                let ya = self.leaky(&a.forward(&y)?)?;
                let yb = self.leaky(&b.forward(&ya)?)?;
                y = Tensor::cat(&[&yb, &ya], 1)?;
            }
            let post = self.leaky(&st.post.forward(&y)?)?;
            x = Tensor::cat(&[&post, &base], 1)?;
            features.push(x.clone());
        }
        let levels = self.cfg.strides.len();
        let feats = &features[features.len() - levels..];
        let lat: Vec<Tensor> = feats
            .iter()
            .zip(&self.lateral)
            .map(|(f, c)| c.forward(f))
            .collect::<Result<_>>()?;
        // PAN: top-down with 2x bilinear upsampling, then bottom-up with 2x bilinear (= 2x2 mean) downsampling.
        let mut td = lat.clone();
        for l in (0..levels - 1).rev() {
            td[l] = (&lat[l] + upsample2x_bilinear(&td[l + 1])?)?;
        }
        let mut out = td.clone();
        for l in 1..levels {
            out[l] = (&td[l] + out[l - 1].avg_pool2d(2)?)?;
        }
        let nc = self.cfg.num_classes;
        let nb = self.cfg.head_outputs() - nc;
        let mut scores = Vec::new();
        let mut boxes = Vec::new();
        for (f, (c1, c2)) in out.iter().zip(&self.heads) {
            let h = c2.forward(&self.leaky(&c1.forward(f)?)?)?;
            let (_, _, gh, gw) = h.dims4()?;
            let cls = candle_nn::ops::sigmoid(&h.narrow(1, 0, nc)?)?;
            let reg = h.narrow(1, nc, nb)?;
            scores.push(
                cls.reshape((1, nc, gh * gw))?
                    .transpose(1, 2)?
                    .contiguous()?,
            );
            boxes.push(
                reg.reshape((1, nb, gh * gw))?
                    .transpose(1, 2)?
                    .contiguous()?,
            );
        }
        Ok(RawOutputs { scores, boxes })
    }
}

/// 3x3 max-pool, stride 2, after padding 1 on each side with -inf (the graph's PadV2).
fn max_pool_3x3_s2_pad1(x: &Tensor) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    let dev = x.device();
    let col = Tensor::full(f32::NEG_INFINITY, (n, c, h, 1), dev)?.to_dtype(x.dtype())?;
    let x = Tensor::cat(&[&col, x, &col], 3)?;
    let row = Tensor::full(f32::NEG_INFINITY, (n, c, 1, w + 2), dev)?.to_dtype(x.dtype())?;
    let x = Tensor::cat(&[&row, &x, &row], 2)?;
    x.max_pool2d_with_stride(3, 2)
}

/// 2x bilinear upsampling with half-pixel centres and edge clamping (TF `ResizeBilinear`,
/// `half_pixel_centers=true`): output 2i = 3/4 x[i] + 1/4 x[i-1], 2i+1 = 3/4 x[i] + 1/4 x[i+1].
pub fn upsample2x_bilinear(x: &Tensor) -> Result<Tensor> {
    let x = upsample_axis(x, 2)?;
    upsample_axis(&x, 3)
}

fn upsample_axis(x: &Tensor, dim: usize) -> Result<Tensor> {
    let n = x.dim(dim)?;
    let prev = if n > 1 {
        Tensor::cat(&[&x.narrow(dim, 0, 1)?, &x.narrow(dim, 0, n - 1)?], dim)?
    } else {
        x.clone()
    };
    let next = if n > 1 {
        Tensor::cat(&[&x.narrow(dim, 1, n - 1)?, &x.narrow(dim, n - 1, 1)?], dim)?
    } else {
        x.clone()
    };
    let even = ((x * 0.75)? + (prev * 0.25)?)?;
    let odd = ((x * 0.75)? + (next * 0.25)?)?;
    let mut shape = x.dims().to_vec();
    shape[dim] *= 2;
    Tensor::stack(&[&even, &odd], dim + 1)?.reshape(shape)
}

/// Loads the model from safetensors bytes (the converted file), on the CPU.
pub fn load_from_bytes(bytes: Vec<u8>, cfg: &Config) -> Result<NanoDet> {
    let vb = VarBuilder::from_buffered_safetensors(bytes, DType::F32, &Device::Cpu)?;
    NanoDet::load(vb, cfg)
}
