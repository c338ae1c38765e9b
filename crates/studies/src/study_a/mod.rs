//! Study A: FERL Q-learning against DQN on TT24-T4 target steering (the paper's Fig. 6).
//!
//! For each number of training steps, `runs` agents per algorithm and replay setting are trained
//! from scratch and their optimality measured: [`StudyA`] says what the jobs are, how one runs
//! and how they are reported; the [runner](crate::runner) does the rest (resume, threads,
//! per-job seeds, `runs.jsonl`, progress).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, bail};
use beamline_envs::{Env, Terminals, Tt24, Tt24Binary, Tt24Config, Tt24Optics};
use qbm_rl::{DqnAgent, DqnConfig, FerlAgent, FerlConfig, Trainer, TrainingLog, agent_rng};
use serde::{Deserialize, Serialize};

mod algorithm;
mod summary;
mod variants;
use crate::kind::{Cleared, StudyKind, TrialPlan, Usage};
pub use crate::settings::StudySettings;
pub use crate::source::{LocalSolver, SampleSource, SamplerChoice};
use crate::tune::settings::TuneConfig;
pub use algorithm::{Algorithm, Observation};
use sqa::AnnealParameters;
use summary::summarise;
pub use variants::{FerlSetup, Variant, ferl_setup};

/// The study's configuration (`configs/study-a.toml`; unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// The seed, runs (agents per algorithm, setting and training length), threads and
    /// sampler, at the file's top level.
    #[serde(flatten, deserialize_with = "crate::settings::named")]
    pub settings: StudySettings,
    /// Training lengths (environment steps).
    pub training_steps: Vec<usize>,
    /// States of the optimality grid.
    pub optimality_states: usize,
    /// Algorithms: `ferl`, `dqn`, `ferl-NAME` for each FERL variant of `[variants]`, and
    /// `dqn-LxW` for a DQN of L hidden layers of W units.
    pub algorithms: Vec<Algorithm>,
    /// What the summary calls the `[ferl]` agent (default "FERL").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ferl_label: Option<String>,
    /// FERL variants: overlays of `[ferl]`, `[annealer]` and `[tt24]`, run as `ferl-NAME`.
    #[serde(default)]
    pub variants: BTreeMap<String, Variant>,
    /// What an algorithm runs where it differs from `replay` and `training_steps`.
    #[serde(default)]
    pub plans: BTreeMap<String, PlanOverride>,
    /// Replay settings to run.
    pub replay: Vec<bool>,
    /// `continuous` (the BPM reading) or `binary` (the appendix's 8 bits).
    #[serde(default)]
    pub variant: Observation,
    /// Episode length of the DQN runs (the authors' code: 13; FERL's is `tt24.max_steps`).
    pub dqn_max_steps: usize,
    /// The environment.
    #[serde(default)]
    pub tt24: Tt24Config,
    /// The annealer of the FERL agents.
    pub annealer: AnnealParameters,
    /// FERL settings (`replay` is overridden by the study's `replay` list).
    pub ferl: FerlConfig,
    /// DQN settings (without replay: a buffer and batch of 1).
    pub dqn: DqnConfig,
    /// The descriptive-power scan (the paper's Fig. 7), if wanted.
    #[serde(default)]
    pub capacity: Option<CapacityScan>,
}

/// DQN with every layer count and width, with replay, otherwise the `dqn` settings; each
/// network is named `dqn-LxW` in `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapacityScan {
    /// Hidden layer counts.
    pub layers: Vec<usize>,
    /// Widths (every hidden layer of a network has the same width).
    pub widths: Vec<usize>,
}

/// An algorithm's own replay settings and training lengths (`[plans.NAME]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanOverride {
    /// Replay settings (default: the study's `replay`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay: Option<Vec<bool>>,
    /// Training lengths (default: the study's `training_steps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_steps: Option<Vec<usize>>,
    /// Training lengths of the runs with replay (default: `training_steps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay_training_steps: Option<Vec<usize>>,
}

/// What one algorithm of the study runs: its replay settings and training lengths.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plan {
    /// The algorithm.
    pub name: Algorithm,
    /// Replay settings.
    pub replay: Vec<bool>,
    /// Training lengths without replay.
    steps: Vec<usize>,
    /// Training lengths with replay.
    replay_steps: Vec<usize>,
}

