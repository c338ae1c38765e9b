//! Study B: the hybrid actor-critic (a classical actor, a clamped-QBM critic) against DDPG on
//! the 10-D AWAKE electron trajectory (the paper's Figs. 9-10).
//!
//! For each algorithm and each interaction budget, `runs` instances are trained from scratch
//! (random exploration included in the budget) and evaluated noise-free on the same
//! `evaluation_episodes` initial states; the metric is the mean number of steps to the
//! objective, an episode that fails within the episode's steps counting as that many and as a
//! failure. [`StudyB`] is the study; the [runner](crate::runner) runs it.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, bail};
use beamline_envs::{
    Awake, AwakeConfig, AwakeLine, Env, EpisodeRecorder, EpisodeStats, MachineErrors, StepInfo,
    SvdCorrector,
};
use qbm_rl::{Ddpg, DdpgConfig, HybridActorCritic, HybridConfig, Trainer, agent_rng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use sqa::AnnealParameters;

use crate::kind::{Cleared, StudyKind, TrialPlan, Usage};
use crate::settings::StudySettings;
use crate::source::SampleSource;
use crate::tune::settings::TuneConfig;

pub mod critic_terms;
mod near_perfect;
mod summary;
mod training;

/// An algorithm of Study B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// The hybrid actor-critic (`[hybrid]`).
    Hybrid,
    /// DDPG (`[ddpg]`).
    Ddpg,
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Algorithm::Hybrid => "hybrid",
            Algorithm::Ddpg => "ddpg",
        })
    }
}

/// The study's configuration (`configs/study-b.toml`; unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// The seed, runs (instances per algorithm and budget; the paper: 15), threads and
    /// sampler, at the file's top level.
    #[serde(flatten, deserialize_with = "crate::settings::named")]
    pub settings: StudySettings,
    /// Interaction budgets (agent-environment steps, random exploration included).
    pub interactions: Vec<usize>,
    /// The share of each budget taken by uniformly random actions first (rounded up).
    pub random_fraction: f64,
    /// Evaluation episodes per instance (the paper: 500), the same initial states for all.
    pub evaluation_episodes: usize,
    /// Algorithms: `hybrid`, `ddpg`.
    pub algorithms: Vec<Algorithm>,
    /// The environment (training and evaluation).
    pub awake: AwakeConfig,
    /// The annealer of the hybrid agent's critic.
    pub annealer: AnnealParameters,
    /// The hybrid actor-critic.
    pub hybrid: HybridConfig,
    /// DDPG.
    pub ddpg: DdpgConfig,
    /// Sim-to-real: lines with machine errors (`[[real]]`) on which every trained actor is also
    /// evaluated, without retraining, beside the SVD correction from the nominal response.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub real: Vec<MachineErrors>,
}

/// What identifies an instance: algorithm, budget, index.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct RunKey {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Agent-environment steps of training.
    pub interactions: usize,
    /// Instance index.
    pub run: usize,
}

/// The key's text, which seeds the instance's stream: `hybrid|50|3`.
impl std::fmt::Display for RunKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}|{}|{}", self.algorithm, self.interactions, self.run)
    }
}

/// One evaluation: per episode the steps to the objective (failures count as the episode's
/// length), whether it failed, the initial and the final rms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Mean steps to the objective.
    pub mean_steps: f64,
    /// Standard deviation of the steps over the episodes.
    pub sd_steps: f64,
    /// Share of episodes that did not reach the objective.
    pub failure_rate: f64,
    /// Mean initial rms, mm.
    pub initial_rms_mm: f64,
    /// Mean final rms, mm.
    pub final_rms_mm: f64,
    /// Episodes that took 0, 1, ... steps (the last entry: failures).
    pub steps_counts: Vec<usize>,
    /// Final rms histogram: counts in 0.2 mm bins from 0 (the last bin: everything above).
    pub final_rms_counts: Vec<usize>,
    /// Initial rms histogram: counts in 0.5 mm bins from 0 (the last bin: everything above).
    pub initial_rms_counts: Vec<usize>,
}

