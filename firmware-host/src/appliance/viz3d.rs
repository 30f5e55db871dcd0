//! The episode in Foxglove's 3-D panel, all in base_link: the point cloud the decision was made on
//! (coloured from the camera image), the candidates as boxes labelled with track id, caption and
//! P(target), the grasp planned for each (an arrow down onto the finger pads' centre, a bar across
//! the opening), the head camera's optical frame (so the image and the cloud line up), and the
//! gripper's planned path as poses.

use std::collections::BTreeMap;

use foxglove::messages::{
    line_primitive, packed_element_field, scene_entity_deletion, ArrowPrimitive, Color,
    CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, PackedElementField, Point3,
    PointCloud, Pose, PosesInFrame, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate,
    TextPrimitive, Vector3,
};
use invigorate_msg::{ControllerCommand, Goal, SeenObject};
use nalgebra::{Isometry3, UnitQuaternion};

use super::viz::{timestamp, ChannelSchema, VizStep, CAMERA_FRAME};

pub const TF: &str = "/tf";
pub const CLOUD: &str = "/scene/cloud";
pub const OBJECTS: &str = "/scene/objects";
pub const ARM_PATH: &str = "/scene/arm_path";
pub const BASE_FRAME: &str = "base_link";

/// At most this many points of a frame go to the log (a head camera's 640x480 cloud has 300k).
pub const MAX_POINTS: usize = 20_000;

/// The 3-D side of one frame.
#[derive(Clone, Debug, Default)]
pub struct Scene3d {
    /// The head camera's optical frame in base_link when the frame was taken.
    pub camera_in_base: Isometry3<f64>,
    /// Points in base_link with their colours, at most `MAX_POINTS`.
    pub points: Vec<([f32; 3], [u8; 3])>,
    /// Each candidate's points' axis-aligned extent in base_link (min, max), by track id.
    pub extents: BTreeMap<u32, ([f64; 3], [f64; 3])>,
}

/// Every k-th item, k as small as keeps at most `max`.
pub fn thin<T: Copy>(items: &[T], max: usize) -> Vec<T> {
    let k = items.len().div_ceil(max.max(1)).max(1);
    items.iter().step_by(k).copied().collect()
}

/// The axis-aligned box of some points; None for none.
pub fn extent(points: impl IntoIterator<Item = [f64; 3]>) -> Option<([f64; 3], [f64; 3])> {
    let mut points = points.into_iter();
    let first = points.next()?;
    Some(points.fold((first, first), |(lo, hi), p| {
        (
            [0, 1, 2].map(|k| lo[k].min(p[k])),
            [0, 1, 2].map(|k| hi[k].max(p[k])),
        )
    }))
}

fn quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn pose(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    Pose {
        position: Some(Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        }),
        orientation: Some(quaternion(&p.rotation)),
    }
}

fn at(position: [f64; 3], rotation: UnitQuaternion<f64>) -> Pose {
    pose(&Isometry3::from_parts(position.into(), rotation))
}

/// base_link -> the head camera's optical frame.
pub fn transforms(s: &Scene3d, stamp_ns: u64) -> FrameTransforms {
    let t = s.camera_in_base.translation.vector;
    FrameTransforms {
        transforms: vec![FrameTransform {
            timestamp: Some(timestamp(stamp_ns)),
            parent_frame_id: BASE_FRAME.into(),
            child_frame_id: CAMERA_FRAME.into(),
            translation: Some(Vector3 {
                x: t.x,
                y: t.y,
                z: t.z,
            }),
            rotation: Some(quaternion(&s.camera_in_base.rotation)),
        }],
    }
}

/// The cloud's points: x, y, z (float32), then red, green, blue, alpha (uint8); 16 bytes a point.
pub fn cloud(s: &Scene3d, stamp_ns: u64) -> PointCloud {
    let field = |name: &str, offset, t: packed_element_field::NumericType| PackedElementField {
        name: name.into(),
        offset,
        r#type: t as i32,
    };
    use packed_element_field::NumericType::{Float32, Uint8};
    let mut data = Vec::with_capacity(s.points.len() * 16);
    for (p, c) in &s.points {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.extend_from_slice(&[c[0], c[1], c[2], 255]);
    }
    PointCloud {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: BASE_FRAME.into(),
        pose: Some(pose(&Isometry3::identity())),
        point_stride: 16,
        fields: vec![
            field("x", 0, Float32),
            field("y", 4, Float32),
            field("z", 8, Float32),
            field("red", 12, Uint8),
            field("green", 13, Uint8),
            field("blue", 14, Uint8),
            field("alpha", 15, Uint8),
        ],
        data: data.into(),
    }
}

fn with_alpha(c: Color, a: f64) -> Color {
    Color { a, ..c }
}

