//! Who answers on the other end of the robot link when there is no Fetch: peers that speak the
//! same Zenoh keys as a real robot behind zenoh-bridge-ros1. The appliance does not know which one
//! it talks to.
//!
//! - `sim_robot`: the simulated Fetch, table and person (the demo's robot).
//! - `photo_robot`: one photo streamed as the head camera, every motion accepted (`run --photo`).
//! - `sim_episode`: one appliance episode against the simulated robot in this process (the demo).

pub mod crowd;
pub mod photo_robot;
pub mod sim_episode;
pub mod sim_robot;

use invigorate_transport::{keys, ros1};

/// The person at the terminal: each line typed goes out on the answer key, as a speech-to-text
/// node would put it, until standard input or the session ends.
pub fn answers_from_terminal(session: zenoh::Session, namespace: &str) {
    let key = keys::ros_key(ros1::STRING, namespace, keys::ANSWER);
    std::thread::spawn(move || {
        for line in std::io::stdin().lines() {
            let Ok(line) = line else { break };
            let payload = ros1::encode_string(line.trim());
            if zenoh::Wait::wait(session.put(&key, payload)).is_err() {
                break;
            }
        }
    });
}

/// A controller's result, put `after` from now (the motion's time) while the stand-in goes on
/// publishing its camera and joint states.
pub fn reply_after(
    session: &zenoh::Session,
    key: String,
    payload: Vec<u8>,
    after: std::time::Duration,
) {
    let s = session.clone();
    tokio::spawn(async move {
        tokio::time::sleep(after).await;
        let _ = invigorate_transport::qos::put_control(&s, key, payload).await;
    });
}
