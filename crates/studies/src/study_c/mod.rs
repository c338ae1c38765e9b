//! Study C: the paper's open question. Study B found the hybrid actor-critic more sample
//! efficient than DDPG on AWAKE, whose dynamics are linear; the paper asks whether the
//! advantage "may be more apparent for environments with more complex dynamics". Here both
//! agents learn two nonlinear Gymnasium tasks ([`control_envs`]): `Pendulum-v1` (the swing-up,
//! dense reward) and `MountainCarContinuous-v0` (sparse reward: exploration matters).
//!
//! Each task has its own agents' settings (`[pendulum]`, `[mountain-car]`: each agent tuned
//! for it), its budgets (`[interactions]`), and a threshold: Pendulum a mean return of at least
//! -200 over the evaluation episodes, MountainCar the goal reached in at least 90 % of them.
//! Every instance is evaluated, noise-free, on the same fixed initial states (seeded from the
//! study seed alone); the report gives each agent's first budget meeting the threshold with a
//! bootstrap interval over the instances, and the ratio of DDPG's budget to the hybrid's: the
//! study's answer.

mod summary;

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, bail};
use beamline_envs::{Action, Env, RewardScale};
use control_envs::{MountainCarConfig, MountainCarContinuous, Pendulum, PendulumConfig};
use qbm_rl::{Ddpg, DdpgConfig, HybridActorCritic, HybridConfig, Trainer, agent_rng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use sqa::AnnealParameters;

use crate::kind::{StudyKind, TrialPlan, Usage};
use crate::settings::StudySettings;
use crate::source::SampleSource;
pub use crate::study_b::Algorithm;
use crate::tune::settings::TuneConfig;

/// A task of the study, by its config name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// Gymnasium's `Pendulum-v1`.
    Pendulum,
    /// Gymnasium's `MountainCarContinuous-v0`.
    MountainCar,
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Task::Pendulum => "pendulum",
            Task::MountainCar => "mountain-car",
        })
    }
}

/// Pendulum's threshold: the mean return over the evaluation episodes.
pub const PENDULUM_RETURN: f64 = -200.0;
/// MountainCar's threshold: the share of evaluation episodes that reach the goal.
pub const MOUNTAIN_CAR_GOALS: f64 = 0.9;

impl Task {
    /// Gymnasium's id of the task.
    pub fn gymnasium_id(self) -> &'static str {
        match self {
            Task::Pendulum => "Pendulum-v1",
            Task::MountainCar => "MountainCarContinuous-v0",
        }
    }

    /// The threshold, in words.
    pub fn threshold(self) -> String {
        match self {
            Task::Pendulum => format!("mean return >= {PENDULUM_RETURN}"),
            Task::MountainCar => {
                format!(
                    "goal reached in >= {:.0} % of episodes",
                    100.0 * MOUNTAIN_CAR_GOALS
                )
            }
        }
    }

    /// Whether the instances' evaluations, pooled (means over instances), meet the threshold.
    pub fn meets(self, evaluations: &[Evaluation]) -> bool {
        if evaluations.is_empty() {
            return false;
        }
        let mean = |f: fn(&Evaluation) -> f64| {
            crate::stats::mean(&evaluations.iter().map(f).collect::<Vec<_>>())
        };
        match self {
            Task::Pendulum => mean(|e| e.mean_return) >= PENDULUM_RETURN,
            Task::MountainCar => mean(|e| e.goal_rate) >= MOUNTAIN_CAR_GOALS,
        }
    }
}

/// Budgets (agent-environment interactions) per task.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budgets {
    /// Pendulum's budgets.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pendulum: Vec<usize>,
    /// MountainCar's budgets.
    #[serde(
        default,
        rename = "mountain-car",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub mountain_car: Vec<usize>,
}

impl Budgets {
    /// The budgets of `task`.
    pub fn of(&self, task: Task) -> &[usize] {
        match task {
            Task::Pendulum => &self.pendulum,
            Task::MountainCar => &self.mountain_car,
        }
    }

    fn set(&mut self, task: Task, budgets: Vec<usize>) {
        match task {
            Task::Pendulum => self.pendulum = budgets,
            Task::MountainCar => self.mountain_car = budgets,
        }
    }
}

/// A value for each agent (each tuned for itself): `{ hybrid = 0.5, ddpg = 0.5 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerAgent<T> {
    /// The hybrid actor-critic's.
    pub hybrid: T,
    /// DDPG's.
    pub ddpg: T,
}

