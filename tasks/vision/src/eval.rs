//! Detector evaluation on labelled photos (Pascal VOC XML boxes), with the protocol of
//! shared/design/nanodet/DETECTOR-EVALUATION.md: class-agnostic proposal recall at top-K (max IoU per
//! object), class-agnostic AP50, one-to-one VOC recall and AP50 per COCO class, false positives per image.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::nanodet::decode::{Detection, ObjectProposal};
use crate::nanodet::labels;
use crate::pool::iou;
use crate::VisionError;

#[derive(Clone, Debug, PartialEq)]
pub struct GtObject {
    pub label: String,
    pub bbox: [f64; 4],
}

#[derive(Clone, Debug)]
pub struct LabelledImage {
    pub path: PathBuf,
    pub objects: Vec<GtObject>,
}

/// The dataset label's COCO class: notebook -> book, ball -> sports ball, plant -> potted plant; box,
/// toy, gripper, can, turner, screwdriver have none.
pub fn coco_class(label: &str) -> Option<usize> {
    let name = match label {
        "notebook" => "book",
        "ball" => "sports ball",
        "plant" => "potted plant",
        other => other,
    };
    labels::index(name)
}

fn tag<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let open = format!("<{name}>");
    let close = format!("</{name}>");
    let a = xml.find(&open)? + open.len();
    let b = a + xml[a..].find(&close)?;
    Some(xml[a..b].trim())
}

/// Parses a VOC annotation's objects.
pub fn parse_voc(xml: &str, what: &str) -> Result<Vec<GtObject>, VisionError> {
    let mut out = Vec::new();
    for (k, chunk) in xml.split("<object>").skip(1).enumerate() {
        let bad = |m: &str| VisionError::Invalid(format!("{what}: object {k}: {m}"));
        let label = tag(chunk, "name")
            .ok_or_else(|| bad("no <name>"))?
            .to_string();
        let bb = tag(chunk, "bndbox").ok_or_else(|| bad("no <bndbox>"))?;
        let mut v = [0f64; 4];
        for (i, t) in ["xmin", "ymin", "xmax", "ymax"].iter().enumerate() {
            v[i] = tag(bb, t)
                .ok_or_else(|| bad(&format!("no <{t}>")))?
                .parse()
                .map_err(|_| bad(&format!("<{t}> is not a number")))?;
        }
        if v[2] <= v[0] || v[3] <= v[1] {
            return Err(bad(&format!("box {v:?} is empty")));
        }
        out.push(GtObject { label, bbox: v });
    }
    Ok(out)
}

/// Every `<split>/images/N.jpeg` with its `<split>/labels/N.xml` under `root`, in a stable order.
pub fn load_dataset(root: &Path) -> Result<Vec<LabelledImage>, VisionError> {
    let io = |p: &Path, e: std::io::Error| VisionError::Invalid(format!("{}: {e}", p.display()));
    let mut splits: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| io(root, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("images").is_dir() && p.join("labels").is_dir())
        .collect();
    splits.sort();
    let mut out = Vec::new();
    for s in splits {
        let mut imgs: Vec<PathBuf> = std::fs::read_dir(s.join("images"))
            .map_err(|e| io(&s, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension()
                    .map(|x| x == "jpeg" || x == "jpg" || x == "png")
                    .unwrap_or(false)
            })
            .collect();
        imgs.sort_by_key(|p| {
            let stem = p
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .to_string();
            (stem.parse::<u32>().unwrap_or(u32::MAX), stem)
        });
        for p in imgs {
            let xml = s.join("labels").join(format!(
                "{}.xml",
                p.file_stem().unwrap_or_default().to_string_lossy()
            ));
            let text = std::fs::read_to_string(&xml).map_err(|e| io(&xml, e))?;
            out.push(LabelledImage {
                objects: parse_voc(&text, &xml.display().to_string())?,
                path: p,
            });
        }
    }
    if out.is_empty() {
        return Err(VisionError::Invalid(format!(
            "{}: no <split>/images + labels folders",
            root.display()
        )));
    }
    Ok(out)
}

