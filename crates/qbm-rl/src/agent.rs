//! The one interface every agent implements, and what the [`Trainer`](crate::Trainer) tells the
//! [`Observer`]s that watch it.
//!
//! An agent does not own a training loop: the trainer steps the environment, hands the agent
//! each state ([`Agent::act`]) and each transition ([`Agent::observe`]), and tells it when an
//! episode ends ([`Agent::end_episode`]). What an agent needs from outside (the sampler of its
//! QBM, the random stream) comes in a [`Context`] with every call, so the trainer can count the
//! anneals and an evaluation can use its own stream.

use beamline_envs::Action;
use ising_model::Sampler;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::error::{Result, invalid};
use crate::replay::Transition;

/// Where a call stands in training: step `step` (from 0) of the `total` the schedules span.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// The environment step being taken, from 0.
    pub step: usize,
    /// The steps the agent's schedules (exploration, learning rates) span.
    pub total: usize,
}

/// What an agent may use during a call: the sampler of its Boltzmann machines (none for the
/// classical agents) and the random stream.
pub struct Context<'a> {
    sampler: Option<&'a dyn Sampler>,
    /// The random stream of this call (exploration, replay draws, anneal seeds).
    pub rng: &'a mut Xoshiro256PlusPlus,
}

impl<'a> Context<'a> {
    /// A context with a sampler (`None` for agents that need none).
    pub fn new(sampler: Option<&'a dyn Sampler>, rng: &'a mut Xoshiro256PlusPlus) -> Self {
        Context { sampler, rng }
    }

    /// The sampler, or an error naming the agent that needs one.
    pub fn sampler(&self, agent: &str) -> Result<&'a dyn Sampler> {
        self.sampler.ok_or_else(|| {
            invalid(
                "sampler",
                &format!("is needed by the {agent} agent (its Q-values are anneals)"),
                "none",
            )
        })
    }
}

/// A reinforcement-learning agent, driven by a [`Trainer`](crate::Trainer).
///
/// The trainer calls, per environment step: [`act`](Agent::act) on the current state, then
/// [`observe`](Agent::observe) with the transition (where the agent stores and learns), then,
/// if the episode ended, [`end_episode`](Agent::end_episode). [`greedy`](Agent::greedy) is the
/// policy an evaluation scores: no exploration, no learning.
pub trait Agent {
    /// The agent's name in errors and logs (`"FERL"`, `"DQN"`).
    fn name(&self) -> &str;

    /// The action to take in `state` during training (exploration included).
    fn act(&mut self, state: &[f64], progress: Progress, cx: &mut Context<'_>) -> Result<Action>;

    /// Learns from one transition (stores it, updates from it or from replay).
    fn observe(
        &mut self,
        transition: Transition,
        progress: Progress,
        cx: &mut Context<'_>,
    ) -> Result<()>;

    /// The episode has ended (terminated or truncated); agents that update per episode do so
    /// here. `progress` is that of the episode's last step.
    fn end_episode(&mut self, progress: Progress, cx: &mut Context<'_>) -> Result<()> {
        let _ = (progress, cx);
        Ok(())
    }

    /// The greedy action in `state`, for evaluation.
    fn greedy(&mut self, state: &[f64], cx: &mut Context<'_>) -> Result<Action>;
}

/// One step as the trainer saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord<'a> {
    /// The step's index in the training, from 0.
    pub step: usize,
    /// The episode it belongs to, from 0.
    pub episode: usize,
    /// The transition.
    pub transition: &'a Transition,
}

/// One finished episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRecord {
    /// The episode's index, from 0.
    pub episode: usize,
    /// Its steps.
    pub length: usize,
    /// The sum of its rewards.
    pub total_reward: f64,
    /// Whether it ended in a terminal state (else it was truncated).
    pub terminated: bool,
    /// Training steps taken so far, this episode's included.
    pub steps: usize,
}

/// Watches a training: every method does nothing unless overridden (argmin's observers).
pub trait Observer {
    /// After each step's [`Agent::observe`].
    fn step(&mut self, record: &StepRecord<'_>) {
        let _ = record;
    }

    /// After each episode's [`Agent::end_episode`].
    fn episode(&mut self, record: &EpisodeRecord) {
        let _ = record;
    }
}

/// The observer that watches nothing.
impl Observer for () {}

/// Every observer of the list, in order.
impl Observer for [&mut dyn Observer] {
    fn step(&mut self, record: &StepRecord<'_>) {
        self.iter_mut().for_each(|o| o.step(record));
    }

    fn episode(&mut self, record: &EpisodeRecord) {
        self.iter_mut().for_each(|o| o.episode(record));
    }
}

/// The discrete index of `action`, or an error naming the agent that needs one.
pub(crate) fn discrete(action: &Action, agent: &str, num_actions: usize) -> Result<usize> {
    match action {
        Action::Discrete(a) if *a < num_actions => Ok(*a),
        Action::Discrete(a) => Err(invalid(
            "action",
            &format!("must be below {num_actions} for the {agent} agent"),
            a,
        )),
        Action::Continuous(v) => Err(invalid(
            "action",
            &format!("must be discrete for the {agent} agent"),
            format!("{v:?}"),
        )),
    }
}
