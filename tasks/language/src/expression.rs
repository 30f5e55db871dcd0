//! Referring expressions parsed into what a grounder scores: "the black remote under the book" is
//! subject {noun remote, colours [black]}, relation Under, other {noun notebook}.

use serde::{Deserialize, Serialize};

use crate::vocabulary::{self, FILLERS};
use crate::LanguageError;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Location {
    Left,
    Right,
    Middle,
    /// On top of the others (nothing rests on it).
    Top,
    /// Nearest the robot.
    Front,
    /// Farthest from the robot.
    Back,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// The subject lies under the other object.
    Under,
    /// The subject lies on the other object.
    On,
    LeftOf,
    RightOf,
    Near,
}

/// One noun phrase: "the left red cup".
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Phrase {
    /// Canonical noun (`vocabulary::NOUNS`), "object" when only a colour was said ("the red one").
    pub noun: String,
    /// Colour names, as the detector's colour attributes spell them.
    pub colours: Vec<String>,
    pub location: Option<Location>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Expression {
    pub text: String,
    pub subject: Phrase,
    pub relation: Option<(Relation, Phrase)>,
    /// Words read as a known word they resemble (`parse_lenient`): (said, read as).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resolved: Vec<(String, String)>,
    /// Words neither known nor resembling one, left out of the grounding.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unknown: Vec<String>,
}

/// How `parse_lenient` reads a word outside the vocabulary: the known word it resembles, if any.
pub type Resolver<'a> = &'a dyn Fn(&str) -> Option<&'static str>;

/// What the parser does with a word it does not know.
enum Unknown<'a, 'b> {
    Refuse,
    Resolve(
        Resolver<'a>,
        &'a crate::lexicon::Lexicon,
        &'b mut Vec<(String, String)>,
        &'b mut Vec<String>,
    ),
}

/// Every word a place is said with, for `resolvable_words`.
const LOCATION_WORDS: &[&str] = &[
    "left",
    "leftmost",
    "right",
    "rightmost",
    "middle",
    "center",
    "centre",
    "central",
    "top",
    "topmost",
    "upper",
    "uppermost",
    "front",
    "nearest",
    "closest",
    "closer",
    "nearer",
    "bottom",
    "bottommost",
    "lowest",
    "back",
    "farthest",
    "furthest",
    "rear",
];

/// The words an unknown word may be read as (`parse_lenient`): object nouns, colours and places.
pub fn resolvable_words() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = vocabulary::NOUNS
        .iter()
        .flat_map(|n| n.words.iter().copied())
        .collect();
    v.extend(vocabulary::COLOURS.iter().map(|c| c.0));
    v.extend(LOCATION_WORDS);
    v
}

pub fn location(word: &str) -> Option<Location> {
    Some(match word {
        "left" | "leftmost" => Location::Left,
        "right" | "rightmost" => Location::Right,
        "middle" | "center" | "centre" | "central" => Location::Middle,
        "top" | "topmost" | "upper" | "uppermost" => Location::Top,
        // Lowest in the picture is nearest the camera, the robot's head: "the closer pen", "the
        // bottom mouse" (people's words on the label-only scenes).
        "front" | "nearest" | "closest" | "closer" | "nearer" | "bottom" | "bottommost"
        | "lowest" => Location::Front,
        "back" | "farthest" | "furthest" | "rear" => Location::Back,
        _ => return None,
    })
}

/// The words a relation is said with, for `spelled` and where a subject ends (`lexicon`).
pub(crate) const RELATION_WORDS: &[&str] = &[
    "under",
    "below",
    "beneath",
    "underneath",
    "above",
    "over",
    "atop",
    "beside",
    "between",
    "near",
    "next",
    "close",
    "inside",
    "parallel",
];

/// Whether the parser knows `w` as it is.
fn known(w: &str) -> bool {
    vocabulary::noun(w).is_some()
        || vocabulary::colour(w).is_some()
        || location(w).is_some()
        || RELATION_WORDS.contains(&w)
        || matches!(
            w,
            "on" | "with" | "of" | "to" | "top" | "by" | "in" | "at" | "you"
        )
        || FILLERS.contains(&w)
        || w.chars().all(|c| c.is_ascii_digit())
}

