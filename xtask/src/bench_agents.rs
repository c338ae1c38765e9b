//! `cargo xtask bench-agents`: the paper's agent workloads timed end to end as the studies run
//! them, one thread, beside the pure anneal of the same problem (the overhead ratio: agent call
//! time over anneal time; for a training, over the time it spent inside the annealer, measured
//! in the same run) and the same anneals by openjij and dwave-samplers in the same run
//! (their Python call overhead included, as a user pays it).
//!
//! Workloads: one FERL Q-value at the paper's setting (simulated annealing, 16 reads x 180
//! steps on 16 hidden units) and a 50-step FERL training on TT24; one Q-value of the hybrid
//! agent's critic at each Study B setting (the paper's text: 128 hidden x 5 Trotter slices, one
//! read, colour-class sweeps, and the same with sequential sweeps; the authors' code: 72 hidden,
//! one replica as SA; QPU-like: 10 reads of 128 x 5) and a 50-interaction training of the hybrid
//! agent (per update, with the anneals it spent).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use beamline_envs::{Awake, Env, Tt24};
use ising_model::Ising;
use qbm_rl::{Context, FerlAgent, FerlConfig, HybridActorCritic, QbmCritic, Trainer, agent_rng};
use sqa::{AnnealParameters, Annealer, SweepOrder};

use crate::bench_peers::{Case, PeerArgs};

/// Arguments of `bench-agents`.
#[derive(clap::Args)]
pub struct Args {
    /// Fewer repetitions (a quick look, not a measurement).
    #[arg(long)]
    quick: bool,
    #[command(flatten)]
    peers: PeerArgs,
}

/// One timed workload: the agent's call, the pure anneals it needs, and the peer's anneal.
struct Row {
    name: String,
    /// Seconds per agent call.
    call: f64,
    /// Seconds of pure anneals per agent call: the annealer alone on the same problem (a
    /// Q-value), or the time the training spent inside the annealer (a training).
    anneal: f64,
    /// The anneal the peers repeat, where one applies: (problem name, case).
    peer: Option<Case>,
}

/// Best mean seconds per call of `f` over `repeats` rounds of `calls` calls.
fn time_per_call(
    repeats: usize,
    calls: usize,
    mut f: impl FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<f64> {
    f()?; // warm-up: allocations, page faults, CPU feature detection
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let start = Instant::now();
        for _ in 0..calls {
            f()?;
        }
        best = best.min(start.elapsed().as_secs_f64() / calls as f64);
    }
    Ok(best)
}

/// The fastest of `repeats` runs of the same training by `f` (after one for warm-up): its wall
/// seconds and what `f` returned for it (its log: anneals and the time inside the sampler), so
/// that the overhead ratio compares the two clocks of one run.
fn time_training<T>(
    repeats: usize,
    mut f: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<(f64, T)> {
    let mut timed = || -> anyhow::Result<(f64, T)> {
        let start = Instant::now();
        let value = f()?;
        Ok((start.elapsed().as_secs_f64(), value))
    };
    timed()?;
    let mut best = timed()?;
    for _ in 1..repeats {
        let run = timed()?;
        if run.0 < best.0 {
            best = run;
        }
    }
    Ok(best)
}

/// Seconds per anneal of `problem` by `annealer` alone, a new seed each call.
fn pure_anneal(annealer: &Annealer, problem: &Ising, reps: (usize, usize)) -> anyhow::Result<f64> {
    let mut seed = 0;
    time_per_call(reps.0, reps.1, || {
        seed += 1;
        std::hint::black_box(annealer.anneal(problem, seed)?);
        Ok(())
    })
}

/// A Study B config from `configs/`.
fn study_b(name: &str) -> anyhow::Result<studies::study_b::StudyConfig> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../configs/{name}.toml"));
    studies::kind::load::<studies::study_b::Kind>(&path)
}

/// The peer case of a problem annealed with `params` (openjij for SQA, dwave-samplers for SA).
fn peer_case(problem: &str, params: &AnnealParameters, repeats: usize) -> Case {
    let quantum = params.replicas > 1;
    Case {
        problem: problem.into(),
        sampler: if quantum { "sqa" } else { "sa" }.into(),
        replicas: params.replicas,
        reads: params.num_reads,
        sweeps: params.steps * params.sweeps_per_step,
        repeats,
        seconds: 0.0,
    }
}

/// One FERL Q-value at the paper's setting, and the pure anneal of its problem.
fn ferl_q_value(reps: (usize, usize), problems: &mut Vec<(String, Ising)>) -> anyhow::Result<Row> {
    let params = AnnealParameters::paper_ferl_simulated_annealing();
    let annealer = Annealer::new(params.clone())?;
    let mut rng = agent_rng(2022, 0);
    let agent = FerlAgent::new(FerlConfig::default().with_paper_beta(), 1, 2, &mut rng)?;
    let state = [0.3];
    // Two actions per call: one Q-value each.
    let call = time_per_call(reps.0, reps.1, || {
        std::hint::black_box(agent.q_values(&state, &annealer, &mut rng)?);
        Ok(())
    })? / 2.0;
    let problem = agent
        .qbm()
        .sampled_problem(&[0.3, 1.0], FerlConfig::default().q_model)?;
    let anneal = pure_anneal(&annealer, &problem, reps)?;
    problems.push(("ferl".into(), problem));
    Ok(Row {
        name: "FERL Q-value (paper: SA, 16 reads x 180 steps, 16 hidden)".into(),
        call,
        anneal,
        peer: Some(peer_case("ferl", &params, reps.0 * reps.1)),
    })
}

