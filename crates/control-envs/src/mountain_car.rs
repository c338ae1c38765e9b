//! `MountainCarContinuous-v0`: drive an underpowered car up a hill by rocking it.

use beamline_envs::{Action, Env, EnvError, Space, Step, continuous_action};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::{Episode, as_float32, invalid, uniform};

/// Gymnasium's constants: the position range (m), the speed clip, the goal's position, the
/// engine's power and gravity's coefficient.
const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.45;
const POWER: f64 = 0.0015;
const GRAVITY: f64 = 0.0025;
/// The reward of reaching the goal.
const GOAL_REWARD: f64 = 100.0;

/// What `gymnasium.make("MountainCarContinuous-v0", goal_velocity=...)` may change, and the
/// time limit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountainCarConfig {
    /// The velocity the car must have at the goal (Gymnasium: 0).
    #[serde(default)]
    pub goal_velocity: f64,
    /// The time limit, steps (Gymnasium: 999).
    #[serde(default = "MountainCarConfig::default_max_episode_steps")]
    pub max_episode_steps: usize,
}

impl MountainCarConfig {
    fn default_max_episode_steps() -> usize {
        999
    }

    /// Checks every field, naming it.
    pub fn validate(&self) -> Result<(), EnvError> {
        let v = self.goal_velocity;
        if !(v.is_finite() && v.abs() <= MAX_SPEED) {
            return Err(invalid("goal_velocity", "must be in [-0.07, 0.07]", v));
        }
        if self.max_episode_steps == 0 {
            return Err(invalid("max_episode_steps", "must be at least 1", 0));
        }
        Ok(())
    }
}

impl Default for MountainCarConfig {
    fn default() -> Self {
        MountainCarConfig {
            goal_velocity: 0.0,
            max_episode_steps: Self::default_max_episode_steps(),
        }
    }
}

/// `MountainCarContinuous-v0` with its time limit. The state is the position (m, in
/// `[-1.2, 0.6]`) and the velocity (clipped to `[-0.07, 0.07]`); a step's reward is
/// `-0.1 a^2`, plus 100 on the step that reaches the goal (position >= 0.45 at a velocity of at
/// least `goal_velocity`), which ends the episode.
///
/// Gymnasium keeps the state as `float32` after each step (not after `reset`), so the next
/// step's `3 x` is a `float32` product; this environment does the same.
///
/// Normalised: the action is the force in `[-1, 1]` as it is; the observation is Gymnasium's
/// `float32` observation mapped from its observation box (`[-1.2, 0.6] x [-0.07, 0.07]` in
/// `float32`) onto `[-1, 1]^2`.
#[derive(Debug, Clone)]
pub struct MountainCarContinuous {
    config: MountainCarConfig,
    /// `(position, velocity)`, Gymnasium's `env.unwrapped.state`.
    state: [f64; 2],
    /// Whether `state` holds `float32` values (after a step) or `float64` ones (after reset).
    stored_as_float32: bool,
    episode: Episode,
    last_reward: f64,
}

impl MountainCarContinuous {
    /// Gymnasium's `MountainCarContinuous-v0`.
    pub fn gymnasium() -> Self {
        MountainCarContinuous {
            config: MountainCarConfig::default(),
            state: [0.0; 2],
            stored_as_float32: false,
            episode: Episode::new(MountainCarConfig::default_max_episode_steps()),
            last_reward: 0.0,
        }
    }

    /// The car of `config`, checked.
    pub fn new(config: MountainCarConfig) -> Result<Self, EnvError> {
        config.validate()?;
        Ok(MountainCarContinuous {
            config,
            episode: Episode::new(config.max_episode_steps),
            ..Self::gymnasium()
        })
    }

    /// The config.
    pub fn config(&self) -> &MountainCarConfig {
        &self.config
    }

    /// Starts an episode from `(position, velocity)`, within their ranges, as `reset` would
    /// (the state in `float64`).
    pub fn reset_to(&mut self, position: f64, velocity: f64) -> Result<Vec<f64>, EnvError> {
        if !(position.is_finite() && (MIN_POSITION..=MAX_POSITION).contains(&position)) {
            return Err(invalid("position", "must be in [-1.2, 0.6]", position));
        }
        if !(velocity.is_finite() && velocity.abs() <= MAX_SPEED) {
            return Err(invalid("velocity", "must be in [-0.07, 0.07]", velocity));
        }
        self.state = [position, velocity];
        self.stored_as_float32 = false;
        self.episode.start();
        self.last_reward = 0.0;
        Ok(self.observation())
    }

