//! The perceive edge across processes: when the graph file gives the perceive task a `host`, the
//! appliance talks to it over Zenoh instead of a channel, and `invigorate serve --task perceive`
//! runs it (with its camera-in) in its own process, on that host.
//!
//! Keys (JSON `Envelope`s, `keys::graph_edge`): requests go to `invigorate/graph/{task}/in` (seq =
//! the planning step, stamp = the time a frame must be newer than), percepts come back on
//! `invigorate/graph/{task}/out` (seq = the step they answer, stamp = the frame's time of validity).
//! The served task holds a liveliness token on `invigorate/graph/{task}/alive`; the appliance waits
//! for it, bounded, before the episode starts.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use invigorate_msg::{Envelope, Observation};
use invigorate_transport::keys;
use serde::{Deserialize, Serialize};
use tokio::sync::{mpsc, watch};

use super::{Backend, PerceiveRequest, Perceived, Requests};
use crate::runtime::{supervise, Health, RestartPolicy};

/// What a remote perceive task needs besides the step: the episode it perceives for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceiveOrder {
    /// Seeds the simulated networks' noise per step.
    pub episode_seed: u64,
    /// What the person asked for (the grounding network's input).
    pub expression: String,
    /// Only a frame valid at or after this time (epoch ns) counts.
    pub after_ns: u64,
    /// The person's descriptions since the request, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub descriptions: Vec<String>,
}