impl Plan {
    /// The training lengths of the runs with or without replay.
    pub fn steps(&self, replay: bool) -> &[usize] {
        if replay {
            &self.replay_steps
        } else {
            &self.steps
        }
    }
}

/// Every algorithm of the study with what it runs.
fn algorithms(config: &StudyConfig) -> Vec<Plan> {
    let mut list: Vec<Plan> = config
        .algorithms
        .iter()
        .map(|a| {
            let plan = config.plans.get(&a.to_string());
            let steps = plan
                .and_then(|p| p.training_steps.clone())
                .unwrap_or_else(|| config.training_steps.clone());
            Plan {
                name: a.clone(),
                replay: plan
                    .and_then(|p| p.replay.clone())
                    .unwrap_or_else(|| config.replay.clone()),
                replay_steps: plan
                    .and_then(|p| p.replay_training_steps.clone())
                    .unwrap_or_else(|| steps.clone()),
                steps,
            }
        })
        .collect();
    if let Some(scan) = &config.capacity {
        for &l in &scan.layers {
            for &w in &scan.widths {
                list.push(Plan {
                    name: Algorithm::DqnNetwork {
                        layers: l,
                        width: w,
                    },
                    replay: vec![true],
                    steps: config.training_steps.clone(),
                    replay_steps: config.training_steps.clone(),
                });
            }
        }
    }
    list
}

/// What the summary calls an algorithm.
fn label(config: &StudyConfig, algorithm: &Algorithm) -> String {
    match algorithm {
        Algorithm::Ferl => config.ferl_label.clone().unwrap_or_else(|| "FERL".into()),
        Algorithm::FerlVariant(name) => config
            .variants
            .get(name)
            .map_or_else(|| algorithm.to_string(), |v| format!("FERL, {}", v.label)),
        Algorithm::Dqn => "DQN".into(),
        Algorithm::DqnNetwork { layers, width } => format!("DQN {layers} x {width}"),
    }
}

/// Checks a whole config as a run does before anything is written (a search's trial points,
/// the config fuzz tests).
pub fn validate(config: &StudyConfig) -> anyhow::Result<()> {
    check(config).map(|_| ())
}

/// Checks every algorithm name and resolves every FERL setup, before anything is written; returns
/// the FERL setups by algorithm name.
fn check(config: &StudyConfig) -> anyhow::Result<HashMap<Algorithm, FerlSetup>> {
    if let Some(b) = config.settings.qpu_time_budget_s
        && !(b.is_finite() && b > 0.0)
    {
        bail!("qpu_time_budget_s = {b}: must be a positive number of seconds");
    }
    for (field, empty) in [
        ("algorithms", config.algorithms.is_empty()),
        ("replay", config.replay.is_empty()),
        ("training_steps", config.training_steps.is_empty()),
    ] {
        if empty {
            bail!("{field} is empty: a study needs at least one");
        }
    }
    for (field, value) in [
        ("runs", config.settings.runs),
        ("optimality_states", config.optimality_states),
        ("dqn_max_steps", config.dqn_max_steps),
    ] {
        if value == 0 {
            bail!("{field} = 0: must be at least 1");
        }
    }
    if config.training_steps.contains(&0) {
        bail!(
            "training_steps = {:?}: every length must be at least 1",
            config.training_steps
        );
    }
    for (name, plan) in &config.plans {
        // A plan for an algorithm the study could run but does not (`algorithms` narrowed to
        // one) is ignored, as a variant is; a name that no algorithm could have is a typo.
        let runnable = match name.parse::<Algorithm>() {
            Ok(Algorithm::FerlVariant(variant)) => config.variants.contains_key(&variant),
            Ok(_) => true,
            Err(_) => false,
        };
        if !runnable {
            bail!(
                "[plans.{name}] names no algorithm this study could run (ferl, dqn, dqn-LxW or \
                 ferl-NAME of a [variants.NAME]; algorithms = {:?})",
                config.algorithms
            );
        }
        if plan.replay.as_ref().is_some_and(Vec::is_empty) {
            bail!("[plans.{name}] replay is empty: a plan needs at least one");
        }
        for (field, lengths) in [
            ("training_steps", &plan.training_steps),
            ("replay_training_steps", &plan.replay_training_steps),
        ] {
            if let Some(lengths) = lengths
                && (lengths.is_empty() || lengths.contains(&0))
            {
                bail!("[plans.{name}] {field} = {lengths:?}: needs lengths of at least 1");
            }
        }
    }
    for (name, variant) in &config.variants {
        if variant.label.trim().is_empty() {
            bail!("[variants.{name}] label must not be empty");
        }
    }
    environment(config, &config.tt24, config.dqn_max_steps).context("the [tt24] settings")?;
    // Checked even where no DQN runs: a config never holds a value it would refuse.
    DqnAgent::new(config.dqn.clone(), 1, 2, &mut agent_rng(0, 0)).context("the [dqn] settings")?;
    let mut setups = HashMap::new();
    for a in config.algorithms.iter().filter(|a| a.is_ferl()) {
        let setup = ferl_setup(config, a)?;
        environment(config, &setup.tt24, setup.tt24.max_steps)
            .with_context(|| format!("the [tt24] settings of {a}"))?;
        let annealer = sqa::Annealer::new(setup.annealer.clone())
            .with_context(|| format!("the annealer of {a}"))?;
        let agent = qbm_rl::FerlAgent::new(setup.ferl.clone(), 1, 2, &mut agent_rng(0, 0))
            .with_context(|| format!("the settings of {a}"))?;
        // The free energy's point against what the sampler will report (hardware: nothing).
        let (beta, gamma) = annealer.final_point();
        let reported = (config.settings.sampler == SamplerChoice::Sqa)
            .then_some(ising_model::FinalPoint { beta, gamma });
        agent
            .free_energy_point()
            .resolve(&format!("{:?}", config.settings.sampler), reported)
            .with_context(|| format!("the [ferl] settings of {a}"))?;
        setups.insert(a.clone(), setup);
    }
    Ok(setups)
}