/// Damerau-Levenshtein distance, capped: whether `a` and `b` differ by at most one insertion,
/// deletion, substitution or swap of neighbours.
fn one_slip(a: &[u8], b: &[u8]) -> bool {
    match a.len() as i64 - b.len() as i64 {
        0 => {
            let diff: Vec<usize> = (0..a.len()).filter(|&k| a[k] != b[k]).collect();
            match diff.as_slice() {
                [] | [_] => true,
                [x, y] => *y == x + 1 && a[*x] == b[*y] && a[*y] == b[*x],
                _ => false,
            }
        }
        1 | -1 => {
            let (long, short) = if a.len() > b.len() { (a, b) } else { (b, a) };
            let k = (0..short.len())
                .find(|&k| long[k] != short[k])
                .unwrap_or(short.len());
            long[k + 1..] == short[k..]
        }
        _ => false,
    }
}

/// The one known word (object, colour, place or relation) a word outside the vocabulary is a slip
/// away from, for words of four letters or more (shorter ones are a slip from too many); None where
/// none is, or several are. For a word no dictionary holds: "pear" is a fruit, not a slip of "bear".
pub fn spelled(w: &str) -> Option<&'static str> {
    if w.len() < 4 || known(w) {
        return None;
    }
    let mut candidates: Vec<&'static str> = vocabulary::NOUNS
        .iter()
        .flat_map(|n| n.words.iter().copied())
        .chain(vocabulary::COLOURS.iter().map(|c| c.0))
        .chain(LOCATION_WORDS.iter().copied())
        .chain(RELATION_WORDS.iter().copied())
        .filter(|k| k.len() >= 3 && one_slip(w.as_bytes(), k.as_bytes()))
        .collect();
    candidates.sort();
    candidates.dedup();
    match candidates.as_slice() {
        [one] => Some(one),
        _ => None,
    }
}

/// What was said, lower-case, with punctuation as spaces: "I'd" -> "id" (a filler), never a stray "d".
pub(crate) fn cleaned(text: &str) -> String {
    text.to_lowercase()
        .chars()
        .filter(|c| !matches!(c, '\'' | '\u{2019}'))
        .map(|c| {
            if c.is_alphanumeric() || c == '-' {
                c
            } else {
                ' '
            }
        })
        .collect()
}

/// The words of `cleaned` text. A hyphen joins words ("t-shirt"); alone ("-", "--") it is
/// punctuation, not a word; between places it joins two ("the top-right pen").
pub(crate) fn tokens(cleaned: &str) -> Vec<&str> {
    cleaned
        .split_whitespace()
        .filter(|w| w.chars().any(char::is_alphanumeric))
        .flat_map(|w| {
            let parts: Vec<&str> = w.split('-').filter(|p| !p.is_empty()).collect();
            if parts.len() > 1 && parts.iter().all(|p| location(p).is_some()) {
                parts
            } else {
                vec![w]
            }
        })
        .collect()
}

/// A relation starting at `w[i]`: the relation and how many words it spans.
fn relation_at(w: &[&str], i: usize) -> Option<(Relation, usize)> {
    let at = |k: usize| w.get(i + k).copied().unwrap_or("");
    Some(match at(0) {
        "under" | "below" | "beneath" | "underneath" => (Relation::Under, 1),
        "on" if at(1) == "top" && at(2) == "of" => (Relation::On, 3),
        "on" | "above" | "over" | "atop" => (Relation::On, 1),
        "to" if at(1) == "the" && matches!(at(2), "left" | "right") && at(3) == "of" => (
            if at(2) == "left" {
                Relation::LeftOf
            } else {
                Relation::RightOf
            },
            4,
        ),
        "left" if at(1) == "of" => (Relation::LeftOf, 2),
        "right" if at(1) == "of" => (Relation::RightOf, 2),
        "next" if at(1) == "to" => (Relation::Near, 2),
        "close" | "closer" | "near" | "parallel" if at(1) == "to" => (Relation::Near, 2),
        "in" if at(1) == "between" => (Relation::Near, 2),
        "between" | "beside" | "by" => (Relation::Near, 1),
        "near" if !at(1).is_empty() => (Relation::Near, 1),
        // "the pen in the cup": it rests in what holds it.
        "inside" => (Relation::On, 1),
        "in" if matches!(at(1), "the" | "a") && vocabulary::noun(at(2)).is_some() => {
            (Relation::On, 1)
        }
        _ => return None,
    })
}