/// One trained instance, a line of `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Which instance.
    #[serde(flatten)]
    pub key: RunKey,
    /// Its evaluation.
    #[serde(flatten)]
    pub evaluation: Evaluation,
    /// Episodes during training.
    pub episodes: usize,
    /// Actor-critic updates during training.
    pub updates: usize,
    /// Sampler calls (anneals) during training.
    pub sampler_calls: usize,
    /// Wall time in the sampler during training, s.
    pub sampler_seconds: f64,
    /// QPU access time the critic's sampler reported during training (a QPU, or the local
    /// SAPI server's timing model; 0 for the built-in annealer; evaluations anneal nothing), s.
    #[serde(default)]
    pub qpu_access_seconds: f64,
    /// Wall time of training and evaluation, s.
    pub seconds: f64,
    /// The same actor on each `[[real]]` line, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub real: Vec<Evaluation>,
    /// Episode by episode, the training of the instance the training figure shows (instance 0
    /// at the largest budget; empty for the others). A last episode the budget cut is left out.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub training: Vec<TrainingEpisode>,
}

/// One training episode (exploration included), as the paper's Fig. 11 shows them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainingEpisode {
    /// Steps taken.
    pub steps: usize,
    /// The rms at the reset, mm.
    pub initial_rms_mm: f64,
    /// The rms after the last step, mm.
    pub final_rms_mm: f64,
    /// Whether the episode reached the objective.
    pub reached: bool,
}

impl From<&EpisodeStats> for TrainingEpisode {
    fn from(e: &EpisodeStats) -> Self {
        TrainingEpisode {
            steps: e.steps,
            initial_rms_mm: -e.initial_reward,
            final_rms_mm: -e.final_reward,
            reached: e.objective_reached,
        }
    }
}

/// What training gives back: the evaluations (the nominal line first), the training's log,
/// the updates made and the episodes it recorded.
type Trained = (
    Vec<Evaluation>,
    qbm_rl::TrainingLog,
    usize,
    Vec<TrainingEpisode>,
);

/// Bins of the rms histograms: (width mm, bins).
const FINAL_BINS: (f64, usize) = (0.2, 20);
const INITIAL_BINS: (f64, usize) = (0.5, 20);

fn bin(value: f64, (width, bins): (f64, usize)) -> usize {
    ((value / width).floor().max(0.0) as usize).min(bins)
}

/// Checks a whole config as a run does before anything is written (a search's trial points,
/// the config fuzz tests).
pub fn validate(config: &StudyConfig) -> anyhow::Result<()> {
    check(config).map(drop)
}

/// The `[awake]` line, read once for the whole study: the shipped TT43 line, or the line of the
/// `optics` file (relative to the working directory), whose bytes identify the run.
#[derive(Debug, Clone)]
struct Line {
    line: AwakeLine,
    /// For an `optics` file: a comment line of the resolved config with its size and FNV-1a,
    /// so that a folder of runs on one version of the file is not resumed with another.
    stamp: Option<String>,
}

/// Reads and checks the `[awake]` line, naming `optics` and the file in errors.
fn load_line(awake: &AwakeConfig) -> anyhow::Result<Line> {
    let Some(path) = &awake.optics else {
        let line = AwakeLine::from_config(awake).context("the [awake] settings")?;
        return Ok(Line { line, stamp: None });
    };
    let file = path.display().to_string();
    let field = || format!("[awake] optics = {file:?}");
    let bytes = std::fs::read(path)
        .map_err(|e| anyhow::anyhow!("cannot read {file}: {e}"))
        .with_context(field)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| anyhow::anyhow!("{file} is not UTF-8 text: {e}"))
        .with_context(field)?;
    let line = AwakeLine::from_text(text, &file, awake.plane, &awake.bpms, &awake.correctors)
        .with_context(field)?;
    let stamp = format!(
        "# [awake] optics {file:?}: {} bytes, FNV-1a {}\n",
        bytes.len(),
        crate::runner::fingerprint(text)
    );
    Ok(Line {
        line,
        stamp: Some(stamp),
    })
}

