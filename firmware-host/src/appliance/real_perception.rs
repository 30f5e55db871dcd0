//! Perception on a real camera: the head camera's image and registered point cloud in, an
//! `Observation` out, with the same messages the simulated stand-in emits.
//!
//! O-Net is the real network (NanoDet + the object pool with re-scoring). Grounding and blocking
//! relations have no network yet: the lexical grounder (invigorate-language) and the point-cloud
//! stacking rule (invigorate_vision::stacking) stand in for G-Net and R-Net, and every output names
//! them as stand-ins. Grasp and pointing targets are the median cloud point inside each box.

use std::sync::Arc;

use image::RgbImage;
use invigorate_language::{Candidate, Expression, LexicalGrounder};
use invigorate_msg::Percept;
use invigorate_sim::perception::{Detection, Observation};
use invigorate_transport::ros1::PointCloud;
use invigorate_vision::nanodet::{labels::COCO, rescore, Detector};
use invigorate_vision::{colour, stacking, ObjectPool, Proposal};
use nalgebra::{Isometry3, Point3};

/// What the perception stand-ins are, for logs and the readiness message.
pub const STAND_INS: &str =
    "O-Net: NanoDet (real network); G-Net: lexical grounder (stand-in); R-Net: point-cloud stacking rule (stand-in)";

/// One camera frame: the colour image, the registered cloud (if one came) already in the base frame.
#[derive(Clone)]
pub struct CameraFrame {
    /// Time of validity (appliance clock) of the image.
    pub stamp_ns: u64,
    pub rgb: Arc<RgbImage>,
    pub cloud: Option<Arc<PointCloud>>,
}

/// Moves a cloud into the base frame (`camera_in_base`: the pose of the cloud's frame).
pub fn cloud_to_base(c: &PointCloud, camera_in_base: &Isometry3<f64>) -> PointCloud {
    let points = c
        .points
        .iter()
        .map(|p| {
            if p.iter().all(|v| v.is_finite()) {
                let q = camera_in_base * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                [q.x as f32, q.y as f32, q.z as f32]
            } else {
                [f32::NAN; 3]
            }
        })
        .collect();
    PointCloud {
        frame_id: "base_link".into(),
        points,
        ..c.clone()
    }
}

pub struct RealPerception {
    detector: Arc<Detector>,
    pool: ObjectPool,
    grounder: LexicalGrounder,
    expression: Expression,
}

/// A cloud registered to the image may have a lower resolution: image boxes scale to its pixels.
fn to_cloud_px(b: [f64; 4], image: (u32, u32), c: &PointCloud) -> [f64; 4] {
    let sx = c.width as f64 / image.0 as f64;
    let sy = c.height as f64 / image.1 as f64;
    [b[0] * sx, b[1] * sy, b[2] * sx, b[3] * sy]
}

impl RealPerception {
    pub fn new(detector: Arc<Detector>, expression: Expression) -> Self {
        RealPerception {
            detector,
            pool: ObjectPool::new(Default::default()),
            grounder: LexicalGrounder::new(&COCO),
            expression,
        }
    }

    /// Detect, track, relate, ground; captions for questions ("the red cup").
    pub fn observe(
        &mut self,
        f: &CameraFrame,
    ) -> anyhow::Result<(Observation, Vec<(u32, String)>)> {
        let frame = self.detector.detect(&f.rgb)?;
        let tracked: Vec<[f64; 4]> = self.pool.tracks.iter().map(|t| t.bbox).collect();
        let rescored: Vec<Vec<f64>> = rescore(&frame, &tracked)
            .into_iter()
            .map(|v| v.into_iter().map(f64::from).collect())
            .collect();
        let proposals: Vec<Proposal> = frame
            .proposals
            .iter()
            .map(|p| Proposal {
                bbox: p.bbox,
                scores: p.class_scores.iter().map(|&v| f64::from(v)).collect(),
            })
            .collect();
        let ids = self.pool.update(&proposals, Some(&rescored))?;
        let tracks: Vec<_> = ids
            .iter()
            .filter_map(|id| self.pool.tracks.iter().find(|t| t.id == *id))
            .collect();
        let size = (f.rgb.width(), f.rgb.height());
        let cloud = f.cloud.as_deref();
        let grasp: Vec<Option<[f64; 3]>> = tracks
            .iter()
            .map(|t| cloud.and_then(|c| c.box_centre(to_cloud_px(t.bbox, size, c))))
            .collect();
        let boxes: Vec<[f64; 4]> = tracks.iter().map(|t| t.bbox).collect();
        let heights: Vec<Option<f64>> = grasp.iter().map(|g| g.map(|p| p[2])).collect();
        let relations = stacking::stacked_relations(&ids, &boxes, &heights);
        let candidates: Vec<Candidate> = tracks
            .iter()
            .map(|t| Candidate {
                id: t.id,
                bbox: t.bbox,
                class_scores: t.scores.clone(),
                colours: colour::colours(&f.rgb, t.bbox, 0.1)
                    .into_iter()
                    .map(|c| c.name)
                    .collect(),
            })
            .collect();
        let grounding = self
            .grounder
            .ground(&self.expression, &candidates, &relations);
        let mut captions = vec![];
        let detections = tracks
            .iter()
            .zip(&candidates)
            .zip(&grasp)
            .map(|((t, c), g)| {
                let (k, s) = t
                    .scores
                    .iter()
                    .enumerate()
                    .fold((0, f64::MIN), |b, (k, &s)| if s > b.1 { (k, s) } else { b });
                let label = if s >= 0.3 { COCO[k] } else { "object" };
                let caption = match c.colours.first() {
                    Some(col) => format!("the {col} {label}"),
                    None => format!("the {label}"),
                };
                captions.push((t.id, caption));
                Detection {
                    track: t.id,
                    truth: None,
                    bbox: t.bbox,
                    label: label.to_string(),
                    label_score: s,
                    occlusion: 0.0,
                    grasp_point: *g,
                }
            })
            .collect();
        Ok((
            Observation {
                detections,
                percept: Percept {
                    objects: ids,
                    grounding,
                    relations,
                },
            },
            captions,
        ))
    }
}