/// A FERL algorithm of a running study: its settings and the started source of its samples.
struct FerlRun {
    setup: FerlSetup,
    source: SampleSource,
}

/// Starts the sample source of every FERL setup (the config's `sampler`, each its annealer).
fn start_ferl(
    config: &StudyConfig,
    setups: HashMap<Algorithm, FerlSetup>,
) -> anyhow::Result<HashMap<Algorithm, FerlRun>> {
    setups
        .into_iter()
        .map(|(name, setup)| {
            let source = SampleSource::start(
                config.settings.sampler,
                &setup.annealer,
                config.settings.dwave.as_ref(),
                config.settings.local_solver,
                [setup.ferl.cell_rows, setup.ferl.cell_cols, 4],
            )
            .with_context(|| format!("starting the sampler of {name}"))?;
            Ok((name, FerlRun { setup, source }))
        })
        .collect()
}

/// Weights and biases of a DQN with these hidden layers on TT24 (1 input, 2 outputs).
fn dqn_weights(state_dim: usize, layers: &[usize]) -> usize {
    let mut sizes = vec![state_dim];
    sizes.extend(layers);
    sizes.push(2);
    sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
}

/// What identifies a run: its algorithm, replay setting, training length and index.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct RunKey {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Replay on or off.
    pub replay: bool,
    /// Training steps.
    pub steps: usize,
    /// Run index.
    pub run: usize,
}

/// The key's text, which seeds the run's stream: `ferl|true|20|3`.
impl std::fmt::Display for RunKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}|{}|{}|{}",
            self.algorithm, self.replay, self.steps, self.run
        )
    }
}

/// One training run, a line of `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Which run.
    #[serde(flatten)]
    pub key: RunKey,
    /// Optimality of the trained agent: the share of states where it takes the fewest steps to
    /// the objective (the paper's metric).
    pub optimality: f64,
    /// The share of states where it takes the return-optimal action of the exactly solved MDP
    /// (its own discount and terminal handling).
    pub return_optimality: f64,
    /// Episodes during training.
    pub episodes: usize,
    /// Sampler calls during training (FERL).
    pub anneals: usize,
    /// Wall time in the sampler during training, s.
    #[serde(default)]
    pub sampler_seconds: f64,
    /// QPU access time the sampler reported during training (a QPU, or the local SAPI
    /// server's timing model; 0 for the built-in annealer), s.
    #[serde(default)]
    pub qpu_training_seconds: f64,
    /// The same during the optimality evaluation, s.
    #[serde(default)]
    pub qpu_evaluation_seconds: f64,
    /// Wall time of training and evaluation, s.
    pub seconds: f64,
}

