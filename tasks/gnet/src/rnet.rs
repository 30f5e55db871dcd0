//! R-Net (VMRN's job, trained here in candle on obr.json): for the ordered pair of objects (a, b),
//! P(a on b), P(a under b), P(neither). It reads the pair's geometry, which of the two the overlap of
//! their boxes looks like (the camera sees the upper object there), and the two boxes' and their
//! union's features pooled from the detector's feature maps. Each pair is scored both ways and
//! averaged, so (a, b) and (b, a) agree by construction: P(a on b) = P(b under a).

use candle_core::{Device, Tensor, D};
use image::RgbImage;
use invigorate_vision::colour;
use invigorate_vision::roi::FeatureMaps;
use serde::{Deserialize, Serialize};

use crate::data::Rel;
use crate::features::Standardise;
use crate::nn::{self, Init, Params};
use crate::pairs::{self, pair_features};
use crate::GnetError;

/// Geometry, then: the boxes overlap; how the overlap looks like each box's part outside it (pooled
/// features' cosine, colour histograms' intersection) for a, then b; a has no part outside, b has none.
pub const CUES: usize = pairs::FEATURES + 7;

/// What R-Net reads of one ordered pair beyond the two boxes' own visual vectors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairInput {
    pub cues: Vec<f32>,
    /// The union box's pooled features.
    pub union: Vec<f32>,
}

/// The colour names of the pixels inside a box (about 2000 samples), as shares.
fn colour_histogram(img: &RgbImage, b: [f64; 4]) -> [f32; colour::NAMES.len()] {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let [x1, y1, x2, y2] = b.map(|v| v.round() as i64);
    let (x1, y1, x2, y2) = (x1.max(0), y1.max(0), x2.min(w), y2.min(h));
    let mut out = [0f32; colour::NAMES.len()];
    if x2 <= x1 || y2 <= y1 {
        return out;
    }
    let step = (((x2 - x1) * (y2 - y1)) as f64 / 2000.0).sqrt().max(1.0) as i64;
    let mut n = 0f32;
    let mut y = y1;
    while y < y2 {
        let mut x = x1;
        while x < x2 {
            out[colour::name_of(img.get_pixel(x as u32, y as u32).0)] += 1.0;
            n += 1.0;
            x += step;
        }
        y += step;
    }
    out.map(|c| c / n.max(1.0))
}

fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    dot / (na * nb).max(1e-6)
}

/// The largest of the four strips of `a` outside `inner` (left, right, above, below), if it holds a
/// tenth of `a` or more.
pub fn outside_part(a: [f64; 4], inner: [f64; 4]) -> Option<[f64; 4]> {
    let strips = [
        [a[0], a[1], inner[0], a[3]],
        [inner[2], a[1], a[2], a[3]],
        [a[0], a[1], a[2], inner[1]],
        [a[0], inner[3], a[2], a[3]],
    ];
    let area = |b: &[f64; 4]| (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0);
    strips
        .into_iter()
        .max_by(|x, y| area(x).total_cmp(&area(y)))
        .filter(|s| area(s) >= 0.1 * area(&a))
}

/// R-Net's inputs for the ordered pairs (a, b) and (b, a), boxes in image pixels. The two orders
/// share the overlap, each box's part outside it and the union, so each is pooled once (the pooling
/// is most of R-Net's time).
pub fn pair_inputs(
    maps: &FeatureMaps,
    img: &RgbImage,
    a: [f64; 4],
    b: [f64; 4],
) -> (PairInput, PairInput) {
    let size = (img.width(), img.height());
    let mut ab = pair_features(a, b, size).to_vec();
    let mut ba = pair_features(b, a, size).to_vec();
    let union = [
        a[0].min(b[0]),
        a[1].min(b[1]),
        a[2].max(b[2]),
        a[3].max(b[3]),
    ];
    match invigorate_vision::stacking::intersection(&a, &b) {
        None => {
            ab.extend([0.0; 7]);
            ba.extend([0.0; 7]);
        }
        Some(i) => {
            let (ri, ci) = (maps.region(i), colour_histogram(img, i));
            let look = |own: [f64; 4]| match outside_part(own, i) {
                Some(rest) => {
                    let c = colour_histogram(img, rest);
                    let col: f32 = ci.iter().zip(&c).map(|(x, y)| x.min(*y)).sum();
                    (cosine(&ri, &maps.region(rest)), col, 0.0)
                }
                None => (1.0, 1.0, 1.0),
            };
            let (fa, ca, na) = look(a);
            let (fb, cb, nb) = look(b);
            ab.extend([1.0, fa, ca, fb, cb, na, nb]);
            ba.extend([1.0, fb, cb, fa, ca, nb, na]);
        }
    }
    let union = maps.region(union);
    (
        PairInput {
            cues: ab,
            union: union.clone(),
        },
        PairInput { cues: ba, union },
    )
}

