//! The episode in Foxglove's well-known schemas (protobuf, from the `foxglove` crate), beside the
//! JSON channels that replay reads: the head camera image each decision was made on
//! (`foxglove.CompressedImage`), the candidates drawn on it (`foxglove.ImageAnnotations`: boxes,
//! track ids, captions, the target belief, the pointed or grasped object highlighted), every event
//! line as `foxglove.Log`, and the target belief with the decision's value as plottable JSON. The
//! 3-D panel's channels are `viz3d`'s.

use std::sync::Arc;

use foxglove::messages::{
    log, points_annotation, Color, CompressedImage, ImageAnnotations, Log, Point2,
    PointsAnnotation, TextAnnotation, Timestamp,
};
use foxglove::Encode;
use image::RgbImage;
use invigorate_msg::{Action, Goal, Observation};
use serde::Serialize;

pub const CAMERA_IMAGE: &str = "/camera/image";
pub const CAMERA_ANNOTATIONS: &str = "/camera/annotations";
pub const LOG: &str = "/invigorate/log";
pub const BELIEF: &str = "/invigorate/belief";
/// The head camera's optical frame on the Fetch (its URDF's name).
pub const CAMERA_FRAME: &str = "head_camera_rgb_optical_frame";

/// One decision as the viewer shows it.
#[derive(Clone, Debug)]
pub struct VizStep {
    /// The planning step (1: the first).
    pub step: usize,
    pub picture: Arc<RgbImage>,
    pub observation: Observation,
    /// The target belief over the goals, as the decision read it.
    pub targets: Vec<(Goal, f64)>,
    pub action: Action,
    pub value: f64,
    /// The cloud, the candidates' extents and the camera's pose, where the frame had a cloud.
    pub scene: Option<Arc<super::viz3d::Scene3d>>,
}

