//! Where the FERL agents' samples come from: the built-in annealer, the same annealer behind
//! a local SAPI server (the hardware code path, offline), or a D-Wave QPU.

use dwave_client::server::{BackgroundSapi, ServerConfig, SimulatedSolver};
use dwave_client::{
    AnswerMode, ApiToken, Client, ClientConfig, ConfigOptions, DWaveSampler, DWaveSamplerConfig,
};
use ising_model::Sampler;
use serde::{Deserialize, Serialize};
use sqa::{AnnealParameters, Annealer};

/// The `sampler` line of a study config.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SamplerChoice {
    /// The `[annealer]`, called directly.
    #[default]
    Sqa,
    /// The `[annealer]` behind a local SAPI server on 127.0.0.1, through `DWaveSampler`: the
    /// hardware code path without an account; the same seeds give the same numbers as `sqa`.
    LocalSapi,
    /// A D-Wave solver through SAPI; token, endpoint and solver from `DWAVE_API_*` or
    /// `dwave.conf` (the `[dwave]` section may name the solver).
    Dwave,
}

/// The name of the local server's solver.
const LOCAL_SOLVER: &str = "sim_chimera_16";

/// A running sample source for one study.
pub enum SampleSource {
    /// Direct annealer.
    Sqa(AnnealParameters),
    /// A SAPI endpoint (local or remote) and the sampler settings.
    Sapi {
        /// The client configuration.
        client: Box<ClientConfig>,
        /// `DWaveSampler` settings.
        sampler: DWaveSamplerConfig,
        /// The local server, kept alive for the study.
        _server: Option<BackgroundSapi>,
    },
}

impl SampleSource {
    /// Starts what the choice needs (the local server, or the client configuration).
    pub fn start(
        choice: SamplerChoice,
        annealer: &AnnealParameters,
        dwave: Option<&DWaveSamplerConfig>,
    ) -> anyhow::Result<Self> {
        let defaults = |solver: Option<String>, auto_scale: bool| DWaveSamplerConfig {
            solver,
            num_reads: annealer.num_reads,
            replicas: annealer.replicas,
            answer_mode: AnswerMode::Raw,
            annealing_time: None,
            auto_scale,
            chain_strength: None,
            embedding_seed: 0,
            deadline_s: None,
            problem_chimera: None,
            stack_by_energy: false,
        };
        Ok(match choice {
            SamplerChoice::Sqa => SampleSource::Sqa(AnnealParameters {
                threads: 1,
                ..annealer.clone()
            }),
            SamplerChoice::LocalSapi => {
                // Ranges wide enough that nothing is rescaled: the server anneals exactly the
                // problem the agent asked for, as the direct annealer would.
                let mut solver =
                    SimulatedSolver::chimera(LOCAL_SOLVER, 16)?.with_annealer(AnnealParameters {
                        threads: 1,
                        ..annealer.clone()
                    });
                solver.h_max = 1e9;
                solver.j_max = 1e9;
                let mut config = ServerConfig::new(vec![solver]);
                config.inline_answers = true;
                // One worker per study thread: the local "QPU" must not serialise the study.
                config.workers = std::thread::available_parallelism().map_or(1, usize::from);
                let server = BackgroundSapi::start(config)?;
                let client =
                    ClientConfig::with_endpoint(server.endpoint(), ApiToken::new("local"))?;
                SampleSource::Sapi {
                    client: Box::new(client),
                    sampler: dwave
                        .cloned()
                        .unwrap_or_else(|| defaults(Some(LOCAL_SOLVER.into()), false)),
                    _server: Some(server),
                }
            }
            SamplerChoice::Dwave => SampleSource::Sapi {
                client: Box::new(ClientConfig::load(ConfigOptions::default())?),
                sampler: dwave.cloned().unwrap_or_else(|| defaults(None, true)),
                _server: None,
            },
        })
    }

    /// A sampler for one run.
    pub fn sampler(&self) -> anyhow::Result<Box<dyn Sampler>> {
        Ok(match self {
            SampleSource::Sqa(params) => Box::new(Annealer::new(params.clone())?),
            SampleSource::Sapi {
                client, sampler, ..
            } => Box::new(DWaveSampler::connect(
                Client::new(client.as_ref().clone())?,
                sampler.clone(),
            )?),
        })
    }
}

