//! The lexical grounder: a G-Net stand-in for real images until the grounding network lands. It scores
//! each detected object against a parsed expression from what the detector already says about it (its
//! COCO class scores and colour names), where it is in the image, and the blocking relations, and
//! emits the same `GroundingScore` messages the network will.
//!
//! score = class term x colour term x location term x relation term, each in (0, 1]:
//! - class: the detector's best score over the noun's COCO classes, saturating at `class_full`; for
//!   nouns no COCO class covers (box, toy), one minus how sure the detector is that it is some other
//!   known object;
//! - colour: by the rank of the said colour among the object's colour names;
//! - location: by rank among the objects that fit the noun and colours;
//! - relation: how likely the object stands in the said relation to an object fitting the other phrase.
//!
//! The product spans several decades (a wrong class alone is a factor of 50), so the emitted score is
//! its logarithm mapped onto [0, 1] (`to_score`): 1e-3 -> 0, 1e-2 -> 1/3, 0.1 -> 2/3, 1 -> 1. The
//! planner's KDE observation model (bandwidth 0.05) then sees the differences that matter.

use invigorate_msg::{rel, GroundingScore, ObjectId, RelationScore};

use crate::expression::{Expression, Location, Phrase, Relation};
use crate::vocabulary::NOUNS;

/// What the grounder knows of one detected object.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub id: ObjectId,
    /// `[x1, y1, x2, y2]` image pixels.
    pub bbox: [f64; 4],
    /// The detector's class scores, in the order of the grounder's class names.
    pub class_scores: Vec<f64>,
    /// Colour names inside the box, most frequent first.
    pub colours: Vec<String>,
}

pub struct LexicalGrounder {
    class_names: Vec<String>,
    /// A class score at or above this counts as "certainly that class".
    pub class_full: f64,
}

const FLOOR: f64 = 0.02;

impl LexicalGrounder {
    pub fn new<S: AsRef<str>>(class_names: &[S]) -> Self {
        LexicalGrounder {
            class_names: class_names.iter().map(|s| s.as_ref().to_string()).collect(),
            class_full: 0.4,
        }
    }

    fn class_index(&self, name: &str) -> Option<usize> {
        self.class_names.iter().position(|n| n == name)
    }

    fn class_term(&self, noun: &str, c: &Candidate) -> f64 {
        let Some(n) = NOUNS.iter().find(|n| n.name == noun) else {
            return 1.0;
        };
        let best = |classes: &mut dyn Iterator<Item = &str>| {
            classes
                .filter_map(|k| self.class_index(k))
                .filter_map(|i| c.class_scores.get(i).copied())
                .fold(0.0, f64::max)
        };
        if !n.coco.is_empty() {
            return (best(&mut n.coco.iter().copied()) / self.class_full).clamp(FLOOR, 1.0);
        }
        if n.name == "object" {
            return 1.0;
        }
        // Boxes are often called "book" by COCO detectors: only the other known objects count.
        let other = best(&mut crate::vocabulary::coco_kinds_not_books());
        (1.0 - 0.8 * (other / (self.class_full * 1.5)).min(1.0)).max(FLOOR)
    }

    /// How sure the detector is that the box holds an object at all (its best class score): of two
    /// boxes on the same object, the better placed one scores higher.
    fn objectness(&self, c: &Candidate) -> f64 {
        let best = c.class_scores.iter().cloned().fold(0.0, f64::max);
        0.3 + 0.7 * (best / self.class_full).min(1.0)
    }

    fn colour_term(colours: &[String], c: &Candidate) -> f64 {
        colours
            .iter()
            .map(|want| match c.colours.iter().position(|h| h == want) {
                Some(0) => 1.0,
                Some(1) => 0.6,
                Some(_) => 0.35,
                None => 0.08,
            })
            .product()
    }

