//! Perception on a real camera: the head camera's image and registered point cloud in, an
//! `invigorate_msg::Observation` out, the message the simulated backend emits too.
//!
//! O-Net is the real network (NanoDet + the object pool with re-scoring). G-Net (invigorate-gnet,
//! trained on the real scenes) keeps the proposals its objectness takes for whole objects and grounds
//! the request; without its weights the lexical grounder stands in. R-Net (trained on obr.json) says
//! what lies on what where its weights are booted with G-Net's; otherwise the point-cloud stacking
//! rule (invigorate_vision::stacking) stands in.
//! Grasps are fitted to each object's surface inside its box, above the table
//! (invigorate_vision::segment, invigorate_vision::grasp); pointing aims at their centroid.

use std::sync::Arc;

use image::RgbImage;
use invigorate_language::{Candidate, Expression, LexicalGrounder, Relation};
use invigorate_msg::{Observation, Percept, SeenObject, Stacking, StatedRelation};
use invigorate_transport::ros1::PointCloud;
use invigorate_vision::nanodet::decode::ObjectProposal;
use invigorate_vision::nanodet::{labels::COCO, rescore, Detector};
use invigorate_vision::pool::iou;
use invigorate_vision::{colour, stacking, ObjectPool, Proposal};
use nalgebra::{Isometry3, Point3};
use zenoh::bytes::ZBytes;

/// What the perception stand-ins are, for logs and the readiness message.
pub const STAND_INS: &str =
    "O-Net: NanoDet (real network); G-Net: lexical grounder (stand-in); R-Net: point-cloud stacking rule (stand-in)";
/// G-Net and R-Net booted.
pub const NETWORKS_WITH_RNET: &str =
    "O-Net: NanoDet (real network); G-Net with objectness (trained on the real scenes); R-Net (trained on the real scenes' obr.json)";
/// G-Net and R-Net's depth half booted (without R-Net's image half).
pub const NETWORKS_WITH_DEPTH: &str =
    "O-Net: NanoDet (real network); G-Net with objectness (trained on the real scenes); R-Net: depth half (trained on simulated tables) where the frame's cloud shows something above the table, else the point-cloud stacking rule (stand-in)";
/// G-Net and both halves of R-Net booted.
pub const NETWORKS_WITH_RNET_AND_DEPTH: &str =
    "O-Net: NanoDet (real network); G-Net with objectness (trained on the real scenes); R-Net: depth half (trained on simulated tables) where the frame's cloud shows something above the table, else its image half (trained on the real scenes' obr.json)";
/// The same with G-Net's weights booted.
pub const NETWORKS: &str =
    "O-Net: NanoDet (real network); G-Net with objectness (trained on the real scenes); R-Net: point-cloud stacking rule (stand-in)";

/// What the person said, parsed for the grounder that will score it: G-Net reads any word (an unknown
/// one is listed in the expression and lowers confidence); the lexical stand-in refuses words outside
/// its vocabulary by name.
pub fn parse_request(
    text: &str,
    grounding: Option<&invigorate_gnet::Grounding>,
) -> Result<Expression, invigorate_language::LanguageError> {
    match grounding {
        Some(g) => g.parse(text),
        None => Expression::parse(text),
    }
}

/// The frame a head-camera cloud comes in when it is not already in the base frame.
pub const OPTICAL_FRAME: &str = "head_camera_rgb_optical_frame";

/// One camera frame: the colour image, the registered cloud (if one came) already in the base frame.
#[derive(Clone)]
pub struct CameraFrame {
    /// When the image was taken (its header's stamp; see `taken_at`).
    pub stamp_ns: u64,
    pub rgb: Arc<RgbImage>,
    pub cloud: Option<Arc<PointCloud>>,
    /// When the cloud arrived (appliance clock).
    pub cloud_stamp_ns: u64,
    /// Milliseconds it took to decode the image and the cloud.
    pub decode_ms: f64,
    /// The head camera's optical frame in the base frame when the cloud was taken (from the head and
    /// torso joints then; None before any joint state).
    pub camera_in_base: Option<Isometry3<f64>>,
}

impl CameraFrame {
    /// The older of image and cloud: a frame shows the table after a motion only if both do. A frame
    /// without a cloud never counts: nothing could be grasped or pointed at in it.
    pub fn valid_from_ns(&self) -> Option<u64> {
        self.cloud
            .as_ref()
            .map(|_| self.stamp_ns.min(self.cloud_stamp_ns))
    }
}

/// A cloud the boxes can be looked up in: organised, and with the image's aspect ratio (registered
/// to it, at any resolution).
fn registered(c: &PointCloud, image: (u32, u32)) -> Option<&PointCloud> {
    let ok = c.height > 1
        && c.width > 1
        && c.points.len() == (c.width * c.height) as usize
        && ((c.width as f64 / c.height as f64) / (image.0 as f64 / image.1 as f64) - 1.0).abs()
            < 0.02;
    ok.then_some(c)
}

/// Moves a cloud into the base frame (`camera_in_base`: the pose of the cloud's frame), in place: a
/// head camera's cloud is tens of MB, and a second copy of it has no use.
pub fn cloud_to_base(mut c: PointCloud, camera_in_base: &Isometry3<f64>) -> PointCloud {
    for p in c.points.iter_mut() {
        *p = if p.iter().all(|v| v.is_finite()) {
            let q = camera_in_base * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            [q.x as f32, q.y as f32, q.z as f32]
        } else {
            [f32::NAN; 3]
        };
    }
    c.frame_id = "base_link".into();
    c
}

