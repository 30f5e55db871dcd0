//! An expression as the network reads it: the subject's noun as a word vector and its colours, a place
//! among objects of the same kind, a relation to a context phrase; and, for a set of candidates, the
//! geometry the location and relation modules weigh (fixed functions of the boxes and the pair model).

use invigorate_language::vocabulary::NOUNS;
use invigorate_language::{Expression, Location, Phrase, Relation};
use invigorate_vision::nanodet::labels::COCO;

use crate::features::COLOURS;
use crate::pairs::PairModel;
use crate::words::{WordVectors, DIM};
use crate::GnetError;

/// Each word left out of the grounding scales the logits by this (flatter scores: less sure).
pub const UNKNOWN_WORD_CONFIDENCE: f32 = 0.75;

#[derive(Clone, Debug, PartialEq)]
pub struct PhraseQuery {
    /// The unit word vector of the noun; None for "object" (no noun said) or a noun without a vector.
    pub noun: Option<Vec<f32>>,
    /// Multi-hot over `colour::NAMES`.
    pub colours: [f32; COLOURS],
    /// Multi-hot over the detector's COCO classes the noun names (the vocabulary's mapping): the
    /// detector's own word for the kind, which holds on photos the network never saw.
    pub coco: Vec<f32>,
    /// 1 for a known noun no COCO class covers (box, toy, can ...): such an object is likely one the
    /// detector is not sure is any COCO object.
    pub other_kind: f32,
    /// The kind named, as the vocabulary names it (the labels' class names); None for "object".
    pub kind: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Query {
    pub subject: PhraseQuery,
    pub location: Option<Location>,
    pub relation: Option<(Relation, PhraseQuery)>,
    /// 1, lowered by every unknown word.
    pub confidence: f32,
    pub unknown: Vec<String>,
}

fn phrase(p: &Phrase, words: &WordVectors) -> PhraseQuery {
    let mut colours = [0f32; COLOURS];
    for c in &p.colours {
        if let Some(k) = invigorate_vision::colour::NAMES.iter().position(|n| n == c) {
            colours[k] = 1.0;
        }
    }
    let mut coco = vec![0f32; COCO.len()];
    let mut other_kind = 0.0;
    if let Some(n) = NOUNS.iter().find(|n| n.name == p.noun) {
        for k in n.coco {
            if let Some(i) = COCO.iter().position(|c| c == k) {
                coco[i] = 1.0;
            }
        }
        if n.coco.is_empty() && n.name != "object" {
            other_kind = 1.0;
        }
    }
    PhraseQuery {
        noun: (p.noun != "object").then(|| words.get(&p.noun)).flatten(),
        colours,
        coco,
        other_kind,
        kind: (p.noun != "object").then(|| p.noun.clone()),
    }
}

impl Query {
    /// Parses `text` leniently (unknown words resolved by their vectors or left out); an empty or
    /// punctuation-only text is an error.
    pub fn parse(text: &str, words: &WordVectors) -> Result<Query, GnetError> {
        let e = Expression::parse_lenient(text, &|w| words.read(w))
            .map_err(|e| GnetError::Invalid(e.to_string()))?;
        Ok(Query::new(&e, words))
    }

    /// The request followed by later descriptions of the same object, folded together as the robot
    /// grounds them (`Expression::merged`).
    pub fn parse_merged(texts: &[&str], words: &WordVectors) -> Result<Query, GnetError> {
        let mut merged: Option<Expression> = None;
        for t in texts {
            let e = Expression::parse_lenient(t, &|w| words.read(w))
                .map_err(|e| GnetError::Invalid(e.to_string()))?;
            merged = Some(match merged {
                Some(m) => m.merged(&e),
                None => e,
            });
        }
        let e = merged.ok_or_else(|| GnetError::Invalid("no expression".into()))?;
        Ok(Query::new(&e, words))
    }

