//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong when building or evaluating a model of this crate.
///
/// Every variant names the offending field, index or value, so that a message reaching a user
/// says what to fix.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum IsingError {
    /// A linear bias, coupling, offset or parameter is NaN or infinite.
    #[error("{field} must be finite, got {value}")]
    NonFinite {
        /// What the value is (`"h[3]"`, `"J[0, 4]"`, `"beta"`).
        field: String,
        /// The value given.
        value: f64,
    },
    /// A spin or qubit index is not below the number of spins.
    #[error("{field}: index {index} out of range for {len} spins")]
    IndexOutOfRange {
        /// Where the index was given.
        field: String,
        /// The index given.
        index: usize,
        /// The number of spins (indices must be below it).
        len: usize,
    },
    /// A coupling of a spin with itself.
    #[error(
        "coupling J[{index}, {index}] couples spin {index} with itself; put it in h or the offset"
    )]
    SelfCoupling {
        /// The spin.
        index: usize,
    },
    /// The same pair was given twice (in either order).
    #[error(
        "coupling J[{i}, {j}] given more than once; duplicate pairs are rejected, sum them first"
    )]
    DuplicateCoupling {
        /// Smaller index of the pair.
        i: usize,
        /// Larger index of the pair.
        j: usize,
    },
    /// A spin vector or replica stack of the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    LengthMismatch {
        /// What was passed.
        what: String,
        /// Its length.
        got: usize,
        /// The length required.
        expected: usize,
    },
    /// A spin value other than -1 or +1.
    #[error("spin {index} is {value}; spins must be -1 or +1")]
    InvalidSpin {
        /// Position in the vector.
        index: usize,
        /// The value found.
        value: i8,
    },
    /// A parameter outside its allowed range.
    #[error("{field} {requirement}, got {value}")]
    InvalidParameter {
        /// The parameter's name.
        field: String,
        /// What it must satisfy (`"must be positive"`).
        requirement: String,
        /// The value given, as written.
        value: String,
    },
    /// A coordinate outside its graph.
    #[error("{coordinate} is not a node of {graph}")]
    InvalidCoordinate {
        /// The coordinate as written.
        coordinate: String,
        /// The graph, as written (`"chimera(16, 16, 4)"`).
        graph: String,
    },
    /// An exact oracle asked for a system too large to enumerate or diagonalise.
    #[error("{method} handles at most {max} spins, got {got}")]
    TooLarge {
        /// The oracle.
        method: &'static str,
        /// Spins asked for.
        got: usize,
        /// The oracle's limit.
        max: usize,
    },
    /// A dense linear-algebra routine failed (faer did not converge).
    #[error("{0} did not converge")]
    NoConvergence(&'static str),
}

/// Result with the crate's error type.
pub type Result<T, E = IsingError> = std::result::Result<T, E>;

/// Checks that `value` is finite, naming it as `field` otherwise.
pub(crate) fn finite(field: impl FnOnce() -> String, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(IsingError::NonFinite {
            field: field(),
            value,
        })
    }
}
