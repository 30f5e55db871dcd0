//! Q-Net: what the robot says about a candidate when it asks ("the blue box under the knife"), and the
//! paper's critic. For each candidate the captioner lists what could be said of it: the kind (the two
//! classes its category head finds likeliest, and the noun the detector's COCO class is called by), its colour, its place among candidates of the same kind,
//! and what it lies on or under (the pair model). G-Net then listens to every caption over all the
//! candidates, and the caption that singles its object out best wins, a shorter one unless a longer
//! one is clearly better. The listener's distribution for the winner is the caption's interpretation
//! vector: how the person is expected to take it, which the planner's no-pointing questions read.

use invigorate_language::vocabulary::NOUNS;
use invigorate_vision::nanodet::labels::COCO;

use crate::features::BoxFeatures;
use crate::generate::{nouns, said_colour};
use crate::nn;
use crate::query::Query;
use crate::train::GNet;
use crate::words::WordVectors;
use crate::GnetError;

/// Classes considered for each candidate (the category head's likeliest).
pub const NOUNS_PER_OBJECT: usize = 2;
/// A longer caption wins only if the listener's probability of the right object rises by this much.
pub const LONGER_MARGIN: f32 = 0.02;
/// A relation is said when the pair model gives it at least this probability.
pub const RELATION_MIN: f32 = 0.5;

/// One caption with how the listener takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Caption {
    pub text: String,
    /// The listener's distribution over the candidates (softmax of G-Net's logits), in their order.
    pub interpretation: Vec<f32>,
}

impl Caption {
    /// The listener's probability of candidate `i`.
    pub fn p(&self, i: usize) -> f32 {
        self.interpretation.get(i).copied().unwrap_or(0.0)
    }
}

/// A candidate's captions: the critic's choice, and the plain one said without a critic (colour and
/// best noun), for comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct Captioned {
    pub critiqued: Caption,
    pub plain: Caption,
    /// How many captions the critic weighed.
    pub considered: usize,
}

/// The detector's class counts as a hint for the caption's noun from this score.
pub const COCO_HINT_MIN: f32 = 0.3;

/// The vocabulary noun the detector's best COCO class (at `COCO_HINT_MIN` or more) is called by.
fn hinted(f: &BoxFeatures) -> Option<&'static str> {
    let (k, v) = f
        .coco
        .iter()
        .enumerate()
        .fold((0, 0f32), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
    let class = COCO.get(k).filter(|_| v >= COCO_HINT_MIN)?;
    NOUNS
        .iter()
        .find(|n| n.name != "object" && n.coco.contains(class))
        .map(|n| n.name)
}

/// The word a caption says for a class ("cup" for cup, "notebook" for notebook).
fn spoken(class: &str) -> String {
    nouns(class)
        .into_iter()
        .next()
        .unwrap_or_else(|| class.to_string())
}

/// The place word that singles `t` out among `kind` (indices of the same kind, `t` among them).
fn places(t: usize, kind: &[usize], boxes: &[[f64; 4]]) -> Vec<&'static str> {
    if kind.len() < 2 {
        return vec![];
    }
    let cx = |k: usize| boxes[k][0] + boxes[k][2];
    let y2 = |k: usize| boxes[k][3];
    let extreme = |f: &dyn Fn(usize) -> f64, most: bool| {
        kind.iter()
            .copied()
            .all(|k| k == t || if most { f(k) < f(t) } else { f(k) > f(t) })
    };
    let mut out = vec![];
    if extreme(&cx, false) {
        out.push("left");
    }
    if extreme(&cx, true) {
        out.push("right");
    }
    // Nearest the robot: lowest in the head camera's image.
    if extreme(&y2, true) {
        out.push("front");
    }
    if extreme(&y2, false) {
        out.push("back");
    }
    if kind.len() == 3 {
        let mut v = kind.to_vec();
        v.sort_by(|a, b| cx(*a).total_cmp(&cx(*b)));
        if v[1] == t {
            out.push("middle");
        }
    }
    out
}

