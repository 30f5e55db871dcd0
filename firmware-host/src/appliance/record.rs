//! Episode logs in MCAP (foxglove's robotics log format, readable by common viewers), one channel per
//! edge of the graph that carries a decision: `/invigorate/plan` (each planning step: its input,
//! percepts and answers included, and the decision), `/invigorate/act` (each decision as act took
//! it: the object, the arm's measured configuration, and the commands planned), `/invigorate/robot`
//! (what the robot reported for them), the episode's set-up on `/invigorate/episode`, and every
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

use super::act::{ActRecord, RobotReport};
use super::planning::StepRecord;
use super::Clock;

/// What a replay needs to rebuild the planning task exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EpisodeHeader {
    pub seed: u64,
    pub policy: invigorate_planner::Policy,
    pub expression: String,
    pub planner_config: invigorate_planner::PlannerConfig,
    /// The observation-model samples file, verbatim.
    pub observation_model: String,
}

/// The episode log's writer. The episode hands it each record with its times and goes on; a
/// thread of its own serialises and writes (the trajectories of one grasp are hundreds of kB of JSON,
/// which has no business on the path from a frame to a motion). A write that fails is reported by
/// the next call and by `finish`.
pub struct Recorder {
    tx: std::sync::mpsc::Sender<Entry>,
    writer: Option<std::thread::JoinHandle<anyhow::Result<()>>>,
    failed: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    clock: Clock,
}

/// One perceive step as recorded on `/invigorate/perceive`: the backend's own input (the simulated
/// frame) and the observation it gave.
pub type PerceiveRecord = crate::runtime::Recorded<serde_json::Value, invigorate_msg::Observation>;

enum Body {
    Perceive(PerceiveRecord),
    Step(StepRecord),
    Act(ActRecord),
    Robot(RobotReport),
    Event(String),
    /// A decision for the viewer channels (`viz`), its picture encoded on the writer's thread.
    Viz(Box<super::viz::VizStep>),
}

struct Entry {
    log_time: u64,
    stamp_ns: u64,
    body: Body,
}

/// The log's file, optionally failing after a number of bytes (the fault tests' full disk).
struct LogSink {
    file: BufWriter<File>,
    written: u64,
    fail_after: Option<u64>,
}

impl std::io::Write for LogSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self
            .fail_after
            .is_some_and(|n| self.written + buf.len() as u64 > n)
        {
            return Err(std::io::Error::other(format!(
                "no space left after {} bytes (injected)",
                self.written
            )));
        }
        let n = self.file.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl std::io::Seek for LogSink {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos)
    }
}

/// The file and its channels, owned by the writer thread.
struct LogFile {
    writer: mcap::Writer<LogSink>,
    /// The file's channel id of each `Ch`.
    ids: Vec<u16>,
    seq: u32,
    /// The live view (Foxglove WebSocket), which gets every message the file gets.
    live: Option<std::sync::Arc<super::live::LiveView>>,
    /// Per `Ch`: the Zenoh publisher of `keys::log_key(topic)`, if the log is mirrored there.
    zenoh: Vec<zenoh::pubsub::Publisher<'static>>,
    /// The robot's kinematics, to draw each act's planned arm path (None: no path is drawn).
    arm: Option<std::sync::Arc<invigorate_motion::MotionPlanner>>,
}

/// Where every message of the log also goes as it is written.
#[derive(Clone, Default)]
pub struct Mirrors {
    /// The live view (Foxglove WebSocket) of this process.
    pub live: Option<std::sync::Arc<super::live::LiveView>>,
    /// A Zenoh session: each message on `keys::log_key(topic)`, for a live view elsewhere
    /// (`invigorate monitor --foxglove`).
    pub zenoh: Option<zenoh::Session>,
    /// The robot's kinematics: each act step's planned arm trajectories also go out as the
    /// gripper's path (`/scene/arm_path`), computed on the writer's thread.
    pub arm: Option<std::sync::Arc<invigorate_motion::MotionPlanner>>,
}

