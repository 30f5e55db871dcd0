//! The labelled real scenes as the networks train on them: every photo's labelled objects and the
//! detector's proposals with their features, what lies on what (obr.json), and the people's referring
//! expressions (grounding.json).

use std::path::{Path, PathBuf};

use image::RgbImage;
use invigorate_vision::efficientnet::{CropSettings, EfficientNetLite0};
use invigorate_vision::eval::load_dataset;
use invigorate_vision::nanodet::{preprocess, Detector, Frame};
use serde::Deserialize;

use crate::features::{box_features, encode_appearance, BoxFeatures};
use crate::GnetError;

/// How object i stands to object j.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rel {
    /// i lies on j.
    On,
    /// i lies under j (j lies on i).
    Under,
    None,
}

#[derive(Clone, Debug)]
pub struct Object {
    pub class: String,
    pub feat: BoxFeatures,
}

#[derive(Clone, Debug)]
pub struct Proposal {
    /// The detector's best class score.
    pub score: f32,
    pub feat: BoxFeatures,
}

#[derive(Clone, Debug)]
pub struct Scene {
    /// `split/file`, e.g. `nus_single/5.jpeg`; a mirrored copy has the same name (leaving a photo
    /// out leaves out its copy too).
    pub name: String,
    /// The photo's file.
    pub path: PathBuf,
    /// The photo mirrored left to right (training augmentation; "left" and "right" swap in what was said).
    pub mirrored: bool,
    pub size: (u32, u32),
    pub objects: Vec<Object>,
    pub proposals: Vec<Proposal>,
    /// `relations[i][j]` for the labelled objects, where obr.json has the photo.
    pub relations: Option<Vec<Vec<Rel>>>,
    /// What people said, with the object they meant (index into `objects`).
    pub expressions: Vec<(String, usize)>,
}

impl Object {
    /// A labelled object known by its box and its colour shares alone (a scripted table).
    pub fn boxed(class: &str, bbox: [f64; 4], colour: [f32; crate::features::COLOURS]) -> Object {
        Object {
            class: class.into(),
            feat: BoxFeatures {
                bbox,
                region: vec![],
                coco: vec![],
                colour,
                geometry: [0.0; crate::features::GEOMETRY],
                appearance: vec![],
            },
        }
    }
}

impl Scene {
    /// The labelled objects lying on `target`, and on those, and so on (obr.json: `i` on `j`).
    pub fn lying_on(&self, target: usize) -> Vec<usize> {
        self.stacked(target, |rel, t, i| rel[i][t] == Rel::On)
    }

    /// Every object reached from `start` through `edge(rel, from, to)`, sorted, `start` left out.
    pub fn stacked(
        &self,
        start: usize,
        edge: impl Fn(&[Vec<Rel>], usize, usize) -> bool,
    ) -> Vec<usize> {
        let Some(rel) = &self.relations else {
            return vec![];
        };
        let mut found: Vec<usize> = vec![];
        let mut frontier = vec![start];
        while let Some(t) = frontier.pop() {
            for i in 0..rel.len() {
                if i != start && !found.contains(&i) && edge(rel, t, i) {
                    found.push(i);
                    frontier.push(i);
                }
            }
        }
        found.sort();
        found
    }

    /// A 640 x 480 photo's labels alone (no proposals, nothing said), where `(i, j)` in `on` says
    /// object i lies on object j.
    pub fn labelled(objects: Vec<Object>, on: &[(usize, usize)]) -> Scene {
        let n = objects.len();
        let mut rel = vec![vec![Rel::None; n]; n];
        for &(i, j) in on {
            rel[i][j] = Rel::On;
            rel[j][i] = Rel::Under;
        }
        Scene {
            name: "t/1.jpeg".into(),
            path: "t/images/1.jpeg".into(),
            mirrored: false,
            size: (640, 480),
            objects,
            proposals: vec![],
            relations: Some(rel),
            expressions: vec![],
        }
    }
}