impl Expression {
    /// The request with a later description of the same object folded in ("the cup", then "the red
    /// one"): what the later one says of the subject (noun, colours, place) and its relation replace
    /// the earlier's, what it leaves unsaid stays. Unknown words of both count.
    pub fn merged(&self, later: &Expression) -> Expression {
        let (a, b) = (&self.subject, &later.subject);
        let subject = Phrase {
            noun: if b.noun == "object" {
                a.noun.clone()
            } else {
                b.noun.clone()
            },
            colours: if b.colours.is_empty() {
                a.colours.clone()
            } else {
                b.colours.clone()
            },
            location: b.location.or(a.location),
        };
        let mut unknown = self.unknown.clone();
        unknown.extend(later.unknown.iter().cloned());
        let mut resolved = self.resolved.clone();
        resolved.extend(later.resolved.iter().cloned());
        Expression {
            text: format!("{}, {}", self.text, later.text),
            subject,
            relation: later.relation.clone().or_else(|| self.relation.clone()),
            resolved,
            unknown,
        }
    }

    /// Parses what the person said. A word that is neither an object, a colour, a place, a relation
    /// nor a filler is an error naming it: better to ask again than to ground half a sentence.
    pub fn parse(text: &str) -> Result<Expression, LanguageError> {
        Expression::parse_with(text, Unknown::Refuse)
    }

    /// Parses what the person said, reading a word outside the vocabulary as the known word
    /// `resolve` says it resembles (word vectors), and leaving out, listed in `unknown`, a word that
    /// resembles none: an unknown word lowers confidence, it never ends a request. Only a request
    /// that names nothing at all is an error.
    pub fn parse_lenient(text: &str, resolve: Resolver) -> Result<Expression, LanguageError> {
        Expression::parse_lenient_with(text, resolve, crate::lexicon::Lexicon::built_in())
    }

    /// `parse_lenient` with people's words for kinds from `lexicon` (the built-in one's
    /// `config/lexicon.json`, or one being learned and judged).
    pub fn parse_lenient_with(
        text: &str,
        resolve: Resolver,
        lexicon: &crate::lexicon::Lexicon,
    ) -> Result<Expression, LanguageError> {
        let (mut resolved, mut unknown) = (vec![], vec![]);
        let mut e = Expression::parse_with(
            text,
            Unknown::Resolve(resolve, lexicon, &mut resolved, &mut unknown),
        )?;
        e.resolved = resolved;
        e.unknown = unknown;
        Ok(e)
    }

