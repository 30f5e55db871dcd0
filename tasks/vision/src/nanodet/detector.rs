//! The detector as the appliance uses it: image in, class-agnostic proposals (with COCO hints and
//! colour names), labelled detections, and re-scoring of boxes tracked from earlier steps.

use std::path::Path;

use candle_core::{Device, Tensor};
use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::decode::{self, Cell, DecodeConfig, Detection, LevelOutput, ObjectProposal};
use super::model::{self, Config, NanoDet};
use super::preprocess::{self, Letterbox};
use crate::roi::{FeatureMap, FeatureMaps};
use crate::VisionError;

/// The six raw outputs as plain vectors, finest level first.
#[derive(Clone, Debug)]
pub struct RawLevels {
    pub scores: Vec<Vec<f32>>,
    pub boxes: Vec<Vec<f32>>,
    /// The PAN feature maps (for region features), finest first.
    pub features: Vec<FeatureMap>,
}

/// Everything the detector yields for one image (boxes in image pixels).
#[derive(Clone, Debug)]
pub struct Frame {
    pub image_w: u32,
    pub image_h: u32,
    /// Forward passes run: 1, or 4 with tiling.
    pub passes: usize,
    pub cells: Vec<Cell>,
    pub detections: Vec<Detection>,
    pub proposals: Vec<ObjectProposal>,
    /// The letterboxed pass's feature maps (region features for the grounding and relation networks);
    /// None for frames built from cells alone.
    pub features: Option<FeatureMaps>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorConfig {
    pub decode: DecodeConfig,
    /// Add three square tiles (left, centre, right, each the image's height) to the letterboxed pass:
    /// more recall on small objects for 4x the compute (DETECTOR-EVALUATION.md, "letterbox + 3 tiles").
    pub tiles: bool,
    /// Tile boxes this close to a tile border inside the image are dropped (objects cut by the tile).
    pub tile_edge_px: f64,
    /// Colour names covering less of a proposal's pixels than this are not reported.
    pub colour_min_share: f32,
    /// Run the letterboxed pass without the canvas's black border (in blocks of the coarsest
    /// stride): a 2:1 photo needs 416x224 instead of 416x416. False: the square input of the
    /// TF.js package and the detector's reference evaluation.
    pub trim_border: bool,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            decode: DecodeConfig::default(),
            tiles: false,
            tile_edge_px: 8.0,
            colour_min_share: 0.2,
            trim_border: true,
        }
    }
}

