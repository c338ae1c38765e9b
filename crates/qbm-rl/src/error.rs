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
