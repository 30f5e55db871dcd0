//! joints-in: the robot's joint states, split into the groups the other tasks plan from (the arm;
//! head pan, tilt and torso), each published only when every joint of the group is in the message
//! and finite. Malformed messages are skipped: the next one replaces them.

use std::sync::Arc;

use invigorate_motion::kinematics::ArmConfig;
use invigorate_transport::{keys, ros1};
use tokio::sync::watch;

/// Where joints-in publishes: the arm's configuration with its joint state's stamp (ns since the
/// epoch: act plans only from a state stamped after the last motion), and `[head pan, head tilt,
/// torso]`.
#[derive(Clone)]
pub struct JointOutputs {
    pub arm: Arc<watch::Sender<Option<(u64, ArmConfig)>>>,
    pub head: Arc<watch::Sender<Option<[f64; 3]>>>,
}

/// Runs until the subscription ends (the supervisor decides what then). `panic_at`: a fault
/// injected at that message (tests).
pub async fn joints_in(
    session: zenoh::Session,
    namespace: String,
    motion: Arc<invigorate_motion::MotionPlanner>,
    out: JointOutputs,
    panic_at: Option<u64>,
    meter: Arc<crate::runtime::InputMeter>,
) {
    let sub = match session
        .declare_subscriber(keys::ros_key(
            ros1::JOINT_STATE,
            &namespace,
            keys::JOINT_STATES,
        ))
        .await
    {
        Ok(s) => s,
        Err(e) => return eprintln!("joints-in: cannot subscribe: {e}"),
    };
    let arm_names = motion.kin.joint_names();
    let head_names = [
        "head_pan_joint".to_string(),
        "head_tilt_joint".to_string(),
        motion.kin.cfg.torso.name.clone(),
    ];
    let mut n = 0;
    while let Ok(s) = sub.recv_async().await {
        meter.saw();
        n += 1;
        if panic_at == Some(n) {
            panic!("injected joints-in fault at message {n}");
        }
        let Ok(js) = ros1::decode_joint_state(&s.payload().to_bytes()) else {
            continue;
        };
        let group = |names: &[String]| -> Option<Vec<f64>> {
            names
                .iter()
                .map(|n| {
                    let i = js.name.iter().position(|m| m == n)?;
                    js.position.get(i).copied().filter(|v| v.is_finite())
                })
                .collect()
        };
        if let Some(h) = group(&head_names) {
            let _ = out.head.send(Some([h[0], h[1], h[2]]));
        }
        if let Some(q) = group(&arm_names) {
            let _ = out
                .arm
                .send(Some((js.stamp_ns, std::array::from_fn(|i| q[i]))));
        }
    }
}
