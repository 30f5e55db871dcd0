//! G-Net and Q-Net on a real detector frame (the shipped weights on the project's synthetic image):
//! the features pooled once per frame are the ones pooling each box afresh gives, a box that is no
//! proposal is pooled on demand, and every candidate gets a caption the parser reads with a
//! distribution over the candidates.

use std::path::PathBuf;

use invigorate_gnet::features::box_features;
use invigorate_gnet::{GNet, Grounding, WordVectors};
use invigorate_vision::nanodet::{preprocess, Detector};

fn weights(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../weights")
        .join(name)
}

#[test]
fn features_pooled_once_per_frame_equal_fresh_pooling_and_every_candidate_is_captioned() {
    let detector = Detector::load(&weights("nanodet-coco.safetensors")).unwrap();
    let g = Grounding::new(
        GNet::load(&weights("gnet.safetensors")).unwrap(),
        WordVectors::load(&weights("glove-6b-50d-top.safetensors")).unwrap(),
    );
    let img = preprocess::synthetic_image(640, 480);
    let frame = detector.detect(&img).unwrap();
    assert!(frame.proposals.len() >= 3);
    let seen = g.see(&frame, &img).unwrap();
    assert_eq!(seen.proposals.len(), frame.proposals.len());
    assert_eq!(seen.image, (640, 480));
    let other = [10.0, 20.0, 200.0, 180.0];
    let boxes = [frame.proposals[2].bbox, other, frame.proposals[0].bbox];
    let got = g.features(&frame, &img, &seen, &boxes).unwrap();
    let fresh = box_features(&frame, &img, &boxes).unwrap();
    assert_eq!(got, fresh);
    let c = g.captions(&got, seen.image).unwrap();
    assert_eq!(c.len(), 3);
    for c in &c {
        assert!(g.parse(&c.critiqued.text).is_ok(), "{}", c.critiqued.text);
        let sum: f32 = c.critiqued.interpretation.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "{sum}");
    }
    let e = g.parse("the red box under the knife").unwrap();
    let s = g.scores(&e, &got, seen.image).unwrap();
    assert_eq!(s.len(), 3);
    assert!(s.iter().all(|v| (0.0..=1.0).contains(v)));
}

#[test]
fn a_head_that_reads_appearance_gets_each_missing_box_encoded_once_and_none_without_the_encoder() {
    use invigorate_vision::efficientnet::{CropSettings, EfficientNetLite0, FEATURES};
    let detector = Detector::load(&weights("nanodet-coco.safetensors")).unwrap();
    let load = || GNet::load(&weights("gnet.safetensors")).unwrap();
    let words = WordVectors::load(&weights("glove-6b-50d-top.safetensors")).unwrap();
    let img = preprocess::synthetic_image(640, 480);
    let frame = detector.detect(&img).unwrap();
    let boxes = [frame.proposals[0].bbox, [10.0, 20.0, 200.0, 180.0]];
    // A head that reads no appearance encodes nothing, encoder or not.
    let mut bare = load();
    bare.category.appearance = None;
    let plain = Grounding::new(bare, words.clone());
    let seen = plain.see(&frame, &img).unwrap();
    let mut feats = plain.features(&frame, &img, &seen, &boxes).unwrap();
    assert_eq!(plain.encode_missing(&img, &mut feats).unwrap(), 0);
    assert!(feats.iter().all(|f| f.appearance.is_empty()));
    let crops = CropSettings {
        margins: vec![0.0, 0.3],
        side: 128,
    };
    let mut net = load();
    net.category.appearance = Some(crops.clone());
    let bytes = std::fs::read(weights("efficientnet-lite0.safetensors")).unwrap();
    let encoder = std::sync::Arc::new(EfficientNetLite0::from_bytes(bytes).unwrap());
    let g = Grounding::new(net, words.clone());
    let e = g.encode_missing(&img, &mut feats).unwrap_err().to_string();
    assert!(
        e.contains("efficientnet-lite0") && e.contains("not loaded"),
        "{e}"
    );
    let g = g.with_encoder(encoder.clone());
    // The second box already carries its vector (a track seen before): only the first is encoded.
    feats[1].appearance = vec![0.5; 2 * FEATURES];
    assert_eq!(g.encode_missing(&img, &mut feats).unwrap(), 1);
    assert_eq!(feats[1].appearance, vec![0.5; 2 * FEATURES]);
    let direct = encoder.appearance(&img, boxes[0], &crops).unwrap();
    assert_eq!(feats[0].appearance, direct);
    assert_eq!(direct.len(), 2 * FEATURES);
    assert_eq!(g.encode_missing(&img, &mut feats).unwrap(), 0);
}
