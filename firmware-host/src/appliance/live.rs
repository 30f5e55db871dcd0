//! The live view: the episode log's channels served over the Foxglove WebSocket protocol (the
//! `foxglove` crate's server), so Foxglove (or Lichtblick) shows the episode as it runs: the camera
//! with the candidates on it, the log lines, the belief, and the replay channels. Read-only: the
//! server advertises no client-publish capability, so a client can subscribe and nothing more.
//! Messages reach it from the log's writer thread, off the path from a frame to a motion.

use std::sync::Arc;

use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

pub struct LiveView {
    /// In `record::log_channels` order.
    channels: Vec<Arc<RawChannel>>,
    server: std::sync::Mutex<Option<WebSocketServerHandle>>,
    port: u16,
    _context: Arc<Context>,
}

impl LiveView {
    /// Serves on `host:port` (port 0: any free one; `port()` tells which).
    pub async fn start(host: &str, port: u16) -> anyhow::Result<Arc<Self>> {
        let context = Context::new();
        let mut channels = vec![];
        for c in super::record::log_channels()? {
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
            server: std::sync::Mutex::new(Some(server)),
            port,
            _context: context,
        }))
    }

    pub fn port(&self) -> u16 {
        self.port
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server
            .lock()
            .expect("live view lock")
            .as_ref()
            .map_or(0, |s| s.client_count())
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

    /// Closes every client's connection and the listening socket.
    pub fn stop(&self) {
        if let Some(s) = self.server.lock().expect("live view lock").take() {
            drop(s.stop());
        }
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
