//! The appliance: the task graph that turns camera frames and answers into robot motion.
//!
//! Tasks (config/appliance.toml names them, with their channel sizes and deadlines):
//! camera-in (Zenoh) -> perceive (the simulated networks on the simulated table; on a real camera the
//! real detector with stand-ins for G-Net and R-Net, labelled as such) ->
//! plan (the deterministic planning task) -> act (say / point / grasp through motion) -> robot (Zenoh,
//! ROS 1 actionlib through zenoh-bridge-ros1); answers and controller results flow back to plan.
//! Every planning input and decision is recorded to an MCAP log as it happens.

pub mod annotate;
pub mod answer;
pub mod camera;
pub mod photo_robot;
pub mod planning;
pub mod real_perception;
pub mod record;
pub mod sim_robot;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use invigorate_motion::kinematics::ArmConfig;
use invigorate_motion::{GraspTarget, MotionPlanner};
use invigorate_msg::{Action, ControllerCommand, Question};
use invigorate_planner::{Decision, Policy};
use invigorate_sim::episode::{caption, mix, World};
use invigorate_sim::perception::{Observation, Tracks};
use invigorate_transport::{keys, ros1, RobotLink, ZenohSettings};
use rand::SeedableRng;
use serde::Deserialize;
use tokio::sync::{mpsc, watch};

use planning::{PlanInput, PlanningTask, StepRecord};
use record::{EpisodeHeader, Recorder};
use sim_robot::SimFrame;

/// Monotonic nanoseconds since the appliance started: the time of validity on every message.
#[derive(Clone, Copy, Debug)]
pub struct Clock(Instant);

impl Clock {
    pub fn new() -> Self {
        Clock(Instant::now())
    }
    pub fn now_ns(&self) -> u64 {
        self.0.elapsed().as_nanos() as u64
    }
}

impl Default for Clock {
    fn default() -> Self {
        Self::new()
    }
}

/// One task of the graph as config/appliance.toml describes it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    pub id: String,
    /// What the task does: camera_in, perceive, plan, act, robot.
    pub kind: String,
    /// Expected rate (Hz) for streaming tasks; 0 for event-driven ones.
    #[serde(default)]
    pub rate_hz: f64,
    /// A result later than this is reported as a missed deadline (and for controllers, an error).
    pub deadline_ms: u64,
    /// Channel capacity of the task's input.
    #[serde(default = "default_capacity")]
    pub capacity: usize,
    /// The ids of the tasks it sends to.
    #[serde(default)]
    pub to: Vec<String>,
}

