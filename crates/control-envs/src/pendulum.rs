//! `Pendulum-v1`: swing a pendulum up and hold it upright.

use std::f64::consts::PI;

use beamline_envs::{Action, Env, EnvError, Space, Step, continuous_action};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::{Episode, as_float32, invalid, uniform};

/// Gymnasium's constants: the speed clip (rad/s), the largest torque (N m), the time step (s),
/// the mass (kg) and the length (m).
const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f64 = 2.0;
const DT: f64 = 0.05;
const MASS: f64 = 1.0;
const LENGTH: f64 = 1.0;

/// What `gymnasium.make("Pendulum-v1", g=...)` and `reset(options=...)` may change.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumConfig {
    /// Gravity, m/s^2 (Gymnasium: 10).
    #[serde(default = "PendulumConfig::default_g")]
    pub g: f64,
    /// The time limit, steps (Gymnasium: 200).
    #[serde(default = "PendulumConfig::default_max_episode_steps")]
    pub max_episode_steps: usize,
    /// Initial angles are uniform in `[-initial_angle, initial_angle]`, rad (Gymnasium's
    /// `x_init`: pi).
    #[serde(default = "PendulumConfig::default_initial_angle")]
    pub initial_angle: f64,
    /// Initial angular velocities are uniform in `[-initial_velocity, initial_velocity]`, rad/s
    /// (Gymnasium's `y_init`: 1).
    #[serde(default = "PendulumConfig::default_initial_velocity")]
    pub initial_velocity: f64,
}

impl PendulumConfig {
    fn default_g() -> f64 {
        10.0
    }
    fn default_max_episode_steps() -> usize {
        200
    }
    fn default_initial_angle() -> f64 {
        PI
    }
    fn default_initial_velocity() -> f64 {
        1.0
    }

    /// Checks every field, naming it.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(self.g.is_finite() && self.g >= 0.0) {
            return Err(invalid("g", "must be finite and at least 0", self.g));
        }
        if self.max_episode_steps == 0 {
            return Err(invalid("max_episode_steps", "must be at least 1", 0));
        }
        if !(self.initial_angle.is_finite() && self.initial_angle >= 0.0) {
            return Err(invalid(
                "initial_angle",
                "must be finite and at least 0",
                self.initial_angle,
            ));
        }
        let speed = self.initial_velocity;
        if !(speed.is_finite() && (0.0..=MAX_SPEED).contains(&speed)) {
            return Err(invalid("initial_velocity", "must be in [0, 8]", speed));
        }
        Ok(())
    }
}

impl Default for PendulumConfig {
    fn default() -> Self {
        PendulumConfig {
            g: Self::default_g(),
            max_episode_steps: Self::default_max_episode_steps(),
            initial_angle: Self::default_initial_angle(),
            initial_velocity: Self::default_initial_velocity(),
        }
    }
}

/// `Pendulum-v1` with its time limit. The state is the angle `theta` (rad, 0 upright, not
/// wrapped) and the angular velocity (rad/s, clipped to `[-8, 8]`); the reward is
/// `-(wrap(theta)^2 + 0.1 thetadot^2 + 0.001 u^2)` for torque `u`.
///
/// Normalised: the action `a` in `[-1, 1]` is the torque `u = 2 a` N m; the observation is
/// `(cos theta, sin theta, thetadot / 8)`, each rounded through `float32` as Gymnasium's is
/// (the division by 8 is exact).
#[derive(Debug, Clone)]
pub struct Pendulum {
    config: PendulumConfig,
    /// `(theta, thetadot)`, Gymnasium's `env.unwrapped.state`.
    state: [f64; 2],
    episode: Episode,
    last_reward: f64,
}

impl Pendulum {
    /// Gymnasium's `Pendulum-v1`.
    pub fn gymnasium() -> Self {
        Pendulum {
            config: PendulumConfig::default(),
            state: [0.0; 2],
            episode: Episode::new(PendulumConfig::default_max_episode_steps()),
            last_reward: 0.0,
        }
    }

    /// The pendulum of `config`, checked.
    pub fn new(config: PendulumConfig) -> Result<Self, EnvError> {
        config.validate()?;
        Ok(Pendulum {
            config,
            episode: Episode::new(config.max_episode_steps),
            ..Self::gymnasium()
        })
    }

    /// The config.
    pub fn config(&self) -> &PendulumConfig {
        &self.config
    }

