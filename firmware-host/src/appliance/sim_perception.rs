//! The simulated perception backend, the one part of the appliance that knows the simulator.
//!
//! Its camera-in decodes the simulated robot's frames, which carry the simulator's truth (the scene
//! and the person's utterance): the simulated networks need it to be wrong the way real ones are.
//! Its perceive task hands the planner the same `invigorate_msg::Observation` the camera backend
//! does, with a render of the table as the picture to annotate.

use std::sync::Arc;

use image::RgbImage;
pub use invigorate_sim::episode::World;
use invigorate_sim::episode::{critic_seed, mix};
use invigorate_sim::human::Human;
use invigorate_sim::perception::Tracks;
use invigorate_sim::scene::Scene;
use invigorate_transport::keys;
use plotters::style::{Color, Palette, Palette99};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use tokio::sync::{mpsc, watch};

use super::{newest_after, Perceived, Requests};
use crate::runtime::{Context, Task, TaskKind};

/// A camera frame of the simulated table. It carries the simulator's ground truth (the scene and
/// the person's utterance) so the simulated networks can produce their noisy outputs from it; a
/// real robot's frame carries pixels and depth instead.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SimFrame {
    pub stamp_ns: u64,
    pub scene: Scene,
    pub human: Human,
}

/// camera-in for the simulated table: the newest well-formed frame; malformed ones are reported
/// and skipped. Returns when the subscription ends (the supervisor decides what then).
pub async fn camera_in(
    session: zenoh::Session,
    frames: Arc<watch::Sender<Option<SimFrame>>>,
    panic_at_frame: Option<u64>,
    meter: Arc<crate::runtime::InputMeter>,
) {
    let sub = match session.declare_subscriber(keys::SIM_FRAME).await {
        Ok(s) => s,
        Err(e) => return eprintln!("camera-in: cannot subscribe: {e}"),
    };
    let mut n = 0;
    while let Ok(s) = sub.recv_async().await {
        n += 1;
        if panic_at_frame == Some(n) {
            panic!("injected camera-in fault at frame {n}");
        }
        match serde_json::from_slice::<SimFrame>(&s.payload().to_bytes()) {
            Ok(f) => {
                meter.saw();
                let _ = frames.send(Some(f));
            }
            Err(e) => {
                meter.refused();
                eprintln!("camera-in: dropping a malformed frame: {e}")
            }
        }
    }
}

/// What the simulated perceive task is given: the request's step and the frame it took.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SimPerceiveInput {
    pub step: u64,
    pub frame: SimFrame,
}

/// The simulated networks (O-Net, G-Net, R-Net, Q-Net with its critic) as a deterministic task:
/// each step draws from its own stream, seeded by (episode seed, step), and the tracks carry over
/// from step to step, so the same frames in the same order give the same observations (what
/// `replay` checks on `/invigorate/perceive`).
pub struct SimPerceive {
    pub world: Arc<World>,
    pub seed: u64,
    pub tracks: Tracks,
}

impl SimPerceive {
    pub fn new(world: Arc<World>, seed: u64) -> Self {
        SimPerceive {
            world,
            seed,
            tracks: Tracks::default(),
        }
    }
}

impl Task for SimPerceive {
    const KIND: TaskKind = TaskKind::Perceive;
    type Input = SimPerceiveInput;
    type Output = invigorate_msg::Observation;
    fn step(&mut self, _: &Context, input: &SimPerceiveInput) -> invigorate_msg::Observation {
        let (step, frame) = (input.step, &input.frame);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix(self.seed, step));
        let sim = self.world.perception().observe(
            &mut rng,
            &frame.scene,
            &frame.human.utterance,
            &mut self.tracks,
        );
        let (captions, interpretations) =
            self.world
                .describe(&mut rng, critic_seed(self.seed, step), &frame.scene, &sim);
        sim.to_msg(&captions, interpretations)
    }
}

