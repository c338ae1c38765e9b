//! `cargo xtask critic-terms`: the hybrid critic's Q-value taken apart, on a Study B config's
//! own sampler: which term of the free energy carries the state's value and which only the
//! anneal's noise, at each free-energy point asked for.
//!
//! For `--states` initial states of the config's line (random actions) and `--calls` fresh
//! sampler calls each, the same samples are evaluated at every `--betas` point (the config's
//! `free_energy_gamma`, or the sampler's), and each term of `Q` is reported with its **noise**
//! (the standard deviation over calls at one state, averaged over states: what a TD error
//! sees from a new anneal) and its **signal** (the standard deviation over states of the mean
//! over calls: what the critic can learn). With `Q = sign (<E>/N_r - w_plus <overlap> - S /
//! beta + c)` the terms are the slices' energy, the replica coupling's term, the entropy's
//! and the Trotter constant (`c`, where the model keeps it). The TD update's gradient
//! `v_i <h_j>` is the same at every beta: beta acts on learning only through these terms.

use anyhow::Context as _;
use beamline_envs::Env;
use ising_model::SampleSet;
use qbm_rl::{ClampedQbm, FreeEnergyPoint, HybridActorCritic, QModel, QValue, Trainer};
use rand::{RngExt as _, SeedableRng as _};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::StudyB;
use crate::stats::{mean, sd};

/// What `critic-terms` probes.
#[derive(Debug, Clone)]
pub struct Request {
    /// A Study B config whose `[hybrid]` critic and sampler are probed.
    pub config: std::path::PathBuf,
    /// Free-energy inverse temperatures to evaluate the same samples at (default: the
    /// config's point only).
    pub betas: Vec<f64>,
    /// Initial states of the line (each with a random action).
    pub states: usize,
    /// Sampler calls per state.
    pub calls: usize,
    /// Train the hybrid agent for this many interactions first (as the study does; 0: the
    /// critic's initial weights).
    pub train: usize,
    /// Seed of the critic, the states, the actions and the sampler calls.
    pub seed: u64,
}

/// One term's samples: `values[state][call]`.
struct Term {
    name: &'static str,
    values: Vec<Vec<f64>>,
}

impl Term {
    fn new(name: &'static str, states: usize) -> Self {
        Term {
            name,
            values: vec![Vec::new(); states],
        }
    }

    /// (mean, noise, signal): the grand mean, the mean over states of the sd over calls, the
    /// sd over states of the mean over calls.
    fn stats(&self) -> (f64, f64, f64) {
        let means: Vec<f64> = self.values.iter().map(|v| mean(v)).collect();
        let noise = mean(&self.values.iter().map(|v| sd(v)).collect::<Vec<_>>());
        (mean(&means), noise, sd(&means))
    }
}

/// What the samples of one call look like, whatever the point.
#[derive(Default)]
struct Shape {
    distinct_stacks: Vec<f64>,
    distinct_slices: Vec<f64>,
    agreement: Vec<f64>,
    slice_energy_sd: Vec<f64>,
}

impl Shape {
    fn add(&mut self, samples: &SampleSet, sampled: &ising_model::Ising) -> anyhow::Result<()> {
        let (replicas, n) = (samples.num_replicas(), samples.num_spins());
        let stacks: Vec<&[i8]> = samples.reads().collect();
        let slices: Vec<&[i8]> = stacks.iter().flat_map(|s| s.chunks_exact(n)).collect();
        let distinct =
            |items: &[&[i8]]| items.iter().collect::<std::collections::HashSet<_>>().len() as f64;
        self.distinct_stacks.push(distinct(&stacks));
        self.distinct_slices.push(distinct(&slices));
        // The share of spins equal in neighbouring slices of a stack (the ring the replica
        // coupling runs over).
        if replicas > 1 {
            let mut agree = Vec::new();
            for stack in &stacks {
                for l in 0..replicas {
                    let (a, b) = (l * n, ((l + 1) % replicas) * n);
                    let same = (0..n).filter(|&j| stack[a + j] == stack[b + j]).count();
                    agree.push(same as f64 / n as f64);
                }
            }
            self.agreement.push(mean(&agree));
        }
        let energies = slices
            .iter()
            .map(|s| sampled.energy(s))
            .collect::<Result<Vec<_>, _>>()?;
        self.slice_energy_sd.push(sd(&energies));
        Ok(())
    }
}

/// The terms of one point, filled call by call.
struct PointTerms {
    beta: f64,
    w_plus: f64,
    terms: [Term; 5],
}