impl<T: Copy> PerAgent<T> {
    /// `algorithm`'s value.
    pub fn of(&self, algorithm: Algorithm) -> T {
        match algorithm {
            Algorithm::Hybrid => self.hybrid,
            Algorithm::Ddpg => self.ddpg,
        }
    }
}

/// One task's settings: the environment's, and each agent's own (each tuned for the task).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setup<T> {
    /// Per agent, the share of each budget taken by uniformly random actions first (rounded
    /// up).
    pub random_fraction: PerAgent<f64>,
    /// Per agent, the factor of every training reward (evaluations report the task's own
    /// returns): the units each agent's value function copes with best.
    #[serde(default = "unit_scales")]
    pub reward_scale: PerAgent<f64>,
    /// The environment (default: Gymnasium's).
    #[serde(default)]
    pub env: T,
    /// The hybrid agent's critic's annealer.
    pub annealer: AnnealParameters,
    /// The hybrid actor-critic.
    pub hybrid: HybridConfig,
    /// DDPG.
    pub ddpg: DdpgConfig,
}

fn unit_scales() -> PerAgent<f64> {
    PerAgent {
        hybrid: 1.0,
        ddpg: 1.0,
    }
}

/// The study's configuration (`configs/study-c.toml`; unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// The seed, runs (instances per task, algorithm and budget), threads and sampler, at the
    /// file's top level.
    #[serde(flatten, deserialize_with = "crate::settings::named")]
    pub settings: StudySettings,
    /// Algorithms: `hybrid`, `ddpg`.
    pub algorithms: Vec<Algorithm>,
    /// Tasks: `pendulum`, `mountain-car`; each needs its table and its budgets.
    pub tasks: Vec<Task>,
    /// Evaluation episodes per instance, the same initial states for all.
    pub evaluation_episodes: usize,
    /// Budgets per task.
    pub interactions: Budgets,
    /// Pendulum's settings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pendulum: Option<Setup<PendulumConfig>>,
    /// MountainCar's settings.
    #[serde(
        default,
        rename = "mountain-car",
        skip_serializing_if = "Option::is_none"
    )]
    pub mountain_car: Option<Setup<MountainCarConfig>>,
}

/// What a task's agents and training need of its [`Setup`], whatever its environment's type.
#[derive(Debug, Clone, Copy)]
struct Agents<'c> {
    random_fraction: PerAgent<f64>,
    reward_scale: PerAgent<f64>,
    annealer: &'c AnnealParameters,
    hybrid: &'c HybridConfig,
    ddpg: &'c DdpgConfig,
}

impl<'c, T> From<&'c Setup<T>> for Agents<'c> {
    fn from(s: &'c Setup<T>) -> Self {
        Agents {
            random_fraction: s.random_fraction,
            reward_scale: s.reward_scale,
            annealer: &s.annealer,
            hybrid: &s.hybrid,
            ddpg: &s.ddpg,
        }
    }
}

impl StudyConfig {
    /// The agents' settings of `task`, or an error naming its missing table.
    fn agents(&self, task: Task) -> anyhow::Result<Agents<'_>> {
        let agents = match task {
            Task::Pendulum => self.pendulum.as_ref().map(Agents::from),
            Task::MountainCar => self.mountain_car.as_ref().map(Agents::from),
        };
        agents.with_context(|| format!("tasks names {task}, but the config has no [{task}] table"))
    }

    /// A fresh environment of `task`.
    fn env(&self, task: Task) -> anyhow::Result<Box<dyn Env + Send>> {
        let context = || format!("the [{task}.env] settings");
        Ok(match task {
            Task::Pendulum => {
                let config = self.pendulum.as_ref().map(|s| s.env).unwrap_or_default();
                Box::new(Pendulum::new(config).with_context(context)?)
            }
            Task::MountainCar => {
                let config = self
                    .mountain_car
                    .as_ref()
                    .map(|s| s.env)
                    .unwrap_or_default();
                Box::new(MountainCarContinuous::new(config).with_context(context)?)
            }
        })
    }
}

/// What identifies an instance: task, algorithm, budget, index.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct RunKey {
    /// The task.
    pub task: Task,
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Agent-environment steps of training.
    pub interactions: usize,
    /// Instance index.
    pub run: usize,
}