    /// Starts an episode from `(theta, thetadot)` (rad, rad/s; the velocity within the clip).
    pub fn reset_to(&mut self, theta: f64, theta_dot: f64) -> Result<Vec<f64>, EnvError> {
        if !theta.is_finite() {
            return Err(invalid("theta", "must be finite", theta));
        }
        if !(theta_dot.is_finite() && theta_dot.abs() <= MAX_SPEED) {
            return Err(invalid("theta_dot", "must be in [-8, 8]", theta_dot));
        }
        self.state = [theta, theta_dot];
        self.episode.start();
        self.last_reward = -cost(theta, theta_dot, 0.0);
        Ok(self.observation())
    }

    /// `(theta, thetadot)`: Gymnasium's `env.unwrapped.state`.
    pub fn state(&self) -> [f64; 2] {
        self.state
    }

    /// Gymnasium's observation `(cos theta, sin theta, thetadot)`, in its `float32` values.
    pub fn gymnasium_observation(&self) -> [f64; 3] {
        let [theta, theta_dot] = self.state;
        [
            as_float32(theta.cos()),
            as_float32(theta.sin()),
            as_float32(theta_dot),
        ]
    }

    fn observation(&self) -> Vec<f64> {
        let [c, s, w] = self.gymnasium_observation();
        vec![c, s, w / MAX_SPEED]
    }
}

/// Gymnasium's `angle_normalize`: `((x + pi) % (2 pi)) - pi`, with NumPy's remainder (the sign
/// of the divisor).
fn wrapped(theta: f64) -> f64 {
    let period = 2.0 * PI;
    let mut rem = (theta + PI) % period;
    if rem != 0.0 && rem < 0.0 {
        rem += period;
    }
    rem - PI
}

/// Gymnasium's cost, in its order of operations.
fn cost(theta: f64, theta_dot: f64, torque: f64) -> f64 {
    let angle = wrapped(theta);
    angle * angle + 0.1 * (theta_dot * theta_dot) + 0.001 * (torque * torque)
}

impl Env for Pendulum {
    fn observation_space(&self) -> Space {
        Space::unit_box(3)
    }

    fn action_space(&self) -> Space {
        Space::unit_box(1)
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> beamline_envs::Result<Vec<f64>> {
        let (x, y) = (self.config.initial_angle, self.config.initial_velocity);
        let theta = uniform(rng, -x, x);
        let theta_dot = uniform(rng, -y, y);
        self.reset_to(theta, theta_dot)
    }

    fn step(&mut self, action: &Action) -> beamline_envs::Result<Step> {
        let a = continuous_action(action, 1)?[0];
        self.episode.check_running()?;
        let torque = MAX_TORQUE * a;
        let [theta, theta_dot] = self.state;
        let g = self.config.g;
        let reward = -cost(theta, theta_dot, torque);
        let acceleration =
            3.0 * g / (2.0 * LENGTH) * theta.sin() + 3.0 / (MASS * (LENGTH * LENGTH)) * torque;
        let new_theta_dot = (theta_dot + acceleration * DT).clamp(-MAX_SPEED, MAX_SPEED);
        let new_theta = theta + new_theta_dot * DT;
        self.state = [new_theta, new_theta_dot];
        self.last_reward = reward;
        Ok(self.episode.step(self.observation(), reward, false))
    }

    fn current_reward(&self) -> beamline_envs::Result<f64> {
        Ok(self.last_reward)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wrap_is_numpys_remainder() {
        assert_eq!(wrapped(0.0), 0.0);
        assert!((wrapped(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrapped(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-15);
        assert!((wrapped(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-15);
        for k in -40..40 {
            let x = f64::from(k) * 0.37;
            assert!((-PI..PI).contains(&wrapped(x)), "{x}: {}", wrapped(x));
        }
    }

    #[test]
    fn bad_configs_and_states_are_named() {
        let bad = PendulumConfig {
            g: f64::NAN,
            ..PendulumConfig::default()
        };
        assert!(
            Pendulum::new(bad)
                .unwrap_err()
                .to_string()
                .starts_with("g must")
        );
        let bad = PendulumConfig {
            max_episode_steps: 0,
            ..PendulumConfig::default()
        };
        assert!(
            Pendulum::new(bad)
                .unwrap_err()
                .to_string()
                .contains("max_episode_steps")
        );
        let mut env = Pendulum::gymnasium();
        assert!(
            env.reset_to(0.0, 9.0)
                .unwrap_err()
                .to_string()
                .contains("theta_dot")
        );
        assert!(
            env.reset_to(f64::INFINITY, 0.0)
                .unwrap_err()
                .to_string()
                .contains("theta")
        );
    }
}
