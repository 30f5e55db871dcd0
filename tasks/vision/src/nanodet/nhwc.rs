//! CPU kernels the detector and the crop encoder run as candle custom ops, on NHWC activations (batch
//! 1): a convolution with bias and its activation fused, a depthwise convolution (the crop encoder's),
//! and the -inf-padded 3x3/2 max-pool. Candle's own conv2d goes through an
//! NCHW im2col that costs more than the matrix products on these narrow layers; here a stride-1 3x3
//! convolution is nine matrix products over shifted views of one zero-padded buffer, accumulated in place.

use std::sync::atomic::{AtomicUsize, Ordering};

use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape};
use gemm::{gemm, Parallelism};

/// Threads the matrix products use; 0: every available core.
static THREADS: AtomicUsize = AtomicUsize::new(0);

/// Sets the detector's thread count for the whole process (0: every available core). Candle's own
/// default counts "preferred" cores, which on some VMs is one of two.
pub fn set_threads(n: usize) {
    THREADS.store(n, Ordering::Relaxed);
}

pub fn threads() -> usize {
    match THREADS.load(Ordering::Relaxed) {
        0 => std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        n => n,
    }
}

fn parallelism() -> Parallelism {
    match threads() {
        1 => Parallelism::None,
        n => Parallelism::Rayon(n),
    }
}

fn input_of<'a>(
    s: &'a CpuStorage,
    l: &Layout,
    op: &str,
) -> Result<(&'a [f32], usize, usize, usize)> {
    let data = match s {
        CpuStorage::F32(v) => v,
        _ => candle_core::bail!("{op}: expects f32"),
    };
    let (start, end) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg(format!("{op}: input must be contiguous")))?;
    let d = l.dims();
    if d.len() != 4 || d[0] != 1 || d[1] == 0 || d[2] == 0 || d[3] == 0 {
        candle_core::bail!("{op}: input must be a non-empty [1, H, W, C], got {d:?}");
    }
    Ok((&data[start..end], d[1], d[2], d[3]))
}

/// What follows a convolution's bias.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    Linear,
    /// LeakyReLU with this slope below zero (the detector's).
    Leaky(f32),
    /// min(max(x, 0), 6) (the crop encoder's).
    Relu6,
}

impl Activation {
    #[inline]
    fn apply(self, v: f32) -> f32 {
        match self {
            Activation::Linear => v,
            Activation::Leaky(a) if v < 0.0 => v * a,
            Activation::Leaky(_) => v,
            Activation::Relu6 => v.clamp(0.0, 6.0),
        }
    }
}

/// `k` x `k` convolution (k = 1 or 3, zero padding k / 2), stride 1 or 2, bias, activation.
/// An OIHW kernel (PyTorch's and candle's order) as the HWIO values these kernels read.
pub fn hwio(oihw: &candle_core::Tensor) -> Result<Vec<f32>> {
    oihw.permute((2, 3, 1, 0))?
        .contiguous()?
        .flatten_all()?
        .to_vec1()
}

pub struct ConvNhwc {
    /// HWIO: `[(dy * k + dx) * cin + ci][co]`.
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    pub cin: usize,
    pub cout: usize,
    pub k: usize,
    pub stride: usize,
    pub act: Activation,
}

impl ConvNhwc {
    /// `dst[m x cout] (+)= lhs[m x kk] * w[kk x cout]`, all row-major and dense.
    ///
    /// # Safety
    /// `lhs` must hold `m * kk` values, `w` `kk * cout`, `dst` `m * cout`.
    unsafe fn product(
        &self,
        m: usize,
        kk: usize,
        lhs: *const f32,
        w: *const f32,
        dst: *mut f32,
        acc: bool,
    ) {
        gemm(
            m,
            self.cout,
            kk,
            dst,
            1,
            self.cout as isize,
            acc,
            lhs,
            1,
            kk as isize,
            w,
            1,
            self.cout as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism(),
        );
    }

    /// Bias and activation over a dense `[pixels, cout]` buffer.
    fn finish_all(&self, out: &mut [f32]) {
        for px in out.chunks_exact_mut(self.cout) {
            for (c, v) in px.iter_mut().enumerate() {
                *v = self.finish(*v, c);
            }
        }
    }

    fn finish(&self, v: f32, c: usize) -> f32 {
        self.act.apply(v + self.bias[c])
    }
}

