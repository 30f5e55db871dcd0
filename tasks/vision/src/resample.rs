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

fn clip8(v: i64) -> u8 {
    (v >> PRECISION_BITS).clamp(0, 255) as u8
}

/// Resizes `img` to `w` x `h`.
pub fn resize_bilinear_aa(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    let (iw, ih) = (img.width() as usize, img.height() as usize);
    let (w, h) = (w as usize, h as usize);
    let src = img.as_raw();
    let round = 1i64 << (PRECISION_BITS - 1);
    let horizontal = if w != iw {
        let coef = coefficients(iw, w);
        let mut out = vec![0u8; w * ih * 3];
        for y in 0..ih {
            for (x, (xmin, k)) in coef.iter().enumerate() {
                for c in 0..3 {
                    let mut ss = round;
                    for (j, &kw) in k.iter().enumerate() {
                        ss += src[(y * iw + xmin + j) * 3 + c] as i64 * kw as i64;
                    }
                    out[(y * w + x) * 3 + c] = clip8(ss);
                }
            }
        }
        out
    } else {
        src.clone()
    };
    let out = if h != ih {
        let coef = coefficients(ih, h);
        let mut out = vec![0u8; w * h * 3];
        for (y, (ymin, k)) in coef.iter().enumerate() {
            for x in 0..w {
                for c in 0..3 {
                    let mut ss = round;
                    for (j, &kw) in k.iter().enumerate() {
                        ss += horizontal[((ymin + j) * w + x) * 3 + c] as i64 * kw as i64;
                    }
                    out[(y * w + x) * 3 + c] = clip8(ss);
                }
            }
        }
        out
    } else {
        horizontal
    };
    RgbImage::from_raw(w as u32, h as u32, out).expect("sized above")
}
