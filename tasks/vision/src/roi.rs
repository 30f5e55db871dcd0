//! Features of an image region from the detector's own feature maps (the PAN outputs NanoDet's heads
//! read): RoIAlign as Mask R-CNN defines it (He et al. 2017; torchvision `roi_align` with
//! `aligned=True`): the box split into `bins x bins` cells, each the mean of `samples x samples`
//! bilinearly interpolated points at the cell's regular sub-grid, with no rounding anywhere. The level a
//! box is pooled from follows FPN's rule: larger boxes from coarser maps.

use crate::nanodet::preprocess::Letterbox;
use crate::VisionError;

/// One feature map, NHWC with N = 1, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureMap {
    /// Input pixels per feature cell.
    pub stride: usize,
    pub h: usize,
    pub w: usize,
    pub c: usize,
    pub data: Vec<f32>,
}

impl FeatureMap {
    pub fn new(
        stride: usize,
        h: usize,
        w: usize,
        c: usize,
        data: Vec<f32>,
    ) -> Result<Self, VisionError> {
        if data.len() != h * w * c || h == 0 || w == 0 || c == 0 || stride == 0 {
            return Err(VisionError::Invalid(format!(
                "a {h}x{w}x{c} feature map (stride {stride}) cannot hold {} values",
                data.len()
            )));
        }
        Ok(FeatureMap {
            stride,
            h,
            w,
            c,
            data,
        })
    }

    /// Bilinear value of every channel at continuous map coordinates (cell centres at k + 0.5 - 0.5 =
    /// k after the aligned shift), added into `out` times `weight`. Points more than one cell outside the
    /// map contribute zero, as in torchvision.
    fn add_bilinear(&self, y: f64, x: f64, weight: f32, out: &mut [f32]) {
        if y < -1.0 || y > self.h as f64 || x < -1.0 || x > self.w as f64 {
            return;
        }
        let (y, x) = (y.max(0.0), x.max(0.0));
        let (mut y0, mut x0) = (y.floor() as usize, x.floor() as usize);
        let (y1, x1);
        let (mut fy, mut fx) = (y - y0 as f64, x - x0 as f64);
        if y0 >= self.h - 1 {
            y0 = self.h - 1;
            y1 = y0;
            fy = 0.0;
        } else {
            y1 = y0 + 1;
        }
        if x0 >= self.w - 1 {
            x0 = self.w - 1;
            x1 = x0;
            fx = 0.0;
        } else {
            x1 = x0 + 1;
        }
        let (fy, fx) = (fy as f32, fx as f32);
        let corners = [
            (y0, x0, (1.0 - fy) * (1.0 - fx)),
            (y0, x1, (1.0 - fy) * fx),
            (y1, x0, fy * (1.0 - fx)),
            (y1, x1, fy * fx),
        ];
        for (yy, xx, wgt) in corners {
            let base = (yy * self.w + xx) * self.c;
            let w = wgt * weight;
            for (o, v) in out.iter_mut().zip(&self.data[base..base + self.c]) {
                *o += w * v;
            }
        }
    }

    /// RoIAlign of `b` (`[x1, y1, x2, y2]` in input pixels): `bins * bins * c` values, bin-major (row,
    /// column), channels innermost.
    pub fn roi_align(&self, b: [f64; 4], bins: usize, samples: usize) -> Vec<f32> {
        let s = 1.0 / self.stride as f64;
        // aligned=True: pixel centres sit at half-integers.
        let (x1, y1) = (b[0] * s - 0.5, b[1] * s - 0.5);
        let (x2, y2) = (b[2] * s - 0.5, b[3] * s - 0.5);
        let (bw, bh) = ((x2 - x1) / bins as f64, (y2 - y1) / bins as f64);
        let mut out = vec![0f32; bins * bins * self.c];
        let weight = 1.0 / (samples * samples) as f32;
        for by in 0..bins {
            for bx in 0..bins {
                let cell = &mut out[(by * bins + bx) * self.c..(by * bins + bx + 1) * self.c];
                for sy in 0..samples {
                    let y = y1 + bh * (by as f64 + (sy as f64 + 0.5) / samples as f64);
                    for sx in 0..samples {
                        let x = x1 + bw * (bx as f64 + (sx as f64 + 0.5) / samples as f64);
                        self.add_bilinear(y, x, weight, cell);
                    }
                }
            }
        }
        out
    }
}

/// The detector's feature maps for one image (finest first) and where the image sits in its input.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureMaps {
    pub levels: Vec<FeatureMap>,
    pub letterbox: Letterbox,
}

/// Bins per side and samples per bin side of the pooled region features.
pub const BINS: usize = 2;
pub const SAMPLES: usize = 2;

