//! How good Q-Net's captions are, on the labelled boxes of each photo: every labelled object gets a
//! caption from the critic (G-Net trained without the photo, or given weights), and an independent
//! listener, the lexical grounder with the photo's true relations (obr.json), says which object it
//! takes the caption to mean. A caption resolves when the listener's best is the right object and no
//! other ties it. The plain caption (colour and best noun, no critic) is scored the same way, and
//! both against what people said about the same objects (CIDEr-D).

use invigorate_language::cider::{cider_d, tokenize};
use invigorate_language::{Candidate, Expression, LexicalGrounder};
use invigorate_msg::RelationScore;
use invigorate_vision::nanodet::labels::COCO;
use serde::Serialize;

use crate::caption::captions;
use crate::data::{Rel, Scene};
use crate::features::BoxFeatures;
use crate::train::GNet;
use crate::words::WordVectors;
use crate::GnetError;

#[derive(Clone, Debug, Serialize)]
pub struct CaptionResult {
    pub photo: String,
    pub object: usize,
    pub class: String,
    pub critiqued: String,
    pub plain: String,
    /// The critic's own probability of the right object for each (what it chose by, not the figure).
    pub critic_p: f32,
    pub plain_critic_p: f32,
    /// The independent listener resolves each to the right object.
    pub critiqued_resolved: bool,
    pub plain_resolved: bool,
    /// What people said about this object (grounding.json), for CIDEr-D.
    pub human: Vec<String>,
}

/// The lexical grounder over the labelled boxes, knowing the true relations: whether it singles out
/// `target` for `text`.
fn listener_resolves(scene: &Scene, text: &str, target: usize) -> bool {
    let Ok(e) = Expression::parse(text) else {
        return false;
    };
    let cands: Vec<Candidate> = scene
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let mut colours: Vec<(f32, &str)> = o
                .feat
                .colour
                .iter()
                .zip(invigorate_vision::colour::NAMES)
                .filter(|(s, _)| **s > 0.0)
                .map(|(s, n)| (*s, n))
                .collect();
            colours.sort_by(|a, b| b.0.total_cmp(&a.0));
            Candidate {
                id: i as u32 + 1,
                bbox: o.feat.bbox,
                class_scores: o.feat.coco.iter().map(|&v| f64::from(v)).collect(),
                colours: colours.into_iter().map(|(_, n)| n.to_string()).collect(),
            }
        })
        .collect();
    let mut relations = vec![];
    if let Some(rel) = &scene.relations {
        for (i, row) in rel.iter().enumerate() {
            for (j, r) in row.iter().enumerate() {
                if i == j {
                    continue;
                }
                // Parent of b: lies under b.
                let scores = match r {
                    Rel::Under => [1.0, 0.0, 0.0],
                    Rel::On => [0.0, 1.0, 0.0],
                    Rel::None => [0.0, 0.0, 1.0],
                };
                relations.push(RelationScore {
                    a: i as u32 + 1,
                    b: j as u32 + 1,
                    scores,
                });
            }
        }
    }
    let s = LexicalGrounder::new(&COCO).ground(&e, &cands, &relations);
    let best = s[target].score;
    s.iter()
        .enumerate()
        .all(|(k, g)| k == target || g.score < best)
}

/// Captions of every labelled object of `scene`, critiqued by `net` over the labelled boxes.
pub fn caption_results(
    net: &GNet,
    words: &WordVectors,
    scene: &Scene,
) -> Result<Vec<CaptionResult>, GnetError> {
    let boxes: Vec<&BoxFeatures> = scene.objects.iter().map(|o| &o.feat).collect();
    let made = captions(net, words, &boxes, scene.size)?;
    Ok(made
        .into_iter()
        .enumerate()
        .map(|(i, c)| CaptionResult {
            photo: scene.name.clone(),
            object: i,
            class: scene.objects[i].class.clone(),
            critic_p: c.critiqued.p(i),
            plain_critic_p: c.plain.p(i),
            critiqued_resolved: listener_resolves(scene, &c.critiqued.text, i),
            plain_resolved: listener_resolves(scene, &c.plain.text, i),
            critiqued: c.critiqued.text,
            plain: c.plain.text,
            human: scene
                .expressions
                .iter()
                .filter(|(_, k)| *k == i)
                .map(|(t, _)| t.clone())
                .collect(),
        })
        .collect())
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct CaptionSummary {
    pub objects: usize,
    pub critiqued_resolved: usize,
    pub critiqued_resolved_rate: f64,
    pub plain_resolved: usize,
    pub plain_resolved_rate: f64,
    /// CIDEr-D over the objects people described, against their expressions (document frequencies
    /// over those objects' expressions).
    pub cider_objects: usize,
    pub cider_d_critiqued: f64,
    pub cider_d_plain: f64,
}

pub fn summarise_captions(r: &[CaptionResult]) -> Result<CaptionSummary, GnetError> {
    let n = r.len();
    let rate = |k: usize| k as f64 / n.max(1) as f64;
    let c = r.iter().filter(|x| x.critiqued_resolved).count();
    let p = r.iter().filter(|x| x.plain_resolved).count();
    let described: Vec<&CaptionResult> = r.iter().filter(|x| !x.human.is_empty()).collect();
    let cider = |pick: &dyn Fn(&CaptionResult) -> &str| -> Result<f64, GnetError> {
        if described.is_empty() {
            return Ok(0.0);
        }
        let items: Vec<(String, Vec<String>)> = described
            .iter()
            .map(|x| {
                (
                    tokenize(pick(x)),
                    x.human.iter().map(|h| tokenize(h)).collect(),
                )
            })
            .collect();
        Ok(cider_d(&items).map_err(GnetError::Invalid)?.0)
    };
    Ok(CaptionSummary {
        objects: n,
        critiqued_resolved: c,
        critiqued_resolved_rate: rate(c),
        plain_resolved: p,
        plain_resolved_rate: rate(p),
        cider_objects: described.len(),
        cider_d_critiqued: cider(&|x| &x.critiqued)?,
        cider_d_plain: cider(&|x| &x.plain)?,
    })
}