    /// Noun, colours and location of `p` for every candidate.
    fn phrase_scores(&self, p: &Phrase, cands: &[Candidate], rels: &Relations) -> Vec<f64> {
        let w: Vec<f64> = cands
            .iter()
            .map(|c| {
                self.class_term(&p.noun, c) * Self::colour_term(&p.colours, c) * self.objectness(c)
            })
            .collect();
        let Some(loc) = p.location else { return w };
        let top = w.iter().cloned().fold(0.0, f64::max);
        let mut eligible: Vec<usize> = (0..cands.len()).filter(|&i| w[i] >= 0.5 * top).collect();
        let cx = |i: usize| (cands[i].bbox[0] + cands[i].bbox[2]) / 2.0;
        let key = |i: usize| -> f64 {
            match loc {
                Location::Left => cx(i),
                Location::Right => -cx(i),
                Location::Front => -cands[i].bbox[3],
                Location::Back => cands[i].bbox[3],
                Location::Top => -rels.nothing_on(i) * 1e4 + cands[i].bbox[1],
                Location::Middle => 0.0,
            }
        };
        if loc == Location::Middle {
            let mut xs: Vec<f64> = eligible.iter().map(|&i| cx(i)).collect();
            xs.sort_by(f64::total_cmp);
            let mid = xs.get(xs.len() / 2).copied().unwrap_or(0.0);
            eligible.sort_by(|&a, &b| {
                (cx(a) - mid)
                    .abs()
                    .total_cmp(&(cx(b) - mid).abs())
                    .then(a.cmp(&b))
            });
        } else {
            eligible.sort_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.cmp(&b)));
        }
        let mut out: Vec<f64> = w.iter().map(|v| v * 0.1).collect();
        for (rank, &i) in eligible.iter().enumerate() {
            out[i] = w[i]
                * if rank == 0 {
                    1.0
                } else if rank == 1 {
                    0.3
                } else {
                    0.1
                };
        }
        out
    }

    /// Scores every candidate against `expr`. `relations` are the blocking-relation scores of the
    /// same frame (R-Net's or a stand-in's); pairs missing there count as unrelated.
    pub fn ground(
        &self,
        expr: &Expression,
        cands: &[Candidate],
        relations: &[RelationScore],
    ) -> Vec<GroundingScore> {
        let rels = Relations::new(cands, relations);
        let mut s = self.phrase_scores(&expr.subject, cands, &rels);
        if let Some((r, other)) = &expr.relation {
            let o = self.phrase_scores(other, cands, &rels);
            for (i, si) in s.iter_mut().enumerate() {
                let best = (0..cands.len())
                    .filter(|&j| j != i)
                    .map(|j| o[j] * rels.holds(*r, i, j, cands))
                    .fold(0.0, f64::max);
                *si *= 0.1 + 0.9 * best;
            }
        }
        cands
            .iter()
            .zip(s)
            .map(|(c, raw)| GroundingScore {
                object: c.id,
                score: to_score(raw),
                // The class term already carries the detector's view (softly): no hard class filter.
                subject_class_score: None,
            })
            .collect()
    }
}

impl LexicalGrounder {
    /// The context phrase of "the cup under the book" grounded over the candidates as a
    /// distribution (its raw products, normalised); None where the expression has no context or
    /// nothing fits it at all.
    pub fn context(
        &self,
        expr: &Expression,
        cands: &[Candidate],
        relations: &[RelationScore],
    ) -> Option<Vec<f64>> {
        let (_, other) = expr.relation.as_ref()?;
        let o = self.phrase_scores(other, cands, &Relations::new(cands, relations));
        let sum: f64 = o.iter().sum();
        (sum > 0.0).then(|| o.iter().map(|v| v / sum).collect())
    }
}

/// The emitted score of a raw product in (0, 1]: log10 over three decades onto [0, 1].
pub fn to_score(raw: f64) -> f64 {
    (1.0 + raw.max(1e-12).log10() / 3.0).clamp(0.0, 1.0)
}

/// The frame's relation scores by candidate index.
struct Relations {
    /// `on[i][j]`: P(j lies on i).
    on: Vec<Vec<f64>>,
}

impl Relations {
    fn new(cands: &[Candidate], relations: &[RelationScore]) -> Self {
        let n = cands.len();
        let mut on = vec![vec![0.0; n]; n];
        let idx = |id: ObjectId| cands.iter().position(|c| c.id == id);
        for r in relations {
            let (Some(a), Some(b)) = (idx(r.a), idx(r.b)) else {
                continue;
            };
            // a parent of b: a lies under b, so b lies on a.
            on[a][b] = r.scores[rel::PARENT];
            on[b][a] = r.scores[rel::CHILD];
        }
        Relations { on }
    }

    /// P(nothing lies on i).
    fn nothing_on(&self, i: usize) -> f64 {
        self.on[i].iter().map(|p| 1.0 - p).product()
    }

