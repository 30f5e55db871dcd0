//! O-Net's object pool: proposals of each step matched to the tracked objects by the Hungarian method
//! with the paper's cost `a1 (1 - IoU) + a2 (1 - cos(class scores))` (a1 = 0.6, a2 = 0.4, a match
//! accepted below 0.5), so track ids stay stable across steps; class scores are averaged over time.

use invigorate_msg::ObjectId;
use serde::{Deserialize, Serialize};

use crate::assignment::assign;
use crate::VisionError;

/// One detector proposal: an image box and its class-score distribution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    /// `[x1, y1, x2, y2]` in pixels.
    pub bbox: [f64; 4],
    pub scores: Vec<f64>,
}

impl From<&crate::nanodet::decode::ObjectProposal> for Proposal {
    fn from(p: &crate::nanodet::decode::ObjectProposal) -> Self {
        Proposal {
            bbox: p.bbox,
            scores: p.class_scores.iter().map(|&v| f64::from(v)).collect(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Track {
    pub id: ObjectId,
    pub bbox: [f64; 4],
    /// Mean of every class-score vector seen for this object (proposals and re-scorings).
    pub scores: Vec<f64>,
    pub observations: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoolConfig {
    pub iou_weight: f64,
    pub class_weight: f64,
    pub accept_below: f64,
}

impl Default for PoolConfig {
    fn default() -> Self {
        PoolConfig {
            iou_weight: 0.6,
            class_weight: 0.4,
            accept_below: 0.5,
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectPool {
    pub cfg: PoolConfig,
    pub tracks: Vec<Track>,
    next_id: ObjectId,
}

pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let area = |r: &[f64; 4]| (r[2] - r[0]) * (r[3] - r[1]);
    let union = area(a) + area(b) - inter;
    if union <= 0.0 {
        0.0
    } else {
        inter / union
    }
}

pub fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot / (na * nb)
    }
}

fn check(p: &Proposal, k: usize, classes: Option<usize>) -> Result<(), VisionError> {
    let b = p.bbox;
    if b.iter().any(|v| !v.is_finite()) || b[2] <= b[0] || b[3] <= b[1] {
        return Err(VisionError::Invalid(format!(
            "proposals[{k}].bbox: {b:?} is not a box with x2 > x1 and y2 > y1"
        )));
    }
    if p.scores.iter().any(|s| !s.is_finite() || *s < 0.0) {
        return Err(VisionError::Invalid(format!(
            "proposals[{k}].scores: a score is negative or not finite"
        )));
    }
    if let Some(n) = classes.filter(|n| *n != p.scores.len()) {
        return Err(VisionError::Invalid(format!(
            "proposals[{k}].scores: {} classes, the pool tracks {n}",
            p.scores.len()
        )));
    }
    Ok(())
}

impl ObjectPool {
    pub fn new(cfg: PoolConfig) -> Self {
        Self::starting_at(cfg, 1)
    }

    /// A pool whose first track id is `first`: a restarted tracker must not reuse the ids the planner
    /// already knows.
    pub fn starting_at(cfg: PoolConfig, first: ObjectId) -> Self {
        ObjectPool {
            cfg,
            tracks: vec![],
            next_id: first.max(1),
        }
    }

    /// The id the next new track gets.
    pub fn next_id(&self) -> ObjectId {
        self.next_id
    }

    fn classes(&self) -> Option<usize> {
        self.tracks.first().map(|t| t.scores.len())
    }

    /// One step. `rescored`, if given, holds the detector's class scores for each current track's box
    /// in the new image (in track order); they are averaged in before matching. Returns the track id
    /// of every proposal. Tracks that match no proposal leave the pool. Bad input changes nothing.
    pub fn update(
        &mut self,
        proposals: &[Proposal],
        rescored: Option<&[Vec<f64>]>,
    ) -> Result<Vec<ObjectId>, VisionError> {
        let classes = self.classes().or(proposals.first().map(|p| p.scores.len()));
        for (k, p) in proposals.iter().enumerate() {
            check(p, k, classes)?;
        }
        if let Some(r) = rescored {
            if r.len() != self.tracks.len() {
                return Err(VisionError::Invalid(format!(
                    "rescored: {} score vectors for {} tracks",
                    r.len(),
                    self.tracks.len()
                )));
            }
            if let Some(k) = r
                .iter()
                .position(|s| Some(s.len()) != classes || s.iter().any(|v| !v.is_finite()))
            {
                return Err(VisionError::Invalid(format!(
                    "rescored[{k}]: wrong class count or not finite"
                )));
            }
        }
        let mut tracks = self.tracks.clone();
        if let Some(r) = rescored {
            for (t, s) in tracks.iter_mut().zip(r) {
                average_in(t, s);
            }
        }
        let (n, m) = (tracks.len(), proposals.len());
        let mut cost = vec![0.0; n * m];
        for (i, t) in tracks.iter().enumerate() {
            for (j, p) in proposals.iter().enumerate() {
                cost[i * m + j] = self.cfg.iou_weight * (1.0 - iou(&t.bbox, &p.bbox))
                    + self.cfg.class_weight * (1.0 - cosine(&t.scores, &p.scores));
            }
        }
        let mut ids = vec![0; m];
        let mut kept = vec![];
        for (i, j) in assign(&cost, n, m)? {
            if cost[i * m + j] < self.cfg.accept_below {
                let mut t = tracks[i].clone();
                t.bbox = proposals[j].bbox;
                average_in(&mut t, &proposals[j].scores);
                ids[j] = t.id;
                kept.push(t);
            }
        }
        for (j, p) in proposals.iter().enumerate() {
            if ids[j] == 0 {
                let id = self.next_id;
                self.next_id += 1;
                ids[j] = id;
                kept.push(Track {
                    id,
                    bbox: p.bbox,
                    scores: p.scores.clone(),
                    observations: 1,
                });
            }
        }
        kept.sort_by_key(|t| t.id);
        self.tracks = kept;
        Ok(ids)
    }

    /// A grasped object leaves the pool.
    pub fn remove(&mut self, id: ObjectId) {
        self.tracks.retain(|t| t.id != id);
    }
}

fn average_in(t: &mut Track, s: &[f64]) {
    let n = t.observations as f64;
    for (a, b) in t.scores.iter_mut().zip(s) {
        *a = (*a * n + b) / (n + 1.0);
    }
    t.observations += 1;
}