fn environment(
    config: &StudyConfig,
    tt24: &Tt24Config,
    max_steps: usize,
) -> anyhow::Result<Box<dyn Env>> {
    let env = Tt24::new(
        Tt24Optics::paper()?,
        Tt24Config {
            max_steps,
            ..tt24.clone()
        },
    )?;
    Ok(match config.variant {
        Observation::Continuous => Box::new(env),
        Observation::Binary => Box::new(Tt24Binary::new(env, 8)?),
    })
}

/// Both metrics over the continuous observation grid (the binary variant sees the bits of
/// it), the policy asked once per state: `(optimality, return optimality)`.
fn optimality(
    config: &StudyConfig,
    tt24: &Tt24Config,
    (discount, terminals): (f64, Terminals),
    mut policy: impl FnMut(&[f64]) -> anyhow::Result<usize>,
) -> anyhow::Result<(f64, f64)> {
    let env = Tt24::new(Tt24Optics::paper()?, tt24.clone())?;
    let binary = Tt24Binary::new(env.clone(), 8)?;
    let is_binary = config.variant == Observation::Binary;
    let mut chosen: HashMap<u64, usize> = HashMap::new();
    let mut failure = None;
    let mut act = |s: &[f64]| {
        *chosen.entry(s[0].to_bits()).or_insert_with(|| {
            let answer = if is_binary {
                policy(&binary.encode(s[0]))
            } else {
                policy(s)
            };
            answer.unwrap_or_else(|e| {
                failure.get_or_insert(e);
                0
            })
        })
    };
    let paper = env.optimality(config.optimality_states, &mut act);
    let mdp = env.return_optimality(config.optimality_states, discount, terminals, &mut act);
    match failure {
        Some(e) => Err(e),
        None => Ok((paper, mdp)),
    }
}

/// Study A as the runner runs it: the config, and the started sample source of every FERL
/// algorithm.
pub struct StudyA<'c> {
    config: &'c StudyConfig,
    ferl: HashMap<Algorithm, FerlRun>,
}

impl<'c> StudyA<'c> {
    /// Checks the whole config (nothing is written before) and starts the FERL samplers.
    pub fn new(config: &'c StudyConfig) -> anyhow::Result<Self> {
        let setups = check(config)?;
        Ok(StudyA {
            ferl: start_ferl(config, setups)?,
            config,
        })
    }

    /// The study checked but without its samplers started: enough to list its jobs and report
    /// them (`merge`), with no connection to a QPU; a FERL job fails.
    pub fn unstarted(config: &'c StudyConfig) -> anyhow::Result<Self> {
        check(config)?;
        Ok(StudyA {
            ferl: HashMap::new(),
            config,
        })
    }

    /// Trains and scores one FERL agent.
    fn ferl_run(
        &self,
        key: &RunKey,
        run: &FerlRun,
        rng: &mut rand_xoshiro::Xoshiro256PlusPlus,
    ) -> anyhow::Result<((f64, f64), TrainingLog, f64)> {
        let FerlRun { setup, source } = run;
        let sampler = source.sampler()?;
        let sampler = sampler.as_ref();
        let mut env = environment(self.config, &setup.tt24, setup.tt24.max_steps)?;
        let ferl = FerlConfig {
            replay: key.replay,
            ..setup.ferl.clone()
        };
        let mut agent = FerlAgent::new(ferl, self.config.variant.state_dim(), 2, rng)?;
        let mut trainer = Trainer::new(env.as_mut(), key.steps).with_sampler(sampler);
        let log = trainer.train(&mut agent, rng, &mut ())?;
        let terminals = if setup.ferl.bootstrap_terminal {
            Terminals::Bootstrapped
        } else {
            Terminals::Honoured
        };
        let mut policy = trainer.policy(&mut agent, rng);
        let point = (setup.ferl.discount, terminals);
        let metrics = optimality(self.config, &setup.tt24, point, |s| Ok(policy.discrete(s)?))?;
        Ok((metrics, log, trainer.evaluation_qpu_access_seconds()))
    }

