//! Who answers on the other end of the robot link when there is no Fetch: peers that speak the
//! same Zenoh keys as a real robot behind zenoh-bridge-ros1. The appliance does not know which one
//! it talks to.
//!
//! - `sim_robot`: the simulated Fetch, table and person (the demo's robot).
//! - `photo_robot`: one photo streamed as the head camera, every motion accepted (`run --photo`).

pub mod photo_robot;
pub mod sim_robot;
