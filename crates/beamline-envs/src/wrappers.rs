//! Wrappers a user expects: a step limit and an episode recorder.

use rand_xoshiro::Xoshiro256PlusPlus;

use crate::env::{Action, Env, Space, Step, StepInfo};
use crate::error::{EnvError, Result};

/// Counts the steps of an episode and truncates it at a limit: the one place where truncation
/// is decided, for [`TimeLimit`] and for the environments' own default limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct StepLimit {
    pub(crate) max_steps: usize,
    pub(crate) steps: usize,
}

impl StepLimit {
    pub(crate) fn new(field: &str, max_steps: usize) -> Result<Self> {
        if max_steps == 0 {
            return Err(crate::error::invalid(field, "must be at least 1", 0));
        }
        Ok(StepLimit {
            max_steps,
            steps: 0,
        })
    }

    /// Counts `step`; marks it truncated when it is the last one allowed and not terminal.
    pub(crate) fn count(&mut self, step: &mut Step) {
        self.steps += 1;
        if !step.terminated && self.steps >= self.max_steps {
            step.truncated = true;
            step.info = StepInfo::StepLimit;
        }
    }
}

/// Truncates episodes after `max_steps` steps (Gymnasium's `TimeLimit`).
#[derive(Debug, Clone)]
pub struct TimeLimit<E> {
    env: E,
    limit: StepLimit,
    ended: bool,
}

impl<E: Env> TimeLimit<E> {
    /// Wraps `env`; `max_steps` must be at least 1.
    pub fn new(env: E, max_steps: usize) -> Result<Self> {
        let limit = StepLimit::new("max_steps", max_steps)?;
        Ok(TimeLimit {
            env,
            limit,
            ended: true,
        })
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.env
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> usize {
        self.limit.steps
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn observation_space(&self) -> Space {
        self.env.observation_space()
    }

    fn action_space(&self) -> Space {
        self.env.action_space()
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>> {
        self.limit.steps = 0;
        self.ended = false;
        self.env.reset(rng)
    }

    fn step(&mut self, action: &Action) -> Result<Step> {
        if self.ended {
            return Err(EnvError::NeedsReset("after the episode ended"));
        }
        let mut step = self.env.step(action)?;
        self.limit.count(&mut step);
        self.ended = step.terminated || step.truncated;
        Ok(step)
    }

    fn current_reward(&self) -> Result<f64> {
        self.env.current_reward()
    }
}

/// One finished (or running) episode, as the evaluation code reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeStats {
    /// Reward of the initial state.
    pub initial_reward: f64,
    /// Reward of the last state.
    pub final_reward: f64,
    /// Steps taken.
    pub steps: usize,
    /// Whether the objective was reached.
    pub objective_reached: bool,
    /// Whether the beam was lost.
    pub beam_lost: bool,
}

/// Records every episode's initial and final reward, length and outcome.
#[derive(Debug, Clone)]
pub struct EpisodeRecorder<E> {
    env: E,
    current: Option<EpisodeStats>,
    episodes: Vec<EpisodeStats>,
}

impl<E: Env> EpisodeRecorder<E> {
    /// Wraps `env`.
    pub fn new(env: E) -> Self {
        EpisodeRecorder {
            env,
            current: None,
            episodes: Vec::new(),
        }
    }

    /// The finished episodes, oldest first.
    pub fn episodes(&self) -> &[EpisodeStats] {
        &self.episodes
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.env
    }
}

impl<E: Env> Env for EpisodeRecorder<E> {
    fn observation_space(&self) -> Space {
        self.env.observation_space()
    }

    fn action_space(&self) -> Space {
        self.env.action_space()
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>> {
        let observation = self.env.reset(rng)?;
        let reward = self.env.current_reward()?;
        self.current = Some(EpisodeStats {
            initial_reward: reward,
            final_reward: reward,
            steps: 0,
            objective_reached: false,
            beam_lost: false,
        });
        Ok(observation)
    }

    fn step(&mut self, action: &Action) -> Result<Step> {
        let step = self.env.step(action)?;
        let Some(current) = self.current.as_mut() else {
            return Err(EnvError::NeedsReset("before the first reset"));
        };
        current.final_reward = step.reward;
        current.steps += 1;
        current.objective_reached = step.info == StepInfo::ObjectiveReached;
        current.beam_lost = step.info == StepInfo::BeamLost;
        if step.terminated || step.truncated {
            self.episodes.push(*current);
            self.current = None;
        }
        Ok(step)
    }

    fn current_reward(&self) -> Result<f64> {
        self.env.current_reward()
    }
}
