//! R-Net's depth half: what lies on what from the point cloud, where one exists. For the ordered pair
//! (a, b) the pair network reads the boxes' geometry (`pairs::pair_features`) and 8 height cues: how
//! the heights of the points inside each box and inside their overlap compare (the overlap shows the
//! upper object's surface). Trained on the simulator's rendered tables with their true graphs
//! (`invigorate train rnet-depth`): the photos have no depth. (a, b) and (b, a) agree by
//! construction (`PairModel::symmetric`).

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{Device, Tensor};

use crate::pairs::{self, PairModel};
use crate::{nn, GnetError};

/// Metres a depth cue is measured in.
pub const DEPTH_SCALE: f64 = 0.05;
pub const DEPTH_CUES: usize = 8;
/// Inputs of one ordered pair: its geometry and its depth cues.
pub const INPUTS: usize = pairs::FEATURES + DEPTH_CUES;

/// Height cues of one box or overlap: median and 90th percentile of its points' heights (metres,
/// in any frame whose z is up: the cues are differences).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heights {
    pub median: f64,
    pub top: f64,
}

impl Heights {
    /// None without finite heights.
    pub fn of(mut z: Vec<f64>) -> Option<Heights> {
        z.retain(|v| v.is_finite());
        if z.is_empty() {
            return None;
        }
        z.sort_by(f64::total_cmp);
        let at = |q: f64| z[((z.len() - 1) as f64 * q).round() as usize];
        Some(Heights {
            median: at(0.5),
            top: at(0.9),
        })
    }
}

/// The depth cues of the ordered pair (a, b): how their heights and their overlap's compare; zeros
/// where a box has no points.
pub fn depth_cues(
    a: Option<Heights>,
    b: Option<Heights>,
    overlap: Option<Heights>,
) -> [f32; DEPTH_CUES] {
    let (Some(a), Some(b)) = (a, b) else {
        return [0.0; DEPTH_CUES];
    };
    let d = |x: f64| (x / DEPTH_SCALE).clamp(-10.0, 10.0) as f32;
    let mut c = [0.0; DEPTH_CUES];
    c[0] = d(b.median - a.median);
    c[1] = d(b.top - a.top);
    if let Some(o) = overlap {
        c[2] = 1.0;
        c[3] = d(o.median - a.median);
        c[4] = d(o.median - b.median);
        c[5] = d(o.top - a.top);
        c[6] = d(o.top - b.top);
        c[7] = d((o.median - a.median).abs() - (o.median - b.median).abs());
    }
    c
}

/// The network's input of every ordered pair of `boxes` (image pixels), `[i * n + j]`;
/// `heights_in(box)`: the heights of the cloud's points behind an image box.
pub fn pair_rows(
    boxes: &[[f64; 4]],
    image: (u32, u32),
    heights_in: &dyn Fn([f64; 4]) -> Vec<f64>,
) -> Vec<Vec<f32>> {
    let n = boxes.len();
    let per_box: Vec<Option<Heights>> = boxes.iter().map(|&b| Heights::of(heights_in(b))).collect();
    let mut rows = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            let overlap = invigorate_vision::stacking::intersection(&boxes[i], &boxes[j])
                .and_then(|o| Heights::of(heights_in(o)));
            let mut row = pairs::pair_features(boxes[i], boxes[j], image).to_vec();
            row.extend(depth_cues(per_box[i], per_box[j], overlap));
            rows.push(row);
        }
    }
    rows
}

pub struct DepthRelations {
    pub pairs: PairModel,
    /// Provenance (data, seeds, counts), as written in the weights file.
    pub meta: BTreeMap<String, String>,
}

const HIDDEN: usize = 16;

impl DepthRelations {
    /// Fitted to `xs` (rows of `pair_rows`) and their classes (`pairs::class`).
    pub fn fit(
        xs: &[Vec<f32>],
        ys: &[u32],
        seed: u64,
        meta: BTreeMap<String, String>,
    ) -> Result<DepthRelations, GnetError> {
        if xs.is_empty() || xs.iter().any(|r| r.len() != INPUTS) || xs.len() != ys.len() {
            return Err(GnetError::Invalid(format!(
                "depth relations train on rows of {INPUTS} inputs with one class each"
            )));
        }
        Ok(DepthRelations {
            pairs: pairs::fit_mlp(xs, ys, INPUTS, seed)?,
            meta,
        })
    }

    /// `[P(i on j), P(i under j), P(neither)]` of every ordered pair of `boxes`, `[i * n + j]`
    /// (zeros on the diagonal).
    pub fn relations(
        &self,
        boxes: &[[f64; 4]],
        image: (u32, u32),
        heights_in: &dyn Fn([f64; 4]) -> Vec<f64>,
    ) -> Result<Vec<[f32; 3]>, GnetError> {
        self.pairs
            .every_pair(boxes.len(), &|| pair_rows(boxes, image, heights_in))
    }

    /// The weights file: `depth.w1`, `depth.b1`, `depth.w2`, `depth.b2`; `meta` as one JSON entry
    /// (sorted keys: the file's sha256 must not change from one run to the next).
    pub fn to_safetensors(&self, path: &Path) -> Result<(), GnetError> {
        let m = &self.pairs;
        let t = |v: &[f32], s: &[usize]| Tensor::from_slice(v, s, &Device::Cpu);
        let tensors = [
            ("depth.w1", t(&m.w1, &[INPUTS, HIDDEN])?),
            ("depth.b1", t(&m.b1, &[HIDDEN])?),
            ("depth.w2", t(&m.w2, &[HIDDEN, 3])?),
            ("depth.b2", t(&m.b2, &[3])?),
        ];
        let meta: std::collections::HashMap<String, String> = [(
            "rnet-depth".to_string(),
            serde_json::to_string(&self.meta).unwrap_or_default(),
        )]
        .into();
        crate::train::write_tensors(path, tensors.iter().map(|(n, t)| (*n, t)), meta)
    }