/// The arrow's length (metres): it ends at the grasp point, pointing straight down.
const ARROW_M: f64 = 0.12;

/// One candidate: its box, its label above it, the grasp planned for it.
fn entity(o: &SeenObject, p: f64, colour: Color, s: &Scene3d, stamp_ns: u64) -> SceneEntity {
    let none = UnitQuaternion::identity();
    let mut e = SceneEntity {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: BASE_FRAME.into(),
        id: format!("object-{}", o.id),
        ..Default::default()
    };
    let mut label_at = o.grasp_point;
    if let Some((lo, hi)) = s.extents.get(&o.id) {
        let centre = [0, 1, 2].map(|k| (lo[k] + hi[k]) / 2.0);
        let size = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(0.005));
        e.cubes.push(CubePrimitive {
            pose: Some(at(centre, none)),
            size: Some(Vector3 {
                x: size[0],
                y: size[1],
                z: size[2],
            }),
            color: Some(with_alpha(colour, 0.35)),
        });
        label_at = Some([centre[0], centre[1], hi[2]]);
    }
    // The arrow points along its pose's +x: turned to point down (-z), its tail above the point.
    let down =
        UnitQuaternion::from_axis_angle(&nalgebra::Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    let target = o.grasp.as_ref().map(|g| g.position).or(o.grasp_point);
    if let Some(g) = target {
        e.arrows.push(ArrowPrimitive {
            pose: Some(at([g[0], g[1], g[2] + ARROW_M], down)),
            shaft_length: ARROW_M * 0.7,
            shaft_diameter: 0.008,
            head_length: ARROW_M * 0.3,
            head_diameter: 0.02,
            color: Some(colour),
        });
    }
    if let Some(g) = &o.grasp {
        let (dx, dy) = (g.yaw.cos() * g.width / 2.0, g.yaw.sin() * g.width / 2.0);
        let [x, y, z] = g.position;
        e.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineList as i32,
            pose: Some(at([0.0; 3], none)),
            thickness: 0.006,
            scale_invariant: false,
            points: vec![
                Point3 {
                    x: x - dx,
                    y: y - dy,
                    z,
                },
                Point3 {
                    x: x + dx,
                    y: y + dy,
                    z,
                },
            ],
            color: Some(colour),
            colors: vec![],
            indices: vec![],
        });
    }
    if let Some([x, y, z]) = label_at {
        e.texts.push(TextPrimitive {
            pose: Some(at([x, y, z + 0.04], none)),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Some(colour),
            text: format!("#{} {} p={p:.2}", o.id, o.caption),
        });
    }
    e
}

/// The candidates of one decision; the previous decision's are deleted first.
pub fn objects(v: &VizStep, s: &Scene3d, stamp_ns: u64) -> SceneUpdate {
    let acted = super::viz::acted_on(&v.action);
    let entities = v
        .observation
        .objects
        .iter()
        .map(|o| {
            let p = v
                .targets
                .iter()
                .find(|(g, _)| *g == Goal::Object(o.id))
                .map_or(0.0, |(_, p)| *p);
            let colour = match acted {
                Some((id, c)) if id == o.id => c,
                _ => super::viz::GREY,
            };
            entity(o, p, colour, s, stamp_ns)
        })
        .collect();
    SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Some(timestamp(stamp_ns)),
            r#type: scene_entity_deletion::Type::All as i32,
            id: String::new(),
        }],
        entities,
    }
}

/// The gripper's poses (gripper_link in base_link) along the arm trajectories of `commands`, the
/// torso where it stands; empty when they do not move the arm.
pub fn arm_path(
    kin: &invigorate_motion::Kinematics,
    torso: f64,
    commands: &[ControllerCommand],
) -> Vec<Isometry3<f64>> {
    let mut torso = torso;
    let mut poses = vec![];
    for c in commands {
        match c {
            ControllerCommand::Torso(t) => {
                if let Some(p) = t.points.last().and_then(|p| p.positions.first()) {
                    torso = *p;
                }
            }
            ControllerCommand::Arm(t) => {
                for p in &t.points {
                    if let Ok(q) = <[f64; invigorate_motion::kinematics::ARM_DOF]>::try_from(
                        p.positions.as_slice(),
                    ) {
                        poses.push(kin.forward(torso, &q));
                    }
                }
            }
            ControllerCommand::Head(_) | ControllerCommand::Gripper { .. } => {}
        }
    }
    poses
}

pub fn arm_path_message(poses: &[Isometry3<f64>], stamp_ns: u64) -> PosesInFrame {
    PosesInFrame {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: BASE_FRAME.into(),
        poses: poses.iter().map(pose).collect(),
    }
}

