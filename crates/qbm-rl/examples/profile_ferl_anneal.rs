//! The anneals of FERL Q-values at the paper's setting, for instruction-level profiling:
//! `valgrind --tool=callgrind target/release/examples/profile_ferl_anneal 100` (anneals;
//! `READS=8` for another number of reads).

use qbm_rl::{FerlAgent, FerlConfig, agent_rng};
use sqa::{AnnealParameters, Annealer};

fn main() -> anyhow::Result<()> {
    let anneals: u64 = std::env::args().nth(1).map_or(Ok(100), |s| s.parse())?;
    let mut params = AnnealParameters::paper_ferl_simulated_annealing();
    if let Some(reads) = std::env::var("READS").ok().and_then(|r| r.parse().ok()) {
        params.num_reads = reads;
    }
    let annealer = Annealer::new(params)?;
    let mut rng = agent_rng(2022, 0);
    let agent = FerlAgent::new(FerlConfig::default().with_paper_beta(), 1, 2, &mut rng)?;
    let problem = agent
        .qbm()
        .sampled_problem(&[0.3, 1.0], FerlConfig::default().q_model)?;
    let degrees: Vec<usize> = (0..problem.num_spins())
        .map(|j| problem.degree(j))
        .collect();
    println!("{} spins, degrees {degrees:?}", problem.num_spins());
    let start = std::time::Instant::now();
    let mut lowest = f64::INFINITY;
    for seed in 0..anneals {
        let samples = annealer.anneal(&problem, seed)?;
        lowest = lowest.min(samples.lowest().map_or(f64::INFINITY, |(_, e)| e));
    }
    let per = start.elapsed().as_secs_f64() / anneals as f64;
    println!("lowest energy {lowest}, {:.1} us per anneal", per * 1e6);
    Ok(())
}