#[derive(Deserialize)]
struct Grounding {
    file_name: String,
    bbox: [f64; 4],
    expr: String,
}

#[derive(Deserialize)]
struct Obr {
    file_name: String,
    bbox: Vec<[f64; 4]>,
    rel_mat: Vec<Vec<u8>>,
}

/// The labelled object a box from another file means (they differ by a pixel or so): the nearest by
/// corner distance, refused past 12 px.
fn nearest(objects: &[Object], b: [f64; 4], what: &str) -> Result<usize, GnetError> {
    let d = |o: &Object| {
        (0..4)
            .map(|k| (o.feat.bbox[k] - b[k]).abs())
            .fold(0.0, f64::max)
    };
    let (i, dist) = objects
        .iter()
        .enumerate()
        .map(|(i, o)| (i, d(o)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| GnetError::Invalid(format!("{what}: the photo has no labelled objects")))?;
    if dist > 12.0 {
        return Err(GnetError::Invalid(format!(
            "{what}: box {b:?} matches no labelled object"
        )));
    }
    Ok(i)
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Option<T>, GnetError> {
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| GnetError::Invalid(format!("{}: {e}", path.display())))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| GnetError::Invalid(format!("{}: {e}", path.display())))
}

fn mirror_box(b: [f64; 4], w: u32) -> [f64; 4] {
    let w = w as f64;
    [w - b[2], b[1], w - b[0], b[3]]
}