/// The belief channel's message: a flat shape a Plot panel can address
/// (`/invigorate/belief.targets[:]{object==3}.p`, `.hidden`, `.value`).
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct BeliefMessage {
    pub step: usize,
    pub targets: Vec<ObjectBelief>,
    /// P(the target is hidden: under or behind the others).
    pub hidden: f64,
    /// The action taken, as the log names it.
    pub action: String,
    pub value: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ObjectBelief {
    pub object: u32,
    pub p: f64,
}

/// A schema as an MCAP channel carries it.
pub struct ChannelSchema {
    pub name: String,
    pub encoding: &'static str,
    pub data: Vec<u8>,
}

pub(crate) fn protobuf_schema<T: Encode>() -> ChannelSchema {
    let s = T::get_schema().expect("foxglove's messages carry their schemas");
    ChannelSchema {
        name: s.name,
        encoding: "protobuf",
        data: s.data.into_owned(),
    }
}

/// The schemas of the image, annotation and log channels.
pub fn schemas() -> [(&'static str, ChannelSchema); 3] {
    [
        (CAMERA_IMAGE, protobuf_schema::<CompressedImage>()),
        (CAMERA_ANNOTATIONS, protobuf_schema::<ImageAnnotations>()),
        (LOG, protobuf_schema::<Log>()),
    ]
}

pub fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

pub(crate) fn encode<T: Encode>(m: &T) -> Vec<u8> {
    let mut buf = Vec::with_capacity(m.encoded_len().unwrap_or(256));
    m.encode(&mut buf)
        .expect("a Vec grows to whatever the message needs");
    buf
}

/// The camera image as JPEG (quality 85).
pub fn image_message(picture: &RgbImage, stamp_ns: u64) -> anyhow::Result<Vec<u8>> {
    let mut jpeg = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 85).encode(
        picture.as_raw(),
        picture.width(),
        picture.height(),
        image::ColorType::Rgb8,
    )?;
    Ok(encode(&CompressedImage {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: CAMERA_FRAME.into(),
        data: jpeg.into(),
        format: "jpeg".into(),
    }))
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

pub(crate) const GREY: Color = rgba(0.85, 0.85, 0.85, 1.0);
const ORANGE: Color = rgba(1.0, 0.55, 0.0, 1.0);
pub(crate) const GREEN: Color = rgba(0.1, 0.85, 0.2, 1.0);
const SHADE: Color = rgba(0.0, 0.0, 0.0, 0.6);

/// The object the action concerns, if any, and the colour it is drawn in (orange: asked about,
/// green: grasped).
pub(crate) fn acted_on(action: &Action) -> Option<(u32, Color)> {
    match action {
        Action::Ask { object, .. } => Some((*object, ORANGE)),
        Action::Grasp { object, .. } => Some((*object, GREEN)),
        Action::AskOpen | Action::GiveUp => None,
    }
}

/// Each candidate's box (thick and coloured for the one acted on) and its label: track id,
/// caption and P(target).
pub fn annotations(v: &VizStep, stamp_ns: u64) -> ImageAnnotations {
    let p_of = |id: u32| {
        v.targets
            .iter()
            .find(|(g, _)| *g == Goal::Object(id))
            .map_or(0.0, |(_, p)| *p)
    };
    let acted = acted_on(&v.action);
    let mut points = vec![];
    let mut texts = vec![];
    for o in &v.observation.objects {
        let [x1, y1, x2, y2] = o.bbox;
        let (colour, thickness) = match acted {
            Some((id, c)) if id == o.id => (c, 4.0),
            _ => (GREY, 2.0),
        };
        points.push(PointsAnnotation {
            timestamp: Some(timestamp(stamp_ns)),
            r#type: points_annotation::Type::LineLoop as i32,
            points: [(x1, y1), (x2, y1), (x2, y2), (x1, y2)]
                .map(|(x, y)| Point2 { x, y })
                .to_vec(),
            outline_color: Some(colour),
            outline_colors: vec![],
            fill_color: None,
            thickness,
            metadata: vec![],
        });
        texts.push(TextAnnotation {
            timestamp: Some(timestamp(stamp_ns)),
            position: Some(Point2 { x: x1, y: y1 - 4.0 }),
            text: format!("#{} {} p={:.2}", o.id, o.caption, p_of(o.id)),
            font_size: 14.0,
            text_color: Some(colour),
            background_color: Some(SHADE),
            metadata: vec![],
        });
    }
    ImageAnnotations {
        timestamp: Some(timestamp(stamp_ns)),
        circles: vec![],
        points,
        texts,
        ..Default::default()
    }
}

pub fn annotations_message(v: &VizStep, stamp_ns: u64) -> Vec<u8> {
    encode(&annotations(v, stamp_ns))
}

pub fn belief(v: &VizStep) -> BeliefMessage {
    BeliefMessage {
        step: v.step,
        targets: v
            .targets
            .iter()
            .filter_map(|(g, p)| match g {
                Goal::Object(id) => Some(ObjectBelief { object: *id, p: *p }),
                Goal::Hidden => None,
            })
            .collect(),
        hidden: v
            .targets
            .iter()
            .find(|(g, _)| *g == Goal::Hidden)
            .map_or(0.0, |(_, p)| *p),
        action: action_name(&v.action),
        value: v.value,
    }
}

fn action_name(a: &Action) -> String {
    match a {
        Action::Ask { object, pointing } => {
            format!(
                "ask about {object}{}",
                if *pointing { ", pointing" } else { "" }
            )
        }
        Action::Grasp {
            object, hand_over, ..
        } => format!(
            "grasp {object}{}",
            if *hand_over { " and hand it over" } else { "" }
        ),
        Action::AskOpen => "ask an open question".into(),
        Action::GiveUp => "give up".into(),
    }
}

/// An event line as `foxglove.Log`: health reports and refusals as warnings, the rest as info.
pub fn log_message(text: &str, stamp_ns: u64) -> Vec<u8> {
    let t = text.trim_start();
    let level = if t.starts_with("health:") || t.starts_with("refused:") {
        log::Level::Warning
    } else if t.starts_with("end: SafeStop") {
        log::Level::Error
    } else {
        log::Level::Info
    };
    encode(&Log {
        timestamp: Some(timestamp(stamp_ns)),
        level: level as i32,
        message: text.to_string(),
        name: "invigorate".into(),
        file: String::new(),
        line: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use invigorate_msg::{Percept, SeenObject};
    use prost::Message;

    fn object(id: u32, bbox: [f64; 4], caption: &str) -> SeenObject {
        SeenObject {
            id,
            bbox,
            label: "cup".into(),
            label_score: 0.9,
            grasp_point: None,
            grasp: None,
            no_grasp: None,
            caption: caption.into(),
        }
    }

    fn step() -> VizStep {
        VizStep {
            step: 2,
            picture: Arc::new(RgbImage::from_pixel(64, 48, image::Rgb([200, 10, 10]))),
            observation: Observation {
                objects: vec![
                    object(3, [4.0, 6.0, 20.0, 30.0], "the red cup"),
                    object(5, [30.0, 8.0, 60.0, 40.0], "the box"),
                ],
                percept: Percept::default(),
                interpretations: Default::default(),
            },
            targets: vec![
                (Goal::Object(3), 0.7),
                (Goal::Object(5), 0.2),
                (Goal::Hidden, 0.1),
            ],
            action: Action::Ask {
                object: 3,
                pointing: true,
            },
            value: -1.5,
            scene: None,
        }
    }

    #[test]
    fn annotations_draw_each_box_and_highlight_the_one_asked_about() {
        let v = step();
        let bytes = annotations_message(&v, 1_700_000_000_123_456_789);
        // Decoded by prost from the bytes, with foxglove's own type.
        let a = ImageAnnotations::decode(bytes.as_slice()).unwrap();
        assert_eq!(a.points.len(), 2);
        let b = &a.points[0];
        assert_eq!(b.r#type, points_annotation::Type::LineLoop as i32);
        let corners: Vec<(f64, f64)> = b.points.iter().map(|p| (p.x, p.y)).collect();
        assert_eq!(
            corners,
            [(4.0, 6.0), (20.0, 6.0), (20.0, 30.0), (4.0, 30.0)]
        );
        assert_eq!((b.thickness, b.outline_color), (4.0, Some(ORANGE)));
        assert_eq!(a.points[1].outline_color, Some(GREY));
        assert_eq!(a.texts[0].text, "#3 the red cup p=0.70");
        assert_eq!(a.texts[1].text, "#5 the box p=0.20");
        let t = a.timestamp.unwrap();
        assert_eq!((t.sec(), t.nsec()), (1_700_000_000, 123_456_789));
    }

    #[test]
    fn the_image_is_a_jpeg_of_the_picture_in_the_cameras_frame() {
        let v = step();
        let m = CompressedImage::decode(image_message(&v.picture, 5).unwrap().as_slice()).unwrap();
        assert_eq!(
            (m.format.as_str(), m.frame_id.as_str()),
            ("jpeg", CAMERA_FRAME)
        );
        let back = image::load_from_memory(&m.data).unwrap().to_rgb8();
        assert_eq!(back.dimensions(), (64, 48));
        let px = back.get_pixel(32, 24).0;
        assert!(px[0] > 180 && px[1] < 40 && px[2] < 40, "{px:?}");
    }

    #[test]
    fn the_belief_is_flat_and_the_hidden_goal_separate() {
        let b = belief(&step());
        assert_eq!(
            b.targets,
            [
                ObjectBelief { object: 3, p: 0.7 },
                ObjectBelief { object: 5, p: 0.2 }
            ]
        );
        assert_eq!(
            (b.hidden, b.action.as_str()),
            (0.1, "ask about 3, pointing")
        );
        let l = Log::decode(log_message("health: camera silent", 9).as_slice()).unwrap();
        assert_eq!(l.level, log::Level::Warning as i32);
        assert_eq!(l.message, "health: camera silent");
        let names: Vec<String> = schemas().into_iter().map(|(_, s)| s.name).collect();
        assert_eq!(
            names,
            [
                "foxglove.CompressedImage",
                "foxglove.ImageAnnotations",
                "foxglove.Log"
            ]
        );
    }
}
