//! Language: what the person says, parsed into the parts a grounder scores (subject noun, colours,
//! location, a relation to another object), and the lexical grounder that stands in for G-Net on real
//! images until the grounding network lands. Both are pure and deterministic.

pub mod cider;
pub mod expression;
pub mod lexical;
pub mod lexicon;
pub mod vocabulary;

pub use expression::{Expression, Location, Phrase, Relation};
pub use lexical::{Candidate, LexicalGrounder};

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum LanguageError {
    #[error("'{word}' in \"{text}\" is not a word the robot knows (an object name, colour, place or relation)")]
    UnknownWord { word: String, text: String },
    #[error("\"{0}\" names no object (say which object, e.g. \"the red cup\")")]
    NoObject(String),
}