/// A 50-step FERL training on TT24 with the paper's annealer, and the time it spent annealing.
fn ferl_training(repeats: usize) -> anyhow::Result<Row> {
    let annealer = Annealer::new(AnnealParameters::paper_ferl_simulated_annealing())?;
    let config = FerlConfig::default().with_paper_beta();
    let (call, log) = time_training(repeats, || {
        let mut rng = agent_rng(2022, 0);
        let mut env = Tt24::paper()?;
        let mut agent = FerlAgent::new(config.clone(), 1, 2, &mut rng)?;
        let mut trainer = Trainer::new(&mut env, 50).with_sampler(&annealer);
        Ok(trainer.train(&mut agent, &mut rng, &mut ())?)
    })?;
    Ok(Row {
        name: format!("FERL training, 50 steps ({} anneals)", log.anneals),
        call,
        anneal: log.sampler_seconds,
        peer: None,
    })
}

/// One Q-value of the hybrid agent's critic under a Study B config, and the pure anneal of its
/// problem.
fn critic_q_value(
    label: &str,
    config: &studies::study_b::StudyConfig,
    reps: (usize, usize),
    problems: &mut Vec<(String, Ising)>,
) -> anyhow::Result<Row> {
    let annealer = Annealer::new(config.annealer.clone())?;
    let env = Awake::new(config.awake.clone())?;
    let (dim_s, dim_a) = (
        env.observation_space().dimension(),
        env.action_space().dimension(),
    );
    let mut rng = agent_rng(2022, 1);
    let critic = QbmCritic::new(config.hybrid.critic.clone(), dim_s, dim_a, &mut rng)?;
    let state = vec![vec![0.2; dim_s]];
    let action = vec![vec![-0.1; dim_a]];
    let call = time_per_call(reps.0, reps.1, || {
        let mut cx = Context::new(Some(&annealer), &mut rng);
        std::hint::black_box(critic.q_values(&state, &action, &mut cx)?);
        Ok(())
    })?;
    let visible: Vec<f64> = state[0].iter().chain(&action[0]).copied().collect();
    let problem = critic
        .qbm()
        .sampled_problem(&visible, config.hybrid.critic.q_model)?;
    let anneal = pure_anneal(&annealer, &problem, reps)?;
    let p = &config.annealer;
    let name = format!(
        "critic Q-value, {label} ({} hidden x {} replicas, {} read(s), {} steps, {})",
        problem.num_spins(),
        p.replicas,
        p.num_reads,
        p.steps,
        sweep_name(p.sweep)
    );
    let key = format!("critic-{}", problems.len());
    problems.push((key.clone(), problem));
    Ok(Row {
        name,
        call,
        anneal,
        peer: Some(peer_case(&key, p, reps.0 * reps.1)),
    })
}

fn sweep_name(sweep: SweepOrder) -> &'static str {
    match sweep {
        SweepOrder::Sequential => "sequential",
        SweepOrder::RandomSite => "random sites",
        SweepOrder::ColourClasses => "colour classes",
    }
}

/// A 50-interaction training of the hybrid agent under a Study B config (its random fraction),
/// per update, and the time it spent annealing.
fn hybrid_training(
    label: &str,
    config: &studies::study_b::StudyConfig,
    repeats: usize,
) -> anyhow::Result<Row> {
    let annealer = Annealer::new(config.annealer.clone())?;
    let interactions = 50;
    let (seconds, (log, updates)) = time_training(repeats, || {
        let mut rng = agent_rng(config.settings.seed, 0);
        let mut env = Awake::new(config.awake.clone())?;
        let (dim_s, dim_a) = (
            env.observation_space().dimension(),
            env.action_space().dimension(),
        );
        let mut hybrid = config.hybrid.clone();
        hybrid.agent.random_steps = (config.random_fraction * interactions as f64).ceil() as usize;
        let mut agent = HybridActorCritic::hybrid(hybrid, dim_s, dim_a, &mut rng)?;
        let mut trainer = Trainer::new(&mut env, interactions).with_sampler(&annealer);
        trainer.train(&mut agent, &mut rng, &mut ())?;
        trainer.end_training(&mut agent, &mut rng)?;
        Ok((trainer.log(), agent.num_updates()))
    })?;
    let per_update = |x: f64| x / updates.max(1) as f64;
    Ok(Row {
        name: format!(
            "hybrid A-C training update, {label} (50 interactions: {updates} updates, \
             {} anneals)",
            log.anneals
        ),
        call: per_update(seconds),
        anneal: per_update(log.sampler_seconds),
        peer: None,
    })
}

