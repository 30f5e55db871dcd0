//! The language side's word vectors: GloVe 6B 50d (a frequency-ordered subset, f16, converted from the
//! PyPI package by tools/weights/convert_glove.py), and the resolver that reads a word outside the
//! robot's vocabulary as the known word it resembles most.

use std::collections::HashMap;
use std::path::Path;

use crate::GnetError;

pub const DIM: usize = 50;

/// A word outside the vocabulary is read as a known word when their vectors' cosine is at least this
/// (a fixed choice, not tuned: GloVe 50d synonyms such as mug/cup sit near 0.7, unrelated words below 0.4).
pub const RESOLVE_MIN_COSINE: f32 = 0.6;

#[derive(Clone)]
pub struct WordVectors {
    index: HashMap<String, usize>,
    /// Unit-length rows.
    vectors: Vec<f32>,
    /// The words an unknown word may be read as, with their rows.
    known: Vec<(&'static str, usize)>,
}

impl WordVectors {
    pub fn load(path: &Path) -> Result<WordVectors, GnetError> {
        crate::train::read_file(path, WordVectors::from_bytes)
    }

    /// From the converter's safetensors: `vectors` F16 `[n, 50]` and `words` U8, newline-joined.
    pub fn from_bytes(bytes: &[u8]) -> Result<WordVectors, GnetError> {
        let t = candle_core::safetensors::load_buffer(bytes, &candle_core::Device::Cpu)?;
        let (Some(v), Some(w)) = (t.get("vectors"), t.get("words")) else {
            return Err(GnetError::Invalid(
                "word vectors need tensors 'vectors' and 'words'".into(),
            ));
        };
        let (n, d) = v.dims2()?;
        if d != DIM {
            return Err(GnetError::Invalid(format!(
                "word vectors of {d} dimensions, expected {DIM}"
            )));
        }
        let words = String::from_utf8(w.to_vec1::<u8>()?)
            .map_err(|_| GnetError::Invalid("the word list is not UTF-8".into()))?;
        let words: Vec<&str> = words.split('\n').collect();
        if words.len() != n {
            return Err(GnetError::Invalid(format!(
                "{} words for {n} vectors",
                words.len()
            )));
        }
        let mut vectors = v
            .to_dtype(candle_core::DType::F32)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        for row in vectors.chunks_mut(DIM) {
            let norm = row.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-6);
            row.iter_mut().for_each(|x| *x /= norm);
        }
        let index: HashMap<String, usize> = words
            .iter()
            .enumerate()
            .map(|(i, w)| (w.to_string(), i))
            .collect();
        let known = invigorate_language::expression::resolvable_words()
            .into_iter()
            .filter_map(|k| index.get(k).map(|&i| (k, i)))
            .collect();
        Ok(WordVectors {
            index,
            vectors,
            known,
        })
    }

    pub fn len(&self) -> usize {
        self.index.len()
    }

    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The unit vector of a word, or of a several-word name (the mean, renormalised).
    pub fn get(&self, word: &str) -> Option<Vec<f32>> {
        let rows: Vec<&[f32]> = word
            .split(' ')
            .filter_map(|w| {
                self.index
                    .get(w)
                    .map(|&i| &self.vectors[i * DIM..(i + 1) * DIM])
            })
            .collect();
        if rows.is_empty() {
            return None;
        }
        let mut v = vec![0f32; DIM];
        for r in &rows {
            v.iter_mut().zip(*r).for_each(|(a, b)| *a += b);
        }
        let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-6);
        v.iter_mut().for_each(|x| *x /= norm);
        Some(v)
    }

    /// How the parser reads a word outside its vocabulary: as the known word it resembles
    /// (`resolve`), or, for a word these vectors do not hold (no English word: a typed slip such as
    /// "sppon"), the one known word it is a letter away from (`expression::spelled`).
    pub fn read(&self, word: &str) -> Option<&'static str> {
        match self.index.contains_key(word) {
            true => self.resolve(word),
            false => invigorate_language::expression::spelled(word),
        }
    }

    /// The known word (object, colour or place) `word` resembles most, if its cosine reaches
    /// `RESOLVE_MIN_COSINE`; ties go to the earlier known word, so the answer is deterministic.
    pub fn resolve(&self, word: &str) -> Option<&'static str> {
        let i = *self.index.get(word)?;
        let v = &self.vectors[i * DIM..(i + 1) * DIM];
        let mut best: Option<(f32, &'static str)> = None;
        for &(k, j) in &self.known {
            let c: f32 = v
                .iter()
                .zip(&self.vectors[j * DIM..(j + 1) * DIM])
                .map(|(a, b)| a * b)
                .sum();
            if best.is_none_or(|b| c > b.0) {
                best = Some((c, k));
            }
        }
        best.filter(|b| b.0 >= RESOLVE_MIN_COSINE).map(|b| b.1)
    }
}
