//! The live view: the episode log's channels served over the Foxglove WebSocket protocol (the
//! `foxglove` crate's server), so Foxglove (or Lichtblick) shows the episode as it runs: the camera
//! with the candidates on it, the log lines, the belief, and the replay channels. Read-only: the
//! server advertises no client-publish capability, so a client can subscribe and nothing more.
//! Messages reach it from the log's writer thread, off the path from a frame to a motion, or, in
//! `invigorate monitor --foxglove`, from the appliance's log mirrored over Zenoh (`relay`).

use std::sync::Arc;

use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

pub struct LiveView {
    /// In `record::log_channels` order, with their topics.
    channels: Vec<Arc<RawChannel>>,
    topics: Vec<&'static str>,
    server: std::sync::Mutex<Option<WebSocketServerHandle>>,
    port: u16,
    _context: Arc<Context>,
}

impl LiveView {
    /// Serves on `host:port` (port 0: any free one; `port()` tells which).
    pub async fn start(host: &str, port: u16) -> anyhow::Result<Arc<Self>> {
        let context = Context::new();
        let mut channels = vec![];
        let mut topics = vec![];
        for c in super::record::log_channels()? {
            topics.push(c.topic);
            channels.push(
                context
                    .channel_builder(c.topic)
                    .message_encoding(c.message_encoding)
                    .schema(Schema::new(c.schema_name, c.schema_encoding, c.schema))
                    .build_raw()
                    .map_err(|e| anyhow::anyhow!("live view channel {}: {e}", c.topic))?,
            );
        }
        let server = WebSocketServer::new()
            .name("invigorate")
            .context(&context)
            .bind(host, port)
            .start()
            .await
            .map_err(|e| anyhow::anyhow!("the live view on {host}:{port}: {e}"))?;
        let port = server.port();
        Ok(Arc::new(LiveView {
            channels,
            topics,
            server: std::sync::Mutex::new(Some(server)),
            port,
            _context: context,
        }))
    }

    pub fn port(&self) -> u16 {
        self.port
    }

    /// One message on the channel at `index` of `record::log_channels`.
    pub fn log(&self, index: usize, data: &[u8], log_time: u64) {
        if let Some(c) = self.channels.get(index) {
            c.log_with_meta(
                data,
                PartialMetadata {
                    log_time: Some(log_time),
                },
            );
        }
    }

    /// Serves what the appliance mirrors over Zenoh (`keys::LOG_PREFIX`): each message on its
    /// channel with its log time, until the session closes. Keys of no channel here (an appliance of
    /// another version) are counted in `ignored` and left out.
    pub async fn relay(self: &Arc<Self>, session: &zenoh::Session) -> anyhow::Result<Relay> {
        use invigorate_transport::keys;
        let sub = session
            .declare_subscriber(format!("{}/**", keys::LOG_PREFIX))
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to {}/**: {e}", keys::LOG_PREFIX))?;
        let ignored = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let relayed = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let (me, skip, done) = (self.clone(), ignored.clone(), relayed.clone());
        let task = tokio::spawn(async move {
            use std::sync::atomic::Ordering::Relaxed;
            while let Ok(s) = sub.recv_async().await {
                let index = keys::log_topic(s.key_expr().as_str())
                    .and_then(|t| me.topics.iter().position(|c| *c == t));
                let log_time = s
                    .attachment()
                    .and_then(|a| <[u8; 8]>::try_from(a.to_bytes().as_ref()).ok())
                    .map(u64::from_le_bytes);
                match (index, log_time) {
                    (Some(i), Some(t)) => {
                        me.log(i, &s.payload().to_bytes(), t);
                        done.fetch_add(1, Relaxed);
                    }
                    _ => {
                        skip.fetch_add(1, Relaxed);
                    }
                }
            }
        });
        Ok(Relay {
            task,
            relayed,
            ignored,
        })
    }

    /// Closes every client's connection and the listening socket.
    pub fn stop(&self) {
        if let Some(s) = self.server.lock().expect("live view lock").take() {
            drop(s.stop());
        }
    }
}

/// A running `LiveView::relay`.
pub struct Relay {
    task: tokio::task::JoinHandle<()>,
    /// Messages served, and messages left out (no channel of that topic, or no log time).
    pub relayed: Arc<std::sync::atomic::AtomicUsize>,
    pub ignored: Arc<std::sync::atomic::AtomicUsize>,
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.stop();
    }
}

#[cfg(test)]
mod tests {
    /// The layout in the repo arranges panels on the log's channels only: every topic it names is
    /// one the log (and the live view) carries, and every panel it configures is placed.
    #[test]
    fn the_layout_names_only_channels_the_log_has_and_places_every_panel() {
        let layout: serde_json::Value =
            serde_json::from_str(include_str!("../../../config/foxglove-layout.json")).unwrap();
        let topics: Vec<&str> = super::super::record::log_channels()
            .unwrap()
            .iter()
            .map(|c| c.topic)
            .collect();
        let text = layout["configById"].to_string();
        let named: Vec<String> = text
            .split('"')
            .filter(|t| t.starts_with('/'))
            .map(|t| t.split(['.', '{']).next().unwrap().to_string())
            .collect();
        assert!(named.len() >= 5, "{named:?}");
        for t in &named {
            assert!(
                topics.contains(&t.as_str()),
                "the layout names {t}, not a channel"
            );
        }
        for shown in [
            "/camera/image",
            "/camera/annotations",
            "/invigorate/log",
            "/invigorate/belief",
            "/scene/cloud",
            "/scene/objects",
            "/scene/arm_path",
        ] {
            assert!(named.iter().any(|t| t == shown), "{shown} has no panel");
        }
        let placed = layout["layout"].to_string();
        for id in layout["configById"].as_object().unwrap().keys() {
            assert!(
                placed.contains(&format!("\"{id}\"")),
                "panel {id} is not placed"
            );
        }
    }
}
