//! NanoDet-g-416: the TF.js package's graph converted to safetensors, the network in candle, and
//! NanoDet's own preprocessing and GFL decoding.

pub mod convert;
pub mod model;
pub mod nhwc;
pub mod tfjs;

pub use model::{Config, NanoDet, RawOutputs};
pub mod decode;
pub mod detector;
pub mod labels;
pub mod preprocess;

pub use detector::{rescore, Detector, DetectorConfig, Frame, RawLevels};