impl CustomOp1 for ConvNhwc {
    fn name(&self) -> &'static str {
        "conv-nhwc"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let (x, h, w, c) = input_of(s, l, "conv-nhwc")?;
        if c != self.cin {
            candle_core::bail!(
                "conv-nhwc: input has {c} channels, the kernel takes {}",
                self.cin
            );
        }
        // The products below read through raw pointers: the kernel must have exactly its declared size.
        if !matches!(self.k, 1 | 3)
            || self.weight.len() != self.k * self.k * self.cin * self.cout
            || self.bias.len() != self.cout
        {
            candle_core::bail!(
                "conv-nhwc: kernel {}x{}x{}x{} holds {} weights and {} biases",
                self.k,
                self.k,
                self.cin,
                self.cout,
                self.weight.len(),
                self.bias.len()
            );
        }
        let (co, ci) = (self.cout, self.cin);
        if self.k == 1 && self.stride == 1 {
            let mut out = vec![0f32; h * w * co];
            // SAFETY: x is h*w*ci, weight ci*co, out h*w*co.
            unsafe {
                self.product(
                    h * w,
                    ci,
                    x.as_ptr(),
                    self.weight.as_ptr(),
                    out.as_mut_ptr(),
                    false,
                )
            };
            self.finish_all(&mut out);
            return Ok((CpuStorage::F32(out), Shape::from((1, h, w, co))));
        }
        if self.k != 3 {
            candle_core::bail!(
                "conv-nhwc: kernel {} with stride {} is not supported",
                self.k,
                self.stride
            );
        }
        // Zero-padded copy, two spare pixels at the end so the last shifted view stays in bounds.
        let wp = w + 2;
        let mut pad = vec![0f32; ((h + 2) * wp + 2) * ci];
        for y in 0..h {
            let d = ((y + 1) * wp + 1) * ci;
            pad[d..d + w * ci].copy_from_slice(&x[y * w * ci..(y + 1) * w * ci]);
        }
        if self.stride == 1 {
            // Output on the padded-width grid: row p = y * wp + x, columns x >= w are discarded.
            let m = h * wp;
            let mut acc = vec![0f32; m * co];
            for t in 0..9 {
                let off = ((t / 3) * wp + t % 3) * ci;
                // SAFETY: off + m*ci <= pad.len() by the two spare pixels; acc is m*co.
                unsafe {
                    self.product(
                        m,
                        ci,
                        pad.as_ptr().add(off),
                        self.weight.as_ptr().add(t * ci * co),
                        acc.as_mut_ptr(),
                        t > 0,
                    )
                };
            }
            let mut out = vec![0f32; h * w * co];
            for y in 0..h {
                for xx in 0..w {
                    let (src, dst) = ((y * wp + xx) * co, (y * w + xx) * co);
                    for c in 0..co {
                        out[dst + c] = self.finish(acc[src + c], c);
                    }
                }
            }
            return Ok((CpuStorage::F32(out), Shape::from((1, h, w, co))));
        }
        if self.stride != 2 {
            candle_core::bail!("conv-nhwc: stride {} is not supported", self.stride);
        }
        let (ho, wo) = (h.div_ceil(2), w.div_ceil(2));
        let kk = 9 * ci;
        let mut cols = vec![0f32; ho * wo * kk];
        for oy in 0..ho {
            for ox in 0..wo {
                let row = &mut cols[(oy * wo + ox) * kk..(oy * wo + ox + 1) * kk];
                for dy in 0..3 {
                    let src = ((2 * oy + dy) * wp + 2 * ox) * ci;
                    row[dy * 3 * ci..(dy + 1) * 3 * ci].copy_from_slice(&pad[src..src + 3 * ci]);
                }
            }
        }
        let mut out = vec![0f32; ho * wo * co];
        // SAFETY: cols is ho*wo*kk, weight kk*co, out ho*wo*co.
        unsafe {
            self.product(
                ho * wo,
                kk,
                cols.as_ptr(),
                self.weight.as_ptr(),
                out.as_mut_ptr(),
                false,
            )
        };
        self.finish_all(&mut out);
        Ok((CpuStorage::F32(out), Shape::from((1, ho, wo, co))))
    }
}