/// Checks the whole config before anything is written; the `[awake]` line it read.
fn check(config: &StudyConfig) -> anyhow::Result<Line> {
    if let Some(b) = config.settings.qpu_time_budget_s
        && !(b.is_finite() && b > 0.0)
    {
        bail!("qpu_time_budget_s = {b}: must be a positive number of seconds");
    }
    for (field, empty) in [
        ("algorithms", config.algorithms.is_empty()),
        ("interactions", config.interactions.is_empty()),
    ] {
        if empty {
            bail!("{field} is empty: a study needs at least one");
        }
    }
    for (field, value) in [
        ("runs", config.settings.runs),
        ("evaluation_episodes", config.evaluation_episodes),
    ] {
        if value == 0 {
            bail!("{field} = 0: must be at least 1");
        }
    }
    if config.interactions.contains(&0) {
        bail!(
            "interactions = {:?}: every budget must be at least 1",
            config.interactions
        );
    }
    if !(0.0..=1.0).contains(&config.random_fraction) {
        bail!(
            "random_fraction = {}: must be in [0, 1]",
            config.random_fraction
        );
    }
    let line = load_line(&config.awake)?;
    let env = Awake::with_line(config.awake.clone(), &line.line).context("the [awake] settings")?;
    for (k, errors) in config.real.iter().enumerate() {
        Awake::with_line(real_line(&config.awake, errors), &line.line)
            .with_context(|| format!("[[real]] line {k} (from 0)"))?;
    }
    let dims = (
        env.observation_space().dimension(),
        env.action_space().dimension(),
    );
    crate::source::check_actor_critics(
        "",
        dims,
        &config.ddpg,
        &config.hybrid,
        &config.annealer,
        config.settings.sampler,
    )?;
    Ok(line)
}

/// The environment of a sim-to-real line: the study's with those machine errors.
fn real_line(awake: &AwakeConfig, errors: &MachineErrors) -> AwakeConfig {
    AwakeConfig {
        errors: errors.clone(),
        ..awake.clone()
    }
}

/// Study B as the runner runs it.
pub struct StudyB<'c> {
    config: &'c StudyConfig,
    /// The `[awake]` line, read once.
    line: Line,
    source: Option<SampleSource>,
    /// The evaluation's initial states, the same for every instance.
    starts: Vec<u64>,
}

impl<'c> StudyB<'c> {
    /// Checks the config and starts the critic's sampler.
    pub fn new(config: &'c StudyConfig) -> anyhow::Result<Self> {
        let mut study = Self::unstarted(config)?;
        if config.algorithms.contains(&Algorithm::Hybrid) {
            study.source = Some(
                SampleSource::start(
                    config.settings.sampler,
                    &config.annealer,
                    config.settings.dwave.as_ref(),
                    config.settings.local_solver,
                    [
                        config.hybrid.critic.cell_rows,
                        config.hybrid.critic.cell_cols,
                        4,
                    ],
                )
                .context("starting the critic's sampler")?,
            );
        }
        Ok(study)
    }

    /// The study checked but without its sampler started: enough to list its jobs and report
    /// them (`merge`), with no connection to a QPU; a hybrid job fails.
    pub fn unstarted(config: &'c StudyConfig) -> anyhow::Result<Self> {
        let line = check(config)?;
        // One seed per evaluation episode, from the study seed alone.
        let starts = (0..config.evaluation_episodes)
            .map(|i| crate::runner::job_seed(config.settings.seed, &format!("evaluation|{i}")))
            .collect();
        Ok(StudyB {
            config,
            line,
            source: None,
            starts,
        })
    }

    fn env(&self) -> anyhow::Result<Awake> {
        Ok(Awake::with_line(
            self.config.awake.clone(),
            &self.line.line,
        )?)
    }

    /// The nominal line and then every `[[real]]` line.
    fn lines(&self) -> Vec<AwakeConfig> {
        std::iter::once(self.config.awake.clone())
            .chain(
                self.config
                    .real
                    .iter()
                    .map(|e| real_line(&self.config.awake, e)),
            )
            .collect()
    }

    /// Evaluates `act` on every line: the nominal one first, then the `[[real]]` ones.
    fn evaluate_everywhere(
        &self,
        mut act: impl FnMut(&Awake, &[f64]) -> anyhow::Result<beamline_envs::Action>,
    ) -> anyhow::Result<Vec<Evaluation>> {
        self.lines()
            .iter()
            .map(|line| self.evaluate(line, &mut act))
            .collect()
    }

