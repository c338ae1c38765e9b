//! What the simulated QPU does with one problem: the `qp` data becomes an Ising problem on the
//! active qubits (ascending), `sqa` anneals it, and the reads become a `qp` answer.
//!
//! Reads: a call for `num_reads` reads runs `ceil(num_reads / N_r)` annealer reads of the
//! solver's annealer (`N_r` its replicas) and returns their replica slices in order, read by
//! read, truncated to `num_reads`. With one replica that is one annealer read per QPU read; with
//! `N_r` replicas, `N_r` consecutive QPU reads are one annealer read's slices, so a client that
//! stacks consecutive reads as replicas (as the paper's code did on hardware) gets exactly the
//! replica stacks the annealer would give it directly.

use std::collections::BTreeMap;

use ising_model::Ising;
use sqa::Annealer;

use super::SimulatedSolver;
use crate::timing::TimingRequest;

use crate::codec::{Answer, ProblemType, StructuredProblem};
use ising_model::Qubo;

/// Sampling parameters the server reads (others are accepted and ignored).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Sampling {
    pub num_reads: usize,
    pub histogram: bool,
    pub auto_scale: bool,
    pub seed: u64,
    pub annealing_time_us: f64,
    pub programming_thermalization_us: Option<f64>,
    pub readout_thermalization_us: Option<f64>,
    pub reduce_intersample_correlation: bool,
}

/// Anneals `problem` on `solver` and builds the answer over its active qubits, its `timing`
/// from the solver's published model.
pub(crate) fn solve(
    problem: &StructuredProblem,
    solver: &SimulatedSolver,
    sampling: &Sampling,
    num_variables: usize,
) -> Result<Answer, String> {
    let (base, h_max, j_max) = (&solver.anneal, solver.h_max, solver.j_max);
    let active: Vec<usize> = problem.active().into_iter().collect();
    let index = |q: usize| active.binary_search(&q).unwrap_or(0);
    let h: Vec<f64> = active
        .iter()
        .map(|q| problem.linear().get(q).copied().unwrap_or(0.0))
        .collect();
    let couplings: Vec<(usize, usize, f64)> = problem
        .quadratic()
        .iter()
        .map(|(&(a, b), &j)| (index(a), index(b), j))
        .collect();
    let qubo = match problem.problem_type {
        ProblemType::Ising => None,
        ProblemType::Qubo => {
            Some(Qubo::new(h.clone(), couplings.clone()).map_err(|e| e.to_string())?)
        }
    };
    let ising = match &qubo {
        None => Ising::new(h, couplings).map_err(|e| e.to_string())?,
        Some(qubo) => qubo.to_ising().map_err(|e| e.to_string())?,
    };
    let annealed = if sampling.auto_scale {
        scaled(&ising, h_max, j_max)?
    } else {
        check_ranges(&ising, &active, h_max, j_max)?;
        ising.clone()
    };
    let replicas = base.replicas;
    let mut params = base.clone();
    params.num_reads = sampling.num_reads.div_ceil(replicas);
    let annealer = Annealer::new(params).map_err(|e| e.to_string())?;
    let set = annealer
        .anneal(&annealed, sampling.seed)
        .map_err(|e| e.to_string())?;
    let n = active.len();
    let mut rows: Vec<Vec<i8>> = Vec::with_capacity(sampling.num_reads);
    'reads: for r in 0..set.num_reads() {
        for l in 0..replicas {
            if rows.len() == sampling.num_reads {
                break 'reads;
            }
            rows.push(set.replica(r, l).to_vec());
        }
    }
    // Energies of the submitted problem, without its offset (the client adds it).
    let energy = |spins: &[i8]| -> f64 {
        match &qubo {
            None => ising.energy(spins).map_or(f64::NAN, |e| e - ising.offset()),
            Some(qubo) => {
                let bits: Vec<u8> = spins.iter().map(|&s| u8::from(s > 0)).collect();
                qubo.energy(&bits).unwrap_or(f64::NAN)
            }
        }
    };
    let (rows, energies, counts) = if sampling.histogram {
        histogram(rows, energy)
    } else {
        let energies = rows.iter().map(|s| energy(s)).collect();
        let counts = vec![1; rows.len()];
        (rows, energies, counts)
    };
    let values = match problem.problem_type {
        ProblemType::Ising => rows.concat(),
        ProblemType::Qubo => rows.concat().into_iter().map(|s| (s + 1) / 2).collect(),
    };
    let timing = solver
        .timing
        .estimate(&TimingRequest {
            num_qubits: n,
            num_reads: sampling.num_reads,
            annealing_time: Some(sampling.annealing_time_us),
            programming_thermalization: sampling.programming_thermalization_us,
            readout_thermalization: sampling.readout_thermalization_us,
            reduce_intersample_correlation: sampling.reduce_intersample_correlation,
        })
        .map_err(|e| e.to_string())?
        .to_map();
    debug_assert_eq!(values.len(), energies.len() * n);
    Ok(Answer {
        num_variables,
        active_variables: active,
        values,
        energies,
        num_occurrences: counts,
        timing,
        offset: None,
    })
}

