//! Simulated annealing finds the exact ground state (from brute force) of random problems.

#![allow(clippy::unwrap_used)]

use crate::common;

use common::random_problem;
use ising_model::exact::ground_states;
use sqa::{AnnealParameters, Annealer, Annealing, Schedule, SweepOrder};

/// 20 random dense problems (12 to 16 spins, h and J uniform in [-1, 1], half of all pairs
/// coupled), 100 reads each, 1000 sweeps with beta geometric from 0.1 to 100.
///
/// Thresholds: on this ensemble the annealer hits the ground state in about 86 % (sequential)
/// and 82 % (random-site) of all 2000 reads. Some instances are hard for any SA (a low excited
/// state in a wide basin far from the ground state): on the hardest of the earlier probes,
/// dwave-samplers' SimulatedAnnealingSampler hit the ground state in 15-20 % of reads, as
/// this annealer did. A binomial proportion over 2000 reads has a standard error below 1 %,
/// so a required 75 % overall lies more than 6 standard errors below what a correct annealer
/// achieves, and every instance must be solved by at least one of its 100 reads (the hardest
/// here succeed in about 40 % of reads, so a correct annealer misses one with odds 0.6^100).
#[test]
fn simulated_annealing_finds_the_ground_state_in_most_reads() {
    for sweep in [
        SweepOrder::Sequential,
        SweepOrder::RandomSite,
        SweepOrder::ColourClasses,
    ] {
        let annealer = Annealer::new(AnnealParameters {
            precision: Default::default(),
            num_reads: 100,
            replicas: 1,
            steps: 1000,
            sweeps_per_step: 1,
            sweep,
            threads: 0,
            annealing: Annealing::InverseTemperature {
                beta: Schedule::Geometric {
                    start: 0.1,
                    end: 100.0,
                },
            },
        })
        .unwrap();
        let mut hits_per_problem = Vec::new();
        for p in 0..20u64 {
            let ising = random_problem(12 + (p as usize % 5), 0.5, 2000 + p);
            let ground = ground_states(&ising).unwrap();
            let samples = annealer.anneal(&ising, p).unwrap();
            let tolerance = 1e-9 * (1.0 + ground.energy.abs());
            let hits = samples
                .energies()
                .iter()
                .filter(|&&e| e <= ground.energy + tolerance)
                .count();
            // A read reported at the ground energy is a ground state, spin for spin.
            if let Some(r) = samples
                .energies()
                .iter()
                .position(|&e| e <= ground.energy + tolerance)
            {
                assert!(
                    ground
                        .states
                        .iter()
                        .any(|s| s.as_slice() == samples.read(r))
                );
            }
            hits_per_problem.push(hits);
        }
        let total: usize = hits_per_problem.iter().sum();
        eprintln!(
            "{sweep:?}: ground-state hits per problem {hits_per_problem:?}, total {total} / 2000"
        );
        assert!(
            total >= 1500,
            "{sweep:?}: {total} of 2000 reads at the ground state"
        );
        assert!(
            hits_per_problem.iter().all(|&h| h > 0),
            "{sweep:?}: {hits_per_problem:?}"
        );
    }
}