/// The key's text, which seeds the instance's stream: `pendulum|hybrid|5000|3`.
impl std::fmt::Display for RunKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}|{}|{}|{}",
            self.task, self.algorithm, self.interactions, self.run
        )
    }
}

/// One instance's evaluation over the fixed initial states.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Mean return (the task's own rewards, unscaled).
    pub mean_return: f64,
    /// Standard deviation of the returns over the episodes.
    pub sd_return: f64,
    /// Share of episodes that reached the goal (MountainCar; 0 for Pendulum, which has none).
    pub goal_rate: f64,
    /// Mean episode length, steps.
    pub mean_steps: f64,
}

/// One trained and evaluated instance: a line of `runs.jsonl`.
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
    /// QPU access time the critic's sampler reported during training, s.
    #[serde(default)]
    pub qpu_access_seconds: f64,
    /// Wall time of training and evaluation, s.
    pub seconds: f64,
}

/// Checks a whole config as a run does before anything is written.
pub fn validate(config: &StudyConfig) -> anyhow::Result<()> {
    for (field, value) in [
        ("runs", config.settings.runs),
        ("evaluation_episodes", config.evaluation_episodes),
        ("tasks", config.tasks.len()),
        ("algorithms", config.algorithms.len()),
    ] {
        if value == 0 {
            bail!("{field}: must have at least 1");
        }
    }
    for &task in &config.tasks {
        let budgets = config.interactions.of(task);
        if budgets.is_empty() || budgets.contains(&0) {
            bail!("[interactions] {task} = {budgets:?}: needs budgets, each at least 1");
        }
        let agents = config.agents(task)?;
        for algorithm in [Algorithm::Hybrid, Algorithm::Ddpg] {
            let fraction = agents.random_fraction.of(algorithm);
            if !(0.0..=1.0).contains(&fraction) {
                bail!("[{task}] random_fraction.{algorithm} = {fraction}: must be in [0, 1]");
            }
            RewardScale::new(config.env(task)?, agents.reward_scale.of(algorithm))
                .with_context(|| format!("[{task}] reward_scale.{algorithm}"))?;
        }
        let env = config.env(task)?;
        let dims = (
            env.observation_space().dimension(),
            env.action_space().dimension(),
        );
        crate::source::check_actor_critics(
            &format!("{task}."),
            dims,
            agents.ddpg,
            agents.hybrid,
            agents.annealer,
            config.settings.sampler,
        )?;
    }
    Ok(())
}

/// Study C as the runner runs it.
pub struct StudyC<'c> {
    config: &'c StudyConfig,
    /// Each task's critic sampler (where the hybrid agent runs).
    sources: Vec<(Task, SampleSource)>,
    /// The evaluation's initial states, the same for every instance.
    starts: Vec<u64>,
}

impl<'c> StudyC<'c> {
    /// Checks the config and starts each task's critic sampler.
    pub fn new(config: &'c StudyConfig) -> anyhow::Result<Self> {
        let mut study = Self::unstarted(config)?;
        if config.algorithms.contains(&Algorithm::Hybrid) {
            for &task in &config.tasks {
                let agents = config.agents(task)?;
                let critic = &agents.hybrid.critic;
                let source = SampleSource::start(
                    config.settings.sampler,
                    agents.annealer,
                    config.settings.dwave.as_ref(),
                    config.settings.local_solver,
                    [critic.cell_rows, critic.cell_cols, 4],
                )
                .with_context(|| format!("starting {task}'s critic sampler"))?;
                study.sources.push((task, source));
            }
        }
        Ok(study)
    }

    /// The study checked but without its samplers started (merging, reporting).
    pub fn unstarted(config: &'c StudyConfig) -> anyhow::Result<Self> {
        validate(config)?;
        let starts = (0..config.evaluation_episodes)
            .map(|i| crate::runner::job_seed(config.settings.seed, &format!("evaluation|{i}")))
            .collect();
        Ok(StudyC {
            config,
            sources: Vec::new(),
            starts,
        })
    }