impl PointTerms {
    fn new(beta: f64, states: usize) -> Self {
        PointTerms {
            beta,
            w_plus: 0.0,
            terms: [
                Term::new("slices' energy", states),
                Term::new("replica coupling", states),
                Term::new("entropy", states),
                Term::new("Trotter constant", states),
                Term::new("Q", states),
            ],
        }
    }

    fn add(&mut self, state: usize, q: &QValue, model: QModel) {
        let e = &q.estimate;
        let sign = if model == QModel::FreeEnergyOfNegated {
            1.0
        } else {
            -1.0
        };
        let constant = if model == QModel::NegatedSampling {
            0.0
        } else {
            e.trotter_constant
        };
        self.w_plus = e.replica_coupling;
        let parts = [
            sign * e.mean_slice_energy,
            -sign * e.replica_coupling * e.mean_overlap,
            -sign * e.entropy / self.beta,
            sign * constant,
            q.q,
        ];
        for (term, value) in self.terms.iter_mut().zip(parts) {
            term.values[state].push(value);
        }
    }
}

/// Runs `critic-terms`.
pub fn run(args: &Request) -> anyhow::Result<()> {
    anyhow::ensure!(args.states >= 2, "--states must be at least 2");
    anyhow::ensure!(args.calls >= 2, "--calls must be at least 2");
    let config = crate::kind::load::<super::Kind>(&args.config)?;
    let study = StudyB::new(&config)?;
    let source = study
        .source
        .as_ref()
        .context("the config runs no hybrid agent: add \"hybrid\" to algorithms")?;
    let sampler = source.sampler()?;
    let critic_config = &config.hybrid.critic;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed);
    let mut env = study.env()?;
    let (dim_s, dim_a) = (
        env.observation_space().dimension(),
        env.action_space().dimension(),
    );
    let qbm: ClampedQbm = if args.train == 0 {
        qbm_rl::QbmCritic::new(critic_config.clone(), dim_s, dim_a, &mut rng)?
            .qbm()
            .clone()
    } else {
        let mut hybrid = config.hybrid.clone();
        hybrid.agent.random_steps = study.random_steps(args.train);
        let mut agent = HybridActorCritic::hybrid(hybrid, dim_s, dim_a, &mut rng)?;
        let mut trainer = Trainer::new(&mut env, args.train).with_sampler(sampler.as_ref());
        trainer.train(&mut agent, &mut rng, &mut ())?;
        trainer.end_training(&mut agent, &mut rng)?;
        agent.critic().qbm().clone()
    };
    let model = critic_config.q_model;
    let configured = critic_config.point();
    let mut visibles = Vec::with_capacity(args.states);
    let mut rewards = Vec::with_capacity(args.states);
    for _ in 0..args.states {
        let mut visible = env.reset(&mut rng)?;
        rewards.push(env.current_reward()?);
        visible.extend((0..dim_a).map(|_| rng.random_range(-1.0..=1.0)));
        visibles.push(visible);
    }
    let mut points: Vec<PointTerms> = Vec::new();
    let mut shape = Shape::default();
    let mut gamma_used = None;
    for (i, visible) in visibles.iter().enumerate() {
        let clamped = qbm.clamp(visible)?;
        let sampled = qbm.sampled_problem(visible, model)?;
        for _ in 0..args.calls {
            let samples = sampler.sample(&sampled, rng.random())?;
            shape.add(&samples, &sampled)?;
            let (beta0, gamma) = configured.resolve_for(samples.info())?;
            gamma_used = Some(gamma);
            if points.is_empty() {
                let betas = if args.betas.is_empty() {
                    vec![beta0]
                } else {
                    args.betas.clone()
                };
                points = betas
                    .iter()
                    .map(|&b| PointTerms::new(b, args.states))
                    .collect();
            }
            for point in &mut points {
                let at = FreeEnergyPoint::from((point.beta, gamma));
                let q = qbm.q_of_samples(
                    &clamped,
                    &sampled,
                    &samples,
                    at,
                    model,
                    critic_config.entropy_log,
                )?;
                point.add(i, &q, model);
            }
        }
    }
    print_report(args, &config, &qbm, &rewards, &shape, &points, gamma_used);
    Ok(())
}

