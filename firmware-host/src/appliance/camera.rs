//! Camera-in for a real robot: a sensor_msgs/Image payload (as zenoh-bridge-ros1 relays it) to the
//! RGB image the detector takes.

use image::RgbImage;
use invigorate_transport::ros1;

/// Decodes the message and converts its pixels; a damaged message or an unknown encoding is an error
/// naming what was wrong.
pub fn rgb_from_message(payload: &[u8]) -> anyhow::Result<RgbImage> {
    let im = ros1::decode_image(payload)?;
    Ok(invigorate_vision::nanodet::preprocess::rgb_from_encoded(
        im.width,
        im.height,
        &im.encoding,
        im.step,
        &im.data,
    )?)
}
