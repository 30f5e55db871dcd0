//! The candle NanoDet against the original runtime: TF.js (cpu backend) outputs for the same inputs,
//! every value (made by ../shared/design/nanodet's scripts/run.js): the synthetic input's from the
//! repository (tests/data/nanodet), the real photos' from the shared folder (the real-scene group).

mod common;

use invigorate_vision::nanodet::{preprocess, Detector};
use sha2::{Digest, Sha256};

fn detector() -> Detector {
    Detector::load(&common::weights()).unwrap()
}

fn reference(p: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&common::read(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Max |candle - reference| per output, in the graph's output naming; `reference`: the TF.js
/// outputs' file.
fn compare(det: &Detector, input: &[f32], reference_file: &std::path::Path) -> Vec<(String, f32)> {
    let raw = det.raw(input, (416, 416)).unwrap();
    let r = reference(reference_file);
    // Identity, _1, _2: scores at strides 8, 16, 32; Identity_3, _4, _5: box logits.
    let ours = |n: &str| -> &Vec<f32> {
        match n {
            "Identity" => &raw.scores[0],
            "Identity_1" => &raw.scores[1],
            "Identity_2" => &raw.scores[2],
            "Identity_3" => &raw.boxes[0],
            "Identity_4" => &raw.boxes[1],
            "Identity_5" => &raw.boxes[2],
            other => panic!("unknown output {other}"),
        }
    };
    r["tensors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let n = t["name"].as_str().unwrap();
            let want: Vec<f32> = t["values_rounded_5dp"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap() as f32)
                .collect();
            let got = ours(n);
            assert_eq!(got.len(), want.len(), "{n}: length");
            let d = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            (n.to_string(), d)
        })
        .collect()
}

#[test]
fn synthetic_input_is_bit_exact_and_every_output_matches_tfjs() {
    let img = preprocess::synthetic_image(1920, 960);
    let input = preprocess::stretch_tf1(&img, 416).unwrap();
    let bytes: Vec<u8> = input.iter().flat_map(|v| v.to_le_bytes()).collect();
    let sha: String = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let meta: serde_json::Value =
        serde_json::from_str(&common::read(&common::data("nanodet/synthetic.input.json"))).unwrap();
    assert_eq!(
        sha,
        meta["sha256_f32le"].as_str().unwrap(),
        "preprocessed input differs from the reference's"
    );
    let diffs = compare(
        &detector(),
        &input,
        &common::data("nanodet/synthetic.raw.json"),
    );
    assert_eq!(diffs.len(), 6);
    println!("synthetic: max |diff| per output {diffs:?}");
    for (n, d) in &diffs {
        // The reference is rounded to 5 dp (5e-6 of this).
        assert!(*d <= 1e-4, "{n}: max |diff| {d} > 1e-4");
    }
}

#[test]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
fn real_photos_match_tfjs_within_the_jpeg_decoder_tolerance() {
    let scenes = common::real_scenes();
    let det = detector();
    for (name, file) in [
        ("ycb_1", "ycb_single/images/1.jpeg"),
        ("nus_2", "nus_single/images/2.jpeg"),
    ] {
        let img = preprocess::read_image(&scenes.join(file)).unwrap();
        let input = preprocess::stretch_tf1(&img, 416).unwrap();
        let reference = common::beside_scenes(&scenes, &format!("design/nanodet/{name}.raw.json"));
        for (n, d) in compare(&det, &input, &reference) {
            // REFERENCE.md: another JPEG decoder moves scores by <= 0.017 and box logits by <= 0.24.
            let tol = if ["Identity", "Identity_1", "Identity_2"].contains(&n.as_str()) {
                0.02
            } else {
                0.25
            };
            println!("{name} {n}: max |diff| {d:.5} (tolerance {tol})");
            assert!(d <= tol, "{name} {n}: max |diff| {d} > {tol}");
        }
    }
}