/// The table: agent call, pure anneal, overhead ratio, the peer's anneal and our speed-up.
fn report(rows: &[Row], peers: &[Case]) -> String {
    let mut text = String::from(
        "| workload | agent call | pure anneal | overhead ratio | peer | peer anneal | speed-up (peer / agent call) |\n\
         |---|---:|---:|---:|---|---:|---:|\n",
    );
    for row in rows {
        let theirs = row.peer.as_ref().and_then(|case| {
            peers
                .iter()
                .find(|p| p.problem == case.problem && p.reads == case.reads)
        });
        let (peer, peer_time, ratio) = match theirs {
            Some(p) => (
                p.sampler.clone(),
                duration(p.seconds),
                format!("{:.1}x", p.seconds / row.call),
            ),
            None => ("-".into(), "-".into(), "-".into()),
        };
        let _ = writeln!(
            text,
            "| {} | {} | {} | {:.2} | {peer} | {peer_time} | {ratio} |",
            row.name,
            duration(row.call),
            duration(row.anneal),
            row.call / row.anneal
        );
    }
    text
}

fn duration(seconds: f64) -> String {
    if seconds >= 1.0 {
        format!("{seconds:.2} s")
    } else if seconds >= 1e-3 {
        format!("{:.2} ms", seconds * 1e3)
    } else {
        format!("{:.1} us", seconds * 1e6)
    }
}

/// Times every workload (and the peers, unless told not to) and prints the table.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if cfg!(debug_assertions) {
        eprintln!(
            "bench-agents: a debug build; for numbers to report use `cargo xtask-release bench-agents`"
        );
    }
    let (reps, calls, trainings) = if args.quick { (2, 5, 1) } else { (5, 20, 3) };
    let mut problems = Vec::new();
    let mut rows = Vec::new();
    let ferl = ferl_q_value((reps, calls), &mut problems)?;
    rows.push(ferl_training(trainings)?);
    rows.insert(0, ferl);
    let paper_text = study_b("study-b")?;
    let mut sequential = paper_text.clone();
    sequential.annealer.sweep = SweepOrder::Sequential;
    let paper_code = study_b("study-b-paper-code")?;
    let mut qpu_like = paper_text.clone();
    qpu_like.annealer.num_reads = 10;
    qpu_like.annealer.sweep = SweepOrder::Sequential;
    for (label, config) in [
        ("paper text", &paper_text),
        ("paper text, sequential sweeps", &sequential),
        ("authors' code", &paper_code),
        ("QPU-like", &qpu_like),
    ] {
        let q = critic_q_value(label, config, (reps, calls), &mut problems)?;
        let training = if label.contains("sequential") {
            None
        } else {
            Some(hybrid_training(label, config, trainings)?)
        };
        rows.push(q);
        rows.extend(training);
    }
    let cases: Vec<Case> = rows.iter().filter_map(|r| r.peer.clone()).collect();
    let peers = args.peers.time("bench-agents", &cases, &problems)?;
    println!(
        "one thread; agent call and pure anneal: best mean of repeated calls; {}\n",
        crate::bench_peers::kernel_line()?
    );
    print!("{}", report(&rows, &peers));
    println!(
        "\noverhead ratio: agent call time / pure anneal time (a Q-value: the annealer alone on \
         the same problem; a training: the time the training spent inside the annealer, in the \
         same run), the rest being clamping, free energy, batching, the agent's own arithmetic; \
         peers: the same problem, reads and \
         sweeps (openjij SQASampler for SQA, dwave-samplers SA otherwise), Python call included"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_timed_training_is_one_of_the_runs_after_the_warm_up() {
        let mut calls = 0;
        let (seconds, run) = time_training(3, || {
            calls += 1;
            Ok(calls)
        })
        .unwrap();
        assert_eq!(calls, 4);
        assert!((2..=4).contains(&run), "{run}");
        assert!(seconds >= 0.0);
    }

    #[test]
    fn the_report_names_every_workload_and_its_ratios() {
        let rows = vec![
            Row {
                name: "a".into(),
                call: 2e-3,
                anneal: 1e-3,
                peer: Some(Case {
                    problem: "p".into(),
                    sampler: "sqa".into(),
                    replicas: 5,
                    reads: 1,
                    sweeps: 100,
                    repeats: 1,
                    seconds: 0.0,
                }),
            },
            Row {
                name: "b".into(),
                call: 1.5,
                anneal: 1.0,
                peer: None,
            },
        ];
        let peers = vec![Case {
            problem: "p".into(),
            sampler: "openjij-sqa".into(),
            replicas: 5,
            reads: 1,
            sweeps: 100,
            repeats: 1,
            seconds: 0.02,
        }];
        let text = report(&rows, &peers);
        assert!(
            text.contains("| a | 2.00 ms | 1.00 ms | 2.00 | openjij-sqa | 20.00 ms | 10.0x |"),
            "{text}"
        );
        assert!(
            text.contains("| b | 1.50 s | 1.00 s | 1.50 | - | - | - |"),
            "{text}"
        );
    }
}
