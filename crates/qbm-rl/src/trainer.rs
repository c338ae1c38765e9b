//! The one training loop: the [`Trainer`] steps an environment for an [`Agent`], counts its
//! anneals through a [`CountingSampler`], and stops at milestones for evaluations.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use beamline_envs::{Action, Env};
use ising_model::{Ising, SampleSet, Sampler, SamplerError};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::agent::{Agent, Context, EpisodeRecord, Observer, Progress, StepRecord};
use crate::error::{Result, invalid};
use crate::replay::Transition;

/// A sampler that counts the calls made through it and the time they took.
pub struct CountingSampler<'a> {
    inner: &'a dyn Sampler,
    calls: AtomicUsize,
    nanos: AtomicU64,
    /// The `qpu_access_time` the sample sets reported, us.
    qpu_us: std::sync::Mutex<f64>,
}

impl<'a> CountingSampler<'a> {
    /// Counts the calls to `inner`.
    pub fn new(inner: &'a dyn Sampler) -> Self {
        CountingSampler {
            inner,
            calls: AtomicUsize::new(0),
            nanos: AtomicU64::new(0),
            qpu_us: std::sync::Mutex::new(0.0),
        }
    }

    /// The QPU access time the sampler reported so far (SAPI's `qpu_access_time` of every
    /// sample set; 0 for samplers that report none), s.
    pub fn qpu_access_seconds(&self) -> f64 {
        self.qpu_us.lock().map_or(0.0, |us| *us * 1e-6)
    }

    /// Adds the QPU access time of `sets`.
    fn account<'s>(&self, sets: impl Iterator<Item = &'s SampleSet>) {
        let us: f64 = sets
            .filter_map(|set| set.info().timing_us.get("qpu_access_time"))
            .sum();
        if us != 0.0
            && let Ok(mut total) = self.qpu_us.lock()
        {
            *total += us;
        }
    }

    /// Calls made so far (one per problem, batches included).
    pub fn calls(&self) -> usize {
        self.calls.load(Ordering::Relaxed)
    }

    /// Wall time spent in the sampler so far, s.
    pub fn seconds(&self) -> f64 {
        self.nanos.load(Ordering::Relaxed) as f64 * 1e-9
    }

    fn timed<T>(&self, problems: usize, f: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let out = f();
        let nanos = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.nanos.fetch_add(nanos, Ordering::Relaxed);
        self.calls.fetch_add(problems, Ordering::Relaxed);
        out
    }
}

impl Sampler for CountingSampler<'_> {
    fn sample(&self, problem: &Ising, seed: u64) -> std::result::Result<SampleSet, SamplerError> {
        let set = self.timed(1, || self.inner.sample(problem, seed))?;
        self.account(std::iter::once(&set));
        Ok(set)
    }

    fn sample_batch(
        &self,
        problems: &[(&Ising, u64)],
    ) -> std::result::Result<Vec<SampleSet>, SamplerError> {
        let sets = self.timed(problems.len(), || self.inner.sample_batch(problems))?;
        self.account(sets.iter());
        Ok(sets)
    }
}

/// What a training has done so far.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainingLog {
    /// Environment steps taken.
    pub steps: usize,
    /// Episodes finished.
    pub episodes: usize,
    /// Sampler calls (anneals) made by training, evaluations not counted.
    pub anneals: usize,
    /// Wall time spent in the sampler by training, s.
    pub sampler_seconds: f64,
    /// QPU access time reported for training's sample sets (a QPU, or the local SAPI server's
    /// timing model; 0 for the built-in annealer), s.
    pub qpu_access_seconds: f64,
}

/// The training loop of every agent: one environment step at a time, a reset whenever an
/// episode has ended, the agent told each state, transition and episode end.
///
/// ```
/// use beamline_envs::Tt24;
/// use qbm_rl::{DqnAgent, DqnConfig, Trainer, agent_rng};
/// let mut env = Tt24::paper()?;
/// let mut rng = agent_rng(1, 0);
/// let mut agent = DqnAgent::new(DqnConfig::default(), 1, 2, &mut rng)?;
/// // 200 steps, evaluated after 100 and after 200 on the same agent.
/// let mut trainer = Trainer::new(&mut env, 200);
/// let mut scores = Vec::new();
/// for milestone in [100, 200] {
///     trainer.train_to(&mut agent, milestone, &mut rng, &mut ())?;
///     let mut policy = trainer.policy(&mut agent, &mut rng);
///     scores.push(Tt24::paper()?.optimality(50, |s| policy.discrete(s).unwrap_or(0)));
/// }
/// assert_eq!(trainer.log().steps, 200);
/// assert!(scores.iter().all(|s| (0.0..=1.0).contains(s)));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Trainer<'a> {
    env: &'a mut dyn Env,
    training: Option<CountingSampler<'a>>,
    evaluation: Option<CountingSampler<'a>>,
    horizon: usize,
    state: Option<Vec<f64>>,
    episode: (usize, f64),
    log: TrainingLog,
}

impl<'a> Trainer<'a> {
    /// A trainer on `env` whose agent's schedules span `horizon` steps.
    pub fn new(env: &'a mut dyn Env, horizon: usize) -> Self {
        Trainer {
            env,
            training: None,
            evaluation: None,
            horizon,
            state: None,
            episode: (0, 0.0),
            log: TrainingLog::default(),
        }
    }

    /// Gives the agent `sampler` for its anneals (training and evaluation counted apart).
    pub fn with_sampler(mut self, sampler: &'a dyn Sampler) -> Self {
        self.training = Some(CountingSampler::new(sampler));
        self.evaluation = Some(CountingSampler::new(sampler));
        self
    }

