//! G-Net: MAttNet's three modules over a set of candidates, in candle.
//! - subject: cosine between a projection of the box's features and a projection of the noun's word
//!   vector (so a noun never trained on still lands near the ones it resembles), plus the said colours
//!   against the box's colour shares through a learned colour-word x pixel-colour matrix, plus the
//!   detector's own word for the kind (the log of its score for the COCO classes the noun names, or
//!   for a known non-COCO noun how unsure it is that the box is any COCO object), which holds on
//!   photos the network never saw where the learned projection of 20 photos does not, plus the
//!   category head's log-probability of the labelled class the noun names (a shrunk LDA over the
//!   same features, which tells the kind better than the projection learned with everything else);
//! - location: the asked place (left, right, middle, front, back, top) among objects of the same kind,
//!   "same kind" being the subject module's own distribution over the candidates;
//! - relation: the context phrase grounded by the subject module, and how well "i <relation> j" holds
//!   for each context j (the pair model for on/under, box geometry for left of/right of/near).
//!
//! The logits are the modules' sum scaled by the query's confidence, less a learned weight on how much
//! each candidate lies inside a larger one of the asked kind (the detector proposes parts beside the
//! whole); the score of a candidate is a
//! calibrated sigmoid of its logit, in [0, 1]. Every operation is symmetric in the candidates, so the
//! scores do not depend on their order.

use candle_core::{Device, Tensor, D};

use crate::features::COLOURS;
use crate::nn::{self, Init, Params};
use crate::query::{noun_input, Geometry, PhraseQuery, Query};
use crate::words::DIM;
use crate::GnetError;

pub const EMBED: usize = 32;
pub const COCO_CLASSES: usize = 80;

/// The network's parameters.
#[derive(Clone)]
pub struct Weights {
    pub wv: Tensor,
    pub wn: Tensor,
    pub kappa: Tensor,
    pub colour: Tensor,
    pub w_rel: Tensor,
    pub w_loc: Tensor,
    pub a: Tensor,
    pub b: Tensor,
    pub w_prior: Tensor,
    pub w_kind: Tensor,
    pub w_other: Tensor,
    pub w_part: Tensor,
    pub w_class: Tensor,
}

pub const NAMES: [&str; 13] = [
    "wv", "wn", "kappa", "colour", "w_rel", "w_loc", "a", "b", "w_prior", "w_kind", "w_other",
    "w_part", "w_class",
];

impl Weights {
    pub fn init(
        params: &mut Params,
        visual: usize,
        rng: &mut rand_chacha::ChaCha8Rng,
    ) -> Result<Weights, GnetError> {
        let s = |d: usize| Init::Uniform((3.0 / d as f32).sqrt());
        Ok(Weights {
            wv: params.add("wv", &[visual, EMBED], s(visual), rng)?,
            wn: params.add("wn", &[DIM, EMBED], s(DIM), rng)?,
            kappa: params.add("kappa", &[1], Init::Fill(5.0), rng)?,
            colour: params.add("colour", &[COLOURS, COLOURS], Init::Identity(4.0), rng)?,
            w_rel: params.add("w_rel", &[1], Init::Fill(1.0), rng)?,
            w_loc: params.add("w_loc", &[1], Init::Fill(2.0), rng)?,
            a: params.add("a", &[1], Init::Fill(1.0), rng)?,
            b: params.add("b", &[1], Init::Fill(-1.0), rng)?,
            w_prior: params.add("w_prior", &[1], Init::Fill(0.5), rng)?,
            w_kind: params.add("w_kind", &[1], Init::Fill(1.0), rng)?,
            w_other: params.add("w_other", &[1], Init::Fill(1.0), rng)?,
            w_part: params.add("w_part", &[1], Init::Fill(1.0), rng)?,
            w_class: params.add("w_class", &[1], Init::Fill(0.5), rng)?,
        })
    }

