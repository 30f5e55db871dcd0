//! The converter without npm: a TF.js graph model is rebuilt from the committed weights (kernels back to
//! HWIO, values narrowed to float16, which is exact since they were widened from it), converted again,
//! and must give the committed file byte for byte. Damaged inputs give errors that name the problem.

use std::path::PathBuf;

use invigorate_vision::nanodet::convert::{self, Converted};
use invigorate_vision::nanodet::tfjs::GraphModel;
use invigorate_vision::nanodet::{preprocess, Config, Detector};

mod common;

fn weights_path() -> PathBuf {
    common::weights()
}

/// Reads our own safetensors back (header JSON + f32 data) in file order.
fn read_committed() -> (
    Vec<u8>,
    Converted,
    serde_json::Map<String, serde_json::Value>,
) {
    let bytes = std::fs::read(weights_path()).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let data = &bytes[8 + n..];
    let mut keys: Vec<(&String, &serde_json::Value)> = header
        .iter()
        .filter(|(k, _)| *k != "__metadata__")
        .collect();
    keys.sort_by_key(|(_, v)| v["data_offsets"][0].as_u64().unwrap());
    let tensors = keys
        .iter()
        .map(|(k, v)| {
            let shape: Vec<usize> = v["shape"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d.as_u64().unwrap() as usize)
                .collect();
            let (a, b) = (
                v["data_offsets"][0].as_u64().unwrap() as usize,
                v["data_offsets"][1].as_u64().unwrap() as usize,
            );
            let vals = data[a..b]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                .collect();
            (k.to_string(), shape, vals)
        })
        .collect();
    let meta = header["__metadata__"].as_object().unwrap().clone();
    (bytes, tensors, meta)
}

/// A TF.js graph model with NanoDet-g's conv nodes, built from converted tensors.
fn graph_from(tensors: &Converted) -> (String, Vec<u8>) {
    let mut nodes = vec![];
    let mut specs = vec![];
    let mut bin: Vec<u8> = vec![];
    let mut push_f16 = |name: String,
                        shape: Vec<usize>,
                        vals: &[f32],
                        specs: &mut Vec<serde_json::Value>| {
        for v in vals {
            bin.extend(half::f16::from_f32(*v).to_bits().to_le_bytes());
        }
        specs.push(serde_json::json!({"name": name, "shape": shape, "dtype": "float32", "quantization": {"dtype": "float16", "original_dtype": "float32"}}));
    };
    let cfg = Config::default();
    for (i, s) in cfg.conv_specs().iter().enumerate() {
        let (_, _, w) = &tensors[2 * i];
        let (_, _, b) = &tensors[2 * i + 1];
        let (k, ci, co) = (s.kernel, s.in_ch, s.out_ch);
        let mut hwio = vec![0f32; w.len()];
        for o in 0..co {
            for c in 0..ci {
                for y in 0..k {
                    for x in 0..k {
                        hwio[((y * k + x) * ci + c) * co + o] = w[((o * ci + c) * k + y) * k + x];
                    }
                }
            }
        }
        let name = if i == 0 {
            "PartitionedCall/convolution".to_string()
        } else {
            format!("PartitionedCall/convolution_{i}")
        };
        push_f16(format!("kernel_{i}"), vec![k, k, ci, co], &hwio, &mut specs);
        push_f16(format!("bias_{i}"), vec![co], b, &mut specs);
        let st = s.stride.to_string();
        nodes.push(serde_json::json!({"name": name, "op": "Conv2D", "input": ["x", format!("kernel_{i}")], "attr": {"strides": {"list": {"i": ["1", st, st, "1"]}}}}));
        nodes.push(serde_json::json!({"name": format!("Add_{i}"), "op": "Add", "input": [name, format!("bias_{i}")]}));
    }
    push_f16("pad_value".into(), vec![], &[f32::NEG_INFINITY], &mut specs);
    nodes.push(serde_json::json!({"name": "PadV2", "op": "PadV2", "input": ["x", "paddings", "pad_value"]}));
    let json = serde_json::json!({"format": "graph-model", "modelTopology": {"node": nodes}, "weightsManifest": [{"paths": ["nanodet.bin"], "weights": specs}]});
    (json.to_string(), bin)
}

