//! Episode logs in MCAP (foxglove's robotics log format, readable by common viewers): one JSON message
//! per planning step on `/invigorate/plan`, the episode's set-up on `/invigorate/episode`, and every
//! event printed by the demo on `/invigorate/events`. Written as the episode runs, flushed on every
//! step (a chunk per step, with its events; the summary indexes them), finished on shutdown. Log
//! times are epoch nanoseconds, so viewers show when the episode ran.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::Context;
use mcap::records::MessageHeader;
use serde::{Deserialize, Serialize};

use super::planning::StepRecord;
use super::Clock;

/// What a replay needs to rebuild the planning task exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeHeader {
    pub seed: u64,
    pub policy: invigorate_planner::Policy,
    pub expression: String,
    pub planner_config: invigorate_planner::PlannerConfig,
    /// The observation-model samples file, verbatim.
    pub observation_model: String,
}

pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    episode: u16,
    plan: u16,
    events: u16,
    seq: u32,
    clock: Clock,
}

impl Recorder {
    /// A new log; `clock` (epoch nanoseconds) gives every message its log time.
    pub fn create(path: &Path, header: &EpisodeHeader, clock: Clock) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).ok();
        }
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("invigorate")
            .create(BufWriter::new(file))?;
        let schema = writer.add_schema("invigorate.json", "jsonschema", br#"{"type":"object"}"#)?;
        let meta = BTreeMap::new();
        let episode = writer.add_channel(schema, "/invigorate/episode", "json", &meta)?;
        let plan = writer.add_channel(schema, "/invigorate/plan", "json", &meta)?;
        let events = writer.add_channel(schema, "/invigorate/events", "json", &meta)?;
        let mut r = Recorder {
            writer,
            episode,
            plan,
            events,
            seq: 0,
            clock,
        };
        r.write(
            r.episode,
            clock.now_ns(),
            &serde_json::to_vec(header)?,
            true,
        )?;
        Ok(r)
    }

    /// Logged now; published at `stamp_ns` (the message's time of validity: a percept's frame).
    /// `flush`: end the chunk and push it to the file (planning steps; events wait for the next).
    fn write(
        &mut self,
        channel: u16,
        stamp_ns: u64,
        data: &[u8],
        flush: bool,
    ) -> anyhow::Result<()> {
        self.seq += 1;
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: self.seq,
                log_time: self.clock.now_ns(),
                publish_time: stamp_ns,
            },
            data,
        )?;
        if flush {
            self.writer.flush()?;
        }
        Ok(())
    }

    pub fn step(&mut self, stamp_ns: u64, s: &StepRecord) -> anyhow::Result<()> {
        self.write(self.plan, stamp_ns, &serde_json::to_vec(s)?, true)
    }

    pub fn event(&mut self, stamp_ns: u64, text: &str) -> anyhow::Result<()> {
        self.write(
            self.events,
            stamp_ns,
            &serde_json::to_vec(&serde_json::json!({ "text": text }))?,
            false,
        )
    }

    pub fn finish(mut self) -> anyhow::Result<()> {
        self.writer.finish()?;
        Ok(())
    }
}

/// Reads an episode log back: its header and its planning steps in order.
pub fn read(path: &Path) -> anyhow::Result<(EpisodeHeader, Vec<StepRecord>)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut header = None;
    let mut steps = vec![];
    for m in mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{}: not an MCAP file", path.display()))?
    {
        let m = m.with_context(|| format!("{}: corrupt or truncated record", path.display()))?;
        match m.channel.topic.as_str() {
            "/invigorate/episode" => {
                header =
                    Some(serde_json::from_slice(&m.data).context("/invigorate/episode message")?)
            }
            "/invigorate/plan" => steps.push(
                serde_json::from_slice(&m.data)
                    .with_context(|| format!("/invigorate/plan message {}", m.sequence))?,
            ),
            _ => {}
        }
    }
    Ok((
        header.with_context(|| format!("{}: no /invigorate/episode header", path.display()))?,
        steps,
    ))
}

/// The episode's event lines (what the demo printed, health reports included), in order.
pub fn read_events(path: &Path) -> anyhow::Result<Vec<String>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = vec![];
    for m in mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{}: not an MCAP file", path.display()))?
    {
        let m = m.with_context(|| format!("{}: corrupt or truncated record", path.display()))?;
        if m.channel.topic == "/invigorate/events" {
            let v: serde_json::Value = serde_json::from_slice(&m.data)
                .with_context(|| format!("/invigorate/events message {}", m.sequence))?;
            lines.push(v["text"].as_str().unwrap_or_default().to_string());
        }
    }
    Ok(lines)
}