impl LogFile {
    /// Logged at `log_time`; published at `stamp_ns` (the message's time of validity: a percept's
    /// frame). `flush`: end the chunk and push it to the file (planning steps and robot reports;
    /// events and act steps wait for the next).
    fn write(
        &mut self,
        ch: Ch,
        log_time: u64,
        stamp_ns: u64,
        data: &[u8],
        flush: bool,
    ) -> anyhow::Result<()> {
        self.seq += 1;
        if let Some(live) = &self.live {
            live.log(ch as usize, data, log_time);
        }
        if let Some(p) = self.zenoh.get(ch as usize) {
            use zenoh::Wait;
            // A mirror that cannot send loses its copy, never the file's.
            let _ = p
                .put(data.to_vec())
                .attachment(log_time.to_le_bytes().to_vec())
                .wait();
        }
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: self.ids[ch as usize],
                sequence: self.seq,
                log_time,
                publish_time: stamp_ns,
            },
            data,
        )?;
        if flush {
            self.writer.flush()?;
        }
        Ok(())
    }

    fn entry(&mut self, e: Entry) -> anyhow::Result<()> {
        use super::viz;
        let (channel, data, flush) = match &e.body {
            Body::Event(text) => {
                let line = viz::log_message(text, e.log_time);
                self.write(Ch::Log, e.log_time, e.stamp_ns, &line, false)?;
                (
                    Ch::Events,
                    serde_json::to_vec(&serde_json::json!({ "text": text }))?,
                    false,
                )
            }
            Body::Viz(v) => {
                let image = viz::image_message(&v.picture, e.stamp_ns)?;
                self.write(Ch::Image, e.log_time, e.stamp_ns, &image, false)?;
                let boxes = viz::annotations_message(v, e.stamp_ns);
                self.write(Ch::Annotations, e.log_time, e.stamp_ns, &boxes, false)?;
                if let Some(s) = &v.scene {
                    use super::viz3d;
                    let tf = viz::encode(&viz3d::transforms(s, e.stamp_ns));
                    self.write(Ch::Transforms, e.log_time, e.stamp_ns, &tf, false)?;
                    let cloud = viz::encode(&viz3d::cloud(s, e.stamp_ns));
                    self.write(Ch::Cloud, e.log_time, e.stamp_ns, &cloud, false)?;
                    let objects = viz::encode(&viz3d::objects(v, s, e.stamp_ns));
                    self.write(Ch::Objects, e.log_time, e.stamp_ns, &objects, false)?;
                }
                (Ch::Belief, serde_json::to_vec(&viz::belief(v))?, false)
            }
            Body::Perceive(p) => (Ch::Perceive, serde_json::to_vec(p)?, false),
            Body::Step(s) => (Ch::Plan, serde_json::to_vec(s)?, true),
            Body::Act(a) => {
                if let Some(m) = &self.arm {
                    let commands = match &a.output {
                        super::act::ActPlan::Ask { gesture, .. } => gesture.as_slice(),
                        super::act::ActPlan::Grasp { commands, .. } => commands.as_slice(),
                        _ => &[],
                    };
                    let path = super::viz3d::arm_path(&m.kin, a.input.torso, commands);
                    if !path.is_empty() {
                        let poses = viz::encode(&super::viz3d::arm_path_message(&path, e.stamp_ns));
                        self.write(Ch::ArmPath, e.log_time, e.stamp_ns, &poses, false)?;
                    }
                }
                (Ch::Act, serde_json::to_vec(a)?, false)
            }
            Body::Robot(r) => (Ch::Robot, serde_json::to_vec(r)?, true),
        };
        self.write(channel, e.log_time, e.stamp_ns, &data, flush)
    }
}

impl Recorder {
    /// A new log with its header written; `clock` (epoch nanoseconds) gives every message its log
    /// time, read when the episode hands the message over.
    pub fn create(path: &Path, header: &EpisodeHeader, clock: Clock) -> anyhow::Result<Self> {
        Self::create_with(path, header, clock, None, Mirrors::default())
    }

