//! G-Net and Q-Net as the appliance runs them on a camera frame: the features of every proposal are
//! pooled once, the objectness picks the candidates among them, every tracked object is scored
//! against what the person said, and each gets a critiqued caption for the robot's questions.

use image::RgbImage;
use invigorate_language::{Expression, LanguageError};
use invigorate_vision::efficientnet::{CropSettings, EfficientNetLite0};
use invigorate_vision::nanodet::Frame;
use std::sync::Arc;

use crate::caption::{self, Captioned};
use crate::data::Rel;
use crate::depth_relations::DepthRelations;
use crate::features::{box_features, encode_appearance, BoxFeatures};
use crate::query::Query;
use crate::rnet::{PairSet, RNet};
use crate::train::{GNet, Heard};
use crate::words::WordVectors;
use crate::GnetError;

pub struct Grounding {
    pub net: GNet,
    pub words: WordVectors,
    /// R-Net, where its weights are booted: what lies on what among the tracked objects.
    pub rnet: Option<RNet>,
    /// R-Net's depth half, where its weights are booted: what lies on what from the point cloud.
    pub depth: Option<DepthRelations>,
    /// The ImageNet crop encoder, where the category head reads the boxes' appearance.
    pub encoder: Option<Arc<EfficientNetLite0>>,
}

/// What the networks see of one frame: the features of each of the detector's proposals.
pub struct Seen {
    pub proposals: Vec<BoxFeatures>,
    pub image: (u32, u32),
}

impl Grounding {
    pub fn new(net: GNet, words: WordVectors) -> Grounding {
        Grounding {
            net,
            words,
            rnet: None,
            depth: None,
            encoder: None,
        }
    }

    pub fn with_encoder(mut self, encoder: Arc<EfficientNetLite0>) -> Grounding {
        self.encoder = Some(encoder);
        self
    }

    /// How the category head wants boxes cropped for the encoder; None where it reads no appearance.
    pub fn crops(&self) -> Option<&CropSettings> {
        self.net.category.appearance.as_ref()
    }

    /// Fills the appearance of those of `feats` that lack it, where the category head reads it
    /// (the appliance keeps each track's and encodes a box once per track); the number encoded.
    pub fn encode_missing(
        &self,
        img: &RgbImage,
        feats: &mut [BoxFeatures],
    ) -> Result<usize, GnetError> {
        let Some(crops) = self.crops() else {
            return Ok(0);
        };
        let encoder = self.encoder.as_ref().ok_or_else(|| {
            GnetError::Invalid(
                "G-Net's category head reads the crop encoder's appearance ('efficientnet-lite0'), which is not loaded".into(),
            )
        })?;
        let missing: Vec<&mut BoxFeatures> = feats
            .iter_mut()
            .filter(|f| f.appearance.len() != crops.len())
            .collect();
        let n = missing.len();
        encode_appearance(encoder, crops, img, missing)?;
        Ok(n)
    }

    pub fn with_depth_relations(mut self, depth: DepthRelations) -> Grounding {
        self.depth = Some(depth);
        self
    }

    pub fn with_rnet(mut self, rnet: RNet) -> Grounding {
        self.rnet = Some(rnet);
        self
    }

    /// R-Net's `[P(i on j), P(i under j), P(neither)]` for every ordered pair of the boxes of
    /// `feats` (from `features`), `[i * n + j]`; None without R-Net.
    pub fn relations(
        &self,
        frame: &Frame,
        img: &RgbImage,
        feats: &[BoxFeatures],
    ) -> Option<Result<Vec<[f32; 3]>, GnetError>> {
        let rnet = self.rnet.as_ref()?;
        let Some(maps) = frame.features.as_ref() else {
            return Some(Err(GnetError::Invalid(
                "the detector's frame has no feature maps".into(),
            )));
        };
        let n = feats.len();
        let set = PairSet::new(
            maps,
            img,
            feats.iter().map(|f| f.bbox).collect(),
            feats.iter().map(BoxFeatures::visual).collect(),
            vec![vec![Rel::None; n]; n],
        );
        Some(rnet.relations(&set))
    }

    /// What the person said, any word accepted (an unknown one is listed and lowers confidence); only
    /// an empty or punctuation-only request is refused.
    pub fn parse(&self, text: &str) -> Result<Expression, LanguageError> {
        Expression::parse_lenient(text, &|w| self.words.read(w))
    }

    /// Pools the features of every proposal of the frame (once per frame).
    pub fn see(&self, frame: &Frame, img: &RgbImage) -> Result<Seen, GnetError> {
        let boxes: Vec<[f64; 4]> = frame.proposals.iter().map(|p| p.bbox).collect();
        Ok(Seen {
            proposals: box_features(frame, img, &boxes)?,
            image: (img.width(), img.height()),
        })
    }

    /// Indices of the frame's proposals kept as candidates (most likely first).
    pub fn candidates(&self, frame: &Frame, seen: &Seen) -> Vec<usize> {
        let props: Vec<(&BoxFeatures, f32)> = seen
            .proposals
            .iter()
            .zip(&frame.proposals)
            .map(|(f, p)| (f, p.score))
            .collect();
        self.net
            .objectness
            .keep(&props)
            .into_iter()
            .map(|(i, _)| i)
            .collect()
    }

    /// Features of `boxes` (image pixels): a proposal's own where the box is one, pooled otherwise.
    pub fn features(
        &self,
        frame: &Frame,
        img: &RgbImage,
        seen: &Seen,
        boxes: &[[f64; 4]],
    ) -> Result<Vec<BoxFeatures>, GnetError> {
        let missing: Vec<[f64; 4]> = boxes
            .iter()
            .filter(|b| !seen.proposals.iter().any(|p| p.bbox == **b))
            .copied()
            .collect();
        let mut pooled = box_features(frame, img, &missing)?.into_iter();
        boxes
            .iter()
            .map(|b| match seen.proposals.iter().find(|p| p.bbox == *b) {
                Some(p) => Some(p.clone()),
                None => pooled.next(),
            })
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| GnetError::Invalid("fewer pooled features than boxes".into()))
    }

    /// Scores in [0, 1] of `expression` for each candidate.
    pub fn scores(
        &self,
        expression: &Expression,
        candidates: &[BoxFeatures],
        image: (u32, u32),
    ) -> Result<Vec<f32>, GnetError> {
        Ok(self.hear(expression, candidates, image)?.scores)
    }

    /// `scores`, with the grounding of the expression's context phrase ("the knife" of "the box
    /// under the knife") over the same candidates.
    pub fn hear(
        &self,
        expression: &Expression,
        candidates: &[BoxFeatures],
        image: (u32, u32),
    ) -> Result<Heard, GnetError> {
        let refs: Vec<&BoxFeatures> = candidates.iter().collect();
        self.net
            .hear(&Query::new(expression, &self.words), &refs, image)
    }

    /// A critiqued caption for each candidate, with how the person is expected to take it.
    pub fn captions(
        &self,
        candidates: &[BoxFeatures],
        image: (u32, u32),
    ) -> Result<Vec<Captioned>, GnetError> {
        let refs: Vec<&BoxFeatures> = candidates.iter().collect();
        caption::captions(&self.net, &self.words, &refs, image)
    }
}
