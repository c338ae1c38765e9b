//! The crate's one error type.

use thiserror::Error;

/// What can go wrong when building or stepping an environment.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EnvError {
    /// An action component is NaN or infinite.
    #[error("action[{index}] must be finite, got {value}")]
    NonFiniteAction {
        /// Component.
        index: usize,
        /// Value given.
        value: f64,
    },
    /// An action of the wrong kind or length for the action space.
    #[error("action does not fit the action space {space}: {reason}")]
    WrongAction {
        /// The action space, as written.
        space: String,
        /// What is wrong.
        reason: String,
    },
    /// `step` before the first `reset`, or after the episode ended.
    #[error("step called {0}; call reset first")]
    NeedsReset(&'static str),
    /// A configuration value outside its range.
    #[error("{field} {requirement}, got {value}")]
    InvalidConfig {
        /// The field.
        field: String,
        /// What it must satisfy.
        requirement: String,
        /// The value given.
        value: String,
    },
    /// A malformed optics file.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// The file (or `"<input>"`).
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong, naming the column where it applies.
        message: String,
    },
    /// An optics file whose elements do not make the environment's line: no BPMs or no
    /// correctors selected, a listed name not in the file, an element selected twice, ...
    #[error("{file}: {message}")]
    Line {
        /// The file.
        file: String,
        /// What is wrong, naming the selection or the element.
        message: String,
    },
    /// An optics file that cannot be read.
    #[error("cannot read {file}: {message}")]
    Unreadable {
        /// The file, as its path was given.
        file: String,
        /// The system's reason.
        message: String,
    },
    /// A linear-algebra routine failed.
    #[error("{0} did not converge")]
    NoConvergence(&'static str),
}

/// Result with the crate's error type.
pub type Result<T, E = EnvError> = std::result::Result<T, E>;

pub(crate) fn invalid(field: &str, requirement: &str, value: impl ToString) -> EnvError {
    EnvError::InvalidConfig {
        field: field.to_owned(),
        requirement: requirement.to_owned(),
        value: value.to_string(),
    }
}