/// Depthwise `k` x `k` convolution (one filter per channel, any odd k, zero padding k / 2), stride 1
/// or 2, bias, activation. Channels are innermost, so each tap is one pass over a pixel's channels.
pub struct DepthwiseNhwc {
    /// `[(dy * k + dx) * c + ch]`.
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    pub channels: usize,
    pub k: usize,
    pub stride: usize,
    pub act: Activation,
}

impl CustomOp1 for DepthwiseNhwc {
    fn name(&self) -> &'static str {
        "depthwise-nhwc"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let (x, h, w, c) = input_of(s, l, "depthwise-nhwc")?;
        let k = self.k;
        if c != self.channels
            || k.is_multiple_of(2)
            || !matches!(self.stride, 1 | 2)
            || self.weight.len() != k * k * c
            || self.bias.len() != c
        {
            candle_core::bail!(
                "depthwise-nhwc: a {k}x{k}/{} kernel over {} channels ({} weights, {} biases) \
                 cannot take an input of {c} channels",
                self.stride,
                self.channels,
                self.weight.len(),
                self.bias.len()
            );
        }
        let (p, st) = (k / 2, self.stride);
        let (ho, wo) = ((h + 2 * p - k) / st + 1, (w + 2 * p - k) / st + 1);
        let mut out = vec![0f32; ho * wo * c];
        for oy in 0..ho {
            for ox in 0..wo {
                let dst = &mut out[(oy * wo + ox) * c..][..c];
                dst.copy_from_slice(&self.bias);
                for dy in 0..k {
                    let Some(y) = (oy * st + dy).checked_sub(p).filter(|&y| y < h) else {
                        continue;
                    };
                    for dx in 0..k {
                        let Some(xx) = (ox * st + dx).checked_sub(p).filter(|&v| v < w) else {
                            continue;
                        };
                        let src = &x[(y * w + xx) * c..][..c];
                        let tap = &self.weight[(dy * k + dx) * c..][..c];
                        for ((d, &v), &t) in dst.iter_mut().zip(src).zip(tap) {
                            *d += v * t;
                        }
                    }
                }
                for d in dst.iter_mut() {
                    *d = self.act.apply(*d);
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((1, ho, wo, c))))
    }
}

/// 3x3 max-pool, stride 2, padding 1 with -inf (so padding never wins).
pub struct MaxPool3x3S2;