    fn parse_with(text: &str, mut unknown: Unknown) -> Result<Expression, LanguageError> {
        let cleaned = cleaned(text);
        let mut all = tokens(&cleaned);
        if all.is_empty() {
            return Err(LanguageError::NoObject(text.to_string()));
        }
        // Words outside the vocabulary are read as the known words they resemble before the
        // relation is looked for: in "the tumbler under the box" the subject has its noun, and
        // "undeer" (a slip: `spelled`) is a relation. What resembles nothing is left to `phrase`.
        // People's own words for a kind come first (`Lexicon`: "the brush", "the teddy bear").
        if let Unknown::Resolve(resolve, lexicon, ref mut resolved, _) = unknown {
            for w in all.iter_mut() {
                if let Some(k) = lexicon.read(w) {
                    resolved.push((w.to_string(), k.to_string()));
                    *w = k;
                }
            }
            for w in all.iter_mut().filter(|w| !known(w)) {
                if let Some(k) = resolve(w) {
                    resolved.push((w.to_string(), k.to_string()));
                    *w = k;
                }
            }
        }
        // "the mouse near you": a place, nearest the robot the person speaks to.
        let mut i = 0;
        while i < all.len() {
            let near = matches!(
                all[i],
                "near" | "nearer" | "nearest" | "close" | "closer" | "closest"
            );
            let to_you = match (all.get(i + 1), all.get(i + 2)) {
                (Some(&"you"), _) => Some(2),
                (Some(&"to"), Some(&"you")) => Some(3),
                _ => None,
            };
            if let (true, Some(n)) = (near, to_you) {
                all.splice(i..i + n, ["nearest"]);
            }
            i += 1;
        }
        // "on the left", "in the middle", "at the back": a place, not a relation.
        let mut words: Vec<&str> = Vec::with_capacity(all.len());
        let mut i = 0;
        while i < all.len() {
            let w = all[i];
            let skip = 1 + usize::from(all.get(i + 1) == Some(&"the"));
            let place = all.get(i + skip).copied();
            let next = all.get(i + skip + 1).copied();
            let phrase_ends =
                next.is_none_or(|x| x == "side" || relation_at(&all, i + skip + 1).is_some());
            if matches!(w, "on" | "in" | "at" | "to")
                && place.is_some_and(|p| location(p).is_some())
                && phrase_ends
            {
                words.extend(place);
                i += skip + 1;
                continue;
            }
            words.push(w);
            i += 1;
        }
        // A relation only after the subject's noun: "hand over the cup" is a request, not "over".
        let has_noun = |ws: &[&str]| {
            ws.iter().any(|w| {
                vocabulary::noun(w).is_some() || vocabulary::colour(w).is_some() || *w == "one"
            })
        };
        let split = (0..words.len()).find_map(|i| {
            relation_at(&words, i)
                .filter(|_| has_noun(&words[..i]))
                .map(|(r, n)| (i, r, n))
        });
        let (subject_words, relation) = match split {
            Some((i, r, n)) => (&words[..i], Some((r, &words[i + n..]))),
            None => (&words[..], None),
        };
        let subject = phrase(subject_words, text, &mut unknown)?;
        let relation = match relation {
            None => None,
            // "the cup under the gizmo": the relation's object is unknown, the cup is not.
            Some((r, rest)) => match phrase(rest, text, &mut unknown) {
                Ok(p) => Some((r, p)),
                Err(LanguageError::NoObject(_)) if matches!(unknown, Unknown::Resolve(..)) => None,
                Err(e) => return Err(e),
            },
        };
        Ok(Expression {
            text: text.to_string(),
            subject,
            relation,
            resolved: vec![],
            unknown: vec![],
        })
    }
}