    pub fn from_tensors(
        t: &std::collections::HashMap<String, Tensor>,
        prefix: &str,
    ) -> Result<Weights, GnetError> {
        let g = |n: &str| {
            t.get(&format!("{prefix}{n}"))
                .cloned()
                .ok_or_else(|| GnetError::Invalid(format!("G-Net weights lack '{prefix}{n}'")))
        };
        Ok(Weights {
            wv: g("wv")?,
            wn: g("wn")?,
            kappa: g("kappa")?,
            colour: g("colour")?,
            w_rel: g("w_rel")?,
            w_loc: g("w_loc")?,
            a: g("a")?,
            b: g("b")?,
            w_prior: g("w_prior")?,
            w_kind: g("w_kind")?,
            w_other: g("w_other")?,
            w_part: g("w_part")?,
            w_class: g("w_class")?,
        })
    }

    pub fn named(&self) -> Vec<(&'static str, &Tensor)> {
        let v = [
            &self.wv,
            &self.wn,
            &self.kappa,
            &self.colour,
            &self.w_rel,
            &self.w_loc,
            &self.a,
            &self.b,
            &self.w_prior,
            &self.w_kind,
            &self.w_other,
            &self.w_part,
            &self.w_class,
        ];
        NAMES.iter().copied().zip(v).collect()
    }
}

/// Queries over candidate sets, padded to the largest set. Candidates index a table of boxes (their
/// standardised visual vectors and colour shares); padding points at an all-zero row.
pub struct Batch {
    pub b: usize,
    pub k: usize,
    pub index: Tensor,
    pub mask: Tensor,
    pub noun: Tensor,
    pub has_noun: Tensor,
    pub colours: Tensor,
    /// The COCO classes the noun names `[B, 80]`, and whether it is a known non-COCO kind `[B, 1]`.
    pub coco: Tensor,
    pub other_kind: Tensor,
    /// The category head's class the noun names, one-hot `[B, classes]` (zeros for none).
    pub class: Tensor,
    pub ctx_noun: Tensor,
    pub ctx_has_noun: Tensor,
    pub ctx_colours: Tensor,
    pub ctx_coco: Tensor,
    pub ctx_other_kind: Tensor,
    pub ctx_class: Tensor,
    pub has_rel: Tensor,
    pub relation: Tensor,
    pub place: Tensor,
    pub part: Tensor,
    pub place_mode: Tensor,
    pub confidence: Tensor,
    /// Each candidate's objectness log-odds.
    pub prior: Tensor,
}

/// One query over candidates `rows` of the box table, with its geometry.
pub struct Item<'a> {
    pub query: &'a Query,
    pub rows: Vec<u32>,
    pub geometry: Geometry,
    /// The objectness log-odds of each candidate (`Objectness::prior`).
    pub prior: Vec<f32>,
}

/// One-hot over `classes` of the kind a phrase names (zeros where none is among them).
fn class_input(p: &PhraseQuery, classes: &[String]) -> Vec<f32> {
    classes
        .iter()
        .map(|c| f32::from(p.kind.as_deref() == Some(c.as_str())))
        .collect()
}

