//! The appliance: the task graph that turns camera frames and answers into robot motion.
//!
//! Tasks (config/appliance.toml names them, with their channel sizes and deadlines):
//! camera-in (Zenoh) -> perceive (the simulated networks on the simulated table; on a real camera
//! NanoDet, the object pool, G-Net, Q-Net and R-Net as booted, or the lexical grounder and the
//! stacking rule where their weights are not, labelled as such) ->
//! plan (the deterministic planning task) -> act (say / point / grasp through motion) -> robot (Zenoh,
//! ROS 1 actionlib through zenoh-bridge-ros1); answers and controller results flow back to plan.
//! Every planning input and decision is recorded to an MCAP log as it happens.

pub mod act;
pub mod annotate;
pub mod answer;
pub mod camera;
pub mod camera_run;
pub mod hand_over;
pub mod joints;
pub mod live;
pub mod live_client;
pub mod perception;
pub mod planning;
pub mod real_perception;
pub mod record;
pub mod remote;
pub mod replay;
pub mod sim_perception;
pub mod skew;
pub mod viz;
pub mod viz3d;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use image::RgbImage;
use invigorate_motion::kinematics::ArmConfig;
use invigorate_motion::MotionPlanner;
use invigorate_msg::{Action, ControllerCommand, MonitorEvent, Observation, TargetProbability};
use invigorate_planner::{Decision, ObservationModel, PlannerConfig, Policy};
use invigorate_transport::{keys, ros1, RobotLink, ZenohSettings};
use serde::Deserialize;
use tokio::sync::{mpsc, watch};

use crate::runtime::{supervise, Graph, Health, RestartPolicy, TaskKind};
use act::ActPlan;
use planning::{PlanInput, PlanningTask, StepRecord};
use record::{EpisodeHeader, Recorder};

pub use crate::runtime::Clock;
pub use crate::runtime::TaskSpec;

/// What the episode does when perception misses its deadline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StalePercept {
    /// Keep waiting for it.
    Wait,
    /// End the episode safely.
    Stop,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApplianceConfig {
    pub zenoh: ZenohSettings,
    pub tasks: Vec<TaskSpec>,
    /// How long the person has to answer a question.
    pub answer_timeout_ms: u64,
    /// What to do when perception misses its deadline.
    pub on_stale_percept: StalePercept,
    /// Restarts of a failed network task before the episode stops safely.
    pub max_restarts: u32,
    pub max_steps: usize,
    /// Camera backend: before the first percept the torso goes to the work height the grasps are
    /// planned for, and the head looks at this base-frame point (the table's centre), if given.
    #[serde(default)]
    pub look_at: Option<[f64; 3]>,
    /// How long the episode waits at its start for the robot (its first joint state) before it
    /// stops, saying so.
    #[serde(default = "default_robot_wait_ms")]
    pub robot_wait_ms: u64,
    /// Grasps of one object in a row whose fingers close on nothing before the episode stops,
    /// saying so (the object may be out of the gripper's reach of what the camera saw of it).
    #[serde(default = "default_max_missed_grasps")]
    pub max_missed_grasps: u32,
    /// At the hand-over the arm holds the object out until the person answers ("got it"), or this
    /// long (with a spoken countdown), before the gripper opens.
    #[serde(default = "default_hand_over_hold_ms")]
    pub hand_over_hold_ms: u64,
    /// `invigorate service` on the robot: its boot waits, episode logs and policy.
    #[serde(default)]
    pub service: crate::service::ServiceConfig,
    /// The live view (Foxglove WebSocket) that `run` and `service` serve, if any.
    #[serde(default)]
    pub live: Option<LiveConfig>,
}

/// `[live]`: where the Foxglove WebSocket live view listens (read-only: viewers subscribe, nothing
/// more).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LiveConfig {
    #[serde(default = "loopback")]
    pub host: String,
    pub port: u16,
}

fn loopback() -> String {
    "127.0.0.1".into()
}

impl LiveConfig {
    /// What serving beyond loopback means, said at start: the foxglove server takes no login.
    pub fn open_warning(&self) -> Option<String> {
        let loopback = self
            .host
            .parse::<std::net::IpAddr>()
            .map_or(self.host == "localhost", |a| a.is_loopback());
        (!loopback).then(|| {
            format!(
                "the live view on {}:{} has no login (the Foxglove WebSocket server takes none): \
                 anyone who reaches this address can watch the episode; keep it on 127.0.0.1 and \
                 use `invigorate monitor --foxglove` with a Zenoh login, or an SSH tunnel",
                self.host, self.port
            )
        })
    }

    pub async fn start(&self) -> anyhow::Result<Arc<live::LiveView>> {
        if let Some(w) = self.open_warning() {
            eprintln!("warning: {w}");
        }
        let view = live::LiveView::start(&self.host, self.port).await?;
        println!(
            "live view: ws://{}:{} (Foxglove WebSocket, read-only)",
            self.host,
            view.port()
        );
        Ok(view)
    }
}

fn default_robot_wait_ms() -> u64 {
    10_000
}

fn default_max_missed_grasps() -> u32 {
    3
}

fn default_hand_over_hold_ms() -> u64 {
    10_000
}

pub const APPLIANCE_TOML: &str = include_str!("../../../config/appliance.toml");

impl ApplianceConfig {
    /// The graph file at `path`, or the built-in config/appliance.toml.
    pub fn load(path: Option<&std::path::Path>) -> anyhow::Result<Self> {
        match path {
            Some(p) => Self::from_toml(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            ),
            None => Self::from_toml(APPLIANCE_TOML),
        }
    }

    pub fn from_toml(text: &str) -> anyhow::Result<Self> {
        let c: ApplianceConfig = toml::from_str(text).context("appliance config")?;
        c.validate()?;
        Ok(c)
    }

    /// The graph file's wiring, checked (`Graph::load`): unknown kinds, dangling edges, mismatched
    /// message types and unbuffered cycles are refused with the task named.
    pub fn validate(&self) -> anyhow::Result<()> {
        if self.max_missed_grasps == 0 {
            anyhow::bail!("appliance config: max_missed_grasps must be at least 1 (a grasp is tried once at least)");
        }
        self.graph().map(|_| ())
    }

    pub fn graph(&self) -> anyhow::Result<Graph> {
        Graph::load(&self.tasks).map_err(|e| anyhow::anyhow!("appliance config: {e}"))
    }
}

/// How one episode ended on the appliance side.
#[derive(Clone, Debug, PartialEq)]
pub enum EpisodeEnd {
    HandedOver(u32),
    GaveUp,
    /// The camera shows no object on the table: said, and nothing moved for it.
    NothingSeen,
    /// The person said the object is not on the table: said back, nothing more moved for it.
    NotHere,
    StepLimit,
    /// Stopped safely: the reason (a controller timeout, no percept, a silent person, shutdown).
    SafeStop(String),
}

pub struct EpisodeReport {
    pub end: EpisodeEnd,
    pub steps: Vec<StepRecord>,
    pub log: PathBuf,
    pub questions: usize,
}

/// What the appliance needs to run one episode.
pub struct EpisodeSetup {
    pub seed: u64,
    pub policy: Policy,
    pub log: PathBuf,
    pub planner: PlannerConfig,
    pub model: ObservationModel,
    pub motion: Arc<MotionPlanner>,
    pub config: ApplianceConfig,
    pub observation_model_json: String,
    /// Panics injected into tasks (fault tests).
    pub panics: InjectedPanics,
    pub print: bool,
    /// Where to write an annotated PNG per decision (None: none).
    pub png_dir: Option<PathBuf>,
    /// Render the simulated table for the log's viewer channels (picture, 3-D) even without PNGs
    /// or a live view (a camera's frames always have a picture).
    pub pictures: bool,
    /// Set to true on SIGINT/SIGTERM: the robot is stopped, the episode ends, the log is finished.
    pub shutdown: watch::Receiver<bool>,
    /// The networks boot loaded and warmed up.
    pub networks: Vec<crate::boot::NetworkReady>,
    pub backend: Backend,
    /// The time every task reads: the wall clock, or a driven one (the determinism test).
    pub clock: Clock,
    /// Where each planning step's task times go (`invigorate latency`), if anywhere.
    pub probe: Option<mpsc::UnboundedSender<StepTiming>>,
    /// How long the episode's monitor history stays queryable after its end (a process about to
    /// exit gives a monitor that is still connecting the time to catch up).
    pub monitor_linger: Duration,
    /// The log's writes fail once this many bytes are in the file (fault tests: a full disk).
    pub log_fails_after: Option<u64>,
    /// The live view (Foxglove WebSocket) that gets every message of the log, if one is served.
    pub live: Option<Arc<live::LiveView>>,
    /// Where the episode promises, stage by stage, by when it moves on (the service's watchdog
    /// reads it).
    pub progress: Option<crate::runtime::Progress>,
}

