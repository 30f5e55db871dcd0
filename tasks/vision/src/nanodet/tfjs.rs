//! Reader for a TF.js graph model (`model.json` + its weight shards): the node list and every weight
//! tensor, widened to f32 exactly (IEEE half -> single is lossless).

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;

use crate::VisionError;

#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct ModelJson {
    format: Option<String>,
    model_topology: Topology,
    weights_manifest: Vec<ManifestGroup>,
}

#[derive(Debug, Deserialize)]
struct Topology {
    node: Vec<Node>,
}

/// One node of the graph, as TF.js stores it (only the fields the converter reads).
#[derive(Clone, Debug, Deserialize)]
pub struct Node {
    pub name: String,
    pub op: String,
    #[serde(default)]
    pub input: Vec<String>,
    #[serde(default)]
    pub attr: HashMap<String, serde_json::Value>,
}

impl Node {
    /// The `strides` attribute as `[n, h, w, c]`, if present.
    pub fn strides(&self) -> Option<Vec<i64>> {
        let list = self
            .attr
            .get("strides")?
            .get("list")?
            .get("i")?
            .as_array()?;
        list.iter()
            .map(|v| {
                v.as_str()
                    .and_then(|s| s.parse().ok())
                    .or_else(|| v.as_i64())
            })
            .collect()
    }
}

#[derive(Debug, Deserialize)]
struct ManifestGroup {
    paths: Vec<String>,
    weights: Vec<WeightSpec>,
}

#[derive(Debug, Deserialize)]
struct WeightSpec {
    name: String,
    shape: Vec<usize>,
    dtype: String,
    #[serde(default)]
    quantization: Option<Quantization>,
}

#[derive(Debug, Deserialize)]
struct Quantization {
    dtype: String,
}

#[derive(Clone, Debug, PartialEq)]
pub enum WeightData {
    F32(Vec<f32>),
    I32(Vec<i32>),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Weight {
    pub shape: Vec<usize>,
    pub data: WeightData,
    /// True when the file stored it as float16 (widened here).
    pub from_f16: bool,
}

#[derive(Debug)]
pub struct GraphModel {
    pub nodes: Vec<Node>,
    pub weights: HashMap<String, Weight>,
}

fn invalid(msg: String) -> VisionError {
    VisionError::Invalid(msg)
}

impl GraphModel {
    /// Reads `model.json` at `json_path`; the shards are looked up beside it.
    pub fn load(json_path: &Path) -> Result<GraphModel, VisionError> {
        let text = std::fs::read_to_string(json_path)
            .map_err(|e| invalid(format!("{}: {e}", json_path.display())))?;
        let dir = json_path.parent().unwrap_or(Path::new("."));
        GraphModel::parse(&text, |name| {
            let p = dir.join(name);
            std::fs::read(&p).map_err(|e| invalid(format!("{}: {e}", p.display())))
        })
    }

    /// Parses the JSON text; `read_shard` returns the bytes of a named shard.
    pub fn parse(
        json: &str,
        mut read_shard: impl FnMut(&str) -> Result<Vec<u8>, VisionError>,
    ) -> Result<GraphModel, VisionError> {
        let model: ModelJson = serde_json::from_str(json)
            .map_err(|e| invalid(format!("model.json is not a TF.js graph model: {e}")))?;
        if let Some(f) = &model.format {
            if f != "graph-model" {
                return Err(invalid(format!(
                    "model.json: format is {f:?}, expected \"graph-model\""
                )));
            }
        }
        let mut weights = HashMap::new();
        for group in &model.weights_manifest {
            let mut bytes = Vec::new();
            for p in &group.paths {
                bytes.extend(read_shard(p)?);
            }
            let shards = group.paths.join("+");
            let mut at = 0usize;
            for spec in &group.weights {
                let n = spec.shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
                let (width, kind) = match (
                    spec.dtype.as_str(),
                    spec.quantization.as_ref().map(|q| q.dtype.as_str()),
                ) {
                    ("float32", None) => (4, "f32"),
                    ("float32", Some("float16")) => (2, "f16"),
                    ("int32", None) => (4, "i32"),
                    (d, q) => {
                        return Err(invalid(format!(
                            "weight {}: dtype {d} with quantization {q:?} is not supported",
                            spec.name
                        )))
                    }
                };
                let end = n
                    .and_then(|n| n.checked_mul(width))
                    .and_then(|b| b.checked_add(at));
                let Some(end) = end else {
                    return Err(invalid(format!(
                        "weight {}: shape {:?} is too large",
                        spec.name, spec.shape
                    )));
                };
                if end > bytes.len() {
                    return Err(invalid(format!(
                        "{shards}: truncated: weight {} needs bytes {at}..{end}, the shards hold {}",
                        spec.name,
                        bytes.len()
                    )));
                }
                let raw = &bytes[at..end];
                let data = match kind {
                    "f32" => WeightData::F32(
                        raw.chunks_exact(4)
                            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                            .collect(),
                    ),
                    "f16" => WeightData::F32(
                        raw.chunks_exact(2)
                            .map(|c| {
                                half::f16::from_bits(u16::from_le_bytes([c[0], c[1]])).to_f32()
                            })
                            .collect(),
                    ),
                    _ => WeightData::I32(
                        raw.chunks_exact(4)
                            .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                            .collect(),
                    ),
                };
                weights.insert(
                    spec.name.clone(),
                    Weight {
                        shape: spec.shape.clone(),
                        data,
                        from_f16: kind == "f16",
                    },
                );
                at = end;
            }
            if at != bytes.len() {
                return Err(invalid(format!(
                    "{shards}: {} bytes, the manifest describes {at}: not the weights of this model.json",
                    bytes.len()
                )));
            }
        }
        Ok(GraphModel {
            nodes: model.model_topology.node,
            weights,
        })
    }

    pub fn node(&self, name: &str) -> Option<&Node> {
        self.nodes.iter().find(|n| n.name == name)
    }

    /// The node whose first input is `name` (ignoring the `:k` output suffix) and whose op is `op`.
    pub fn consumer(&self, name: &str, op: &str) -> Option<&Node> {
        self.nodes.iter().find(|n| {
            n.op == op
                && n.input
                    .first()
                    .map(|i| i.split(':').next() == Some(name))
                    .unwrap_or(false)
        })
    }
}
