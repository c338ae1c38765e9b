//! The crate's one error type.

use thiserror::Error;

/// What can go wrong when configuring or running an anneal.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SqaError {
    /// A parameter outside its range; the message names it.
    #[error("{field} {requirement}, got {value}")]
    InvalidParameter {
        /// The parameter, as named in the config (`schedule.gamma.start`).
        field: String,
        /// What it must satisfy.
        requirement: String,
        /// The value given.
        value: String,
    },
    /// A config file that does not parse (syntax, unknown key, wrong type).
    #[error("invalid anneal config: {0}")]
    Config(String),
    /// An initial state of the wrong shape or with values other than -1 and +1.
    #[error("initial state: {0}")]
    InitialState(String),
    /// A bias or coupling that the chosen precision cannot hold; the message names it.
    #[error("precision: {0}")]
    Precision(String),
    /// A kernel that is not one, or that this CPU cannot run; the message names it.
    #[error("kernel: {0}")]
    Kernel(String),
    /// The problem or a sample could not be evaluated.
    #[error(transparent)]
    Model(#[from] ising_model::IsingError),
}

/// Result with the crate's error type.
pub type Result<T, E = SqaError> = std::result::Result<T, E>;

pub(crate) fn invalid(field: &str, requirement: &str, value: impl ToString) -> SqaError {
    SqaError::InvalidParameter {
        field: field.to_owned(),
        requirement: requirement.to_owned(),
        value: value.to_string(),
    }
}
