//! G-Net as the appliance runs it on a camera frame: the objectness picks the candidates among the
//! detector's proposals, and every tracked object is scored against what the person said.

use image::RgbImage;
use invigorate_language::{Expression, LanguageError};
use invigorate_vision::nanodet::Frame;

use crate::features::{box_features, BoxFeatures};
use crate::query::Query;
use crate::train::GNet;
use crate::words::WordVectors;
use crate::GnetError;

pub struct Grounding {
    pub net: GNet,
    pub words: WordVectors,
}

impl Grounding {
    /// What the person said, any word accepted (an unknown one is listed and lowers confidence); only
    /// an empty or punctuation-only request is refused.
    pub fn parse(&self, text: &str) -> Result<Expression, LanguageError> {
        Expression::parse_lenient(text, &|w| self.words.resolve(w))
    }

    /// Indices of the frame's proposals kept as candidates (most likely first).
    pub fn candidates(&self, frame: &Frame, img: &RgbImage) -> Result<Vec<usize>, GnetError> {
        let boxes: Vec<[f64; 4]> = frame.proposals.iter().map(|p| p.bbox).collect();
        let feats = box_features(frame, img, &boxes)?;
        let props: Vec<(&BoxFeatures, f32)> = feats
            .iter()
            .zip(&frame.proposals)
            .map(|(f, p)| (f, p.score))
            .collect();
        Ok(self
            .net
            .objectness
            .keep(&props)
            .into_iter()
            .map(|(i, _)| i)
            .collect())
    }

    /// Scores in [0, 1] of `expression` for each of `boxes` (image pixels) in the frame.
    pub fn scores(
        &self,
        expression: &Expression,
        frame: &Frame,
        img: &RgbImage,
        boxes: &[[f64; 4]],
    ) -> Result<Vec<f32>, GnetError> {
        let feats = box_features(frame, img, boxes)?;
        let refs: Vec<&BoxFeatures> = feats.iter().collect();
        self.net.scores(
            &Query::new(expression, &self.words),
            &refs,
            (img.width(), img.height()),
        )
    }
}
