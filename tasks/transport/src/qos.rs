//! Which traffic goes first when one link carries both: controller goals, cancels, results and the
//! person's answers on a high priority that blocks rather than drops; camera frames on a low one that
//! is dropped when the link is congested (a newer frame follows in tens of milliseconds, a lost goal
//! never comes back). Zenoh keeps a transmission queue per priority and empties the higher first, so
//! no camera load can delay a goal on its way out.

use zenoh::qos::{CongestionControl, Priority};

/// Goals, cancels, results, questions and answers.
pub const CONTROL: Priority = Priority::InteractiveHigh;
/// Head-camera images and clouds.
pub const CAMERA: Priority = Priority::DataLow;

/// Puts a control message: high priority, never dropped, not batched behind other traffic.
pub async fn put_control(
    session: &zenoh::Session,
    key: String,
    payload: Vec<u8>,
) -> zenoh::Result<()> {
    session
        .put(key, payload)
        .priority(CONTROL)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .await
}

/// Puts a camera message: low priority, dropped rather than queued when the link is congested.
pub async fn put_camera(
    session: &zenoh::Session,
    key: String,
    payload: impl Into<zenoh::bytes::ZBytes>,
) -> zenoh::Result<()> {
    session
        .put(key, payload)
        .priority(CAMERA)
        .congestion_control(CongestionControl::Drop)
        .await
}