/// VOC all-point interpolated AP from (score, is_tp) pairs and the number of ground-truth objects.
pub fn voc_ap(mut scored: Vec<(f32, bool)>, positives: usize) -> f64 {
    if positives == 0 {
        return 0.0;
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut tp, mut fp) = (0.0, 0.0);
    let mut rec = vec![0.0];
    let mut prec = vec![0.0];
    for (_, t) in &scored {
        if *t {
            tp += 1.0;
        } else {
            fp += 1.0;
        }
        rec.push(tp / positives as f64);
        prec.push(tp / (tp + fp));
    }
    rec.push(1.0);
    prec.push(0.0);
    for i in (0..prec.len() - 1).rev() {
        prec[i] = prec[i].max(prec[i + 1]);
    }
    (1..rec.len())
        .map(|i| (rec[i] - rec[i - 1]) * prec[i])
        .sum()
}

/// One-to-one VOC matching of scored boxes against objects, highest score first: a box is a true positive
/// when its best-overlapping object (IoU >= `thr`) is not yet taken. Items are (image, box, score).
pub fn match_voc(
    dets: &[(usize, [f64; 4], f32)],
    gts: &[(usize, [f64; 4])],
    thr: f64,
) -> Vec<(f32, bool)> {
    let tp = match_voc_flags(dets, gts, thr);
    let mut order: Vec<usize> = (0..dets.len()).collect();
    order.sort_by(|&a, &b| dets[b].2.total_cmp(&dets[a].2).then(a.cmp(&b)));
    order.into_iter().map(|i| (dets[i].2, tp[i])).collect()
}

/// The same matching, as one true-positive flag per box in the given order.
pub fn match_voc_flags(
    dets: &[(usize, [f64; 4], f32)],
    gts: &[(usize, [f64; 4])],
    thr: f64,
) -> Vec<bool> {
    let mut order: Vec<usize> = (0..dets.len()).collect();
    order.sort_by(|&a, &b| dets[b].2.total_cmp(&dets[a].2).then(a.cmp(&b)));
    let mut taken = vec![false; gts.len()];
    let mut tp = vec![false; dets.len()];
    for i in order {
        let (img, b, _) = dets[i];
        let best = gts
            .iter()
            .enumerate()
            .filter(|(_, g)| g.0 == img)
            .map(|(j, g)| (iou(&b, &g.1), j))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((o, j)) = best {
            if o >= thr && !taken[j] {
                taken[j] = true;
                tp[i] = true;
            }
        }
    }
    tp
}

