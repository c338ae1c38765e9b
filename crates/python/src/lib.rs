//! The workspace from Python: the extension module `qbm_rl._native` behind the Python package
//! `qbm_rl` (`crates/python/python/qbm_rl`).
//!
//! This crate only translates. Every number comes from the workspace crates: anneals from
//! [`sqa::Annealer`], hardware graphs from [`ising_model::topology`], the beam lines from
//! [`beamline_envs`]. The Python side wraps these functions in the APIs its users know:
//! `dimod` samplers (`qbm_rl.SqaSampler`, `qbm_rl.SaSampler`, `qbm_rl.StructuredSqaSampler`)
//! and Gymnasium environments (`qbm_rl.envs`).
//!
//! Across the boundary:
//! * parameters and configs travel as JSON text and are read by the crates' own serde types,
//!   so unknown keys are refused and every error names its field, as in the TOML configs;
//! * every error is a Python `ValueError` (bad input) or `RuntimeError` (an episode stepped
//!   after its end), never a panic;
//! * anneals run with the interpreter released (`Python::detach`), so other Python threads go
//!   on meanwhile.
//!
//! From Python (after `pip install ./crates/python`):
//!
//! ```text
//! import dimod, qbm_rl
//! bqm = dimod.BinaryQuadraticModel({"a": 1.0}, {("a", "b"): -1.0}, 0.5, "SPIN")
//! sampleset = qbm_rl.SqaSampler().sample(bqm, num_reads=16, seed=7)
//! print(sampleset.first)
//! ```

mod agents;
mod dimod_sampler;
mod environments;
mod errors;
mod sampling;
mod topology;

use pyo3::prelude::*;

/// The module's functions and classes.
#[pymodule]
fn _native(module: &Bound<'_, PyModule>) -> PyResult<()> {
    // `SQA_KERNEL` forces a kernel on every annealer the package makes, as in the workspace's
    // binaries; a bad value fails the import with the variable in the message.
    sqa::Kernel::force_from_env()
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    module.add_function(wrap_pyfunction!(sampling::anneal, module)?)?;
    module.add_function(wrap_pyfunction!(topology::hardware_graph, module)?)?;
    module.add_class::<environments::Environment>()?;
    module.add_class::<agents::Agent>()?;
    module.add_function(wrap_pyfunction!(agents::default_annealer, module)?)?;
    module.add_function(wrap_pyfunction!(agents::reference_awake_training, module)?)?;
    module.add("BEST_KERNEL", sqa::Kernel::best().to_string())?;
    Ok(())
}
