//! Bounded versions of the fuzz targets (fuzz/fuzz_targets/*.rs), in the normal test run: every
//! parser of outside input beyond the ROS codecs (tasks/transport/tests/decode_props.rs) on
//! arbitrary and on damaged valid input. The property is the fuzzers': an answer or an error,
//! never a panic; and for the log reader, a valid log reads back whole.

use invigorate::appliance::answer::parse_reply;
use invigorate::appliance::record::{self, EpisodeHeader, Recorder};
use invigorate::appliance::{ApplianceConfig, Clock, APPLIANCE_TOML};
use invigorate::plan_step::{parse_input, run_step};
use invigorate_language::Expression;
use proptest::prelude::*;

/// A valid input damaged: some bytes replaced, a tail cut off, some bytes inserted.
fn damaged(valid: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let n = valid.len().max(1);
    (
        proptest::collection::vec((0..n, any::<u8>()), 0..8),
        0..=n,
        proptest::collection::vec((0..n, any::<u8>()), 0..4),
    )
        .prop_map(move |(flips, cut, inserts)| {
            let mut b = valid.clone();
            for (i, v) in flips {
                if i < b.len() {
                    b[i] = v;
                }
            }
            b.truncate(cut.max(1));
            for (i, v) in inserts {
                let i = i.min(b.len());
                b.insert(i, v);
            }
            b
        })
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

const PLANNER_TOML: &str = include_str!("../config/planner.toml");
const FETCH_TOML: &str = include_str!("../config/fetch.toml");
const SIM_TOML: &str = include_str!("../config/sim.toml");
const ROBOT_TOML: &str = include_str!("../config/robot.toml");
const OBS_JSON: &str = include_str!("../config/observation-model.json");
const MANIFEST: &str = include_str!("../weights/manifest.toml");
const PLAN_JSON: &str = r#"{"policy": "full", "seed": 7, "decisions": 0, "questions_asked": 0,
  "percept": {"objects": [1, 2, 3],
    "grounding": [{"object": 1, "score": 0.9}, {"object": 2, "score": 0.4}, {"object": 3, "score": 0.2}],
    "relations": [{"a": 1, "b": 2, "scores": [0.8, 0.1, 0.1]}, {"a": 2, "b": 3, "scores": [0.1, 0.1, 0.8]}]},
  "answer": {"question": {"object": 2, "pointing": true}, "response": "no", "extra": "the one on the left"}}"#;

/// A small but whole episode log: the header, two planning steps' events, finished.
fn small_log() -> Vec<u8> {
    let path = std::env::temp_dir().join(format!("invigorate-parsers-{}.mcap", std::process::id()));
    let header = EpisodeHeader {
        seed: 3,
        policy: invigorate_planner::Policy::Full,
        expression: "the red cup".into(),
        planner_config: invigorate_planner::PlannerConfig::from_toml(PLANNER_TOML).unwrap(),
        observation_model: "{}".into(),
    };
    let mut rec = Recorder::create(&path, &header, Clock::wall()).unwrap();
    rec.event(1, "robot: \"Do you mean the red cup?\"").unwrap();
    rec.event(2, "person: \"yes\"").unwrap();
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    bytes
}