/// The schemas of the 3-D channels.
pub fn schemas() -> [(&'static str, ChannelSchema); 4] {
    use super::viz::protobuf_schema;
    [
        (TF, protobuf_schema::<FrameTransforms>()),
        (CLOUD, protobuf_schema::<PointCloud>()),
        (OBJECTS, protobuf_schema::<SceneUpdate>()),
        (ARM_PATH, protobuf_schema::<PosesInFrame>()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::messages::{CompressedImage, FrameTransforms};
    use invigorate_msg::{Action, GraspPose, Observation};
    use nalgebra::{Point3 as P3, Translation3};
    use prost::Message;
    use std::sync::Arc;

    fn iso(t: &FrameTransform) -> Isometry3<f64> {
        let (v, q) = (t.translation.unwrap(), t.rotation.unwrap());
        Isometry3::from_parts(
            Translation3::new(v.x, v.y, v.z),
            UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
        )
    }

    /// The simulated camera's own projection is the reference: a base point moved into the
    /// optical frame the transform names projects to the pixel the camera says.
    #[test]
    fn the_camera_frame_projects_base_points_where_the_simulated_camera_does() {
        use rand::SeedableRng;
        let world = crate::defaults::camera_world().unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let scene = invigorate_sim::scene::Scene::generate(&mut rng, &world.sim.table, 5, 0.4);
        let (_, s) = super::super::sim_perception::view(&world, &scene);
        let m = FrameTransforms::decode(viz_bytes(&transforms(&s, 7)).as_slice()).unwrap();
        let t = &m.transforms[0];
        assert_eq!(
            (t.parent_frame_id.as_str(), t.child_frame_id.as_str()),
            (BASE_FRAME, CAMERA_FRAME)
        );
        let cam = world.camera.config();
        let optical = iso(t).inverse();
        for o in &scene.objects {
            let p = [o.x, o.y, o.top()];
            let (u, v, depth) = world.camera.project(p).unwrap();
            let q = optical * P3::from(p);
            let (u2, v2) = (cam.fx * q.x / q.z + cam.cx, cam.fy * q.y / q.z + cam.cy);
            assert!(
                (u - u2).abs() < 1e-6 && (v - v2).abs() < 1e-6 && (depth - q.z).abs() < 1e-9,
                "{:?} vs {:?}",
                (u, v, depth),
                (u2, v2, q.z)
            );
        }
        // Every object the camera sees has its points' box, and the box holds the object's top.
        assert!(!s.points.is_empty() && s.points.len() <= MAX_POINTS);
        for (id, (lo, hi)) in &s.extents {
            let o = scene.objects.iter().find(|o| o.id == *id).unwrap();
            assert!(
                hi[2] <= o.top() + 1e-4 && lo[2] >= o.z - 1e-4,
                "{id}: {lo:?} {hi:?}"
            );
        }
    }

    fn viz_bytes<T: foxglove::Encode>(m: &T) -> Vec<u8> {
        super::super::viz::encode(m)
    }

    #[test]
    fn the_cloud_decodes_to_its_points_and_colours_through_its_fields() {
        let s = Scene3d {
            points: vec![
                ([0.5, -0.25, 0.8], [255, 0, 10]),
                ([1.0, 2.0, 3.5], [1, 2, 3]),
            ],
            ..Default::default()
        };
        let c = PointCloud::decode(viz_bytes(&cloud(&s, 9)).as_slice()).unwrap();
        let offset = |name: &str| {
            let f = c.fields.iter().find(|f| f.name == name).unwrap();
            f.offset as usize
        };
        let stride = c.point_stride as usize;
        assert_eq!(c.data.len(), 2 * stride);
        let f32_at = |i: usize, name: &str| {
            let o = i * stride + offset(name);
            f32::from_le_bytes(c.data[o..o + 4].try_into().unwrap())
        };
        let u8_at = |i: usize, name: &str| c.data[i * stride + offset(name)];
        for (i, (p, rgb)) in s.points.iter().enumerate() {
            assert_eq!([f32_at(i, "x"), f32_at(i, "y"), f32_at(i, "z")], *p);
            assert_eq!(
                [
                    u8_at(i, "red"),
                    u8_at(i, "green"),
                    u8_at(i, "blue"),
                    u8_at(i, "alpha")
                ],
                [rgb[0], rgb[1], rgb[2], 255]
            );
        }
        assert_eq!(c.frame_id, BASE_FRAME);
        // Thinning keeps every k-th point and no more than asked.
        let many: Vec<u32> = (0..45_001).collect();
        let kept = thin(&many, MAX_POINTS);
        assert_eq!((kept.len(), kept[1]), (15_001, 3));
    }

    fn seen(id: u32, caption: &str) -> SeenObject {
        SeenObject {
            id,
            bbox: [0.0, 0.0, 10.0, 10.0],
            label: "cup".into(),
            label_score: 0.9,
            grasp_point: Some([0.7, 0.1, 0.8]),
            grasp: None,
            no_grasp: None,
            caption: caption.into(),
        }
    }

    #[test]
    fn each_candidate_is_a_labelled_box_and_its_grasp_an_arrow_down_and_a_bar_across() {
        let mut grasped = seen(4, "the red cup");
        grasped.grasp = Some(GraspPose {
            position: [0.8, -0.1, 0.76],
            yaw: std::f64::consts::FRAC_PI_2,
            width: 0.06,
        });
        let s = Scene3d {
            extents: [(4, ([0.77, -0.13, 0.72], [0.83, -0.07, 0.8]))].into(),
            ..Default::default()
        };
        let v = VizStep {
            step: 1,
            picture: Arc::new(image::RgbImage::new(2, 2)),
            observation: Observation {
                objects: vec![seen(2, "the box"), grasped],
                ..Default::default()
            },
            targets: vec![(Goal::Object(4), 0.8), (Goal::Object(2), 0.15)],
            action: Action::Grasp {
                object: 4,
                goal: Goal::Object(4),
                hand_over: true,
            },
            value: 3.0,
            scene: None,
        };
        let u = SceneUpdate::decode(viz_bytes(&objects(&v, &s, 11)).as_slice()).unwrap();
        assert_eq!(
            u.deletions[0].r#type,
            scene_entity_deletion::Type::All as i32
        );
        assert_eq!(u.entities.len(), 2);
        let e = u.entities.iter().find(|e| e.id == "object-4").unwrap();
        let cube = &e.cubes[0];
        let c = cube.pose.unwrap().position.unwrap();
        let size = cube.size.unwrap();
        assert!((c.x - 0.8).abs() < 1e-9 && (c.y + 0.1).abs() < 1e-9 && (c.z - 0.76).abs() < 1e-9);
        assert!((size.x - 0.06).abs() < 1e-9 && (size.z - 0.08).abs() < 1e-9);
        assert_eq!(e.texts[0].text, "#4 the red cup p=0.80");
        // The arrow's +x turned by its orientation points down; its tip is the grasp point.
        let a = &e.arrows[0];
        let p = a.pose.unwrap();
        let q = p.orientation.unwrap();
        let q = UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
        let dir = q * nalgebra::Vector3::x();
        assert!(
            (dir - nalgebra::Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9,
            "{dir}"
        );
        let tail = p.position.unwrap();
        let tip =
            nalgebra::Vector3::new(tail.x, tail.y, tail.z) + dir * (a.shaft_length + a.head_length);
        assert!((tip - nalgebra::Vector3::new(0.8, -0.1, 0.76)).norm() < 1e-9);
        // The bar spans the opening along the yaw (90 degrees: along y).
        let [b0, b1] = [&e.lines[0].points[0], &e.lines[0].points[1]];
        assert!((b0.x - b1.x).abs() < 1e-9 && ((b1.y - b0.y).abs() - 0.06).abs() < 1e-9);
        assert_eq!(e.cubes[0].color.unwrap().g, super::super::viz::GREEN.g);
        // The other candidate has no points' box: an arrow at its grasp point and its label.
        let other = u.entities.iter().find(|e| e.id == "object-2").unwrap();
        assert!(other.cubes.is_empty() && other.lines.is_empty());
        assert_eq!(other.texts[0].text, "#2 the box p=0.15");
        let _ = CompressedImage::default();
    }

    /// The path is the planned trajectories through the robot's kinematics: it passes through
    /// the pose IK was asked for at the grasp and ends at the hand-over pose.
    #[test]
    fn the_arm_path_passes_the_grasp_and_ends_at_the_hand_over_pose() {
        let motion = invigorate_motion::default_planner();
        let cfg = &motion.kin.cfg.poses;
        let target = invigorate_motion::GraspTarget {
            position: [0.75, 0.05, 0.8],
            yaw: 0.0,
            width: 0.05,
        };
        let plan = motion.grasp(&cfg.tuck, cfg.work_torso, &target).unwrap();
        let path = arm_path(&motion.kin, cfg.work_torso, &plan.commands);
        let points: usize = plan
            .commands
            .iter()
            .map(|c| match c {
                ControllerCommand::Arm(t) => t.points.len(),
                _ => 0,
            })
            .sum();
        assert_eq!(path.len(), points);
        let g = nalgebra::Vector3::from(target.position);
        let nearest = path
            .iter()
            .map(|p| (p.translation.vector - g).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 0.005, "{nearest}");
        let end = path.last().unwrap().translation.vector;
        let h = nalgebra::Vector3::from(cfg.handover_position);
        assert!((end - h).norm() < 0.01, "{end} vs {h}");
        let m = PosesInFrame::decode(viz_bytes(&arm_path_message(&path, 3)).as_slice()).unwrap();
        assert_eq!((m.poses.len(), m.frame_id.as_str()), (points, BASE_FRAME));
    }
}