/// A decoded cloud in the base frame: as it came, or moved from the camera's optical frame with the
/// head and torso joints `[pan, tilt, torso]`; anything else is refused by name.
fn cloud_in_base(
    c: PointCloud,
    kin: &invigorate_motion::Kinematics,
    head: Option<[f64; 3]>,
) -> Result<PointCloud, String> {
    let base = &kin.cfg.base_frame;
    if &c.frame_id == base {
        return Ok(c);
    }
    if c.frame_id != OPTICAL_FRAME {
        return Err(format!(
            "a cloud in frame '{}' (neither '{base}' nor '{OPTICAL_FRAME}')",
            c.frame_id
        ));
    }
    let [pan, tilt, torso] =
        head.ok_or_else(|| format!("a cloud in '{}' before any head joint state", c.frame_id))?;
    Ok(cloud_to_base(c, &kin.camera_optical_pose(torso, pan, tilt)))
}

/// What camera-in keeps of the newest image and cloud: the messages as they came, with when they
/// were taken and the head joints when the cloud was taken. Nothing is decoded until perceive takes a frame:
/// the camera streams faster than perception asks, and only the newest frame is ever used.
#[derive(Clone)]
pub struct RawFrame {
    /// When the image was taken (its header's stamp; see `taken_at`).
    pub stamp_ns: u64,
    pub image: zenoh::bytes::ZBytes,
    /// The newest cloud message, when it was taken, and `[pan, tilt, torso]` at that moment.
    pub cloud: Option<(u64, zenoh::bytes::ZBytes, Option<[f64; 3]>)>,
}

impl RawFrame {
    /// As `CameraFrame::valid_from_ns`: the older of image and cloud; None without a cloud.
    pub fn valid_from_ns(&self) -> Option<u64> {
        self.cloud.as_ref().map(|c| self.stamp_ns.min(c.0))
    }

    /// Decodes both messages and moves the cloud into the base frame; a damaged message is an error
    /// naming which.
    pub fn decode(&self, kin: &invigorate_motion::Kinematics) -> anyhow::Result<CameraFrame> {
        use invigorate_transport::ros1;
        let t0 = std::time::Instant::now();
        let rgb = super::camera::rgb_from_message(&self.image.to_bytes())
            .map_err(|e| anyhow::anyhow!("image: {e:#}"))?;
        let camera_in_base = self
            .cloud
            .as_ref()
            .and_then(|c| c.2)
            .map(|[pan, tilt, torso]| kin.camera_optical_pose(torso, pan, tilt));
        let (cloud_stamp_ns, cloud) = match &self.cloud {
            None => (0, None),
            Some((at, bytes, head)) => {
                let c = ros1::decode_point_cloud(&bytes.to_bytes())
                    .map_err(|e| e.to_string())
                    .and_then(|c| cloud_in_base(c, kin, *head))
                    .map_err(|e| anyhow::anyhow!("point cloud: {e}"))?;
                (*at, Some(Arc::new(c)))
            }
        };
        Ok(CameraFrame {
            stamp_ns: self.stamp_ns,
            rgb: Arc::new(rgb),
            cloud,
            cloud_stamp_ns,
            decode_ms: t0.elapsed().as_secs_f64() * 1e3,
            camera_in_base,
        })
    }
}

/// When a camera message was taken: its header's stamp (the camera driver's clock, the robot's ROS
/// time), or where the driver leaves it zero, when it arrived here. Comparing it with the end of a
/// motion (this host's clock) needs the two clocks synchronised, as ROS itself does (chrony/NTP on
/// the Fetch and the appliance's host).
fn taken_at(msg: &'static str, payload: &ZBytes, arrived_ns: u64, unstamped: &mut bool) -> u64 {
    header_stamp(msg, payload).unwrap_or_else(|| arrival(msg, arrived_ns, unstamped))
}

/// A message without a stamp is taken to be as old as its arrival (said once).
fn arrival(msg: &'static str, arrived_ns: u64, unstamped: &mut bool) -> u64 {
    if !std::mem::replace(unstamped, true) {
        eprintln!("camera-in: {msg} without a header stamp; using its arrival time");
    }
    arrived_ns
}

/// A camera message's header stamp, None where it has none (zero, or no header).
fn header_stamp(msg: &'static str, payload: &ZBytes) -> Option<u64> {
    // Only the header's first 12 bytes: a large payload may arrive in fragments, and joining them
    // would copy megabytes.
    let mut head = [0u8; 12];
    let n = std::io::Read::read_exact(&mut payload.reader(), &mut head).map_or(0, |_| head.len());
    invigorate_transport::ros1::header_stamp(msg, &head[..n])
        .ok()
        .filter(|&t| t > 0)
}

