//! Every ROS 1 decoder of the robot link (tasks/transport/src/ros1.rs): the first byte picks one,
//! the rest is the message. No input may panic, and whatever decodes re-encodes to bytes that
//! decode and re-encode to the very same bytes (NaNs included: compared as bytes, not values).
#![no_main]

use invigorate_transport::ros1;
use libfuzzer_sys::fuzz_target;

/// decode -> encode is a fixed point after one pass.
fn stable<T>(
    b: &[u8],
    decode: impl Fn(&[u8]) -> Result<T, ros1::DecodeError>,
    encode: impl Fn(&T) -> Vec<u8>,
) {
    if let Ok(v) = decode(b) {
        let once = encode(&v);
        let again = decode(&once).expect("an encoded message decodes");
        assert_eq!(encode(&again), once);
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, b)) = data.split_first() else {
        return;
    };
    match which % 9 {
        0 => stable(b, ros1::decode_goal_id, ros1::encode_goal_id),
        1 => stable(b, ros1::decode_trajectory_goal, |(g, t)| {
            ros1::encode_trajectory_goal(g, t)
        }),
        2 => stable(
            b,
            ros1::decode_trajectory_result,
            ros1::encode_trajectory_result,
        ),
        3 => stable(b, ros1::decode_gripper_goal, |(g, p, e)| {
            ros1::encode_gripper_goal(g, *p, *e)
        }),
        4 => stable(b, ros1::decode_gripper_result, |(o, g)| {
            ros1::encode_gripper_result(o, g)
        }),
        5 => stable(b, ros1::decode_string, |s| ros1::encode_string(s)),
        6 => stable(b, ros1::decode_joint_state, ros1::encode_joint_state),
        7 => stable(b, ros1::decode_image, ros1::encode_image),
        _ => stable(b, ros1::decode_point_cloud, ros1::encode_point_cloud),
    }
});
