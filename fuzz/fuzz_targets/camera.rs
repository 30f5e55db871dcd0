//! The head camera's decoders as the appliance runs them: a sensor_msgs/Image to RGB pixels (every
//! encoding the driver may send), and a sensor_msgs/PointCloud2 to points moved into the base frame.
//! The first byte picks which. No input may panic; a decoded image has the pixels its size says.
#![no_main]

use invigorate::appliance::camera::rgb_from_message;
use invigorate::appliance::real_perception::cloud_to_base;
use invigorate_transport::ros1;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, b)) = data.split_first() else {
        return;
    };
    if which % 2 == 0 {
        if let Ok(im) = rgb_from_message(b) {
            assert_eq!(
                im.as_raw().len(),
                im.width() as usize * im.height() as usize * 3
            );
        }
    } else if let Ok(c) = ros1::decode_point_cloud(b) {
        let camera = nalgebra::Isometry3::translation(0.1, 0.0, 1.1);
        let _ = cloud_to_base(c, &camera);
    }
});