    fn holds(&self, r: Relation, i: usize, j: usize, cands: &[Candidate]) -> f64 {
        let cx = |k: usize| (cands[k].bbox[0] + cands[k].bbox[2]) / 2.0;
        match r {
            Relation::Under => self.on[i][j],
            Relation::On => self.on[j][i],
            Relation::LeftOf => f64::from(u8::from(cx(i) < cx(j))),
            Relation::RightOf => f64::from(u8::from(cx(i) > cx(j))),
            Relation::Near => {
                let d = (cx(i) - cx(j)).abs();
                let w =
                    (cands[i].bbox[2] - cands[i].bbox[0]).max(cands[j].bbox[2] - cands[j].bbox[0]);
                (1.5 * w / (d + 1e-9)).min(1.0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CLASSES: [&str; 4] = ["cup", "bottle", "book", "apple"];

    fn cand(id: u32, x: f64, scores: [f64; 4], colours: &[&str]) -> Candidate {
        Candidate {
            id,
            bbox: [x, 100.0, x + 50.0, 160.0],
            class_scores: scores.to_vec(),
            colours: colours.iter().map(|c| c.to_string()).collect(),
        }
    }

    fn scores(text: &str, cands: &[Candidate], rels: &[RelationScore]) -> Vec<f64> {
        let g = LexicalGrounder::new(&CLASSES);
        let e = Expression::parse(text).unwrap();
        // Back to the raw products, which the documented terms multiply to.
        g.ground(&e, cands, rels)
            .iter()
            .map(|s| 10f64.powf(3.0 * (s.score - 1.0)))
            .collect()
    }

    fn close(got: &[f64], want: &[f64]) {
        assert!(
            got.iter()
                .zip(want)
                .all(|(g, w)| (g - w).abs() < 1e-9 * w.max(1e-3)),
            "{got:?} vs {want:?}"
        );
    }

    #[test]
    fn the_emitted_score_is_three_decades_of_log() {
        assert_eq!(to_score(1.0), 1.0);
        assert!((to_score(0.1) - 2.0 / 3.0).abs() < 1e-12);
        assert!((to_score(0.01) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(to_score(1e-4), 0.0);
        assert_eq!(to_score(0.0), 0.0);
    }

    fn scene() -> Vec<Candidate> {
        vec![
            cand(1, 100.0, [0.6, 0.02, 0.0, 0.0], &["red", "white"]),
            cand(2, 300.0, [0.5, 0.05, 0.0, 0.0], &["blue"]),
            cand(3, 500.0, [0.03, 0.7, 0.0, 0.0], &["green"]),
            cand(4, 200.0, [0.0, 0.0, 0.3, 0.0], &["brown", "red"]),
        ]
    }

    #[test]
    fn class_colour_and_location_terms_multiply_as_documented() {
        let c = scene();
        // "the cup": class term min(1, s / 0.4) -> 1, 1, 0.075, 0.02 (floor), times objectness
        // 0.3 + 0.7 * min(1, best class score / 0.4): 1, 1, 1, 0.825 (object 4's best is 0.3).
        let s = scores("the cup", &c, &[]);
        close(&s, &[1.0, 1.0, 0.075, 0.02 * 0.825]);
        // "the blue cup": colour rank 0 -> 1, absent -> 0.08.
        let s = scores("the blue cup", &c, &[]);
        close(&s[..2], &[0.08, 1.0]);
        // "the white cup": white is the second colour name of cup 1 -> 0.6.
        close(&scores("the white cup", &c, &[])[..1], &[0.6]);
        // "the right cup": of the two cups, 2 is rightmost -> 1; cup 1 ranks second -> 0.3.
        let s = scores("the right cup", &c, &[]);
        close(&[s[1], s[0]], &[1.0, 0.3]);
        // A box has no COCO class: the bottle (0.7 of a known class) scores 1 - 0.8 = 0.2; the
        // "book" score of object 4 does not count against it.
        let s = scores("the box", &c, &[]);
        close(&s[2..], &[0.2, 0.825]);
    }

    #[test]
    fn a_relation_picks_the_object_under_the_named_one() {
        let c = scene();
        // The book (4) lies on cup 1: pair (1, 4) with 1 the parent (under).
        let rels = [RelationScore {
            a: 1,
            b: 4,
            scores: [0.8, 0.1, 0.1],
        }];
        let s = scores("the cup under the book", &c, &rels);
        // Cup 1: 1 * (0.1 + 0.9 * (book 4: class 0.3/0.4 x objectness 0.825) * 0.8); cup 2: 0.1.
        assert!(
            (s[0] - (0.1 + 0.9 * 0.75 * 0.825 * 0.8)).abs() < 1e-12,
            "{s:?}"
        );
        assert!((s[1] - 0.1).abs() < 1e-12, "{s:?}");
        // "the top cup": cup 2 has nothing on it.
        let s = scores("the top cup", &c, &rels);
        assert!(s[1] > s[0], "{s:?}");
    }

    #[test]
    fn the_context_phrase_is_grounded_as_a_distribution() {
        let c = scene();
        let g = LexicalGrounder::new(&CLASSES);
        let e = Expression::parse("the cup under the book").unwrap();
        // "the book": class terms 0.02, 0.02, 0.02 (floor) and 0.75, times objectness 1, 1, 1,
        // 0.825, normalised.
        let raw = [0.02, 0.02, 0.02, 0.75 * 0.825];
        let sum: f64 = raw.iter().sum();
        let q = g.context(&e, &c, &[]).unwrap();
        close(&q, &raw.map(|v| v / sum));
        assert!(g
            .context(&Expression::parse("the cup").unwrap(), &c, &[])
            .is_none());
    }
}
