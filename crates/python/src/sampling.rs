//! One anneal call: an Ising problem and `sqa::AnnealParameters` in, the replica slices out.

use ising_model::Ising;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use sqa::{AnnealParameters, Annealer};

use crate::errors::value_error;

/// Anneals the Ising problem `h`, `couplings` (`(i, j, J_ij)`, spins `0..len(h)`) plus `offset`
/// with the annealer that `parameters` describes (JSON of `sqa::AnnealParameters`: unknown keys
/// refused, every value checked), from seed `seed`, the interpreter released meanwhile.
///
/// Returns a dict: `spins` (bytes of `int8`, `reads x replicas x spins`, read-major),
/// `num_reads`, `num_replicas`, `num_spins`, `energies` (each replica slice's classical energy,
/// the offset included, in the same order), `effective_energies` (each read's `H_eff`),
/// `kernel` (the kernel that ran), `final_point` (`(beta, gamma)` at the last step) and
/// `anneal_us` (the call's time in the annealer).
#[pyfunction]
pub(crate) fn anneal<'py>(
    py: Python<'py>,
    h: Vec<f64>,
    couplings: Vec<(usize, usize, f64)>,
    offset: f64,
    parameters: &str,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let params: AnnealParameters = serde_json::from_str(parameters).map_err(value_error)?;
    let annealer = Annealer::new(params).map_err(value_error)?;
    let ising = Ising::new(h, couplings)
        .and_then(|ising| ising.with_offset(offset))
        .map_err(value_error)?;
    let (samples, energies, elapsed) = py
        .detach(|| {
            let clock = std::time::Instant::now();
            let samples = annealer.anneal(&ising, seed)?;
            let elapsed = clock.elapsed();
            let energies = slice_energies(&ising, &samples)?;
            Ok::<_, sqa::SqaError>((samples, energies, elapsed))
        })
        .map_err(value_error)?;
    let out = PyDict::new(py);
    let bytes: Vec<u8> = samples.spins().iter().map(|&s| s as u8).collect();
    out.set_item("spins", PyBytes::new(py, &bytes))?;
    out.set_item("num_reads", samples.num_reads())?;
    out.set_item("num_replicas", samples.num_replicas())?;
    out.set_item("num_spins", samples.num_spins())?;
    out.set_item("energies", energies)?;
    out.set_item("effective_energies", samples.energies().to_vec())?;
    out.set_item("kernel", annealer.kernel().to_string())?;
    out.set_item("final_point", annealer.final_point())?;
    out.set_item("anneal_us", elapsed.as_secs_f64() * 1e6)?;
    Ok(out)
}

/// Every replica slice's classical energy (offset included), read by read.
fn slice_energies(ising: &Ising, samples: &ising_model::SampleSet) -> sqa::Result<Vec<f64>> {
    let mut energies = Vec::with_capacity(samples.num_reads() * samples.num_replicas());
    for r in 0..samples.num_reads() {
        for l in 0..samples.num_replicas() {
            energies.push(ising.energy(samples.replica(r, l))?);
        }
    }
    Ok(energies)
}
