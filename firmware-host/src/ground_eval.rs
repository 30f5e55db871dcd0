//! The lexical grounder (the G-Net stand-in) evaluated on the real scenes' referring expressions
//! (`invigorate ground eval`): NanoDet's proposals on each photo, every proposal scored against the expression, the
//! best one right when it covers the labelled object (IoU >= 0.5).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use invigorate_language::{Candidate, Expression, LexicalGrounder};
use invigorate_vision::nanodet::{labels::COCO, preprocess, Detector};
use invigorate_vision::pool::iou;
use serde::Deserialize;

#[derive(Deserialize)]
struct Labelled {
    file_name: String,
    bbox: [f64; 4],
    expr: String,
}

/// One expression's outcome.
#[derive(Clone, Debug)]
pub struct GroundResult {
    pub image: String,
    pub expr: String,
    /// Some proposal covers the labelled object (IoU >= 0.5): the most the grounder can reach.
    pub reachable: bool,
    /// The best-scoring proposal covers it.
    pub correct: bool,
    /// Its score, and the best score of a proposal that does not cover it.
    pub target_score: f64,
    pub best_other: f64,
    pub error: Option<String>,
    /// Scores of the proposals covering the labelled object (IoU >= 0.5) and of those clearly on
    /// something else (IoU < 0.3); boxes in between are neither.
    pub positive: Vec<f64>,
    pub negative: Vec<f64>,
}

/// Grounds every labelled expression under `root` (each split's grounding.json and images/).
pub fn evaluate(detector: &Detector, root: &Path) -> anyhow::Result<Vec<GroundResult>> {
    let grounder = LexicalGrounder::new(&COCO);
    let mut out = vec![];
    let mut splits: Vec<PathBuf> = std::fs::read_dir(root)
        .with_context(|| format!("reading {}", root.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("grounding.json").is_file())
        .collect();
    splits.sort();
    for split in splits {
        let path = split.join("grounding.json");
        let labelled: Vec<Labelled> = serde_json::from_str(
            &std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?,
        )
        .with_context(|| format!("parsing {}", path.display()))?;
        let mut frames = BTreeMap::new();
        for l in labelled {
            if !frames.contains_key(&l.file_name) {
                let img = preprocess::read_image(&split.join("images").join(&l.file_name))?;
                frames.insert(l.file_name.clone(), detector.detect(&img)?);
            }
            let frame = &frames[&l.file_name];
            let cands: Vec<Candidate> = frame
                .proposals
                .iter()
                .enumerate()
                .map(|(k, p)| Candidate {
                    id: k as u32 + 1,
                    bbox: p.bbox,
                    class_scores: p.class_scores.iter().map(|&v| f64::from(v)).collect(),
                    colours: p.colours.iter().map(|c| c.name.clone()).collect(),
                })
                .collect();
            let hits: Vec<bool> = cands.iter().map(|c| iou(&c.bbox, &l.bbox) >= 0.5).collect();
            let reachable = hits.iter().any(|h| *h);
            let image = format!(
                "{}/{}",
                split.file_name().unwrap_or_default().to_string_lossy(),
                l.file_name
            );
            let e = match Expression::parse(&l.expr) {
                Ok(e) => e,
                Err(e) => {
                    out.push(GroundResult {
                        image,
                        expr: l.expr,
                        reachable,
                        correct: false,
                        target_score: 0.0,
                        best_other: 0.0,
                        error: Some(e.to_string()),
                        positive: vec![],
                        negative: vec![],
                    });
                    continue;
                }
            };
            let scores = grounder.ground(&e, &cands, &[]);
            let best = scores
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.score.total_cmp(&b.1.score).then(b.0.cmp(&a.0)))
                .map(|(k, _)| k);
            let pick = |hit: bool| {
                scores
                    .iter()
                    .zip(&hits)
                    .filter(|(_, h)| **h == hit)
                    .map(|(s, _)| s.score)
                    .fold(0.0, f64::max)
            };
            out.push(GroundResult {
                image,
                expr: l.expr,
                reachable,
                correct: best.is_some_and(|k| hits[k]),
                target_score: pick(true),
                best_other: pick(false),
                error: None,
                positive: scores
                    .iter()
                    .zip(&hits)
                    .filter(|(_, h)| **h)
                    .map(|(s, _)| s.score)
                    .collect(),
                negative: scores
                    .iter()
                    .zip(&cands)
                    .filter(|(_, c)| iou(&c.bbox, &l.bbox) < 0.3)
                    .map(|(s, _)| s.score)
                    .collect(),
            });
        }
    }
    Ok(out)
}
