//! A Python dimod sampler as the agents' `ising_model::Sampler`: any `dimod.Sampler` object (this
//! package's, dwave-samplers', `dwave.system`'s composites over a QPU or over the local SAPI
//! server) can anneal a QBM agent's clamped problems.
//!
//! Each call is `sampler.sample(bqm, **parameters)` on the clamped problem as a SPIN BQM over the
//! spins `0..n` in order, with `seed` added where the sampler lists it among its parameters. The rows come back in the sample set's order; `replicas`
//! consecutive rows are stacked as one read's replicas, as the paper's code did on hardware (and
//! as `dwave_client::DWaveSampler` does), each read's energy the mean of its rows'. The final
//! point is the sample set's `info["final_point"]` where the sampler reports one (this
//! package's samplers do), else none: the agent's config must then name its free-energy point.

use ising_model::{FinalPoint, Ising, SampleInfo, SampleSet, Sampler, SamplerError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A dimod sampler, its per-call parameters, and how many of its rows make one read.
pub(crate) struct DimodSampler {
    sampler: Py<PyAny>,
    parameters: Py<PyDict>,
    replicas: usize,
    /// Whether the sampler takes a `seed`, and how wide: this package's samplers take the
    /// trainer's 64-bit seed as it is (so that they give the built-in annealer's numbers),
    /// others its low 31 bits (dwave-samplers refuses some 32-bit seeds).
    seeded: Option<u64>,
    name: String,
}

impl DimodSampler {
    pub(crate) fn new(
        py: Python<'_>,
        sampler: Py<PyAny>,
        parameters: Py<PyDict>,
        replicas: usize,
    ) -> PyResult<Self> {
        if replicas == 0 {
            return Err(crate::errors::value_error("replicas: must be at least 1"));
        }
        let bound = sampler.bind(py);
        if !bound.hasattr("sample")? {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "sampler: expected a dimod sampler (an object with sample)",
            ));
        }
        let takes_seed = bound
            .getattr("parameters")
            .and_then(|p| p.contains("seed"))
            .unwrap_or(false);
        let ours = bound
            .get_type()
            .module()
            .is_ok_and(|m| m.to_string().starts_with("qbm_rl"));
        let seeded = takes_seed.then_some(if ours { u64::MAX } else { 0x7fff_ffff });
        let name = bound.get_type().name()?.to_string();
        Ok(DimodSampler {
            sampler,
            parameters,
            replicas,
            seeded,
            name,
        })
    }

    fn call(&self, py: Python<'_>, problem: &Ising, seed: u64) -> PyResult<SampleSet> {
        // A BQM whose variables are the spins in order, so that a sampler that anneals in
        // variable order sees the problem as the built-in annealer does
        // (dimod orders a model's variables by first appearance, so the biases go in first.)
        let bqm = py
            .import("dimod")?
            .getattr("BinaryQuadraticModel")?
            .call1(("SPIN",))?;
        let linear: Vec<(usize, f64)> = problem.h().iter().copied().enumerate().collect();
        bqm.call_method1("add_linear_from", (linear,))?;
        let j = PyDict::new(py);
        for c in problem.couplings() {
            j.set_item((c.i, c.j), c.value)?;
        }
        bqm.call_method1("add_quadratic_from", (j,))?;
        let kwargs = self.parameters.bind(py).copy()?;
        if let Some(mask) = self.seeded {
            kwargs.set_item("seed", seed & mask)?;
        }
        let set = self
            .sampler
            .bind(py)
            .call_method("sample", (bqm,), Some(&kwargs))?;
        let n = problem.num_spins();
        // Columns in spin order whatever the sample set's variable order.
        let array = py
            .import("dimod")?
            .getattr("as_samples")?
            .call1((set.clone(),))?;
        let (samples, labels) = (array.get_item(0)?, array.get_item(1)?);
        let labels: Vec<usize> = labels.extract()?;
        let rows: Vec<Vec<i8>> = samples.call_method0("tolist")?.extract()?;
        let mut column = vec![usize::MAX; n];
        for (c, &label) in labels.iter().enumerate() {
            if label < n {
                column[label] = c;
            }
        }
        if let Some(missing) = column.iter().position(|&c| c == usize::MAX) {
            return Err(crate::errors::value_error(format!(
                "sampler: its sample set has no spin {missing}"
            )));
        }
        let stacks = rows.len() / self.replicas;
        if stacks == 0 {
            return Err(crate::errors::value_error(format!(
                "sampler: {} rows, fewer than the {} stacked as one read",
                rows.len(),
                self.replicas
            )));
        }
        let used = stacks * self.replicas;
        let mut spins = Vec::with_capacity(used * n);
        for row in &rows[..used] {
            spins.extend(column.iter().map(|&c| row[c]));
        }
        // Energies of the problem (offset included), whatever the sampler reported.
        let replica_energies = spins
            .chunks(n)
            .map(|s| problem.energy(s))
            .collect::<ising_model::Result<Vec<f64>>>()
            .map_err(crate::errors::value_error)?;
        let read_energies = replica_energies
            .chunks(self.replicas)
            .map(|e| e.iter().sum::<f64>() / self.replicas as f64)
            .collect();
        let final_point = final_point(&set)?;
        let samples = SampleSet::new(self.replicas, n, spins, read_energies)
            .and_then(|s| s.with_replica_energies(replica_energies))
            .map_err(crate::errors::value_error)?;
        Ok(samples.with_info(SampleInfo {
            sampler: self.name.clone(),
            final_point,
            ..SampleInfo::default()
        }))
    }
}

/// `info["final_point"]` of a sample set, where it has one.
fn final_point(set: &Bound<'_, PyAny>) -> PyResult<Option<FinalPoint>> {
    let info = set.getattr("info")?;
    let Ok(point) = info.get_item("final_point") else {
        return Ok(None);
    };
    Ok(Some(FinalPoint {
        beta: point.get_item("beta")?.extract()?,
        gamma: point.get_item("gamma")?.extract()?,
    }))
}

impl Sampler for DimodSampler {
    fn sample(&self, problem: &Ising, seed: u64) -> Result<SampleSet, SamplerError> {
        Python::attach(|py| self.call(py, problem, seed))
            .map_err(|e| SamplerError::new(self.name.clone(), e))
    }
}