    /// As `create`, with writes failing once `fail_after` bytes are in the file (fault tests), and
    /// every message also going to `mirrors`.
    pub fn create_with(
        path: &Path,
        header: &EpisodeHeader,
        clock: Clock,
        fail_after: Option<u64>,
        mirrors: Mirrors,
    ) -> anyhow::Result<Self> {
        // Whatever fails (a full disk under the header's first write), the error names the log.
        Self::open(path, header, clock, fail_after, mirrors)
            .with_context(|| format!("the episode log {}", path.display()))
    }

    fn open(
        path: &Path,
        header: &EpisodeHeader,
        clock: Clock,
        fail_after: Option<u64>,
        mirrors: Mirrors,
    ) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).ok();
        }
        let file = File::create(path).context("creating it")?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("invigorate")
            .create(LogSink {
                file: BufWriter::new(file),
                written: 0,
                fail_after,
            })?;
        let meta = BTreeMap::new();
        let mut ids = vec![];
        let mut zenoh = vec![];
        for c in log_channels()? {
            let id = writer.add_schema(&c.schema_name, c.schema_encoding, &c.schema)?;
            ids.push(writer.add_channel(id, c.topic, c.message_encoding, &meta)?);
            if let Some(s) = &mirrors.zenoh {
                use zenoh::Wait;
                zenoh.push(
                    s.declare_publisher(invigorate_transport::keys::log_key(c.topic))
                        .wait()
                        .map_err(|e| anyhow::anyhow!("the log's mirror on Zenoh: {e}"))?,
                );
            }
        }
        anyhow::ensure!(
            ids.len() == Ch::ArmPath as usize + 1,
            "log_channels lists a channel per Ch"
        );
        let mut file = LogFile {
            writer,
            ids,
            seq: 0,
            live: mirrors.live,
            zenoh,
            arm: mirrors.arm,
        };
        let now = clock.now_ns();
        file.write(Ch::Episode, now, now, &serde_json::to_vec(header)?, true)?;
        let (tx, rx) = std::sync::mpsc::channel::<Entry>();
        let failed = std::sync::Arc::new(std::sync::Mutex::new(None));
        let why = failed.clone();
        let shown = path.display().to_string();
        let writer = std::thread::Builder::new()
            .name("episode-log".into())
            .spawn(move || -> anyhow::Result<()> {
                for e in rx {
                    if let Err(err) = file.entry(e) {
                        let text = format!("writing {shown}: {err:#}");
                        *why.lock().expect("log error lock") = Some(text.clone());
                        anyhow::bail!(text);
                    }
                }
                file.writer.finish()?;
                Ok(())
            })?;
        Ok(Recorder {
            tx,
            writer: Some(writer),
            failed,
            clock,
        })
    }

    /// Why the log can no longer be written, once a write has failed.
    pub fn failure(&self) -> Option<String> {
        self.failed.lock().expect("log error lock").clone()
    }

    fn send(&mut self, stamp_ns: u64, body: Body) -> anyhow::Result<()> {
        if let Some(why) = self.failed.lock().expect("log error lock").clone() {
            anyhow::bail!(why);
        }
        let e = Entry {
            log_time: self.clock.now_ns(),
            stamp_ns,
            body,
        };
        self.tx
            .send(e)
            .map_err(|_| anyhow::anyhow!("the episode log's writer has stopped"))
    }

    /// A perceive step; flushed with the planning step that follows it.
    pub fn perceive(&mut self, stamp_ns: u64, p: &PerceiveRecord) -> anyhow::Result<()> {
        self.send(stamp_ns, Body::Perceive(p.clone()))
    }

    pub fn step(&mut self, stamp_ns: u64, s: &StepRecord) -> anyhow::Result<()> {
        self.send(stamp_ns, Body::Step(s.clone()))
    }

    /// An act step; flushed with the robot's report that follows it.
    pub fn act(&mut self, stamp_ns: u64, a: &ActRecord) -> anyhow::Result<()> {
        self.send(stamp_ns, Body::Act(a.clone()))
    }

    pub fn robot(&mut self, stamp_ns: u64, r: &RobotReport) -> anyhow::Result<()> {
        self.send(stamp_ns, Body::Robot(r.clone()))
    }

    pub fn event(&mut self, stamp_ns: u64, text: &str) -> anyhow::Result<()> {
        self.send(stamp_ns, Body::Event(text.to_string()))
    }

    /// A decision on the viewer channels: the picture (JPEG), the candidates drawn on it, the belief.
    pub fn viz(&mut self, stamp_ns: u64, v: super::viz::VizStep) -> anyhow::Result<()> {
        self.send(stamp_ns, Body::Viz(Box::new(v)))
    }

    /// Writes what is queued, the summary and the index, and closes the file.
    pub fn finish(mut self) -> anyhow::Result<()> {
        let Recorder { tx, writer, .. } = &mut self;
        drop(std::mem::replace(tx, std::sync::mpsc::channel().0));
        writer
            .take()
            .expect("finished once")
            .join()
            .map_err(|_| anyhow::anyhow!("the episode log's writer panicked"))?
    }
}

