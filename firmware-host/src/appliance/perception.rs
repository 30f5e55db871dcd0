//! The perceive side of the graph, the same wherever it runs (in the appliance, or in
//! `invigorate serve` on another host): camera-in and the perceive task for a backend, each under
//! the supervisor.

use std::sync::Arc;

use invigorate_motion::MotionPlanner;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use super::{
    camera_perceive_task, real_perception, sim_perception, Backend, CameraNetworks, Clock,
    InjectedPanics, Perceived, Requests,
};
use crate::runtime::{supervise, Health, RestartPolicy};

/// What the perceive side needs to start.
pub(crate) struct PerceptionSetup {
    pub session: zenoh::Session,
    pub backend: Backend,
    /// Seeds the simulated networks' noise per step.
    pub seed: u64,
    /// The parsed expression (the camera backend's grounder needs it).
    pub expression: Option<invigorate_language::Expression>,
    pub camera_id: String,
    pub perceive_id: String,
    /// The recent `[head pan, head tilt, torso]`: camera-in places an optical-frame cloud with them
    /// as they were when the cloud was taken.
    pub head: watch::Receiver<super::joints::HeadStates>,
    pub motion: Arc<MotionPlanner>,
    pub clock: Clock,
    pub policy: RestartPolicy,
    pub panics: InjectedPanics,
    /// Whether percepts carry the picture they were seen in (for the annotated PNGs).
    pub pictures: bool,
    /// camera-in counts what it receives here.
    pub camera_meter: Arc<crate::runtime::InputMeter>,
    /// The bridge's namespace chunk ("" for the released bridges' keys).
    pub namespace: String,
}

/// Starts camera-in and perceive; perceive reads `requests` and answers on `percepts`. Returns
/// their supervisors (abort them to stop both).
pub(crate) fn spawn<D>(
    s: PerceptionSetup,
    health: mpsc::UnboundedSender<Health>,
    done: D,
    requests: Requests,
    percepts: mpsc::Sender<Perceived>,
) -> anyhow::Result<[JoinHandle<()>; 2]>
where
    D: Fn() -> bool + Send + Clone + 'static,
{
    // A panic is injected into the first incarnation only.
    let first = |at: Option<u64>, incarnation: u32| at.filter(|_| incarnation == 0);
    let (camera_at, perceive_at) = (s.panics.camera_in_frame, s.panics.perceive_step);
    let stall_at = s.panics.perceive_stalls_at;
    let session = s.session.clone();
    Ok(match s.backend {
        Backend::Simulated { world } => {
            let (frame_tx, frame_rx) = watch::channel(None);
            let tx = Arc::new(frame_tx);
            let meter = s.camera_meter.clone();
            let camera = supervise(
                s.camera_id,
                s.policy,
                health.clone(),
                done.clone(),
                move |k| {
                    sim_perception::camera_in(
                        session.clone(),
                        tx.clone(),
                        first(camera_at, k),
                        meter.clone(),
                    )
                },
            );
            let pictures = s.pictures;
            let state = Arc::new(std::sync::Mutex::new(sim_perception::SimPerceive::new(
                world, s.seed,
            )));
            let perceive = supervise(s.perceive_id, s.policy, health, done, move |k| {
                sim_perception::perceive_task(
                    state.clone(),
                    frame_rx.clone(),
                    requests.clone(),
                    percepts.clone(),
                    first(perceive_at, k),
                    pictures,
                )
            });
            [camera, perceive]
        }
        Backend::Camera {
            detector,
            grounding,
        } => {
            let expression = s
                .expression
                .ok_or_else(|| anyhow::anyhow!("the camera backend needs a parsed expression"))?;
            let (camera_tx, camera_rx) = watch::channel(None);
            let (tx, motion, clock, head) = (Arc::new(camera_tx), s.motion, s.clock, s.head);
            let (meter, ns) = (s.camera_meter.clone(), s.namespace.clone());
            let camera = supervise(
                s.camera_id,
                s.policy,
                health.clone(),
                done.clone(),
                move |k| {
                    real_perception::camera_in(
                        session.clone(),
                        ns.clone(),
                        clock.clone(),
                        head.clone(),
                        tx.clone(),
                        first(camera_at, k),
                        meter.clone(),
                    )
                },
            );
            // Track ids survive a restart (the planner's belief is keyed by them).
            let ids = Arc::new(std::sync::atomic::AtomicU32::new(1));
            let perceive = supervise(s.perceive_id, s.policy, health, done, move |k| {
                camera_perceive_task(
                    CameraNetworks {
                        detector: detector.clone(),
                        grounding: grounding.clone(),
                        motion: motion.clone(),
                        expression: expression.clone(),
                    },
                    camera_rx.clone(),
                    requests.clone(),
                    percepts.clone(),
                    ids.clone(),
                    first(perceive_at, k),
                    stall_at,
                )
            });
            [camera, perceive]
        }
    })
}