    /// Runs every evaluation episode on `line` with `act` choosing the actions.
    fn evaluate(
        &self,
        line: &AwakeConfig,
        mut act: impl FnMut(&Awake, &[f64]) -> anyhow::Result<beamline_envs::Action>,
    ) -> anyhow::Result<Evaluation> {
        let mut env = Awake::with_line(line.clone(), &self.line.line)?;
        let max_steps = self.config.awake.max_steps;
        let mut steps_counts = vec![0; max_steps + 2];
        let mut final_counts = vec![0; FINAL_BINS.1 + 1];
        let mut initial_counts = vec![0; INITIAL_BINS.1 + 1];
        let (mut steps_sum, mut steps_sq, mut failures) = (0.0, 0.0, 0usize);
        let (mut initial_sum, mut final_sum) = (0.0, 0.0);
        for &start in &self.starts {
            let mut rng = agent_rng(start, 0);
            let mut observation = env.reset(&mut rng)?;
            let initial = -env.current_reward()?;
            let (mut steps, mut reached) = (0, false);
            let last = loop {
                let action = act(&env, &observation)?;
                let step = env.step(&action)?;
                steps += 1;
                if step.info == StepInfo::ObjectiveReached {
                    reached = true;
                }
                if step.terminated || step.truncated {
                    break -step.reward;
                }
                observation = step.observation;
            };
            let counted = if reached { steps } else { max_steps };
            steps_counts[if reached {
                steps.min(max_steps)
            } else {
                max_steps + 1
            }] += 1;
            failures += usize::from(!reached);
            steps_sum += counted as f64;
            steps_sq += (counted * counted) as f64;
            initial_sum += initial;
            final_sum += last;
            final_counts[bin(last, FINAL_BINS)] += 1;
            initial_counts[bin(initial, INITIAL_BINS)] += 1;
        }
        let n = self.starts.len() as f64;
        let mean = steps_sum / n;
        Ok(Evaluation {
            mean_steps: mean,
            sd_steps: (steps_sq / n - mean * mean).max(0.0).sqrt(),
            failure_rate: failures as f64 / n,
            initial_rms_mm: initial_sum / n,
            final_rms_mm: final_sum / n,
            steps_counts,
            final_rms_counts: final_counts,
            initial_rms_counts: initial_counts,
        })
    }

    /// The SVD correction from the nominal response on the same initial states, on every line.
    fn svd_reference(&self) -> anyhow::Result<Vec<Evaluation>> {
        let env = self.env()?;
        let svd = SvdCorrector::new(env.nominal_response(), 0.0)?;
        self.evaluate_everywhere(|env, observation| Ok(svd.action(env, observation)))
    }

    fn random_steps(&self, interactions: usize) -> usize {
        (self.config.random_fraction * interactions as f64).ceil() as usize
    }

    /// Trains one instance and evaluates its actor.
    fn train_and_evaluate(
        &self,
        key: &RunKey,
        rng: &mut Xoshiro256PlusPlus,
    ) -> anyhow::Result<Trained> {
        let mut env = EpisodeRecorder::new(self.env()?);
        let (dim_s, dim_a) = (
            env.observation_space().dimension(),
            env.action_space().dimension(),
        );
        let random_steps = self.random_steps(key.interactions);
        match key.algorithm {
            Algorithm::Hybrid => {
                let source = self
                    .source
                    .as_ref()
                    .context("the hybrid agent needs the critic's sampler")?;
                let sampler = source.sampler()?;
                let mut config = self.config.hybrid.clone();
                config.agent.random_steps = random_steps;
                let agent = HybridActorCritic::hybrid(config, dim_s, dim_a, rng)?;
                self.train(agent, &mut env, key, Some(sampler.as_ref()), rng)
            }
            Algorithm::Ddpg => {
                let mut config = self.config.ddpg.clone();
                config.agent.random_steps = random_steps;
                let agent = Ddpg::ddpg(config, dim_s, dim_a, rng)?;
                self.train(agent, &mut env, key, None, rng)
            }
        }
    }