/// What the detector produced for one image (`proposals` ranked, at least the largest K asked for).
pub struct ImageResult {
    pub proposals: Vec<ObjectProposal>,
    pub detections: Vec<Detection>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ClassAp {
    pub class: String,
    pub objects: usize,
    pub ap50: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub images: usize,
    pub objects: usize,
    pub coco_objects: usize,
    /// Class-agnostic recall at IoU 0.5 for K = 10, 20, 100: all, COCO-class, non-COCO objects.
    pub recall_at: Vec<(usize, f64, f64, f64)>,
    pub agnostic_ap50: f64,
    /// One-to-one recall of the COCO-class objects with the correct class (the whole class-aware list).
    pub class_recall: f64,
    pub per_class: Vec<ClassAp>,
    pub map50: f64,
    /// Class-aware detections with score >= 0.3 that are a wrong class, a duplicate or background.
    pub fp_per_image_03: f64,
    /// Of those, per image: on an object without a COCO class (IoU >= 0.5: a confident wrong name), on a
    /// COCO-class object (wrong class or duplicate), on no labelled object (background).
    pub fp_split_03: [f64; 3],
}

/// `results[i]` is the detector's output on `data[i]`.
pub fn evaluate(data: &[LabelledImage], results: &[ImageResult]) -> Report {
    assert_eq!(
        data.len(),
        results.len(),
        "one detector result per labelled image"
    );
    let ks = [10usize, 20, 100];
    let all: Vec<(usize, &GtObject)> = data
        .iter()
        .enumerate()
        .flat_map(|(i, d)| d.objects.iter().map(move |o| (i, o)))
        .collect();
    let recall_at = ks
        .iter()
        .map(|&k| {
            let hit = |g: &(usize, &GtObject)| {
                results[g.0]
                    .proposals
                    .iter()
                    .take(k)
                    .any(|p| iou(&p.bbox, &g.1.bbox) >= 0.5)
            };
            let frac = |sel: &dyn Fn(&GtObject) -> bool| {
                let s: Vec<_> = all.iter().filter(|g| sel(g.1)).collect();
                s.iter().filter(|g| hit(g)).count() as f64 / s.len().max(1) as f64
            };
            (
                k,
                frac(&|_| true),
                frac(&|g| coco_class(&g.label).is_some()),
                frac(&|g| coco_class(&g.label).is_none()),
            )
        })
        .collect();
    let gts_all: Vec<(usize, [f64; 4])> = all.iter().map(|g| (g.0, g.1.bbox)).collect();
    let props: Vec<(usize, [f64; 4], f32)> = results
        .iter()
        .enumerate()
        .flat_map(|(i, r)| {
            r.proposals
                .iter()
                .take(100)
                .map(move |p| (i, p.bbox, p.score))
        })
        .collect();
    let agnostic_ap50 = voc_ap(match_voc(&props, &gts_all, 0.5), gts_all.len());
    let mut classes: Vec<usize> = all.iter().filter_map(|g| coco_class(&g.1.label)).collect();
    classes.sort_unstable();
    classes.dedup();
    let mut per_class = Vec::new();
    let mut tps = 0usize;
    let mut fp03 = 0usize;
    let mut fp_split = [0usize; 3];
    let coco_objects = all
        .iter()
        .filter(|g| coco_class(&g.1.label).is_some())
        .count();
    for c in 0..labels::COCO.len() {
        let gts: Vec<(usize, [f64; 4])> = all
            .iter()
            .filter(|g| coco_class(&g.1.label) == Some(c))
            .map(|g| (g.0, g.1.bbox))
            .collect();
        let dets: Vec<(usize, [f64; 4], f32)> = results
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                r.detections
                    .iter()
                    .filter(|d| d.class == c)
                    .map(move |d| (i, d.bbox, d.score))
            })
            .collect();
        let flags = match_voc_flags(&dets, &gts, 0.5);
        for (d, _) in dets
            .iter()
            .zip(&flags)
            .filter(|(d, tp)| !**tp && d.2 >= 0.3)
        {
            let best = all
                .iter()
                .filter(|g| g.0 == d.0)
                .map(|g| (iou(&d.1, &g.1.bbox), coco_class(&g.1.label).is_some()))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            let kind = match best {
                Some((o, false)) if o >= 0.5 => 0,
                Some((o, true)) if o >= 0.5 => 1,
                _ => 2,
            };
            fp_split[kind] += 1;
        }
        let m = match_voc(&dets, &gts, 0.5);
        tps += m.iter().filter(|x| x.1).count();
        fp03 += m.iter().filter(|x| !x.1 && x.0 >= 0.3).count();
        if classes.contains(&c) {
            per_class.push(ClassAp {
                class: labels::COCO[c].into(),
                objects: gts.len(),
                ap50: voc_ap(m, gts.len()),
            });
        }
    }
    let map50 = per_class.iter().map(|c| c.ap50).sum::<f64>() / per_class.len().max(1) as f64;
    Report {
        images: data.len(),
        objects: all.len(),
        coco_objects,
        recall_at,
        agnostic_ap50,
        class_recall: tps as f64 / coco_objects.max(1) as f64,
        per_class,
        map50,
        fp_per_image_03: fp03 as f64 / data.len().max(1) as f64,
        fp_split_03: fp_split.map(|n| n as f64 / data.len().max(1) as f64),
    }
}

