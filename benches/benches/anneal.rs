//! Anneals (100 steps of one sequential sweep, one thread) of random Chimera problems, for SA
//! (1 replica) and SQA (5 Trotter slices), with 1 read (a lane block with spare lanes, about
//! what the scalar kernel costs) and 16 reads (the paper's count; one lane block of 16 reads),
//! in `f64` and, for 16 reads, `f32`. Throughput
//! is in spin updates (Metropolis attempts on one spin of one replica), so criterion's
//! "elements per second" inverts to nanoseconds per spin update.

use std::hint::black_box;

use benches::{bench_parameters, random_chimera_problem};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sqa::{Annealer, Precision};

fn anneal(c: &mut Criterion) {
    let steps = 100;
    let mut group = c.benchmark_group("anneal_100_steps");
    for (m, n) in [(1, 2), (4, 4), (16, 16)] {
        let ising = random_chimera_problem(m, n, 7).expect("valid problem");
        let cases = [(1, 1), (5, 1), (1, 16), (5, 16)].map(|(r, n)| (r, n, Precision::F64));
        let single = [(1, 16, Precision::F32), (5, 16, Precision::F32)];
        for (replicas, reads, precision) in cases.into_iter().chain(single) {
            let mut params = bench_parameters(replicas, steps, reads);
            params.precision = precision;
            let annealer = Annealer::new(params).expect("valid parameters");
            let updates = (reads * steps * replicas * ising.num_spins()) as u64;
            group.throughput(Throughput::Elements(updates));
            let name = format!("chimera_{m}x{n}x4_replicas_{replicas}_reads_{reads}_{precision:?}");
            group.bench_function(name, |b| {
                let mut seed = 0u64;
                b.iter(|| {
                    seed += 1;
                    annealer.anneal(black_box(&ising), seed).expect("anneal")
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, anneal);
criterion_main!(benches);