    /// `(position, velocity)`: Gymnasium's `env.unwrapped.state`.
    pub fn state(&self) -> [f64; 2] {
        self.state
    }

    /// Gymnasium's observation `(position, velocity)`, in its `float32` values.
    pub fn gymnasium_observation(&self) -> [f64; 2] {
        self.state.map(as_float32)
    }

    /// Whether the state is at the goal.
    pub fn at_goal(&self) -> bool {
        let [position, velocity] = self.state;
        position >= GOAL_POSITION && velocity >= self.config.goal_velocity
    }

    fn observation(&self) -> Vec<f64> {
        let [x, v] = self.gymnasium_observation();
        // Gymnasium's observation box is float32, as its observations are: its ends are the
        // float32 roundings of the position's and speed's limits, which the observations reach
        // (`float32(-1.2)` at the left wall), so those ends map onto -1 and 1.
        let unit = |value: f64, limit_low: f64, limit_high: f64| {
            let (low, high) = (as_float32(limit_low), as_float32(limit_high));
            2.0 * ((value - low) / (high - low)) - 1.0
        };
        vec![
            unit(x, MIN_POSITION, MAX_POSITION),
            unit(v, -MAX_SPEED, MAX_SPEED),
        ]
    }
}

impl Env for MountainCarContinuous {
    fn observation_space(&self) -> Space {
        Space::unit_box(2)
    }

    fn action_space(&self) -> Space {
        Space::unit_box(1)
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> beamline_envs::Result<Vec<f64>> {
        let position = uniform(rng, -0.6, -0.4);
        self.reset_to(position, 0.0)
    }

    fn step(&mut self, action: &Action) -> beamline_envs::Result<Step> {
        let force = continuous_action(action, 1)?[0];
        self.episode.check_running()?;
        let [position, velocity] = self.state;
        // `3 * position`: a float32 product once the state is float32 (after a step).
        let angle = if self.stored_as_float32 {
            #[allow(clippy::cast_possible_truncation)]
            let x = position as f32;
            f64::from(3.0 * x)
        } else {
            3.0 * position
        };
        let mut velocity = velocity + (force * POWER - GRAVITY * angle.cos());
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        let mut position = (position + velocity).clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        let terminated = position >= GOAL_POSITION && velocity >= self.config.goal_velocity;
        // Gymnasium's `math.pow(a, 2)` is the C library's `pow`, which can differ from `a * a`
        // in the last bit; the exponent hidden from the optimiser (which would turn `powf(2.0)`
        // into `a * a`) calls the same `pow`.
        let square = force.powf(std::hint::black_box(2.0));
        let reward = if terminated { GOAL_REWARD } else { 0.0 } - square * 0.1;
        position = as_float32(position);
        self.state = [position, as_float32(velocity)];
        self.stored_as_float32 = true;
        self.last_reward = reward;
        Ok(self.episode.step(self.observation(), reward, terminated))
    }

    fn current_reward(&self) -> beamline_envs::Result<f64> {
        Ok(self.last_reward)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_configs_and_states_are_named() {
        let bad = MountainCarConfig {
            goal_velocity: f64::NAN,
            ..MountainCarConfig::default()
        };
        let err = MountainCarContinuous::new(bad).unwrap_err().to_string();
        assert!(err.starts_with("goal_velocity must"), "{err}");
        let mut env = MountainCarContinuous::gymnasium();
        let err = env.reset_to(0.7, 0.0).unwrap_err().to_string();
        assert!(err.starts_with("position must be in [-1.2, 0.6]"), "{err}");
        let err = env.reset_to(-0.5, 0.1).unwrap_err().to_string();
        assert!(err.starts_with("velocity must"), "{err}");
    }

    #[test]
    fn the_observation_box_maps_onto_the_unit_box() {
        let mut env = MountainCarContinuous::gymnasium();
        // The limits, which the float32 observations round outwards, map onto the ends exactly.
        assert_eq!(env.reset_to(-1.2, -0.07).unwrap(), vec![-1.0, -1.0]);
        assert_eq!(env.reset_to(0.6, 0.07).unwrap(), vec![1.0, 1.0]);
        let middle = env.reset_to(-0.3, 0.0).unwrap();
        assert!(middle.iter().all(|x| x.abs() < 1e-7), "{middle:?}");
    }
}