/// The summary's QPU-time section from every run's `(algorithm, training s, evaluation s)` of
/// reported QPU access time: per algorithm the total and the mean per run; empty when no run
/// reported any (the built-in annealer reports none).
pub fn qpu_time_section(runs: impl Iterator<Item = (String, f64, f64)>) -> String {
    let mut by_algorithm: std::collections::BTreeMap<String, (usize, f64, f64)> =
        std::collections::BTreeMap::new();
    for (algorithm, training, evaluation) in runs {
        let entry = by_algorithm.entry(algorithm).or_default();
        entry.0 += 1;
        entry.1 += training;
        entry.2 += evaluation;
    }
    let (training, evaluation): (f64, f64) = by_algorithm
        .values()
        .fold((0.0, 0.0), |(t, e), v| (t + v.1, e + v.2));
    if training + evaluation == 0.0 {
        return String::new();
    }
    let mut text = format!(
        "\n## QPU access time\n\nAs the sampler reported it (SAPI's `qpu_access_time`: a QPU's \
         bill, or the local server's timing model): {:.1} s in all, {:.1} s in training and {:.1} s \
         in evaluations.\n\n| algorithm | runs | training, s | evaluation, s | per run, s |\n|---|---:|---:|---:|---:|\n",
        training + evaluation,
        training,
        evaluation
    );
    for (algorithm, (runs, t, e)) in by_algorithm.iter().filter(|(_, v)| v.1 + v.2 > 0.0) {
        text.push_str(&format!(
            "| {algorithm} | {runs} | {t:.2} | {e:.2} | {:.3} |\n",
            (t + e) / *runs as f64
        ));
    }
    text
}

/// Runs run 0 of every setting of `study` (its run index: `run_of`) in memory and gives
/// [`estimate_table`] of their `row`s.
pub fn estimate<S: crate::runner::Study>(
    study: &S,
    run_of: impl Fn(&S::Key) -> usize,
    row: impl Fn(&S::Outcome) -> (String, usize, f64, f64),
    runs: usize,
) -> anyhow::Result<String> {
    let keys: Vec<S::Key> = study
        .jobs()
        .into_iter()
        .filter(|k| run_of(k) == 0)
        .collect();
    let outcomes = crate::runner::run_in_memory(study, &keys)?;
    Ok(estimate_table(runs, outcomes.iter().map(row)))
}

/// `experiment --estimate`'s table from run 0 of every setting, each row `(algorithm, anneals
/// in training, QPU s in training, QPU s in evaluation)`: per algorithm the settings, run 0's QPU
/// time and that times `runs` (every run of a setting anneals about as much as run 0).
pub fn estimate_table(
    runs: usize,
    rows: impl Iterator<Item = (String, usize, f64, f64)>,
) -> String {
    let mut by_algorithm: std::collections::BTreeMap<String, (usize, usize, f64)> =
        std::collections::BTreeMap::new();
    for (algorithm, anneals, training, evaluation) in rows {
        let entry = by_algorithm.entry(algorithm).or_default();
        entry.0 += 1;
        entry.1 += anneals;
        entry.2 += training + evaluation;
    }
    let mut text = format!(
        "QPU access time estimate: run 0 of every setting through the local SAPI server (the QPU \
         code path, its timing model: Advantage_system4.1's), times {runs} runs.\n\n| algorithm \
         | settings | training anneals, run 0 | QPU s, run 0 | QPU s, all runs |\n|---|---:|---:|---:|---:|\n"
    );
    let mut total = 0.0;
    for (algorithm, (settings, anneals, seconds)) in &by_algorithm {
        let all = seconds * runs as f64;
        total += all;
        text.push_str(&format!(
            "| {algorithm} | {settings} | {anneals} | {seconds:.1} | {all:.1} |\n"
        ));
    }
    text.push_str(&format!(
        "\nIn all about {total:.0} s ({:.2} h) of QPU access time.\n",
        total / 3600.0
    ));
    text
}

#[cfg(test)]
mod qpu_tests {
    #[test]
    fn the_qpu_section_totals_by_algorithm_and_is_absent_without_qpu_time() {
        let none = [("ferl".to_owned(), 0.0, 0.0), ("dqn".to_owned(), 0.0, 0.0)];
        assert_eq!(super::qpu_time_section(none.into_iter()), "");
        let runs = [
            ("ferl".to_owned(), 1.5, 0.5),
            ("ferl".to_owned(), 2.5, 0.5),
            ("dqn".to_owned(), 0.0, 0.0),
        ];
        let text = super::qpu_time_section(runs.into_iter());
        assert!(
            text.contains("5.0 s in all, 4.0 s in training and 1.0 s in evaluations"),
            "{text}"
        );
        assert!(
            text.contains("| ferl | 2 | 4.00 | 1.00 | 2.500 |"),
            "{text}"
        );
        assert!(!text.contains("| dqn |"), "{text}");
    }
}