    /// Runs every evaluation episode of `task` with `act` choosing the actions.
    fn evaluate(
        &self,
        task: Task,
        mut act: impl FnMut(&[f64]) -> Vec<f64>,
    ) -> anyhow::Result<Evaluation> {
        let mut env = self.config.env(task)?;
        let (mut returns, mut steps, mut goals) = (Vec::new(), 0usize, 0usize);
        for &start in &self.starts {
            let mut observation = env.reset(&mut agent_rng(start, 0))?;
            let mut ret = 0.0;
            loop {
                let step = env.step(&Action::Continuous(act(&observation)))?;
                ret += step.reward;
                steps += 1;
                if step.terminated || step.truncated {
                    goals += usize::from(step.terminated);
                    break;
                }
                observation = step.observation;
            }
            returns.push(ret);
        }
        let n = self.starts.len() as f64;
        Ok(Evaluation {
            mean_return: crate::stats::mean(&returns),
            sd_return: population_sd(&returns),
            goal_rate: goals as f64 / n,
            mean_steps: steps as f64 / n,
        })
    }

    /// Trains one instance and evaluates its actor: the evaluation, the training's log and the
    /// updates made.
    fn train_and_evaluate(
        &self,
        key: &RunKey,
        rng: &mut Xoshiro256PlusPlus,
    ) -> anyhow::Result<(Evaluation, qbm_rl::TrainingLog, usize)> {
        let agents = self.config.agents(key.task)?;
        let scale = agents.reward_scale.of(key.algorithm);
        let mut env = RewardScale::new(self.config.env(key.task)?, scale)?;
        let (dim_s, dim_a) = (
            env.observation_space().dimension(),
            env.action_space().dimension(),
        );
        let fraction = agents.random_fraction.of(key.algorithm);
        let random_steps = (fraction * key.interactions as f64).ceil() as usize;
        match key.algorithm {
            Algorithm::Hybrid => {
                let source = self
                    .sources
                    .iter()
                    .find(|(t, _)| *t == key.task)
                    .map(|(_, s)| s)
                    .context("the hybrid agent needs the critic's sampler")?;
                let sampler = source.sampler()?;
                let mut config = agents.hybrid.clone();
                config.agent.random_steps = random_steps;
                let agent = HybridActorCritic::hybrid(config, dim_s, dim_a, rng)?;
                self.train(agent, &mut env, key, Some(sampler.as_ref()), rng)
            }
            Algorithm::Ddpg => {
                let mut config = agents.ddpg.clone();
                config.agent.random_steps = random_steps;
                let agent = Ddpg::ddpg(config, dim_s, dim_a, rng)?;
                self.train(agent, &mut env, key, None, rng)
            }
        }
    }

    /// Trains `agent` for the key's budget and evaluates its noise-free actor.
    fn train<C: qbm_rl::Critic>(
        &self,
        mut agent: qbm_rl::ActorCritic<C>,
        env: &mut dyn Env,
        key: &RunKey,
        sampler: Option<&dyn ising_model::Sampler>,
        rng: &mut Xoshiro256PlusPlus,
    ) -> anyhow::Result<(Evaluation, qbm_rl::TrainingLog, usize)> {
        let mut trainer = Trainer::new(env, key.interactions);
        if let Some(sampler) = sampler {
            trainer = trainer.with_sampler(sampler);
        }
        trainer.train(&mut agent, rng, &mut ())?;
        trainer.end_training(&mut agent, rng)?;
        let log = trainer.log();
        let evaluation = self.evaluate(key.task, |s| agent.policy(s))?;
        Ok((evaluation, log, agent.num_updates()))
    }
}

/// The standard deviation of `values` as a population's (the episodes are all there are).
fn population_sd(values: &[f64]) -> f64 {
    let m = crate::stats::mean(values);
    let n = values.len() as f64;
    (values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n).sqrt()
}

