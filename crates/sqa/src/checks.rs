//! Tests that need the kernel's internals: every accepted flip checked against recomputation,
//! and bitwise determinism across thread counts.

use ising_model::{Ising, TrotterHamiltonian};
use proptest::prelude::*;

use crate::kernel::FlipObserver;
use crate::layout::Replicas;
use crate::params::Step;
use crate::real::Real;
use crate::{AnnealParameters, Annealer, Annealing, Kernel, Schedule, SweepOrder};

/// Recomputes `H_eff` before and after every accepted flip, and every cached local field.
struct Recompute {
    ising: Ising,
    replicas: usize,
    flips: usize,
    /// Relative tolerance of `dE` and absolute tolerance of a cached field.
    tolerance: (f64, f64),
}

impl FlipObserver for Recompute {
    fn accepted<R: Real>(&mut self, state: &Replicas<R>, step: &Step, index: usize, delta: f64) {
        let n = self.ising.num_spins();
        let after: Vec<i8> = state
            .spins
            .iter()
            .map(|&s| if s > R::ZERO { 1 } else { -1 })
            .collect();
        let mut before = after.clone();
        before[index] = -before[index];
        let beta = if self.replicas == 1 { 1.0 } else { step.beta };
        let h = TrotterHamiltonian::new(&self.ising, self.replicas, beta, step.gamma).unwrap();
        let expected = h.energy(&after).unwrap() - h.energy(&before).unwrap();
        assert!(
            (delta - expected).abs() <= self.tolerance.0 * (1.0 + expected.abs()),
            "flip {}: kernel dE {delta}, recomputed {expected}",
            self.flips
        );
        for (k, &cached) in state.field.iter().enumerate() {
            let slice = &after[(k / n) * n..(k / n + 1) * n];
            let field = self.ising.local_field(slice, k % n).unwrap();
            let cached = cached.to_f64();
            assert!(
                (cached - field).abs() < self.tolerance.1,
                "field of {k}: cached {cached}, true {field}"
            );
        }
        self.flips += 1;
    }
}

fn parameters(
    replicas: usize,
    sweep: SweepOrder,
    reads: usize,
    threads: usize,
) -> AnnealParameters {
    let annealing = if replicas == 1 {
        Annealing::Temperature {
            temperature: Schedule::Geometric {
                start: 5.0,
                end: 0.05,
            },
        }
    } else {
        Annealing::TransverseField {
            beta: 2.0,
            gamma: Schedule::Linear {
                start: 3.0,
                end: 0.0,
            },
        }
    };
    AnnealParameters {
        precision: Default::default(),
        num_reads: reads,
        replicas,
        steps: 30,
        sweeps_per_step: 1,
        sweep,
        threads,
        annealing,
    }
}

/// The statistical tests' helpers, shared with the unit tests here.
#[path = "../tests/common/mod.rs"]
mod common;
use common::random_problem;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn every_accepted_flip_matches_recomputation(
        n in 1usize..10,
        replicas in 1usize..5,
        random_site in any::<bool>(),
        single in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let ising = random_problem(n, 0.5, seed);
        let sweep = if random_site { SweepOrder::RandomSite } else { SweepOrder::Sequential };
        let mut params = parameters(replicas, sweep, 2, 1);
        // f64: rounding only. f32, worst case (linear, not a random walk): a field is
        // recomputed every 16 steps and between recomputations takes at most one update per
        // neighbour per sweep (n < 10: at most 9 x 16 = 144), each rounded by at most
        // 2^-24 |field| <= 6e-8 x 10 (|h| + sum |J| < 10), so 8.6e-5; the f32 couplings differ
        // from the problem's by at most 9 x 6e-8. Below 1e-4 in a field, and dE = 2 |field| / N_r
        // + replica terms stays within 2e-4 (1 + |dE|).
        let tolerance = if single {
            params.precision = crate::Precision::F32;
            (2e-4, 1e-4)
        } else {
            (1e-10, 1e-9)
        };
        let annealer = Annealer::new(params).unwrap();
        // The observer asserts on every accepted flip; `the_check_really_runs` shows that
        // observers are called.
        let set = annealer
            .run(&ising, seed, None, Some(Kernel::Scalar), &mut || Recompute { ising: ising.clone(), replicas, flips: 0, tolerance })
            .unwrap();
        prop_assert_eq!(set.num_reads(), 2);
    }
}