/// The perception task: `SimPerceive` on the newest frame valid after the request's time.
/// `pictures`: also render the table for the annotated PNGs.
/// The task's state lives in `task`, shared by its incarnations: a restart keeps the tracks, so
/// a replay of the recorded frames sees what the live run saw.
pub(crate) async fn perceive_task(
    task: Arc<std::sync::Mutex<SimPerceive>>,
    frames: watch::Receiver<Option<SimFrame>>,
    rx: Requests,
    tx: mpsc::Sender<Perceived>,
    panic_at: Option<u64>,
    pictures: bool,
) {
    let ctx = Context {
        clock: crate::runtime::Clock::wall(),
    };
    while let Some(req) = rx.lock().await.recv().await {
        let mut frames = frames.clone();
        let Some(frame) = newest_after(&mut frames, req.after_ns, |f| Some(f.stamp_ns)).await
        else {
            return;
        };
        if panic_at == Some(req.step) {
            panic!("simulated perception fault at step {}", req.step);
        }
        let t0 = std::time::Instant::now();
        let input = SimPerceiveInput {
            step: req.step,
            frame,
        };
        let (observation, world) = {
            let mut t = task.lock().expect("perceive state lock");
            (t.step(&ctx, &input), t.world.clone())
        };
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        // Rendered only when somebody draws on it (a render per percept is not free).
        let (picture, scene) = match pictures.then(|| view(&world, &input.frame.scene)) {
            Some((p, s)) => (Some(Arc::new(p)), Some(Arc::new(s))),
            None => (None, None),
        };
        let out = Perceived {
            step: req.step,
            stamp_ns: input.frame.stamp_ns,
            observation,
            picture,
            scene,
            stages: vec![("perceive (simulated O-Net, G-Net, R-Net, Q-Net)", ms)],
            input: Some(serde_json::to_value(&input).expect("a frame serialises")),
        };
        if tx.send(out).await.is_err() {
            return;
        }
    }
}

/// The simulated camera's view: each pixel coloured by the surface it sees, scaled to the camera's
/// image size.
pub fn picture(world: &World, scene: &Scene) -> RgbImage {
    picture_of(world, &world.camera.render(scene))
}

fn colour_of(index: u16) -> image::Rgb<u8> {
    if index == u16::MAX {
        image::Rgb([120, 110, 95])
    } else {
        let c = Palette99::pick(index as usize * 7 + 3).to_rgba();
        image::Rgb([c.0, c.1, c.2])
    }
}

fn picture_of(world: &World, r: &invigorate_sim::camera::Render) -> RgbImage {
    let cam = world.camera.config();
    RgbImage::from_fn(cam.width, cam.height, |x, y| {
        let px = (x as usize * r.width / cam.width as usize).min(r.width - 1);
        let py = (y as usize * r.height / cam.height as usize).min(r.height - 1);
        colour_of(r.ids[py * r.width + px])
    })
}

/// The picture and its 3-D side from one render: each object's points (the simulated camera sees
/// no table) in the picture's colours, their extents by object id, the camera's optical frame.
pub fn view(world: &World, scene: &Scene) -> (RgbImage, super::viz3d::Scene3d) {
    use super::viz3d;
    let r = world.camera.render(scene);
    let mut points = vec![];
    let mut extents = std::collections::BTreeMap::new();
    for (k, o) in scene.objects.iter().enumerate() {
        let cloud = world.camera.point_cloud(&r, k);
        let c = colour_of(k as u16).0;
        if let Some(e) = viz3d::extent(cloud.iter().map(|p| p.map(f64::from))) {
            extents.insert(o.id, e);
        }
        points.extend(cloud.into_iter().map(|p| (p, c)));
    }
    let [x, y, z] = world.camera.optical_axes();
    let rotation = nalgebra::Rotation3::from_basis_unchecked(&[x.into(), y.into(), z.into()]);
    let camera_in_base = nalgebra::Isometry3::from_parts(
        world.camera.config().position.into(),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rotation),
    );
    let scene3d = viz3d::Scene3d {
        camera_in_base,
        points: viz3d::thin(&points, viz3d::MAX_POINTS),
        extents,
    };
    (picture_of(world, &r), scene3d)
}
