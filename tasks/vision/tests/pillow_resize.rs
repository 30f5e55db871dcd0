//! The letterbox's resize against Pillow 12.0.0 (golden file from tools/golden/pillow_resize_golden.py).

use invigorate_vision::nanodet::preprocess::synthetic_image;
use invigorate_vision::resample::resize_bilinear_aa;
use sha2::{Digest, Sha256};

#[test]
fn resize_is_bit_exact_with_pillow_bilinear() {
    let golden: serde_json::Value =
        serde_json::from_str(include_str!("golden/pillow_resize.json")).unwrap();
    let cases = golden["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 5);
    for c in cases {
        let dim = |k: &str, i: usize| c[k][i].as_u64().unwrap() as u32;
        let img = synthetic_image(dim("in", 0), dim("in", 1));
        let out = resize_bilinear_aa(&img, dim("out", 0), dim("out", 1));
        let first: Vec<u8> = c["first_12"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as u8)
            .collect();
        assert_eq!(&out.as_raw()[..12], &first[..], "{c}");
        let sha: String = Sha256::digest(out.as_raw())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(
            sha,
            c["sha256"].as_str().unwrap(),
            "{}x{} -> {}x{}",
            dim("in", 0),
            dim("in", 1),
            dim("out", 0),
            dim("out", 1)
        );
    }
}
