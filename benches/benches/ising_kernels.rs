//! Energies and flip deltas of the Ising and replica Hamiltonians on Chimera problems.
//!
//! These are the reference (validated, allocation-free) evaluations that the annealer's hot
//! loop is tested against; the annealer's own benchmarks will sit beside this file.

use std::hint::black_box;

use benches::{random_chimera_problem, random_spins};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use ising_model::TrotterHamiltonian;

fn energies(c: &mut Criterion) {
    let mut group = c.benchmark_group("ising_energy");
    for (m, n) in [(1, 2), (4, 4), (16, 16)] {
        let ising = random_chimera_problem(m, n, 7).expect("valid problem");
        let spins = random_spins(ising.num_spins(), 8);
        group.throughput(Throughput::Elements(ising.couplings().len() as u64));
        group.bench_function(format!("chimera_{m}x{n}x4"), |b| {
            b.iter(|| ising.energy(black_box(&spins)).expect("valid spins"))
        });
    }
    group.finish();
}

fn replica_flip_deltas(c: &mut Criterion) {
    let mut group = c.benchmark_group("trotter_flip_delta");
    let ising = random_chimera_problem(4, 4, 7).expect("valid problem");
    let trotter = TrotterHamiltonian::new(&ising, 5, 1.0, 1.0).expect("valid parameters");
    let stack = random_spins(trotter.stack_len(), 9);
    group.throughput(Throughput::Elements(ising.num_spins() as u64));
    group.bench_function("chimera_4x4x4_5_replicas_one_slice", |b| {
        b.iter(|| {
            (0..ising.num_spins())
                .map(|j| {
                    trotter
                        .flip_delta(black_box(&stack), 2, j)
                        .expect("in range")
                })
                .sum::<f64>()
        })
    });
    group.finish();
}

criterion_group!(kernels, energies, replica_flip_deltas);
criterion_main!(kernels);
