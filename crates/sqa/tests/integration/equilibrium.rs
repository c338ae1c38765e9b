//! At fixed beta and Gamma, the annealer's chain samples the Boltzmann distribution of the
//! replica Hamiltonian: checked state by state against exact enumeration (`ising_model::exact`).

#![allow(clippy::unwrap_used)]

use crate::common;

use common::{chi_square, chi_square_threshold, fixed_point, histogram, random_problem};
use ising_model::TrotterHamiltonian;
use ising_model::exact::{BoltzmannDistribution, replica_distribution};
use ising_model::{Ising, topology::Chimera};
use sqa::{Annealer, SweepOrder};

/// Every sweep order.
const ALL_ORDERS: [SweepOrder; 3] = [
    SweepOrder::Sequential,
    SweepOrder::RandomSite,
    SweepOrder::ColourClasses,
];

/// Samples `reads` stacks at the fixed point and compares them with the exact distribution:
/// the full histogram by chi-square, and the mean of `H_eff` within 5 standard errors.
fn check_equilibrium(exact: &BoltzmannDistribution, samples: &ising_model::SampleSet, what: &str) {
    let stacks = samples.reads().map(<[i8]>::to_vec);
    let counts = histogram(stacks, exact.probabilities().len());
    let (stat, dof) = chi_square(&counts, exact.probabilities());
    let threshold = chi_square_threshold(dof);
    eprintln!("{what}: chi-square {stat:.1} with {dof} dof (threshold {threshold:.1})");
    assert!(
        stat < threshold,
        "{what}: chi-square {stat:.1} with {dof} dof, threshold {threshold:.1}"
    );

    // The mean of R independent draws has standard error sqrt(Var / R), Var from the exact
    // distribution; a 5-sigma band is left by a correct sampler with probability 6e-7.
    let mean = exact.mean_energy();
    let second: f64 = exact
        .energies()
        .iter()
        .zip(exact.probabilities())
        .map(|(e, p)| e * e * p)
        .sum();
    let reads = samples.num_reads() as f64;
    let standard_error = ((second - mean * mean) / reads).sqrt();
    let sampled = samples.energies().iter().sum::<f64>() / reads;
    eprintln!("{what}: mean H_eff {sampled:.5}, exact {mean:.5} +- {standard_error:.5}");
    assert!(
        (sampled - mean).abs() < 5.0 * standard_error,
        "{what}: mean H_eff {sampled:.5}, exact {mean:.5}, standard error {standard_error:.5}"
    );
}

#[test]
fn three_spins_two_replicas_match_exact_distribution() {
    // 64 states; 40 000 independent reads, each 60 sweeps from a random state (the chain mixes
    // in a few sweeps at this beta, Gamma: w_plus = 0.48, couplings below 1).
    let ising = random_problem(3, 1.0, 11);
    let (beta, gamma) = (1.0, 0.8);
    let exact =
        replica_distribution(&TrotterHamiltonian::new(&ising, 2, beta, gamma).unwrap()).unwrap();
    for sweep in ALL_ORDERS {
        let annealer = Annealer::new(fixed_point(2, beta, gamma, 40_000, 60, sweep)).unwrap();
        let samples = annealer.anneal(&ising, 2024).unwrap();
        check_equilibrium(&exact, &samples, &format!("3 x 2, {sweep:?}"));
    }
}

#[test]
fn four_spins_three_replicas_match_exact_distribution() {
    // 4096 states; 200 000 reads give ~49 per state on average. Three replicas: a random
    // site's replica is the low word of `h n` scaled by 3 (stream contract 2), which only an
    // odd replica count tells apart from a plain bit split.
    let ising = random_problem(4, 0.8, 5);
    let (beta, gamma) = (1.5, 1.2);
    let exact =
        replica_distribution(&TrotterHamiltonian::new(&ising, 3, beta, gamma).unwrap()).unwrap();
    for sweep in ALL_ORDERS {
        let annealer = Annealer::new(fixed_point(3, beta, gamma, 200_000, 40, sweep)).unwrap();
        let samples = annealer.anneal(&ising, 7).unwrap();
        check_equilibrium(&exact, &samples, &format!("4 x 3, {sweep:?}"));
    }
}

#[test]
fn one_replica_matches_the_classical_boltzmann_distribution() {
    // 32 states of a classical problem at fixed beta, both sweep orders.
    let ising = random_problem(5, 0.7, 3);
    let beta = 0.9;
    let exact = BoltzmannDistribution::of_ising(&ising, beta).unwrap();
    for sweep in ALL_ORDERS {
        let annealer = Annealer::new(fixed_point(1, beta, 0.0, 40_000, 40, sweep)).unwrap();
        let samples = annealer.anneal(&ising, 99).unwrap();
        check_equilibrium(&exact, &samples, &format!("classical, {sweep:?}"));
    }
}

