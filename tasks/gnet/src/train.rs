//! Training G-Net with its objectness and pair model on a set of labelled scenes, and the trained
//! network as the appliance runs it.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use candle_core::{Device, Tensor};
use invigorate_vision::pool::iou;
use serde::{Deserialize, Serialize};

use crate::category::Category;
use crate::data::Scene;
use crate::features::{BoxFeatures, Standardise, COLOURS};
use crate::generate::generate;
use crate::model::{self, Batch, Item, Weights};
use crate::nn::{self, Params};
use crate::objectness::Objectness;
use crate::pairs::PairModel;
use crate::query::{geometry, geometry_with, Query};
use crate::words::WordVectors;
use crate::GnetError;
use invigorate_vision::efficientnet::CropSettings;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub seed: u64,
    pub epochs: usize,
    pub lr: f64,
    pub weight_decay: f64,
    /// Also train on the objectness-kept proposals as candidates (what the robot grounds among).
    pub on_proposals: bool,
    /// Networks trained from different initial weights (seeds `seed`, `seed + 1`, ...) whose
    /// logits and scores are averaged: on 20 photos one initialisation moves top-1 by several
    /// expressions. A file written before members existed holds one network (the serde default).
    /// Ensembles of neighbouring seeds share members: compare them at seeds `members` apart.
    #[serde(default = "one_member")]
    pub members: usize,
    /// Where the boxes carry the ImageNet crop encoder's appearance: how they were cropped (the
    /// category head reads it); None, the visual vector alone (weights written before it existed).
    #[serde(default)]
    pub crops: Option<CropSettings>,
    /// Whether the category head reads the detector's region features and the box's place too.
    #[serde(default = "yes")]
    pub category_region: bool,
}

fn yes() -> bool {
    true
}

fn one_member() -> usize {
    1
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 1,
            epochs: 300,
            lr: 0.01,
            weight_decay: 0.01,
            on_proposals: true,
            // Three members were measured (BENCHMARKS.md, G-Net): steadier over seeds, no better
            // than this one network in the photo episodes, three times the training.
            members: 1,
            crops: None,
            category_region: true,
        }
    }
}

/// How much went into one training run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub photos: usize,
    /// Mirror images of the photos (augmentation), trained on like photos.
    #[serde(default)]
    pub mirrored_copies: usize,
    /// Composed scenes (`compose`) the category head also learned from.
    #[serde(default)]
    pub composed_scenes: usize,
    pub human_expressions: usize,
    pub generated_expressions: usize,
    /// Queries over candidate sets (each expression over the labelled boxes and over the proposals).
    pub examples: usize,
    pub relation_pairs: usize,
}

/// What G-Net makes of one query over the candidates.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Heard {
    pub logits: Vec<f32>,
    /// Calibrated, in [0, 1].
    pub scores: Vec<f32>,
    /// The context phrase's grounding over the candidates (sums to 1); None for a query without
    /// a relation.
    pub context: Option<Vec<f32>>,
}

/// A trained G-Net with everything it needs at run time.
pub struct GNet {
    pub config: TrainConfig,
    pub counts: Counts,
    pub standardise: Standardise,
    /// The members' weights (`TrainConfig::members`), the first trained from `seed`.
    pub weights: Vec<Weights>,
    pub objectness: Objectness,
    pub pairs: PairModel,
    /// Q-Net's category head (the kind a caption names).
    pub category: Category,
}

/// One query over one candidate set, with the right answers.
struct Example {
    query: Query,
    boxes: Vec<usize>,
    positive: Vec<bool>,
    scene: usize,
}