/// Camera-in on a real robot: the newest head-camera image and the newest cloud, undecoded, with when
/// they were taken (`RawFrame`). Each subscription holds only the newest message (a ring of one), so
/// a camera faster than perception never grows a queue nor stalls Zenoh's receive path, which also
/// carries the controllers' results. Runs until the subscriptions end (the supervisor decides what
/// then).
pub async fn camera_in(
    session: zenoh::Session,
    namespace: String,
    clock: super::Clock,
    head: tokio::sync::watch::Receiver<super::joints::HeadStates>,
    frames: Arc<tokio::sync::watch::Sender<Option<RawFrame>>>,
    panic_at_frame: Option<u64>,
    meter: Arc<crate::runtime::InputMeter>,
) {
    use invigorate_transport::keys;
    use invigorate_transport::ros1::{IMAGE, POINT_CLOUD2};
    // Only the message type each decodes, in the configured namespace.
    let sub = |ty, topic: &str| {
        session
            .declare_subscriber(keys::ros_key(ty, &namespace, topic))
            .with(zenoh::handlers::RingChannel::new(1))
    };
    let (images, clouds) = match (
        sub(IMAGE, keys::HEAD_CAMERA_IMAGE).await,
        sub(POINT_CLOUD2, keys::HEAD_CAMERA_POINTS).await,
    ) {
        (Ok(i), Ok(c)) => (i, c),
        (Err(e), _) | (_, Err(e)) => return eprintln!("camera-in: cannot subscribe: {e}"),
    };
    let mut cloud = None;
    let mut n = 0;
    let mut unstamped = false;
    loop {
        tokio::select! {
            Ok(s) = images.recv_async() => {
                meter.saw();
                n += 1;
                if panic_at_frame == Some(n) {
                    panic!("injected camera-in fault at image {n}");
                }
                let image = s.payload().clone();
                let stamp_ns = taken_at(IMAGE.name, &image, clock.now_ns(), &mut unstamped);
                let _ = frames.send(Some(RawFrame {
                    stamp_ns,
                    image,
                    cloud: cloud.clone(),
                }));
            },
            Ok(s) = clouds.recv_async() => {
                let bytes = s.payload().clone();
                let taken = header_stamp(POINT_CLOUD2.name, &bytes);
                let at = taken
                    .unwrap_or_else(|| arrival(POINT_CLOUD2.name, clock.now_ns(), &mut unstamped));
                // The head as it was when the cloud was taken (both stamps are the robot's clock);
                // the newest state where the cloud has no stamp of its own.
                cloud = Some((at, bytes, head.borrow().at(taken.unwrap_or(0))));
            }
            else => break,
        }
    }
}

pub struct RealPerception {
    detector: Arc<Detector>,
    pool: ObjectPool,
    grounder: LexicalGrounder,
    gnet: Option<Arc<invigorate_gnet::Grounding>>,
    /// What the person asked for, and with their later descriptions folded in.
    base: Expression,
    expression: Expression,
    descriptions: Vec<String>,
    /// Milliseconds of the last `observe`: detect + track, then relate + ground + grasp points.
    pub last_ms: [f64; 2],
    /// The last `observe`'s candidates' extents in the base frame (their points above the table).
    pub last_extents: std::collections::BTreeMap<u32, ([f64; 3], [f64; 3])>,
    /// Each track's appearance (the crop encoder's vector), encoded when the track first showed.
    appearance: std::collections::BTreeMap<u32, Vec<f32>>,
}

/// R-Net's `[on, under, none]` rows (`[i * n + j]`) as the planner's relation scores of every pair
/// `i < j`: `[i under j (parent), i on j (child), none]`.
pub fn relation_scores(ids: &[u32], p: &[[f32; 3]]) -> Vec<invigorate_msg::RelationScore> {
    let n = ids.len();
    let mut out = vec![];
    for i in 0..n {
        for j in i + 1..n {
            let [on, under, none] = p[i * n + j].map(f64::from);
            out.push(invigorate_msg::RelationScore {
                a: ids[i],
                b: ids[j],
                scores: [under, on, none],
            });
        }
    }
    out
}

/// What the cloud gives one object: the centroid of its points above the table, and the grasp
/// fitted to them or why none fits (both None where nothing of it stands above the table: a flat
/// cloud like the photo robot's, or a table the cloud does not show).
#[derive(Clone, Debug, Default)]
pub struct Fitted {
    pub centroid: Option<[f64; 3]>,
    /// The axis-aligned box of the object's points above the table (min, max).
    pub extent: Option<([f64; 3], [f64; 3])>,
    pub grasp: Option<invigorate_msg::GraspPose>,
    pub no_grasp: Option<invigorate_vision::grasp::NoGrasp>,
}

/// Points stand above the table from this height (metres): the plane fit's tolerance and the
/// depth noise of a head camera at a metre.
const ABOVE_TABLE_M: f64 = 0.01;

/// How an object's points are cut from the view inside its image box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Segmentation {
    /// Every point above the table inside the box (what stands in front of the object, shows behind
    /// it or lies on it counts as the object's, and the fingers never miss it).
    BoxOnly,
    /// The surface inside the box that fills it best (`invigorate_vision::segment`): everything
    /// else, inside the box or not, is what the fingers must miss.
    Surface,
}

/// The table fitted once to the view (every second pixel), then for each box the object's points
/// above it (`Segmentation::Surface`) and every other point above it as what the fingers must miss;
/// `eye`, the camera's position in the cloud's frame where known (`grasp::plan_grasp`).
pub fn fit_grasps(
    c: &PointCloud,
    boxes: &[[f64; 4]],
    image: (u32, u32),
    eye: Option<[f64; 3]>,
) -> Vec<Fitted> {
    fit_grasps_with(c, boxes, image, eye, Segmentation::Surface)
}

/// The cloud's point at every second pixel, on a grid of its own (width, height, row-major; None
/// where the point is not finite): what `fit_grasps` reads of a view.
pub fn every_second_pixel(c: &PointCloud) -> (usize, usize, Vec<Option<[f64; 3]>>) {
    let (w, h) = (c.width as usize, c.height as usize);
    let (gw, gh) = (w.div_ceil(2), h.div_ceil(2));
    let mut cells: Vec<Option<[f64; 3]>> = vec![None; gw * gh];
    for y in (0..h).step_by(2) {
        for x in (0..w).step_by(2) {
            let p = c.points[y * w + x].map(f64::from);
            if p.iter().all(|v| v.is_finite()) {
                cells[(y / 2) * gw + x / 2] = Some(p);
            }
        }
    }
    (gw, gh, cells)
}