/// One photo's boxes as R-Net sees them: each box's visual vector, the input of every ordered pair
/// (`pairs[i * n + j]`, None on the diagonal), and the true relations where known.
#[derive(Clone, Debug)]
pub struct PairSet {
    pub boxes: Vec<[f64; 4]>,
    pub visual: Vec<Vec<f32>>,
    pub pairs: Vec<Option<PairInput>>,
    /// `truth[i][j]`: how box i stands to box j.
    pub truth: Vec<Vec<Rel>>,
}

impl PairSet {
    pub fn new(
        maps: &FeatureMaps,
        img: &RgbImage,
        boxes: Vec<[f64; 4]>,
        visual: Vec<Vec<f32>>,
        truth: Vec<Vec<Rel>>,
    ) -> PairSet {
        let n = boxes.len();
        let mut pairs = vec![None; n * n];
        for i in 0..n {
            for j in i + 1..n {
                let (ij, ji) = pair_inputs(maps, img, boxes[i], boxes[j]);
                pairs[i * n + j] = Some(ij);
                pairs[j * n + i] = Some(ji);
            }
        }
        PairSet {
            boxes,
            visual,
            pairs,
            truth,
        }
    }

    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }
}

/// Settings of one R-Net training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RNetConfig {
    pub seed: u64,
    pub epochs: usize,
    pub hidden: usize,
    /// Dimensions each box's visual vector and the union's features are projected to (0: geometry
    /// and overlap cues alone).
    pub project: usize,
    /// Loss weight of a related pair (on or under) against an unrelated one.
    pub related_weight: f32,
    pub lr: f64,
    pub weight_decay: f64,
}

impl Default for RNetConfig {
    fn default() -> Self {
        RNetConfig {
            seed: 1,
            epochs: 400,
            hidden: 16,
            project: 4,
            related_weight: 2.0,
            lr: 0.02,
            weight_decay: 0.01,
        }
    }
}

#[derive(Clone, Debug)]
pub struct RNet {
    pub config: RNetConfig,
    pub std_cues: Standardise,
    pub std_visual: Standardise,
    pub std_union: Standardise,
    /// Tensors by name: `wv [visual, project]`, `wu [union, project]` (absent when project is 0),
    /// `w1 [CUES + 3 project, hidden]`, `b1`, `w2 [hidden, 3]`, `b2`; classes on, under, none.
    pub tensors: Vec<(String, Tensor)>,
}

/// Standardised inputs of a batch of ordered pairs: the cues, and with projection the two boxes'
/// visual vectors and the union's features.
struct Inputs {
    cues: Tensor,
    projected: Option<[Tensor; 3]>,
}

fn class(r: Rel) -> u32 {
    match r {
        Rel::On => 0,
        Rel::Under => 1,
        Rel::None => 2,
    }
}

fn get<'a>(t: &'a [(String, Tensor)], name: &str) -> Result<&'a Tensor, GnetError> {
    t.iter()
        .find(|(n, _)| n == name)
        .map(|(_, t)| t)
        .ok_or_else(|| GnetError::Invalid(format!("R-Net has no tensor '{name}'")))
}

fn forward(t: &[(String, Tensor)], project: usize, x: &Inputs) -> Result<Tensor, GnetError> {
    let h = match (&x.projected, project) {
        (Some([a, b, union]), p) if p > 0 => {
            let (wv, wu) = (get(t, "wv")?, get(t, "wu")?);
            Tensor::cat(
                &[
                    x.cues.clone(),
                    a.matmul(wv)?,
                    b.matmul(wv)?,
                    union.matmul(wu)?,
                ],
                1,
            )?
        }
        _ => x.cues.clone(),
    };
    Ok(h.matmul(get(t, "w1")?)?
        .broadcast_add(get(t, "b1")?)?
        .tanh()?
        .matmul(get(t, "w2")?)?
        .broadcast_add(get(t, "b2")?)?)
}