impl CustomOp1 for MaxPool3x3S2 {
    fn name(&self) -> &'static str {
        "max-pool-3x3-s2-nhwc"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let (x, h, w, c) = input_of(s, l, "max-pool")?;
        let (ho, wo) = (h.div_ceil(2), w.div_ceil(2));
        let mut out = vec![f32::NEG_INFINITY; ho * wo * c];
        for oy in 0..ho {
            for ox in 0..wo {
                let dst = &mut out[(oy * wo + ox) * c..(oy * wo + ox + 1) * c];
                for dy in 0..3 {
                    let y = (2 * oy + dy) as isize - 1;
                    if y < 0 || y >= h as isize {
                        continue;
                    }
                    for dx in 0..3 {
                        let xx = (2 * ox + dx) as isize - 1;
                        if xx < 0 || xx >= w as isize {
                            continue;
                        }
                        let src = &x[(y as usize * w + xx as usize) * c..][..c];
                        for (d, &v) in dst.iter_mut().zip(src) {
                            *d = d.max(v);
                        }
                    }
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((1, ho, wo, c))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Tensor};

    /// An NCHW tensor through an NHWC op, back to NCHW.
    fn through_nhwc(x: &Tensor, op: &impl CustomOp1) -> Tensor {
        let y = x.permute((0, 2, 3, 1)).unwrap().contiguous().unwrap();
        y.apply_op1_no_bwd(op)
            .unwrap()
            .permute((0, 3, 1, 2))
            .unwrap()
    }

    fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    }

    fn lcg(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
            })
            .collect()
    }

    /// Against candle's own NCHW conv2d on random data, for every shape the network uses.
    #[test]
    fn convolutions_equal_candles_conv2d() {
        let dev = Device::Cpu;
        for (ci, co, k, stride, h, w) in [
            (3, 8, 3, 2, 10, 12),
            (5, 7, 3, 1, 9, 6),
            (6, 4, 1, 1, 5, 7),
            (4, 6, 3, 2, 7, 7),
        ] {
            let x = lcg(ci * h * w, 1);
            let wt = lcg(co * ci * k * k, 2);
            let b = lcg(co, 3);
            let xt = Tensor::from_vec(x.clone(), (1, ci, h, w), &dev).unwrap();
            let wtt = Tensor::from_vec(wt.clone(), (co, ci, k, k), &dev).unwrap();
            let reference = xt
                .conv2d(&wtt, k / 2, stride, 1, 1)
                .unwrap()
                .broadcast_add(&Tensor::from_vec(b.clone(), (1, co, 1, 1), &dev).unwrap())
                .unwrap();
            let reference = reference.maximum(&(&reference * 0.1).unwrap()).unwrap();
            let op = ConvNhwc {
                weight: hwio(&wtt).unwrap(),
                bias: b,
                cin: ci,
                cout: co,
                k,
                stride,
                act: Activation::Leaky(0.1),
            };
            let ours = through_nhwc(&xt, &op);
            assert_eq!(ours.dims(), reference.dims(), "{ci} {co} {k} {stride}");
            let d = max_diff(&ours, &reference);
            assert!(d < 1e-5, "conv {ci}->{co} k{k} s{stride}: max diff {d}");
        }
    }

    /// Against candle's own grouped conv2d (groups = channels) on random data.
    #[test]
    fn depthwise_convolutions_equal_candles_grouped_conv2d() {
        let dev = Device::Cpu;
        for (c, k, stride, h, w) in [
            (4, 3, 1, 7, 9),
            (5, 5, 2, 9, 8),
            (3, 3, 2, 6, 6),
            (6, 5, 1, 5, 4),
        ] {
            let x = lcg(c * h * w, 4);
            let wt = lcg(c * k * k, 5);
            let b = lcg(c, 6);
            let xt = Tensor::from_vec(x, (1, c, h, w), &dev).unwrap();
            let wtt = Tensor::from_vec(wt, (c, 1, k, k), &dev).unwrap();
            let reference = xt
                .conv2d(&wtt, k / 2, stride, 1, c)
                .unwrap()
                .broadcast_add(&Tensor::from_vec(b.clone(), (1, c, 1, 1), &dev).unwrap())
                .unwrap()
                .clamp(0f32, 6f32)
                .unwrap();
            let op = DepthwiseNhwc {
                weight: hwio(&wtt).unwrap(),
                bias: b,
                channels: c,
                k,
                stride,
                act: Activation::Relu6,
            };
            let ours = through_nhwc(&xt, &op);
            assert_eq!(ours.dims(), reference.dims(), "{c} k{k} s{stride}");
            let d = max_diff(&ours, &reference);
            assert!(d < 1e-5, "depthwise {c} k{k} s{stride}: max diff {d}");
        }
    }

    #[test]
    fn mis_sized_kernels_and_empty_inputs_are_errors() {
        let bad = ConvNhwc {
            weight: vec![],
            bias: vec![0.0; 4],
            cin: 3,
            cout: 4,
            k: 3,
            stride: 1,
            act: Activation::Linear,
        };
        let x = Tensor::zeros((1, 5, 5, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
        assert!(x
            .apply_op1_no_bwd(&bad)
            .unwrap_err()
            .to_string()
            .contains("holds 0 weights"));
        let empty = Tensor::zeros((1, 0, 5, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
        assert!(empty
            .apply_op1_no_bwd(&MaxPool3x3S2)
            .unwrap_err()
            .to_string()
            .contains("non-empty"));
    }

    #[test]
    fn max_pool_ignores_its_padding() {
        // All values negative: a zero pad would win at the borders, -inf never does.
        let x: Vec<f32> = (0..5 * 6 * 2).map(|i| -1.0 - i as f32).collect();
        let t = Tensor::from_vec(x.clone(), (1, 5, 6, 2), &Device::Cpu).unwrap();
        let y = t.apply_op1_no_bwd(&MaxPool3x3S2).unwrap();
        assert_eq!(y.dims(), &[1, 3, 3, 2]);
        let v = y.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        // Output (0, 0) covers input rows 0..1, cols 0..1: the largest is x[0][0].
        assert_eq!(v[0], x[0]);
        assert!(v.iter().all(|&a| a < 0.0));
        // Output (1, 1) covers rows 1..3, cols 1..3: largest at (1, 1).
        assert_eq!(v[(3 + 1) * 2], x[(6 + 1) * 2]);
    }
}
