//! The detector as the appliance uses it: image in, class-agnostic proposals (with COCO hints and
//! colour names), labelled detections, and re-scoring of boxes tracked from earlier steps.

use std::path::Path;

use candle_core::{Device, Tensor};
use image::RgbImage;

use super::decode::{self, Cell, DecodeConfig, Detection, LevelOutput, ObjectProposal};
use super::model::{self, Config, NanoDet};
use super::preprocess::{self, Letterbox};
use crate::VisionError;

/// The six raw outputs as plain vectors, finest level first.
#[derive(Clone, Debug)]
pub struct RawLevels {
    pub scores: Vec<Vec<f32>>,
    pub boxes: Vec<Vec<f32>>,
}

/// Everything one pass yields for one image.
#[derive(Clone, Debug)]
pub struct Frame {
    pub letterbox: Letterbox,
    pub cells: Vec<Cell>,
    pub detections: Vec<Detection>,
    pub proposals: Vec<ObjectProposal>,
}

pub struct Detector {
    model: NanoDet,
    pub decode: DecodeConfig,
}

impl Detector {
    /// Loads converted weights; a missing, truncated or mismatched file is an error naming it.
    pub fn load(path: &Path) -> Result<Detector, VisionError> {
        let bytes = std::fs::read(path)
            .map_err(|e| VisionError::Invalid(format!("{}: {e}", path.display())))?;
        Detector::from_bytes(bytes, &Config::default())
            .map_err(|e| VisionError::Invalid(format!("{}: {e}", path.display())))
    }

    pub fn from_bytes(bytes: Vec<u8>, cfg: &Config) -> Result<Detector, VisionError> {
        let model = model::load_from_bytes(bytes, cfg)
            .map_err(|e| VisionError::Invalid(format!("not NanoDet-g weights: {e}")))?;
        Ok(Detector {
            model,
            decode: DecodeConfig::default(),
        })
    }

    pub fn config(&self) -> &Config {
        &self.model.cfg
    }

    /// One forward pass on a preprocessed NCHW input of `3 * S * S` values.
    pub fn raw(&self, input: &[f32]) -> Result<RawLevels, VisionError> {
        let s = self.model.cfg.input_size;
        if input.len() != 3 * s * s {
            return Err(VisionError::Invalid(format!(
                "input holds {} values, 3x{s}x{s} needs {}",
                input.len(),
                3 * s * s
            )));
        }
        let x = Tensor::from_slice(input, (1, 3, s, s), &Device::Cpu)?;
        let out = self.model.forward(&x)?;
        let flat = |t: &Tensor| t.flatten_all().and_then(|t| t.to_vec1::<f32>());
        Ok(RawLevels {
            scores: out.scores.iter().map(flat).collect::<Result<_, _>>()?,
            boxes: out.boxes.iter().map(flat).collect::<Result<_, _>>()?,
        })
    }

    /// NanoDet's recipe end to end on one image.
    pub fn detect(&self, img: &RgbImage) -> Result<Frame, VisionError> {
        let cfg = &self.model.cfg;
        let (input, lb) = preprocess::letterbox(img, cfg.input_size as u32)?;
        let raw = self.raw(&input)?;
        Ok(self.decode_raw(&raw, lb))
    }

    pub fn decode_raw(&self, raw: &RawLevels, lb: Letterbox) -> Frame {
        let cfg = &self.model.cfg;
        let levels: Vec<LevelOutput> = cfg
            .strides
            .iter()
            .enumerate()
            .map(|(l, &stride)| LevelOutput {
                stride,
                grid: cfg.input_size / stride,
                scores: &raw.scores[l],
                boxes: &raw.boxes[l],
            })
            .collect();
        let d = &self.decode;
        let cells = decode::decode_cells(
            &levels,
            cfg.num_classes,
            cfg.reg_max + 1,
            cfg.input_size as f32,
            d,
        );
        let detections = decode::detections(&cells, &lb, d);
        let proposals = decode::proposals(
            &cells,
            &lb,
            d.proposal_nms_iou,
            d.max_proposals,
            d.score_threshold,
        );
        Frame {
            letterbox: lb,
            cells,
            detections,
            proposals,
        }
    }
}

/// Class scores for boxes given from outside (the pool's tracked boxes), from this frame's cells: the
/// IoU-weighted mean class vector of the (up to five) cells whose boxes overlap it best at IoU >= 0.5,
/// or of the single best-overlapping cell when none reaches 0.5. The paper re-classified tracked boxes
/// with its detector's ROI head; NanoDet has none, so its dense cells stand in.
pub fn rescore(frame: &Frame, boxes: &[[f64; 4]]) -> Vec<Vec<f32>> {
    let lb = frame.letterbox;
    let classes = frame.cells.first().map(|c| c.scores.len()).unwrap_or(0);
    boxes
        .iter()
        .map(|b| {
            let f = |x: f64, o: f64| (x * lb.scale + o) as f32;
            let ib = [
                f(b[0], lb.tx),
                f(b[1], lb.ty),
                f(b[2], lb.tx),
                f(b[3], lb.ty),
            ];
            let mut ov: Vec<(f32, usize)> = frame
                .cells
                .iter()
                .enumerate()
                .map(|(i, c)| (decode::iou(&ib, &c.bbox), i))
                .collect();
            ov.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            let mut take: Vec<(f32, usize)> =
                ov.iter().take(5).filter(|o| o.0 >= 0.5).cloned().collect();
            if take.is_empty() {
                take = ov.into_iter().take(1).filter(|o| o.0 > 0.0).collect();
            }
            let wsum: f32 = take.iter().map(|t| t.0).sum();
            let mut v = vec![0f32; classes];
            for (w, i) in &take {
                for (acc, s) in v.iter_mut().zip(&frame.cells[*i].scores) {
                    *acc += w * s / wsum;
                }
            }
            v
        })
        .collect()
}
