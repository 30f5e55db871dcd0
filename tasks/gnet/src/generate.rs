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

/// What a generated expression says of its object beyond the kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// "the remote": the kind alone.
    Kind,
    /// "the black remote".
    Colour,
    /// "the left box": the place among the same kind.
    Place,
    /// "the remote on the box".
    Relation,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    pub text: String,
    pub positives: Vec<usize>,
    pub form: Form,
}

pub fn generate(scene: &Scene) -> Vec<Generated> {
    let objs = &scene.objects;
    let n = objs.len();
    let same = |c: &str| (0..n).filter(|&k| objs[k].class == c).collect::<Vec<_>>();
    let mut out: Vec<Generated> = vec![];
    let mut push = |text: String, positives: Vec<usize>, form: Form| {
        if !positives.is_empty() && !out.iter().any(|g| g.text == text) {
            out.push(Generated {
                text,
                positives,
                form,
            });
        }
    };
    for i in 0..n {
        let class = &objs[i].class;
        let words = nouns(class);
        let kind = same(class);
        for w in &words {
            push(format!("the {w}"), kind.clone(), Form::Kind);
        }
        let w0 = &words[0];
        if let Some(c) = colour(scene, i) {
            let fits: Vec<usize> = kind
                .iter()
                .copied()
                .filter(|&k| colour(scene, k) == Some(c))
                .collect();
            push(format!("the {c} {w0}"), fits, Form::Colour);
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
                push(format!("the left {w0}"), vec![i], Form::Place);
            }
            if by(&cx, false) == i {
                push(format!("the right {w0}"), vec![i], Form::Place);
            }
            if by(&y2, false) == i {
                push(format!("the front {w0}"), vec![i], Form::Place);
            }
            if by(&y2, true) == i {
                push(format!("the back {w0}"), vec![i], Form::Place);
            }
            if kind.len() == 3 {
                let mut v = kind.clone();
                v.sort_by(|a, b| cx(*a).total_cmp(&cx(*b)));
                if v[1] == i {
                    push(format!("the middle {w0}"), vec![i], Form::Place);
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
                push(
                    format!("the {w0} {word} the {}", nouns(other)[0]),
                    fits,
                    Form::Relation,
                );
            }
        }
    }
    out
}

/// What a person says when asked "Which one do you mean?": the shortest generated expression that
/// fits the target alone (people say no more than they must), other than what they already said;
/// where none fits it alone, the one that fits the fewest objects with it. Ties: the order generated.
pub fn describe(scene: &Scene, target: usize, said: &str) -> Option<String> {
    let said = content_words(said);
    generate(scene)
        .into_iter()
        .filter(|g| g.positives.contains(&target) && content_words(&g.text) != said)
        .min_by_key(|g| (g.positives.len(), g.text.split_whitespace().count()))
        .map(|g| g.text)
}

/// The words of `text` without articles or punctuation, lower case: "Blue box." says what "the blue
/// box" says.
fn content_words(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .filter(|w| !matches!(w.as_str(), "the" | "a" | "an"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Object;

    fn obj(class: &str, bbox: [f64; 4], colour: Option<usize>) -> Object {
        let mut c = [0f32; crate::features::COLOURS];
        if let Some(k) = colour {
            c[k] = 0.8;
        }
        Object::boxed(class, bbox, c)
    }

    /// A red box on the left, a blue box on the right with a knife on it.
    fn table() -> Scene {
        let objects = vec![
            obj("box", [10.0, 100.0, 110.0, 200.0], Some(3)),
            obj("box", [300.0, 100.0, 400.0, 200.0], Some(7)),
            obj("knife", [310.0, 120.0, 390.0, 140.0], None),
        ];
        Scene::labelled(objects, &[(2, 1)])
    }

    #[test]
    fn the_second_description_is_the_shortest_that_singles_the_object_out() {
        let s = table();
        // "the box" fits both; "the blue box" and "the right box" fit the blue one alone, and the
        // colour comes first; what lies on it takes more words.
        assert_eq!(describe(&s, 1, "the box").as_deref(), Some("the blue box"));
        assert_eq!(describe(&s, 0, "the box").as_deref(), Some("the red box"));
        // Whatever was said is not said again, with or without its article.
        for said in ["The blue box ", "blue box."] {
            assert_eq!(describe(&s, 1, said).as_deref(), Some("the right box"));
        }
        // The only knife: after "the knife", where it lies.
        assert_eq!(
            describe(&s, 2, "the knife").as_deref(),
            Some("the knife on the box")
        );
    }

    #[test]
    fn each_generated_expression_says_which_form_it_takes() {
        let made = generate(&table());
        let form = |text: &str| {
            made.iter()
                .find(|g| g.text == text)
                .map(|g| (g.form, g.positives.clone()))
        };
        assert_eq!(form("the box"), Some((Form::Kind, vec![0, 1])));
        assert_eq!(form("the blue box"), Some((Form::Colour, vec![1])));
        assert_eq!(form("the right box"), Some((Form::Place, vec![1])));
        assert_eq!(
            form("the knife on the box"),
            Some((Form::Relation, vec![2]))
        );
    }
}
