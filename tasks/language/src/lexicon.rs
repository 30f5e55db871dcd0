//! Words people call a kind by that the built-in vocabulary reads otherwise, learned from their
//! expressions with the labelled class of the object each meant ("the brush" for a toothbrush, "the
//! teddy bear" or "the stuffed animal" for what the labels call a toy). `invigorate train words`
//! learns it from the label-only scenes' 1,016 expressions and writes `config/lexicon.json`, which
//! the lenient parser reads (built in).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::expression::{location, Expression};
use crate::vocabulary::{self, FILLERS};

/// A word becomes a synonym when people said it of one class at least this often ...
pub const MIN_USES: usize = 2;
/// ... and for that class in at least this share of its uses in a subject.
pub const MIN_SHARE: f64 = 0.8;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Lexicon {
    /// Said word -> the vocabulary noun (its name) it means.
    pub synonyms: BTreeMap<String, String>,
    /// Per synonym: (uses for its class, uses in a subject).
    pub evidence: BTreeMap<String, (usize, usize)>,
    /// What it was learned from.
    pub source: String,
}

/// The words of a subject: up to the first word that starts a relation or a part ("with").
fn subject_words(text: &str) -> Vec<String> {
    let cleaned = crate::expression::cleaned(text);
    let words = crate::expression::tokens(&cleaned);
    // A relation's word, a part's ("with") or a place's preposition ends the subject.
    let stop = |w: &str| {
        crate::expression::RELATION_WORDS.contains(&w)
            || matches!(
                w,
                "with" | "on" | "in" | "to" | "at" | "by" | "of" | "behind"
            )
    };
    words
        .into_iter()
        .take_while(|w| !stop(w))
        .map(str::to_string)
        .collect()
}

impl Lexicon {
    /// Learned from `(expression, labelled class)` pairs: every word of a subject that is no
    /// colour, place or filler, said of one vocabulary class `MIN_USES` times and in `MIN_SHARE`
    /// of its uses, in `MIN_USES` of which the parser alone read the subject as another noun.
    pub fn learn(examples: &[(String, String)], source: &str) -> Lexicon {
        // word -> class -> uses; and how often the word's subject was misread.
        let mut uses: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
        let mut misread: BTreeMap<(String, String), usize> = BTreeMap::new();
        for (text, class) in examples {
            if !vocabulary::NOUNS.iter().any(|n| n.name == class) {
                continue;
            }
            let read = Expression::parse_lenient_with(text, &|_| None, &Lexicon::default())
                .map(|e| e.subject.noun)
                .unwrap_or_default();
            for w in subject_words(text) {
                // "the thing" names no kind, whatever it was said of.
                let plain = FILLERS.contains(&w.as_str())
                    || vocabulary::noun(&w).is_some_and(|n| n.name == "object")
                    || vocabulary::colour(&w).is_some()
                    || location(&w).is_some()
                    || w.chars().all(|c| c.is_ascii_digit());
                if plain {
                    continue;
                }
                *uses
                    .entry(w.clone())
                    .or_default()
                    .entry(class.clone())
                    .or_default() += 1;
                if read != *class {
                    *misread.entry((w, class.clone())).or_default() += 1;
                }
            }
        }
        let mut lex = Lexicon {
            source: source.to_string(),
            ..Default::default()
        };
        for (w, per) in uses {
            let total: usize = per.values().sum();
            let Some((class, &n)) = per.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            else {
                continue;
            };
            let already = vocabulary::noun(&w).is_some_and(|v| v.name == class);
            let share = n as f64 / total as f64;
            let wrong = misread
                .get(&(w.clone(), class.clone()))
                .copied()
                .unwrap_or(0);
            if n >= MIN_USES && share >= MIN_SHARE && !already && wrong >= MIN_USES {
                lex.synonyms.insert(w.clone(), class.clone());
                lex.evidence.insert(w, (n, total));
            }
        }
        lex
    }

    /// The learned lexicon the robot hears with (`config/lexicon.json`, built in).
    pub fn built_in() -> &'static Lexicon {
        static LEX: std::sync::OnceLock<Lexicon> = std::sync::OnceLock::new();
        LEX.get_or_init(|| {
            serde_json::from_str(include_str!("../../../config/lexicon.json"))
                .expect("config/lexicon.json is a lexicon")
        })
    }

    /// The vocabulary word `word` is read as, where it is a learned synonym.
    pub fn read(&self, word: &str) -> Option<&'static str> {
        let class = self.synonyms.get(word)?;
        vocabulary::NOUNS
            .iter()
            .find(|n| n.name == class)
            .and_then(|n| n.words.first().copied())
    }
}

/// Of `(expression, labelled class)` pairs, how many the lenient parser with `lexicon` reads with
/// the labelled class as the subject's noun.
pub fn nouns_right(
    examples: &[(String, String)],
    resolve: crate::expression::Resolver,
    lexicon: &Lexicon,
) -> usize {
    examples
        .iter()
        .filter(|(t, c)| {
            Expression::parse_lenient_with(t, resolve, lexicon).is_ok_and(|e| e.subject.noun == *c)
        })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ex(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect()
    }

    #[test]
    fn a_word_said_of_one_class_the_parser_misreads_becomes_its_synonym() {
        let lex = Lexicon::learn(
            &ex(&[
                ("the brush", "toothbrush"),
                ("the blue brush on the box", "toothbrush"),
                ("the brush near the cup", "toothbrush"),
                // Said once of something else: 3 of 4 is under the share.
                ("the brush", "spoon"),
                ("the teddy bear", "toy"),
                ("the brown teddy bear", "toy"),
                // A word the vocabulary already reads right is no synonym.
                ("the red cup", "cup"),
                ("the cup", "cup"),
                // Nor a word said once, nor one the parser reads right with it, nor "thing".
                ("the long thing", "knife"),
                ("the thing", "knife"),
                ("the shiny gadget", "mouse"),
                ("the black remote controller", "remote"),
                ("the remote controller", "remote"),
            ]),
            "test",
        );
        assert_eq!(lex.synonyms.get("teddy").map(String::as_str), Some("toy"));
        assert_eq!(lex.synonyms.get("bear").map(String::as_str), Some("toy"));
        assert_eq!(lex.evidence.get("teddy"), Some(&(2, 2)));
        assert!(
            !lex.synonyms.contains_key("brush"),
            "3 of 4 is under the share"
        );
        for w in [
            "cup",
            "red",
            "gadget",
            "shiny",
            "controller",
            "the",
            "box",
            "thing",
            "long",
        ] {
            assert!(!lex.synonyms.contains_key(w), "{w}");
        }
        assert_eq!(lex.read("teddy"), Some("toy"));
        assert_eq!(lex.read("cup"), None);
    }

    #[test]
    fn the_built_in_lexicon_reads() {
        let lex = Lexicon::built_in();
        for (w, c) in &lex.synonyms {
            let read = lex.read(w).expect(w);
            assert_eq!(vocabulary::noun(read).map(|n| n.name), Some(c.as_str()));
        }
    }
}