    pub fn new(e: &Expression, words: &WordVectors) -> Query {
        Query {
            subject: phrase(&e.subject, words),
            location: e.subject.location,
            relation: e.relation.as_ref().map(|(r, p)| (*r, phrase(p, words))),
            confidence: UNKNOWN_WORD_CONFIDENCE.powi(e.unknown.len() as i32),
            unknown: e.unknown.clone(),
        }
    }
}

/// The location and relation inputs of one query over `n` candidate boxes (row-major `n x n`).
pub struct Geometry {
    /// `s[i][j]` = +1 where candidate i is more the asked place than j, -1 where less.
    pub place: Vec<f32>,
    /// [place by rank, place as "middle"].
    pub place_mode: [f32; 2],
    /// `r[i][j]` = how well "i <relation> j" holds.
    pub relation: Vec<f32>,
    /// `p[i][j]` = the share of box i inside box j where j is the larger, else 0: a candidate inside a
    /// larger one of the same kind is likely a part of it (the detector proposes both).
    pub part: Vec<f32>,
}

fn sign(v: f64) -> f32 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl Query {
    /// Whether the query reads the pair model (on, under, top).
    pub fn needs_pairs(&self) -> bool {
        matches!(self.location, Some(Location::Top))
            || matches!(self.relation, Some((Relation::On | Relation::Under, _)))
    }
}

pub fn geometry(
    q: &Query,
    boxes: &[[f64; 4]],
    image: (u32, u32),
    pairs: &PairModel,
) -> Result<Geometry, GnetError> {
    let rel3 = if q.needs_pairs() {
        pairs.relations(boxes, image)?
    } else {
        vec![]
    };
    geometry_with(q, boxes, image, &rel3)
}

/// `geometry` with the pair model's output over `boxes` already computed (`PairModel::relations`;
/// may be empty when `q` does not need it), for many queries over one candidate set.
pub fn geometry_with(
    q: &Query,
    boxes: &[[f64; 4]],
    image: (u32, u32),
    rel3: &[[f32; 3]],
) -> Result<Geometry, GnetError> {
    let n = boxes.len();
    let cx = |b: &[f64; 4]| (b[0] + b[2]) / 2.0;
    let cy = |b: &[f64; 4]| (b[1] + b[3]) / 2.0;
    if q.needs_pairs() && rel3.len() != n * n {
        return Err(GnetError::Invalid(format!(
            "pair relations for {} pairs, the query's {n} candidates make {}",
            rel3.len(),
            n * n
        )));
    }
    let pair = |i: usize, j: usize, k: usize| rel3.get(i * n + j).map_or(0.0, |r| r[k]);
    let w = image.0.max(1) as f64;
    let mut place = vec![0f32; n * n];
    let mut relation = vec![0f32; n * n];
    let mut part = vec![0f32; n * n];
    let area = |b: &[f64; 4]| (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0);
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let (a, b) = (&boxes[i], &boxes[j]);
            if area(b) > area(a) && area(a) > 0.0 {
                let inter =
                    invigorate_vision::stacking::intersection(a, b).map_or(0.0, |r| area(&r));
                part[i * n + j] = (inter / area(a)) as f32;
            }
            place[i * n + j] = match q.location {
                None => 0.0,
                Some(Location::Left | Location::Middle) => sign(cx(b) - cx(a)),
                Some(Location::Right) => sign(cx(a) - cx(b)),
                // Nearest the robot: lowest in the head camera's image.
                Some(Location::Front) => sign(a[3] - b[3]),
                Some(Location::Back) => sign(b[3] - a[3]),
                Some(Location::Top) => pair(i, j, 0) - pair(j, i, 0),
            };
            relation[i * n + j] = match q.relation.as_ref().map(|r| r.0) {
                None => 0.0,
                Some(Relation::On) => pair(i, j, 0),
                Some(Relation::Under) => pair(i, j, 1),
                Some(Relation::LeftOf) => {
                    1.0 / (1.0 + (-(cx(b) - cx(a)) / (0.05 * w)).exp()) as f32
                }
                Some(Relation::RightOf) => {
                    1.0 / (1.0 + (-(cx(a) - cx(b)) / (0.05 * w)).exp()) as f32
                }
                Some(Relation::Near) => {
                    let d = ((cx(a) - cx(b)).powi(2) + (cy(a) - cy(b)).powi(2)).sqrt();
                    (-d / (0.15 * w)).exp() as f32
                }
            };
        }
    }
    let place_mode = match q.location {
        None => [0.0, 0.0],
        Some(Location::Middle) => [0.0, 1.0],
        Some(_) => [1.0, 0.0],
    };
    Ok(Geometry {
        place,
        place_mode,
        relation,
        part,
    })
}

/// The noun vector, or zeros, and whether there is one.
pub fn noun_input(p: &PhraseQuery) -> (Vec<f32>, f32) {
    match &p.noun {
        Some(v) => (v.clone(), 1.0),
        None => (vec![0.0; DIM], 0.0),
    }
}
