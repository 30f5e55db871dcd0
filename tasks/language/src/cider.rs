//! CIDEr-D (Vedantam, Zitnick and Parikh 2015, as the COCO caption evaluation computes it): for each
//! candidate sentence, the tf-idf weighted n-gram vectors (n = 1..4) of it and of each of its
//! references, the candidate's counts clipped to the reference's, cosine per n, a Gaussian penalty on
//! the length difference (sigma 6), averaged over n and references, times 10. The document frequency
//! of an n-gram is the number of items whose references contain it, over the whole corpus scored.
//!
//! Sentences are split on whitespace, as the reference implementation does after its tokenizer;
//! `tokenize` lowercases and drops punctuation first. Like the reference, the length compared is the
//! sentence's number of bigrams.

use std::collections::{HashMap, HashSet};

pub const N: usize = 4;
pub const SIGMA: f64 = 6.0;

type Ngram = Vec<String>;

fn counts(sentence: &str) -> HashMap<Ngram, f64> {
    let words: Vec<String> = sentence.split_whitespace().map(str::to_string).collect();
    let mut out = HashMap::new();
    for k in 1..=N {
        for w in words.windows(k) {
            *out.entry(w.to_vec()).or_insert(0.0) += 1.0;
        }
    }
    out
}

/// Lowercase words with the punctuation gone ("The cup, please." -> "the cup please").
pub fn tokenize(text: &str) -> String {
    text.to_lowercase()
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '\'' {
                c
            } else {
                ' '
            }
        })
        .collect::<String>()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

struct Vector {
    weights: [HashMap<Ngram, f64>; N],
    norm: [f64; N],
    length: f64,
}

fn vector(c: &HashMap<Ngram, f64>, df: &HashMap<Ngram, f64>, log_items: f64) -> Vector {
    let mut weights: [HashMap<Ngram, f64>; N] = Default::default();
    let mut norm = [0.0; N];
    let mut length = 0.0;
    for (g, &tf) in c {
        let n = g.len() - 1;
        let idf = log_items - df.get(g).copied().unwrap_or(0.0).max(1.0).ln();
        let w = tf * idf;
        weights[n].insert(g.clone(), w);
        norm[n] += w * w;
        if n == 1 {
            length += tf;
        }
    }
    Vector {
        weights,
        norm: norm.map(f64::sqrt),
        length,
    }
}

fn similarity(hyp: &Vector, reference: &Vector) -> f64 {
    let delta = hyp.length - reference.length;
    let penalty = (-(delta * delta) / (2.0 * SIGMA * SIGMA)).exp();
    let mut total = 0.0;
    for n in 0..N {
        let mut v = 0.0;
        for (g, &w) in &hyp.weights[n] {
            let r = reference.weights[n].get(g).copied().unwrap_or(0.0);
            v += w.min(r) * r;
        }
        if hyp.norm[n] != 0.0 && reference.norm[n] != 0.0 {
            v /= hyp.norm[n] * reference.norm[n];
        }
        total += v * penalty;
    }
    total / N as f64
}

/// CIDEr-D of each `(candidate, references)` item, over the corpus of all of them; and their mean.
/// Every item needs at least one reference.
pub fn cider_d(items: &[(String, Vec<String>)]) -> Result<(f64, Vec<f64>), String> {
    if let Some(k) = items.iter().position(|(_, r)| r.is_empty()) {
        return Err(format!("CIDEr-D: item {k} has no reference"));
    }
    let refs: Vec<Vec<HashMap<Ngram, f64>>> = items
        .iter()
        .map(|(_, r)| r.iter().map(|s| counts(s)).collect())
        .collect();
    let mut df: HashMap<Ngram, f64> = HashMap::new();
    for r in &refs {
        let grams: HashSet<&Ngram> = r.iter().flat_map(|c| c.keys()).collect();
        for g in grams {
            *df.entry(g.clone()).or_insert(0.0) += 1.0;
        }
    }
    let log_items = (items.len() as f64).ln();
    let scores: Vec<f64> = items
        .iter()
        .zip(&refs)
        .map(|((hyp, _), r)| {
            let h = vector(&counts(hyp), &df, log_items);
            let sum: f64 = r
                .iter()
                .map(|c| similarity(&h, &vector(c, &df, log_items)))
                .sum();
            10.0 * sum / r.len() as f64
        })
        .collect();
    let mean = scores.iter().sum::<f64>() / scores.len().max(1) as f64;
    Ok((mean, scores))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokenize_lowercases_and_drops_punctuation() {
        assert_eq!(tokenize("The Cup, please."), "the cup please");
        assert_eq!(tokenize("  the  box's   lid!"), "the box's lid");
    }

    #[test]
    fn a_candidate_equal_to_its_only_reference_scores_ten_when_its_ngrams_are_rare() {
        // Two items, disjoint vocabularies: every n-gram has df 1, idf ln 2; the identical candidate
        // has cosine 1 at every n and no length penalty.
        let items = vec![
            (
                "a red cup on the box".to_string(),
                vec!["a red cup on the box".to_string()],
            ),
            ("green knife".to_string(), vec!["yellow spoon".to_string()]),
        ];
        let (_, s) = cider_d(&items).unwrap();
        assert!((s[0] - 10.0).abs() < 1e-12, "{}", s[0]);
        assert_eq!(s[1], 0.0);
        assert!(cider_d(&[("x".into(), vec![])]).is_err());
    }
}