/// `fit_grasps` with the object's points cut as `segmentation` says (`grasp eval` compares both).
pub fn fit_grasps_with(
    c: &PointCloud,
    boxes: &[[f64; 4]],
    image: (u32, u32),
    eye: Option<[f64; 3]>,
    segmentation: Segmentation,
) -> Vec<Fitted> {
    use invigorate_vision::{grasp, segment};
    let (gw, gh, mut cells) = every_second_pixel(c);
    let pts: Vec<[f64; 3]> = cells.iter().flatten().copied().collect();
    let Some(table) = grasp::fit_table(&pts, ABOVE_TABLE_M) else {
        return vec![Fitted::default(); boxes.len()];
    };
    let holes: Vec<bool> = cells.iter().map(Option::is_none).collect();
    for cell in cells.iter_mut() {
        if cell.is_some_and(|p| table.height(&p) <= ABOVE_TABLE_M) {
            *cell = None;
        }
    }
    let labels = match segmentation {
        Segmentation::Surface => segment::surfaces(
            &segment::Grid {
                width: gw,
                height: gh,
                points: &cells,
                holes: &holes,
            },
            eye,
        ),
        Segmentation::BoxOnly => vec![],
    };
    let gripper = grasp::Gripper::default();
    // The cells above the table, once: every box visits only them, into buffers it reuses (a
    // view's others are most of its points, and a fresh vector of them per box was paged in anew).
    let above: Vec<(usize, [f64; 3])> = cells
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .collect();
    let sizes = segment::sizes(&labels);
    let (mut object, mut others) = (Vec::new(), Vec::with_capacity(above.len()));
    // The grid cell of each of the object's points.
    let mut object_cells: Vec<usize> = Vec::new();
    // The grid cells whose pixel (2x, 2y) lies in each box: [x0, y0, x1, y1].
    let spans: Vec<[usize; 4]> = boxes
        .iter()
        .map(|&b| {
            let px = to_cloud_px(b, image, c);
            let span = |lo: f64, hi: f64, n: usize| {
                // An empty or NaN span holds no cell.
                if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
                    return (0, 0);
                }
                let first = (lo.max(0.0) / 2.0).ceil() as usize;
                let end = ((hi.max(0.0) / 2.0).ceil() as usize).min(n);
                (first.min(end), end)
            };
            let (x0, x1) = span(px[0], px[2], gw);
            let (y0, y1) = span(px[1], px[3], gh);
            [x0, y0, x1, y1]
        })
        .collect();
    let in_span = |s: &[usize; 4], i: usize| {
        (s[0]..s[2]).contains(&(i % gw)) && (s[1]..s[3]).contains(&(i / gw))
    };
    (0..boxes.len())
        .map(|bi| {
            let [x0, y0, x1, y1] = spans[bi];
            let inside = |i: usize| in_span(&spans[bi], i);
            let surface = match segmentation {
                Segmentation::Surface => {
                    segment::object_in_box(&labels, &sizes, gw, [x0, y0, x1, y1])
                }
                Segmentation::BoxOnly => None,
            };
            let is_object = |i: usize| match segmentation {
                Segmentation::BoxOnly => inside(i),
                Segmentation::Surface => surface.is_some_and(|l| labels[i] == l) && inside(i),
            };
            object.clear();
            object_cells.clear();
            others.clear();
            for &(i, p) in &above {
                if is_object(i) {
                    object.push(p);
                    object_cells.push(i);
                } else {
                    others.push(p);
                }
            }
            if segmentation == Segmentation::Surface {
                if let Some(top) = segment::support_top(&object, |p| table.height(p)) {
                    let support = |p: &[f64; 3]| table.height(p) <= top;
                    others.extend(object.iter().filter(|p| support(p)));
                    (object, object_cells) = object
                        .iter()
                        .zip(&object_cells)
                        .filter(|(p, _)| !support(p))
                        .map(|(p, i)| (*p, *i))
                        .unzip();
                }
            }
            if object.len() < 3 {
                return Fitted::default();
            }
            let n = object.len() as f64;
            let centroid = [0, 1, 2].map(|k| object.iter().map(|p| p[k]).sum::<f64>() / n);
            let extent = super::viz3d::extent(object.iter().copied());
            let mut planned = grasp::plan_grasp(&object, &others, &table, &gripper, eye);
            // Too wide where a touching neighbour joined the object's surface (no depth step parts
            // them): without the cells another box holds too, the neighbour's part goes to the
            // others the fingers must miss.
            if segmentation == Segmentation::Surface
                && matches!(planned, Err(grasp::NoGrasp::TooWide(..)))
            {
                let shared = |i: usize| (0..boxes.len()).any(|o| o != bi && in_span(&spans[o], i));
                let (mut own, mut rest) = (vec![], others.clone());
                for (&i, &p) in object_cells.iter().zip(&object) {
                    if shared(i) {
                        rest.push(p);
                    } else {
                        own.push(p);
                    }
                }
                if own.len() >= 3 {
                    if let Ok(g) = grasp::plan_grasp(&own, &rest, &table, &gripper, eye) {
                        planned = Ok(g);
                    }
                }
            }
            match planned {
                Ok(g) => Fitted {
                    centroid: Some(centroid),
                    extent,
                    grasp: Some(invigorate_msg::GraspPose {
                        position: g.position,
                        yaw: g.yaw,
                        width: g.width,
                    }),
                    no_grasp: None,
                },
                Err(e) => Fitted {
                    centroid: Some(centroid),
                    extent,
                    grasp: None,
                    no_grasp: Some(e),
                },
            }
        })
        .collect()
}

