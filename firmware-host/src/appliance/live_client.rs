//! A Foxglove WebSocket client of the live view (protocol `foxglove.sdk.v1`), as a viewer is: it
//! subscribes to every channel advertised and takes every message. `invigorate latency --live`
//! connects one to measure what a watching viewer costs the control loop.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use futures_util::{SinkExt, StreamExt};
use tokio_tungstenite::tungstenite::{client::IntoClientRequest, Message};

/// Messages and bytes received per topic.
pub type Received = Arc<Mutex<BTreeMap<String, (usize, usize)>>>;

pub struct LiveClient {
    pub received: Received,
    task: tokio::task::JoinHandle<()>,
}

impl LiveClient {
    /// Connects to the live view on `port` of 127.0.0.1 and subscribes to the first `channels`
    /// advertised (the log's channel count: every one of them) before returning.
    pub async fn connect(port: u16, channels: usize) -> anyhow::Result<Self> {
        let mut request = format!("ws://127.0.0.1:{port}").into_client_request()?;
        request
            .headers_mut()
            .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse()?);
        let (mut ws, _) = tokio_tungstenite::connect_async(request).await?;
        let mut topics: Vec<String> = vec![];
        let mut subscriptions = vec![];
        while subscriptions.len() < channels {
            let m = tokio::time::timeout(std::time::Duration::from_secs(5), ws.next())
                .await
                .map_err(|_| {
                    anyhow::anyhow!("the live view advertised {} channels", subscriptions.len())
                })?
                .ok_or_else(|| anyhow::anyhow!("the live view closed the connection"))??;
            let Message::Text(t) = m else { continue };
            let v: serde_json::Value = serde_json::from_str(&t)?;
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().into_iter().flatten() {
                    subscriptions
                        .push(serde_json::json!({ "id": topics.len(), "channelId": c["id"] }));
                    topics.push(c["topic"].as_str().unwrap_or_default().to_string());
                }
            }
        }
        ws.send(Message::Text(
            serde_json::json!({ "op": "subscribe", "subscriptions": subscriptions })
                .to_string()
                .into(),
        ))
        .await?;
        let received: Received = Default::default();
        let counts = received.clone();
        let task = tokio::spawn(async move {
            while let Some(Ok(m)) = ws.next().await {
                // Opcode 1 (message data): subscription id (u32), log time (u64), payload.
                if let Message::Binary(b) = m {
                    if b.len() >= 13 && b[0] == 1 {
                        let id = u32::from_le_bytes([b[1], b[2], b[3], b[4]]) as usize;
                        if let Some(t) = topics.get(id) {
                            let mut c = counts.lock().expect("client counts lock");
                            let e = c.entry(t.clone()).or_default();
                            e.0 += 1;
                            e.1 += b.len() - 13;
                        }
                    }
                }
            }
        });
        Ok(LiveClient { received, task })
    }

    /// Messages received so far, all channels.
    pub fn messages(&self) -> usize {
        self.received
            .lock()
            .expect("client counts lock")
            .values()
            .map(|v| v.0)
            .sum()
    }
}

impl Drop for LiveClient {
    fn drop(&mut self) {
        self.task.abort();
    }
}