    /// Trains and scores one DQN agent.
    fn dqn_run(
        &self,
        key: &RunKey,
        rng: &mut rand_xoshiro::Xoshiro256PlusPlus,
    ) -> anyhow::Result<((f64, f64), TrainingLog)> {
        let config = self.config;
        let mut dqn = config.dqn.clone();
        if let Algorithm::DqnNetwork { layers, width } = key.algorithm {
            dqn.layers = vec![width; layers];
        }
        if !key.replay {
            dqn.buffer_size = 1;
            dqn.batch_size = 1;
        }
        let mut env = environment(config, &config.tt24, config.dqn_max_steps)?;
        let mut agent = DqnAgent::new(dqn, config.variant.state_dim(), 2, rng)?;
        let log = Trainer::new(env.as_mut(), key.steps).train(&mut agent, rng, &mut ())?;
        let point = (config.dqn.discount, Terminals::Honoured);
        let metrics = optimality(config, &config.tt24, point, |s| Ok(agent.greedy_action(s)))?;
        Ok((metrics, log))
    }
}

impl crate::runner::Study for StudyA<'_> {
    type Key = RunKey;
    type Outcome = RunResult;

    fn name(&self) -> &str {
        "study-a"
    }

    fn seed(&self) -> u64 {
        self.config.settings.seed
    }

    fn threads(&self) -> usize {
        self.config.settings.threads
    }

    fn resolved_config(&self) -> anyhow::Result<String> {
        crate::runner::resolved_text(self.config)
    }

    fn wall_clock_fields() -> &'static [&'static str] {
        &["seconds", "sampler_seconds"]
    }

    fn qpu_seconds(o: &RunResult) -> f64 {
        Kind::usage(o).qpu_seconds()
    }

    fn qpu_budget(&self) -> Option<f64> {
        self.config.settings.qpu_time_budget_s
    }

    fn jobs(&self) -> Vec<RunKey> {
        let mut jobs = Vec::new();
        for plan in algorithms(self.config) {
            for &replay in &plan.replay {
                for &steps in plan.steps(replay) {
                    for run in 0..self.config.settings.runs {
                        jobs.push(RunKey {
                            algorithm: plan.name.clone(),
                            replay,
                            steps,
                            run,
                        });
                    }
                }
            }
        }
        // Longest runs first (FERL with replay the longest per step), so that the threads
        // finish together.
        jobs.sort_by_key(|k| std::cmp::Reverse((k.algorithm.is_ferl() && k.replay, k.steps)));
        jobs
    }

    fn key(outcome: &RunResult) -> RunKey {
        outcome.key.clone()
    }

    fn run(&self, key: &RunKey, seed: u64) -> anyhow::Result<RunResult> {
        let start = Instant::now();
        let mut rng = agent_rng(seed, 0);
        let ((optimality, return_optimality), log, qpu_evaluation_seconds) =
            match self.ferl.get(&key.algorithm) {
                Some(ferl) => self.ferl_run(key, ferl, &mut rng)?,
                None if key.algorithm.is_ferl() => bail!(
                    "{}: its sampler was not started (a study built for its report only)",
                    key.algorithm
                ),
                None => {
                    let (metrics, log) = self.dqn_run(key, &mut rng)?;
                    (metrics, log, 0.0)
                }
            };
        Ok(RunResult {
            key: key.clone(),
            optimality,
            return_optimality,
            episodes: log.episodes,
            anneals: log.anneals,
            sampler_seconds: log.sampler_seconds,
            qpu_training_seconds: log.qpu_access_seconds,
            qpu_evaluation_seconds,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    fn describe(r: &RunResult) -> String {
        let k = &r.key;
        format!(
            "{} replay={} steps={} run={} optimality={:.3} return-optimality={:.3}",
            k.algorithm, k.replay, k.steps, k.run, r.optimality, r.return_optimality
        )
    }

    fn report(&self, out: &Path, results: &[RunResult]) -> anyhow::Result<()> {
        let config = self.config;
        let summary = summarise(config, results);
        let qpu = results
            .iter()
            .map(|r| (Kind::algorithm(&r.key), Kind::usage(r)));
        let markdown = summary.markdown(config) + &crate::usage::qpu_time_section(qpu);
        crate::runner::write_report(&out.join("summary.md"), &markdown)?;
        crate::runner::write_report(
            &out.join("summary.json"),
            &serde_json::to_string_pretty(&summary)?,
        )?;
        let svg =
            crate::plot::loglog_panels(&summary.panels(config), "training steps", "optimality")?;
        crate::runner::write_report(&out.join("optimality.svg"), &svg)?;
        if let Some(panel) = summary.capacity_panel(config) {
            let svg = crate::plot::loglog_panels(&[panel], "weights", "training steps to 100 %")?;
            crate::runner::write_report(&out.join("capacity.svg"), &svg)?;
        }
        Ok(())
    }
}

/// Study A as a kind of study (what `experiment`, `merge`, `--estimate` and `tune` know of it).
pub struct Kind;

/// What a search trial of Study A sets in the config: one algorithm and replay setting, the
/// `[tune]` budgets as training steps, its runs and threads; no plans, no capacity scan.
#[derive(Debug, Serialize)]
pub struct Trial {
    runs: usize,
    training_steps: Vec<usize>,
    algorithms: Vec<String>,
    replay: Vec<bool>,
    plans: Cleared,
    capacity: Cleared,
    threads: Option<usize>,
}

impl StudyKind for Kind {
    const NAME: &'static str = "study-a";
    const WHAT: &'static str =
        "FERL Q-learning vs DQN on TT24-T4 target steering (paper Figs. 6-7)";
    const MAXIMISE: bool = true;
    /// The optimality grid is the metric.
    const METRIC_KEYS: &'static [&'static str] = &["optimality_states"];

    type Config = StudyConfig;
    type Key = RunKey;
    type Outcome = RunResult;
    type Study<'c> = StudyA<'c>;
    type Trial = Trial;

    fn build(config: &StudyConfig) -> anyhow::Result<StudyA<'_>> {
        StudyA::new(config)
    }

    fn unstarted(config: &StudyConfig) -> anyhow::Result<StudyA<'_>> {
        StudyA::unstarted(config)
    }

    fn settings(config: &StudyConfig) -> &StudySettings {
        &config.settings
    }

    fn settings_mut(config: &mut StudyConfig) -> &mut StudySettings {
        &mut config.settings
    }

    fn run_of(key: &RunKey) -> usize {
        key.run
    }

    fn algorithm(key: &RunKey) -> String {
        key.algorithm.to_string()
    }

    fn usage(o: &RunResult) -> Usage {
        Usage {
            sampler_calls: o.anneals,
            qpu_training_seconds: o.qpu_training_seconds,
            qpu_evaluation_seconds: o.qpu_evaluation_seconds,
        }
    }

    fn check_tune(tune: &TuneConfig) -> anyhow::Result<()> {
        if tune.evaluation_episodes.is_some() {
            bail!(
                "[tune] evaluation_episodes is Study B's ({} evaluates by its optimality grid)",
                Self::NAME
            );
        }
        if let Some(task) = &tune.task {
            bail!(
                "[tune] task = {task:?} is Study C's ({} has one task)",
                Self::NAME
            );
        }
        Ok(())
    }

    fn metric(plan: &TrialPlan) -> String {
        format!(
            "optimality of {} (replay {}) after {:?} training steps, mean over runs",
            plan.algorithm, plan.tune.replay, plan.budgets
        )
    }

    fn score(o: &RunResult) -> f64 {
        o.optimality
    }

    fn trial(plan: &TrialPlan) -> Trial {
        Trial {
            runs: plan.runs,
            training_steps: plan.budgets.clone(),
            algorithms: vec![plan.algorithm.clone()],
            replay: vec![plan.tune.replay],
            plans: Cleared,
            capacity: Cleared,
            threads: plan.threads,
        }
    }

    fn apply(config: &mut StudyConfig, trial: Trial) -> anyhow::Result<()> {
        config.algorithms = trial
            .algorithms
            .iter()
            .map(|a| crate::kind::parsed("algorithm", a))
            .collect::<anyhow::Result<_>>()?;
        config.training_steps = trial.training_steps;
        config.replay = trial.replay;
        config.plans.clear();
        config.capacity = None;
        config.settings.runs = trial.runs;
        if let Some(t) = trial.threads {
            config.settings.threads = t;
        }
        validate(config)
    }
}