/// The frame in 3-D: its cloud (every k-th valid point, at most `viz3d::MAX_POINTS`) coloured from the
/// image where the cloud is registered to it (grey otherwise), with the candidates' extents. None
/// without a cloud or the camera's pose.
pub fn scene3d(
    f: &CameraFrame,
    extents: &std::collections::BTreeMap<u32, ([f64; 3], [f64; 3])>,
) -> Option<super::viz3d::Scene3d> {
    use super::viz3d;
    let c = f.cloud.as_deref()?;
    let size = (f.rgb.width(), f.rgb.height());
    let organised = registered(c, size).is_some();
    let valid: Vec<usize> = (0..c.points.len())
        .filter(|&i| c.points[i].iter().all(|v| v.is_finite()))
        .collect();
    let points = viz3d::thin(&valid, viz3d::MAX_POINTS)
        .into_iter()
        .map(|i| {
            let colour = if organised {
                let (x, y) = (i as u32 % c.width, i as u32 / c.width);
                let px = (x * size.0 / c.width).min(size.0 - 1);
                let py = (y * size.1 / c.height).min(size.1 - 1);
                f.rgb.get_pixel(px, py).0
            } else {
                [180, 180, 180]
            };
            (c.points[i], colour)
        })
        .collect();
    Some(viz3d::Scene3d {
        camera_in_base: f.camera_in_base?,
        points,
        extents: extents.clone(),
    })
}

/// R-Net's depth half on `boxes` where the cloud shows something standing above its table (`fitted`,
/// from `fit_grasps`); None on a flat cloud (the photo robot's): there the half would read the boxes'
/// overlap alone, which it learned where heights tell the stack apart.
pub fn depth_relations(
    depth: &invigorate_gnet::depth_relations::DepthRelations,
    c: &PointCloud,
    boxes: &[[f64; 4]],
    image: (u32, u32),
    fitted: &[Fitted],
) -> Option<Result<Vec<[f32; 3]>, invigorate_gnet::GnetError>> {
    if !fitted.iter().any(|f| f.centroid.is_some()) {
        return None;
    }
    Some(depth.relations(boxes, image, &|b| heights_in(c, b, image)))
}

/// The heights (the cloud's frame's z: up in the base frame) of the cloud's points behind an image
/// box.
pub fn heights_in(c: &PointCloud, b: [f64; 4], image: (u32, u32)) -> Vec<f64> {
    c.points_in(to_cloud_px(b, image, c))
        .map(|p| p[2] as f64)
        .collect()
}

/// A cloud registered to the image may have a lower resolution: image boxes scale to its pixels.
pub fn to_cloud_px(b: [f64; 4], image: (u32, u32), c: &PointCloud) -> [f64; 4] {
    let sx = c.width as f64 / image.0 as f64;
    let sy = c.height as f64 / image.1 as f64;
    [b[0] * sx, b[1] * sy, b[2] * sx, b[3] * sy]
}

/// A track's colour names: those the detector found for this frame's proposal on the same object
/// (IoU >= 0.7), else measured in the track's box.
fn colours_of(proposals: &[ObjectProposal], bbox: [f64; 4], rgb: &RgbImage) -> Vec<String> {
    let best = proposals
        .iter()
        .map(|p| (iou(&p.bbox, &bbox), p))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match best {
        Some((v, p)) if v >= 0.7 => p.colours.iter().map(|c| c.name.clone()).collect(),
        _ => colour::colours(rgb, bbox, 0.1)
            .into_iter()
            .map(|c| c.name)
            .collect(),
    }
}

impl RealPerception {
    /// `first_id`: the first track id (above every id handed out before a restart).
    pub fn new(
        detector: Arc<Detector>,
        gnet: Option<Arc<invigorate_gnet::Grounding>>,
        expression: Expression,
        first_id: u32,
    ) -> Self {
        RealPerception {
            detector,
            pool: ObjectPool::starting_at(Default::default(), first_id),
            grounder: LexicalGrounder::new(&COCO),
            gnet,
            base: expression.clone(),
            expression,
            descriptions: vec![],
            last_ms: [0.0; 2],
            last_extents: Default::default(),
            appearance: Default::default(),
        }
    }

    /// Folds the person's later descriptions into the request ("the box", then "the blue one"); a
    /// description that names nothing leaves it as it was.
    pub fn describe(&mut self, descriptions: &[String]) {
        if descriptions == self.descriptions.as_slice() {
            return;
        }
        self.descriptions = descriptions.to_vec();
        self.expression = descriptions
            .iter()
            .filter_map(|d| match &self.gnet {
                Some(g) => g.parse(d).ok(),
                None => Expression::parse_lenient(d, &|_| None).ok(),
            })
            .fold(self.base.clone(), |e, d| e.merged(&d));
    }

    /// What the networks ground now: the request with every description folded in.
    pub fn expression(&self) -> &Expression {
        &self.expression
    }

    /// The id the next new track gets.
    pub fn next_id(&self) -> u32 {
        self.pool.next_id()
    }