#[test]
fn a_whole_log_reads_back_from_memory() {
    let bytes = small_log();
    let log = record::read_log_bytes(&bytes, "small").unwrap();
    assert_eq!(log.header.expression, "the red cup");
    let events: Vec<_> = record::messages_from_bytes(&bytes, "small")
        .unwrap()
        .into_iter()
        .filter(|m| m.topic == "/invigorate/events")
        .collect();
    assert_eq!(events.len(), 2);
    // A log cut anywhere inside is an error naming it, not a panic.
    let Err(e) = record::read_log_bytes(&bytes[..bytes.len() / 2], "cut") else {
        panic!("half a log read as whole");
    };
    let e = e.to_string();
    assert!(e.starts_with("cut: "), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn replies_and_requests_parse_or_say_why(s in ".{0,80}", words in proptest::collection::vec("[a-zA-Z,.!?' ]{0,12}", 0..8)) {
        let joined = words.join(" ");
        for t in [s.as_str(), joined.as_str()] {
            let _ = parse_reply(t);
            let _ = Expression::parse(t);
            if let Ok(e) = Expression::parse_lenient(t, &|_| None) {
                prop_assert!(t.chars().any(char::is_alphanumeric), "{t:?} -> {e:?}");
            }
            // The same reply twice is read the same (no hidden state).
            prop_assert_eq!(parse_reply(t), parse_reply(t));
        }
    }

    #[test]
    fn damaged_plan_inputs_plan_or_say_why(b in damaged(PLAN_JSON.as_bytes().to_vec())) {
        let cfg = invigorate::defaults::planner_config(None).unwrap();
        let model = invigorate::defaults::observation_model(None).unwrap();
        if let Ok(input) = parse_input(&text(&b)) {
            if input.percept.as_ref().is_none_or(|p| p.objects.len() <= 12) {
                let _ = run_step(input, &cfg, &model);
            }
        }
    }

    #[test]
    fn damaged_config_files_load_or_say_why(
        graph in damaged(APPLIANCE_TOML.as_bytes().to_vec()),
        robot in damaged(ROBOT_TOML.as_bytes().to_vec()),
        planner in damaged(PLANNER_TOML.as_bytes().to_vec()),
        fetch in damaged(FETCH_TOML.as_bytes().to_vec()),
        sim in damaged(SIM_TOML.as_bytes().to_vec()),
        obs in damaged(OBS_JSON.as_bytes().to_vec()),
    ) {
        for g in [graph, robot] {
            if let Ok(c) = ApplianceConfig::from_toml(&text(&g)) {
                let _ = c.graph();
                let _ = c.zenoh.to_config();
            }
        }
        let _ = invigorate_planner::PlannerConfig::from_toml(&text(&planner));
        if let Ok(f) = invigorate_motion::FetchConfig::from_toml(&text(&fetch)) {
            let _ = invigorate_motion::Kinematics::new(f);
        }
        let _ = invigorate_sim::SimConfig::from_toml(&text(&sim));
        let _ = invigorate_planner::ObservationModel::from_json(&text(&obs));
    }

    #[test]
    fn damaged_manifests_parse_or_say_why(b in damaged(MANIFEST.as_bytes().to_vec())) {
        let _ = invigorate::boot::parse_manifest(&text(&b));
    }
}

proptest! {
    // Each case reads a whole log or weight file: fewer cases.
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn damaged_logs_read_or_say_why(b in damaged(small_log())) {
        if let Err(e) = record::messages_from_bytes(&b, "damaged") {
            prop_assert!(format!("{e:#}").starts_with("damaged: "), "{e:#}");
        }
        let _ = record::read_log_bytes(&b, "damaged");
    }

    #[test]
    fn damaged_safetensors_load_or_say_why(
        b in damaged(std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../weights/rnet.safetensors")).unwrap()),
    ) {
        let _ = candle_core::safetensors::load_buffer(&b, &candle_core::Device::Cpu);
        let _ = invigorate_gnet::words::WordVectors::from_bytes(&b);
    }

    #[test]
    fn damaged_camera_messages_decode_or_say_why(
        b in damaged(invigorate_transport::ros1::encode_image(&invigorate_transport::ros1::Image {
            seq: 1,
            stamp_ns: 5,
            frame_id: "head_camera_rgb_optical_frame".into(),
            height: 4,
            width: 3,
            encoding: "bgr8".into(),
            is_bigendian: 0,
            step: 9,
            data: (0..36).collect(),
        })),
    ) {
        if let Ok(im) = invigorate::appliance::camera::rgb_from_message(&b) {
            prop_assert_eq!(im.as_raw().len(), im.width() as usize * im.height() as usize * 3);
        }
    }
}