/// Colour words of the `"<colour> <noun>"` expressions in `<root>/nus_single/grounding.json` against the
/// colour names of the labelled box. None when the file is absent.
pub fn colour_accuracy(root: &Path) -> Result<Option<ColourReport>, VisionError> {
    let p = root.join("nus_single/grounding.json");
    let Ok(text) = std::fs::read_to_string(&p) else {
        return Ok(None);
    };
    let items: Vec<serde_json::Value> = serde_json::from_str(&text)
        .map_err(|e| VisionError::Invalid(format!("{}: {e}", p.display())))?;
    let mut r = ColourReport::default();
    for it in items {
        let expr = it["expr"].as_str().unwrap_or("");
        let words: Vec<&str> = expr.split_whitespace().filter(|w| *w != "the").collect();
        // Only "<colour> <noun>" names the object's own colour ("cup under the white mouse" does not).
        let Some(word) = words
            .first()
            .filter(|w| words.len() == 2 && crate::colour::NAMES.contains(w))
        else {
            continue;
        };
        let file = it["file_name"].as_str().unwrap_or("");
        let b: Vec<f64> = it["bbox"]
            .as_array()
            .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
            .unwrap_or_default();
        if b.len() != 4 {
            return Err(VisionError::Invalid(format!(
                "{}: {expr:?}: bbox is not 4 numbers",
                p.display()
            )));
        }
        let img =
            crate::nanodet::preprocess::read_image(&root.join("nus_single/images").join(file))?;
        let c = crate::colour::colours(&img, [b[0], b[1], b[2], b[3]], 0.0);
        r.expressions += 1;
        r.first += usize::from(c.first().map(|c| c.name == *word).unwrap_or(false));
        if c.iter().take(2).any(|c| c.name == *word) {
            r.first_two += 1;
        } else {
            r.misses.push((
                format!("{file}: {expr}"),
                c.iter().take(3).map(|c| c.name.clone()).collect(),
            ));
        }
    }
    Ok(Some(r))
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct ColourReport {
    pub expressions: usize,
    /// The first colour name is the expression's colour word.
    pub first: usize,
    /// One of the first two is.
    pub first_two: usize,
    /// Expressions missed by the first two names, with the names given.
    pub misses: Vec<(String, Vec<String>)>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voc_ap_of_a_known_ranking() {
        // Ranking T F T with 3 objects: recall 1/3 at precision 1, 2/3 at 2/3 -> AP = 1/3 + 1/3 * 2/3.
        let ap = voc_ap(vec![(0.9, true), (0.8, false), (0.7, true)], 3);
        assert!((ap - (1.0 / 3.0 + 2.0 / 9.0)).abs() < 1e-12, "{ap}");
        assert_eq!(voc_ap(vec![], 2), 0.0);
    }

    #[test]
    fn a_duplicate_is_a_false_positive() {
        let gts = vec![(0, [0.0, 0.0, 10.0, 10.0])];
        let dets = vec![
            (0, [0.0, 0.0, 10.0, 10.0], 0.9),
            (0, [0.5, 0.0, 10.0, 10.0], 0.8),
            (1, [0.0, 0.0, 10.0, 10.0], 0.95),
        ];
        let m = match_voc(&dets, &gts, 0.5);
        assert_eq!(m, vec![(0.95, false), (0.9, true), (0.8, false)]);
    }

    #[test]
    fn voc_xml_parses_and_bad_boxes_are_named() {
        let xml = "<annotation><object><name>cup</name><bndbox><xmin>1</xmin><ymin>2</ymin><xmax>30</xmax><ymax>40</ymax></bndbox></object></annotation>";
        assert_eq!(
            parse_voc(xml, "a.xml").unwrap(),
            vec![GtObject {
                label: "cup".into(),
                bbox: [1.0, 2.0, 30.0, 40.0]
            }]
        );
        let bad = xml.replace("<xmax>30</xmax>", "<xmax>x</xmax>");
        assert!(parse_voc(&bad, "a.xml")
            .unwrap_err()
            .to_string()
            .contains("a.xml: object 0: <xmax>"));
        assert_eq!(coco_class("notebook"), labels::index("book"));
        assert_eq!(coco_class("box"), None);
    }
}
