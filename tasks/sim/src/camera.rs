//! The head camera: pinhole projection of the scene's boxes and a ray-cast id/depth render, from which
//! come image boxes, occlusion fractions and per-object point clouds.

use crate::config::CameraConfig;
use crate::scene::Scene;

pub struct Camera {
    cfg: CameraConfig,
    right: [f64; 3],
    down: [f64; 3],
    forward: [f64; 3],
}

/// One render at `render_scale` of the image resolution.
pub struct Render {
    pub width: usize,
    pub height: usize,
    /// Index into `scene.objects` of the nearest object per pixel; `u16::MAX` for table or background.
    pub ids: Vec<u16>,
    /// Distance along the optical axis (metres) per pixel; infinity where nothing was hit.
    pub depth: Vec<f32>,
    /// Per object: pixels where it is the nearest surface, and pixels its box covers at all.
    pub visible: Vec<u32>,
    pub covered: Vec<u32>,
}

impl Render {
    /// Fraction of the object's projection hidden by others (1 when it covers no pixel).
    pub fn occlusion(&self, index: usize) -> f64 {
        if self.covered[index] == 0 {
            1.0
        } else {
            1.0 - self.visible[index] as f64 / self.covered[index] as f64
        }
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Camera {
    pub fn new(cfg: &CameraConfig) -> Camera {
        let t = cfg.tilt_deg.to_radians();
        Camera {
            cfg: cfg.clone(),
            right: [0.0, -1.0, 0.0],
            down: [-t.sin(), 0.0, -t.cos()],
            forward: [t.cos(), 0.0, -t.sin()],
        }
    }

    pub fn config(&self) -> &CameraConfig {
        &self.cfg
    }

    /// The optical frame's axes in the base frame: x right, y down, z along the optical axis (the
    /// columns of its rotation; its origin is `config().position`).
    pub fn optical_axes(&self) -> [[f64; 3]; 3] {
        [self.right, self.down, self.forward]
    }

    /// Pixel (u, v) and depth of a base-frame point; None behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64, f64)> {
        let c = self.cfg.position;
        let v = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        let z = dot(v, self.forward);
        if z <= 1e-6 {
            return None;
        }
        Some((
            self.cfg.fx * dot(v, self.right) / z + self.cfg.cx,
            self.cfg.fy * dot(v, self.down) / z + self.cfg.cy,
            z,
        ))
    }

    /// The image box `[x1, y1, x2, y2]` of an object's 8 corners, clipped to the image; None if outside.
    pub fn image_box(&self, min: [f64; 3], max: [f64; 3]) -> Option<[f64; 4]> {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for k in 0..8 {
            let p = [
                if k & 1 == 0 { min[0] } else { max[0] },
                if k & 2 == 0 { min[1] } else { max[1] },
                if k & 4 == 0 { min[2] } else { max[2] },
            ];
            let (u, v, _) = self.project(p)?;
            b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
        }
        let (w, h) = (self.cfg.width as f64, self.cfg.height as f64);
        let c = [
            b[0].clamp(0.0, w),
            b[1].clamp(0.0, h),
            b[2].clamp(0.0, w),
            b[3].clamp(0.0, h),
        ];
        (c[2] - c[0] >= 1.0 && c[3] - c[1] >= 1.0).then_some(c)
    }

    /// Unnormalised ray through pixel (u, v) of the full-resolution image; its optical-axis component is 1.
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        let a = (u - self.cfg.cx) / self.cfg.fx;
        let b = (v - self.cfg.cy) / self.cfg.fy;
        [
            self.right[0] * a + self.down[0] * b + self.forward[0],
            self.right[1] * a + self.down[1] * b + self.forward[1],
            self.right[2] * a + self.down[2] * b + self.forward[2],
        ]
    }

    pub fn render(&self, scene: &Scene) -> Render {
        let s = self.cfg.render_scale;
        let width = ((self.cfg.width as f64) * s).round().max(1.0) as usize;
        let height = ((self.cfg.height as f64) * s).round().max(1.0) as usize;
        let n = scene.objects.len();
        let boxes: Vec<([f64; 3], [f64; 3])> =
            scene.objects.iter().map(|o| (o.min(), o.max())).collect();
        let mut r = Render {
            width,
            height,
            ids: vec![u16::MAX; width * height],
            depth: vec![f32::INFINITY; width * height],
            visible: vec![0; n],
            covered: vec![0; n],
        };
        let o = self.cfg.position;
        for py in 0..height {
            for px in 0..width {
                let d = self.ray((px as f64 + 0.5) / s, (py as f64 + 0.5) / s);
                let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
                let mut best = f64::INFINITY;
                let mut best_id = u16::MAX;
                for (k, (lo, hi)) in boxes.iter().enumerate() {
                    let mut t0 = 0.0f64;
                    let mut t1 = f64::INFINITY;
                    for a in 0..3 {
                        let ta = (lo[a] - o[a]) * inv[a];
                        let tb = (hi[a] - o[a]) * inv[a];
                        t0 = t0.max(ta.min(tb));
                        t1 = t1.min(ta.max(tb));
                    }
                    if t0 <= t1 {
                        r.covered[k] += 1;
                        if t0 < best {
                            best = t0;
                            best_id = k as u16;
                        }
                    }
                }
                let i = py * width + px;
                if best_id != u16::MAX {
                    r.visible[best_id as usize] += 1;
                    r.ids[i] = best_id;
                    r.depth[i] = best as f32;
                }
            }
        }
        r
    }

    /// Base-frame points of the pixels where object `index` is the nearest surface.
    pub fn point_cloud(&self, render: &Render, index: usize) -> Vec<[f32; 3]> {
        let s = self.cfg.render_scale;
        let o = self.cfg.position;
        let mut pts = vec![];
        for py in 0..render.height {
            for px in 0..render.width {
                let i = py * render.width + px;
                if render.ids[i] as usize == index {
                    let d = self.ray((px as f64 + 0.5) / s, (py as f64 + 0.5) / s);
                    let t = render.depth[i] as f64;
                    pts.push([
                        (o[0] + t * d[0]) as f32,
                        (o[1] + t * d[1]) as f32,
                        (o[2] + t * d[2]) as f32,
                    ]);
                }
            }
        }
        pts
    }
}