/// `ising` relabelled by its colouring, ghosts included: the problem the colour kernel's
/// observers see.
fn padded_problem(ising: &Ising) -> Ising {
    let colouring = crate::colour::Colouring::of(ising);
    let h = colouring
        .spin_at
        .iter()
        .map(|s| s.map_or(0.0, |i| ising.h()[i]))
        .collect();
    let couplings = ising
        .couplings()
        .iter()
        .map(|c| (colouring.position[c.i], colouring.position[c.j], c.value));
    Ising::new(h, couplings).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn every_colour_class_flip_matches_recomputation(
        n in 1usize..12,
        density in 0.1f64..1.0,
        replicas in 1usize..5,
        single in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let ising = random_problem(n, density, seed);
        let mut params = parameters(replicas, SweepOrder::ColourClasses, 2, 1);
        // As in the other orders' check (n < 12 neighbours, 16 steps between refreshes: at
        // most 11 x 16 rounded updates of 6e-8 x 12 each in f32).
        let tolerance = if single {
            params.precision = crate::Precision::F32;
            (2e-4, 1.5e-4)
        } else {
            (1e-10, 1e-9)
        };
        let annealer = Annealer::new(params).unwrap();
        let padded = padded_problem(&ising);
        let set = annealer
            .run(&ising, seed, None, Some(Kernel::Scalar), &mut || Recompute { ising: padded.clone(), replicas, flips: 0, tolerance })
            .unwrap();
        prop_assert_eq!(set.num_reads(), 2);
        // The result is the padded state read back in the problem's order: its energies are
        // the problem's.
        for (stack, &e) in set.reads().zip(set.energies()) {
            let h = TrotterHamiltonian::new(&ising, replicas, if replicas == 1 { 1.0 } else { 2.0 }, 0.0).unwrap();
            prop_assert!((h.energy(stack).unwrap() - e).abs() < 1e-9);
        }
    }
}

