//! The crop encoder's port against an independent reference: the numpy forward of
//! tools/golden/efficientnet_golden.py (float64, NCHW, written from the network's definition) on the
//! same weights file, over crops of photos scikit-image ships; and the ImageNet labels a network that
//! sees as ImageNet's does must give them (a tabby cat, an espresso, a missile).

use std::path::PathBuf;

use invigorate_vision::efficientnet::{square_crop, EfficientNetLite0, FEATURES};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn golden() -> serde_json::Value {
    let p = root().join("tasks/vision/tests/data/efficientnet/golden.json");
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

fn model() -> EfficientNetLite0 {
    let bytes = std::fs::read(root().join("weights/efficientnet-lite0.safetensors")).unwrap();
    EfficientNetLite0::from_bytes(bytes).unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn top5(logits: &[f32]) -> Vec<usize> {
    let mut i: Vec<usize> = (0..logits.len()).collect();
    i.sort_by(|&a, &b| logits[b].total_cmp(&logits[a]));
    i.truncate(5);
    i
}

#[test]
fn the_encoder_equals_the_numpy_reference_and_names_imagenet_classes() {
    let g = golden();
    let net = model();
    let photos = g["photos"].as_array().unwrap();
    assert_eq!(photos.len(), 3);
    for p in photos {
        let name = p["name"].as_str().unwrap();
        let path = root()
            .join("tasks/vision/tests/data/efficientnet")
            .join(p["png"].as_str().unwrap());
        let crop = image::open(&path).unwrap().to_rgb8();
        assert_eq!(crop.dimensions(), (224, 224), "{name}");
        let pooled = net.pooled(&crop).unwrap();
        assert_eq!(pooled.len(), FEATURES);
        let reference = floats(&p["pooled"]);
        let d = pooled
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(d < 1e-3, "{name}: pooled vector off the reference by {d}");
        let logits = net.logits(&pooled);
        let ref_logits = floats(&p["logits"]);
        let d = logits
            .iter()
            .zip(&ref_logits)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(d < 1e-3, "{name}: logits off the reference by {d}");
        let ours = top5(&logits);
        let expected: Vec<usize> = p["expected_top5_any"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert!(
            ours.iter().any(|c| expected.contains(c)),
            "{name}: top-5 {ours:?} holds none of the ImageNet classes {expected:?}"
        );
        // The best class itself is the photo's (tabby 281, espresso 967, missile 657).
        let best = match name {
            "chelsea" => 281,
            "coffee" => 967,
            "rocket" => 657,
            other => panic!("unknown photo {other}"),
        };
        assert_eq!(ours[0], best, "{name}: top-1");
    }
}

#[test]
fn a_square_crop_is_centred_on_the_box_and_filled_outside_the_image() {
    let mut img = image::RgbImage::from_pixel(100, 60, image::Rgb([0, 0, 0]));
    // A white 20 x 10 box at (40, 20)-(60, 30).
    for y in 20..30 {
        for x in 40..60 {
            img.put_pixel(x, y, image::Rgb([255, 255, 255]));
        }
    }
    let c = square_crop(&img, [40.0, 20.0, 60.0, 30.0], 0.0, 20);
    // The 20 x 20 square spans y 15..35: its rows 5..15 are the box.
    assert_eq!(c.get_pixel(10, 10).0, [255, 255, 255]);
    assert_eq!(c.get_pixel(10, 2).0, [0, 0, 0]);
    // A box at the corner: the square leaves the image, and the outside is ImageNet's mean colour.
    let c = square_crop(&img, [0.0, 0.0, 10.0, 10.0], 1.0, 20);
    assert_eq!(c.get_pixel(0, 0).0, [124, 116, 104]);
    assert_eq!(c.get_pixel(15, 15).0, [0, 0, 0]);
}

#[test]
fn a_crop_too_small_is_refused_by_size() {
    let net = model();
    let e = net
        .pooled(&image::RgbImage::new(16, 40))
        .unwrap_err()
        .to_string();
    assert!(e.contains("16x40"), "{e}");
}
