//! Antialiased bilinear resize, bit-exact with Pillow's `Image.resize(size, BILINEAR)` on 8-bit RGB
//! (the resize the detector evaluation's letterbox used): a triangle filter widened by the scale
//! factor, coefficients in 22-bit fixed point, a horizontal pass rounded to 8 bits, then a vertical one.

use image::RgbImage;

const PRECISION_BITS: u32 = 32 - 8 - 2;

/// Per output index: first source index and fixed-point weights.
fn coefficients(in_size: usize, out_size: usize) -> Vec<(usize, Vec<i32>)> {
    let scale = in_size as f64 / out_size as f64;
    let filterscale = scale.max(1.0);
    let support = filterscale; // the triangle's support is 1
    (0..out_size)
        .map(|xx| {
            let center = (xx as f64 + 0.5) * scale;
            let ss = 1.0 / filterscale;
            // Pillow truncates toward zero here (C int casts).
            let xmin = ((center - support + 0.5) as i64).max(0) as usize;
            let xmax = ((center + support + 0.5) as i64).min(in_size as i64) as usize;
            let w: Vec<f64> = (xmin..xmax)
                .map(|x| {
                    let t = ((x as f64 - center + 0.5) * ss).abs();
                    if t < 1.0 {
                        1.0 - t
                    } else {
                        0.0
                    }
                })
                .collect();
            let ww: f64 = w.iter().sum();
            let k = w
                .iter()
                .map(|&v| {
                    let v = if ww != 0.0 { v / ww } else { v };
                    let f = v * (1u32 << PRECISION_BITS) as f64;
                    if f < 0.0 {
                        (f - 0.5) as i32
                    } else {
                        (f + 0.5) as i32
                    }
                })
                .collect();
            (xmin, k)
        })
        .collect()
}

fn clip8(v: i32) -> u8 {
    (v >> PRECISION_BITS).clamp(0, 255) as u8
}

/// Flattened coefficients: per output index its first source index, and `taps` weights (zero-padded,
/// so every inner loop has one length and the compiler drops the bounds checks).
struct Taps {
    first: Vec<usize>,
    weights: Vec<i32>,
    taps: usize,
}

impl Taps {
    fn new(in_size: usize, out_size: usize) -> Taps {
        let coef = coefficients(in_size, out_size);
        let taps = coef.iter().map(|(_, k)| k.len()).max().unwrap_or(0);
        let mut first = Vec::with_capacity(out_size);
        let mut weights = vec![0i32; out_size * taps];
        for (i, (xmin, k)) in coef.into_iter().enumerate() {
            // A window near the far edge is shorter: move its start back so that `taps` source
            // indices stay in range, its weights shifted to match (the extra ones are zero).
            let start = xmin.min(in_size.saturating_sub(taps));
            let shift = xmin - start;
            weights[i * taps + shift..i * taps + shift + k.len()].copy_from_slice(&k);
            first.push(start);
        }
        Taps {
            first,
            weights,
            taps,
        }
    }
}

/// Resizes `img` to `w` x `h`.
pub fn resize_bilinear_aa(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    let (iw, ih) = (img.width() as usize, img.height() as usize);
    let (w, h) = (w as usize, h as usize);
    if w == 0 || h == 0 || iw == 0 || ih == 0 {
        return RgbImage::new(w as u32, h as u32);
    }
    let src = img.as_raw();
    // Pillow accumulates in 32-bit ints; the weights are non-negative and sum to 2^22 (within rounding), so 255 times
    // that cannot overflow.
    let round = 1i32 << (PRECISION_BITS - 1);
    let horizontal = if w != iw {
        let t = Taps::new(iw, w);
        let mut out = vec![0u8; w * ih * 3];
        for (row_in, row_out) in src.chunks_exact(iw * 3).zip(out.chunks_exact_mut(w * 3)) {
            for ((px, &x0), k) in row_out
                .chunks_exact_mut(3)
                .zip(&t.first)
                .zip(t.weights.chunks_exact(t.taps))
            {
                let window = &row_in[x0 * 3..(x0 + t.taps) * 3];
                let (mut r, mut g, mut b) = (round, round, round);
                for (p, &kw) in window.chunks_exact(3).zip(k) {
                    r += p[0] as i32 * kw;
                    g += p[1] as i32 * kw;
                    b += p[2] as i32 * kw;
                }
                px[0] = clip8(r);
                px[1] = clip8(g);
                px[2] = clip8(b);
            }
        }
        out
    } else {
        src.clone()
    };
    let out = if h != ih {
        let t = Taps::new(ih, h);
        let stride = w * 3;
        let mut out = vec![0u8; w * h * 3];
        let mut acc = vec![0i32; stride];
        for ((row_out, &y0), k) in out
            .chunks_exact_mut(stride)
            .zip(&t.first)
            .zip(t.weights.chunks_exact(t.taps))
        {
            acc.fill(round);
            for (j, &kw) in k.iter().enumerate() {
                if kw == 0 {
                    continue;
                }
                let row_in = &horizontal[(y0 + j) * stride..(y0 + j + 1) * stride];
                for (a, &v) in acc.iter_mut().zip(row_in) {
                    *a += v as i32 * kw;
                }
            }
            for (o, &a) in row_out.iter_mut().zip(&acc) {
                *o = clip8(a);
            }
        }
        out
    } else {
        horizontal
    };
    RgbImage::from_raw(w as u32, h as u32, out).expect("sized above")
}