/// Everything that could be said of each candidate, simplest first; the first is the plain caption.
/// `rel3`: the pair model over the candidates (`PairModel::relations`).
pub fn options(net: &GNet, candidates: &[&BoxFeatures], rel3: &[[f32; 3]]) -> Vec<Vec<String>> {
    let n = candidates.len();
    // Each candidate's nouns: the category head's best, then the detector's hint.
    let ranked: Vec<Vec<String>> = candidates
        .iter()
        .map(|f| {
            let mut k: Vec<String> = net
                .category
                .ranked(f)
                .into_iter()
                .take(NOUNS_PER_OBJECT)
                .map(|(c, _)| spoken(c))
                .collect();
            if let Some(h) = hinted(f).map(spoken).filter(|h| !k.contains(h)) {
                k.push(h);
            }
            k
        })
        .collect();
    let best = |i: usize| ranked[i].first().map_or("object", String::as_str);
    let boxes: Vec<[f64; 4]> = candidates.iter().map(|c| c.bbox).collect();
    let mut out = vec![];
    for t in 0..n {
        let colour = said_colour(candidates[t]);
        let mut said: Vec<String> = vec![];
        let mut push = |s: String| {
            if !said.contains(&s) {
                said.push(s);
            }
        };
        let names: Vec<&str> = if ranked[t].is_empty() {
            vec!["object"]
        } else {
            ranked[t].iter().map(String::as_str).collect()
        };
        for w in names {
            let with_colour = match colour {
                Some(c) => format!("{c} {w}"),
                None => w.to_string(),
            };
            push(format!("the {with_colour}"));
            push(format!("the {w}"));
            let kind: Vec<usize> = (0..n).filter(|&k| k == t || best(k) == w).collect();
            for p in places(t, &kind, &boxes) {
                push(format!("the {p} {w}"));
            }
            for j in (0..n).filter(|&j| j != t) {
                let [on, under, _] = rel3[t * n + j];
                for (p, word) in [(on, "on"), (under, "under")] {
                    if p >= RELATION_MIN {
                        push(format!("the {w} {word} the {}", best(j)));
                        push(format!("the {with_colour} {word} the {}", best(j)));
                    }
                }
            }
        }
        out.push(said);
    }
    out
}

/// The critic over `options` (one list per candidate, as `options` makes them): every caption
/// grounded over all the candidates in one pass, the best at singling out its own candidate kept.
/// `rel3`: the pair model over the candidates, if already computed.
pub fn critique(
    net: &GNet,
    words: &WordVectors,
    candidates: &[&BoxFeatures],
    image: (u32, u32),
    options: &[Vec<String>],
    rel3: Option<&[[f32; 3]]>,
) -> Result<Vec<Captioned>, GnetError> {
    if options.len() != candidates.len() {
        return Err(GnetError::Invalid(format!(
            "captions for {} candidates, {} candidates",
            options.len(),
            candidates.len()
        )));
    }
    let texts: Vec<&String> = options.iter().flatten().collect();
    let queries: Vec<Query> = texts
        .iter()
        .map(|t| Query::parse(t, words))
        .collect::<Result<_, _>>()?;
    let heard = net.forward_many(&queries, candidates, image, rel3)?;
    let mut at = 0;
    let mut out = vec![];
    for (t, opts) in options.iter().enumerate() {
        if opts.is_empty() {
            return Err(GnetError::Invalid(format!("no caption for candidate {t}")));
        }
        let caption = |k: usize| Caption {
            text: opts[k].clone(),
            interpretation: nn::softmax(&heard[at + k].logits),
        };
        let mut best = caption(0);
        for (k, text) in opts.iter().enumerate().skip(1) {
            let c = caption(k);
            let longer = text.split(' ').count() > best.text.split(' ').count();
            let margin = if longer { LONGER_MARGIN } else { 0.0 };
            if c.p(t) > best.p(t) + margin {
                best = c;
            }
        }
        out.push(Captioned {
            critiqued: best,
            plain: caption(0),
            considered: opts.len(),
        });
        at += opts.len();
    }
    Ok(out)
}

/// Captions for every candidate, critiqued.
pub fn captions(
    net: &GNet,
    words: &WordVectors,
    candidates: &[&BoxFeatures],
    image: (u32, u32),
) -> Result<Vec<Captioned>, GnetError> {
    // The pair model once, for the relations said and for the critic hearing them.
    let boxes: Vec<[f64; 4]> = candidates.iter().map(|c| c.bbox).collect();
    let rel3 = net.pairs.relations(&boxes, image)?;
    let opts = options(net, candidates, &rel3);
    critique(net, words, candidates, image, &opts, Some(&rel3))
}
