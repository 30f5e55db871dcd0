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

/// The person at the terminal: each line typed goes out on the answer key, as a speech-to-text
/// node would put it, until standard input or the session ends (`speaker::Speaker`).
pub fn answers_from_terminal(session: zenoh::Session, namespace: &str) {
    let namespace = namespace.to_string();
    tokio::spawn(async move {
        let speaker = match crate::speaker::Speaker::open(&session, &namespace).await {
            Ok(s) => s,
            Err(e) => return eprintln!("answers from the terminal: {e}"),
        };
        let mut lines = crate::speaker::stdin_lines();
        while let Some(line) = lines.recv().await {
            if let Err(e) = speaker.answer(&line).await {
                return eprintln!("answers from the terminal: {e}");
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
