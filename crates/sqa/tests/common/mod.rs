//! Shared helpers of the statistical tests.

#![allow(dead_code, clippy::unwrap_used)]

use ising_model::Ising;
use ising_model::exact::index_of_spins;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sqa::{AnnealParameters, Annealing, Schedule, SweepOrder};

/// A random problem with `h`, `J` uniform in [-1, 1] on a random graph of the given density.
pub fn random_problem(n: usize, density: f64, seed: u64) -> Ising {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let h = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut couplings = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if rng.random_bool(density) {
                couplings.push((i, j, rng.random_range(-1.0..1.0)));
            }
        }
    }
    Ising::new(h, couplings).unwrap()
}

/// Parameters that hold beta and Gamma fixed for `steps` sweeps: the chain then samples the
/// equilibrium of one replica Hamiltonian.
pub fn fixed_point(
    replicas: usize,
    beta: f64,
    gamma: f64,
    reads: usize,
    steps: usize,
    sweep: SweepOrder,
) -> AnnealParameters {
    let annealing = if replicas == 1 {
        Annealing::InverseTemperature {
            beta: Schedule::Linear {
                start: beta,
                end: beta,
            },
        }
    } else {
        Annealing::TransverseField {
            beta,
            gamma: Schedule::Linear {
                start: gamma,
                end: gamma,
            },
        }
    };
    AnnealParameters {
        precision: Default::default(),
        num_reads: reads,
        replicas,
        steps,
        sweeps_per_step: 1,
        sweep,
        threads: 0,
        annealing,
    }
}

/// Counts of each state index among the reads' stacks.
pub fn histogram(stacks: impl Iterator<Item = Vec<i8>>, states: usize) -> Vec<u64> {
    let mut counts = vec![0u64; states];
    for stack in stacks {
        counts[index_of_spins(&stack)] += 1;
    }
    counts
}

/// Pearson's chi-square statistic of `counts` against `probabilities`, with the bins whose
/// expected count is below 5 pooled into one (so the chi-square approximation holds), and its
/// degrees of freedom (bins after pooling, minus one).
pub fn chi_square(counts: &[u64], probabilities: &[f64]) -> (f64, usize) {
    let total: u64 = counts.iter().sum();
    let (mut stat, mut bins) = (0.0, 0usize);
    let (mut pooled_observed, mut pooled_expected) = (0.0, 0.0);
    for (&c, &p) in counts.iter().zip(probabilities) {
        let expected = p * total as f64;
        if expected < 5.0 {
            pooled_observed += c as f64;
            pooled_expected += expected;
        } else {
            stat += (c as f64 - expected).powi(2) / expected;
            bins += 1;
        }
    }
    if pooled_expected > 0.0 {
        stat += (pooled_observed - pooled_expected).powi(2) / pooled_expected.max(1e-300);
        bins += 1;
    }
    (stat, bins - 1)
}

/// The chi-square quantile with `dof` degrees of freedom exceeded with probability 1e-6,
/// by the Wilson-Hilferty cube-root normal approximation (accurate to about 1 % here):
/// `dof (1 - 2/(9 dof) + z sqrt(2/(9 dof)))^3` with `z = 4.753`, the one-sided normal
/// quantile of 1e-6. A correct sampler fails a test at this threshold once in a million runs.
pub fn chi_square_threshold(dof: usize) -> f64 {
    let d = dof as f64;
    let a = 2.0 / (9.0 * d);
    d * (1.0 - a + 4.753 * a.sqrt()).powi(3)
}