#[test]
fn converting_the_rebuilt_graph_reproduces_the_committed_file() {
    let (bytes, tensors, meta) = read_committed();
    assert_eq!(tensors.len(), 68);
    let (json, bin) = graph_from(&tensors);
    let graph = GraphModel::parse(&json, |_| Ok(bin.clone())).unwrap();
    let again = convert::convert(&graph, &Config::default()).unwrap();
    assert_eq!(again, tensors);
    let meta = meta
        .iter()
        .map(|(k, v)| (k.clone(), v.as_str().unwrap().to_string()))
        .collect();
    assert_eq!(
        convert::to_safetensors(&again, &meta).unwrap(),
        bytes,
        "not byte-identical"
    );
}

#[test]
fn damaged_packages_are_named_errors() {
    let (_, tensors, _) = read_committed();
    let (json, bin) = graph_from(&tensors);
    let e = GraphModel::parse(&json, |_| Ok(bin[..bin.len() - 10].to_vec()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nanodet.bin: truncated"), "{e}");
    let mut longer = bin.clone();
    longer.extend([0u8; 4]);
    let e = GraphModel::parse(&json, |_| Ok(longer.clone()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not the weights of this model.json"), "{e}");
    let e = GraphModel::parse("{\"format\": \"layers-model\"}", |_| Ok(vec![]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a TF.js graph model"), "{e}");
    // A kernel of another shape (same size) or another stride: refused, naming the tensor.
    let bad = json.replacen("\"shape\":[3,3,3,32]", "\"shape\":[3,3,32,3]", 1);
    let g = GraphModel::parse(&bad, |_| Ok(bin.clone())).unwrap();
    let e = convert::convert(&g, &Config::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(
            "kernel kernel_0: shape [3, 3, 32, 3], backbone.stem expects HWIO [3, 3, 3, 32]"
        ),
        "{e}"
    );
    let bad = json.replacen("[\"1\",\"2\",\"2\",\"1\"]", "[\"1\",\"1\",\"1\",\"1\"]", 1);
    let g = GraphModel::parse(&bad, |_| Ok(bin.clone())).unwrap();
    let e = convert::convert(&g, &Config::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("PartitionedCall/convolution: strides [1, 1, 1, 1]"),
        "{e}"
    );
}

#[test]
fn truncated_or_foreign_weight_files_and_bad_images_are_errors() {
    let bytes = std::fs::read(weights_path()).unwrap();
    let e = Detector::from_bytes(bytes[..bytes.len() / 2].to_vec(), &Config::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("not NanoDet-g weights"), "{e}");
    let other = Config {
        head_channels: 96,
        ..Config::default()
    };
    let e = Detector::from_bytes(bytes.clone(), &other)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("head0.conv.weight") || e.contains("shape"),
        "{e}"
    );
    let odd = Config {
        input_size: 441,
        ..Config::default()
    };
    let e = Detector::from_bytes(bytes.clone(), &odd)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("input_size 441 must be a positive multiple of the coarsest stride 32"),
        "{e}"
    );
    let e = Detector::load(&PathBuf::from("/nonexistent/nanodet.safetensors"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("/nonexistent/nanodet.safetensors"), "{e}");

    let det = Detector::from_bytes(bytes, &Config::default()).unwrap();
    assert!(det
        .raw(&vec![0.0; 100], (416, 416))
        .unwrap_err()
        .to_string()
        .contains("3x416x416"));
    assert!(preprocess::rgb_from_raw(0, 10, 3, vec![])
        .unwrap_err()
        .to_string()
        .contains("empty"));
    assert!(preprocess::rgb_from_raw(4, 4, 4, vec![0; 64])
        .unwrap_err()
        .to_string()
        .contains("4 channels"));
    assert!(preprocess::rgb_from_raw(4, 4, 3, vec![0; 47])
        .unwrap_err()
        .to_string()
        .contains("47 bytes"));
    let empty = image::RgbImage::new(0, 0);
    assert!(det
        .detect(&empty)
        .unwrap_err()
        .to_string()
        .contains("empty"));
    // Any size that is not empty works (letterboxed); a tiny one finds little but does not fail.
    let tiny = preprocess::rgb_from_raw(3, 2, 3, vec![128; 18]).unwrap();
    let f = det.detect(&tiny).unwrap();
    assert!(f
        .proposals
        .iter()
        .all(|p| p.bbox[2] <= 3.0 && p.bbox[3] <= 2.0));
}

/// The border-trimmed input of a 2:1 image (416x224) runs through the network and decodes on its own
/// grid: each level's scores lie where the square input's do, 96 rows (12, 6, 3 cells) further down
/// there; away from the cut edges they agree. An input that is no multiple of 32 is refused.
#[test]
fn a_trimmed_input_scores_its_cells_where_the_square_input_does() {
    let det = Detector::load(&weights_path()).unwrap();
    let img = preprocess::synthetic_image(1920, 960);
    let (sq, _) = preprocess::letterbox(&img, 416, 0).unwrap();
    let (tr, lb) = preprocess::letterbox(&img, 416, 32).unwrap();
    assert_eq!((lb.input_w, lb.input_h), (416, 224));
    let (a, b) = (
        det.raw(&sq, (416, 416)).unwrap(),
        det.raw(&tr, (224, 416)).unwrap(),
    );
    for (l, stride) in [8usize, 16, 32].into_iter().enumerate() {
        let (gw, gh) = (416 / stride, 224 / stride);
        assert_eq!(b.scores[l].len(), gw * gh * 80, "level {l}");
        // The box logits per cell (4 sides x bins): large and varied where the scores are all near 0.
        let per = b.boxes[l].len() / (gw * gh);
        assert_eq!(a.boxes[l].len(), gw * (416 / stride) * per);
        let shift = 96 / stride;
        // Mean |difference| over the middle rows (two cells from the cut edges), against the same
        // cells read with rows and columns swapped (what a transposed grid would compare).
        let (mut right, mut swapped, mut n) = (0f64, 0f64, 0usize);
        for row in 2..gh - 2 {
            for col in 0..gw {
                let t = &b.boxes[l][(row * gw + col) * per..][..per];
                let s = &a.boxes[l][((row + shift) * gw + col) * per..][..per];
                let (r2, c2) = (col % gh, row);
                let w = &a.boxes[l][((r2 + shift) * gw + c2) * per..][..per];
                for k in 0..per {
                    right += (t[k] - s[k]).abs() as f64;
                    swapped += (t[k] - w[k]).abs() as f64;
                }
                n += per;
            }
        }
        let (right, swapped) = (right / n as f64, swapped / n as f64);
        println!(
            "level {l}: mean |trimmed - square| {right:.4}, against swapped cells {swapped:.4}"
        );
        assert!(right < 0.3 * swapped, "level {l}: {right} vs {swapped}");
    }
    // Boxes decode inside the image.
    let cells = det.cells(&b, &lb).unwrap();
    assert!(cells.iter().all(|c| c.bbox[0] >= 0.0
        && c.bbox[2] <= 1920.0
        && c.bbox[1] >= 0.0
        && c.bbox[3] <= 960.0));
    let e = det
        .raw(&vec![0.0; 3 * 200 * 416], (200, 416))
        .unwrap_err()
        .to_string();
    assert!(e.contains("multiples of 32"), "{e}");
    let e = preprocess::letterbox(&img, 416, 30)
        .unwrap_err()
        .to_string();
    assert!(e.contains("trim block 30"), "{e}");
}
