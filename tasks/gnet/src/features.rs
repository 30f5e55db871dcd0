//! What the networks see of one box: region features pooled from the detector's feature maps
//! (RoIAlign), the detector's COCO distribution for the box (a hint: 43% of these objects have no COCO
//! class), the colour names of its pixels, and its place in the image.

use image::RgbImage;
use invigorate_vision::colour;
use invigorate_vision::efficientnet::{CropSettings, EfficientNetLite0};
use invigorate_vision::nanodet::{rescore, Frame};
use serde::{Deserialize, Serialize};

pub const COLOURS: usize = colour::NAMES.len();
pub const GEOMETRY: usize = 5;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxFeatures {
    pub bbox: [f64; 4],
    pub region: Vec<f32>,
    pub coco: Vec<f32>,
    /// Share of the box's object pixels per colour name (`colour::NAMES`).
    pub colour: [f32; COLOURS],
    /// x1, y1, x2, y2 over the image's size, and the box's share of the image.
    pub geometry: [f32; GEOMETRY],
    /// The ImageNet crop encoder's vector of the box (`CropSettings`), where it was encoded: what
    /// kind of thing the box shows, read by the category head. Empty where no encoder ran.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub appearance: Vec<f32>,
}

impl BoxFeatures {
    /// The vector the visual modules read: region, COCO, colour, geometry.
    pub fn visual(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(self.region.len() + self.coco.len() + COLOURS + GEOMETRY);
        v.extend(&self.region);
        v.extend(&self.coco);
        v.extend(self.colour);
        v.extend(self.geometry);
        v
    }
}

pub fn colour_shares(img: &RgbImage, b: [f64; 4]) -> [f32; COLOURS] {
    let mut out = [0f32; COLOURS];
    for c in colour::colours(img, b, 0.0) {
        if let Some(k) = colour::NAMES.iter().position(|n| *n == c.name) {
            out[k] = c.share;
        }
    }
    out
}

/// Features of `boxes` (image pixels) in a frame the detector made with its feature maps.
pub fn box_features(
    frame: &Frame,
    img: &RgbImage,
    boxes: &[[f64; 4]],
) -> Result<Vec<BoxFeatures>, crate::GnetError> {
    let maps = frame.features.as_ref().ok_or_else(|| {
        crate::GnetError::Invalid("the detector's frame has no feature maps".into())
    })?;
    let coco = rescore(frame, boxes);
    let (w, h) = (img.width() as f64, img.height() as f64);
    Ok(boxes
        .iter()
        .zip(coco)
        .map(|(&b, coco)| BoxFeatures {
            bbox: b,
            region: maps.region(b),
            coco,
            colour: colour_shares(img, b),
            geometry: [
                (b[0] / w) as f32,
                (b[1] / h) as f32,
                (b[2] / w) as f32,
                (b[3] / h) as f32,
                (((b[2] - b[0]) * (b[3] - b[1])) / (w * h)) as f32,
            ],
            appearance: vec![],
        })
        .collect())
}

/// Fills `appearance` of each of `feats` from its box in `img`.
pub fn encode_appearance<'a>(
    net: &EfficientNetLite0,
    settings: &CropSettings,
    img: &RgbImage,
    feats: impl IntoIterator<Item = &'a mut BoxFeatures>,
) -> Result<(), crate::GnetError> {
    for f in feats {
        f.appearance = net.appearance(img, f.bbox, settings)?;
    }
    Ok(())
}

/// Per-dimension mean and spread of the training boxes' visual vectors, kept with the weights so a
/// box is standardised the same way at run time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standardise {
    pub mean: Vec<f32>,
    pub scale: Vec<f32>,
}

impl Standardise {
    pub fn fit(rows: &[Vec<f32>]) -> Standardise {
        let d = rows.first().map_or(0, |r| r.len());
        let n = rows.len().max(1) as f64;
        let mut mean = vec![0f64; d];
        for r in rows {
            mean.iter_mut()
                .zip(r)
                .for_each(|(m, &v)| *m += v as f64 / n);
        }
        let mut var = vec![0f64; d];
        for r in rows {
            var.iter_mut()
                .zip(r)
                .zip(&mean)
                .for_each(|((s, &v), m)| *s += (v as f64 - m).powi(2) / n);
        }
        Standardise {
            mean: mean.iter().map(|&m| m as f32).collect(),
            scale: var
                .iter()
                .map(|&v| 1.0 / (v.sqrt() as f32).max(1e-3))
                .collect(),
        }
    }

    pub fn apply(&self, v: &[f32]) -> Vec<f32> {
        v.iter()
            .zip(&self.mean)
            .zip(&self.scale)
            .map(|((x, m), s)| (x - m) * s)
            .collect()
    }
}