impl GNet {
    pub fn train(
        scenes: &[&Scene],
        words: &WordVectors,
        cfg: &TrainConfig,
    ) -> Result<GNet, GnetError> {
        if cfg.members == 0 {
            return Err(GnetError::Invalid("G-Net needs at least one member".into()));
        }
        // Composed scenes teach the category head what their objects look like; everything else
        // learns from the photos (the scenes' proposals are only those covering an object).
        let all = scenes;
        let composed = all.iter().filter(|s| s.is_composed()).count();
        let scenes: Vec<&Scene> = all.iter().copied().filter(|s| !s.is_composed()).collect();
        let scenes = scenes.as_slice();
        let objectness = Objectness::train(scenes, cfg.seed)?;
        let pairs = PairModel::train(scenes, cfg.seed)?;
        let category = Category::train_with(all, cfg.crops.as_ref(), cfg.category_region)?;
        // The box table: every labelled box, then every proposal, of every scene.
        let mut table: Vec<&BoxFeatures> = vec![];
        let mut examples = vec![];
        let mut counts = Counts {
            photos: scenes.iter().filter(|s| !s.mirrored).count(),
            mirrored_copies: scenes.iter().filter(|s| s.mirrored).count(),
            composed_scenes: composed,
            ..Default::default()
        };
        for (si, s) in scenes.iter().enumerate() {
            let base = table.len();
            table.extend(s.objects.iter().map(|o| &o.feat));
            let pbase = table.len();
            table.extend(s.proposals.iter().map(|p| &p.feat));
            let kept: Vec<usize> = if cfg.on_proposals {
                objectness.keep_scene(s)
            } else {
                vec![]
            };
            if let Some(rel) = &s.relations {
                counts.relation_pairs += rel.len() * rel.len().saturating_sub(1);
            }
            let generated = generate(s);
            counts.generated_expressions += generated.len();
            if !s.mirrored {
                counts.human_expressions += s.expressions.len();
            }
            let all = generated
                .into_iter()
                .map(|g| (g.text, g.positives))
                .chain(s.expressions.iter().map(|(t, i)| (t.clone(), vec![*i])));
            for (text, positives) in all {
                let query = Query::parse(&text, words)?;
                let on_labels = (0..s.objects.len())
                    .map(|k| positives.contains(&k))
                    .collect();
                examples.push(Example {
                    query: query.clone(),
                    boxes: (base..pbase).collect(),
                    positive: on_labels,
                    scene: si,
                });
                let covers = |p: usize| {
                    positives
                        .iter()
                        .any(|&o| iou(&s.objects[o].feat.bbox, &s.proposals[p].feat.bbox) >= 0.5)
                };
                let on_props: Vec<bool> = kept.iter().map(|&p| covers(p)).collect();
                if on_props.iter().any(|&x| x) {
                    examples.push(Example {
                        query,
                        boxes: kept.iter().map(|&p| pbase + p).collect(),
                        positive: on_props,
                        scene: si,
                    });
                }
            }
        }
        counts.examples = examples.len();
        let rows: Vec<Vec<f32>> = table.iter().map(|f| f.visual()).collect();
        let standardise = Standardise::fit(&rows);
        let held_out = held_out_classes(scenes, all, &category)?;
        let boxes = box_table(&standardise, &table, held_out)?;
        let pad = table.len() as u32;
        let items: Vec<Item> = examples
            .iter()
            .map(|e| {
                let boxes: Vec<[f64; 4]> = e.boxes.iter().map(|&b| table[b].bbox).collect();
                Ok(Item {
                    query: &e.query,
                    rows: e.boxes.iter().map(|&b| b as u32).collect(),
                    geometry: geometry(&e.query, &boxes, scenes[e.scene].size, &pairs)?,
                    prior: e
                        .boxes
                        .iter()
                        .map(|&b| objectness.prior(table[b]))
                        .collect(),
                })
            })
            .collect::<Result<_, GnetError>>()?;
        let batch = Batch::new(&items, pad, &category.classes)?;
        let mut positive = vec![0f32; batch.b * batch.k];
        for (bi, e) in examples.iter().enumerate() {
            for (c, &p) in e.positive.iter().enumerate() {
                positive[bi * batch.k + c] = if p { 1.0 } else { 0.0 };
            }
        }
        let positive = Tensor::from_vec(positive, (batch.b, batch.k), &Device::Cpu)?;
        let mut members = vec![];
        for m in 0..cfg.members {
            let mut rng = nn::rng(cfg.seed.wrapping_add(m as u64));
            let mut params = Params::default();
            let weights = Weights::init(&mut params, rows[0].len(), &mut rng)?;
            nn::fit(&params, cfg.epochs, cfg.lr, cfg.weight_decay, || {
                let (logits, score, _) = model::forward(&weights, &batch, &boxes)?;
                model::loss(&logits, &score, &batch.mask, &positive)
            })?;
            members.push(weights);
        }
        Ok(GNet {
            config: cfg.clone(),
            counts,
            standardise,
            weights: members,
            objectness,
            pairs,
            category,
        })
    }