pub struct Detector {
    model: NanoDet,
    pub cfg: DetectorConfig,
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
            cfg: DetectorConfig::default(),
        })
    }

    pub fn config(&self) -> &Config {
        &self.model.cfg
    }

    /// One forward pass on a preprocessed NCHW input of `3 * h * w` values (`h` and `w` positive
    /// multiples of the coarsest stride: the square `S` x `S`, or a letterbox with its border trimmed).
    pub fn raw(&self, input: &[f32], (h, w): (usize, usize)) -> Result<RawLevels, VisionError> {
        if input.len() != 3 * h * w {
            return Err(VisionError::Invalid(format!(
                "input holds {} values, 3x{h}x{w} needs {}",
                input.len(),
                3 * h * w
            )));
        }
        let x = Tensor::from_slice(input, (1, 3, h, w), &Device::Cpu)?;
        let out = self.model.forward(&x)?;
        let flat = |t: &Tensor| t.flatten_all().and_then(|t| t.to_vec1::<f32>());
        let features = out
            .features
            .iter()
            .zip(&self.model.cfg.strides)
            .map(|(t, &stride)| {
                let (_, h, w, c) = t.dims4()?;
                FeatureMap::new(stride, h, w, c, flat(t)?)
            })
            .collect::<Result<_, VisionError>>()?;
        Ok(RawLevels {
            scores: out.scores.iter().map(flat).collect::<Result<_, _>>()?,
            boxes: out.boxes.iter().map(flat).collect::<Result<_, _>>()?,
            features,
        })
    }

    /// The block the letterbox's border is trimmed in: the coarsest stride, so that every cell keeps
    /// its place relative to the image.
    pub fn border_block(&self) -> u32 {
        self.model.cfg.strides.iter().copied().max().unwrap_or(0) as u32
    }

    /// `img` letterboxed as the detector's passes take it (border trimmed where configured).
    pub fn input(&self, img: &RgbImage) -> Result<(Vec<f32>, Letterbox), VisionError> {
        let trim = if self.cfg.trim_border {
            self.border_block()
        } else {
            0
        };
        preprocess::letterbox(img, self.model.cfg.input_size as u32, trim)
    }

    /// The cells of one pass over `img`, in `img`'s pixels, and the pass's feature maps.
    fn pass(&self, img: &RgbImage) -> Result<(Vec<Cell>, FeatureMaps), VisionError> {
        let (input, letterbox) = self.input(img)?;
        let raw = self.raw(&input, (letterbox.input_h, letterbox.input_w))?;
        let cells = self.cells(&raw, &letterbox)?;
        Ok((
            cells,
            FeatureMaps {
                levels: raw.features,
                letterbox,
            },
        ))
    }

    /// Decodes raw outputs to cells in image pixels.
    pub fn cells(&self, raw: &RawLevels, lb: &Letterbox) -> Result<Vec<Cell>, VisionError> {
        let cfg = &self.model.cfg;
        let bins = 4 * (cfg.reg_max + 1);
        let (iw, ih) = (lb.input_w, lb.input_h);
        let sizes_ok = raw.scores.len() == cfg.strides.len()
            && raw.boxes.len() == cfg.strides.len()
            && cfg.strides.iter().enumerate().all(|(l, &st)| {
                let g = (iw / st) * (ih / st);
                raw.scores[l].len() == g * cfg.num_classes && raw.boxes[l].len() == g * bins
            });
        if !sizes_ok {
            return Err(VisionError::Invalid(format!(
                "raw outputs do not fit a {iw}x{ih} input at strides {:?}",
                cfg.strides
            )));
        }
        let levels: Vec<LevelOutput> = cfg
            .strides
            .iter()
            .enumerate()
            .map(|(l, &stride)| LevelOutput {
                stride,
                grid_w: iw / stride,
                grid_h: ih / stride,
                scores: &raw.scores[l],
                boxes: &raw.boxes[l],
            })
            .collect();
        let mut cells = decode::decode_cells(
            &levels,
            cfg.num_classes,
            cfg.reg_max + 1,
            (iw as f32, ih as f32),
            &self.cfg.decode,
        );
        for c in &mut cells {
            c.bbox = lb.to_image(c.bbox);
        }
        Ok(cells)
    }

    /// NanoDet's recipe end to end on one image (plus the tiles when configured).
    pub fn detect(&self, img: &RgbImage) -> Result<Frame, VisionError> {
        preprocess::check_nonempty(img)?;
        let (w, h) = (img.width(), img.height());
        let (mut cells, features) = self.pass(img)?;
        let mut passes = 1;
        if self.cfg.tiles && w > h {
            for x0 in [0, (w - h) / 2, w - h] {
                let tile = image::imageops::crop_imm(img, x0, 0, h, h).to_image();
                let e = self.cfg.tile_edge_px;
                let (left, right) = (x0 as f64, (x0 + h) as f64);
                for mut c in self.pass(&tile)?.0 {
                    c.bbox[0] += left;
                    c.bbox[2] += left;
                    let cut =
                        (x0 > 0 && c.bbox[0] < left + e) || (x0 + h < w && c.bbox[2] > right - e);
                    if !cut {
                        cells.push(c);
                    }
                }
                passes += 1;
            }
        }
        let mut frame = self.frame(cells, w, h, passes);
        frame.features = Some(features);
        for p in &mut frame.proposals {
            p.colours = crate::colour::colours(img, p.bbox, self.cfg.colour_min_share);
        }
        Ok(frame)
    }

    /// Labelled detections and proposals from decoded cells (image pixels); no colours yet.
    pub fn frame(&self, cells: Vec<Cell>, image_w: u32, image_h: u32, passes: usize) -> Frame {
        let d = &self.cfg.decode;
        let detections = decode::detections(&cells, d);
        let proposals = decode::proposals(
            &cells,
            d.proposal_nms_iou,
            d.max_proposals,
            d.score_threshold,
        );
        Frame {
            image_w,
            image_h,
            passes,
            cells,
            detections,
            proposals,
            features: None,
        }
    }
}

/// Class scores for boxes given from outside (the pool's tracked boxes), from this frame's cells: the
/// IoU-weighted mean class vector of the (up to five) cells whose boxes overlap it best at IoU >= 0.5,
/// or of the single best-overlapping cell when none reaches 0.5. The paper re-classified tracked boxes
/// with its detector's ROI head; NanoDet has none, so its dense cells stand in.
pub fn rescore(frame: &Frame, boxes: &[[f64; 4]]) -> Vec<Vec<f32>> {
    let classes = frame.cells.first().map(|c| c.scores.len()).unwrap_or(0);
    boxes
        .iter()
        .map(|b| {
            let mut ov: Vec<(f64, usize)> = frame
                .cells
                .iter()
                .enumerate()
                .map(|(i, c)| (decode::iou(b, &c.bbox), i))
                .collect();
            ov.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            let mut take: Vec<(f64, usize)> =
                ov.iter().take(5).filter(|o| o.0 >= 0.5).cloned().collect();
            if take.is_empty() {
                take = ov.into_iter().take(1).filter(|o| o.0 > 0.0).collect();
            }
            let wsum: f64 = take.iter().map(|t| t.0).sum();
            let mut v = vec![0f32; classes];
            for (w, i) in &take {
                for (acc, s) in v.iter_mut().zip(&frame.cells[*i].scores) {
                    *acc += (w / wsum) as f32 * s;
                }
            }
            v
        })
        .collect()
}
