//! Expressions generated from a photo's labels, the way people refer to objects on a table: the
//! class name and its synonyms, with the colour measured in the labelled box, the place among objects
//! of the same class, and what it lies on or under (obr.json). Each comes with every object it fits
//! (a "the box" on a table with three boxes has three right answers).

use invigorate_language::vocabulary;

use crate::data::{Rel, Scene};
use crate::features::BoxFeatures;

/// A colour is said when it covers at least this share of the box's object pixels.
pub const COLOUR_MIN_SHARE: f32 = 0.3;

/// The words a class is called by: the vocabulary's singular words for it, or the class name.
pub fn nouns(class: &str) -> Vec<String> {
    match vocabulary::NOUNS.iter().find(|n| n.name == class) {
        Some(n) => n
            .words
            .iter()
            .filter(|w| !w.ends_with('s') || **w == "glass")
            .filter(|w| !matches!(**w, "mice" | "knives"))
            .map(|w| w.to_string())
            .collect(),
        None => vec![class.to_string()],
    }
}

/// The colour a person would say of a box: its commonest, if it covers `COLOUR_MIN_SHARE`.
pub fn said_colour(f: &BoxFeatures) -> Option<&'static str> {
    let (k, v) = f
        .colour
        .iter()
        .enumerate()
        .fold((0, 0f32), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
    (v >= COLOUR_MIN_SHARE).then(|| invigorate_vision::colour::NAMES[k])
}

fn colour(scene: &Scene, i: usize) -> Option<&'static str> {
    said_colour(&scene.objects[i].feat)
}

#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    pub text: String,
    pub positives: Vec<usize>,
}

pub fn generate(scene: &Scene) -> Vec<Generated> {
    let objs = &scene.objects;
    let n = objs.len();
    let same = |c: &str| (0..n).filter(|&k| objs[k].class == c).collect::<Vec<_>>();
    let mut out: Vec<Generated> = vec![];
    let mut push = |text: String, positives: Vec<usize>| {
        if !positives.is_empty() && !out.iter().any(|g| g.text == text) {
            out.push(Generated { text, positives });
        }
    };
    for i in 0..n {
        let class = &objs[i].class;
        let words = nouns(class);
        let kind = same(class);
        for w in &words {
            push(format!("the {w}"), kind.clone());
        }
        let w0 = &words[0];
        if let Some(c) = colour(scene, i) {
            let fits: Vec<usize> = kind
                .iter()
                .copied()
                .filter(|&k| colour(scene, k) == Some(c))
                .collect();
            push(format!("the {c} {w0}"), fits);
        }
        if kind.len() >= 2 {
            let cx = |k: usize| objs[k].feat.bbox[0] + objs[k].feat.bbox[2];
            let y2 = |k: usize| objs[k].feat.bbox[3];
            let by = |f: &dyn Fn(usize) -> f64, least: bool| {
                let mut v = kind.clone();
                v.sort_by(|a, b| f(*a).total_cmp(&f(*b)));
                if least {
                    v[0]
                } else {
                    v[v.len() - 1]
                }
            };
            if by(&cx, true) == i {
                push(format!("the left {w0}"), vec![i]);
            }
            if by(&cx, false) == i {
                push(format!("the right {w0}"), vec![i]);
            }
            if by(&y2, false) == i {
                push(format!("the front {w0}"), vec![i]);
            }
            if by(&y2, true) == i {
                push(format!("the back {w0}"), vec![i]);
            }
            if kind.len() == 3 {
                let mut v = kind.clone();
                v.sort_by(|a, b| cx(*a).total_cmp(&cx(*b)));
                if v[1] == i {
                    push(format!("the middle {w0}"), vec![i]);
                }
            }
        }
        if let Some(rel) = &scene.relations {
            for j in 0..n {
                let (word, r) = match rel[i][j] {
                    Rel::On => ("on", Rel::On),
                    Rel::Under => ("under", Rel::Under),
                    Rel::None => continue,
                };
                let other = &objs[j].class;
                let fits: Vec<usize> = kind
                    .iter()
                    .copied()
                    .filter(|&k| (0..n).any(|l| objs[l].class == *other && rel[k][l] == r))
                    .collect();
                push(format!("the {w0} {word} the {}", nouns(other)[0]), fits);
            }
        }
    }
    out
}