    /// Scores in [0, 1] of `query` for each candidate (boxes of one image of `image` pixels).
    pub fn scores(
        &self,
        query: &Query,
        candidates: &[&BoxFeatures],
        image: (u32, u32),
    ) -> Result<Vec<f32>, GnetError> {
        Ok(self.hear(query, candidates, image)?.scores)
    }

    /// `scores`, with the context phrase's grounding beside them.
    pub fn hear(
        &self,
        query: &Query,
        candidates: &[&BoxFeatures],
        image: (u32, u32),
    ) -> Result<Heard, GnetError> {
        let mut out = self.forward_many(std::slice::from_ref(query), candidates, image, None)?;
        Ok(out.pop().unwrap_or_default())
    }

    /// What G-Net makes of each of several queries over one candidate set, in one forward pass per
    /// member; the pair model runs at most once (not at all when `pairs` brings
    /// its output over the candidates, `PairModel::relations`). A listener's choice among the
    /// candidates is the softmax of a query's logits. With several members both are the members'
    /// means (the score the mean of their calibrated sigmoids, not the sigmoid of the mean logit;
    /// the context's grounding the mean of theirs).
    pub fn forward_many(
        &self,
        queries: &[Query],
        candidates: &[&BoxFeatures],
        image: (u32, u32),
        pairs: Option<&[[f32; 3]]>,
    ) -> Result<Vec<Heard>, GnetError> {
        let k = candidates.len();
        if k == 0 || queries.is_empty() {
            return Ok(vec![Heard::default(); queries.len()]);
        }
        let evidence = candidates
            .iter()
            .map(|c| self.category.log_evidence(c, &self.category.classes))
            .collect();
        let table = box_table(&self.standardise, candidates, evidence)?;
        let boxes: Vec<[f64; 4]> = candidates.iter().map(|c| c.bbox).collect();
        let computed;
        let rel3 = match pairs {
            Some(r) => r,
            None if queries.iter().any(Query::needs_pairs) => {
                computed = self.pairs.relations(&boxes, image)?;
                &computed[..]
            }
            None => &[],
        };
        let prior: Vec<f32> = candidates
            .iter()
            .map(|c| self.objectness.prior(c))
            .collect();
        let items: Vec<Item> = queries
            .iter()
            .map(|q| {
                Ok(Item {
                    query: q,
                    rows: (0..k as u32).collect(),
                    geometry: geometry_with(q, &boxes, image, rel3)?,
                    prior: prior.clone(),
                })
            })
            .collect::<Result<_, GnetError>>()?;
        let batch = Batch::new(&items, k as u32, &self.category.classes)?;
        if self.weights.is_empty() {
            return Err(GnetError::Invalid("G-Net without a member".into()));
        }
        let mut sums = [
            vec![0f32; batch.b * k],
            vec![0f32; batch.b * k],
            vec![0f32; batch.b * k],
        ];
        let share = 1.0 / self.weights.len() as f32;
        for w in &self.weights {
            let (l, s, c) = model::forward(w, &batch, &table)?;
            for (sum, t) in sums.iter_mut().zip([l, s, c]) {
                for (acc, v) in sum.iter_mut().zip(nn::flat(&t)?) {
                    *acc += share * v;
                }
            }
        }
        let [logits, scores, context] = sums;
        Ok(queries
            .iter()
            .zip(
                logits
                    .chunks(k)
                    .zip(scores.chunks(k))
                    .zip(context.chunks(k)),
            )
            .map(|(q, ((l, s), c))| Heard {
                logits: l.to_vec(),
                scores: s.to_vec(),
                context: q.relation.is_some().then(|| c.to_vec()),
            })
            .collect())
    }