    pub fn load(path: &Path) -> Result<DepthRelations, GnetError> {
        crate::train::read_file(path, DepthRelations::from_bytes)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<DepthRelations, GnetError> {
        let t = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?;
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes)
            .map_err(|e| GnetError::Invalid(e.to_string()))?;
        let meta: BTreeMap<String, String> = header
            .metadata()
            .as_ref()
            .and_then(|m| m.get("rnet-depth"))
            .map(|s| serde_json::from_str(s))
            .transpose()
            .map_err(|e| GnetError::Invalid(format!("metadata 'rnet-depth': {e}")))?
            .unwrap_or_default();
        let get = |n: &str, dims: &[usize]| -> Result<Vec<f32>, GnetError> {
            let v = t
                .get(n)
                .ok_or_else(|| GnetError::Invalid(format!("no tensor '{n}'")))?;
            if v.dims() != dims {
                return Err(GnetError::Invalid(format!(
                    "tensor '{n}' is {:?}, {dims:?} expected ({INPUTS} inputs: {} of geometry, {DEPTH_CUES} depth cues)",
                    v.dims(),
                    pairs::FEATURES
                )));
            }
            nn::flat(v)
        };
        Ok(DepthRelations {
            pairs: PairModel {
                w1: get("depth.w1", &[INPUTS, HIDDEN])?,
                b1: get("depth.b1", &[HIDDEN])?,
                w2: get("depth.w2", &[HIDDEN, 3])?,
                b2: get("depth.b2", &[3])?,
            },
            meta,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_overlap_showing_the_upper_object_is_what_the_cues_say() {
        let low = Heights {
            median: 0.75,
            top: 0.78,
        };
        let high = Heights {
            median: 0.82,
            top: 0.85,
        };
        // b lies on a: the overlap shows b's height.
        let c = depth_cues(Some(low), Some(high), Some(high));
        assert_eq!(c[2], 1.0);
        assert!((c[0] - 0.07 / DEPTH_SCALE as f32).abs() < 1e-5, "{c:?}");
        assert!(c[7] > 0.0 && c[4].abs() < 1e-6, "{c:?}");
        // Apart: no overlap cues; missing heights: nothing at all.
        assert_eq!(depth_cues(Some(low), Some(high), None)[2..], [0.0; 6]);
        assert_eq!(depth_cues(None, Some(high), Some(high)), [0.0; DEPTH_CUES]);
        // Percentiles by rank; no finite height, no cue.
        let h = Heights::of(vec![0.3, f64::NAN, 0.1, 0.2, 0.5, 0.4]).unwrap();
        assert_eq!((h.median, h.top), (0.3, 0.5));
        assert_eq!(Heights::of(vec![f64::NAN]), None);
    }

    #[test]
    fn weights_round_trip_and_bad_files_say_what_is_wrong() {
        // Two features set apart, one class each: any fit will do for the file's round trip.
        let xs: Vec<Vec<f32>> = (0..40)
            .map(|k| {
                let mut r = vec![0.0; INPUTS];
                r[pairs::FEATURES] = if k % 2 == 0 { 2.0 } else { -2.0 };
                r
            })
            .collect();
        let ys: Vec<u32> = (0..40).map(|k| if k % 2 == 0 { 0 } else { 1 }).collect();
        let meta = BTreeMap::from([("train_seed".to_string(), "2".to_string())]);
        let d = DepthRelations::fit(&xs, &ys, 1, meta).unwrap();
        let path =
            std::env::temp_dir().join(format!("rnet-depth-{}.safetensors", std::process::id()));
        d.to_safetensors(&path).unwrap();
        let back = DepthRelations::load(&path).unwrap();
        assert_eq!(back.pairs.w1, d.pairs.w1);
        assert_eq!(back.meta["train_seed"], "2");
        // Written twice, the same bytes.
        let first = std::fs::read(&path).unwrap();
        d.to_safetensors(&path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), first);
        // Every ordered pair agrees with its reverse; one box has no pairs.
        let boxes = [
            [0.0, 0.0, 10.0, 10.0],
            [5.0, 5.0, 20.0, 20.0],
            [30.0, 0.0, 40.0, 9.0],
        ];
        let r = back.relations(&boxes, (64, 48), &|_| vec![0.75]).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let (ij, ji) = (r[i * 3 + j], r[j * 3 + i]);
                assert!((ij[0] - ji[1]).abs() < 1e-6 && (ij[1] - ji[0]).abs() < 1e-6);
            }
        }
        assert_eq!(
            back.relations(&boxes[..1], (64, 48), &|_| vec![]).unwrap(),
            vec![[0.0; 3]]
        );
        // Rows of the wrong width are refused with what was expected.
        let e = DepthRelations::fit(&[vec![0.0; 3]], &[0], 1, BTreeMap::new())
            .err()
            .unwrap();
        assert!(e.to_string().contains("18 inputs"), "{e}");
        std::fs::write(&path, b"not weights").unwrap();
        assert!(DepthRelations::load(&path).is_err());
        let _ = std::fs::remove_file(&path);
    }
}