/// Every ordered pair of `sets` (index of the set, i, j).
fn ordered_pairs(sets: &[&PairSet]) -> Vec<(usize, usize, usize)> {
    let mut out = vec![];
    for (s, set) in sets.iter().enumerate() {
        let n = set.len();
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    out.push((s, i, j));
                }
            }
        }
    }
    out
}

impl RNet {
    fn inputs(
        &self,
        sets: &[&PairSet],
        rows: &[(usize, usize, usize)],
    ) -> Result<Inputs, GnetError> {
        let pair = |&(s, i, j): &(usize, usize, usize)| -> Result<&PairInput, GnetError> {
            let n = sets[s].len();
            sets[s].pairs[i * n + j]
                .as_ref()
                .ok_or_else(|| GnetError::Invalid("a pair of a box with itself".into()))
        };
        let check = |v: &[f32], st: &Standardise, what: &str| {
            if v.len() == st.mean.len() {
                Ok(st.apply(v))
            } else {
                Err(GnetError::Invalid(format!(
                    "{what} of {} values, R-Net takes {}",
                    v.len(),
                    st.mean.len()
                )))
            }
        };
        // Without projection the boxes' and the union's features are not read: not built either.
        let project = self.config.project > 0;
        let mut cues = vec![];
        let (mut a, mut b, mut union) = (vec![], vec![], vec![]);
        for r in rows {
            let p = pair(r)?;
            cues.push(check(&p.cues, &self.std_cues, "pair cues")?);
            if project {
                union.push(check(&p.union, &self.std_union, "union features")?);
                a.push(check(&sets[r.0].visual[r.1], &self.std_visual, "a box")?);
                b.push(check(&sets[r.0].visual[r.2], &self.std_visual, "a box")?);
            }
        }
        Ok(Inputs {
            cues: nn::matrix(&cues)?,
            projected: if project {
                Some([nn::matrix(&a)?, nn::matrix(&b)?, nn::matrix(&union)?])
            } else {
                None
            },
        })
    }

    /// Trained on every ordered pair of `sets` (each with its true relations).
    pub fn train(sets: &[&PairSet], cfg: &RNetConfig) -> Result<RNet, GnetError> {
        let rows = ordered_pairs(sets);
        if rows.is_empty() {
            return Err(GnetError::Invalid(
                "no pairs of labelled objects to train R-Net on (obr.json)".into(),
            ));
        }
        let pair =
            |&(s, i, j): &(usize, usize, usize)| sets[s].pairs[i * sets[s].len() + j].as_ref();
        let cues: Vec<Vec<f32>> = rows
            .iter()
            .filter_map(|r| pair(r).map(|p| p.cues.clone()))
            .collect();
        let unions: Vec<Vec<f32>> = rows
            .iter()
            .filter_map(|r| pair(r).map(|p| p.union.clone()))
            .collect();
        let visual: Vec<Vec<f32>> = sets.iter().flat_map(|s| s.visual.clone()).collect();
        let mut net = RNet {
            config: cfg.clone(),
            std_cues: Standardise::fit(&cues),
            std_visual: Standardise::fit(&visual),
            std_union: Standardise::fit(&unions),
            tensors: vec![],
        };
        let x = net.inputs(sets, &rows)?;
        let ys: Vec<u32> = rows
            .iter()
            .map(|&(s, i, j)| class(sets[s].truth[i][j]))
            .collect();
        let weights: Vec<f32> = ys
            .iter()
            .map(|&y| if y == 2 { 1.0 } else { cfg.related_weight })
            .collect();
        let total: f32 = weights.iter().sum();
        let y = Tensor::from_vec(ys, (rows.len(), 1), &Device::Cpu)?;
        let w = Tensor::from_vec(weights, rows.len(), &Device::Cpu)?;
        let mut rng = nn::rng(cfg.seed);
        let mut p = Params::default();
        let mut t = vec![];
        let input = CUES + 3 * cfg.project;
        if cfg.project > 0 {
            let (dv, du) = (net.std_visual.mean.len(), net.std_union.mean.len());
            let s = |d: usize| (1.0 / d as f32).sqrt();
            t.push((
                "wv".to_string(),
                p.add("wv", &[dv, cfg.project], Init::Uniform(s(dv)), &mut rng)?,
            ));
            t.push((
                "wu".to_string(),
                p.add("wu", &[du, cfg.project], Init::Uniform(s(du)), &mut rng)?,
            ));
        }
        t.push((
            "w1".into(),
            p.add("w1", &[input, cfg.hidden], Init::Uniform(0.3), &mut rng)?,
        ));
        t.push((
            "b1".into(),
            p.add("b1", &[cfg.hidden], Init::Fill(0.0), &mut rng)?,
        ));
        t.push((
            "w2".into(),
            p.add("w2", &[cfg.hidden, 3], Init::Uniform(0.3), &mut rng)?,
        ));
        t.push(("b2".into(), p.add("b2", &[3], Init::Fill(0.0), &mut rng)?));
        nn::fit(&p, cfg.epochs, cfg.lr, cfg.weight_decay, || {
            let logits =
                forward(&t, cfg.project, &x).map_err(|e| candle_core::Error::Msg(e.to_string()))?;
            let nll = candle_nn::ops::log_softmax(&logits, D::Minus1)?
                .gather(&y, 1)?
                .squeeze(1)?
                .neg()?;
            (nll * &w)?.sum_all()? / total as f64
        })?;
        // Detached copies: the trained values, not the training variables.
        net.tensors = t
            .into_iter()
            .map(|(n, v)| Ok((n, v.detach().copy()?)))
            .collect::<Result<_, candle_core::Error>>()?;
        Ok(net)
    }

