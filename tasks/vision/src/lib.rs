//! Vision: O-Net. The NanoDet detector (converted from a registry package, run in candle), its
//! decoding into class-agnostic proposals with COCO class hints and colour names, and the object pool
//! tracker that keeps ids stable across steps.

pub mod assignment;
pub mod colour;
pub mod efficientnet;
pub mod eval;
pub mod grasp;
pub mod nanodet;
pub mod pool;
pub mod real_scenes;
pub mod resample;
pub mod roi;
pub mod segment;
pub mod stacking;

pub use assignment::assign;
pub use pool::{ObjectPool, PoolConfig, Proposal, Track};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VisionError {
    #[error("{0}")]
    Invalid(String),
}

impl From<candle_core::Error> for VisionError {
    fn from(e: candle_core::Error) -> Self {
        VisionError::Invalid(e.to_string())
    }
}