    /// Trains `agent` for the key's budget (a cut last episode still gets its updates) and
    /// evaluates its noise-free actor on every line.
    fn train<C: qbm_rl::Critic>(
        &self,
        mut agent: qbm_rl::ActorCritic<C>,
        env: &mut EpisodeRecorder<Awake>,
        key: &RunKey,
        sampler: Option<&dyn ising_model::Sampler>,
        rng: &mut Xoshiro256PlusPlus,
    ) -> anyhow::Result<Trained> {
        let mut trainer = Trainer::new(env, key.interactions);
        if let Some(sampler) = sampler {
            trainer = trainer.with_sampler(sampler);
        }
        trainer.train(&mut agent, rng, &mut ())?;
        trainer.end_training(&mut agent, rng)?;
        let log = trainer.log();
        let shown =
            key.run == 0 && Some(&key.interactions) == self.config.interactions.iter().max();
        let episodes = if shown {
            env.episodes().iter().map(TrainingEpisode::from).collect()
        } else {
            Vec::new()
        };
        let evaluations = self
            .evaluate_everywhere(|_, s| Ok(beamline_envs::Action::Continuous(agent.policy(s))))?;
        Ok((evaluations, log, agent.num_updates(), episodes))
    }
}

impl crate::runner::Study for StudyB<'_> {
    type Key = RunKey;
    type Outcome = RunResult;

    fn name(&self) -> &str {
        "study-b"
    }

    fn seed(&self) -> u64 {
        self.config.settings.seed
    }

    fn threads(&self) -> usize {
        self.config.settings.threads
    }

    /// The config as TOML; with an `optics` file, a last comment line with the file's size
    /// and FNV-1a (a comment, so that `config.toml` still loads as a config).
    fn resolved_config(&self) -> anyhow::Result<String> {
        let mut text = crate::runner::resolved_text(self.config)?;
        if let Some(stamp) = &self.line.stamp {
            if !text.ends_with('\n') {
                text.push('\n');
            }
            text.push_str(stamp);
        }
        Ok(text)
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
        for &algorithm in &self.config.algorithms {
            for &interactions in &self.config.interactions {
                for run in 0..self.config.settings.runs {
                    jobs.push(RunKey {
                        algorithm,
                        interactions,
                        run,
                    });
                }
            }
        }
        // Longest first (the hybrid agent's anneals dominate), so the threads finish together.
        jobs.sort_by_key(|k| std::cmp::Reverse((k.algorithm == Algorithm::Hybrid, k.interactions)));
        jobs
    }

    fn key(outcome: &RunResult) -> RunKey {
        outcome.key.clone()
    }

    fn run(&self, key: &RunKey, seed: u64) -> anyhow::Result<RunResult> {
        let start = Instant::now();
        let mut rng = agent_rng(seed, 0);
        let (mut evaluations, log, updates, training) = self.train_and_evaluate(key, &mut rng)?;
        let real = evaluations.split_off(1);
        Ok(RunResult {
            key: key.clone(),
            evaluation: evaluations.remove(0),
            real,
            episodes: log.episodes,
            updates,
            sampler_calls: log.anneals,
            sampler_seconds: log.sampler_seconds,
            qpu_access_seconds: log.qpu_access_seconds,
            seconds: start.elapsed().as_secs_f64(),
            training,
        })
    }

    fn describe(r: &RunResult) -> String {
        format!(
            "{} interactions={} run={} mean_steps={:.2} failures={:.1} % final_rms={:.2} mm \
             anneals={}",
            r.key.algorithm,
            r.key.interactions,
            r.key.run,
            r.evaluation.mean_steps,
            100.0 * r.evaluation.failure_rate,
            r.evaluation.final_rms_mm,
            r.sampler_calls
        )
    }

    fn report(&self, out: &Path, results: &[RunResult]) -> anyhow::Result<()> {
        let svd = self.svd_reference()?;
        let summary = summary::summarise(self.config, results, svd);
        let qpu = results
            .iter()
            .map(|r| (Kind::algorithm(&r.key), Kind::usage(r)));
        let objective = self.config.awake.objective_mm;
        let markdown = summary.markdown(self.config)
            + &training::section(&self.config.algorithms, results, objective)
            + &crate::usage::qpu_time_section(qpu);
        crate::runner::write_report(&out.join("summary.md"), &markdown)?;
        crate::runner::write_report(
            &out.join("summary.json"),
            &serde_json::to_string_pretty(&summary)?,
        )?;
        crate::runner::write_report(&out.join("convergence.svg"), &summary.convergence_svg()?)?;
        crate::runner::write_report(
            &out.join("histograms.svg"),
            &summary.histograms_svg(results)?,
        )?;
        if let Some(svg) = training::svg(&self.config.algorithms, results, objective)? {
            crate::runner::write_report(&out.join("training.svg"), &svg)?;
        }
        if let Some(svg) = summary.sim_to_real_svg(self.config, results)? {
            crate::runner::write_report(&out.join("sim-to-real.svg"), &svg)?;
        }
        Ok(())
    }
}