/// "left" and "right" swapped, for what was said about a mirrored photo.
pub fn mirror_words(text: &str) -> String {
    text.split(' ')
        .map(|w| match w {
            "left" => "right",
            "right" => "left",
            "leftmost" => "rightmost",
            "rightmost" => "leftmost",
            other => other,
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Every photo under `root` (the real-scenes layout: `<split>/images`, `labels`, optional `obr.json`
/// and `grounding.json`), with the detector run once on each; with `mirrored`, each photo's mirror
/// image follows it.
pub fn load(detector: &Detector, root: &Path, mirrored: bool) -> Result<Vec<Scene>, GnetError> {
    load_with(detector, root, mirrored, |_, _, _| Ok(()))
}

/// `load`, with `each` shown every scene together with the detector's frame and the image it was
/// built from (what a network needs beyond the boxes' own features: regions between boxes).
pub fn load_with(
    detector: &Detector,
    root: &Path,
    mirrored: bool,
    each: impl FnMut(&Frame, &RgbImage, &Scene) -> Result<(), GnetError>,
) -> Result<Vec<Scene>, GnetError> {
    load_encoded(detector, None, root, mirrored, each)
}

/// `load_with`, every labelled box and proposal also encoded by the ImageNet crop encoder where one
/// is given (`BoxFeatures::appearance`).
pub fn load_encoded(
    detector: &Detector,
    encoder: Option<(&EfficientNetLite0, &CropSettings)>,
    root: &Path,
    mirrored: bool,
    mut each: impl FnMut(&Frame, &RgbImage, &Scene) -> Result<(), GnetError>,
) -> Result<Vec<Scene>, GnetError> {
    let images = load_dataset(root).map_err(|e| GnetError::Invalid(e.to_string()))?;
    let mut scenes = vec![];
    type SideFiles = (Option<Vec<Obr>>, Option<Vec<Grounding>>);
    let mut side: std::collections::BTreeMap<PathBuf, SideFiles> = Default::default();
    for li in images {
        let split = li
            .path
            .parent()
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let file = li
            .path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        let name = format!(
            "{}/{file}",
            split.file_name().unwrap_or_default().to_string_lossy()
        );
        if !side.contains_key(&split) {
            let obr = read_json::<Vec<Obr>>(&split.join("obr.json"))?;
            let gr = read_json::<Vec<Grounding>>(&split.join("grounding.json"))?;
            side.insert(split.clone(), (obr, gr));
        }
        let (obr, gr) = &side[&split];
        let photo =
            preprocess::read_image(&li.path).map_err(|e| GnetError::Invalid(e.to_string()))?;
        for mirror in [false, true].into_iter().take(1 + usize::from(mirrored)) {
            let img = if mirror {
                image::imageops::flip_horizontal(&photo)
            } else {
                photo.clone()
            };
            let w = img.width();
            let flip = |b: [f64; 4]| if mirror { mirror_box(b, w) } else { b };
            let frame = detector
                .detect(&img)
                .map_err(|e| GnetError::Invalid(format!("{name}: {e}")))?;
            let boxes: Vec<[f64; 4]> = li.objects.iter().map(|o| flip(o.bbox)).collect();
            let mut objects: Vec<Object> = li
                .objects
                .iter()
                .zip(box_features(&frame, &img, &boxes)?)
                .map(|(o, feat)| Object {
                    class: o.label.clone(),
                    feat,
                })
                .collect();
            let pboxes: Vec<[f64; 4]> = frame.proposals.iter().map(|p| p.bbox).collect();
            let mut proposals: Vec<Proposal> = frame
                .proposals
                .iter()
                .zip(box_features(&frame, &img, &pboxes)?)
                .map(|(p, feat)| Proposal {
                    score: p.score,
                    feat,
                })
                .collect();
            if let Some((net, settings)) = encoder {
                let what = |e: GnetError| GnetError::Invalid(format!("{name}: {e}"));
                let feats = objects.iter_mut().map(|o| &mut o.feat);
                let feats = feats.chain(proposals.iter_mut().map(|p| &mut p.feat));
                encode_appearance(net, settings, &img, feats).map_err(what)?;
            }
            let relations = match obr
                .as_ref()
                .and_then(|o| o.iter().find(|e| e.file_name == file))
            {
                None => None,
                Some(e) => {
                    let what = format!("{}/obr.json {file}", split.display());
                    let idx: Vec<usize> = e
                        .bbox
                        .iter()
                        .map(|&b| nearest(&objects, flip(b), &what))
                        .collect::<Result<_, _>>()?;
                    let mut rel = vec![vec![Rel::None; objects.len()]; objects.len()];
                    for (a, row) in e.rel_mat.iter().enumerate() {
                        for (b, &r) in row.iter().enumerate() {
                            if a == b {
                                continue;
                            }
                            let (i, j) = (
                                *idx.get(a).ok_or_else(|| {
                                    GnetError::Invalid(format!("{what}: rel_mat larger than bbox"))
                                })?,
                                *idx.get(b).ok_or_else(|| {
                                    GnetError::Invalid(format!("{what}: rel_mat larger than bbox"))
                                })?,
                            );
                            // VMRN's encoding: 1 = i is the parent (under j), 2 = the child (on j), 3 = none.
                            rel[i][j] = match r {
                                1 => Rel::Under,
                                2 => Rel::On,
                                3 => Rel::None,
                                v => {
                                    return Err(GnetError::Invalid(format!(
                                        "{what}: relation {v} (1, 2 or 3)"
                                    )))
                                }
                            };
                        }
                    }
                    Some(rel)
                }
            };
            let mut expressions = vec![];
            for g in gr.iter().flatten().filter(|g| g.file_name == file) {
                let what = format!("{}/grounding.json {file} \"{}\"", split.display(), g.expr);
                let said = if mirror {
                    mirror_words(&g.expr)
                } else {
                    g.expr.clone()
                };
                expressions.push((said, nearest(&objects, flip(g.bbox), &what)?));
            }
            let scene = Scene {
                name: name.clone(),
                path: li.path.clone(),
                mirrored: mirror,
                size: (img.width(), img.height()),
                objects,
                proposals,
                relations,
                expressions,
            };
            each(&frame, &img, &scene)?;
            scenes.push(scene);
        }
    }
    Ok(scenes)
}