impl FeatureMaps {
    /// FPN's level rule on the input's scale: level = floor(log2(sqrt(w h) / base)) clamped, with
    /// `base` = 8 cells of the finest stride: the finest level takes boxes under 2 `base` on a side.
    pub fn level_for(&self, input_box: [f64; 4]) -> usize {
        let side = ((input_box[2] - input_box[0]).max(1.0)
            * (input_box[3] - input_box[1]).max(1.0))
        .sqrt();
        let base = 8.0 * self.levels[0].stride as f64;
        let l = (side / base).log2().floor();
        (l.max(0.0) as usize).min(self.levels.len() - 1)
    }

    /// Pooled features of an image box (image pixels): `BINS * BINS * channels` values.
    pub fn region(&self, image_box: [f64; 4]) -> Vec<f32> {
        let b = self.letterbox.to_input(image_box);
        self.levels[self.level_for(b)].roi_align(b, BINS, SAMPLES)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map whose channel k holds the linear function a_k x + b_k y + c_k of the cell centre: bilinear
    /// interpolation reproduces a linear function exactly, so the mean over a bin is the function at
    /// the bin's centre, which is computed here from the definition alone.
    fn linear_map(h: usize, w: usize, stride: usize) -> (FeatureMap, [[f32; 3]; 2]) {
        let coef = [[0.5, -0.25, 3.0], [-1.0, 2.0, 0.5]];
        let mut data = vec![];
        for y in 0..h {
            for x in 0..w {
                for c in coef {
                    data.push(c[0] * x as f32 + c[1] * y as f32 + c[2]);
                }
            }
        }
        (FeatureMap::new(stride, h, w, 2, data).unwrap(), coef)
    }

    #[test]
    fn bins_of_a_linear_map_hold_the_function_at_their_centres() {
        let (m, coef) = linear_map(20, 30, 8);
        // A box well inside the map, in input pixels.
        let b = [37.0, 21.0, 141.0, 99.0];
        let out = m.roi_align(b, 2, 2);
        for by in 0..2 {
            for bx in 0..2 {
                // Bin centre in map coordinates (aligned: pixel centres at half-integers).
                let x = b[0] / 8.0 - 0.5 + (b[2] - b[0]) / 8.0 * (bx as f64 + 0.5) / 2.0;
                let y = b[1] / 8.0 - 0.5 + (b[3] - b[1]) / 8.0 * (by as f64 + 0.5) / 2.0;
                for (k, c) in coef.iter().enumerate() {
                    let want = c[0] as f64 * x + c[1] as f64 * y + c[2] as f64;
                    let got = out[(by * 2 + bx) * 2 + k] as f64;
                    assert!(
                        (got - want).abs() < 1e-4,
                        "bin {by},{bx} ch {k}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn points_past_the_edge_clamp_and_far_points_are_zero() {
        let (m, _) = linear_map(4, 4, 1);
        // Entirely more than one cell outside: nothing.
        assert!(m
            .roi_align([-10.0, -10.0, -6.0, -6.0], 1, 2)
            .iter()
            .all(|&v| v == 0.0));
        // Just outside the last cell: the edge value (torchvision clamps within one cell).
        let edge = m.roi_align([4.0, 4.0, 4.2, 4.2], 1, 1);
        let last = &m.data[(3 * 4 + 3) * 2..(3 * 4 + 3) * 2 + 2];
        assert_eq!(&edge[..], last);
    }

    #[test]
    fn larger_boxes_pool_from_coarser_levels() {
        let lb = Letterbox {
            scale: 1.0,
            tx: 0.0,
            ty: 0.0,
            image_w: 416,
            image_h: 416,
            input_w: 416,
            input_h: 416,
        };
        let level = |s| {
            FeatureMap::new(
                s,
                416 / s,
                416 / s,
                1,
                vec![s as f32; (416 / s) * (416 / s)],
            )
            .unwrap()
        };
        let maps = FeatureMaps {
            levels: vec![level(8), level(16), level(32)],
            letterbox: lb,
        };
        assert_eq!(maps.level_for([0.0, 0.0, 40.0, 40.0]), 0);
        assert_eq!(maps.level_for([0.0, 0.0, 100.0, 100.0]), 0);
        assert_eq!(maps.level_for([0.0, 0.0, 150.0, 150.0]), 1);
        assert_eq!(maps.level_for([0.0, 0.0, 300.0, 300.0]), 2);
        assert_eq!(maps.region([0.0, 0.0, 300.0, 300.0]), vec![32.0; 4]);
        assert!(FeatureMap::new(8, 2, 2, 3, vec![0.0; 11]).is_err());
    }
}
