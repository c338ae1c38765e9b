//! Gymnasium's classic continuous-control tasks, reproduced exactly, behind the beam lines'
//! [`Env`] interface, so that every agent and the trainer run on them unchanged: the
//! environments of Study C, which asks whether the hybrid actor-critic's advantage grows with
//! nonlinear dynamics.
//!
//! * [`Pendulum`]: `Pendulum-v1`, the swing-up (nonlinear dynamics, dense reward, 200 steps);
//! * [`MountainCarContinuous`]: `MountainCarContinuous-v0` (nonlinear, sparse reward: 100 at
//!   the goal, exploration matters; 999 steps).
//!
//! Each has Gymnasium's equations, constants, clipping, initial-state distribution and time
//! limit, in Gymnasium's order of floating-point operations, including its `float32` rounding
//! where Gymnasium rounds (every observation; MountainCar's state after each step): given
//! `float64` actions, the states, observations and rewards equal Gymnasium 1.4's to 1e-12
//! (`tests/integration/gymnasium.rs`, against trajectories that Gymnasium itself wrote). As
//! for the beam lines, observations and actions are normalised to `[-1, 1]` ([`Pendulum`] and
//! [`MountainCarContinuous`] give the scale factors), and a NaN or out-of-space action is an
//! [`EnvError`], never a panic or a silent clip.
//!
//! ```
//! use beamline_envs::{Action, Env};
//! use control_envs::Pendulum;
//! use rand::SeedableRng;
//! let mut env = Pendulum::gymnasium();
//! let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
//! let mut obs = env.reset(&mut rng)?;
//! let mut ret = 0.0;
//! loop {
//!     // Push along the angular velocity: swing up.
//!     let step = env.step(&Action::Continuous(vec![obs[2].signum()]))?;
//!     ret += step.reward;
//!     obs = step.observation;
//!     if step.terminated || step.truncated { break; }
//! }
//! assert!(ret < 0.0);
//! # Ok::<(), beamline_envs::EnvError>(())
//! ```

mod mountain_car;
mod pendulum;

pub use beamline_envs::{Action, Env, EnvError, Space, Step, StepInfo};
pub use mountain_car::{MountainCarConfig, MountainCarContinuous};
pub use pendulum::{Pendulum, PendulumConfig};

/// Gymnasium's `TimeLimit`: `truncated` once the episode's step count reaches the limit,
/// whether or not that step was also terminal (Gymnasium sets both then).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Episode {
    max_steps: usize,
    steps: usize,
    running: bool,
}

impl Episode {
    fn new(max_steps: usize) -> Self {
        Episode {
            max_steps,
            steps: 0,
            running: false,
        }
    }

    fn start(&mut self) {
        self.steps = 0;
        self.running = true;
    }

    /// Errors unless an episode is running.
    fn check_running(&self) -> Result<(), EnvError> {
        if self.running {
            Ok(())
        } else {
            Err(EnvError::NeedsReset(
                "before reset or after the episode ended",
            ))
        }
    }

    /// Counts a step that reached `observation` with `reward` and `terminated` or not: the
    /// step, its flags and reason set.
    fn step(&mut self, observation: Vec<f64>, reward: f64, terminated: bool) -> Step {
        self.steps += 1;
        let truncated = self.steps >= self.max_steps;
        self.running = !(terminated || truncated);
        let info = if terminated {
            StepInfo::ObjectiveReached
        } else if truncated {
            StepInfo::StepLimit
        } else {
            StepInfo::Running
        };
        Step {
            observation,
            reward,
            terminated,
            truncated,
            info,
        }
    }
}

/// `x` rounded to `float32` and back, as Gymnasium's `np.array(..., dtype=np.float32)`.
fn as_float32(x: f64) -> f64 {
    // Rounding to the nearest `f32` is the point.
    #[allow(clippy::cast_possible_truncation)]
    let rounded = x as f32;
    f64::from(rounded)
}

/// NumPy's `np.random.Generator.uniform(low, high)` formula on one `[0, 1)` draw.
fn uniform(rng: &mut rand_xoshiro::Xoshiro256PlusPlus, low: f64, high: f64) -> f64 {
    use rand::RngExt as _;
    low + (high - low) * rng.random::<f64>()
}

/// A config or initial-state value outside its range.
fn invalid(field: &str, requirement: &str, value: impl ToString) -> EnvError {
    EnvError::InvalidConfig {
        field: field.to_owned(),
        requirement: requirement.to_owned(),
        value: value.to_string(),
    }
}
