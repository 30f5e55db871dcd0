//! NanoDet-g-416 (legacy v0.x: CustomCspNet with LeakyReLU, PAN neck, one unshared GFL head per level)
//! in candle. Tensor names match the keys `convert-nanodet` writes; `Config::conv_specs` lists them in the
//! source graph's order so the converter and the loader agree by construction.

use candle_core::{DType, Device, Result, Tensor};
use candle_nn::VarBuilder;

use super::nhwc::{Activation, ConvNhwc, MaxPool3x3S2};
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

    /// Checks the shape parameters fit together (a Config may come from a file).
    pub fn validate(&self) -> std::result::Result<(), String> {
        let stages = self.stage_widths.len();
        if stages == 0 || self.stage_blocks.len() != stages || self.stage_strides.len() != stages {
            return Err(format!(
                "stage_widths, stage_blocks and stage_strides must have one entry per stage (got {}, {}, {})",
                stages,
                self.stage_blocks.len(),
                self.stage_strides.len()
            ));
        }
        if self.strides.is_empty() || self.strides.len() > stages {
            return Err(format!(
                "strides: {} levels for {stages} stages",
                self.strides.len()
            ));
        }
        let coarsest = self.strides.iter().copied().max().unwrap_or(1);
        if self.input_size == 0 || coarsest == 0 || !self.input_size.is_multiple_of(coarsest) {
            return Err(format!(
                "input_size {} must be a positive multiple of the coarsest stride {coarsest}",
                self.input_size
            ));
        }
        if self
            .stage_widths
            .iter()
            .any(|w| *w < 2 || !w.is_multiple_of(2))
            || self.num_classes == 0
        {
            return Err("stage widths must be even and positive, num_classes positive".into());
        }
        Ok(())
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

/// Reads one convolution (OIHW in the file) into the NHWC kernel's HWIO layout.
fn conv(vb: &VarBuilder, s: &ConvSpec, act: Activation) -> Result<ConvNhwc> {
    let w = vb.get(
        (s.out_ch, s.in_ch, s.kernel, s.kernel),
        &format!("{}.weight", s.key),
    )?;
    let b = vb.get(s.out_ch, &format!("{}.bias", s.key))?;
    Ok(ConvNhwc {
        weight: super::nhwc::hwio(&w)?,
        bias: b.to_vec1::<f32>()?,
        cin: s.in_ch,
        cout: s.out_ch,
        k: s.kernel,
        stride: s.stride,
        act,
    })
}

struct Stage {
    input: ConvNhwc,
    blocks: Vec<(ConvNhwc, ConvNhwc)>,
    post: ConvNhwc,
}

/// The raw outputs per level (finest first): class scores `[1, H*W, classes]` after the sigmoid, and box
/// distribution logits `[1, H*W, 4 * (reg_max + 1)]` (channel = side * bins + bin, sides l, t, r, b).
#[derive(Debug)]
pub struct RawOutputs {
    pub scores: Vec<Tensor>,
    pub boxes: Vec<Tensor>,
    /// The PAN outputs the heads read, `[1, H, W, neck_channels]` (NHWC), finest first.
    pub features: Vec<Tensor>,
}

pub struct NanoDet {
    pub cfg: Config,
    stem: ConvNhwc,
    stages: Vec<Stage>,
    lateral: Vec<ConvNhwc>,
    heads: Vec<(ConvNhwc, ConvNhwc)>,
}

impl NanoDet {
    pub fn load(vb: VarBuilder, cfg: &Config) -> Result<NanoDet> {
        cfg.validate()
            .map_err(|e| candle_core::Error::Msg(format!("nanodet config: {e}")))?;
        let specs = cfg.conv_specs();
        let mut it = specs.iter();
        let slope = Activation::Leaky(cfg.leaky_slope as f32);
        let mut next = |act| conv(&vb, it.next().expect("conv_specs covers the network"), act);
        let stem = next(slope)?;
        let mut stages = Vec::new();
        for &blocks in &cfg.stage_blocks {
            let input = next(slope)?;
            let blocks = (0..blocks)
                .map(|_| Ok((next(slope)?, next(slope)?)))
                .collect::<Result<Vec<_>>>()?;
            stages.push(Stage {
                input,
                blocks,
                post: next(slope)?,
            });
        }
        // The neck's lateral convolutions and the heads' last ones have no activation.
        let lateral = (0..cfg.strides.len())
            .map(|_| next(Activation::Linear))
            .collect::<Result<Vec<_>>>()?;
        let heads = (0..cfg.strides.len())
            .map(|_| Ok((next(slope)?, next(Activation::Linear)?)))
            .collect::<Result<Vec<_>>>()?;
        Ok(NanoDet {
            cfg: cfg.clone(),
            stem,
            stages,
            lateral,
            heads,
        })
    }

    /// `x`: `[1, 3, H, W]` f32 (NCHW, as the original graph takes it; the graph's own is 416 x 416),
    /// H and W positive multiples of the coarsest stride.
    pub fn forward(&self, x: &Tensor) -> Result<RawOutputs> {
        let coarsest = self.cfg.strides.iter().copied().max().unwrap_or(1);
        let dims = x.dims();
        let fits = |v: usize| v > 0 && v.is_multiple_of(coarsest);
        if dims.len() != 4 || dims[0] != 1 || dims[1] != 3 || !fits(dims[2]) || !fits(dims[3]) {
            candle_core::bail!(
                "nanodet input must be [1, 3, H, W] with H and W multiples of {coarsest}, got {dims:?}"
            );
        }
        let x = x.permute((0, 2, 3, 1))?.contiguous()?;
        let x = x.apply_op1_no_bwd(&self.stem)?;
        let mut x = x.apply_op1_no_bwd(&MaxPool3x3S2)?;
        let mut features = Vec::new();
        for st in &self.stages {
            let base = x.apply_op1_no_bwd(&st.input)?;
            let mut y = base.clone();
            for (a, b) in &st.blocks {
                let ya = y.apply_op1_no_bwd(a)?;
                let yb = ya.apply_op1_no_bwd(b)?;
                y = Tensor::cat(&[&yb, &ya], 3)?;
            }
            let post = y.apply_op1_no_bwd(&st.post)?;
            x = Tensor::cat(&[&post, &base], 3)?;
            features.push(x.clone());
        }
        let levels = self.cfg.strides.len();
        let feats = &features[features.len() - levels..];
        let lat: Vec<Tensor> = feats
            .iter()
            .zip(&self.lateral)
            .map(|(f, c)| f.apply_op1_no_bwd(c))
            .collect::<Result<_>>()?;
        // PAN: top-down with 2x bilinear upsampling, then bottom-up with 2x bilinear (= 2x2 mean) downsampling.
        let mut td = lat.clone();
        for l in (0..levels - 1).rev() {
            td[l] = (&lat[l] + upsample2x_bilinear(&td[l + 1])?)?;
        }
        let mut out = td.clone();
        for l in 1..levels {
            out[l] = (&td[l] + mean_pool_2x2(&out[l - 1])?)?;
        }
        let nc = self.cfg.num_classes;
        let nb = self.cfg.head_outputs() - nc;
        let mut scores = Vec::new();
        let mut boxes = Vec::new();
        for (f, (c1, c2)) in out.iter().zip(&self.heads) {
            let h = f.apply_op1_no_bwd(c1)?.apply_op1_no_bwd(c2)?;
            let (_, gh, gw, c) = h.dims4()?;
            let h = h.reshape((1, gh * gw, c))?;
            scores.push(candle_nn::ops::sigmoid(&h.narrow(2, 0, nc)?.contiguous()?)?);
            boxes.push(h.narrow(2, nc, nb)?.contiguous()?);
        }
        Ok(RawOutputs {
            scores,
            boxes,
            features: out,
        })
    }
}

/// Mean of each 2x2 block of an NHWC tensor (even H and W).
fn mean_pool_2x2(x: &Tensor) -> Result<Tensor> {
    let (n, h, w, c) = x.dims4()?;
    x.reshape((n, h / 2, 2, w / 2, 2, c))?.sum(4)?.sum(2)? * 0.25
}

/// 2x bilinear upsampling of an NHWC tensor with half-pixel centres and edge clamping (TF
/// `ResizeBilinear`, `half_pixel_centers=true`): output 2i = 3/4 x[i] + 1/4 x[i-1], 2i+1 = 3/4 x[i] + 1/4 x[i+1].
pub fn upsample2x_bilinear(x: &Tensor) -> Result<Tensor> {
    let x = upsample_axis(x, 1)?;
    upsample_axis(&x, 2)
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