impl Batch {
    /// `pad_row`: the table's zero row; `classes`: the category head's, in the table's order.
    pub fn new(items: &[Item], pad_row: u32, classes: &[String]) -> Result<Batch, GnetError> {
        let b = items.len();
        let k = items.iter().map(|i| i.rows.len()).max().unwrap_or(0).max(1);
        let dev = &Device::Cpu;
        let mut index = vec![pad_row; b * k];
        let mut mask = vec![0f32; b * k];
        let mut prior = vec![0f32; b * k];
        let (mut noun, mut has_noun, mut colours) = (vec![], vec![], vec![]);
        let (mut coco, mut other, mut class, mut ctx_class) = (vec![], vec![], vec![], vec![]);
        let (mut ctx_noun, mut ctx_has, mut ctx_col, mut has_rel) =
            (vec![], vec![], vec![], vec![]);
        let (mut ctx_coco, mut ctx_other) = (vec![], vec![]);
        let mut relation = vec![0f32; b * k * k];
        let mut place = vec![0f32; b * k * k];
        let mut part = vec![0f32; b * k * k];
        let (mut place_mode, mut confidence) = (vec![], vec![]);
        for (bi, it) in items.iter().enumerate() {
            let n = it.rows.len();
            for (c, &r) in it.rows.iter().enumerate() {
                index[bi * k + c] = r;
                mask[bi * k + c] = 1.0;
                prior[bi * k + c] = it.prior.get(c).copied().unwrap_or(0.0);
            }
            for i in 0..n {
                for j in 0..n {
                    relation[(bi * k + i) * k + j] = it.geometry.relation[i * n + j];
                    place[(bi * k + i) * k + j] = it.geometry.place[i * n + j];
                    part[(bi * k + i) * k + j] = it.geometry.part[i * n + j];
                }
            }
            let (v, h) = noun_input(&it.query.subject);
            noun.extend(v);
            has_noun.push(h);
            colours.extend(it.query.subject.colours);
            coco.extend(coco_input(&it.query.subject.coco));
            other.push(it.query.subject.other_kind);
            class.extend(class_input(&it.query.subject, classes));
            match &it.query.relation {
                Some((_, p)) => {
                    let (v, h) = noun_input(p);
                    ctx_noun.extend(v);
                    ctx_has.push(h);
                    ctx_col.extend(p.colours);
                    ctx_coco.extend(coco_input(&p.coco));
                    ctx_other.push(p.other_kind);
                    ctx_class.extend(class_input(p, classes));
                    has_rel.push(1.0);
                }
                None => {
                    ctx_noun.extend([0.0; DIM]);
                    ctx_has.push(0.0);
                    ctx_col.extend([0.0; COLOURS]);
                    ctx_coco.extend([0.0; COCO_CLASSES]);
                    ctx_other.push(0.0);
                    ctx_class.extend(vec![0.0; classes.len()]);
                    has_rel.push(0.0);
                }
            }
            place_mode.extend(it.geometry.place_mode);
            confidence.push(it.query.confidence);
        }
        let t = |v: Vec<f32>, s: &[usize]| Tensor::from_vec(v, s, dev);
        Ok(Batch {
            b,
            k,
            index: Tensor::from_vec(index, b * k, dev)?,
            mask: t(mask, &[b, k])?,
            noun: t(noun, &[b, DIM])?,
            has_noun: t(has_noun, &[b, 1])?,
            colours: t(colours, &[b, COLOURS])?,
            coco: t(coco, &[b, COCO_CLASSES])?,
            other_kind: t(other, &[b, 1])?,
            class: t(class, &[b, classes.len()])?,
            ctx_noun: t(ctx_noun, &[b, DIM])?,
            ctx_has_noun: t(ctx_has, &[b, 1])?,
            ctx_colours: t(ctx_col, &[b, COLOURS])?,
            ctx_coco: t(ctx_coco, &[b, COCO_CLASSES])?,
            ctx_other_kind: t(ctx_other, &[b, 1])?,
            ctx_class: t(ctx_class, &[b, classes.len()])?,
            has_rel: t(has_rel, &[b, 1])?,
            relation: t(relation, &[b, k, k])?,
            place: t(place, &[b, k, k])?,
            part: t(part, &[b, k, k])?,
            place_mode: t(place_mode, &[b, 2])?,
            confidence: t(confidence, &[b, 1])?,
            prior: t(prior, &[b, k])?,
        })
    }
}

fn normalise(x: &Tensor) -> candle_core::Result<Tensor> {
    let n = (x.sqr()?.sum_keepdim(D::Minus1)? + 1e-8)?.sqrt()?;
    x.broadcast_div(&n)
}