fn print_report(
    args: &Request,
    config: &super::StudyConfig,
    qbm: &ClampedQbm,
    rewards: &[f64],
    shape: &Shape,
    points: &[PointTerms],
    gamma: Option<f64>,
) {
    let c = &config.hybrid.critic;
    let weights = qbm.weights();
    let w_rms = (weights.iter().map(|w| w * w).sum::<f64>() / weights.len() as f64).sqrt();
    println!(
        "critic-terms: {} ({} states x {} calls, seed {}, {})",
        args.config.display(),
        args.states,
        args.calls,
        args.seed,
        if args.train == 0 {
            "initial weights".to_string()
        } else {
            format!("after training {} interactions", args.train)
        }
    );
    println!(
        "critic: {} x {} cells, {} hidden units, {} weights (rms {w_rms:.3}), q_model {:?}, \
         entropy_log {:?}, free-energy gamma {}",
        c.cell_rows,
        c.cell_cols,
        qbm.layout().num_hidden(),
        weights.len(),
        c.q_model,
        c.entropy_log,
        gamma.map_or("-".into(), |g| g.to_string()),
    );
    println!(
        "samples per call: distinct stacks {:.2}, distinct slices {:.2}, neighbouring slices \
         agree on {:.1} % of spins, slice energies' sd {:.3}",
        mean(&shape.distinct_stacks),
        mean(&shape.distinct_slices),
        100.0 * mean(&shape.agreement),
        mean(&shape.slice_energy_sd),
    );
    println!(
        "reward of the initial states: mean {:.3}, sd {:.3} (the scale of what the critic must \
         resolve)",
        mean(rewards),
        sd(rewards)
    );
    println!();
    println!("| beta | w_plus | term | mean | noise (sd over calls) | signal (sd over states) |");
    println!("|---:|---:|---|---:|---:|---:|");
    for point in points {
        for term in &point.terms {
            let (m, noise, signal) = term.stats();
            println!(
                "| {} | {:.4} | {} | {m:.3} | {noise:.3} | {signal:.3} |",
                point.beta, point.w_plus, term.name
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ising_model::Sampler as _;
    use qbm_rl::{CouplingPattern, LogBase, QbmLayout};
    use sqa::{AnnealParameters, Annealer, Annealing, Schedule, SweepOrder};

    #[test]
    fn the_terms_add_up_to_q_under_every_model_and_base() {
        // A 1 x 2-cell QBM with 2 state and 1 action inputs, 4 reads of 3 Trotter slices.
        let layout = QbmLayout::chimera(1, 2, 2, 1, CouplingPattern::Shores).unwrap();
        let qbm =
            ClampedQbm::random(layout, 1.0, &mut Xoshiro256PlusPlus::seed_from_u64(3)).unwrap();
        let annealer = Annealer::new(AnnealParameters {
            precision: Default::default(),
            num_reads: 4,
            replicas: 3,
            steps: 20,
            sweeps_per_step: 1,
            sweep: SweepOrder::Sequential,
            threads: 1,
            annealing: Annealing::TransverseField {
                beta: 2.0,
                gamma: Schedule::Linear {
                    start: 5.0,
                    end: 0.5,
                },
            },
        })
        .unwrap();
        let visible = [0.3, -0.8, 0.5];
        for model in [
            QModel::MinusFreeEnergy,
            QModel::NegatedSampling,
            QModel::FreeEnergyOfNegated,
        ] {
            let clamped = qbm.clamp(&visible).unwrap();
            let sampled = qbm.sampled_problem(&visible, model).unwrap();
            let samples = annealer.sample(&sampled, 11).unwrap();
            for log in [LogBase::Natural, LogBase::Ten] {
                for beta in [0.5, 5.0] {
                    let at = FreeEnergyPoint::from((beta, 0.5));
                    let q = qbm
                        .q_of_samples(&clamped, &sampled, &samples, at, model, log)
                        .unwrap();
                    let mut point = PointTerms::new(beta, 1);
                    point.add(0, &q, model);
                    let parts: f64 = point.terms[..4].iter().map(|t| t.values[0][0]).sum();
                    assert!(
                        (parts - q.q).abs() < 1e-9 * q.q.abs().max(1.0),
                        "{model:?} {log:?} beta {beta}: {parts} against {}",
                        q.q
                    );
                    assert_eq!(point.terms[4].values[0][0], q.q);
                    assert!(point.w_plus > 0.0);
                }
            }
        }
    }

    #[test]
    fn noise_is_the_spread_within_a_state_and_signal_the_spread_between_states() {
        let term = Term {
            name: "x",
            values: vec![vec![1.0, 3.0], vec![5.0, 7.0]],
        };
        let (m, noise, signal) = term.stats();
        assert_eq!(m, 4.0);
        // Within each state: sd of (1, 3) and of (5, 7) is sqrt(2); between the means 2 and 6:
        // sqrt(8).
        assert!((noise - 2f64.sqrt()).abs() < 1e-12);
        assert!((signal - 8f64.sqrt()).abs() < 1e-12);
    }
}