fn default_capacity() -> usize {
    4
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApplianceConfig {
    pub zenoh: ZenohSettings,
    pub tasks: Vec<TaskSpec>,
    /// How long the person has to answer a question.
    pub answer_timeout_ms: u64,
    /// What to do when perception misses its deadline: "wait" (keep waiting) or "stop" (end safely).
    pub on_stale_percept: String,
    /// Restarts of a failed network task before the episode stops safely.
    pub max_restarts: u32,
    pub max_steps: usize,
    /// Camera backend: before the first percept the torso goes to the work height the grasps are
    /// planned for, and the head looks at this base-frame point (the table's centre), if given.
    #[serde(default)]
    pub look_at: Option<[f64; 3]>,
}

pub const APPLIANCE_TOML: &str = include_str!("../../../config/appliance.toml");

impl ApplianceConfig {
    pub fn from_toml(text: &str) -> anyhow::Result<Self> {
        let c: ApplianceConfig = toml::from_str(text).context("appliance config")?;
        c.validate()?;
        Ok(c)
    }

    /// Every edge ends at a declared task and each kind the code drives is present exactly once.
    pub fn validate(&self) -> anyhow::Result<()> {
        for t in &self.tasks {
            for to in &t.to {
                anyhow::ensure!(
                    self.tasks.iter().any(|u| &u.id == to),
                    "appliance config: task '{}' sends to unknown task '{to}'",
                    t.id
                );
            }
        }
        for kind in ["camera_in", "perceive", "plan", "act", "robot"] {
            let n = self.tasks.iter().filter(|t| t.kind == kind).count();
            anyhow::ensure!(
                n == 1,
                "appliance config: needs exactly one task of kind '{kind}', has {n}"
            );
        }
        anyhow::ensure!(
            ["wait", "stop"].contains(&self.on_stale_percept.as_str()),
            "appliance config: on_stale_percept must be wait or stop"
        );
        Ok(())
    }

    pub fn task(&self, kind: &str) -> &TaskSpec {
        self.tasks
            .iter()
            .find(|t| t.kind == kind)
            .expect("validated")
    }
}

/// How one episode ended on the appliance side.
#[derive(Clone, Debug, PartialEq)]
pub enum EpisodeEnd {
    HandedOver(u32),
    GaveUp,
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
    pub world: Arc<World>,
    pub motion: Arc<MotionPlanner>,
    pub config: ApplianceConfig,
    pub observation_model_json: String,
    /// Perception panics on this planning step (fault test).
    pub perception_panics_at: Option<u64>,
    pub print: bool,
    /// Where to write an annotated PNG per decision (None: none).
    pub png_dir: Option<PathBuf>,
    /// Set to true on SIGINT/SIGTERM: the robot is stopped, the episode ends, the log is finished.
    pub shutdown: watch::Receiver<bool>,
    /// The networks boot loaded and warmed up.
    pub networks: Vec<crate::boot::NetworkReady>,
    pub backend: Backend,
}

/// Where percepts come from.
#[derive(Clone)]
pub enum Backend {
    /// The simulated table: scene frames on `keys::SIM_FRAME`, the simulated networks.
    Simulated,
    /// A real head camera: sensor_msgs/Image and PointCloud2 on the camera's keys, NanoDet, and the
    /// stand-ins for the networks still to come (`real_perception::STAND_INS`).
    Camera {
        detector: Arc<invigorate_vision::nanodet::Detector>,
    },
}

/// A percept with its time of validity (the frame's stamp), the captions for questions, and the
/// simulated scene behind it (None on a real camera).
type Perceived = (
    u64,
    Observation,
    Vec<(u32, String)>,
    Option<invigorate_sim::scene::Scene>,
);

struct PerceiveRequest {
    after_ns: u64,
    step: u64,
}

/// The newest frame valid at or after `after_ns` (waiting for one; `valid_from` None: a frame that
/// never counts); None once the camera is gone.
async fn newest_after<T: Clone>(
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

/// The perception task: the simulated networks, run on the newest frame valid after `after_ns`.
async fn perceive_task(
    world: Arc<World>,
    seed: u64,
    frames: watch::Receiver<Option<SimFrame>>,
    mut rx: mpsc::Receiver<PerceiveRequest>,
    tx: mpsc::Sender<Perceived>,
    panic_at: Option<u64>,
) {
    let mut tracks = Tracks::default();
    while let Some(req) = rx.recv().await {
        let mut frames = frames.clone();
        let Some(frame) = newest_after(&mut frames, req.after_ns, |f| Some(f.stamp_ns)).await
        else {
            return;
        };
        if panic_at == Some(req.step) {
            panic!("simulated perception fault at step {}", req.step);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix(seed, req.step));
        let obs =
            world
                .perception()
                .observe(&mut rng, &frame.scene, &frame.human.utterance, &mut tracks);
        let captions = obs
            .detections
            .iter()
            .map(|d| {
                (
                    d.track,
                    caption(&mut rng, &frame.scene, d, world.sim.human.caption_quality).text(),
                )
            })
            .collect();
        if tx
            .send((frame.stamp_ns, obs, captions, Some(frame.scene)))
            .await
            .is_err()
        {
            return;
        }
    }
}

/// The perception task on a real camera: detect, track, relate and ground the newest frame valid
/// after `after_ns`. The networks run on a blocking thread; a frame perception refuses (a damaged
/// image) is reported and the next one taken. A panic inside ends the task for the supervisor.
async fn camera_perceive_task(
    detector: Arc<invigorate_vision::nanodet::Detector>,
    expression: invigorate_language::Expression,
    frames: watch::Receiver<Option<real_perception::CameraFrame>>,
    mut rx: mpsc::Receiver<PerceiveRequest>,
    tx: mpsc::Sender<Perceived>,
    next_id: Arc<std::sync::atomic::AtomicU32>,
) {
    use std::sync::atomic::Ordering;
    let first = next_id.load(Ordering::SeqCst);
    let mut perception = Some(real_perception::RealPerception::new(
        detector, expression, first,
    ));
    while let Some(req) = rx.recv().await {
        let mut frames = frames.clone();
        loop {
            let Some(frame) = newest_after(&mut frames, req.after_ns, |f| f.valid_from_ns()).await
            else {
                return;
            };
            let mut p = perception
                .take()
                .expect("perception is put back after each frame");
            let (p, result) = tokio::task::spawn_blocking(move || {
                let r = p.observe(&frame);
                (p, r.map(|(o, c)| (frame.stamp_ns, o, c)))
            })
            .await
            .expect("camera perception panicked");
            next_id.store(p.next_id(), Ordering::SeqCst);
            perception = Some(p);
            match result {
                Ok((stamp, obs, captions)) => {
                    if tx.send((stamp, obs, captions, None)).await.is_err() {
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
    let clock = Clock::new();
    let robot_deadline = Duration::from_millis(cfg.task("robot").deadline_ms);
    let mut link =
        RobotLink::new(session.clone(), &cfg.zenoh.bridge_namespace, robot_deadline).await?;
    let header = EpisodeHeader {
        seed: setup.seed,
        policy: setup.policy,
        expression: expression.to_string(),
        planner_config: setup.world.planner.clone(),
        observation_model: setup.observation_model_json.clone(),
    };
    let mut rec = Recorder::create(&setup.log, &header)?;
    let say = |text: String| {
        let s = session.clone();
        let key = keys::ros_key(ros1::STRING, &cfg.zenoh.bridge_namespace, keys::SAY);
        async move {
            s.put(key, ros1::encode_string(&text))
                .await
                .map_err(|e| anyhow::anyhow!("speech out: {e}"))
        }
    };
    let publish = |kind: &str, v: serde_json::Value| {
        let s = session.clone();
        let key = keys::monitor(kind);
        async move {
            let _ = s.put(key, serde_json::to_vec(&v).expect("json")).await;
        }
    };

    // Refused before any task starts: nothing to stop, nothing but the log to close.
    let parsed = match &setup.backend {
        Backend::Simulated => None,
        Backend::Camera { .. } => match invigorate_language::Expression::parse(expression) {
            Ok(e) => Some(e),
            Err(e) => {
                let _ = rec.event(clock.now_ns(), &format!("refused: {e}"));
                rec.finish()?;
                say(format!("Sorry, I did not understand: {e}.")).await?;
                anyhow::bail!("{e}");
            }
        },
    };
    // camera-in: newest simulated frame, or the head camera's image (+ registered cloud); malformed
    // messages are reported and skipped.
    let (frame_tx, frame_rx) = watch::channel::<Option<SimFrame>>(None);
    let (camera_tx, camera_rx) = watch::channel::<Option<real_perception::CameraFrame>>(None);
    let (head_tx, head_rx) = watch::channel::<Option<[f64; 3]>>(None);
    let mut head_measured = head_rx.clone();
    let camera_task = match &setup.backend {
        Backend::Simulated => {
            let frames_sub = session
                .declare_subscriber(keys::SIM_FRAME)
                .await
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            tokio::spawn(async move {
                while let Ok(s) = frames_sub.recv_async().await {
                    match serde_json::from_slice::<SimFrame>(&s.payload().to_bytes()) {
                        Ok(f) => {
                            let _ = frame_tx.send(Some(f));
                        }
                        Err(e) => eprintln!("camera-in: dropping a malformed frame: {e}"),
                    }
                }
            })
        }
        Backend::Camera { .. } => {
            real_perception::spawn_camera_in(
                &session,
                setup.motion.clone(),
                clock,
                head_rx,
                camera_tx,
            )
            .await?
        }
    };
    // joint states in: the arm's measured configuration, mapped by joint name.
    let (joints_tx, mut joints_rx) = watch::channel::<Option<ArmConfig>>(None);
    let joints_sub = session
        .declare_subscriber(keys::ros_pattern(keys::JOINT_STATES))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let arm_names = setup.motion.kin.joint_names();
    let head_names = [
        "head_pan_joint".to_string(),
        "head_tilt_joint".to_string(),
        setup.motion.kin.cfg.torso.name.clone(),
    ];
    let joints_task = tokio::spawn(async move {
        while let Ok(s) = joints_sub.recv_async().await {
            let Ok(js) = ros1::decode_joint_state(&s.payload().to_bytes()) else {
                continue; // malformed: reported by nobody's decision, the next one replaces it
            };
            // Each group only when every one of its joints is in the message and finite.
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
                let _ = head_tx.send(Some([h[0], h[1], h[2]]));
            }
            if let Some(q) = group(&arm_names) {
                let _ = joints_tx.send(Some(std::array::from_fn(|i| q[i])));
            }
        }
    });
    let answers_sub = session
        .declare_subscriber(keys::ros_pattern(keys::ANSWER))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;

    let (req_tx, mut req_rx_holder) = {
        let (t, r) = mpsc::channel::<PerceiveRequest>(cfg.task("perceive").capacity);
        (t, Some(r))
    };
    let (obs_tx, mut obs_rx) = mpsc::channel(cfg.task("plan").capacity);
    // Track ids survive a restart of the perception task (the planner's belief is keyed by them).
    let track_ids = Arc::new(std::sync::atomic::AtomicU32::new(1));
    let spawn_perception = |rx: mpsc::Receiver<PerceiveRequest>| match &setup.backend {
        Backend::Simulated => tokio::spawn(perceive_task(
            setup.world.clone(),
            setup.seed,
            frame_rx.clone(),
            rx,
            obs_tx.clone(),
            setup.perception_panics_at,
        )),
        Backend::Camera { detector } => tokio::spawn(camera_perceive_task(
            detector.clone(),
            parsed.clone().expect("parsed for the camera backend"),
            camera_rx.clone(),
            rx,
            obs_tx.clone(),
            track_ids.clone(),
        )),
    };
    let mut perception = spawn_perception(req_rx_holder.take().expect("receiver"));
    let mut req_tx = req_tx;
    let mut restarts = 0;

    let mut planning = PlanningTask::new(
        setup.world.planner.clone(),
        setup.world.model.clone(),
        setup.policy,
        setup.seed,
        expression,
    );
    let motion = setup.motion.clone();
    let torso = motion.kin.cfg.poses.work_torso;
    let mut arm: ArmConfig = motion.kin.cfg.poses.tuck;
    let mut steps = vec![];
    let mut step_no = 0u64;
    let mut after_ns = 0u64;
    let perceive_deadline = Duration::from_millis(cfg.task("perceive").deadline_ms);
    let answer_timeout = Duration::from_millis(cfg.answer_timeout_ms);
    let print = setup.print;
    let log_line = |rec: &mut Recorder, text: String| {
        if print {
            println!("{text}");
        }
        let _ = rec.event(clock.now_ns(), &text);
    };
    let perception_kind = match &setup.backend {
        Backend::Simulated => "simulated networks (the simulated table has no photographs)",
        Backend::Camera { .. } => real_perception::STAND_INS,
    };
    log_line(
        &mut rec,
        format!(
            "episode: \"{expression}\", policy {}, seed {} (perception: {perception_kind})",
            setup.policy.label(),
            setup.seed
        ),
    );
    publish(
        "ready",
        serde_json::json!({
            "ready": true,
            "policy": setup.policy.label(),
            "networks": setup.networks,
            "perception": perception_kind,
        }),
    )
    .await;

    if let Backend::Camera { .. } = &setup.backend {
        // Get ready: the torso to the work height (every grasp is planned for it), the head onto the
        // table; only frames taken after that count.
        let measured = match tokio::time::timeout(
            Duration::from_secs(1),
            head_measured.wait_for(|h| h.is_some()),
        )
        .await
        {
            Ok(Ok(h)) => *h,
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
        if let Some(p) = cfg.look_at {
            match motion.look_at([pan, tilt], torso, p) {
                Ok((h, _)) => cmds.push(ControllerCommand::Head(h.trajectory)),
                Err(e) => log_line(&mut rec, format!("  head: cannot look at {p:?}: {e}")),
            }
        }
        if let Err(e) = execute(&mut link, &cmds, &clock).await {
            link.safe_stop().await;
            log_line(&mut rec, format!("end: safe stop: {e}"));
            rec.finish()?;
            anyhow::bail!("getting ready: {e}");
        }
        after_ns = clock.now_ns();
    }
    let mut shutdown = setup.shutdown.clone();
    let end = 'episode: loop {
        if *shutdown.borrow() {
            link.safe_stop().await;
            break EpisodeEnd::SafeStop("shut down (SIGINT/SIGTERM)".into());
        }
        if steps.len() >= cfg.max_steps {
            break EpisodeEnd::StepLimit;
        }
        // perceive: a complete percept valid after the last action, under supervision.
        step_no += 1;
        let t_req = Instant::now();
        let mut pending = Some(PerceiveRequest {
            after_ns,
            step: step_no,
        });
        let (stamp, obs, captions, frame_scene) = loop {
            if let Some(r) = pending.take() {
                if req_tx.send(r).await.is_err() {
                    // The task died before taking the request: handled below like a panic.
                }
            }
            tokio::select! {
                got = obs_rx.recv() => break got.context("perception channel closed")?,
                res = &mut perception => {
                    let why = match res { Err(e) if e.is_panic() => "panicked".to_string(), Err(e) => e.to_string(), Ok(()) => "exited".into() };
                    restarts += 1;
                    log_line(&mut rec, format!("health: perceive task {why}; restart {restarts}/{} after back-off, robot held still", cfg.max_restarts));
                    publish("health", serde_json::json!({"task": "perceive", "event": why, "restart": restarts})).await;
                    link.safe_stop().await;
                    if restarts > cfg.max_restarts {
                        break 'episode EpisodeEnd::SafeStop(format!("perceive task {why} {restarts} times"));
                    }
                    tokio::time::sleep(Duration::from_millis(50 * (1 << restarts.min(5)))).await;
                    let (t, r) = mpsc::channel(cfg.task("perceive").capacity);
                    req_tx = t;
                    perception = spawn_perception(r);
                    // Later steps never hit the injected fault again.
                    pending = Some(PerceiveRequest { after_ns, step: step_no + 1000 * restarts as u64 });
                }
                _ = tokio::time::sleep(perceive_deadline) => {
                    log_line(&mut rec, format!("health: perceive missed its {} ms deadline", perceive_deadline.as_millis()));
                    if cfg.on_stale_percept == "stop" {
                        link.safe_stop().await;
                        break 'episode EpisodeEnd::SafeStop("no percept within the deadline".into());
                    }
                }
            }
        };
        let perceive_ms = t_req.elapsed().as_secs_f64() * 1e3;
        let seen: Vec<String> = obs
            .detections
            .iter()
            .map(|d| format!("{}:{}", d.track, d.label))
            .collect();
        log_line(
            &mut rec,
            format!(
                "step {}: saw {} objects [{}] ({perceive_ms:.1} ms)",
                steps.len() + 1,
                obs.detections.len(),
                seen.join(" ")
            ),
        );
        publish("percept", serde_json::to_value(&obs.detections)?).await;
        let input = PlanInput::Percept {
            observation: obs.clone(),
        };
        let t_plan = Instant::now();
        let mut record = planning.on_input(&input);
        let plan_ms = t_plan.elapsed().as_secs_f64() * 1e3;
        if plan_ms > cfg.task("plan").deadline_ms as f64 {
            log_line(
                &mut rec,
                format!(
                    "health: plan took {plan_ms:.1} ms, over its {} ms deadline",
                    cfg.task("plan").deadline_ms
                ),
            );
        }
        publish("health", serde_json::json!({"perceive_ms": perceive_ms, "plan_ms": plan_ms, "restarts": restarts})).await;
        rec.step(stamp, &record)?;
        steps.push(record.clone());

        // Act on decisions until one needs a new percept.
        loop {
            let Some(decision) = record.decision.clone() else {
                if let Some(r) = &record.rejected {
                    log_line(&mut rec, format!("  rejected: {r}"));
                }
                break;
            };
            show_belief(&mut |t| log_line(&mut rec, t), &decision);
            if let (Some(dir), Some(frame_scene)) = (
                setup.png_dir.as_ref().filter(|_| annotate::font_ready()),
                frame_scene.as_ref(),
            ) {
                let caption = match decision.action {
                    Action::Ask { object, .. } => captions
                        .iter()
                        .find(|c| c.0 == object)
                        .map(|c| c.1.as_str()),
                    _ => None,
                };
                let frame = annotate::Frame {
                    step: steps.len(),
                    scene: frame_scene,
                    camera: &setup.world.camera,
                    observation: &obs,
                    belief: &planning.belief,
                    decision: Some(&decision),
                    caption,
                    expression: &planning.expression,
                };
                let path = dir.join(format!("step-{:02}.png", steps.len()));
                if let Err(e) = annotate::draw(&frame, &path) {
                    log_line(&mut rec, format!("  (no picture: {e})"));
                }
            }
            publish("belief", serde_json::to_value(&decision.targets)?).await;
            publish("decision", serde_json::to_value(&decision)?).await;
            match decision.action.clone() {
                Action::GiveUp => break 'episode EpisodeEnd::GaveUp,
                Action::Ask { object, pointing } => {
                    let det = obs.detections.iter().find(|d| d.track == object);
                    let cap = captions
                        .iter()
                        .find(|c| c.0 == object)
                        .map(|c| c.1.clone())
                        .unwrap_or_else(|| "this one".into());
                    if pointing {
                        if let Some(p) = det.and_then(|d| d.grasp_point) {
                            arm =
                                refresh(&mut joints_rx, arm, &mut |t| log_line(&mut rec, t)).await;
                            match motion.point_at(&arm, torso, p) {
                                Ok(plan) => {
                                    if let Err(e) = execute(&mut link, &plan.commands, &clock).await {
                                        link.safe_stop().await;
                                        break 'episode EpisodeEnd::SafeStop(e.to_string());
                                    }
                                    arm = *plan.waypoints.last().expect("a pose");
                                    // Only a joint state sent after this motion counts.
                                    joints_rx.borrow_and_update();
                                }
                                Err(e) => log_line(&mut rec, format!("  cannot point at {object}: {e}; asking without the gesture")),
                            }
                        }
                    }
                    let question = format!("Do you mean {cap}?");
                    log_line(
                        &mut rec,
                        format!(
                            "  robot: \"{question}\"{}",
                            if pointing { " (pointing)" } else { "" }
                        ),
                    );
                    publish(
                        "question",
                        serde_json::json!({"object": object, "text": question}),
                    )
                    .await;
                    say(question.clone()).await?;
                    // Wait for a well-formed answer; malformed ones are reported and skipped, the
                    // deadline counts from the question.
                    let asked_at = Instant::now();
                    let reply = loop {
                        let left = answer_timeout.saturating_sub(asked_at.elapsed());
                        let got = tokio::select! {
                            r = tokio::time::timeout(left, answers_sub.recv_async()) => r,
                            Ok(()) = shutdown.changed() => {
                                link.safe_stop().await;
                                break 'episode EpisodeEnd::SafeStop("shut down (SIGINT/SIGTERM)".into());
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
                    publish(
                        "answer",
                        serde_json::json!({"object": object, "text": reply}),
                    )
                    .await;
                    let q = Question {
                        object,
                        pointing,
                        interpretation: None,
                        caption: Some(cap),
                    };
                    record = planning.on_input(&PlanInput::Answer {
                        question: q,
                        text: reply,
                    });
                    rec.step(clock.now_ns(), &record)?;
                    steps.push(record.clone());
                    if record.rejected.is_some() && record.decision.is_none() {
                        log_line(
                            &mut rec,
                            format!(
                                "  rejected: {}",
                                record.rejected.clone().unwrap_or_default()
                            ),
                        );
                        break;
                    }
                }
                Action::Grasp {
                    object, hand_over, ..
                } => {
                    let det = obs.detections.iter().find(|d| d.track == object);
                    let reachable = det.and_then(|d| d.grasp_point).is_some();
                    let removed = match det.and_then(|d| d.grasp_point) {
                        None => {
                            log_line(
                                &mut rec,
                                format!(
                                    "  grasp {object}: no points behind that proposal, dropping it"
                                ),
                            );
                            true
                        }
                        Some(p) => {
                            arm =
                                refresh(&mut joints_rx, arm, &mut |t| log_line(&mut rec, t)).await;
                            let target = GraspTarget {
                                position: p,
                                yaw: 0.0,
                                width: 0.05,
                            };
                            match motion.grasp(&arm, torso, &target) {
                                Err(e) => {
                                    log_line(&mut rec, format!("  grasp {object}: {e}"));
                                    link.safe_stop().await;
                                    break 'episode EpisodeEnd::SafeStop(format!(
                                        "no motion to object {object}: {e}"
                                    ));
                                }
                                Ok(plan) => {
                                    log_line(
                                        &mut rec,
                                        format!(
                                            "  robot: grasp {object}{} ({:.1} s of motion)",
                                            if hand_over {
                                                " and hand it over"
                                            } else {
                                                ", put it aside"
                                            },
                                            plan.arm.iter().map(|a| a.duration()).sum::<f64>()
                                        ),
                                    );
                                    let mut cmds = plan.commands.clone();
                                    arm = *plan.waypoints.last().expect("hand-over pose");
                                    if hand_over {
                                        cmds.push(ControllerCommand::Gripper {
                                            position: motion.kin.cfg.gripper.open,
                                            max_effort: motion.kin.cfg.gripper.max_effort,
                                        });
                                    } else {
                                        match motion.put_aside(&arm, torso) {
                                            Ok(aside) => {
                                                cmds.extend(aside.commands);
                                                arm = aside.waypoints[0];
                                            }
                                            Err(e) => {
                                                link.safe_stop().await;
                                                break 'episode EpisodeEnd::SafeStop(format!(
                                                    "no motion to put object {object} aside: {e}"
                                                ));
                                            }
                                        }
                                    }
                                    if let Err(e) = execute(&mut link, &cmds, &clock).await {
                                        log_line(&mut rec, format!("  safe stop: {e}"));
                                        link.safe_stop().await;
                                        break 'episode EpisodeEnd::SafeStop(e.to_string());
                                    }
                                    joints_rx.borrow_and_update();
                                    true
                                }
                            }
                        }
                    };
                    let acted = planning.on_input(&PlanInput::Acted {
                        action: decision.action.clone(),
                        removed,
                    });
                    rec.step(clock.now_ns(), &acted)?;
                    steps.push(acted);
                    // Without points behind the box the gripper closed on nothing: nothing to hand over.
                    if hand_over && reachable {
                        say("Here you go.".into()).await?;
                        break 'episode EpisodeEnd::HandedOver(object);
                    }
                    after_ns = clock.now_ns();
                    break;
                }
            }
        }
    };
    log_line(&mut rec, format!("end: {end:?}"));
    publish("end", serde_json::json!({"end": format!("{end:?}")})).await;
    rec.finish()?;
    perception.abort();
    camera_task.abort();
    joints_task.abort();
    Ok(EpisodeReport {
        end,
        questions: planning.questions,
        steps,
        log: setup.log,
    })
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

/// The arm's configuration to plan from: the first joint state after the last motion, or (if none
/// comes within half a second) where the arm was sent. A large difference is reported.
async fn refresh(
    joints: &mut watch::Receiver<Option<ArmConfig>>,
    commanded: ArmConfig,
    log: &mut impl FnMut(String),
) -> ArmConfig {
    let measured = match tokio::time::timeout(Duration::from_millis(500), joints.changed()).await {
        Ok(Ok(())) => *joints.borrow_and_update(),
        _ => None,
    };
    let Some(q) = measured else {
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

async fn execute(
    link: &mut RobotLink,
    cmds: &[ControllerCommand],
    clock: &Clock,
) -> anyhow::Result<()> {
    for c in cmds {
        link.execute(c, clock.now_ns()).await?;
    }
    Ok(())
}
