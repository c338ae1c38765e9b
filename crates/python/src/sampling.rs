//! One anneal call: an Ising problem and `sqa::AnnealParameters` in, the replica slices out.

use ising_model::Ising;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use sqa::{AnnealParameters, Annealer};

use crate::errors::value_error;

/// Anneals the Ising problem `h` (one `f64` per spin, little-endian bytes) with couplings
/// `J[row[k], col[k]] = value[k]` (`i64` and `f64` little-endian bytes, spins `0..len(h)`) plus
/// `offset`, with the annealer that `parameters` describes (JSON of `sqa::AnnealParameters`:
/// unknown keys refused, every value checked), from seed `seed`, the interpreter released
/// meanwhile. (Bytes, not lists: a model of thousands of couplings crosses without a Python
/// object per number.)
///
/// Returns a dict: `spins` (bytes of `int8`, `reads x replicas x spins`, read-major),
/// `num_reads`, `num_replicas`, `num_spins`, `energies` (bytes of `f64`: each replica slice's
/// classical energy, the offset included, in the same order), `kernel` (the kernel that ran),
/// `final_point` (`(beta, gamma)` at the last step) and `anneal_us` (the call's time in the
/// annealer).
#[pyfunction]
#[pyo3(signature = (h, row, col, value, offset, parameters, seed))]
#[allow(clippy::too_many_arguments)] // a Python function's arguments, each named at the call
pub(crate) fn anneal<'py>(
    py: Python<'py>,
    h: &[u8],
    row: &[u8],
    col: &[u8],
    value: &[u8],
    offset: f64,
    parameters: &str,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let h = words("h", h, f64::from_le_bytes)?;
    let row = words("row", row, i64::from_le_bytes)?;
    let col = words("col", col, i64::from_le_bytes)?;
    let value = words("value", value, f64::from_le_bytes)?;
    if row.len() != value.len() || col.len() != value.len() {
        return Err(value_error(format!(
            "couplings: {} rows, {} columns, {} values",
            row.len(),
            col.len(),
            value.len()
        )));
    }
    let index = |i: i64| usize::try_from(i).unwrap_or(usize::MAX);
    let couplings: Vec<(usize, usize, f64)> = row
        .iter()
        .zip(&col)
        .zip(&value)
        .map(|((&i, &j), &v)| (index(i), index(j), v))
        .collect();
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
    let energy_bytes: Vec<u8> = energies.iter().flat_map(|e| e.to_le_bytes()).collect();
    out.set_item("energies", PyBytes::new(py, &energy_bytes))?;
    out.set_item("kernel", annealer.kernel().to_string())?;
    out.set_item("final_point", annealer.final_point())?;
    out.set_item("anneal_us", elapsed.as_secs_f64() * 1e6)?;
    Ok(out)
}

/// Little-endian 8-byte words from bytes, each read by `word`.
fn words<T>(name: &str, bytes: &[u8], word: fn([u8; 8]) -> T) -> PyResult<Vec<T>> {
    if !bytes.len().is_multiple_of(8) {
        return Err(value_error(format!(
            "{name}: {} bytes, not whole 8-byte numbers",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| word(c.try_into().unwrap_or([0; 8])))
        .collect())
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
