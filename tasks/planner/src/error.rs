use invigorate_msg::ObjectId;

/// Everything the planner can reject. Each variant names the offending field or object so a caller can
/// fix its input; a rejected input leaves the belief untouched.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanError {
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
    #[error("{field}: unknown object id {id}")]
    UnknownObject { field: String, id: ObjectId },
    #[error("{field}: object id {id} appears more than once")]
    Duplicate { field: String, id: ObjectId },
    #[error("answer '{response}' about object {object} contradicts earlier answers ({earlier})")]
    Contradiction {
        object: ObjectId,
        response: String,
        earlier: String,
    },
    #[error("{n} objects: the planner handles at most {max}")]
    TooManyObjects { n: usize, max: usize },
    #[error("{path}: {reason}")]
    Load { path: String, reason: String },
}

impl PlanError {
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        PlanError::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Rejects NaN, infinities and values outside [lo, hi].
pub(crate) fn check_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), PlanError> {
    if !v.is_finite() {
        return Err(PlanError::invalid(
            field,
            format!("{v} is not a finite number"),
        ));
    }
    if v < lo || v > hi {
        return Err(PlanError::invalid(
            field,
            format!("{v} is outside [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

pub(crate) fn check_distribution(field: &str, p: &[f64; 3]) -> Result<(), PlanError> {
    for (k, v) in p.iter().enumerate() {
        check_range(&format!("{field}[{k}]"), *v, 0.0, 1.0)?;
    }
    let s: f64 = p.iter().sum();
    if (s - 1.0).abs() > 1e-6 {
        return Err(PlanError::invalid(field, format!("sums to {s}, not 1")));
    }
    Ok(())
}
