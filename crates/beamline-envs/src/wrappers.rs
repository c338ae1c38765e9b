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

/// Multiplies every reward by a positive factor (Gymnasium's `TransformReward` with a scale):
/// the same learning problem in the units an agent's value function copes with best.
#[derive(Debug, Clone)]
pub struct RewardScale<E> {
    env: E,
    scale: f64,
}

impl<E: Env> RewardScale<E> {
    /// Wraps `env`; `scale` must be finite and positive.
    pub fn new(env: E, scale: f64) -> Result<Self> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(crate::error::invalid(
                "reward_scale",
                "must be finite and positive",
                scale,
            ));
        }
        Ok(RewardScale { env, scale })
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.env
    }
}

impl<E: Env> Env for RewardScale<E> {
    fn observation_space(&self) -> Space {
        self.env.observation_space()
    }

    fn action_space(&self) -> Space {
        self.env.action_space()
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>> {
        self.env.reset(rng)
    }

    fn step(&mut self, action: &Action) -> Result<Step> {
        let mut step = self.env.step(action)?;
        step.reward *= self.scale;
        Ok(step)
    }

    fn current_reward(&self) -> Result<f64> {
        Ok(self.env.current_reward()? * self.scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Tt24;
    use rand::SeedableRng as _;

    #[test]
    fn a_reward_scale_scales_every_reward_and_nothing_else() {
        let mut plain = Tt24::paper().unwrap();
        let mut scaled = RewardScale::new(Tt24::paper().unwrap(), 0.25).unwrap();
        let a = plain
            .reset(&mut Xoshiro256PlusPlus::seed_from_u64(3))
            .unwrap();
        let b = scaled
            .reset(&mut Xoshiro256PlusPlus::seed_from_u64(3))
            .unwrap();
        assert_eq!(a, b);
        assert_eq!(
            scaled.current_reward().unwrap(),
            0.25 * plain.current_reward().unwrap()
        );
        for _ in 0..3 {
            let (p, s) = (
                plain.step(&Action::Discrete(1)).unwrap(),
                scaled.step(&Action::Discrete(1)).unwrap(),
            );
            assert_eq!(s.reward, 0.25 * p.reward);
            assert_eq!(
                (s.observation, s.terminated, s.truncated),
                (p.observation, p.terminated, p.truncated)
            );
            if p.terminated || p.truncated {
                break;
            }
        }
        for bad in [0.0, -1.0, f64::NAN] {
            let err = RewardScale::new(Tt24::paper().unwrap(), bad).unwrap_err();
            assert!(
                err.to_string()
                    .starts_with("reward_scale must be finite and positive"),
                "{err}"
            );
        }
    }
}