impl crate::runner::Study for StudyC<'_> {
    type Key = RunKey;
    type Outcome = RunResult;

    fn name(&self) -> &str {
        "study-c"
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
        for &task in &self.config.tasks {
            for &algorithm in &self.config.algorithms {
                for &interactions in self.config.interactions.of(task) {
                    for run in 0..self.config.settings.runs {
                        jobs.push(RunKey {
                            task,
                            algorithm,
                            interactions,
                            run,
                        });
                    }
                }
            }
        }
        // Longest first (the hybrid agent's anneals dominate), so the threads finish together.
        jobs.sort_by_key(|k| std::cmp::Reverse((k.interactions, k.algorithm == Algorithm::Hybrid)));
        jobs
    }

    fn key(outcome: &RunResult) -> RunKey {
        outcome.key.clone()
    }

    fn run(&self, key: &RunKey, seed: u64) -> anyhow::Result<RunResult> {
        let start = Instant::now();
        let mut rng = agent_rng(seed, 0);
        let (evaluation, log, updates) = self.train_and_evaluate(key, &mut rng)?;
        Ok(RunResult {
            key: key.clone(),
            evaluation,
            episodes: log.episodes,
            updates,
            sampler_calls: log.anneals,
            sampler_seconds: log.sampler_seconds,
            qpu_access_seconds: log.qpu_access_seconds,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    fn describe(r: &RunResult) -> String {
        format!(
            "{} {} interactions={} run={} mean_return={:.1} goals={:.0} % anneals={}",
            r.key.task,
            r.key.algorithm,
            r.key.interactions,
            r.key.run,
            r.evaluation.mean_return,
            100.0 * r.evaluation.goal_rate,
            r.sampler_calls
        )
    }

    fn report(&self, out: &Path, results: &[RunResult]) -> anyhow::Result<()> {
        let summary = summary::summarise(self.config, results);
        let qpu = results
            .iter()
            .map(|r| (Kind::algorithm(&r.key), Kind::usage(r)));
        let markdown = summary.markdown(self.config) + &crate::usage::qpu_time_section(qpu);
        crate::runner::write_report(&out.join("summary.md"), &markdown)?;
        crate::runner::write_report(
            &out.join("summary.json"),
            &serde_json::to_string_pretty(&summary)?,
        )?;
        crate::runner::write_report(&out.join("convergence.svg"), &summary.convergence_svg()?)?;
        Ok(())
    }
}

/// Study C as a kind of study.
pub struct Kind;

/// What a search trial of Study C sets: the tuned algorithm alone, the tuned task alone (if
/// `[tune] task` names one), the trial's budgets for its tasks, its runs, threads and (if
/// `[tune]` says) evaluation episodes.
#[derive(Debug, Serialize)]
pub struct Trial {
    runs: usize,
    interactions: Vec<usize>,
    algorithms: Vec<String>,
    tasks: Option<Vec<String>>,
    threads: Option<usize>,
    evaluation_episodes: Option<usize>,
}

impl StudyKind for Kind {
    const NAME: &'static str = "study-c";
    const WHAT: &'static str = "hybrid actor-critic vs DDPG on nonlinear tasks (Pendulum, MountainCar): the paper's open question";
    const MAXIMISE: bool = true;

    type Config = StudyConfig;
    type Key = RunKey;
    type Outcome = RunResult;
    type Study<'c> = StudyC<'c>;
    type Trial = Trial;

    fn build(config: &StudyConfig) -> anyhow::Result<StudyC<'_>> {
        StudyC::new(config)
    }

    fn unstarted(config: &StudyConfig) -> anyhow::Result<StudyC<'_>> {
        StudyC::unstarted(config)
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
        for setup in [
            config
                .pendulum
                .as_mut()
                .map(|s| (&mut s.hybrid.critic, &s.annealer)),
            config
                .mountain_car
                .as_mut()
                .map(|s| (&mut s.hybrid.critic, &s.annealer)),
        ]
        .into_iter()
        .flatten()
        {
            crate::source::pinned_to_annealer(setup.0, setup.1);
        }
        config
    }

    fn run_of(key: &RunKey) -> usize {
        key.run
    }

    fn algorithm(key: &RunKey) -> String {
        format!("{} ({})", key.algorithm, key.task)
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
        tune.check_actor_critic(Self::NAME)
    }

    fn metric(plan: &TrialPlan) -> String {
        format!(
            "mean evaluation return of {} after {:?} interactions, mean over runs",
            plan.algorithm, plan.budgets
        )
    }

    fn score(o: &RunResult) -> f64 {
        o.evaluation.mean_return
    }

    fn trial(plan: &TrialPlan) -> Trial {
        Trial {
            runs: plan.runs,
            interactions: plan.budgets.clone(),
            algorithms: vec![plan.algorithm.clone()],
            tasks: plan.tune.task.clone().map(|t| vec![t]),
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
        if let Some(tasks) = &trial.tasks {
            config.tasks = tasks
                .iter()
                .map(|t| crate::kind::parsed("task", t))
                .collect::<anyhow::Result<_>>()?;
        }
        for task in config.tasks.clone() {
            config.interactions.set(task, trial.interactions.clone());
        }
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