    /// `[n * n]` rows of `[P(i on j), P(i under j), P(neither)]` for every ordered pair of the set's
    /// boxes (zeros on the diagonal).
    pub fn relations(&self, set: &PairSet) -> Result<Vec<[f32; 3]>, GnetError> {
        let n = set.len();
        let mut out = vec![[0f32; 3]; n * n];
        if n < 2 {
            return Ok(out);
        }
        let rows = ordered_pairs(&[set]);
        let x = self.inputs(&[set], &rows)?;
        let logits = forward(&self.tensors, self.config.project, &x)?;
        let p = nn::flat(&candle_nn::ops::softmax(&logits, D::Minus1)?)?;
        let mut prob = vec![[0f32; 3]; n * n];
        for (k, &(_, i, j)) in rows.iter().enumerate() {
            prob[i * n + j] = [p[3 * k], p[3 * k + 1], p[3 * k + 2]];
        }
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    let (ij, ji) = (prob[i * n + j], prob[j * n + i]);
                    let on = 0.5 * (ij[0] + ji[1]);
                    let under = 0.5 * (ij[1] + ji[0]);
                    out[i * n + j] = [on, under, (1.0 - on - under).max(0.0)];
                }
            }
        }
        Ok(out)
    }
}

/// The most likely relation of a `[on, under, none]` row.
pub fn most_likely(p: [f32; 3]) -> Rel {
    if p[2] >= p[0] && p[2] >= p[1] {
        Rel::None
    } else if p[0] >= p[1] {
        Rel::On
    } else {
        Rel::Under
    }
}

impl RNet {
    /// The weights file: every tensor as `rnet.<name>`, the standardisations, the config and `extra`
    /// (provenance) in the metadata.
    pub fn to_safetensors(
        &self,
        path: &std::path::Path,
        extra: std::collections::BTreeMap<String, String>,
    ) -> Result<(), GnetError> {
        let mut t: Vec<(String, Tensor)> = self
            .tensors
            .iter()
            .map(|(n, t)| (format!("rnet.{n}"), t.clone()))
            .collect();
        for (n, s) in [
            ("cues", &self.std_cues),
            ("visual", &self.std_visual),
            ("union", &self.std_union),
        ] {
            t.push((format!("std.{n}.mean"), nn::vector(&s.mean)?));
            t.push((format!("std.{n}.scale"), nn::vector(&s.scale)?));
        }
        // One metadata entry (a JSON object with sorted keys): safetensors writes a map's entries in
        // hash order, and the file's sha256 must not change from one run to the next.
        let mut entries = extra;
        entries.insert(
            "config".into(),
            serde_json::to_string(&self.config).unwrap_or_default(),
        );
        let meta: std::collections::HashMap<String, String> = [(
            "rnet".to_string(),
            serde_json::to_string(&entries).unwrap_or_default(),
        )]
        .into();
        crate::train::write_tensors(path, t.iter().map(|(n, t)| (n.as_str(), t)), meta)
    }