fn phrase(words: &[&str], text: &str, unknown: &mut Unknown) -> Result<Phrase, LanguageError> {
    // "with ..." describes a part of the object: its colours count, its noun does not.
    let (main, with) = match words.iter().position(|w| *w == "with") {
        Some(k) => (&words[..k], &words[k + 1..]),
        None => (words, &words[..0]),
    };
    let content: Vec<&str> = main
        .iter()
        .enumerate()
        .filter(|(k, w)| {
            !(FILLERS.contains(w) || (**w == "can" && main.get(k + 1) == Some(&"you")))
        })
        .map(|(_, w)| *w)
        .collect();
    let mut noun: Option<&str> = None;
    let mut colours = vec![];
    let mut loc = None;
    let mut said_something = false;
    for (k, said) in content.iter().enumerate() {
        let last = k + 1 == content.len();
        let known = vocabulary::noun(said).is_some()
            || vocabulary::colour(said).is_some()
            || location(said).is_some()
            || said.chars().all(|c| c.is_ascii_digit());
        // Leniently, what resembles a known word was read as it before the phrases were cut
        // (`parse_with`); what is still unknown resembles nothing.
        let w: &str = match unknown {
            _ if known => said,
            Unknown::Refuse => said,
            Unknown::Resolve(_, _, _, ref mut left_out) => {
                left_out.push(said.to_string());
                said_something = true;
                continue;
            }
        };
        // "orange" is the fruit when it ends the phrase, else a colour; same for "can".
        if let Some(n) = vocabulary::noun(w).filter(|_| last || vocabulary::colour(w).is_none()) {
            noun = Some(n.name);
        } else if let Some(c) = vocabulary::colour(w) {
            colours.push(c.to_string());
        } else if let Some(l) = location(w) {
            loc = Some(l);
        } else if w.chars().all(|c| c.is_ascii_digit()) {
            continue;
        } else {
            return Err(LanguageError::UnknownWord {
                word: w.to_string(),
                text: text.to_string(),
            });
        }
    }
    for w in with {
        if let Some(c) = vocabulary::colour(w) {
            colours.push(c.to_string());
        } else if let Unknown::Resolve(_, _, _, ref mut left_out) = unknown {
            // A part's name ("with a metal lid") describes, it does not name the object.
            if !(FILLERS.contains(w) || vocabulary::noun(w).is_some()) {
                left_out.push(w.to_string());
            }
        } else if !(FILLERS.contains(w) || vocabulary::noun(w).is_some()) {
            return Err(LanguageError::UnknownWord {
                word: w.to_string(),
                text: text.to_string(),
            });
        }
    }
    let noun = match noun {
        Some(n) => n.to_string(),
        None if !colours.is_empty() || loc.is_some() || said_something => "object".to_string(),
        None => return Err(LanguageError::NoObject(text.to_string())),
    };
    Ok(Phrase {
        noun,
        colours,
        location: loc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_later_description_folds_into_the_request() {
        let first = Expression::parse("the box under the knife").unwrap();
        // "the blue one": the colour joins; the noun and the relation stay.
        let m = first.merged(&Expression::parse("the blue one").unwrap());
        assert_eq!(m.subject.noun, "box");
        assert_eq!(m.subject.colours, vec!["blue"]);
        assert_eq!(
            m.relation.as_ref().map(|r| (r.0, r.1.noun.as_str())),
            Some((Relation::Under, "knife"))
        );
        // A new place and relation replace the old; a new noun too.
        let m = m.merged(&Expression::parse("the cup on the left next to the bottle").unwrap());
        assert_eq!(m.subject.noun, "cup");
        assert_eq!(m.subject.colours, vec!["blue"]);
        assert_eq!(m.subject.location, Some(Location::Left));
        assert_eq!(
            m.relation.as_ref().map(|r| (r.0, r.1.noun.as_str())),
            Some((Relation::Near, "bottle"))
        );
        assert_eq!(
            m.text,
            "the box under the knife, the blue one, the cup on the left next to the bottle"
        );
    }

    #[test]
    fn the_papers_examples_parse() {
        let e = Expression::parse("Pass me the remote under the book").unwrap();
        assert_eq!(e.subject.noun, "remote");
        let (r, o) = e.relation.unwrap();
        assert_eq!(r, Relation::Under);
        assert_eq!(o.noun, "notebook");
        let e = Expression::parse("the left red cup").unwrap();
        assert_eq!(e.subject.colours, vec!["red"]);
        assert_eq!(e.subject.location, Some(Location::Left));
        let e = Expression::parse("the cup to the right of the bottle").unwrap();
        assert_eq!(e.relation.unwrap().0, Relation::RightOf);
        let e = Expression::parse("bottle with a pink cap").unwrap();
        assert_eq!(
            (e.subject.noun.as_str(), e.subject.colours),
            ("bottle", vec!["pink".to_string()])
        );
        let e = Expression::parse("the orange").unwrap();
        assert_eq!(e.subject.noun, "orange");
        let e = Expression::parse("the orange box on top of the notebook").unwrap();
        assert_eq!(e.subject.colours, vec!["orange"]);
        assert_eq!(e.relation.unwrap().0, Relation::On);
        let e = Expression::parse("can you pass me the can").unwrap();
        assert_eq!(e.subject.noun, "can");
        let e = Expression::parse("the red one").unwrap();
        assert_eq!(e.subject.noun, "object");
        // Places said with a preposition, requests with "over", apostrophes.
        let e = Expression::parse("the cup on the left").unwrap();
        assert_eq!(
            (e.subject.noun.as_str(), e.subject.location),
            ("cup", Some(Location::Left))
        );
        assert!(e.relation.is_none());
        let e = Expression::parse("the one on the left").unwrap();
        assert_eq!(
            (e.subject.noun.as_str(), e.subject.location),
            ("object", Some(Location::Left))
        );
        let e = Expression::parse("the cup in the middle").unwrap();
        assert_eq!(e.subject.location, Some(Location::Middle));
        let e = Expression::parse("the bottle at the back").unwrap();
        assert_eq!(e.subject.location, Some(Location::Back));
        let e = Expression::parse("the cup on the left side under the book").unwrap();
        assert_eq!(e.subject.location, Some(Location::Left));
        assert_eq!(e.relation.unwrap().0, Relation::Under);
        let e = Expression::parse("Hand over the cup, please!").unwrap();
        assert_eq!(e.subject.noun, "cup");
        assert!(e.relation.is_none());
        let e = Expression::parse("I'd like the cup on the book").unwrap();
        assert_eq!(e.relation.unwrap().0, Relation::On);
        let e = Expression::parse("can you give me the knife next to the apple").unwrap();
        assert_eq!(e.subject.noun, "knife");
        let (r, other) = e.relation.unwrap();
        assert_eq!((r, other.noun.as_str()), (Relation::Near, "apple"));
    }

    #[test]
    fn lenient_parsing_reads_unknown_words_as_what_they_resemble_or_leaves_them_out() {
        let resolve: Resolver = &|w| match w {
            "tumbler" => Some("cup"),
            "crimson" => Some("red"),
            _ => None,
        };
        let e = Expression::parse_lenient("The CRIMSON tumbler, please!", resolve).unwrap();
        assert_eq!(
            (e.subject.noun.as_str(), e.subject.colours.clone()),
            ("cup", vec!["red".into()])
        );
        assert_eq!(
            e.resolved,
            vec![
                ("crimson".into(), "red".into()),
                ("tumbler".into(), "cup".into())
            ]
        );
        let e = Expression::parse_lenient("the gizmo", resolve).unwrap();
        assert_eq!(
            (e.subject.noun.as_str(), e.unknown.clone()),
            ("object", vec!["gizmo".into()])
        );
        let e = Expression::parse_lenient("the metal cup under the doohickey", resolve).unwrap();
        assert_eq!(e.subject.noun, "cup");
        // Under something, whatever it is.
        assert_eq!(
            e.relation.map(|(r, o)| (r, o.noun)),
            Some((Relation::Under, "object".into()))
        );
        let e = Expression::parse_lenient("the cup under", resolve).unwrap();
        assert!(e.relation.is_none());
        let e = Expression::parse_lenient("the metal cup under the doohickey", resolve).unwrap();
        assert_eq!(
            e.unknown,
            vec!["metal".to_string(), "doohickey".to_string()]
        );
        assert!(matches!(
            Expression::parse_lenient("?!", resolve),
            Err(LanguageError::NoObject(_))
        ));
        assert!(matches!(
            Expression::parse_lenient("", resolve),
            Err(LanguageError::NoObject(_))
        ));
        // Hyphens alone are punctuation too (found by tests/parsers.rs's property); inside a word
        // they stay.
        for t in ["-", " -- - ", "-?-"] {
            assert!(
                matches!(
                    Expression::parse_lenient(t, resolve),
                    Err(LanguageError::NoObject(_))
                ),
                "{t:?}"
            );
        }
        let e = Expression::parse_lenient("the t-shirt", resolve).unwrap();
        assert_eq!(e.unknown, vec!["t-shirt".to_string()]);
        let words = resolvable_words();
        for w in ["cup", "mugs", "red", "gray", "leftmost", "rear"] {
            assert!(words.contains(&w), "{w}");
        }
        // Every resolvable word parses on its own (a resolver may return any of them).
        for w in words {
            assert!(Expression::parse(&format!("the {w}")).is_ok(), "{w}");
        }
    }

    #[test]
    fn unknown_words_and_empty_requests_are_named() {
        let e = Expression::parse("the gizmo").unwrap_err();
        assert_eq!(
            e,
            LanguageError::UnknownWord {
                word: "gizmo".into(),
                text: "the gizmo".into()
            }
        );
        assert!(e.to_string().contains("'gizmo'"));
        assert!(matches!(
            Expression::parse("please"),
            Err(LanguageError::NoObject(_))
        ));
        assert!(matches!(
            Expression::parse("  "),
            Err(LanguageError::NoObject(_))
        ));
        assert!(matches!(
            Expression::parse("the cup under"),
            Err(LanguageError::NoObject(_))
        ));
    }

    /// People's phrasings from the label-only scenes (their grounding.json), each read as meant.
    #[test]
    fn the_label_only_scenes_phrasings_read_as_meant() {
        let none: Resolver = &|_| None;
        let read = |t: &str, resolve: Resolver| Expression::parse_lenient(t, resolve).unwrap();
        let rel = |e: &Expression| e.relation.as_ref().map(|(r, p)| (*r, p.noun.clone()));
        for (text, subject, relation, noun) in [
            (
                "the box in between the two cups",
                "box",
                Relation::Near,
                "cup",
            ),
            (
                "the mouse in bewteen the two apples",
                "mouse",
                Relation::Near,
                "apple",
            ),
            (
                "the remote close to the orange cup",
                "remote",
                Relation::Near,
                "cup",
            ),
            (
                "the carrot parallel to the spoon",
                "carrot",
                Relation::Near,
                "spoon",
            ),
            (
                "the bottle inside the yellow cup",
                "bottle",
                Relation::On,
                "cup",
            ),
            ("the pen in the cup", "pen", Relation::On, "cup"),
            (
                "the mouse undeer the remote",
                "mouse",
                Relation::Under,
                "remote",
            ),
            ("the sppon on the mouse", "spoon", Relation::On, "mouse"),
            (
                "the red to the right of the white remote",
                "object",
                Relation::RightOf,
                "remote",
            ),
        ] {
            let e = read(text, &|w| spelled(w));
            assert_eq!(e.subject.noun, subject, "{text}");
            assert_eq!(rel(&e), Some((relation, noun.to_string())), "{text}");
        }
        let e = read("the mouse near you", none);
        assert_eq!((e.subject.location, rel(&e)), (Some(Location::Front), None));
        let e = read("the pen closest to you", none);
        assert_eq!((e.subject.location, rel(&e)), (Some(Location::Front), None));
        assert_eq!(
            read("the bottom mouse", none).subject.location,
            Some(Location::Front)
        );
        assert_eq!(
            read("the closer pen", none).subject.location,
            Some(Location::Front)
        );
        let e = read("the top-right pen", none);
        assert_eq!(
            (e.subject.noun.as_str(), e.subject.location),
            ("pen", Some(Location::Right))
        );
        assert!(e.unknown.is_empty(), "{:?}", e.unknown);
        // A word read as what it resembles gives the subject its noun before the relation is looked
        // for: the cup is under the box, not the box the subject.
        let e = read("the tumbler under the box", &|w| {
            (w == "tumbler").then_some("cup")
        });
        assert_eq!(e.subject.noun, "cup");
        assert_eq!(rel(&e), Some((Relation::Under, "box".to_string())));
        assert_eq!(e.resolved, vec![("tumbler".to_string(), "cup".to_string())]);
        // "on top of", "next to" and the known places stay as they were.
        let e = read("the pen on top of the remote controller", none);
        assert_eq!(
            (e.subject.noun.as_str(), rel(&e)),
            ("pen", Some((Relation::On, "remote".into())))
        );
        let e = read("the cup on the left", none);
        assert_eq!((e.subject.location, rel(&e)), (Some(Location::Left), None));
    }

    #[test]
    fn a_slip_is_the_one_word_it_is_a_letter_away_from() {
        assert_eq!(spelled("sppon"), Some("spoon"));
        assert_eq!(spelled("noteboook"), Some("notebook"));
        assert_eq!(spelled("carot"), Some("carrot"));
        assert_eq!(spelled("undeer"), Some("under"));
        assert_eq!(spelled("bewteen"), Some("between"));
        assert_eq!(spelled("bule"), Some("blue"));
        // Known words, short words and words a slip from nothing are left alone.
        assert_eq!(spelled("spoon"), None);
        assert_eq!(spelled("cpu"), None);
        assert_eq!(spelled("gizmo"), None);
    }
}