#[test]
fn every_colour_kernel_equals_the_baseline_kernel_bit_for_bit() {
    use crate::kernel::Unobserved;
    let sparse = random_problem(21, 0.25, 4);
    let chimera = {
        let graph = ising_model::topology::Chimera::new(2, 2, 4)
            .unwrap()
            .graph();
        let mut couplings = Vec::new();
        for (k, &(a, b)) in graph.edges().iter().enumerate() {
            couplings.push((a, b, ((k * 37 % 19) as f64 - 9.0) / 9.0));
        }
        let h = (0..32)
            .map(|i| ((i * 13 % 11) as f64 - 5.0) / 10.0)
            .collect();
        Ising::new(h, couplings).unwrap()
    };
    let kernels = Kernel::available();
    eprintln!("kernels on this CPU: {kernels:?}");
    for (name, ising) in [("sparse", &sparse), ("chimera", &chimera)] {
        let n = ising.num_spins();
        for (replicas, reads, precision) in [
            (1, 3, crate::Precision::F64),
            (2, 2, crate::Precision::F64),
            (5, 1, crate::Precision::F64),
            (1, 2, crate::Precision::F32),
            (3, 2, crate::Precision::F32),
        ] {
            let mut p = parameters(replicas, SweepOrder::ColourClasses, reads, 1);
            p.precision = precision;
            p.steps = 40;
            let annealer = Annealer::new(p).unwrap();
            for initial in [None, Some(vec![-1i8; n * replicas])] {
                let baseline = annealer
                    .run(
                        ising,
                        3,
                        initial.as_deref(),
                        Some(Kernel::Scalar),
                        &mut || Unobserved,
                    )
                    .unwrap();
                for &kernel in &kernels {
                    let other = annealer
                        .run(ising, 3, initial.as_deref(), Some(kernel), &mut || {
                            Unobserved
                        })
                        .unwrap();
                    assert_eq!(
                        baseline, other,
                        "{name}, {kernel:?}, {replicas} replicas, {precision:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_check_really_runs() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static FLIPS: AtomicUsize = AtomicUsize::new(0);
    struct Count;
    impl FlipObserver for Count {
        fn accepted<R: Real>(&mut self, _: &Replicas<R>, _: &Step, _: usize, _: f64) {
            FLIPS.fetch_add(1, Ordering::Relaxed);
        }
    }
    let ising = random_problem(6, 0.5, 1);
    let annealer = Annealer::new(parameters(3, SweepOrder::Sequential, 4, 2)).unwrap();
    annealer
        .run(&ising, 5, None, Some(Kernel::Scalar), &mut || Count)
        .unwrap();
    // 4 reads x 30 steps x 18 attempts, at a high transverse field early on: many flips.
    assert!(FLIPS.load(Ordering::Relaxed) > 100);
}

#[test]
fn identical_for_any_thread_count() {
    let ising = random_problem(24, 0.3, 9);
    for (replicas, sweep) in [
        (1, SweepOrder::RandomSite),
        (4, SweepOrder::Sequential),
        (3, SweepOrder::RandomSite),
        (1, SweepOrder::ColourClasses),
        (3, SweepOrder::ColourClasses),
    ] {
        let one = Annealer::new(parameters(replicas, sweep, 13, 1))
            .unwrap()
            .anneal(&ising, 77)
            .unwrap();
        for threads in [2, 8] {
            let many = Annealer::new(parameters(replicas, sweep, 13, threads))
                .unwrap()
                .anneal(&ising, 77)
                .unwrap();
            assert_eq!(
                one, many,
                "{threads} threads, {replicas} replicas, {sweep:?}"
            );
            let mut single = parameters(replicas, sweep, 13, threads);
            single.precision = crate::Precision::F32;
            let mut single_one = single.clone();
            single_one.threads = 1;
            assert_eq!(
                Annealer::new(single).unwrap().anneal(&ising, 77).unwrap(),
                Annealer::new(single_one)
                    .unwrap()
                    .anneal(&ising, 77)
                    .unwrap(),
                "f32, {threads} threads, {replicas} replicas, {sweep:?}"
            );
        }
        let other_seed = Annealer::new(parameters(replicas, sweep, 13, 1))
            .unwrap()
            .anneal(&ising, 78)
            .unwrap();
        assert_ne!(one.spins(), other_seed.spins());
    }
}

#[test]
fn initial_states_are_checked_and_used() {
    let ising = random_problem(5, 0.5, 3);
    let mut p = parameters(2, SweepOrder::Sequential, 3, 1);
    p.annealing = Annealing::TransverseField {
        beta: 1e-3,
        gamma: Schedule::Linear {
            start: 1.0,
            end: 1.0,
        },
    };
    p.steps = 1;
    let annealer = Annealer::new(p).unwrap();
    assert!(annealer.anneal_from(&ising, 1, &[1, 1, 1]).is_err());
    let err = annealer
        .anneal_from(&ising, 1, &[1, 1, 0, 1, 1])
        .unwrap_err();
    assert!(err.to_string().contains("spin 2 is 0"), "{err}");
    assert!(annealer.anneal_from(&ising, 1, &[1; 10]).is_ok());
    let empty = Ising::new(vec![], []).unwrap();
    let set = annealer.anneal(&empty, 1).unwrap();
    assert_eq!(set.num_reads(), 3);
    assert_eq!(crate::layout::Layout::<f64>::new(&ising).num_spins(), 5);
}

#[test]
fn lane_kernel_equals_scalar_kernel_bit_for_bit() {
    use crate::kernel::Unobserved;
    let ising = random_problem(20, 0.3, 4);
    let cold = Annealing::Temperature {
        temperature: Schedule::Linear {
            start: 3.0,
            end: 0.0,
        },
    };
    use SweepOrder::{RandomSite, Sequential};
    // Random-site sweeps run in lanes too: 8 reads fill a narrow block, 16 a wide one, 24 one
    // of each, 25 two wide ones with spare lanes.
    let configs = [
        (1, 8, None, Sequential),
        (1, 17, Some(cold.clone()), Sequential),
        (2, 9, None, Sequential),
        (3, 16, None, Sequential),
        (5, 24, None, Sequential),
        (1, 16, None, RandomSite),
        (1, 25, Some(cold.clone()), RandomSite),
        (1, 7, None, RandomSite),
        (1, 8, Some(cold.clone()), RandomSite),
        (2, 16, None, RandomSite),
        (3, 24, None, RandomSite),
        (5, 9, None, RandomSite),
    ];
    let precisions = [crate::Precision::F64, crate::Precision::F32];
    for ((replicas, reads, annealing, sweep), precision) in configs
        .into_iter()
        .flat_map(|c| precisions.map(|p| (c.clone(), p)))
    {
        let mut p = parameters(replicas, sweep, reads, 1);
        p.precision = precision;
        // 40 steps: the f32 kernels recompute their fields exactly twice on the way.
        p.steps = 40;
        if let Some(a) = annealing {
            p.annealing = a;
        }
        let annealer = Annealer::new(p).unwrap();
        for initial in [None, Some(vec![1i8; 20 * replicas])] {
            let scalar = annealer
                .run(
                    &ising,
                    3,
                    initial.as_deref(),
                    Some(Kernel::Scalar),
                    &mut || Unobserved,
                )
                .unwrap();
            // Every lane kernel this CPU runs, forced (so random sites run in lanes for any
            // number of reads), and the annealer's own choice.
            let forced = Kernel::available().into_iter().skip(1).map(Some);
            for kernel in forced.chain([None]) {
                let lanes = annealer
                    .run(&ising, 3, initial.as_deref(), kernel, &mut || Unobserved)
                    .unwrap();
                assert_eq!(
                    scalar, lanes,
                    "{replicas} replicas, {reads} reads, {precision:?}, {sweep:?}, {kernel:?}"
                );
            }
        }
    }
}

#[test]
fn huge_couplings_agree_with_the_scalar_kernel_and_overflowing_ones_are_refused() {
    use crate::kernel::Unobserved;
    // `2 J` overflowing f64 (J = 1e308) is refused by `Ising::new` (energy changes would be
    // infinite), so every problem the kernels see has finite `2 J`; the largest kind of value
    // left (1e300) still anneals identically in lanes and in the scalar kernel.
    let refused = Ising::new(vec![0.5, -0.25], [(0, 1, 1e308)]).unwrap_err();
    assert!(refused.to_string().contains("h and J"), "{refused}");
    let ising = Ising::new(
        vec![0.5, -0.25, 0.0, 1.0],
        [(0, 1, 1e300), (1, 2, -1.0), (2, 3, 0.5), (0, 3, -0.75)],
    )
    .unwrap();
    let mut p = parameters(3, SweepOrder::Sequential, 16, 1);
    let annealer = Annealer::new(p.clone()).unwrap();
    let scalar = annealer
        .run(&ising, 5, None, Some(Kernel::Scalar), &mut || Unobserved)
        .unwrap();
    for kernel in Kernel::available() {
        let lanes = annealer
            .run(&ising, 5, None, Some(kernel), &mut || Unobserved)
            .unwrap();
        assert_eq!(scalar.spins(), lanes.spins(), "{kernel:?}");
    }
    // f32 cannot hold J = 1e300 at all: a clear error instead of infinite fields.
    p.precision = crate::Precision::F32;
    let err = Annealer::new(p).unwrap().anneal(&ising, 5).unwrap_err();
    assert_eq!(
        err.to_string(),
        "precision: J[0, 1] = 1e300 overflows f32; choose precision = \"f64\" or rescale the problem"
    );
}
