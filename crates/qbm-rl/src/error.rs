//! The crate's one error type.

use thiserror::Error;

/// What can go wrong in the QBM, the agents and their training.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RlError {
    /// A parameter outside its range.
    #[error("{field} {requirement}, got {value}")]
    InvalidParameter {
        /// The parameter.
        field: String,
        /// What it must satisfy.
        requirement: String,
        /// The value given.
        value: String,
    },
    /// The sampler failed.
    #[error(transparent)]
    Sampler(#[from] ising_model::SamplerError),
    /// The model could not be built or evaluated.
    #[error(transparent)]
    Model(#[from] ising_model::IsingError),
    /// The environment refused a call.
    #[error(transparent)]
    Env(#[from] beamline_envs::EnvError),
}

/// Result with the crate's error type.
pub type Result<T, E = RlError> = std::result::Result<T, E>;

pub(crate) fn invalid(field: &str, requirement: &str, value: impl ToString) -> RlError {
    RlError::InvalidParameter {
        field: field.to_owned(),
        requirement: requirement.to_owned(),
        value: value.to_string(),
    }
}

/// Every `(field, value)` in `[0, 1]` (a probability, a discount, a Polyak factor), or an error
/// naming the first that is not (NaN included).
pub(crate) fn check_fractions(fields: &[(&str, f64)]) -> Result<()> {
    match fields.iter().find(|(_, v)| !(0.0..=1.0).contains(v)) {
        Some(&(field, v)) => Err(invalid(field, "must be in [0, 1]", v)),
        None => Ok(()),
    }
}

/// Every `(field, value)` finite and at least 0 (`strict`: above 0), or an error naming the
/// first that is not.
/// Hidden layer widths named by their config key: each in `1..=65536` (a wider layer is no
/// network of this workspace's size and would not be allocatable beside its Adam state).
pub(crate) fn check_layers(field: &str, layers: &[usize]) -> Result<()> {
    match layers.iter().position(|w| !(1..=65_536).contains(w)) {
        Some(i) => Err(invalid(
            &format!("{field}[{i}]"),
            "must be in 1..=65536",
            layers[i],
        )),
        None => Ok(()),
    }
}

pub(crate) fn check_finite(fields: &[(&str, f64)], strict: bool) -> Result<()> {
    let bad = |v: f64| !v.is_finite() || v < 0.0 || (strict && v == 0.0);
    match fields.iter().find(|(_, v)| bad(*v)) {
        Some(&(field, v)) if strict => Err(invalid(field, "must be positive and finite", v)),
        Some(&(field, v)) => Err(invalid(field, "must be non-negative and finite", v)),
        None => Ok(()),
    }
}

/// Every `(field, count)` at least 1, or an error naming the first that is 0.
pub(crate) fn check_counts(fields: &[(&str, usize)]) -> Result<()> {
    match fields.iter().find(|(_, v)| *v == 0) {
        Some(&(field, _)) => Err(invalid(field, "must be at least 1", 0)),
        None => Ok(()),
    }
}