/// Without `auto_scale`, hardware refuses biases outside `h_range` and couplings outside
/// `extended_j_range` (`[-2 j_max, j_max]`).
fn check_ranges(ising: &Ising, active: &[usize], h_max: f64, j_max: f64) -> Result<(), String> {
    if let Some((i, h)) = ising.h().iter().enumerate().find(|(_, h)| h.abs() > h_max) {
        return Err(format!(
            "h[{}] = {h} is outside h_range [-{h_max}, {h_max}] and auto_scale is off",
            active[i]
        ));
    }
    let j_low = -2.0 * j_max;
    if let Some(c) = ising
        .couplings()
        .iter()
        .find(|c| !(j_low..=j_max).contains(&c.value))
    {
        return Err(format!(
            "J[{}, {}] = {} is outside extended_j_range [{j_low}, {j_max}] and auto_scale is off",
            active[c.i], active[c.j], c.value
        ));
    }
    Ok(())
}

/// The problem scaled into the solver's ranges, as `auto_scale` does on hardware.
fn scaled(ising: &Ising, h_max: f64, j_max: f64) -> Result<Ising, String> {
    let h_ratio = ising.h().iter().fold(0.0f64, |m, h| m.max(h.abs())) / h_max;
    let j_ratio = ising
        .couplings()
        .iter()
        .fold(0.0f64, |m, c| m.max(c.value.abs()))
        / j_max;
    let ratio = h_ratio.max(j_ratio);
    if ratio == 0.0 || ratio == 1.0 {
        return Ok(ising.clone());
    }
    Ising::new(
        ising.h().iter().map(|h| h / ratio).collect(),
        ising
            .couplings()
            .iter()
            .map(|c| (c.i, c.j, c.value / ratio)),
    )
    .map_err(|e| e.to_string())
}

type Rows = (Vec<Vec<i8>>, Vec<f64>, Vec<u64>);

/// Unique solutions with counts, sorted by increasing energy (first seen first among equals).
fn histogram(rows: Vec<Vec<i8>>, energy: impl Fn(&[i8]) -> f64) -> Rows {
    let mut unique: Vec<(Vec<i8>, f64, u64)> = Vec::new();
    let mut seen: BTreeMap<Vec<i8>, usize> = BTreeMap::new();
    for row in rows {
        match seen.get(&row) {
            Some(&at) => unique[at].2 += 1,
            None => {
                seen.insert(row.clone(), unique.len());
                let e = energy(&row);
                unique.push((row, e, 1));
            }
        }
    }
    unique.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    for (row, e, c) in unique {
        out.0.push(row);
        out.1.push(e);
        out.2.push(c);
    }
    out
}
