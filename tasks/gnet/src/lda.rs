//! Linear discriminant analysis with Ledoit-Wolf shrinkage of the pooled within-class covariance:
//! 600-odd features from a few hundred boxes leave the sample covariance singular, and the shrinkage
//! towards a scaled identity is chosen from the data (no setting to tune). The result is a linear
//! classifier, P(class | x) = softmax(x W + b).

use faer::linalg::solvers::Solve;
use faer::prelude::*;
use faer::Side;

use crate::GnetError;

/// The fitted classifier: `w` `[inputs, classes]` row-major, `b` per class, and the shrinkage used.
pub struct Lda {
    pub w: Vec<f32>,
    pub b: Vec<f32>,
    pub shrinkage: f64,
}

/// Ledoit and Wolf's shrinkage intensity for the covariance of `z` (rows: samples, already centred):
/// the share of the scaled identity in the estimate, in [0, 1].
pub fn ledoit_wolf(z: MatRef<f64>, s: MatRef<f64>) -> f64 {
    let (n, d) = (z.nrows() as f64, s.nrows());
    let mu = (0..d).map(|i| s[(i, i)]).sum::<f64>() / d as f64;
    let s2: f64 = s.norm_l2().powi(2);
    // ||S - mu I||^2 = ||S||^2 - 2 mu tr(S) + d mu^2.
    let delta = s2 - d as f64 * mu * mu;
    // (1 / n^2) sum_i ||z_i z_i' - S||^2 = (1 / n^2) (sum_i ||z_i||^4 - n ||S||^2).
    let fourth: f64 = (0..z.nrows())
        .map(|i| z.row(i).norm_l2().powi(4))
        .sum::<f64>();
    let beta = ((fourth - n * s2) / (n * n)).max(0.0);
    if delta <= 0.0 {
        1.0
    } else {
        (beta / delta).min(1.0)
    }
}

/// Fits on `rows` with class indices `labels` (each below `classes`; a class without rows is never
/// predicted). Class priors are the classes' shares of the rows.
pub fn fit(rows: &[Vec<f32>], labels: &[usize], classes: usize) -> Result<Lda, GnetError> {
    let n = rows.len();
    let d = rows.first().map_or(0, Vec::len);
    if n == 0 || d == 0 || labels.len() != n || rows.iter().any(|r| r.len() != d) {
        return Err(GnetError::Invalid(format!(
            "LDA: {n} rows of {d} features with {} labels",
            labels.len()
        )));
    }
    if let Some(bad) = labels.iter().find(|&&k| k >= classes) {
        return Err(GnetError::Invalid(format!(
            "LDA: class {bad} of {classes} classes"
        )));
    }
    let mut count = vec![0usize; classes];
    let mut means = Mat::<f64>::zeros(d, classes);
    for (r, &k) in rows.iter().zip(labels) {
        count[k] += 1;
        for (j, &v) in r.iter().enumerate() {
            means[(j, k)] += v as f64;
        }
    }
    for (k, &c) in count.iter().enumerate() {
        for j in 0..d {
            means[(j, k)] /= c.max(1) as f64;
        }
    }
    let z = Mat::<f64>::from_fn(n, d, |i, j| rows[i][j] as f64 - means[(j, labels[i])]);
    let s = (z.transpose() * &z) * Scale(1.0 / n as f64);
    let shrinkage = ledoit_wolf(z.as_ref(), s.as_ref());
    let mu = (0..d).map(|i| s[(i, i)]).sum::<f64>() / d as f64;
    let cov = Mat::<f64>::from_fn(d, d, |i, j| {
        (1.0 - shrinkage) * s[(i, j)] + if i == j { shrinkage * mu } else { 0.0 }
    });
    let llt = cov.llt(Side::Lower).map_err(|e| {
        GnetError::Invalid(format!(
            "LDA: the shrunk covariance is not positive definite ({e:?})"
        ))
    })?;
    let coef = llt.solve(&means);
    let mut w = vec![0f32; d * classes];
    let mut b = vec![-1e9f32; classes];
    for k in 0..classes {
        for j in 0..d {
            w[j * classes + k] = coef[(j, k)] as f32;
        }
        if count[k] > 0 {
            let quad: f64 = (0..d).map(|j| means[(j, k)] * coef[(j, k)]).sum();
            b[k] = (-0.5 * quad + (count[k] as f64 / n as f64).ln()) as f32;
        }
    }
    Ok(Lda { w, b, shrinkage })
}
