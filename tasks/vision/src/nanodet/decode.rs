//! NanoDet v0.x GFL decoding: per level keep the best `nms_pre` cells, box sides as the softmax
//! expectation over the bins times the stride, centres at `(col + 0.5) * stride`; class-aware NMS for
//! labelled detections, class-agnostic NMS for proposals (which keep the cell's whole class vector).

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecodeConfig {
    pub score_threshold: f32,
    pub nms_pre: usize,
    pub class_nms_iou: f32,
    pub max_detections: usize,
    pub proposal_nms_iou: f32,
    pub max_proposals: usize,
}

impl Default for DecodeConfig {
    /// NanoDet's `multiclass_nms(score_thr=0.05, iou 0.6, max_num=100)`; proposals: agnostic 0.6, top 20.
    fn default() -> Self {
        DecodeConfig {
            score_threshold: 0.05,
            nms_pre: 1000,
            class_nms_iou: 0.6,
            max_detections: 100,
            proposal_nms_iou: 0.6,
            max_proposals: 20,
        }
    }
}

/// One decoded cell: its box (input pixels from `decode_cells`, image pixels once mapped back) and all
/// its class scores.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub level: usize,
    pub index: usize,
    pub bbox: [f64; 4],
    pub scores: Vec<f32>,
}

/// A labelled detection in image pixels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub bbox: [f64; 4],
    pub class: usize,
    pub score: f32,
}

/// A class-agnostic proposal in image pixels with the COCO distribution of its cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectProposal {
    pub bbox: [f64; 4],
    /// The best class score (the proposal's objectness stand-in).
    pub score: f32,
    pub class_scores: Vec<f32>,
    /// Dominant colour names inside the box, most frequent first (filled by `Detector::detect`).
    #[serde(default)]
    pub colours: Vec<crate::colour::ColourShare>,
}

/// Level outputs as plain row-major vectors: scores `[cells, classes]`, boxes `[cells, 4 * bins]`.
pub struct LevelOutput<'a> {
    pub stride: usize,
    /// Cells across and down.
    pub grid_w: usize,
    pub grid_h: usize,
    pub scores: &'a [f32],
    pub boxes: &'a [f32],
}

pub use crate::pool::iou;

/// Decodes the kept cells of every level (input-space boxes, clipped to the input).
pub fn decode_cells(
    levels: &[LevelOutput],
    classes: usize,
    bins: usize,
    (input_w, input_h): (f32, f32),
    cfg: &DecodeConfig,
) -> Vec<Cell> {
    let mut cells = Vec::new();
    for (l, lv) in levels.iter().enumerate() {
        let n = lv.grid_w * lv.grid_h;
        let best = |i: usize| {
            lv.scores[i * classes..(i + 1) * classes]
                .iter()
                .cloned()
                .fold(f32::MIN, f32::max)
        };
        let mut order: Vec<usize> = (0..n).collect();
        if n > cfg.nms_pre {
            order.sort_by(|&a, &b| best(b).total_cmp(&best(a)).then(a.cmp(&b)));
            order.truncate(cfg.nms_pre);
            order.sort_unstable();
        }
        for i in order {
            let (row, col) = (i / lv.grid_w, i % lv.grid_w);
            let (cx, cy) = (
                (col as f32 + 0.5) * lv.stride as f32,
                (row as f32 + 0.5) * lv.stride as f32,
            );
            let mut d = [0f32; 4];
            for (side, ds) in d.iter_mut().enumerate() {
                let logits =
                    &lv.boxes[i * 4 * bins + side * bins..i * 4 * bins + (side + 1) * bins];
                let m = logits.iter().cloned().fold(f32::MIN, f32::max);
                let e: Vec<f32> = logits.iter().map(|v| (v - m).exp()).collect();
                let z: f32 = e.iter().sum();
                *ds = e.iter().enumerate().map(|(k, v)| k as f32 * v).sum::<f32>() / z
                    * lv.stride as f32;
            }
            let bbox = [
                (cx - d[0]).clamp(0.0, input_w) as f64,
                (cy - d[1]).clamp(0.0, input_h) as f64,
                (cx + d[2]).clamp(0.0, input_w) as f64,
                (cy + d[3]).clamp(0.0, input_h) as f64,
            ];
            cells.push(Cell {
                level: l,
                index: i,
                bbox,
                scores: lv.scores[i * classes..(i + 1) * classes].to_vec(),
            });
        }
    }
    cells
}

/// Greedy NMS over `(box, score)` in descending score (ties: lower index first); returns kept indices.
pub fn nms(boxes: &[[f64; 4]], scores: &[f32], iou_threshold: f32, max_keep: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let mut keep: Vec<usize> = Vec::new();
    for i in order {
        if keep.len() >= max_keep {
            break;
        }
        if keep
            .iter()
            .all(|&k| iou(&boxes[k], &boxes[i]) <= iou_threshold as f64)
        {
            keep.push(i);
        }
    }
    keep
}

/// Labelled detections: every (cell, class) above the threshold, class-aware NMS (cells in image pixels).
pub fn detections(cells: &[Cell], cfg: &DecodeConfig) -> Vec<Detection> {
    let classes = cells.first().map(|c| c.scores.len()).unwrap_or(0);
    let mut cand: Vec<(usize, usize)> = Vec::new();
    for (ci, c) in cells.iter().enumerate() {
        for (k, &s) in c.scores.iter().enumerate() {
            if s > cfg.score_threshold {
                cand.push((ci, k));
            }
        }
    }
    let mut kept: Vec<Detection> = Vec::new();
    for k in 0..classes {
        let these: Vec<usize> = cand.iter().filter(|c| c.1 == k).map(|c| c.0).collect();
        let boxes: Vec<[f64; 4]> = these.iter().map(|&i| cells[i].bbox).collect();
        let scores: Vec<f32> = these.iter().map(|&i| cells[i].scores[k]).collect();
        for j in nms(&boxes, &scores, cfg.class_nms_iou, usize::MAX) {
            kept.push(Detection {
                bbox: boxes[j],
                class: k,
                score: scores[j],
            });
        }
    }
    kept.sort_by(|a, b| b.score.total_cmp(&a.score));
    kept.truncate(cfg.max_detections);
    kept
}

/// Class-agnostic proposals: each cell above the threshold scored by its best class, NMS, top `max`.
pub fn proposals(
    cells: &[Cell],
    iou_threshold: f32,
    max: usize,
    score_threshold: f32,
) -> Vec<ObjectProposal> {
    let best: Vec<f32> = cells
        .iter()
        .map(|c| c.scores.iter().cloned().fold(0.0, f32::max))
        .collect();
    let live: Vec<usize> = (0..cells.len())
        .filter(|&i| best[i] > score_threshold)
        .collect();
    let boxes: Vec<[f64; 4]> = live.iter().map(|&i| cells[i].bbox).collect();
    let scores: Vec<f32> = live.iter().map(|&i| best[i]).collect();
    nms(&boxes, &scores, iou_threshold, max)
        .into_iter()
        .map(|j| ObjectProposal {
            bbox: boxes[j],
            score: scores[j],
            class_scores: cells[live[j]].scores.clone(),
            colours: vec![],
        })
        .collect()
}
