//! Transport: the Zenoh session, key expressions, ROS 1 codecs for zenoh-bridge-ros1, the robot link.

pub mod access;
pub mod keys;
pub mod link;
pub mod qos;
pub mod ros1;
pub mod session;

pub use access::{ZenohAccess, ZenohAuth};
pub use link::RobotLink;
pub use session::ZenohSettings;

#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("config: {0}")]
    Config(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The controller stayed silent past the deadline while the robot was heard: the cancel went
    /// out (what the controller made of it, only its next result could say).
    #[error("{controller}: no result within {after_ms} ms (cancel sent)")]
    Timeout { controller: String, after_ms: u64 },
    /// Nothing is heard from the robot any more (no joint state for `silent_ms`): whether the cancel
    /// reached it is unknown, or known not to have (no peer to carry it).
    #[error(
        "robot link lost: no joint state for {silent_ms} ms during the {controller} goal; {}; the arm may still be moving",
        if *delivered { "a cancel was sent, but nothing confirms it arrived" } else { "the cancel could not be delivered (no Zenoh peer is connected)" }
    )]
    LinkLost {
        controller: String,
        silent_ms: u64,
        delivered: bool,
    },
    #[error("{controller}: {} (status {status}), error code {code}: {text}", ros1::status::name(*status))]
    ControllerFailed {
        controller: String,
        status: u8,
        code: i32,
        text: String,
    },
    #[error("decode: {0}")]
    Decode(#[from] ros1::DecodeError),
}
