//! The labelled real scenes as the networks train on them: every photo's labelled objects and the
//! detector's proposals with their features, what lies on what (obr.json), and the people's referring
//! expressions (grounding.json).

use std::path::{Path, PathBuf};

use image::RgbImage;
use invigorate_vision::efficientnet::{CropSettings, EfficientNetLite0};
use invigorate_vision::eval::load_dataset;
use invigorate_vision::nanodet::{preprocess, Detector, Frame};
use serde::{Deserialize, Serialize};

use crate::features::{box_features, encode_appearance, BoxFeatures};
use crate::GnetError;

/// How object i stands to object j.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Rel {
    /// i lies on j.
    On,
    /// i lies under j (j lies on i).
    Under,
    None,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Object {
    pub class: String,
    pub feat: BoxFeatures,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Proposal {
    /// The detector's best class score.
    pub score: f32,
    pub feat: BoxFeatures,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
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
    /// A composed scene's photos (`compose`): leaving one of them out leaves the scene out. Empty
    /// for a photo or its mirror image, which are built from their own photo alone.
    #[serde(default)]
    pub sources: Vec<String>,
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
    /// The photos this scene holds pixels of: its own, or a composed scene's sources.
    pub fn built_from(&self) -> Vec<&str> {
        if self.sources.is_empty() {
            vec![self.name.as_str()]
        } else {
            self.sources.iter().map(String::as_str).collect()
        }
    }

    /// A composed scene (`compose`): never tested on, and its proposals are only those covering its
    /// objects (no background), so the objectness and the pair model leave it out.
    pub fn is_composed(&self) -> bool {
        !self.sources.is_empty()
    }

    /// A photo of its own to test on: not a mirror image, not composed.
    pub fn is_photo(&self) -> bool {
        !self.mirrored && !self.is_composed()
    }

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
        let rel = relations_of(objects.len(), on);
        Scene {
            name: "t/1.jpeg".into(),
            path: "t/images/1.jpeg".into(),
            mirrored: false,
            size: (640, 480),
            objects,
            proposals: vec![],
            relations: Some(rel),
            expressions: vec![],
            sources: vec![],
        }
    }
}

/// `relations[i][j]` of `n` objects where `(i, j)` in `on` says object i lies on object j.
fn relations_of(n: usize, on: &[(usize, usize)]) -> Vec<Vec<Rel>> {
    let mut rel = vec![vec![Rel::None; n]; n];
    for &(i, j) in on {
        rel[i][j] = Rel::On;
        rel[j][i] = Rel::Under;
    }
    rel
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
                sources: vec![],
            };
            each(&frame, &img, &scene)?;
            scenes.push(scene);
        }
    }
    Ok(scenes)
}

/// A scene's photo with its labels, to compose scenes from (`compose::Photo`).
pub fn photo_of(s: &Scene) -> Result<crate::compose::Photo, GnetError> {
    let img = preprocess::read_image(&s.path).map_err(|e| GnetError::Invalid(e.to_string()))?;
    let image = if s.mirrored {
        image::imageops::flip_horizontal(&img)
    } else {
        img
    };
    let mut on = vec![];
    if let Some(rel) = &s.relations {
        for (i, row) in rel.iter().enumerate() {
            for (j, r) in row.iter().enumerate() {
                if *r == Rel::On {
                    on.push((i, j));
                }
            }
        }
    }
    Ok(crate::compose::Photo {
        name: s.name.clone(),
        image,
        objects: s
            .objects
            .iter()
            .map(|o| (o.class.clone(), o.feat.bbox))
            .collect(),
        on,
    })
}

