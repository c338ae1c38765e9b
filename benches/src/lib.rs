//! Criterion benchmarks of the workspace's numeric kernels (`cargo bench -p benches`).
//!
//! The library half holds the problem generators the benchmarks share, so that every benchmark
//! measures the same, seeded problems.

use ising_model::topology::Chimera;
use ising_model::{Ising, Result};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A random problem on the ideal `chimera(m, n, 4)` graph: `h` and `J` uniform in [-1, 1].
pub fn random_chimera_problem(m: usize, n: usize, seed: u64) -> Result<Ising> {
    let graph = Chimera::new(m, n, 4)?.graph();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let h = (0..graph.nodes().len())
        .map(|_| rng.random_range(-1.0..=1.0))
        .collect();
    let couplings: Vec<_> = graph
        .edges()
        .iter()
        .map(|&(a, b)| (a, b, rng.random_range(-1.0..=1.0)))
        .collect();
    Ising::new(h, couplings)
}

/// A random spin vector of length `n`.
pub fn random_spins(n: usize, seed: u64) -> Vec<i8> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..n)
        .map(|_| if rng.random::<bool>() { 1 } else { -1 })
        .collect()
}

/// Single-threaded anneal parameters of the benchmarks: one read, `steps` steps of one sweep;
/// SQA (transverse field 3 -> 0.05 at beta 2) for `replicas > 1`, SA (beta 0.1 -> 10)
/// otherwise.
pub fn bench_parameters(replicas: usize, steps: usize, reads: usize) -> sqa::AnnealParameters {
    use sqa::{Annealing, Schedule, SweepOrder};
    let annealing = if replicas > 1 {
        Annealing::TransverseField {
            beta: 2.0,
            gamma: Schedule::Linear {
                start: 3.0,
                end: 0.05,
            },
        }
    } else {
        Annealing::InverseTemperature {
            beta: Schedule::Geometric {
                start: 0.1,
                end: 10.0,
            },
        }
    };
    sqa::AnnealParameters {
        precision: Default::default(),
        num_reads: reads,
        replicas,
        steps,
        sweeps_per_step: 1,
        sweep: SweepOrder::Sequential,
        threads: 1,
        annealing,
    }
}