    /// Detect, track, relate, ground; captions for questions ("the red cup").
    pub fn observe(&mut self, f: &CameraFrame) -> anyhow::Result<Observation> {
        let t0 = std::time::Instant::now();
        let frame = self.detector.detect(&f.rgb)?;
        let tracked: Vec<[f64; 4]> = self.pool.tracks.iter().map(|t| t.bbox).collect();
        let rescored: Vec<Vec<f64>> = rescore(&frame, &tracked)
            .into_iter()
            .map(|v| v.into_iter().map(f64::from).collect())
            .collect();
        // G-Net's objectness keeps the whole objects; the stand-in tracks every proposal.
        let gnet = match &self.gnet {
            Some(g) => Some((g, g.see(&frame, &f.rgb)?)),
            None => None,
        };
        let kept: Vec<&ObjectProposal> = match &gnet {
            Some((g, seen)) => g
                .candidates(&frame, seen)
                .into_iter()
                .map(|i| &frame.proposals[i])
                .collect(),
            None => frame.proposals.iter().collect(),
        };
        let proposals: Vec<Proposal> = kept.into_iter().map(Proposal::from).collect();
        let ids = self.pool.update(&proposals, Some(&rescored))?;
        let tracks: Vec<_> = ids
            .iter()
            .filter_map(|id| self.pool.tracks.iter().find(|t| t.id == *id))
            .collect();
        let t1 = std::time::Instant::now();
        let size = (f.rgb.width(), f.rgb.height());
        let cloud = f.cloud.as_deref().and_then(|c| registered(c, size));
        // The median cloud point behind an image box: grasp target, and its height for stacking.
        let centre = |b: [f64; 4]| cloud.and_then(|c| c.box_centre(to_cloud_px(b, size, c)));
        let boxes: Vec<[f64; 4]> = tracks.iter().map(|t| t.bbox).collect();
        let median: Vec<Option<[f64; 3]>> = boxes.iter().map(|&b| centre(b)).collect();
        let heights: Vec<Option<f64>> = median.iter().map(|g| g.map(|p| p[2])).collect();
        let fitted = match cloud {
            Some(c) => {
                let eye = f.camera_in_base.map(|t| {
                    let v = t.translation.vector;
                    [v.x, v.y, v.z]
                });
                fit_grasps(c, &boxes, size, eye)
            }
            None => vec![Fitted::default(); boxes.len()],
        };
        // Pointing aims at the centroid of the object's points above the table (the median point
        // of the box where none stand above it).
        let grasp: Vec<Option<[f64; 3]>> = median
            .iter()
            .zip(&fitted)
            .map(|(m, f)| f.centroid.or(*m))
            .collect();
        let overlap_height = |b: [f64; 4]| centre(b).map(|p| p[2]);
        let feats = match &gnet {
            Some((g, seen)) => {
                let mut feats = g.features(&frame, &f.rgb, seen, &boxes)?;
                // A track's appearance is encoded once, from the box it first showed with.
                let ids: Vec<u32> = tracks.iter().map(|t| t.id).collect();
                self.appearance.retain(|id, _| ids.contains(id));
                for (id, ft) in ids.iter().zip(feats.iter_mut()) {
                    if let Some(a) = self.appearance.get(id) {
                        ft.appearance = a.clone();
                    }
                }
                g.encode_missing(&f.rgb, &mut feats)?;
                for (id, ft) in ids.iter().zip(&feats) {
                    if !ft.appearance.is_empty() && !self.appearance.contains_key(id) {
                        self.appearance.insert(*id, ft.appearance.clone());
                    }
                }
                Some(feats)
            }
            None => None,
        };
        // R-Net's depth half where it is booted and a cloud is registered, its image half where that
        // is booted; the point-cloud stacking rule stands in otherwise.
        let from_depth = match (&gnet, cloud) {
            (Some((g, _)), Some(c)) => g
                .depth
                .as_ref()
                .and_then(|d| depth_relations(d, c, &boxes, size, &fitted))
                .transpose()?,
            _ => None,
        };
        let learned = match (from_depth, &gnet, &feats) {
            (Some(p), ..) => Some(p),
            (None, Some((g, _)), Some(feats)) => g.relations(&frame, &f.rgb, feats).transpose()?,
            _ => None,
        };
        let relations = match learned {
            Some(p) => relation_scores(&ids, &p),
            None => stacking::stacked_relations(&ids, &boxes, &heights, &overlap_height),
        };
        let candidates: Vec<Candidate> = tracks
            .iter()
            .map(|t| Candidate {
                id: t.id,
                bbox: t.bbox,
                class_scores: t.scores.clone(),
                colours: colours_of(&frame.proposals, t.bbox, &f.rgb),
            })
            .collect();
        // G-Net's scores and Q-Net's critiqued captions, or the stand-in's scores.
        let networks = match (&gnet, &feats) {
            (Some((g, seen)), Some(feats)) => {
                let heard = g.hear(&self.expression, feats, seen.image)?;
                Some((heard, g.captions(feats, seen.image)?))
            }
            _ => None,
        };
        // The context phrase as G-Net grounds it, or as the stand-in does.
        let context: Option<Vec<f32>> = match &networks {
            Some((heard, _)) => heard.context.clone(),
            None => self
                .grounder
                .context(&self.expression, &candidates, &relations)
                .map(|q| q.iter().map(|&p| p as f32).collect()),
        };
        let stated = context.and_then(|q| stated_relation(&self.expression, &ids, &q));
        let grounding = match &networks {
            Some((heard, _)) => heard
                .scores
                .iter()
                .zip(&ids)
                .map(|(s, id)| invigorate_msg::GroundingScore {
                    object: *id,
                    score: f64::from(*s),
                    subject_class_score: None,
                })
                .collect(),
            None => self
                .grounder
                .ground(&self.expression, &candidates, &relations),
        };
        let interpretations = match &networks {
            Some((_, captions)) => ids
                .iter()
                .zip(captions)
                .map(|(id, c)| (*id, interpretation(&ids, &c.critiqued.interpretation)))
                .collect(),
            // The stand-in's captions are taken to mean their own object.
            None => Default::default(),
        };
        let objects = tracks
            .iter()
            .zip(&candidates)
            .zip(&grasp)
            .enumerate()
            .map(|(i, ((t, c), g))| {
                let (k, s) = t
                    .scores
                    .iter()
                    .enumerate()
                    .fold((0, f64::MIN), |b, (k, &s)| if s > b.1 { (k, s) } else { b });
                let label = if s >= 0.3 { COCO[k] } else { "object" };
                let caption = match (&networks, c.colours.first()) {
                    (Some((_, captions)), _) => captions[i].critiqued.text.clone(),
                    (None, Some(col)) => format!("the {col} {label}"),
                    (None, None) => format!("the {label}"),
                };
                SeenObject {
                    id: t.id,
                    bbox: t.bbox,
                    label: label.to_string(),
                    label_score: s,
                    grasp_point: *g,
                    grasp: fitted[i].grasp.clone(),
                    no_grasp: fitted[i].no_grasp.as_ref().map(|e| e.to_string()),
                    caption,
                }
            })
            .collect();
        self.last_extents = ids
            .iter()
            .zip(&fitted)
            .filter_map(|(id, f)| Some((*id, f.extent?)))
            .collect();
        self.last_ms = [
            (t1 - t0).as_secs_f64() * 1e3,
            t1.elapsed().as_secs_f64() * 1e3,
        ];
        Ok(Observation {
            objects,
            percept: Percept {
                objects: ids,
                grounding,
                relations,
                stated,
            },
            interpretations,
        })
    }
}

