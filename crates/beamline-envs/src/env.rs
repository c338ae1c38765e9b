//! The environment interface, in the spirit of Gymnasium.

use rand_xoshiro::Xoshiro256PlusPlus;

use crate::error::{EnvError, Result};

/// A space of observations or actions.
#[derive(Debug, Clone, PartialEq)]
pub enum Space {
    /// A box `low[i] <= x[i] <= high[i]`.
    Box {
        /// Lower bounds.
        low: Vec<f64>,
        /// Upper bounds.
        high: Vec<f64>,
    },
    /// One of `n` actions, `0..n`.
    Discrete(usize),
    /// `n` bits, each 0 or 1.
    MultiBinary(usize),
}

impl Space {
    /// A box of `n` dimensions with every bound `[-1, 1]`.
    pub fn unit_box(n: usize) -> Self {
        Space::Box {
            low: vec![-1.0; n],
            high: vec![1.0; n],
        }
    }

    /// Number of components of an element.
    pub fn dimension(&self) -> usize {
        match self {
            Space::Box { low, .. } => low.len(),
            Space::Discrete(_) => 1,
            Space::MultiBinary(n) => *n,
        }
    }
}

impl std::fmt::Display for Space {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Space::Box { low, .. } => write!(f, "Box({})", low.len()),
            Space::Discrete(n) => write!(f, "Discrete({n})"),
            Space::MultiBinary(n) => write!(f, "MultiBinary({n})"),
        }
    }
}

/// An action: an index for a discrete space, a vector for a box.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Action {
    /// For [`Space::Discrete`].
    Discrete(usize),
    /// For [`Space::Box`].
    Continuous(Vec<f64>),
}

/// What one step returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The new (normalised) observation.
    pub observation: Vec<f64>,
    /// The reward of the new state.
    pub reward: f64,
    /// The episode reached a terminal state (objective met, or beam lost).
    pub terminated: bool,
    /// The episode was cut short from outside (a step limit); set by wrappers.
    pub truncated: bool,
    /// Why it ended, or what happened.
    pub info: StepInfo,
}

/// The reason beside a step's flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepInfo {
    /// The episode goes on.
    Running,
    /// The objective was reached.
    ObjectiveReached,
    /// The beam left the acceptance (observation box or rms limit).
    BeamLost,
    /// A step limit ended the episode.
    StepLimit,
}

/// An episodic environment. Observations and continuous actions are normalised to `[-1, 1]`;
/// each environment documents its physical units and scale factors.
pub trait Env {
    /// The observation space.
    fn observation_space(&self) -> Space;
    /// The action space.
    fn action_space(&self) -> Space;
    /// Starts an episode from a random initial state drawn from `rng`.
    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>>;
    /// Applies an action. Errors (never panics) on a malformed action or a finished episode.
    fn step(&mut self, action: &Action) -> Result<Step>;
    /// The reward of the current state (the initial reward right after `reset`).
    fn current_reward(&self) -> Result<f64>;
}

/// A boxed environment is one (a study choosing its task at run time wraps it like any other).
impl<E: Env + ?Sized> Env for Box<E> {
    fn observation_space(&self) -> Space {
        (**self).observation_space()
    }
    fn action_space(&self) -> Space {
        (**self).action_space()
    }
    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>> {
        (**self).reset(rng)
    }
    fn step(&mut self, action: &Action) -> Result<Step> {
        (**self).step(action)
    }
    fn current_reward(&self) -> Result<f64> {
        (**self).current_reward()
    }
}

/// Checks a discrete action against `Discrete(n)`.
pub fn discrete_action(action: &Action, n: usize) -> Result<usize> {
    match *action {
        Action::Discrete(a) if a < n => Ok(a),
        Action::Discrete(a) => Err(EnvError::WrongAction {
            space: Space::Discrete(n).to_string(),
            reason: format!("action {a} out of range 0..{n}"),
        }),
        Action::Continuous(_) => Err(EnvError::WrongAction {
            space: Space::Discrete(n).to_string(),
            reason: "a continuous action for a discrete space".into(),
        }),
    }
}

/// Checks a continuous action of `n` components, each finite and within `[-1, 1]`.
pub fn continuous_action(action: &Action, n: usize) -> Result<&[f64]> {
    let values = match action {
        Action::Continuous(v) => v,
        Action::Discrete(_) => {
            return Err(EnvError::WrongAction {
                space: Space::unit_box(n).to_string(),
                reason: "a discrete action for a box space".into(),
            });
        }
    };
    if values.len() != n {
        return Err(EnvError::WrongAction {
            space: Space::unit_box(n).to_string(),
            reason: format!("{} components, expected {n}", values.len()),
        });
    }
    for (index, &value) in values.iter().enumerate() {
        if !value.is_finite() {
            return Err(EnvError::NonFiniteAction { index, value });
        }
        if value.abs() > 1.0 {
            return Err(EnvError::WrongAction {
                space: Space::unit_box(n).to_string(),
                reason: format!("action[{index}] = {value} outside [-1, 1]"),
            });
        }
    }
    Ok(values)
}
