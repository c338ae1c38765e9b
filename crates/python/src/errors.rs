//! Rust errors as Python exceptions.

use pyo3::PyErr;
use pyo3::exceptions::{PyRuntimeError, PyValueError};

/// A user's bad input (a parameter, a problem, a config, an action): `ValueError` with the
/// crate's message, which names the field or value.
pub(crate) fn value_error(error: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(error.to_string())
}

/// An environment's error: `RuntimeError` for a step after the episode's end (the call, not a
/// value, was wrong), `ValueError` for everything else.
pub(crate) fn env_error(error: beamline_envs::EnvError) -> PyErr {
    match error {
        beamline_envs::EnvError::NeedsReset(_) => PyRuntimeError::new_err(error.to_string()),
        other => value_error(other),
    }
}