    /// What the training has done so far.
    pub fn log(&self) -> TrainingLog {
        let mut log = self.log.clone();
        if let Some(s) = &self.training {
            log.anneals = s.calls();
            log.sampler_seconds = s.seconds();
            log.qpu_access_seconds = s.qpu_access_seconds();
        }
        log
    }

    /// Anneals made by evaluations (through [`policy`](Self::policy)) so far.
    pub fn evaluation_anneals(&self) -> usize {
        self.evaluation.as_ref().map_or(0, CountingSampler::calls)
    }

    /// QPU access time reported for evaluations' sample sets so far, s.
    pub fn evaluation_qpu_access_seconds(&self) -> f64 {
        self.evaluation
            .as_ref()
            .map_or(0.0, CountingSampler::qpu_access_seconds)
    }

    /// Trains until `until` steps have been taken in all (a no-op if already there); `until`
    /// must not pass the horizon.
    pub fn train_to(
        &mut self,
        agent: &mut dyn Agent,
        until: usize,
        rng: &mut Xoshiro256PlusPlus,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        if until > self.horizon {
            return Err(invalid(
                "training milestone",
                &format!("must not pass the horizon of {} steps", self.horizon),
                until,
            ));
        }
        while self.log.steps < until {
            self.step(agent, rng, observer)?;
        }
        Ok(())
    }

    /// Trains to the horizon.
    pub fn train(
        &mut self,
        agent: &mut dyn Agent,
        rng: &mut Xoshiro256PlusPlus,
        observer: &mut dyn Observer,
    ) -> Result<TrainingLog> {
        self.train_to(agent, self.horizon, rng, observer)?;
        Ok(self.log())
    }

    fn step(
        &mut self,
        agent: &mut dyn Agent,
        rng: &mut Xoshiro256PlusPlus,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        let progress = Progress {
            step: self.log.steps,
            total: self.horizon,
        };
        let sampler = self.training.as_ref().map(|s| s as &dyn Sampler);
        let state = match self.state.take() {
            Some(s) => s,
            None => self.env.reset(rng)?,
        };
        let action = agent.act(&state, progress, &mut Context::new(sampler, rng))?;
        let step = self.env.step(&action)?;
        let ended = step.terminated || step.truncated;
        if !ended {
            self.state = Some(step.observation.clone());
        }
        let transition = Transition {
            state,
            action,
            reward: step.reward,
            next_state: step.observation,
            terminal: step.terminated,
            truncated: step.truncated,
        };
        self.episode.0 += 1;
        self.episode.1 += transition.reward;
        observer.step(&StepRecord {
            step: progress.step,
            episode: self.log.episodes,
            transition: &transition,
        });
        agent.observe(transition, progress, &mut Context::new(sampler, rng))?;
        self.log.steps += 1;
        if ended {
            agent.end_episode(progress, &mut Context::new(sampler, rng))?;
            observer.episode(&EpisodeRecord {
                episode: self.log.episodes,
                length: self.episode.0,
                total_reward: self.episode.1,
                terminated: step.terminated,
                steps: self.log.steps,
            });
            self.log.episodes += 1;
            self.episode = (0, 0.0);
        }
        Ok(())
    }

    /// Ends a training whose budget ran out inside an episode: the agent is told the episode
    /// is over (agents that update at episode ends learn from its steps), no step is taken and
    /// no episode is counted as finished. A no-op between episodes.
    pub fn end_training(
        &mut self,
        agent: &mut dyn Agent,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<()> {
        if self.state.take().is_none() || self.log.steps == 0 {
            return Ok(());
        }
        let progress = Progress {
            step: self.log.steps - 1,
            total: self.horizon,
        };
        let sampler = self.training.as_ref().map(|s| s as &dyn Sampler);
        self.episode = (0, 0.0);
        agent.end_episode(progress, &mut Context::new(sampler, rng))
    }

    /// The agent's greedy policy for an evaluation, its anneals counted apart from training's.
    pub fn policy<'p>(
        &'p self,
        agent: &'p mut dyn Agent,
        rng: &'p mut Xoshiro256PlusPlus,
    ) -> Policy<'p> {
        Policy {
            agent,
            sampler: self.evaluation.as_ref().map(|s| s as &dyn Sampler),
            rng,
        }
    }
}

/// An agent's greedy policy with what it needs to act: for evaluations.
pub struct Policy<'p> {
    agent: &'p mut dyn Agent,
    sampler: Option<&'p dyn Sampler>,
    rng: &'p mut Xoshiro256PlusPlus,
}

impl<'p> Policy<'p> {
    /// A policy of `agent` with `sampler` (for agents trained without a [`Trainer`]).
    pub fn new(
        agent: &'p mut dyn Agent,
        sampler: Option<&'p dyn Sampler>,
        rng: &'p mut Xoshiro256PlusPlus,
    ) -> Self {
        Policy {
            agent,
            sampler,
            rng,
        }
    }

    /// The greedy action in `state`.
    pub fn action(&mut self, state: &[f64]) -> Result<Action> {
        self.agent
            .greedy(state, &mut Context::new(self.sampler, self.rng))
    }

    /// The greedy action's index, for discrete agents.
    pub fn discrete(&mut self, state: &[f64]) -> Result<usize> {
        match self.action(state)? {
            Action::Discrete(a) => Ok(a),
            Action::Continuous(v) => Err(invalid(
                "greedy action",
                "must be discrete for a discrete evaluation",
                format!("{v:?}"),
            )),
        }
    }
}