/// The log's channels, in `log_channels` order (also the live view's channel indices).
#[derive(Clone, Copy)]
enum Ch {
    Episode,
    Perceive,
    Plan,
    Act,
    Robot,
    Events,
    /// Foxglove's schemas: the camera image, its annotations, the log lines; then the belief (JSON).
    Image,
    Annotations,
    Log,
    Belief,
    /// The 3-D panel's (`viz3d`): the camera's frame, the cloud, the candidates, the arm's path.
    Transforms,
    Cloud,
    Objects,
    ArmPath,
}

/// One channel of the episode log (and of the live view), with its schema.
pub struct LogChannel {
    pub topic: &'static str,
    pub schema_name: String,
    pub schema_encoding: &'static str,
    pub schema: Vec<u8>,
    pub message_encoding: &'static str,
}

/// Every channel of the log, in the order of their ids (1, 2, ...): the replay channels, each with
/// its message type's JSON Schema, then the viewer channels (`viz`).
pub fn log_channels() -> anyhow::Result<Vec<LogChannel>> {
    let json = |topic, name: &str, schema: schemars::Schema| -> anyhow::Result<LogChannel> {
        Ok(LogChannel {
            topic,
            schema_name: name.into(),
            schema_encoding: "jsonschema",
            schema: serde_json::to_vec(&schema)?,
            message_encoding: "json",
        })
    };
    let mut channels = vec![
        json(
            "/invigorate/episode",
            "invigorate.EpisodeHeader",
            schemars::schema_for!(EpisodeHeader),
        )?,
        json(
            PERCEIVE,
            "invigorate.perceive.Step",
            schemars::schema_for!(PerceiveRecord),
        )?,
        json(
            PLAN,
            "invigorate.plan.Step",
            schemars::schema_for!(StepRecord),
        )?,
        json(ACT, "invigorate.act.Step", schemars::schema_for!(ActRecord))?,
        json(
            ROBOT,
            "invigorate.robot.Report",
            schemars::schema_for!(RobotReport),
        )?,
        json(
            "/invigorate/events",
            "invigorate.Event",
            schemars::json_schema!({
                "type": "object",
                "properties": { "text": { "type": "string" } },
                "required": ["text"]
            }),
        )?,
    ];
    let protobuf = |(topic, s): (&'static str, super::viz::ChannelSchema)| LogChannel {
        topic,
        schema_name: s.name,
        schema_encoding: s.encoding,
        schema: s.data,
        message_encoding: "protobuf",
    };
    channels.extend(super::viz::schemas().into_iter().map(protobuf));
    channels.push(json(
        super::viz::BELIEF,
        "invigorate.Belief",
        schemars::schema_for!(super::viz::BeliefMessage),
    )?);
    channels.extend(super::viz3d::schemas().into_iter().map(protobuf));
    Ok(channels)
}