    /// Every tensor, named, and the metadata, for the weights file.
    pub fn to_safetensors(
        &self,
        path: &Path,
        extra: BTreeMap<String, String>,
    ) -> Result<(), GnetError> {
        let mut t: Vec<(String, Tensor)> = self
            .weights
            .iter()
            .enumerate()
            .flat_map(|(m, w)| {
                w.named()
                    .into_iter()
                    .map(move |(n, t)| (format!("{}{n}", member_prefix(m)), t.clone()))
            })
            .collect();
        t.push(("gnet.std_mean".into(), nn::vector(&self.standardise.mean)?));
        t.push((
            "gnet.std_scale".into(),
            nn::vector(&self.standardise.scale)?,
        ));
        t.push(("objectness.w".into(), nn::vector(&self.objectness.w)?));
        t.push(("objectness.b".into(), nn::vector(&[self.objectness.b])?));
        t.push((
            "objectness.keep".into(),
            nn::vector(&[self.objectness.keep])?,
        ));
        t.push((
            "objectness.std_mean".into(),
            nn::vector(&self.objectness.standardise.mean)?,
        ));
        t.push((
            "objectness.std_scale".into(),
            nn::vector(&self.objectness.standardise.scale)?,
        ));
        for (n, v) in [
            ("w1", &self.pairs.w1),
            ("b1", &self.pairs.b1),
            ("w2", &self.pairs.w2),
            ("b2", &self.pairs.b2),
        ] {
            t.push((format!("pairs.{n}"), nn::vector(v)?));
        }
        t.push(("category.w".into(), nn::vector(&self.category.w)?));
        t.push(("category.b".into(), nn::vector(&self.category.b)?));
        t.push((
            "category.std_mean".into(),
            nn::vector(&self.category.standardise.mean)?,
        ));
        t.push((
            "category.std_scale".into(),
            nn::vector(&self.category.standardise.scale)?,
        ));
        let mut meta: HashMap<String, String> = extra.into_iter().collect();
        meta.insert(
            "category_classes".into(),
            serde_json::to_string(&self.category.classes).unwrap_or_default(),
        );
        meta.insert("category_region".into(), self.category.region.to_string());
        meta.insert("category_c".into(), self.category.c.to_string());
        if let Some(a) = &self.category.appearance {
            meta.insert(
                "category_appearance".into(),
                serde_json::to_string(a).unwrap_or_default(),
            );
        }
        meta.insert(
            "config".into(),
            serde_json::to_string(&self.config).unwrap_or_default(),
        );
        meta.insert(
            "counts".into(),
            serde_json::to_string(&self.counts).unwrap_or_default(),
        );
        write_tensors(path, t.iter().map(|(n, t)| (n.as_str(), t)), meta)
    }