fn masked_softmax(logits: &Tensor, mask: &Tensor) -> candle_core::Result<Tensor> {
    nn::masked_log_softmax(logits, mask)?.exp()? * mask
}

/// The boxes a batch indexes, each with a zero last row for padding.
pub struct Table {
    /// `[rows, dims]` standardised visual vectors.
    pub visual: Tensor,
    /// `[rows, 11]` colour shares.
    pub colour: Tensor,
    /// `[rows, 80]` the detector's COCO scores.
    pub coco: Tensor,
    /// `[rows, 1]` the detector's best score over the vocabulary's COCO kinds (`known_kind_score`).
    pub known: Tensor,
    /// `[rows, classes]` log(P(class) + 0.02) by the category head, held out from the head's
    /// training for the boxes G-Net trains on (`train::held_out_classes`).
    pub class: Tensor,
}

/// A box's COCO scores padded or cut to the 80 classes.
pub fn coco_input(v: &[f32]) -> Vec<f32> {
    (0..COCO_CLASSES)
        .map(|i| v.get(i).copied().unwrap_or(0.0))
        .collect()
}

/// The detector's best score over the COCO classes the vocabulary names a kind by, books left out
/// (`vocabulary::coco_kinds_not_books`): how sure it is that the box holds some known COCO object.
pub fn known_kind_score(coco: &[f32]) -> f32 {
    use invigorate_vision::nanodet::labels::COCO;
    // Their indices in the detector's output, looked up once (this runs for every box of a frame).
    static KNOWN: std::sync::OnceLock<Vec<usize>> = std::sync::OnceLock::new();
    KNOWN
        .get_or_init(|| {
            invigorate_language::vocabulary::coco_kinds_not_books()
                .filter_map(|k| COCO.iter().position(|c| *c == k))
                .collect()
        })
        .iter()
        .filter_map(|&i| coco.get(i).copied())
        .fold(0.0, f32::max)
}

