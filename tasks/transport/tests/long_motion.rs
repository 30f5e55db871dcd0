//! The robot link against a controller that takes as long as its trajectory says: a legitimately
//! long motion (25 s) is waited for and never cancelled, and a controller silent past the
//! trajectory's duration plus the margin is. Two Zenoh peers on loopback (peer mode, multicast
//! scouting off, their own ports).

use std::time::{Duration, Instant};

use invigorate_msg::{ControllerCommand, JointTrajectory, TrajectoryPoint};
use invigorate_transport::ros1::{self, status, ActionOutcome};
use invigorate_transport::{keys, RobotLink, TransportError, ZenohSettings};

fn trajectory(seconds: f64) -> ControllerCommand {
    let point = |t: f64| TrajectoryPoint {
        positions: vec![t / seconds; 7],
        velocities: vec![0.0; 7],
        accelerations: vec![0.0; 7],
        time_from_start: t,
    };
    ControllerCommand::Arm(JointTrajectory {
        joint_names: (0..7).map(|i| format!("joint_{i}")).collect(),
        points: vec![point(0.0), point(seconds / 2.0), point(seconds)],
    })
}

/// A Fetch arm controller on `port`: each goal's result SUCCEEDED once its trajectory's duration
/// (times `pace`) has passed; records every cancel it is sent.
async fn controller(
    port: u16,
    pace: f64,
) -> (
    zenoh::Session,
    tokio::sync::mpsc::UnboundedReceiver<ros1::GoalId>,
) {
    let session = ZenohSettings {
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        ..Default::default()
    }
    .open()
    .await
    .unwrap();
    let goals = session
        .declare_subscriber(keys::ros_pattern("", &keys::ARM.goal_topic()))
        .await
        .unwrap();
    let cancels = session
        .declare_subscriber(keys::ros_pattern("", &keys::ARM.cancel_topic()))
        .await
        .unwrap();
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    let s = session.clone();
    tokio::spawn(async move {
        loop {
            tokio::select! {
                Ok(g) = goals.recv_async() => {
                    let (goal, t) = ros1::decode_trajectory_goal(&g.payload().to_bytes()).unwrap();
                    let d = t.points.last().unwrap().time_from_start * pace;
                    let s = s.clone();
                    tokio::spawn(async move {
                        tokio::time::sleep(Duration::from_secs_f64(d)).await;
                        let o = ActionOutcome { goal, status: status::SUCCEEDED, text: String::new(), error_code: 0 };
                        let key = keys::ros_key(keys::ARM.result, "", &keys::ARM.result_topic());
                        let _ = s.put(key, ros1::encode_trajectory_result(&o)).await;
                    });
                }
                Ok(c) = cancels.recv_async() => {
                    let _ = tx.send(ros1::decode_goal_id(&c.payload().to_bytes()).unwrap());
                }
                else => break,
            }
        }
    });
    (session, rx)
}

async fn link_to(port: u16, margin: Duration) -> (zenoh::Session, RobotLink) {
    let session = ZenohSettings::peer_connecting_to(&format!("tcp/127.0.0.1:{port}"))
        .open()
        .await
        .unwrap();
    let link = RobotLink::new(session.clone(), "", margin).await.unwrap();
    // Both sides' subscriptions known to each other before the first goal.
    tokio::time::sleep(Duration::from_millis(500)).await;
    (session, link)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_25_s_trajectory_is_waited_for_and_never_cancelled() {
    let (controller, mut cancels) = controller(17601, 1.0).await;
    let (session, mut link) = link_to(17601, Duration::from_millis(1000)).await;
    let started = Instant::now();
    let done = link.execute(&trajectory(25.0), 1).await.unwrap();
    let took = started.elapsed();
    assert_eq!(done.outcome.status, status::SUCCEEDED);
    assert!(
        took >= Duration::from_secs(25) && took < Duration::from_millis(26_000),
        "{took:?}"
    );
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(cancels.try_recv().is_err(), "a cancel was sent");
    let _ = session.close().await;
    let _ = controller.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_controller_slower_than_its_trajectory_and_the_margin_is_cancelled_at_the_deadline() {
    // The controller takes twice the trajectory's 2 s; the link allows 2 s + 0.5 s.
    let (controller, mut cancels) = controller(17602, 2.0).await;
    let (session, mut link) = link_to(17602, Duration::from_millis(500)).await;
    let started = Instant::now();
    let e = link.execute(&trajectory(2.0), 1).await.unwrap_err();
    let took = started.elapsed();
    assert!(
        matches!(&e, TransportError::Timeout { after_ms: 2500, .. }),
        "{e}"
    );
    assert!(
        took >= Duration::from_millis(2500) && took < Duration::from_millis(3000),
        "{took:?}"
    );
    let cancel = tokio::time::timeout(Duration::from_secs(1), cancels.recv())
        .await
        .expect("the goal is cancelled")
        .unwrap();
    assert!(cancel.id.starts_with("invigorate-"), "{cancel:?}");
    let _ = session.close().await;
    let _ = controller.close().await;
}
