//! One anneal of a random Chimera problem, for instruction-level profiling:
//! `valgrind --tool=callgrind target/release/examples/profile_anneal 16 5 100`
//! (cells per side, replicas, steps). `CALLS=N` repeats the call N times (seeds 1..=N), for the
//! per-call work around the sweeps.

use benches::{bench_parameters, random_chimera_problem};
use sqa::Annealer;

fn main() -> anyhow::Result<()> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let (cells, replicas, steps) = match args.as_slice() {
        [c, r, s] => (*c, *r, *s),
        _ => anyhow::bail!("usage: profile_anneal CELLS REPLICAS STEPS"),
    };
    let ising = random_chimera_problem(cells, cells, 7)?;
    let reads = std::env::var("READS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(16);
    let mut params = bench_parameters(replicas, steps, reads);
    match std::env::var("SWEEP").as_deref() {
        Ok("random-site") => params.sweep = sqa::SweepOrder::RandomSite,
        Ok("colour-classes") => params.sweep = sqa::SweepOrder::ColourClasses,
        _ => {}
    }
    if std::env::var("PRECISION").is_ok_and(|p| p == "f32") {
        params.precision = sqa::Precision::F32;
    }
    params.threads = std::env::var("THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(1);
    let annealer = Annealer::new(params)?;
    let calls: u64 = std::env::var("CALLS")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(1);
    for seed in 1..=calls {
        let samples = annealer.anneal(&ising, seed)?;
        if seed == calls {
            println!("lowest energy {:?}", samples.lowest());
        }
    }
    Ok(())
}