impl EpisodeSetup {
    /// Whether the simulated table is rendered for the viewer channels: for PNGs, for a live view,
    /// or on request (a camera's frames always come with their picture).
    fn renders_pictures(&self) -> bool {
        self.png_dir.is_some() || self.pictures || self.live.is_some()
    }
}

/// Panics injected into a task's first incarnation, for the fault tests: perceive at that step,
/// camera-in at that frame, joints-in at that message.
#[derive(Clone, Copy, Debug, Default)]
pub struct InjectedPanics {
    pub perceive_step: Option<u64>,
    pub camera_in_frame: Option<u64>,
    pub joints_in_message: Option<u64>,
    /// act at its n-th decision (1-based).
    pub act_decision: Option<u64>,
    /// Not a panic: the camera perceive task stops answering at this step, as a deadlock would.
    pub perceive_stalls_at: Option<u64>,
}

/// Where percepts come from.
#[derive(Clone)]
pub enum Backend {
    /// The simulated table: scene frames on `keys::SIM_FRAME`, the simulated networks
    /// (`sim_perception`).
    Simulated { world: Arc<sim_perception::World> },
    /// A real head camera: sensor_msgs/Image and PointCloud2 on the camera's keys, NanoDet, and the
    /// networks booted (`real_perception::NETWORKS*`; without G-Net, `STAND_INS`).
    Camera {
        detector: Arc<invigorate_vision::nanodet::Detector>,
        /// G-Net and its objectness; None: the lexical grounder stands in.
        grounding: Option<Arc<invigorate_gnet::Grounding>>,
    },
}

