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
    #[error("{controller}: no result within {after_ms} ms (goal cancelled, robot stopped)")]
    Timeout { controller: String, after_ms: u64 },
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