/// Logits `[B, K]`, scores `[B, K]` (padding: logit -1e4 after masking in the loss, score 0) and
/// the context phrase's grounding `[B, K]` (a distribution over the candidates; meaningful only
/// for a query with a relation).
pub fn forward(
    w: &Weights,
    x: &Batch,
    table: &Table,
) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
    let (b, k) = (x.b, x.k);
    let e = normalise(&table.visual.matmul(&w.wv)?)?
        .index_select(&x.index, 0)?
        .reshape((b, k, EMBED))?;
    let col = table
        .colour
        .index_select(&x.index, 0)?
        .reshape((b, k, COLOURS))?;
    let coco = table
        .coco
        .index_select(&x.index, 0)?
        .reshape((b, k, COCO_CLASSES))?;
    // log(1.02 - how sure the detector is it is a known COCO object), for the non-COCO kinds.
    let not_known = (1.02
        - table
            .known
            .index_select(&x.index, 0)?
            .reshape((b, k))?
            .clamp(0.0, 1.0)?)?
    .log()?;
    let classes = table.class.dim(1)?;
    let class_logp = table
        .class
        .index_select(&x.index, 0)?
        .reshape((b, k, classes))?;
    let subject = |noun: &Tensor,
                   has: &Tensor,
                   said: &Tensor,
                   named: &Tensor,
                   other: &Tensor,
                   class: &Tensor|
     -> candle_core::Result<Tensor> {
        let u = normalise(&noun.matmul(&w.wn)?)?.unsqueeze(1)?;
        let cat = e
            .broadcast_mul(&u)?
            .sum(2)?
            .broadcast_mul(&w.kappa)?
            .broadcast_mul(has)?;
        let wanted = said.matmul(&w.colour)?.unsqueeze(1)?;
        // The detector's word for the kind: log of its score for the named COCO classes.
        let has_coco = named.sum_keepdim(1)?.clamp(0.0, 1.0)?;
        let kind = ((coco
            .broadcast_mul(&named.unsqueeze(1)?)?
            .sum(2)?
            .clamp(0.0, 1.0)?
            + 0.02)?
            .log()?
            .broadcast_mul(&has_coco)?
            .broadcast_mul(&w.w_kind)?
            + not_known.broadcast_mul(other)?.broadcast_mul(&w.w_other)?)?;
        // The category head's word for the kind, where the noun is one of its classes.
        let by_class = class_logp
            .broadcast_mul(&class.unsqueeze(1)?)?
            .sum(2)?
            .broadcast_mul(&w.w_class)?;
        ((cat + col.broadcast_mul(&wanted)?.sum(2)?)? + kind)? + by_class
    };
    let subj = subject(
        &x.noun,
        &x.has_noun,
        &x.colours,
        &x.coco,
        &x.other_kind,
        &x.class,
    )?;
    let ctx = subject(
        &x.ctx_noun,
        &x.ctx_has_noun,
        &x.ctx_colours,
        &x.ctx_coco,
        &x.ctx_other_kind,
        &x.ctx_class,
    )?;
    let q = masked_softmax(&ctx, &x.mask)?;
    let held = x.relation.matmul(&q.unsqueeze(2)?)?.squeeze(2)?;
    let rel = (held + 0.01)?
        .log()?
        .broadcast_mul(&x.has_rel)?
        .broadcast_mul(&w.w_rel)?;
    // Same kind: the subject module's distribution, as a fixed weighting (MAttNet uses the detector's
    // category; 43% of these objects have none).
    let same = masked_softmax(&subj, &x.mask)?.detach();
    let others = (same.sum_keepdim(1)?.broadcast_sub(&same)? + 1e-6)?;
    let g = (x.place.matmul(&same.unsqueeze(2)?)?.squeeze(2)? / others)?;
    let by_rank = g.broadcast_mul(&x.place_mode.narrow(1, 0, 1)?)?;
    let middle = (1.0 - (g.abs()? * 2.0)?)?.broadcast_mul(&x.place_mode.narrow(1, 1, 1)?)?;
    let loc = (by_rank + middle)?.broadcast_mul(&w.w_loc)?;
    // What was said, scaled by how sure the parse is, plus how likely each candidate is an object at all.
    let said = ((subj + rel)? + loc)?.broadcast_mul(&x.confidence)?;
    // A candidate lying inside a larger one of the kind asked for is likely a part of it.
    let partness = x.part.matmul(&same.unsqueeze(2)?)?.squeeze(2)?;
    let logits =
        ((said + x.prior.broadcast_mul(&w.w_prior)?)? - partness.broadcast_mul(&w.w_part)?)?;
    let score =
        candle_nn::ops::sigmoid(&logits.broadcast_mul(&w.a)?.broadcast_add(&w.b)?)? * &x.mask;
    Ok((logits, score?, q))
}

/// The training loss: cross-entropy of the positive set against all candidates (MAttNet's ranking,
/// several right answers allowed), plus half the binary cross-entropy of the scores (calibration).
pub fn loss(
    logits: &Tensor,
    score: &Tensor,
    mask: &Tensor,
    positive: &Tensor,
) -> candle_core::Result<Tensor> {
    let lse = |m: &Tensor| (logits + ((m - 1.0)? * 1e4)?)?.log_sum_exp(D::Minus1);
    // -log sum over the positives of softmax(logits).
    let ce = (lse(mask)? - lse(&(positive * mask)?)?)?.mean_all()?;
    let s = score.clamp(1e-5, 1.0 - 1e-5)?;
    let bce = ((positive * s.log()?)? + ((1.0 - positive)? * (1.0 - &s)?.log()?)?)?.neg()?;
    let n = mask.sum_all()?;
    let bce = ((bce * mask)?.sum_all()? / n)?;
    ce + (bce * 0.5)?
}
