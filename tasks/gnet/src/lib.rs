//! G-Net and its objectness, trained here (no image-text model ships in any installable package): the
//! labelled real scenes and expressions generated from their labels in; a score in [0, 1] per
//! candidate out, deterministic and independent of the candidates' order. The language side reads
//! any word through GloVe vectors (a registry package's, converted by tools/weights/convert_glove.py).

pub mod caption;
pub mod caption_eval;
pub mod category;
pub mod compose;
pub mod data;
pub mod depth_relations;
pub mod eval;
pub mod features;
pub mod generate;
pub mod grounding;
pub mod lda;
pub mod model;
pub mod nn;
pub mod objectness;
pub mod pairs;
pub mod query;
pub mod relate;
pub mod rnet;
pub mod train;
pub mod words;

pub use grounding::{Grounding, Seen};
pub use query::Query;
pub use train::{GNet, TrainConfig};
pub use words::WordVectors;

#[derive(Debug, thiserror::Error)]
pub enum GnetError {
    #[error("{0}")]
    Invalid(String),
}

impl From<candle_core::Error> for GnetError {
    fn from(e: candle_core::Error) -> Self {
        GnetError::Invalid(e.to_string())
    }
}