/// Scenes `0..count` of the composed series `seed` (`compose::compose`) from `photos`, each seen by
/// the detector like a photo: its labelled boxes' features and, for each box, the proposal covering
/// it best (IoU >= 0.5), all encoded where an encoder is given. No background proposals: a scene
/// teaches what its objects look like, not what the table looks like (the photos do).
pub fn composed_scenes(
    detector: &Detector,
    encoder: Option<(&EfficientNetLite0, &CropSettings)>,
    photos: &[crate::compose::Photo],
    count: usize,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> Result<Vec<Scene>, GnetError> {
    let mut out = Vec::with_capacity(count);
    for index in 0..count {
        let c = crate::compose::compose(photos, seed, index as u64)?;
        let name = format!("composed/{seed}-{index}");
        let what = |e: GnetError| GnetError::Invalid(format!("{name}: {e}"));
        let frame = detector
            .detect(&c.image)
            .map_err(|e| GnetError::Invalid(format!("{name}: {e}")))?;
        let boxes: Vec<[f64; 4]> = c.objects.iter().map(|o| o.1).collect();
        let mut objects: Vec<Object> = c
            .objects
            .iter()
            .zip(box_features(&frame, &c.image, &boxes).map_err(what)?)
            .map(|((class, _), feat)| Object {
                class: class.clone(),
                feat,
            })
            .collect();
        let mut best: Vec<usize> = boxes
            .iter()
            .filter_map(|b| {
                frame
                    .proposals
                    .iter()
                    .enumerate()
                    .map(|(k, p)| (k, invigorate_vision::pool::iou(&p.bbox, b)))
                    .filter(|p| p.1 >= 0.5)
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|p| p.0)
            })
            .collect();
        best.sort();
        best.dedup();
        let pboxes: Vec<[f64; 4]> = best.iter().map(|&k| frame.proposals[k].bbox).collect();
        let mut proposals: Vec<Proposal> = best
            .iter()
            .zip(box_features(&frame, &c.image, &pboxes).map_err(what)?)
            .map(|(&k, feat)| Proposal {
                score: frame.proposals[k].score,
                feat,
            })
            .collect();
        if let Some((net, settings)) = encoder {
            let feats = objects.iter_mut().map(|o| &mut o.feat);
            let feats = feats.chain(proposals.iter_mut().map(|p| &mut p.feat));
            encode_appearance(net, settings, &c.image, feats).map_err(what)?;
        }
        let rel = relations_of(objects.len(), &c.on);
        out.push(Scene {
            name,
            path: PathBuf::new(),
            mirrored: false,
            size: c.image.dimensions(),
            objects,
            proposals,
            relations: Some(rel),
            expressions: vec![],
            sources: c.sources,
        });
        progress(index);
    }
    Ok(out)
}

/// Every `(scene, expression, labelled class)` of the label-only layout under `root` (each
/// `<split>/grounding.json`, its box matched to the nearest `labels/<stem>.xml` box, refused past
/// 12 px): people's words without the photos.
pub fn label_only_expressions(root: &Path) -> Result<Vec<(String, String, String)>, GnetError> {
    let io = |p: &Path, e: std::io::Error| GnetError::Invalid(format!("{}: {e}", p.display()));
    let mut splits: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| io(root, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("grounding.json").is_file() && p.join("labels").is_dir())
        .collect();
    splits.sort();
    if splits.is_empty() {
        return Err(GnetError::Invalid(format!(
            "{}: no <split>/grounding.json + labels folders",
            root.display()
        )));
    }
    let mut out = vec![];
    for split in splits {
        let path = split.join("grounding.json");
        let said: Vec<Grounding> = read_json(&path)?.unwrap_or_default();
        for g in said {
            let stem = g
                .file_name
                .rsplit_once('.')
                .map_or(g.file_name.as_str(), |s| s.0);
            let xml = split.join("labels").join(format!("{stem}.xml"));
            let text = std::fs::read_to_string(&xml).map_err(|e| io(&xml, e))?;
            let objects = invigorate_vision::eval::parse_voc(&text, &xml.display().to_string())
                .map_err(|e| GnetError::Invalid(e.to_string()))?;
            let boxed: Vec<Object> = objects
                .iter()
                .map(|o| Object::boxed(&o.label, o.bbox, [0.0; crate::features::COLOURS]))
                .collect();
            let what = format!("{} \"{}\"", path.display(), g.expr);
            let k = nearest(&boxed, g.bbox, &what)?;
            let scene = format!(
                "{}/{}",
                split.file_name().unwrap_or_default().to_string_lossy(),
                g.file_name
            );
            out.push((scene, g.expr, objects[k].label.clone()));
        }
    }
    Ok(out)
}