/// A percept for the request of step `step`, with its time of validity (the frame's stamp) and the
/// picture it was seen in.
pub(crate) struct Perceived {
    pub step: u64,
    pub stamp_ns: u64,
    pub observation: Observation,
    pub picture: Option<Arc<RgbImage>>,
    /// The 3-D view of the same frame (cloud, candidates' extents, camera pose), where pictures are
    /// wanted and the frame had a cloud.
    pub scene: Option<Arc<viz3d::Scene3d>>,
    /// The perceive side's own time per stage, milliseconds (empty when served elsewhere).
    pub stages: Vec<(&'static str, f64)>,
    /// The perceive task's input, as recorded on `/invigorate/perceive` for replay (the simulated
    /// backend's frames; None for camera images, which are not recorded).
    pub input: Option<serde_json::Value>,
}

/// One planning step's compute times through the graph, each measured by the task itself: what
/// `invigorate latency` collects from real episodes (`EpisodeSetup::probe`).
#[derive(Clone, Debug, PartialEq)]
pub struct StepTiming {
    /// The episode's percept number (1: its first).
    pub step: u64,
    /// camera-in's and perceive's stages, in order, milliseconds.
    pub perceive: Vec<(&'static str, f64)>,
    pub plan_ms: f64,
    /// act's motion planning of the step's first decision (None: nothing to act on).
    pub act_ms: Option<f64>,
    /// The runtime's own time from the percept's arrival to the first command going out (or the
    /// step's end), less plan and act: recording, logging, monitoring, channel hand-offs.
    pub runtime_ms: f64,
}

/// The perceive task's requests: one receiver that every incarnation of the task reads in turn.
pub(crate) type Requests = Arc<tokio::sync::Mutex<mpsc::Receiver<PerceiveRequest>>>;

#[derive(Clone, Debug)]
pub(crate) struct PerceiveRequest {
    after_ns: u64,
    step: u64,
    /// The person's descriptions since the request, in order (grounded with it).
    descriptions: Vec<String>,
}

/// The newest frame valid at or after `after_ns` (waiting for one; `valid_from` None: a frame that
/// never counts); None once the camera is gone.
pub(crate) async fn newest_after<T: Clone>(
    frames: &mut watch::Receiver<Option<T>>,
    after_ns: u64,
    valid_from: impl Fn(&T) -> Option<u64>,
) -> Option<T> {
    loop {
        if let Some(f) = frames
            .borrow_and_update()
            .as_ref()
            .filter(|f| valid_from(f).is_some_and(|t| t >= after_ns))
        {
            return Some(f.clone());
        }
        frames.changed().await.ok()?;
    }
}

/// What the camera backend's perceive task runs: the booted detector, the kinematics that place a
/// cloud, and the expression it grounds.
#[derive(Clone)]
pub(crate) struct CameraNetworks {
    pub detector: Arc<invigorate_vision::nanodet::Detector>,
    pub grounding: Option<Arc<invigorate_gnet::Grounding>>,
    pub motion: Arc<MotionPlanner>,
    pub expression: invigorate_language::Expression,
}

/// The perception task on a real camera: detect, track, relate and ground the newest frame valid
/// after `after_ns`, decoded only then. The networks run on a blocking thread; a frame perception
/// refuses (a damaged image or cloud) is reported and the next one taken. A panic inside ends the
/// task for the supervisor.
pub(crate) async fn camera_perceive_task(
    nets: CameraNetworks,
    frames: watch::Receiver<Option<real_perception::RawFrame>>,
    rx: Requests,
    tx: mpsc::Sender<Perceived>,
    next_id: Arc<std::sync::atomic::AtomicU32>,
    panic_at: Option<u64>,
    stall_at: Option<u64>,
) {
    use std::sync::atomic::Ordering;
    let first = next_id.load(Ordering::SeqCst);
    let CameraNetworks {
        detector,
        grounding,
        motion,
        expression,
    } = nets;
    // What the second stage runs: the stacking rule stands in for R-Net until it lands.
    let stage = if grounding.as_ref().is_some_and(|g| g.depth.is_some()) {
        "relate + ground + caption (R-Net's depth half, G-Net, Q-Net)"
    } else if grounding.is_some() {
        "relate + ground + caption (stacking stand-in for R-Net, G-Net, Q-Net)"
    } else {
        "relate + ground (stand-ins for R-Net, G-Net)"
    };
    let mut perception = Some(real_perception::RealPerception::new(
        detector, grounding, expression, first,
    ));
    while let Some(req) = rx.lock().await.recv().await {
        if panic_at == Some(req.step) {
            panic!("injected perception fault at step {}", req.step);
        }
        if stall_at == Some(req.step) {
            std::future::pending::<()>().await;
        }
        let mut frames = frames.clone();
        loop {
            let Some(raw) = newest_after(&mut frames, req.after_ns, |f| f.valid_from_ns()).await
            else {
                return;
            };
            let mut p = perception
                .take()
                .expect("perception is put back after each frame");
            p.describe(&req.descriptions);
            let motion = motion.clone();
            let (p, result) = tokio::task::spawn_blocking(move || {
                let r = raw
                    .decode(&motion.kin)
                    .and_then(|frame| p.observe(&frame).map(|o| (o, frame)));
                let ms = p.last_ms;
                let scene = r
                    .as_ref()
                    .ok()
                    .and_then(|(_, frame)| real_perception::scene3d(frame, &p.last_extents))
                    .map(Arc::new);
                (
                    p,
                    r.map(|(observation, frame)| Perceived {
                        step: req.step,
                        // Valid from the older of image and cloud: both must postdate the motion.
                        stamp_ns: frame.valid_from_ns().unwrap_or(frame.stamp_ns),
                        observation,
                        picture: Some(frame.rgb.clone()),
                        scene,
                        stages: vec![
                            ("decode (sensor_msgs/Image, PointCloud2)", frame.decode_ms),
                            ("detect + track (NanoDet, object pool)", ms[0]),
                            (stage, ms[1]),
                        ],
                        input: None,
                    }),
                )
            })
            .await
            .expect("camera perception panicked");
            next_id.store(p.next_id(), Ordering::SeqCst);
            perception = Some(p);
            match result {
                Ok(out) => {
                    if tx.send(out).await.is_err() {
                        return;
                    }
                    break;
                }
                Err(e) => {
                    eprintln!("perceive: frame refused: {e:#}");
                    if frames.changed().await.is_err() {
                        return;
                    }
                }
            }
        }
    }
}

/// Runs one episode on an open session: the robot side answers on the same keys (simulated or real).
pub async fn run_episode(
    session: zenoh::Session,
    setup: EpisodeSetup,
    expression: &str,
) -> anyhow::Result<EpisodeReport> {
    let cfg = &setup.config;
    let graph = cfg.graph()?;
    let clock = setup.clock.clone();
    let robot_deadline = Duration::from_millis(graph.task(TaskKind::Robot).deadline_ms);
    let mut link =
        RobotLink::new(session.clone(), &cfg.zenoh.bridge_namespace, robot_deadline).await?;
    let header = EpisodeHeader {
        seed: setup.seed,
        policy: setup.policy,
        expression: expression.to_string(),
        planner_config: setup.planner.clone(),
        observation_model: setup.observation_model_json.clone(),
    };
    let mut rec = Recorder::create_with(
        &setup.log,
        &header,
        clock.clone(),
        setup.log_fails_after,
        record::Mirrors {
            live: setup.live.clone(),
            zenoh: Some(session.clone()),
            // The arm's path is drawn where the viewer channels are written.
            arm: (matches!(setup.backend, Backend::Camera { .. }) || setup.renders_pictures())
                .then(|| setup.motion.clone()),
        },
    )?;
    let say = |text: String| {
        let s = session.clone();
        let key = keys::ros_key(ros1::STRING, &cfg.zenoh.bridge_namespace, keys::SAY);
        async move {
            invigorate_transport::qos::put_control(&s, key, ros1::encode_string(&text))
                .await
                .map_err(|e| anyhow::anyhow!("speech out: {e}"))
        }
    };
    // The monitor's stream goes out from a task of its own, in order, off the decision path. Each
    // event carries (episode, index); a query on the stream's keys is answered with the episode's
    // events so far, so a monitor that joins late shows it from the start (`monitor_feed`).
    let (monitor_tx, mut monitor_rx) = mpsc::unbounded_channel::<MonitorEvent>();
    let monitor_id = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    type History = Arc<std::sync::Mutex<Vec<(String, Vec<u8>, Vec<u8>)>>>;
    let history: History = Default::default();
    let monitor_task = {
        let (s, history) = (session.clone(), history.clone());
        tokio::spawn(async move {
            let mut index = 0;
            while let Some(ev) = monitor_rx.recv().await {
                index += 1;
                let key = keys::monitor(ev.kind());
                let payload = serde_json::to_vec(&ev).expect("json");
                let at = crate::monitor_feed::attachment(monitor_id, index);
                history.lock().expect("history lock").push((
                    key.clone(),
                    payload.clone(),
                    at.clone(),
                ));
                let _ = s.put(key, payload).attachment(at).await;
            }
        })
    };
    let history_queryable = session
        .declare_queryable(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .map_err(|e| anyhow::anyhow!("the monitor's history: {e}"))?;
    let history_task = {
        let history = history.clone();
        tokio::spawn(async move {
            while let Ok(q) = history_queryable.recv_async().await {
                let events = history.lock().expect("history lock").clone();
                for (key, payload, at) in events {
                    let _ = q.reply(key, payload).attachment(at).await;
                }
            }
        })
    };
    let publish = |ev: MonitorEvent| {
        let _ = monitor_tx.send(ev);
        std::future::ready(())
    };

    // Refused before any task starts: nothing to stop, nothing but the log to close.
    let parsed = match &setup.backend {
        Backend::Simulated { .. } => None,
        Backend::Camera { grounding, .. } => {
            match real_perception::parse_request(expression, grounding.as_deref()) {
                Ok(e) => Some(e),
                Err(e) => {
                    let _ = rec.event(clock.now_ns(), &format!("refused: {e}"));
                    rec.finish()?;
                    say(format!("Sorry, I did not understand: {e}.")).await?;
                    anyhow::bail!("{e}");
                }
            }
        }
    };
    // Every task below runs under the same supervisor: restarted with back-off when it fails, given
    // up on after `max_restarts` (the episode then stops safely with the reason).
    let policy = RestartPolicy {
        max_restarts: cfg.max_restarts,
        backoff: Duration::from_millis(100),
    };
    let (health_tx, mut health_rx) = mpsc::unbounded_channel::<Health>();
    let over = Arc::new(AtomicBool::new(false));
    let done = {
        let over = over.clone();
        move || over.load(Ordering::SeqCst)
    };
    let injected = setup.panics;
    // What the input tasks receive, held to the graph file's rates and deadlines.
    let (camera_meter, joints_meter) = (
        Arc::new(crate::runtime::InputMeter::default()),
        Arc::new(crate::runtime::InputMeter::default()),
    );
    // joints-in: the arm's measured configuration, and the head and torso for camera-in.
    let (joints_tx, mut joints_rx) = watch::channel::<Option<(u64, ArmConfig)>>(None);
    // When the arm last stopped (the clock's reading after the motion): act plans from a joint
    // state stamped no earlier.
    let mut arm_stopped_ns = 0u64;
    let (head_tx, head_rx) = watch::channel(joints::HeadStates::default());
    let mut head_measured = head_rx.clone();
    let skew = Arc::new(skew::ClockSkew::new(clock.clone()));
    let joint_outputs = joints::JointOutputs {
        arm: Arc::new(joints_tx),
        head: Arc::new(head_tx),
        skew: Some(skew.clone()),
    };
    let joints_id = graph
        .node(TaskKind::JointsIn)
        .map_or("joints".to_string(), |n| n.id.clone());
    let joints_task = {
        let (s, motion, meter) = (session.clone(), setup.motion.clone(), joints_meter.clone());
        let ns = cfg.zenoh.bridge_namespace.clone();
        supervise(
            joints_id,
            policy,
            health_tx.clone(),
            done.clone(),
            move |k| {
                joints::joints_in(
                    s.clone(),
                    ns.clone(),
                    motion.clone(),
                    joint_outputs.clone(),
                    injected.joints_in_message.filter(|_| k == 0),
                    meter.clone(),
                )
            },
        )
    };
    let answers_sub = session
        .declare_subscriber(keys::ros_key(
            ros1::STRING,
            &cfg.zenoh.bridge_namespace,
            keys::ANSWER,
        ))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;

    // camera-in and perceive: here, or served on another host and reached over Zenoh.
    let (req_tx, req_rx) =
        mpsc::channel::<PerceiveRequest>(graph.capacity_into(TaskKind::Perceive));
    let req_rx: Requests = Arc::new(tokio::sync::Mutex::new(req_rx));
    let (obs_tx, mut obs_rx) = mpsc::channel(graph.capacity_into(TaskKind::Plan));
    let perceive_id = graph.task(TaskKind::Perceive).id.clone();
    let remote_host = graph.remote_host(TaskKind::Perceive).map(str::to_string);
    let perception_tasks: Vec<tokio::task::JoinHandle<()>> = match &remote_host {
        Some(_) => {
            let (s, task, seed, e) = (
                session.clone(),
                perceive_id.clone(),
                setup.seed,
                expression.to_string(),
            );
            vec![supervise(
                perceive_id.clone(),
                policy,
                health_tx.clone(),
                done.clone(),
                move |_| {
                    remote::perceive_proxy(
                        s.clone(),
                        task.clone(),
                        seed,
                        e.clone(),
                        req_rx.clone(),
                        obs_tx.clone(),
                    )
                },
            )]
        }
        None => perception::spawn(
            perception::PerceptionSetup {
                session: session.clone(),
                backend: setup.backend.clone(),
                seed: setup.seed,
                expression: parsed.clone(),
                camera_id: graph.task(TaskKind::CameraIn).id.clone(),
                perceive_id: perceive_id.clone(),
                head: head_rx,
                motion: setup.motion.clone(),
                clock: clock.clone(),
                policy,
                panics: injected,
                pictures: setup.renders_pictures(),
                camera_meter: camera_meter.clone(),
                namespace: cfg.zenoh.bridge_namespace.clone(),
            },
            health_tx.clone(),
            done.clone(),
            req_rx,
            obs_tx,
        )?
        .into(),
    };
    drop(health_tx);

    let mut planning = PlanningTask::new(
        setup.planner.clone(),
        setup.model.clone(),
        setup.policy,
        setup.seed,
        expression,
    );
    let motion = setup.motion.clone();
    let torso = motion.kin.cfg.poses.work_torso;
    let mut arm: ArmConfig = motion.kin.cfg.poses.tuck;
    // Grasps in a row whose fingers closed on nothing, per object.
    let mut missed: std::collections::BTreeMap<u32, u32> = Default::default();
    let mut steps = vec![];
    let mut step_no = 0u64;
    let mut acts = 0u64;
    let mut after_ns = 0u64;
    let perceive_deadline = Duration::from_millis(graph.task(TaskKind::Perceive).deadline_ms);
    let answer_timeout = Duration::from_millis(cfg.answer_timeout_ms);
    // A gripper goal nearer closed than half open is a close.
    let robot = RobotTask {
        joints: joints_meter.clone(),
        silence: Duration::from_millis(graph.task(TaskKind::JointsIn).deadline_ms),
        progress: setup.progress.clone(),
        shutdown: setup.shutdown.clone(),
        close_below: setup.motion.kin.cfg.gripper.open / 2.0,
        clock: clock.clone(),
    };
    let robot_margin = Duration::from_millis(graph.task(TaskKind::Robot).deadline_ms);
    let print = setup.print;
    let log_line = |rec: &mut Recorder, text: String| {
        if print {
            println!("{text}");
        }
        let _ = rec.event(clock.now_ns(), &text);
    };
    let perception_kind = match &setup.backend {
        Backend::Simulated { .. } => "simulated networks (the simulated table has no photographs)",
        Backend::Camera {
            grounding: None, ..
        } => real_perception::STAND_INS,
        Backend::Camera {
            grounding: Some(g), ..
        } if g.depth.is_some() && g.rnet.is_some() => real_perception::NETWORKS_WITH_RNET_AND_DEPTH,
        Backend::Camera {
            grounding: Some(g), ..
        } if g.depth.is_some() => real_perception::NETWORKS_WITH_DEPTH,
        Backend::Camera {
            grounding: Some(g), ..
        } if g.rnet.is_some() => real_perception::NETWORKS_WITH_RNET,
        Backend::Camera {
            grounding: Some(_), ..
        } => real_perception::NETWORKS,
    };
    log_line(
        &mut rec,
        format!(
            "episode: \"{expression}\", policy {}, seed {} (perception: {perception_kind})",
            setup.policy.label(),
            setup.seed
        ),
    );
    publish(MonitorEvent::Ready {
        policy: setup.policy.label().into(),
        perception: perception_kind.into(),
        networks: setup.networks.clone(),
    })
    .await;
    if let Some(e) = &parsed {
        if !e.resolved.is_empty() || !e.unknown.is_empty() {
            log_line(
                &mut rec,
                format!(
                    "request: read {}; left out (unknown): {}",
                    e.resolved
                        .iter()
                        .map(|(w, k)| format!("'{w}' as '{k}'"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    e.unknown.join(", ")
                ),
            );
        }
        publish(MonitorEvent::Request {
            text: e.text.clone(),
            resolved: e.resolved.clone(),
            unknown: e.unknown.clone(),
        })
        .await;
    }

    // The robot must be there (its joint states flowing) before anything is asked of it; bounded.
    let mut cannot_start = None;
    let within = Duration::from_millis(cfg.robot_wait_ms);
    robot.promise(within, "waiting for the robot's first joint state");
    // A robot that answers within half a second is simply there: nothing to report.
    let grace = Instant::now();
    while joints_meter.count() == 0 && grace.elapsed() < within.min(Duration::from_millis(500)) {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    if joints_meter.count() == 0 {
        log_line(
            &mut rec,
            format!(
                "waiting for the robot: no joint state on {} yet (up to {} ms)",
                keys::JOINT_STATES,
                within.as_millis()
            ),
        );
        let waited = grace;
        while joints_meter.count() == 0 && waited.elapsed() < within && !*setup.shutdown.borrow() {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        if joints_meter.count() == 0 {
            cannot_start = Some(format!(
                "no robot: no joint state on {} within {} ms",
                keys::JOINT_STATES,
                within.as_millis()
            ));
        } else {
            log_line(
                &mut rec,
                format!("the robot is up after {} ms", waited.elapsed().as_millis()),
            );
        }
    }

    if let (Backend::Camera { .. }, None) = (&setup.backend, &cannot_start) {
        // Get ready: the torso to the work height (every grasp is planned for it), the head onto the
        // table; only frames taken after that count.
        let measured = match tokio::time::timeout(
            Duration::from_secs(1),
            head_measured.wait_for(|h| h.newest().is_some()),
        )
        .await
        {
            Ok(Ok(h)) => h.newest(),
            _ => None,
        };
        let [pan, tilt, torso_now] = measured.unwrap_or_else(|| {
            log_line(
                &mut rec,
                "  no head/torso joint state within 1 s: planning from the work pose".into(),
            );
            [0.0, 0.0, torso]
        });
        let mut cmds = vec![];
        match motion.torso_to(torso_now, torso) {
            Ok(t) => cmds.push(ControllerCommand::Torso(t.trajectory)),
            Err(e) => log_line(&mut rec, format!("  torso: {e}")),
        }
        // The arm where the last episode left it (held out at the hand-over pose, in front of the
        // camera): out of the view before the first look.
        if let Some((_, q)) = *joints_rx.borrow() {
            arm = q;
        }
        if !act::at_rest(&motion, &arm) {
            match act::out_of_view(&motion, &arm, torso) {
                Ok(back) => {
                    log_line(
                        &mut rec,
                        "  arm: out of the camera's view before the first look".into(),
                    );
                    cmds.extend(back.commands);
                    arm = back.waypoints[0];
                }
                Err(e) => log_line(
                    &mut rec,
                    format!("  arm: no way out of the camera's view ({e}); the first frames may show it"),
                ),
            }
        }
        if let Some(p) = cfg.look_at {
            match motion.look_at([pan, tilt], torso, p) {
                Ok((h, _)) => cmds.push(ControllerCommand::Head(h.trajectory)),
                Err(e) => log_line(&mut rec, format!("  head: cannot look at {p:?}: {e}")),
            }
        }
        // Whatever cuts the motion short (a shutdown, a timeout), every controller stops.
        if let Err(e) = robot.turn(&mut link, &cmds, &mut rec, &log_line).await {
            cannot_start = Some(format!("getting ready: {e}"));
        }
        after_ns = clock.now_ns();
        // The arm is planned from a joint state stamped after this (it may have moved).
        joints_rx.borrow_and_update();
        arm_stopped_ns = after_ns;
    }
    // A task on another host must be up before the episode starts; bounded by its deadline.
    if let (Some(host), None) = (&remote_host, &cannot_start) {
        let within = Duration::from_millis(graph.task(TaskKind::Perceive).deadline_ms);
        if remote::wait_alive(&session, &perceive_id, within).await {
            log_line(
                &mut rec,
                format!("graph: task '{perceive_id}' is served on host '{host}'"),
            );
        } else {
            cannot_start = Some(format!(
                "task '{perceive_id}' on host '{host}' did not come up within {} ms (no liveliness on {})",
                within.as_millis(),
                keys::graph_alive(&perceive_id)
            ));
        }
    }
    let mut shutdown = setup.shutdown.clone();
    let end = 'episode: loop {
        if let Some(why) = cannot_start.take() {
            break EpisodeEnd::SafeStop(why);
        }
        if *shutdown.borrow() {
            link.safe_stop().await;
            break EpisodeEnd::SafeStop(SHUT_DOWN.into());
        }
        if let Some(why) = rec.failure() {
            link.safe_stop().await;
            break EpisodeEnd::SafeStop(format!("episode log: {why}"));
        }
        if steps.len() >= cfg.max_steps {
            break EpisodeEnd::StepLimit;
        }
        // perceive: a complete percept valid after the last action, under supervision.
        step_no += 1;
        let t_req = clock.now_ns();
        let asked = Instant::now();
        if let Some(w) = skew.take_warning() {
            log_line(&mut rec, w);
        }
        let request = PerceiveRequest {
            // The frames' stamps are the robot's clock.
            after_ns: skew.robot_time(after_ns),
            step: step_no,
            descriptions: planning.descriptions.clone(),
        };
        // Planning and acting on the percept come within the same promise's grace.
        robot.promise(perceive_deadline, "a percept");
        if req_tx.send(request.clone()).await.is_err() {
            break 'episode EpisodeEnd::SafeStop(format!("{perceive_id} task gone"));
        }
        let Perceived {
            stamp_ns: stamp,
            observation: obs,
            picture,
            scene,
            stages,
            input: perceive_input,
            ..
        } = loop {
            tokio::select! {
                // A shutdown while perception works (or waits for a frame) ends the episode now.
                Ok(()) = shutdown.changed() => {
                    if *shutdown.borrow() {
                        link.safe_stop().await;
                        break 'episode EpisodeEnd::SafeStop(SHUT_DOWN.into());
                    }
                }
                got = obs_rx.recv() => match got {
                    // A percept for an earlier request (sent again after a restart) is stale.
                    Some(p) if p.step == step_no => break p,
                    Some(_) => continue,
                    // The supervisor reports why before it lets go of the channel.
                    None => {
                        let why = match health_rx.try_recv() {
                            Ok(h) if stop_reason(&h).is_some() => {
                                log_line(&mut rec, health_text(&h, cfg.max_restarts));
                                publish(MonitorEvent::Health(h.clone())).await;
                                stop_reason(&h).expect("given up")
                            }
                            _ => format!("{perceive_id} task gone"),
                        };
                        link.safe_stop().await;
                        break 'episode EpisodeEnd::SafeStop(why);
                    }
                },
                Some(h) = health_rx.recv() => {
                    log_line(&mut rec, health_text(&h, cfg.max_restarts));
                    publish(MonitorEvent::Health(h.clone())).await;
                    link.safe_stop().await;
                    if let Some(why) = stop_reason(&h) {
                        break 'episode EpisodeEnd::SafeStop(why);
                    }
                    // The request the failed incarnation took is asked again.
                    if h.task() == perceive_id && req_tx.send(request.clone()).await.is_err() {
                        break 'episode EpisodeEnd::SafeStop(format!("{perceive_id} task gone"));
                    }
                }
                _ = tokio::time::sleep(perceive_deadline) => {
                    log_line(&mut rec, format!("health: perceive missed its {} ms deadline", perceive_deadline.as_millis()));
                    if cfg.on_stale_percept == StalePercept::Stop {
                        link.safe_stop().await;
                        // A silent camera is the reason, when it is one (here, not on another host).
                        let camera = graph.task(TaskKind::CameraIn);
                        let silent = camera_meter.silent_for(asked, Instant::now());
                        let why = if remote_host.is_none() && silent.as_millis() > camera.deadline_ms as u128 {
                            format!(
                                "no percept within the deadline: {} sent no frame for {:.1} s (its deadline {} ms)",
                                camera.id,
                                silent.as_secs_f64(),
                                camera.deadline_ms
                            )
                        } else {
                            "no percept within the deadline".into()
                        };
                        break 'episode EpisodeEnd::SafeStop(why);
                    }
                }
            }
        };
        let perceive_ms = clock.ms_since(t_req);
        if let Some(input) = perceive_input {
            let _ = rec.perceive(
                stamp,
                &crate::runtime::Recorded {
                    input,
                    output: obs.clone(),
                },
            );
        }
        let percept_in = Instant::now();
        let seen: Vec<String> = obs
            .objects
            .iter()
            .map(|d| format!("{}:{}", d.id, d.label))
            .collect();
        log_line(
            &mut rec,
            format!(
                "step {}: saw {} objects [{}] ({perceive_ms:.1} ms)",
                steps.len() + 1,
                obs.objects.len(),
                seen.join(" ")
            ),
        );
        if let Some(words) = &obs.percept.stated {
            log_line(&mut rec, format!("  said: {}", stated_line(words)));
        }
        publish(MonitorEvent::Percept {
            step: step_no,
            objects: obs.objects.clone(),
        })
        .await;
        if obs.objects.is_empty() {
            log_line(&mut rec, "  nothing on the table to hand over".into());
            say(NOTHING_SEEN.into()).await?;
            break 'episode EpisodeEnd::NothingSeen;
        }
        let input = PlanInput::Percept {
            observation: obs.clone(),
        };
        let t_plan = clock.now_ns();
        let mut record = match guarded("plan", || planning.on_input(&input)) {
            Ok(r) => r,
            Err(why) => {
                log_line(&mut rec, format!("health: {why}; stopping"));
                link.safe_stop().await;
                break 'episode EpisodeEnd::SafeStop(why);
            }
        };
        let plan_ms = clock.ms_since(t_plan);
        if plan_ms > graph.task(TaskKind::Plan).deadline_ms as f64 {
            log_line(
                &mut rec,
                format!(
                    "health: plan took {plan_ms:.1} ms, over its {} ms deadline",
                    graph.task(TaskKind::Plan).deadline_ms
                ),
            );
        }
        publish(MonitorEvent::Timing {
            perceive_ms,
            plan_ms,
        })
        .await;
        let _ = rec.step(stamp, &record);
        steps.push(record.clone());
        // The probe's reading of this step, completed by act's time below.
        let mut timing = setup.probe.as_ref().map(|_| StepTiming {
            step: step_no,
            perceive: stages,
            plan_ms,
            act_ms: None,
            runtime_ms: 0.0,
        });

        // Act on decisions until one needs a new percept.
        loop {
            // Failures of the input tasks while the robot acted: reported now, and a task given up
            // on stops the episode.
            while let Ok(h) = health_rx.try_recv() {
                log_line(&mut rec, health_text(&h, cfg.max_restarts));
                publish(MonitorEvent::Health(h.clone())).await;
                if let Some(why) = stop_reason(&h) {
                    link.safe_stop().await;
                    break 'episode EpisodeEnd::SafeStop(why);
                }
            }
            let Some(decision) = record.output.decision.clone() else {
                if let Some(r) = &record.output.rejected {
                    log_line(&mut rec, format!("  rejected: {r}"));
                }
                if let (Some(mut t), Some(probe)) = (timing.take(), &setup.probe) {
                    t.runtime_ms = percept_in.elapsed().as_secs_f64() * 1e3 - t.plan_ms;
                    let _ = probe.send(t);
                }
                break;
            };
            show_belief(&mut |t| log_line(&mut rec, t), &decision);
            if let (Some(dir), Some(picture)) = (
                setup.png_dir.as_ref().filter(|_| annotate::font_ready()),
                picture.as_ref(),
            ) {
                let caption = match decision.action {
                    Action::Ask { object, .. } => obs.object(object).map(|o| o.caption.as_str()),
                    _ => None,
                };
                let frame = annotate::Frame {
                    step: steps.len(),
                    picture,
                    observation: &obs,
                    belief: planning.belief(),
                    decision: Some(&decision),
                    caption,
                    expression: &planning.expression(),
                };
                let path = dir.join(format!("step-{:02}.png", steps.len()));
                if let Err(e) = annotate::draw(&frame, &path) {
                    log_line(&mut rec, format!("  (no picture: {e})"));
                }
            }
            if let Some(picture) = &picture {
                let _ = rec.viz(
                    stamp,
                    viz::VizStep {
                        step: steps.len(),
                        picture: picture.clone(),
                        observation: obs.clone(),
                        targets: decision.targets.iter().map(|g| (g.goal, g.p)).collect(),
                        action: decision.action.clone(),
                        value: decision.value,
                        scene: scene.clone(),
                    },
                );
            }
            publish(MonitorEvent::Belief {
                targets: decision
                    .targets
                    .iter()
                    .map(|g| TargetProbability {
                        goal: g.goal,
                        p: g.p,
                    })
                    .collect(),
            })
            .await;
            publish(MonitorEvent::Decision {
                action: decision.action.clone(),
                value: decision.value,
            })
            .await;
            // act: the decision becomes robot commands, planned from where the arm is now.
            let object = match &decision.action {
                Action::Ask { object, .. } | Action::Grasp { object, .. } => {
                    obs.object(*object).cloned()
                }
                Action::AskOpen | Action::GiveUp => None,
            };
            if act::ActInput::moves_the_arm(&decision.action, object.as_ref()) {
                // A driven clock's run is compared byte for byte: a loaded host's stall must not
                // end its wait (the simulated robot sends a state every 10 ms).
                let wait = Duration::from_millis(if clock.is_driven() { 5000 } else { 500 });
                let since = skew.robot_time(arm_stopped_ns);
                arm = refresh(&mut joints_rx, arm, since, wait, &mut |t| {
                    log_line(&mut rec, t)
                })
                .await;
            }
            let act_input = act::ActInput {
                action: decision.action.clone(),
                object,
                arm,
                torso,
            };
            let t_act = std::time::Instant::now();
            acts += 1;
            let planned = match guarded("act", || {
                if injected.act_decision == Some(acts) {
                    panic!("injected act fault at decision {acts}");
                }
                act::plan(&motion, &act_input)
            }) {
                Ok(r) => r,
                Err(why) => {
                    log_line(&mut rec, format!("health: {why}; stopping"));
                    link.safe_stop().await;
                    break 'episode EpisodeEnd::SafeStop(why);
                }
            };
            let act_ms = t_act.elapsed().as_secs_f64() * 1e3;
            let act_deadline = graph.task(TaskKind::Act).deadline_ms;
            // Measured on the wall clock; a driven clock's run (compared byte for byte) has no
            // wall-clock overruns in its log, as plan's, timed on the driven clock, has none.
            if act_ms > act_deadline as f64 && !clock.is_driven() {
                log_line(
                    &mut rec,
                    format!("health: act took {act_ms:.1} ms, over its {act_deadline} ms deadline"),
                );
            }
            let _ = rec.act(
                clock.now_ns(),
                &act::ActRecord {
                    input: act_input,
                    output: planned.clone(),
                },
            );
            let commands: &[ControllerCommand] = match &planned {
                ActPlan::GiveUp => break 'episode EpisodeEnd::GaveUp,
                ActPlan::NoMotion { object, reason } => {
                    log_line(&mut rec, format!("  grasp {object}: {reason}"));
                    link.safe_stop().await;
                    break 'episode EpisodeEnd::SafeStop(reason.clone());
                }
                ActPlan::NoPoints { object } => {
                    log_line(
                        &mut rec,
                        format!("  grasp {object}: no points behind that proposal, dropping it"),
                    );
                    &[]
                }
                ActPlan::Ask { gesture, note, .. } => {
                    if let Some(n) = note {
                        log_line(&mut rec, format!("  {n}"));
                    }
                    gesture
                }
                ActPlan::AskOpen { .. } => &[],
                ActPlan::Grasp {
                    object,
                    hand_over,
                    commands,
                    motion_s,
                    ..
                } => {
                    log_line(
                        &mut rec,
                        format!(
                            "  robot: grasp {object}{} ({motion_s:.1} s of motion)",
                            if *hand_over {
                                " and hand it over"
                            } else {
                                ", put it aside"
                            },
                        ),
                    );
                    commands
                }
            };
            if let (Some(mut t), Some(probe)) = (timing.take(), &setup.probe) {
                t.act_ms = Some(act_ms);
                t.runtime_ms = percept_in.elapsed().as_secs_f64() * 1e3 - t.plan_ms - act_ms;
                let _ = probe.send(t);
            }
            // Nothing moves while the log cannot be written: the episode would be lost.
            if let Some(why) = rec.failure() {
                link.safe_stop().await;
                break 'episode EpisodeEnd::SafeStop(format!("episode log: {why}"));
            }
            // robot: the commands in order; its report goes on the log and back to the planner.
            let report = match robot.turn(&mut link, commands, &mut rec, &log_line).await {
                Ok(r) => r,
                Err(why) => break 'episode EpisodeEnd::SafeStop(why),
            };
            if !commands.is_empty() {
                // Only a joint state stamped after this motion counts: one sent before it and
                // delivered late (a loaded host, a queued transport) shows where the arm was.
                joints_rx.borrow_and_update();
                arm_stopped_ns = clock.now_ns();
                // Nor does a frame taken before it ended: a pointing arm moves through the view.
                after_ns = arm_stopped_ns;
            }
            match planned {
                ActPlan::GiveUp | ActPlan::NoMotion { .. } => unreachable!("ended above"),
                ActPlan::Ask { .. } | ActPlan::AskOpen { .. } => {
                    // A question about one object, or the open question (no object, no gesture).
                    let (object, pointing, caption, question) = match planned {
                        ActPlan::Ask {
                            object,
                            pointing,
                            caption,
                            question,
                            arm_after,
                            ..
                        } => {
                            arm = arm_after;
                            (Some(object), pointing, Some(caption), question)
                        }
                        ActPlan::AskOpen { question } => (None, false, None, question),
                        _ => unreachable!("a question plan"),
                    };
                    // Only a reply to this question counts: whatever was said before it is dropped.
                    drop_answers_before(&answers_sub, "the question", &mut |t| {
                        log_line(&mut rec, t)
                    });
                    log_line(
                        &mut rec,
                        format!(
                            "  robot: \"{question}\"{}",
                            if pointing { " (pointing)" } else { "" }
                        ),
                    );
                    publish(MonitorEvent::Question {
                        object,
                        text: question.clone(),
                        pointing,
                    })
                    .await;
                    say(question.clone()).await?;
                    // Wait for a well-formed answer; malformed ones are reported and skipped, the
                    // deadline counts from the question.
                    let asked_at = Instant::now();
                    robot.promise(answer_timeout, "the person's answer");
                    let reply = loop {
                        let left = answer_timeout.saturating_sub(asked_at.elapsed());
                        let got = tokio::select! {
                            r = tokio::time::timeout(left, answers_sub.recv_async()) => r,
                            Ok(()) = shutdown.changed() => {
                                link.safe_stop().await;
                                break 'episode EpisodeEnd::SafeStop(SHUT_DOWN.into());
                            }
                        };
                        match got {
                            Err(_) => {
                                link.safe_stop().await;
                                break 'episode EpisodeEnd::SafeStop(format!(
                                    "no answer within {} ms",
                                    answer_timeout.as_millis()
                                ));
                            }
                            Ok(Err(e)) => anyhow::bail!("answer stream closed: {e}"),
                            Ok(Ok(s)) => match ros1::decode_string(&s.payload().to_bytes()) {
                                Ok(t) => break t,
                                Err(e) => log_line(
                                    &mut rec,
                                    format!("  dropping a malformed answer: {e}"),
                                ),
                            },
                        }
                    };
                    log_line(&mut rec, format!("  person: \"{reply}\""));
                    publish(MonitorEvent::Answer {
                        object,
                        text: reply.clone(),
                    })
                    .await;
                    let answer = match object {
                        Some(object) => PlanInput::Answer {
                            question: planning.state.question(object, pointing, caption),
                            text: reply,
                        },
                        None => PlanInput::OpenAnswer { text: reply },
                    };
                    record = match guarded("plan", || planning.on_input(&answer)) {
                        Ok(r) => r,
                        Err(why) => {
                            log_line(&mut rec, format!("health: {why}; stopping"));
                            link.safe_stop().await;
                            break 'episode EpisodeEnd::SafeStop(why);
                        }
                    };
                    let _ = rec.step(clock.now_ns(), &record);
                    steps.push(record.clone());
                    match &record.output.heard {
                        Some(planning::Heard::NotHere) => {
                            log_line(&mut rec, "  the person says it is not on the table".into());
                            say(NOT_HERE.into()).await?;
                            break 'episode EpisodeEnd::NotHere;
                        }
                        Some(planning::Heard::Description(d)) => log_line(
                            &mut rec,
                            format!("  description: \"{d}\" (grounded with the request from the next percept)"),
                        ),
                        None => {}
                    }
                    // The arm left pointing would stand in the next frame (seen as an object) and
                    // point at the wrong object for a question without the gesture.
                    let next = record.output.decision.as_ref().map(|d| &d.action);
                    // `pointing`: the act plan's, true only where the gesture was made.
                    if pointing && act::clear_the_view_after_pointing(next, &obs) {
                        match act::out_of_view(&motion, &arm, torso) {
                            Ok(back) => {
                                let s: f64 = back.arm.iter().map(|a| a.duration()).sum();
                                log_line(
                                    &mut rec,
                                    format!("  robot: the arm back to a rest pose, out of the camera's view ({s:.1} s)"),
                                );
                                let back_turn =
                                    robot.turn(&mut link, &back.commands, &mut rec, &log_line);
                                if let Err(why) = back_turn.await {
                                    break 'episode EpisodeEnd::SafeStop(why);
                                }
                                arm = back.waypoints[0];
                                joints_rx.borrow_and_update();
                                arm_stopped_ns = clock.now_ns();
                                after_ns = arm_stopped_ns;
                            }
                            Err(e) => {
                                log_line(&mut rec, format!("  the arm stays where it pointed: {e}"))
                            }
                        }
                    }
                    if record.output.decision.is_none() {
                        if let Some(r) = &record.output.rejected {
                            log_line(&mut rec, format!("  rejected: {r}"));
                            break;
                        }
                    }
                }
                ActPlan::NoPoints { .. } | ActPlan::Grasp { .. } => {
                    let (object, hand_over) = match decision.action {
                        Action::Grasp {
                            object, hand_over, ..
                        } => (object, hand_over),
                        _ => unreachable!("act grasps only for a grasp decision"),
                    };
                    // The fingers' report of the close; a proposal without points holds nothing.
                    let mut held = matches!(planned, ActPlan::Grasp { .. });
                    if let ActPlan::Grasp { arm_after, .. } = planned {
                        arm = arm_after;
                    }
                    if let Some(g) = report.gripper.filter(|g| !g.holds_something()) {
                        held = false;
                        let n = missed.entry(object).or_insert(0);
                        *n += 1;
                        if *n >= cfg.max_missed_grasps {
                            let why = format!(
                                "the gripper closed on nothing in {n} grasps of {object} in a row \
                                 (max_missed_grasps {})",
                                cfg.max_missed_grasps
                            );
                            log_line(&mut rec, format!("  {why}: stopping"));
                            link.safe_stop().await;
                            say(CANNOT_GRASP.into()).await?;
                            break 'episode EpisodeEnd::SafeStop(why);
                        }
                        log_line(
                            &mut rec,
                            format!(
                                "  missed grasp of {object}: the gripper closed on nothing \
                                 (opening {:.3} m, not stalled); looking again",
                                g.position
                            ),
                        );
                    } else if held {
                        missed.remove(&object);
                    }
                    // Dropped from the table: an empty proposal, or an object the fingers held.
                    let removed = !matches!(planned, ActPlan::Grasp { .. }) || held;
                    let done = PlanInput::Acted {
                        action: decision.action.clone(),
                        removed,
                    };
                    let acted = match guarded("plan", || planning.on_input(&done)) {
                        Ok(r) => r,
                        Err(why) => {
                            log_line(&mut rec, format!("health: {why}; stopping"));
                            link.safe_stop().await;
                            break 'episode EpisodeEnd::SafeStop(why);
                        }
                    };
                    let _ = rec.step(clock.now_ns(), &acted);
                    steps.push(acted);
                    // Without points behind the box, or after an empty close, nothing to hand over.
                    if hand_over && held {
                        let release = match &planned {
                            ActPlan::Grasp { release, .. } => release.clone(),
                            _ => None,
                        };
                        // Only what is said to the offer counts.
                        drop_answers_before(&answers_sub, "the hand-over", &mut |t| {
                            log_line(&mut rec, t)
                        });
                        log_line(&mut rec, format!("  robot: \"{}\"", hand_over::OFFER));
                        say(hand_over::OFFER.into()).await?;
                        let hold = Duration::from_millis(cfg.hand_over_hold_ms);
                        robot.promise(hold + robot_margin, "the hand-over");
                        let released =
                            hand_over::hold_out(&answers_sub, hold, &mut shutdown, say, &mut |t| {
                                log_line(&mut rec, t)
                            })
                            .await?;
                        if released == hand_over::Released::ShutDown {
                            // The gripper stays closed on the object: nobody may be there to take it.
                            link.safe_stop().await;
                            break 'episode EpisodeEnd::SafeStop(SHUT_DOWN.into());
                        }
                        if let Some(open) = release {
                            let opened = robot.turn(
                                &mut link,
                                std::slice::from_ref(&open),
                                &mut rec,
                                &log_line,
                            );
                            if let Err(why) = opened.await {
                                break 'episode EpisodeEnd::SafeStop(why);
                            }
                            log_line(
                                &mut rec,
                                format!(
                                    "  robot: the gripper opens at the hand-over pose ({})",
                                    match released {
                                        hand_over::Released::Taken(_) => "the person has it",
                                        _ => "the hold time is over, nobody answered",
                                    }
                                ),
                            );
                        }
                        break 'episode EpisodeEnd::HandedOver(object);
                    }
                    after_ns = clock.now_ns();
                    break;
                }
            }
        }
    };
    over.store(true, Ordering::SeqCst);
    // Closing the log and the monitor's linger: no promise the watchdog holds it to.
    if let Some(p) = &setup.progress {
        p.finish();
    }
    while let Ok(h) = health_rx.try_recv() {
        log_line(&mut rec, health_text(&h, cfg.max_restarts));
    }
    // The input streams against the rates the graph file declares (wall-clock rates: a driven
    // clock does not move with the streams).
    let metered = if clock.is_driven() {
        vec![]
    } else {
        vec![
            (TaskKind::CameraIn, &camera_meter),
            (TaskKind::JointsIn, &joints_meter),
        ]
    };
    for (kind, meter) in metered {
        let node = graph.task(kind);
        if let Some(line) = (node.rate_hz > 0.0)
            .then(|| meter.report(&node.id, node.rate_hz))
            .flatten()
        {
            log_line(&mut rec, line);
        }
    }
    log_line(&mut rec, format!("end: {end:?}"));
    publish(MonitorEvent::End {
        end: format!("{end:?}"),
    })
    .await;
    drop(monitor_tx);
    let _ = monitor_task.await;
    tokio::time::sleep(setup.monitor_linger).await;
    history_task.abort();
    // A log that failed is the reason the episode stopped; its error is in the report.
    let finished = rec.finish();
    for t in &perception_tasks {
        t.abort();
    }
    joints_task.abort();
    if let Err(e) = finished {
        if !matches!(&end, EpisodeEnd::SafeStop(why) if why.starts_with("episode log: ")) {
            return Err(e);
        }
    }
    Ok(EpisodeReport {
        end,
        questions: planning.questions(),
        steps,
        log: setup.log,
    })
}

/// What the robot says when the camera shows no object.
pub const NOTHING_SEEN: &str = "I don't see anything on the table.";
/// Said when the person says the object is not on the table.
pub const NOT_HERE: &str = "All right: it is not on the table, so I will stop looking.";
/// What the robot says when its grasps of one object keep closing on nothing.
pub const CANNOT_GRASP: &str = "I cannot pick that up, so I will stop here.";

/// One step of a deterministic task (plan, act). A panic is the reason the episode stops: run again
/// on the same input it would fail again, so it is not restarted.
fn guarded<T>(task: &str, step: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(step)).map_err(|p| {
        let what = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        format!("{task} task panicked: {what}")
    })
}

/// Why the episode stops, when the supervisor gave up on a task.
fn stop_reason(h: &Health) -> Option<String> {
    match h {
        Health::GaveUp {
            task,
            why,
            restarts,
        } => Some(format!("{task} task {why} {} times", restarts + 1)),
        Health::Restarted { .. } => None,
    }
}

fn health_text(h: &Health, max_restarts: u32) -> String {
    match h {
        Health::Restarted { task, why, restart } => format!(
            "health: {task} task {why}; restart {restart}/{max_restarts} after back-off, robot held still"
        ),
        Health::GaveUp {
            task,
            why,
            restarts,
        } => format!("health: {task} task {why} again after {restarts} restarts; stopping"),
    }
}

fn show_belief(out: &mut impl FnMut(String), d: &Decision) {
    let mut parts: Vec<String> = d
        .targets
        .iter()
        .map(|g| match g.goal {
            invigorate_msg::Goal::Object(id) => format!("{id}:{:.2}", g.p),
            invigorate_msg::Goal::Hidden => format!("hidden:{:.2}", g.p),
        })
        .collect();
    parts.truncate(16);
    out(format!("  belief (target): {}", parts.join(" ")));
    out(format!("  decision: {:?} (value {:.2})", d.action, d.value));
}

/// What the request says lies on what, with the context phrase's likeliest objects: "the request
/// puts 4 (0.99) or 6 (0.01) on the target".
fn stated_line(s: &invigorate_msg::StatedRelation) -> String {
    let mut context = s.context.clone();
    context.sort_by(|a, b| b.p.total_cmp(&a.p).then(a.object.cmp(&b.object)));
    let named: Vec<String> = context
        .iter()
        .take(3)
        .map(|c| format!("{} ({:.2})", c.object, c.p))
        .collect();
    let named = named.join(" or ");
    match s.stacking {
        invigorate_msg::Stacking::ContextOnTarget => {
            format!("the request puts {named} on the target")
        }
        invigorate_msg::Stacking::TargetOnContext => {
            format!("the request puts the target on {named}")
        }
    }
}

/// The arm's configuration to plan from: the newest joint state stamped at or after `since_ns`
/// (when the last motion ended; an unstamped one, stamp 0, counts when it comes after the motion),
/// or (if none comes within `wait`) where the arm was sent. A large difference is reported, and so
/// are states that keep coming during the wait stamped before `since_ns` (the robot's clock behind
/// this host's: see README, "Time").
async fn refresh(
    joints: &mut watch::Receiver<Option<(u64, ArmConfig)>>,
    commanded: ArmConfig,
    since_ns: u64,
    wait: Duration,
    log: &mut impl FnMut(String),
) -> ArmConfig {
    let until = tokio::time::Instant::now() + wait;
    // The newest stamp of a state that came during the wait and was older than the motion.
    let mut late = None;
    // Whether the value looked at was received since the motion (the caller marked it seen then).
    let mut waited = false;
    let measured = loop {
        // In a block: the watch's borrow must end before the wait (it is not Send).
        let taken = {
            let seen = joints.borrow_and_update();
            let fresh = waited || seen.has_changed();
            match *seen {
                Some((stamp, q)) if stamp >= since_ns => Some(q),
                // Unstamped: the first one received after the motion, as before stamps were read.
                Some((0, q)) if fresh => Some(q),
                Some((stamp, _)) if stamp > 0 && waited => {
                    late = Some(stamp);
                    None
                }
                _ => None,
            }
        };
        if taken.is_some() {
            break taken;
        }
        match tokio::time::timeout_at(until, joints.changed()).await {
            Ok(Ok(())) => waited = true,
            _ => break None,
        }
    };
    let Some(q) = measured else {
        // None at all is a graph without joints-in, or a robot that sends none: planned from where
        // the arm was sent, as always.
        if let Some(stamp) = late {
            log(format!(
                "  warning: no joint state stamped after the last motion within {} ms (states \
                 kept coming, the newest {:.0} ms before it: the robot's clock behind this \
                 host's?); planning from where the arm was sent",
                wait.as_millis(),
                since_ns.saturating_sub(stamp) as f64 / 1e6
            ));
        }
        return commanded;
    };
    // Continuous joints report any multiple of 2 pi: compare angles, not numbers.
    let off = q
        .iter()
        .zip(&commanded)
        .map(|(a, b)| invigorate_motion::kinematics::wrap(a - b).abs())
        .fold(0.0, f64::max);
    if off > 0.05 {
        log(format!(
            "  warning: the arm is {off:.3} rad from where it was sent; planning from where it is"
        ));
    }
    q
}

/// The robot task: what it runs each list of commands with. The robot counts as there while its
/// joint states come (100 Hz on a Fetch) and fall silent no longer than `silence` (joints-in's
/// `deadline_ms`); each goal's wait is a stage of the episode's promised progress.
pub(crate) struct RobotTask {
    pub joints: Arc<crate::runtime::InputMeter>,
    pub silence: Duration,
    pub progress: Option<crate::runtime::Progress>,
    pub shutdown: watch::Receiver<bool>,
    /// A gripper goal nearer closed than half open is a close.
    pub close_below: f64,
    pub clock: Clock,
}

impl RobotTask {
    /// The episode promises to move on within `within` (when a watchdog reads its progress).
    fn promise(&self, within: Duration, what: &str) {
        if let Some(p) = &self.progress {
            p.expect(within, what);
        }
    }

    /// Resolves once no joint state has come for `silence` since `since` (or since the last one
    /// after it), with how long it was; never before the first joint state of the episode.
    async fn silence_since(&self, since: Instant) -> Duration {
        let mut tick = tokio::time::interval(Duration::from_millis(20));
        loop {
            tick.tick().await;
            let quiet = self.joints.silent_for(since, Instant::now());
            if self.joints.count() > 0 && quiet >= self.silence {
                return quiet;
            }
        }
    }

    /// One turn: `cmds` executed, what the link ignored meanwhile said on the log, the report
    /// recorded. A failure stops every controller, is logged, and is the error.
    async fn turn(
        &self,
        link: &mut RobotLink,
        cmds: &[ControllerCommand],
        rec: &mut Recorder,
        log: &(dyn Fn(&mut Recorder, String) + Sync),
    ) -> Result<act::RobotReport, String> {
        let report = execute(link, cmds, self).await;
        for w in link.take_ignored() {
            log(rec, format!("  robot link: {w}"));
        }
        let _ = rec.robot(self.clock.now_ns(), &report);
        match report.failed.clone() {
            Some(why) => {
                log(rec, format!("  safe stop: {why}"));
                link.safe_stop().await;
                Err(why)
            }
            None => Ok(report),
        }
    }
}

/// Drops, each said on the log, the answers already waiting: given before `what` (a question, the
/// hand-over's offer), they are no reply to it.
fn drop_answers_before(
    answers: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    what: &str,
    log: &mut dyn FnMut(String),
) {
    while let Ok(Some(s)) = answers.try_recv() {
        let said = ros1::decode_string(&s.payload().to_bytes())
            .unwrap_or_else(|e| format!("(malformed: {e})"));
        log(format!(
            "  dropping an answer given before {what}: \"{said}\""
        ));
    }
}

/// The reason an episode ends on SIGINT/SIGTERM.
const SHUT_DOWN: &str = "shut down (SIGINT/SIGTERM)";

/// The robot task: sends the commands in order, each when the last has finished, and reports how
/// far it got and what the gripper said after the last close (a goal below `close_below`). A
/// driven clock moves on by each finished command's duration. A shutdown during a motion cancels
/// it at once (the caller then stops the robot).
async fn execute(
    link: &mut RobotLink,
    cmds: &[ControllerCommand],
    heard: &RobotTask,
) -> act::RobotReport {
    let clock = &heard.clock;
    let mut report = act::RobotReport {
        finished: 0,
        failed: None,
        gripper: None,
    };
    let mut shutdown = heard.shutdown.clone();
    for c in cmds {
        if *shutdown.borrow_and_update() {
            report.failed = Some(SHUT_DOWN.into());
            break;
        }
        heard.promise(link.deadline(c) + heard.silence, "the robot's controllers");
        let sent = Instant::now();
        let done = tokio::select! {
            r = link.execute(c, clock.now_ns()) => match r {
                Ok(d) => Ok(d),
                Err(e) => {
                    report.failed = Some(e.to_string());
                    break;
                }
            },
            // The robot fell silent mid-motion: no result may ever come, so the wait ends now.
            silent = heard.silence_since(sent) => Err(silent),
            // A closed channel (nobody can signal) never shuts down.
            Ok(_) = shutdown.wait_for(|s| *s) => {
                report.failed = Some(SHUT_DOWN.into());
                break;
            }
        };
        let done = match done {
            Ok(d) => d,
            Err(silent) => {
                let lost = link.abandon(silent).await.map(|e| e.to_string());
                report.failed = Some(lost.unwrap_or_else(|| "robot link lost".into()));
                break;
            }
        };
        clock.advance(act::command_duration(c));
        report.finished += 1;
        if matches!(c, ControllerCommand::Gripper { position, .. } if *position < heard.close_below)
        {
            report.gripper = done.gripper;
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The robot profile keeps the live view on loopback (it takes no login); any other address is
    /// warned about at start.
    #[test]
    fn a_live_view_beyond_loopback_is_warned_about_and_the_robot_profile_stays_on_loopback() {
        let robot = ApplianceConfig::from_toml(include_str!("../../../config/robot.toml")).unwrap();
        let live = robot.live.expect("the robot profile serves a live view");
        assert_eq!(
            (live.host.as_str(), live.open_warning()),
            ("127.0.0.1", None)
        );
        for host in ["localhost", "::1"] {
            let l = LiveConfig {
                host: host.into(),
                port: 8765,
            };
            assert_eq!(l.open_warning(), None, "{host}");
        }
        let open = LiveConfig {
            host: "0.0.0.0".into(),
            port: 8765,
        };
        let w = open.open_warning().unwrap();
        assert!(
            w.starts_with("the live view on 0.0.0.0:8765 has no login"),
            "{w}"
        );
    }

    /// A state sent before the last motion and delivered after it is not where the arm is: refresh
    /// waits for one stamped after the motion, and says so when none comes.
    #[tokio::test]
    async fn the_arm_is_planned_from_a_joint_state_stamped_after_the_last_motion() {
        const COMMANDED: ArmConfig = [0.1; 7];
        let (before, after): (ArmConfig, ArmConfig) = ([1.5; 7], [0.12; 7]);
        let (tx, mut rx) = watch::channel::<Option<(u64, ArmConfig)>>(None);
        let stopped = 1_000_000_000;
        // The configuration refresh plans from, what it logged, and how long it took.
        async fn planned(
            rx: &mut watch::Receiver<Option<(u64, ArmConfig)>>,
            since_ns: u64,
        ) -> (ArmConfig, Vec<String>, Duration) {
            let (mut lines, t0) = (vec![], std::time::Instant::now());
            let wait = Duration::from_millis(500);
            let q = refresh(rx, COMMANDED, since_ns, wait, &mut |t| lines.push(t)).await;
            (q, lines, t0.elapsed())
        }
        // Delivered late: stamped before the motion ended; the fresh one 30 ms later.
        tx.send(Some((stopped - 5_000_000, before))).unwrap();
        let sender = tx.clone();
        let fresh = tokio::spawn(async move {
            tokio::time::sleep(Duration::from_millis(30)).await;
            sender.send(Some((stopped + 10_000_000, after))).unwrap();
        });
        let (q, lines, _) = planned(&mut rx, stopped).await;
        fresh.await.unwrap();
        assert_eq!(q, after);
        assert!(lines.is_empty(), "{lines:?}");
        // Stamped the very moment the motion ended (a driven clock's states are): taken.
        tx.send(Some((stopped + 20_000_000, after))).unwrap();
        let (q, lines, _) = planned(&mut rx, stopped + 20_000_000).await;
        assert_eq!((q, lines.len()), (after, 0));
        // Stale states that keep coming: where the arm was sent, and why.
        let sender = tx.clone();
        let stale = tokio::spawn(async move {
            for k in 0..5 {
                tokio::time::sleep(Duration::from_millis(20)).await;
                sender
                    .send(Some((stopped - 9_000_000 + k, before)))
                    .unwrap();
            }
        });
        let (q, lines, took) = planned(&mut rx, stopped + 30_000_000).await;
        stale.await.unwrap();
        assert_eq!(q, COMMANDED);
        assert!(took >= Duration::from_millis(500));
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(
            lines[0].contains("no joint state stamped after the last motion within 500 ms"),
            "{lines:?}"
        );
        assert!(lines[0].contains("39 ms before it"), "{lines:?}");
        // A fresh state far from where the arm was sent is taken and reported.
        tx.send(Some((stopped + 40_000_000, before))).unwrap();
        let (q, lines, _) = planned(&mut rx, stopped + 30_000_000).await;
        assert_eq!(q, before);
        assert!(
            lines[0].contains("1.400 rad from where it was sent"),
            "{lines:?}"
        );
        // A driver that stamps nothing: the first state received after the motion, as before...
        rx.borrow_and_update();
        tx.send(Some((0, after))).unwrap();
        let (q, lines, _) = planned(&mut rx, stopped + 50_000_000).await;
        assert_eq!(q, after);
        assert!(lines.is_empty(), "{lines:?}");
        // ... but not one it had already seen before the motion ended, and nothing else said.
        let (q, lines, took) = planned(&mut rx, stopped + 60_000_000).await;
        assert_eq!(q, COMMANDED);
        assert!(took >= Duration::from_millis(500));
        assert!(lines.is_empty(), "{lines:?}");
    }
}
