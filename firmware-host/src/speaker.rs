//! Speaking for the person over Zenoh, where no speech-to-text node runs: each line goes out on the
//! answer key as such a node would put it (`monitor --speak`, `run`'s terminal). On the robot
//! profile only a login with the speech role is heard: the access control drops anyone else's
//! answers, and hides the appliance's answer subscription from them, which is how a speaker tells.

use std::time::Duration;

use invigorate_transport::{keys, qos, ros1};
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;

pub struct Speaker {
    publisher: Publisher<'static>,
}

impl Speaker {
    pub async fn open(session: &zenoh::Session, namespace: &str) -> anyhow::Result<Self> {
        let key = keys::ros_key(ros1::STRING, namespace, keys::ANSWER);
        let publisher = session
            .declare_publisher(key)
            .priority(qos::CONTROL)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .await
            .map_err(|e| anyhow::anyhow!("declaring the answer publisher: {e}"))?;
        Ok(Speaker { publisher })
    }

    /// Whether an appliance's answer subscription reaches this login now.
    pub async fn heard(&self) -> bool {
        self.publisher
            .matching_status()
            .await
            .is_ok_and(|m| m.matching())
    }

    /// Waits up to `within` for the appliance to hear this login.
    pub async fn heard_within(&self, within: Duration) -> bool {
        let t0 = std::time::Instant::now();
        loop {
            if self.heard().await {
                return true;
            }
            if t0.elapsed() >= within {
                return false;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// One answer ("yes", "no, the red one", "got it"), as the person said it.
    pub async fn answer(&self, text: &str) -> anyhow::Result<()> {
        self.publisher
            .put(ros1::encode_string(text.trim()))
            .await
            .map_err(|e| anyhow::anyhow!("answer out: {e}"))
    }
}

/// What a speaker is told when no appliance hears it.
pub const NOT_HEARD: &str = "no appliance hears answers from this login: on the robot profile the \
     user must be in [zenoh.access] speech (config/robot.toml), and the appliance must be running";

/// Lines typed on standard input, as they come (a thread reads them; the channel closes at its end).
pub fn stdin_lines() -> tokio::sync::mpsc::UnboundedReceiver<String> {
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}