#[test]
fn colour_classes_of_a_chimera_cell_match_exact_distributions() {
    // One Chimera cell (K4,4): two classes of four real spins and four ghosts each, so lane
    // blocks, padding and the per-lane streams all take part. Classical: 256 states; two
    // replicas: 65536 states, too many bins for 40 000 reads, so the replica case is checked on
    // a 2 x 2 cell fragment (a 4-cycle, bipartite: 256 replica states).
    let cell = Chimera::new(1, 1, 4).unwrap().graph();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let h: Vec<f64> = (0..8).map(|_| 0.5 * next()).collect();
    let edges: Vec<_> = cell
        .edges()
        .iter()
        .map(|&(a, b)| (a, b, 0.6 * next()))
        .collect();
    let ising = Ising::new(h, edges).unwrap();
    let beta = 0.8;
    let exact = BoltzmannDistribution::of_ising(&ising, beta).unwrap();
    let annealer = Annealer::new(fixed_point(
        1,
        beta,
        0.0,
        40_000,
        40,
        SweepOrder::ColourClasses,
    ))
    .unwrap();
    let samples = annealer.anneal(&ising, 31).unwrap();
    check_equilibrium(&exact, &samples, "Chimera cell, colour classes");

    let square = Ising::new(
        vec![0.3, -0.2, 0.1, -0.4],
        [(0, 2, 0.7), (0, 3, -0.5), (1, 2, 0.4), (1, 3, -0.8)],
    )
    .unwrap();
    let (beta, gamma) = (1.2, 0.9);
    let exact =
        replica_distribution(&TrotterHamiltonian::new(&square, 2, beta, gamma).unwrap()).unwrap();
    let annealer = Annealer::new(fixed_point(
        2,
        beta,
        gamma,
        40_000,
        60,
        SweepOrder::ColourClasses,
    ))
    .unwrap();
    let samples = annealer.anneal(&square, 32).unwrap();
    check_equilibrium(&exact, &samples, "4-cycle x 2 replicas, colour classes");
}

#[test]
fn a_wrong_distribution_is_detected() {
    // The same samples against the distribution at another Gamma must fail the chi-square
    // test: the test has the power to see a wrong replica coupling.
    let ising = random_problem(3, 1.0, 11);
    let wrong =
        replica_distribution(&TrotterHamiltonian::new(&ising, 2, 1.0, 0.6).unwrap()).unwrap();
    let annealer =
        Annealer::new(fixed_point(2, 1.0, 0.8, 40_000, 60, SweepOrder::Sequential)).unwrap();
    let samples = annealer.anneal(&ising, 2024).unwrap();
    let counts = histogram(samples.reads().map(<[i8]>::to_vec), 64);
    let (stat, dof) = chi_square(&counts, wrong.probabilities());
    eprintln!("wrong Gamma: chi-square {stat:.1} with {dof} dof");
    assert!(
        stat > chi_square_threshold(dof),
        "chi-square {stat:.1} with {dof} dof"
    );
}

#[test]
fn the_f32_kernels_sample_the_same_equilibrium() {
    // `precision = "f32"` rounds h, J and the fields to f32 (relative 6e-8) and keeps decisions
    // exact for the f32 energy change: a bias of order 1e-7 in the acceptance probabilities,
    // far below what 40 000 reads can see; a gross error (a wrong uniform, band or refresh)
    // would fail these tests as the wrong-Gamma test fails.
    let ising = random_problem(3, 1.0, 11);
    let (beta, gamma) = (1.0, 0.8);
    let exact =
        replica_distribution(&TrotterHamiltonian::new(&ising, 2, beta, gamma).unwrap()).unwrap();
    for sweep in ALL_ORDERS {
        let mut params = fixed_point(2, beta, gamma, 40_000, 60, sweep);
        params.precision = sqa::Precision::F32;
        let samples = Annealer::new(params).unwrap().anneal(&ising, 2025).unwrap();
        check_equilibrium(&exact, &samples, &format!("f32, 3 x 2, {sweep:?}"));
    }
    let classical = random_problem(5, 0.7, 3);
    let exact = BoltzmannDistribution::of_ising(&classical, 0.9).unwrap();
    for sweep in ALL_ORDERS {
        let mut params = fixed_point(1, 0.9, 0.0, 40_000, 40, sweep);
        params.precision = sqa::Precision::F32;
        let samples = Annealer::new(params)
            .unwrap()
            .anneal(&classical, 98)
            .unwrap();
        check_equilibrium(&exact, &samples, &format!("f32, classical, {sweep:?}"));
    }
}