    pub fn load(path: &Path) -> Result<GNet, GnetError> {
        read_file(path, GNet::from_bytes)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<GNet, GnetError> {
        let t = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?;
        let (_, meta) = safetensors::SafeTensors::read_metadata(bytes)
            .map_err(|e| GnetError::Invalid(e.to_string()))?;
        let meta = meta.metadata().clone().unwrap_or_default();
        let get = |n: &str| -> Result<Vec<f32>, GnetError> {
            nn::flat(
                t.get(n)
                    .ok_or_else(|| GnetError::Invalid(format!("no tensor '{n}'")))?,
            )
        };
        let json = |k: &str| meta.get(k).cloned().unwrap_or_default();
        let config: TrainConfig = serde_json::from_str(&json("config"))
            .map_err(|e| GnetError::Invalid(format!("metadata 'config': {e}")))?;
        if config.members == 0 {
            return Err(GnetError::Invalid(
                "G-Net weights: their config holds no member".into(),
            ));
        }
        let net = GNet {
            // As many members as the config says: a missing tensor names itself.
            weights: (0..config.members)
                .map(|m| Weights::from_tensors(&t, &member_prefix(m)))
                .collect::<Result<_, _>>()?,
            config,
            counts: serde_json::from_str(&json("counts"))
                .map_err(|e| GnetError::Invalid(format!("metadata 'counts': {e}")))?,
            standardise: Standardise {
                mean: get("gnet.std_mean")?,
                scale: get("gnet.std_scale")?,
            },
            objectness: Objectness {
                standardise: Standardise {
                    mean: get("objectness.std_mean")?,
                    scale: get("objectness.std_scale")?,
                },
                w: get("objectness.w")?,
                b: get("objectness.b")?[0],
                keep: get("objectness.keep")?[0],
            },
            pairs: PairModel {
                w1: get("pairs.w1")?,
                b1: get("pairs.b1")?,
                w2: get("pairs.w2")?,
                b2: get("pairs.b2")?,
            },
            category: Category {
                classes: serde_json::from_str(&json("category_classes"))
                    .map_err(|e| GnetError::Invalid(format!("metadata 'category_classes': {e}")))?,
                standardise: Standardise {
                    mean: get("category.std_mean")?,
                    scale: get("category.std_scale")?,
                },
                w: get("category.w")?,
                b: get("category.b")?,
                appearance: match meta.get("category_appearance") {
                    None => None,
                    Some(j) => Some(serde_json::from_str(j).map_err(|e| {
                        GnetError::Invalid(format!("metadata 'category_appearance': {e}"))
                    })?),
                },
                region: meta.get("category_region").is_none_or(|r| r == "true"),
                c: match meta.get("category_c") {
                    None => 1.0,
                    Some(c) => c.parse().map_err(|e| {
                        GnetError::Invalid(format!("metadata 'category_c' {c:?}: {e}"))
                    })?,
                },
            },
        };
        net.category.check()?;
        Ok(net)
    }
}

/// Where member `m`'s tensors are named: the first as a single network's (`gnet.`), the others
/// `gnet.m1.`, `gnet.m2.`, ...
fn member_prefix(m: usize) -> String {
    match m {
        0 => "gnet.".into(),
        m => format!("gnet.m{m}."),
    }
}

/// Photos are split into this many folds for the category evidence G-Net trains on.
const CLASS_FOLDS: usize = 5;

/// The category head's evidence (`Category::log_evidence` over `full`'s classes) for every box of
/// the G-Net table (each scene's labelled boxes, then its proposals), each photo's boxes scored by a
/// head trained without that photo's fold: in-sample probabilities of a head fitted on these very
/// boxes are surer than any it gives a new photo, and G-Net would learn to trust them too much.
/// With a single photo there is nothing to hold out, and `full` scores its own boxes.
pub fn held_out_classes(
    scenes: &[&Scene],
    all: &[&Scene],
    full: &Category,
) -> Result<Vec<Vec<f32>>, GnetError> {
    let mut photos: Vec<&str> = scenes.iter().map(|s| s.name.as_str()).collect();
    photos.sort();
    photos.dedup();
    let fold_of = |name: &str| photos.iter().position(|p| *p == name).unwrap_or(0) % CLASS_FOLDS;
    let folds = photos.len().min(CLASS_FOLDS);
    let mut heads = vec![];
    for f in 0..folds {
        // A composed scene joins the heads that saw none of its photos.
        let train: Vec<&Scene> = all
            .iter()
            .copied()
            .filter(|s| s.built_from().iter().all(|p| fold_of(p) != f))
            .collect();
        heads.push(
            (!train.is_empty())
                .then(|| Category::fit(&train, full.appearance.as_ref(), full.region, full.c))
                .transpose()?,
        );
    }
    let mut rows = vec![];
    for s in scenes {
        let head = heads
            .get(fold_of(&s.name))
            .and_then(Option::as_ref)
            .unwrap_or(full);
        let feats = s.objects.iter().map(|o| &o.feat);
        rows.extend(
            feats
                .chain(s.proposals.iter().map(|p| &p.feat))
                .map(|f| head.log_evidence(f, &full.classes)),
        );
    }
    Ok(rows)
}

/// The boxes' standardised visual vectors, colour shares, COCO scores and category evidence (one
/// row per box), with a zero last row for padding.
fn box_table(
    st: &Standardise,
    boxes: &[&BoxFeatures],
    mut class: Vec<Vec<f32>>,
) -> Result<model::Table, GnetError> {
    let mut vis: Vec<Vec<f32>> = boxes.iter().map(|b| st.apply(&b.visual())).collect();
    let d = st.mean.len();
    if let Some(bad) = vis.iter().find(|v| v.len() != d) {
        return Err(GnetError::Invalid(format!(
            "a box of {} features, the network takes {d}",
            bad.len()
        )));
    }
    vis.push(vec![0.0; d]);
    let mut col: Vec<Vec<f32>> = boxes.iter().map(|b| b.colour.to_vec()).collect();
    col.push(vec![0.0; COLOURS]);
    let mut coco: Vec<Vec<f32>> = boxes.iter().map(|b| model::coco_input(&b.coco)).collect();
    coco.push(vec![0.0; model::COCO_CLASSES]);
    let mut known: Vec<Vec<f32>> = boxes
        .iter()
        .map(|b| vec![model::known_kind_score(&b.coco)])
        .collect();
    known.push(vec![0.0]);
    let classes = class.first().map_or(0, Vec::len);
    if class.len() != boxes.len() || class.iter().any(|r| r.len() != classes) {
        return Err(GnetError::Invalid(format!(
            "category evidence for {} of {} boxes",
            class.len(),
            boxes.len()
        )));
    }
    class.push(vec![0.0; classes]);
    Ok(model::Table {
        visual: nn::matrix(&vis)?,
        colour: nn::matrix(&col)?,
        coco: nn::matrix(&coco)?,
        known: nn::matrix(&known)?,
        class: nn::matrix(&class)?,
    })
}

/// Writes named f32 tensors and `meta` as a safetensors file, by the detector converter's writer:
/// the tensors in the order given and the metadata's keys sorted, so that the same weights give the
/// same bytes (the safetensors crate writes its metadata map in hash order); an error names the file.
pub(crate) fn write_tensors<'a>(
    path: &Path,
    tensors: impl IntoIterator<Item = (&'a str, &'a Tensor)>,
    meta: HashMap<String, String>,
) -> Result<(), GnetError> {
    let named = |e: &dyn std::fmt::Display| GnetError::Invalid(format!("{}: {e}", path.display()));
    let converted = tensors
        .into_iter()
        .map(|(n, t)| {
            let values = t.flatten_all()?.to_vec1::<f32>()?;
            Ok((n.to_string(), t.dims().to_vec(), values))
        })
        .collect::<Result<Vec<_>, candle_core::Error>>()
        .map_err(|e| named(&e))?;
    let meta: BTreeMap<String, String> = meta.into_iter().collect();
    let bytes = invigorate_vision::nanodet::convert::to_safetensors(&converted, &meta)
        .map_err(|e| named(&e))?;
    std::fs::write(path, bytes).map_err(|e| named(&e))
}

/// Reads `path` and builds from its bytes; a missing or bad file is an error naming it.
pub(crate) fn read_file<T>(
    path: &Path,
    from_bytes: impl FnOnce(&[u8]) -> Result<T, GnetError>,
) -> Result<T, GnetError> {
    let named = |e: &dyn std::fmt::Display| GnetError::Invalid(format!("{}: {e}", path.display()));
    let bytes = std::fs::read(path).map_err(|e| named(&e))?;
    from_bytes(&bytes).map_err(|e| named(&e))
}