    pub fn load(path: &std::path::Path) -> Result<RNet, GnetError> {
        crate::train::read_file(path, RNet::from_bytes)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<RNet, GnetError> {
        let t = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?;
        let (_, meta) = safetensors::SafeTensors::read_metadata(bytes)
            .map_err(|e| GnetError::Invalid(e.to_string()))?;
        let meta = meta.metadata().clone().unwrap_or_default();
        let entries: std::collections::BTreeMap<String, String> =
            serde_json::from_str(meta.get("rnet").map_or("", |s| s))
                .map_err(|e| GnetError::Invalid(format!("metadata 'rnet': {e}")))?;
        let config: RNetConfig = serde_json::from_str(entries.get("config").map_or("", |s| s))
            .map_err(|e| GnetError::Invalid(format!("metadata 'config': {e}")))?;
        let vec = |n: &str| -> Result<Vec<f32>, GnetError> {
            nn::flat(
                t.get(n)
                    .ok_or_else(|| GnetError::Invalid(format!("no tensor '{n}'")))?,
            )
        };
        let std = |n: &str| -> Result<Standardise, GnetError> {
            Ok(Standardise {
                mean: vec(&format!("std.{n}.mean"))?,
                scale: vec(&format!("std.{n}.scale"))?,
            })
        };
        let mut names = vec!["w1", "b1", "w2", "b2"];
        if config.project > 0 {
            names.extend(["wv", "wu"]);
        }
        let tensors = names
            .into_iter()
            .map(|n| {
                t.get(&format!("rnet.{n}"))
                    .cloned()
                    .map(|v| (n.to_string(), v))
                    .ok_or_else(|| GnetError::Invalid(format!("no tensor 'rnet.{n}'")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let net = RNet {
            std_cues: std("cues")?,
            std_visual: std("visual")?,
            std_union: std("union")?,
            tensors,
            config,
        };
        let dims = |n: &str| get(&net.tensors, n).map(|t| t.dims().to_vec());
        let want_in = CUES + 3 * net.config.project;
        if net.std_cues.mean.len() != CUES || dims("w1")? != [want_in, net.config.hidden] {
            return Err(GnetError::Invalid(format!(
                "R-Net weights for {} pair cues and a [{want_in}, {}] first layer expected, found {} and {:?}",
                CUES,
                net.config.hidden,
                net.std_cues.mean.len(),
                dims("w1")?
            )));
        }
        Ok(net)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;
    use invigorate_vision::nanodet::preprocess::Letterbox;
    use invigorate_vision::roi::FeatureMap;
    use rand::{Rng, SeedableRng};

    /// Feature maps that hold the image's colour at each cell centre (stride 8 and 16): pooled
    /// features then tell colours apart the way the detector's tell objects apart.
    fn colour_maps(img: &RgbImage) -> FeatureMaps {
        let level = |stride: usize| {
            let (w, h) = (
                img.width() as usize / stride,
                img.height() as usize / stride,
            );
            let mut data = vec![];
            for y in 0..h {
                for x in 0..w {
                    let p = img.get_pixel(
                        (x * stride + stride / 2) as u32,
                        (y * stride + stride / 2) as u32,
                    );
                    data.extend(p.0.map(|v| v as f32 / 255.0));
                }
            }
            FeatureMap::new(stride, h, w, 3, data).unwrap()
        };
        FeatureMaps {
            levels: vec![level(8), level(16)],
            letterbox: Letterbox {
                scale: 1.0,
                tx: 0.0,
                ty: 0.0,
                image_w: img.width(),
                image_h: img.height(),
                input_w: img.width() as usize,
                input_h: img.height() as usize,
            },
        }
    }

    fn paint(img: &mut RgbImage, b: [f64; 4], c: [u8; 3]) {
        for y in b[1] as u32..b[3] as u32 {
            for x in b[0] as u32..b[2] as u32 {
                img.put_pixel(x, y, Rgb(c));
            }
        }
    }

    /// Two boxes of random size and colour overlapping by chance, painted bottom first: the box
    /// painted last lies on the other when they overlap. Which is painted last is a coin toss, so
    /// the boxes' geometry alone cannot tell.
    fn scene(rng: &mut rand_chacha::ChaCha8Rng) -> PairSet {
        let mut img = RgbImage::from_pixel(320, 240, Rgb([200, 200, 200]));
        let mut boxes = vec![];
        for _ in 0..2 {
            let (w, h) = (rng.gen_range(50.0..110.0), rng.gen_range(50.0..110.0));
            let (x, y) = (rng.gen_range(20.0..190.0), rng.gen_range(20.0..125.0));
            boxes.push([
                f64::floor(x),
                f64::floor(y),
                f64::floor(x + w),
                f64::floor(y + h),
            ]);
        }
        let colours = [
            [220u8, 30, 30],
            [30, 30, 220],
            [30, 180, 30],
            [240, 200, 20],
        ];
        let (ca, cb) = (rng.gen_range(0..4), rng.gen_range(0..4));
        let cb = if cb == ca { (ca + 1) % 4 } else { cb };
        let top = rng.gen_range(0..2);
        paint(
            &mut img,
            boxes[1 - top],
            colours[if top == 0 { cb } else { ca }],
        );
        paint(
            &mut img,
            boxes[top],
            colours[if top == 0 { ca } else { cb }],
        );
        let overlap = invigorate_vision::stacking::intersection(&boxes[0], &boxes[1]).is_some();
        let mut truth = vec![vec![Rel::None; 2]; 2];
        if overlap {
            truth[top][1 - top] = Rel::On;
            truth[1 - top][top] = Rel::Under;
        }
        let maps = colour_maps(&img);
        let visual = boxes.iter().map(|&b| maps.region(b)).collect();
        PairSet::new(&maps, &img, boxes, visual, truth)
    }

    #[test]
    fn learns_that_the_overlap_shows_the_upper_object_and_both_orders_agree() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let train: Vec<PairSet> = (0..120).map(|_| scene(&mut rng)).collect();
        let test: Vec<PairSet> = (0..100).map(|_| scene(&mut rng)).collect();
        let cfg = RNetConfig {
            project: 0,
            ..Default::default()
        };
        let net = RNet::train(&train.iter().collect::<Vec<_>>(), &cfg).unwrap();
        let (mut right, mut stacked, mut stacked_right) = (0, 0, 0);
        for s in &test {
            let r = net.relations(s).unwrap();
            // P(0 on 1) is P(1 under 0), and each row sums to 1.
            assert!((r[1][0] - r[2][1]).abs() < 1e-6 && (r[1][1] - r[2][0]).abs() < 1e-6);
            assert!((r[1].iter().sum::<f32>() - 1.0).abs() < 1e-5);
            assert_eq!(r[0], [0.0; 3]);
            let ok = most_likely(r[1]) == s.truth[0][1];
            right += usize::from(ok);
            if s.truth[0][1] != Rel::None {
                stacked += 1;
                stacked_right += usize::from(ok);
            }
        }
        // The coin toss of which lies on top is read from the overlap's look: far above the 50%
        // that geometry alone allows on the stacked pairs.
        assert!(stacked >= 30, "{stacked} stacked test pairs");
        assert!(
            stacked_right as f64 >= 0.85 * stacked as f64,
            "{stacked_right} of {stacked} stacked pairs"
        );
        assert!(
            right as f64 >= 0.85 * test.len() as f64,
            "{right} of {}",
            test.len()
        );
    }

    #[test]
    fn degenerate_boxes_and_tiny_scenes_give_finite_scores_not_errors() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let train: Vec<PairSet> = (0..30).map(|_| scene(&mut rng)).collect();
        let net = RNet::train(
            &train.iter().collect::<Vec<_>>(),
            &RNetConfig {
                epochs: 50,
                ..Default::default()
            },
        )
        .unwrap();
        let img = RgbImage::from_pixel(320, 240, Rgb([90, 90, 90]));
        let maps = colour_maps(&img);
        // Outside the image, zero area, and a box inside another.
        let boxes = vec![
            [-200.0, -100.0, -50.0, -20.0],
            [100.0, 100.0, 100.0, 100.0],
            [400.0, 10.0, 500.0, 90.0],
            [10.0, 10.0, 200.0, 200.0],
            [50.0, 50.0, 60.0, 60.0],
        ];
        let visual = boxes.iter().map(|&b| maps.region(b)).collect();
        let set = PairSet::new(&maps, &img, boxes, visual, vec![vec![Rel::None; 5]; 5]);
        let r = net.relations(&set).unwrap();
        assert_eq!(r.len(), 25);
        assert!(r
            .iter()
            .flatten()
            .all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
        // One object: nothing to relate; none: nothing at all.
        let one = PairSet::new(
            &maps,
            &img,
            vec![[10.0, 10.0, 50.0, 50.0]],
            vec![maps.region([10.0, 10.0, 50.0, 50.0])],
            vec![vec![Rel::None]],
        );
        assert_eq!(net.relations(&one).unwrap(), vec![[0.0; 3]]);
        let none = PairSet::new(&maps, &img, vec![], vec![], vec![]);
        assert!(net.relations(&none).unwrap().is_empty());
        // Features of the wrong length are refused by name.
        let mut bad = set.clone();
        bad.visual[0].pop();
        let e = net.relations(&bad).unwrap_err().to_string();
        assert!(e.contains("a box of 11 values, R-Net takes 12"), "{e}");
    }

    #[test]
    fn weights_file_round_trip_and_a_wrong_one_is_refused() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let train: Vec<PairSet> = (0..20).map(|_| scene(&mut rng)).collect();
        let net = RNet::train(
            &train.iter().collect::<Vec<_>>(),
            &RNetConfig {
                epochs: 30,
                ..Default::default()
            },
        )
        .unwrap();
        let dir = std::env::temp_dir().join(format!("rnet-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rnet.safetensors");
        net.to_safetensors(&path, Default::default()).unwrap();
        let back = RNet::load(&path).unwrap();
        assert_eq!(back.config, net.config);
        assert_eq!(
            net.relations(&train[0]).unwrap(),
            back.relations(&train[0]).unwrap()
        );
        std::fs::write(&path, b"not weights").unwrap();
        assert!(RNet::load(&path)
            .unwrap_err()
            .to_string()
            .contains("rnet.safetensors"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_overlap_reads_like_the_box_painted_over_it_in_either_order() {
        // A red box painted over a blue one: the overlap's colours are all the red box's outside part's
        // and none of the blue one's.
        let mut img = RgbImage::from_pixel(320, 240, Rgb([200, 200, 200]));
        let (blue, red) = ([40.0, 40.0, 160.0, 140.0], [120.0, 100.0, 260.0, 200.0]);
        paint(&mut img, blue, [30, 30, 220]);
        paint(&mut img, red, [220, 30, 30]);
        let maps = colour_maps(&img);
        let (rb, br) = pair_inputs(&maps, &img, red, blue);
        let g = pairs::FEATURES;
        // Overlaps; red's colours match, blue's do not; both have a part outside the overlap.
        assert_eq!(rb.cues[g], 1.0);
        assert!((rb.cues[g + 2] - 1.0).abs() < 1e-6, "{:?}", rb.cues);
        assert!(rb.cues[g + 4].abs() < 1e-6, "{:?}", rb.cues);
        assert_eq!(&rb.cues[g + 5..], &[0.0, 0.0]);
        assert!(rb.cues[g + 1] > rb.cues[g + 3] + 0.5, "{:?}", rb.cues);
        // The other order is the same pair seen from blue: its cues swapped, computed from scratch.
        let (br2, rb2) = pair_inputs(&maps, &img, blue, red);
        assert_eq!((&br, &rb), (&br2, &rb2));
        assert_eq!(&br.cues[..g], &pair_features(blue, red, (320, 240))[..]);
        assert!(br.cues[g + 4] > 0.99 && br.cues[g + 2] < 1e-6);
        // Apart: no overlap cues at all.
        let (x, _) = pair_inputs(&maps, &img, [0.0, 0.0, 20.0, 20.0], red);
        assert_eq!(&x.cues[g..], &[0.0; 7]);
    }

    #[test]
    fn the_part_outside_an_overlap_is_the_largest_strip() {
        // a spans x 0..100; the overlap takes x 70..100: the left strip (70 wide) is the rest.
        assert_eq!(
            outside_part([0.0, 0.0, 100.0, 50.0], [70.0, 0.0, 100.0, 50.0]),
            Some([0.0, 0.0, 70.0, 50.0])
        );
        // Covered but for a sliver under a tenth of the box: no part outside.
        assert_eq!(
            outside_part([0.0, 0.0, 100.0, 50.0], [5.0, 0.0, 100.0, 50.0]),
            None
        );
    }
}