pub const PERCEIVE: &str = "/invigorate/perceive";
pub const PLAN: &str = "/invigorate/plan";
pub const ACT: &str = "/invigorate/act";
pub const ROBOT: &str = "/invigorate/robot";

/// An episode log read back.
pub struct EpisodeLog {
    pub header: EpisodeHeader,
    pub percepts: Vec<PerceiveRecord>,
    pub steps: Vec<StepRecord>,
    pub acts: Vec<ActRecord>,
    pub robot: Vec<RobotReport>,
}

/// Reads an episode log back; a message that does not parse is an error naming its channel and
/// sequence number.
pub fn read_log(path: &Path) -> anyhow::Result<EpisodeLog> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    read_log_bytes(&bytes, &path.display().to_string())
}

/// `read_log` of a log already in memory; `what` names it in errors.
pub fn read_log_bytes(bytes: &[u8], what: &str) -> anyhow::Result<EpisodeLog> {
    fn parse<T: serde::de::DeserializeOwned>(m: &LoggedMessage) -> anyhow::Result<T> {
        serde_json::from_slice(&m.data)
            .with_context(|| format!("{} message {}", m.topic, m.sequence))
    }
    let mut header = None;
    let (mut percepts, mut steps, mut acts, mut robot) = (vec![], vec![], vec![], vec![]);
    for m in messages_from_bytes(bytes, what)? {
        match m.topic.as_str() {
            "/invigorate/episode" => header = Some(parse(&m)?),
            PERCEIVE => percepts.push(parse(&m)?),
            PLAN => steps.push(parse(&m)?),
            ACT => acts.push(parse(&m)?),
            ROBOT => robot.push(parse(&m)?),
            _ => {}
        }
    }
    Ok(EpisodeLog {
        header: header.with_context(|| format!("{what}: no /invigorate/episode header"))?,
        percepts,
        steps,
        acts,
        robot,
    })
}

/// Reads an episode log back: its header and its planning steps in order.
pub fn read(path: &Path) -> anyhow::Result<(EpisodeHeader, Vec<StepRecord>)> {
    let log = read_log(path)?;
    Ok((log.header, log.steps))
}

/// One message of a log, as written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LoggedMessage {
    pub topic: String,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// Every message of a log, in the order written.
pub fn messages(path: &Path) -> anyhow::Result<Vec<LoggedMessage>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    messages_from_bytes(&bytes, &path.display().to_string())
}

/// `messages` of a log already in memory; `what` names it in errors.
pub fn messages_from_bytes(bytes: &[u8], what: &str) -> anyhow::Result<Vec<LoggedMessage>> {
    // mcap 0.26 (the newest) subtracts a chunk's inner record length from the chunk's remaining
    // bytes unchecked (sans_io/linear_reader.rs:745): a damaged chunk overflows it, a panic where
    // overflow checks are on (found by tests/parsers.rs). A damaged log is an error, not a crash.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read_messages(bytes, what)))
        .unwrap_or_else(|_| {
            anyhow::bail!("{what}: corrupt chunk (a record inside it runs past its end)")
        })
}

fn read_messages(bytes: &[u8], what: &str) -> anyhow::Result<Vec<LoggedMessage>> {
    mcap::MessageStream::new(bytes)
        .with_context(|| format!("{what}: not an MCAP file"))?
        .map(|m| {
            let m = m.with_context(|| format!("{what}: corrupt or truncated record"))?;
            Ok(LoggedMessage {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            })
        })
        .collect()
}

/// The episode's event lines (what the demo printed, health reports included), in order.
pub fn read_events(path: &Path) -> anyhow::Result<Vec<String>> {
    let mut lines = vec![];
    for m in messages(path)? {
        if m.topic == "/invigorate/events" {
            let v: serde_json::Value = serde_json::from_slice(&m.data)
                .with_context(|| format!("/invigorate/events message {}", m.sequence))?;
            lines.push(v["text"].as_str().unwrap_or_default().to_string());
        }
    }
    Ok(lines)
}