/// What the request says lies on what ("under the knife", "on top of the banana"), with its context
/// phrase's grounding over the tracked objects; None where it says neither.
fn stated_relation(e: &Expression, ids: &[u32], context: &[f32]) -> Option<StatedRelation> {
    let (relation, phrase) = e.relation.as_ref()?;
    let stacking = match relation {
        Relation::Under => Stacking::ContextOnTarget,
        Relation::On => Stacking::TargetOnContext,
        _ => return None,
    };
    let mut words = phrase.colours.clone();
    words.push(phrase.noun.clone());
    Some(StatedRelation {
        stacking,
        phrase: words.join(" "),
        context: interpretation(ids, context),
    })
}

/// A caption's listener distribution over the candidates as the planner reads it (object -> p),
/// the negligible shares left out; scaled to sum to 1 where the f32 sums come to a little more.
fn interpretation(ids: &[u32], p: &[f32]) -> Vec<invigorate_msg::Interpretation> {
    let sum: f64 = p.iter().map(|&v| f64::from(v)).sum();
    let scale = if sum > 1.0 { 1.0 / sum } else { 1.0 };
    ids.iter()
        .zip(p)
        .filter(|(_, &p)| p >= 1e-3)
        .map(|(&object, &p)| invigorate_msg::Interpretation {
            object,
            p: f64::from(p) * scale,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(w: u32, h: u32) -> PointCloud {
        PointCloud {
            stamp_ns: 0,
            frame_id: OPTICAL_FRAME.into(),
            height: h,
            width: w,
            points: vec![[0.0, 0.0, 1.0]; (w * h) as usize],
        }
    }

    #[test]
    fn the_shipped_depth_half_reads_what_lies_on_what_from_a_cloud() {
        use invigorate_gnet::depth_relations::DepthRelations;
        let w = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights");
        let depth = DepthRelations::load(&w.join("rnet-depth.safetensors")).unwrap();
        // A 640 x 480 image, its cloud at a quarter of the resolution (base frame, z up): the table
        // at 0.75 m, a box 6 cm tall in image pixels [100, 100, 400, 300], a book 3 cm thick lying
        // on its middle [180, 150, 320, 250], a cup standing on the table apart [480, 120, 560, 260].
        let image = (640, 480);
        // A quarter-resolution cloud over 0.64 x 0.48 m of table, z from `z(u, v)` (image pixels).
        let grid = |z: &dyn Fn(f64, f64) -> f64| {
            let mut c = cloud(160, 120);
            for y in 0..120u32 {
                for x in 0..160u32 {
                    let (u, v) = (x as f64 * 4.0 + 2.0, y as f64 * 4.0 + 2.0);
                    c.points[(y * 160 + x) as usize] = [
                        (0.4 + v / 1000.0) as f32,
                        (0.3 - u / 1000.0) as f32,
                        z(u, v) as f32,
                    ];
                }
            }
            c
        };
        let mut c = grid(&|u, v| {
            let inside = |b: [f64; 4]| u >= b[0] && u < b[2] && v >= b[1] && v < b[3];
            if inside([180.0, 150.0, 320.0, 250.0]) {
                0.84
            } else if inside([100.0, 100.0, 400.0, 300.0]) {
                0.81
            } else if inside([480.0, 120.0, 560.0, 260.0]) {
                0.85
            } else {
                0.75
            }
        });
        c.points[0] = [f32::NAN; 3];
        let boxes = [
            [100.0, 100.0, 400.0, 300.0],
            [180.0, 150.0, 320.0, 250.0],
            [480.0, 120.0, 560.0, 260.0],
        ];
        // The box's heights at the cloud's pixels, the NaN point skipped.
        let z = heights_in(&c, boxes[0], image);
        assert_eq!(z.len(), 75 * 50);
        assert!(heights_in(&c, [0.0, 0.0, 8.0, 8.0], image)
            .iter()
            .all(|v| v.is_finite()));
        let fitted = fit_grasps(&c, &boxes, image, None);
        let p = depth_relations(&depth, &c, &boxes, image, &fitted)
            .unwrap()
            .unwrap();
        let best = |k: usize| (0..3).max_by(|&a, &b| p[k][a].total_cmp(&p[k][b])).unwrap();
        // [on, under, none]: the book lies on the box, the box under the book, the cup on nothing.
        assert_eq!(best(3), 0, "book on box: {:?}", p[3]);
        assert_eq!(best(1), 1, "box under book: {:?}", p[1]);
        for k in [2, 5, 6, 7] {
            assert_eq!(best(k), 2, "pair {k}: {:?}", p[k]);
        }
        // Flat, as the photo robot's cloud is: the half is not asked (it would read the box's
        // overlap with the book alone and say the box lies on it).
        let flat = grid(&|_, _| 0.75);
        let fitted = fit_grasps(&flat, &boxes, image, None);
        assert!(depth_relations(&depth, &flat, &boxes, image, &fitted).is_none());
        let p = depth
            .relations(&boxes, image, &|b| heights_in(&flat, b, image))
            .unwrap();
        assert!(p[1][0] > 0.5, "{:?}", p[1]);
    }

    #[test]
    fn a_later_description_is_grounded_with_the_request() {
        let w = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights");
        let detector = Arc::new(Detector::load(&w.join("nanodet-coco.safetensors")).unwrap());
        let e = Expression::parse("the box under the knife").unwrap();
        let mut p = RealPerception::new(detector, None, e.clone(), 1);
        p.describe(&["the blue one".to_string()]);
        let now = p.expression();
        assert_eq!(
            (now.subject.noun.as_str(), now.subject.colours.clone()),
            ("box", vec!["blue".to_string()])
        );
        assert_eq!(
            now.relation.as_ref().map(|r| r.1.noun.as_str()),
            Some("knife")
        );
        // A second one folds in after the first; words that name nothing change nothing.
        p.describe(&["the blue one".into(), "on the left".into(), "hmm".into()]);
        assert_eq!(
            p.expression().subject.location,
            Some(invigorate_language::Location::Left)
        );
        assert_eq!(p.expression().subject.colours, vec!["blue".to_string()]);
        p.describe(&[]);
        assert_eq!(p.expression(), &e);
    }

    /// nus_single/5.jpeg: the knife (labels/5.xml [641, 402, 992, 572]) lies on a box.
    #[test]
    #[cfg_attr(
        not(real_scenes),
        ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
    )]
    fn without_gnet_the_stand_in_grounds_what_the_request_says_lies_on_the_target() {
        let w = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights");
        let beside = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared");
        let photo =
            invigorate_vision::real_scenes::required(&beside).join("nus_single/images/5.jpeg");
        let detector = Arc::new(Detector::load(&w.join("nanodet-coco.safetensors")).unwrap());
        let e = Expression::parse("the box under the knife").unwrap();
        let mut p = RealPerception::new(detector.clone(), None, e, 1);
        let frame = CameraFrame {
            decode_ms: 0.0,
            stamp_ns: 1,
            rgb: Arc::new(image::open(&photo).unwrap().to_rgb8()),
            cloud: None,
            cloud_stamp_ns: 1,
            camera_in_base: None,
        };
        let o = p.observe(&frame).unwrap();
        let s = o
            .percept
            .stated
            .expect("the words are grounded without G-Net too");
        assert_eq!(
            (s.stacking, s.phrase.as_str()),
            (Stacking::ContextOnTarget, "knife")
        );
        let sum: f64 = s.context.iter().map(|c| c.p).sum();
        assert!((sum - 1.0).abs() < 1e-5, "{sum}");
        // The stand-in reads "knife" from the detector's COCO scores, and NanoDet calls this knife a
        // banana: the phrase is spread thin (its largest share, 0.19, on a box across the table),
        // but the proposal on the knife still holds more than an even share.
        let share_on = |want: [f64; 4]| {
            s.context
                .iter()
                .filter(|c| {
                    let b = o.objects.iter().find(|x| x.id == c.object).unwrap().bbox;
                    iou(&b, &want) >= 0.7
                })
                .map(|c| c.p)
                .fold(0.0, f64::max)
        };
        let even = 1.0 / o.objects.len() as f64;
        assert!(share_on([641.0, 402.0, 992.0, 572.0]) > even, "{s:?}");
        // A request that says nothing of what lies on what states nothing.
        let mut p = RealPerception::new(detector, None, Expression::parse("the box").unwrap(), 1);
        assert!(p.observe(&frame).unwrap().percept.stated.is_none());
    }

    #[test]
    fn only_registered_clouds_are_used() {
        assert!(registered(&cloud(480, 240), (1920, 960)).is_some()); // a quarter of the image
        assert!(registered(&cloud(640, 480), (1920, 960)).is_none()); // another aspect ratio
        assert!(registered(&cloud(307200, 1), (640, 480)).is_none()); // unorganised
        let mut short = cloud(64, 48);
        short.points.pop();
        assert!(registered(&short, (640, 480)).is_none());
        // A box in image pixels scales to the cloud's.
        let c = cloud(480, 240);
        assert_eq!(
            to_cloud_px([100.0, 200.0, 400.0, 800.0], (1920, 960), &c),
            [25.0, 50.0, 100.0, 200.0]
        );
    }

    #[test]
    fn a_frame_counts_from_the_older_of_image_and_cloud() {
        let mut f = CameraFrame {
            decode_ms: 0.0,
            stamp_ns: 100,
            rgb: Arc::new(RgbImage::new(2, 2)),
            cloud: None,
            cloud_stamp_ns: 40,
            camera_in_base: None,
        };
        assert_eq!(f.valid_from_ns(), None);
        f.cloud = Some(Arc::new(cloud(2, 2)));
        assert_eq!(f.valid_from_ns(), Some(40));
    }

    #[test]
    fn optical_points_move_into_the_base_frame() {
        let kin = invigorate_motion::default_planner().kin;
        let pose = kin.camera_optical_pose(0.2, 0.0, 0.5);
        let mut c = cloud(2, 1);
        c.points[1] = [f32::NAN; 3];
        let b = cloud_to_base(c, &pose);
        assert_eq!(b.frame_id, "base_link");
        // 1 m along the optical axis: in front of and below the camera (head tilted down 0.5 rad).
        let (cam, axis) = kin.camera(0.2, 0.0, 0.5);
        let want = cam + axis;
        let got = b.points[0];
        assert!(
            (0..3).all(|k| (got[k] as f64 - want[k]).abs() < 1e-5),
            "{got:?} vs {want}"
        );
        assert!(b.points[1][0].is_nan());
    }
}