/// Study B as a kind of study (what `experiment`, `merge`, `--estimate` and `tune` know of it).
pub struct Kind;

/// What a search trial of Study B sets in the config: one algorithm, the `[tune]` budgets as
/// interactions, its runs, threads and (if `[tune]` says) evaluation episodes; no `[[real]]`
/// lines.
#[derive(Debug, Serialize)]
pub struct Trial {
    runs: usize,
    interactions: Vec<usize>,
    algorithms: Vec<String>,
    real: Cleared,
    threads: Option<usize>,
    evaluation_episodes: Option<usize>,
}

impl StudyKind for Kind {
    const NAME: &'static str = "study-b";
    const WHAT: &'static str =
        "hybrid actor-critic vs DDPG on the AWAKE electron line (paper Figs. 9-10)";
    const MAXIMISE: bool = false;

    type Config = StudyConfig;
    type Key = RunKey;
    type Outcome = RunResult;
    type Study<'c> = StudyB<'c>;
    type Trial = Trial;

    fn build(config: &StudyConfig) -> anyhow::Result<StudyB<'_>> {
        StudyB::new(config)
    }

    fn unstarted(config: &StudyConfig) -> anyhow::Result<StudyB<'_>> {
        StudyB::unstarted(config)
    }

    fn settings(config: &StudyConfig) -> &StudySettings {
        &config.settings
    }

    fn settings_mut(config: &mut StudyConfig) -> &mut StudySettings {
        &mut config.settings
    }

    fn on_qpu_path(config: &StudyConfig) -> StudyConfig {
        let mut config = config.clone();
        config.settings = config.settings.on_local_sapi();
        crate::source::pinned_to_annealer(&mut config.hybrid.critic, &config.annealer);
        config
    }

    fn run_of(key: &RunKey) -> usize {
        key.run
    }

    fn algorithm(key: &RunKey) -> String {
        key.algorithm.to_string()
    }

    /// Evaluations anneal nothing: the actor alone acts.
    fn usage(o: &RunResult) -> Usage {
        Usage {
            sampler_calls: o.sampler_calls,
            qpu_training_seconds: o.qpu_access_seconds,
            qpu_evaluation_seconds: 0.0,
        }
    }

    fn check_tune(tune: &TuneConfig) -> anyhow::Result<()> {
        tune.check_actor_critic(Self::NAME)?;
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
            "mean steps to the objective of {} after {:?} interactions, mean over runs",
            plan.algorithm, plan.budgets
        )
    }

    fn score(o: &RunResult) -> f64 {
        o.evaluation.mean_steps
    }

    fn trial(plan: &TrialPlan) -> Trial {
        Trial {
            runs: plan.runs,
            interactions: plan.budgets.clone(),
            algorithms: vec![plan.algorithm.clone()],
            real: Cleared,
            threads: plan.threads,
            evaluation_episodes: plan.tune.evaluation_episodes,
        }
    }

    fn apply(config: &mut StudyConfig, trial: Trial) -> anyhow::Result<()> {
        config.algorithms = trial
            .algorithms
            .iter()
            .map(|a| crate::kind::parsed("algorithm", a))
            .collect::<anyhow::Result<_>>()?;
        config.interactions = trial.interactions;
        config.real.clear();
        config.settings.runs = trial.runs;
        if let Some(episodes) = trial.evaluation_episodes {
            config.evaluation_episodes = episodes;
        }
        if let Some(t) = trial.threads {
            config.settings.threads = t;
        }
        validate(config)
    }
}