/// Waits (bounded) for the served task's liveliness token.
pub async fn wait_alive(session: &zenoh::Session, task: &str, within: Duration) -> bool {
    let key = keys::graph_alive(task);
    let until = tokio::time::Instant::now() + within;
    while tokio::time::Instant::now() < until {
        if let Ok(replies) = session.liveliness().get(&key).await {
            let left = until.saturating_duration_since(tokio::time::Instant::now());
            if let Ok(Ok(reply)) = tokio::time::timeout(left, replies.recv_async()).await {
                if reply.result().is_ok() {
                    return true;
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    false
}

/// The appliance's end of the edge: requests out, percepts in, in the same shapes as the local
/// channel. A reply that does not decode is reported and dropped.
pub(crate) async fn perceive_proxy(
    session: zenoh::Session,
    task: String,
    episode_seed: u64,
    expression: String,
    requests: Requests,
    percepts: mpsc::Sender<Perceived>,
) {
    let sub = match session
        .declare_subscriber(keys::graph_edge(&task, "out"))
        .await
    {
        Ok(s) => s,
        Err(e) => return eprintln!("perceive proxy: cannot subscribe: {e}"),
    };
    let mut requests = requests.lock().await;
    loop {
        tokio::select! {
            r = requests.recv() => {
                let Some(r) = r else { return };
                let order = Envelope {
                    seq: r.step,
                    stamp_ns: r.after_ns,
                    source: "plan".into(),
                    body: PerceiveOrder {
                        episode_seed,
                        expression: expression.clone(),
                        after_ns: r.after_ns,
                        descriptions: r.descriptions.clone(),
                    },
                };
                let bytes = serde_json::to_vec(&order).expect("json");
                if let Err(e) = session.put(keys::graph_edge(&task, "in"), bytes).await {
                    eprintln!("perceive proxy: request lost: {e}");
                }
            }
            s = sub.recv_async() => {
                let Ok(s) = s else { return };
                match serde_json::from_slice::<Envelope<Observation>>(&s.payload().to_bytes()) {
                    Ok(e) => {
                        let p = Perceived { step: e.seq, stamp_ns: e.stamp_ns, observation: e.body, picture: None, scene: None, stages: vec![], input: None };
                        if percepts.send(p).await.is_err() {
                            return;
                        }
                    }
                    Err(e) => eprintln!("perceive proxy: dropping a malformed percept: {e}"),
                }
            }
        }
    }
}

/// One episode's local pipeline on the serving host: camera-in and perceive, supervised.
struct Pipeline {
    order: (u64, String),
    requests: mpsc::Sender<PerceiveRequest>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    forward: tokio::task::JoinHandle<()>,
    over: Arc<AtomicBool>,
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        self.over.store(true, Ordering::SeqCst);
        self.forward.abort();
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// `invigorate serve --task ID` for a perceive task: serves requests until the session closes or
/// `stop` is set. A request for another episode (seed or expression) starts a fresh pipeline.
/// What a served perceive task runs with.
pub struct Served {
    /// The task's id in the graph file.
    pub task: String,
    pub backend: Backend,
    pub policy: RestartPolicy,
    pub motion: Arc<invigorate_motion::MotionPlanner>,
    /// The bridge's namespace chunk ("" for the released bridges' keys).
    pub namespace: String,
}

pub async fn serve_perceive(
    session: zenoh::Session,
    served: Served,
    mut stop: watch::Receiver<bool>,
) -> anyhow::Result<()> {
    let task = served.task.clone();
    let _alive = session
        .liveliness()
        .declare_token(keys::graph_alive(&task))
        .await
        .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?;
    let inbox = session
        .declare_subscriber(keys::graph_edge(&task, "in"))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let (health_tx, mut health_rx) = mpsc::unbounded_channel::<Health>();
    let mut pipeline: Option<Pipeline> = None;
    loop {
        tokio::select! {
            _ = stop.changed() => return Ok(()),
            Some(h) = health_rx.recv() => eprintln!("serve {task}: {h:?}"),
            s = inbox.recv_async() => {
                let Ok(s) = s else { return Ok(()) };
                let order = match serde_json::from_slice::<Envelope<PerceiveOrder>>(&s.payload().to_bytes()) {
                    Ok(o) => o,
                    Err(e) => {
                        eprintln!("serve {task}: dropping a malformed request: {e}");
                        continue;
                    }
                };
                let key = (order.body.episode_seed, order.body.expression.clone());
                if pipeline.as_ref().map(|p| &p.order) != Some(&key) {
                    // The old episode's subscriptions end before the new ones start.
                    drop(pipeline.take());
                    // A request it cannot serve (an expression the grounder refuses) loses only itself.
                    match start_pipeline(&session, &served, key, health_tx.clone()) {
                        Ok(p) => pipeline = Some(p),
                        Err(e) => {
                            eprintln!("serve {task}: refusing request {}: {e:#}", order.seq);
                            continue;
                        }
                    }
                }
                let req = PerceiveRequest {
                    after_ns: order.body.after_ns,
                    step: order.seq,
                    descriptions: order.body.descriptions.clone(),
                };
                let p = pipeline.as_ref().expect("started");
                if p.requests.send(req).await.is_err() {
                    eprintln!("serve {task}: perception is gone; starting again with the next request");
                    pipeline = None;
                }
            }
        }
    }
}

fn start_pipeline(
    session: &zenoh::Session,
    served: &Served,
    order: (u64, String),
    health: mpsc::UnboundedSender<Health>,
) -> anyhow::Result<Pipeline> {
    let (task, backend, policy) = (served.task.as_str(), &served.backend, served.policy);
    let motion = served.motion.clone();
    let over = Arc::new(AtomicBool::new(false));
    let done = {
        let over = over.clone();
        move || over.load(Ordering::SeqCst)
    };
    let (req_tx, req_rx) = mpsc::channel::<PerceiveRequest>(4);
    let req_rx: Requests = Arc::new(tokio::sync::Mutex::new(req_rx));
    let (obs_tx, mut obs_rx) = mpsc::channel::<Perceived>(4);
    let (seed, expression) = order.clone();
    let expression = match backend {
        Backend::Camera { grounding, .. } => Some(
            super::real_perception::parse_request(&expression, grounding.as_deref())
                .map_err(|e| anyhow::anyhow!("serve {task}: {e}"))?,
        ),
        Backend::Simulated { .. } => None,
    };
    // Camera-in needs the head's joints here too (to place an optical-frame cloud).
    let (head_tx, head_rx) = watch::channel(Default::default());
    let (arm_tx, _) = watch::channel(None);
    let joints = super::joints::JointOutputs {
        arm: Arc::new(arm_tx),
        head: Arc::new(head_tx),
        // The appliance compares the stamps (its requests carry the robot's time).
        skew: None,
    };
    let (s, m, ns) = (session.clone(), motion.clone(), served.namespace.clone());
    let mut tasks = vec![supervise(
        "joints",
        policy,
        health.clone(),
        done.clone(),
        move |_| {
            super::joints::joints_in(
                s.clone(),
                ns.clone(),
                m.clone(),
                joints.clone(),
                None,
                Default::default(),
            )
        },
    )];
    tasks.extend(super::perception::spawn(
        super::perception::PerceptionSetup {
            session: session.clone(),
            backend: backend.clone(),
            seed,
            expression,
            camera_id: "camera".into(),
            perceive_id: task.to_string(),
            head: head_rx,
            motion,
            clock: super::Clock::wall(),
            policy,
            panics: Default::default(),
            // Pictures do not cross the edge.
            pictures: false,
            namespace: served.namespace.clone(),
            camera_meter: Default::default(),
        },
        health,
        done,
        req_rx,
        obs_tx,
    )?);
    let (s, out_key, source) = (
        session.clone(),
        keys::graph_edge(task, "out"),
        task.to_string(),
    );
    let forward = tokio::spawn(async move {
        while let Some(p) = obs_rx.recv().await {
            let e = Envelope {
                seq: p.step,
                stamp_ns: p.stamp_ns,
                source: source.clone(),
                body: p.observation,
            };
            if let Err(err) = s.put(&out_key, serde_json::to_vec(&e).expect("json")).await {
                eprintln!("serve: percept lost: {err}");
            }
        }
    });
    Ok(Pipeline {
        order,
        requests: req_tx,
        tasks,
        forward,
        over,
    })
}