/// Groups results by algorithm and budget.
fn grouped(results: &[RunResult]) -> HashMap<(Algorithm, usize), Vec<&RunResult>> {
    let mut groups: HashMap<(Algorithm, usize), Vec<&RunResult>> = HashMap::new();
    for r in results {
        groups
            .entry((r.key.algorithm, r.key.interactions))
            .or_default()
            .push(r);
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn config_path(name: &str) -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../configs/{name}.toml"))
    }

    fn load(path: &Path) -> anyhow::Result<StudyConfig> {
        crate::kind::load::<Kind>(path)
    }

    fn temp(name: &str) -> PathBuf {
        let out =
            std::env::temp_dir().join(format!("qbm-rl-study-b-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        out
    }

    #[test]
    fn an_optics_file_of_ones_own_loads_and_identifies_the_run() {
        let dir = temp("optics");
        std::fs::create_dir_all(&dir).unwrap();
        let derived = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../crates/beamline-envs/tests/data/tt43_first_half_twiss.tfs");
        let original = std::fs::read_to_string(derived).unwrap();
        let file = dir.join("line.tfs");
        std::fs::write(&file, &original).unwrap();
        let text = std::fs::read_to_string(config_path("study-b")).unwrap();
        assert!(text.contains("[awake]\nplane = \"horizontal\"\n"));
        let with = |keys: &str| -> Result<StudyConfig, String> {
            toml::from_str(&text.replace(
                "[awake]\nplane = \"horizontal\"\n",
                &format!("[awake]\n{keys}\n"),
            ))
            .map_err(|e| e.to_string())
        };
        let keys = format!(
            "optics = {:?}\nplane = \"vertical\"\nbpms = {{ name = \"BPM.*\" }}\n\
             correctors = {{ keyword = \"KICKER\" }}",
            file.display().to_string()
        );
        let config = with(&keys).unwrap();
        let study = StudyB::unstarted(&config).unwrap();
        let env = study.env().unwrap();
        assert_eq!(env.observation_space().dimension(), 5);
        assert_eq!(env.action_space().dimension(), 5);
        let resolved = crate::runner::Study::resolved_config(&study).unwrap();
        let stamp = format!(
            "# [awake] optics {:?}: {} bytes, FNV-1a {}\n",
            file.display().to_string(),
            original.len(),
            crate::runner::fingerprint(&original)
        );
        assert!(resolved.ends_with(&stamp), "{resolved}");
        // The stored config loads again as the same config (the stamp is a comment).
        assert_eq!(toml::from_str::<StudyConfig>(&resolved).unwrap(), config);
        // The file edited under the same path: another resolved config, so another run.
        std::fs::write(&file, original.replace("\"TWISS\"", "\"TWISS2\"")).unwrap();
        let edited =
            crate::runner::Study::resolved_config(&StudyB::unstarted(&config).unwrap()).unwrap();
        assert_ne!(edited, resolved);
        // The shipped line: nothing added, so earlier results folders resume.
        let shipped = load(&config_path("study-b")).unwrap();
        let plain =
            crate::runner::Study::resolved_config(&StudyB::unstarted(&shipped).unwrap()).unwrap();
        assert_eq!(plain, crate::runner::resolved_text(&shipped).unwrap());
        assert!(!plain.contains("optics") && !plain.contains("bpms"));
        // A missing file, a file without BPMs, an unknown selection: refused by name.
        let missing = with("optics = \"no/such/line.tfs\"").unwrap();
        let err = format!("{:#}", validate(&missing).unwrap_err());
        assert!(
            err.starts_with("[awake] optics = \"no/such/line.tfs\": cannot read no/such/line.tfs:"),
            "{err}"
        );
        let no_bpms: String = original
            .lines()
            .filter(|l| !l.contains("\"MONITOR\""))
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(&file, no_bpms).unwrap();
        let err = format!("{:#}", validate(&config).unwrap_err());
        assert!(
            err.contains(&format!(
                "{}: no BPMs selected: no element's name matches BPM.*",
                file.display()
            )),
            "{err}"
        );
        let err = with("bpms = { pattern = \"BPM.*\" }").unwrap_err();
        assert!(err.contains("pattern"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
