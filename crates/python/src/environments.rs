//! The beam lines behind one Python class: the Gymnasium layer (`qbm_rl.envs`) keeps an
//! `Environment` and translates its spaces and steps.

use beamline_envs::{
    Action, Awake, AwakeConfig, Env, Space, StepInfo, Tt24, Tt24Binary, Tt24Config, Tt24Optics,
};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::errors::{env_error, value_error};

/// A space as plain values: `(kind, low, high, n)` with kind `"box"` (bounds `low`, `high`),
/// `"discrete"` (`n` actions) or `"multi-binary"` (`n` bits).
type SpaceTuple = (&'static str, Vec<f64>, Vec<f64>, usize);

/// What `step` returns: observation, reward, terminated, truncated, and why (`"running"`,
/// `"objective-reached"`, `"beam-lost"`, `"step-limit"`).
type StepTuple = (Vec<f64>, f64, bool, bool, &'static str);

/// One beam-line environment and the generator its resets draw from.
#[pyclass(module = "qbm_rl._native")]
pub(crate) struct Environment {
    env: Box<dyn Env + Send + Sync>,
    rng: Xoshiro256PlusPlus,
}

#[pymethods]
impl Environment {
    /// TT24-T4 target steering from a JSON `beamline_envs::Tt24Config` (`"{}"`: the paper's
    /// settings), on the shipped optics or on `optics_csv` (a file in `Tt24Optics`' format);
    /// with `bits`, the binary-observation variant (the paper's appendix: 8 bits).
    #[staticmethod]
    #[pyo3(signature = (config, optics_csv = None, bits = None))]
    fn tt24(config: &str, optics_csv: Option<&str>, bits: Option<usize>) -> PyResult<Self> {
        let config: Tt24Config = serde_json::from_str(config).map_err(value_error)?;
        let optics = match optics_csv {
            None => Tt24Optics::paper().map_err(env_error)?,
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| value_error(format!("optics_csv: cannot read {path}: {e}")))?;
                Tt24Optics::from_csv(&text).map_err(env_error)?
            }
        };
        let env = Tt24::new(optics, config).map_err(env_error)?;
        let env: Box<dyn Env + Send + Sync> = match bits {
            None => Box::new(env),
            Some(bits) => Box::new(Tt24Binary::new(env, bits).map_err(env_error)?),
        };
        Ok(Self::new(env))
    }

    /// AWAKE trajectory correction from a JSON `beamline_envs::AwakeConfig` (`"{}"`: the
    /// paper's line and settings; `optics` names a user's MAD-X TWISS file, `bpms` and
    /// `correctors` select its elements, `errors` the machine errors).
    #[staticmethod]
    fn awake(config: &str) -> PyResult<Self> {
        let config: AwakeConfig = serde_json::from_str(config).map_err(value_error)?;
        Ok(Self::new(Box::new(Awake::new(config).map_err(env_error)?)))
    }

    /// `Tt24Config`'s defaults as JSON (every field named).
    #[staticmethod]
    fn tt24_defaults() -> PyResult<String> {
        serde_json::to_string(&Tt24Config::default()).map_err(value_error)
    }

    /// `AwakeConfig`'s defaults as JSON (`optics`, `bpms` and `correctors` left out while they
    /// are the defaults, as in the TOML configs).
    #[staticmethod]
    fn awake_defaults() -> PyResult<String> {
        serde_json::to_string(&AwakeConfig::default()).map_err(value_error)
    }

    /// The observation space.
    fn observation_space(&self) -> SpaceTuple {
        space_tuple(self.env.observation_space())
    }

    /// The action space.
    fn action_space(&self) -> SpaceTuple {
        space_tuple(self.env.action_space())
    }

    /// Starts an episode: with `seed`, from a generator seeded afresh (the same seed, the same
    /// initial state); without, from the generator's continuation.
    #[pyo3(signature = (seed = None))]
    fn reset(&mut self, seed: Option<u64>) -> PyResult<Vec<f64>> {
        if let Some(seed) = seed {
            self.rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        }
        self.env.reset(&mut self.rng).map_err(env_error)
    }

    /// One step with a discrete action.
    fn step_discrete(&mut self, action: usize) -> PyResult<StepTuple> {
        self.step(&Action::Discrete(action))
    }

    /// One step with a continuous action (every component in `[-1, 1]`).
    fn step_continuous(&mut self, action: Vec<f64>) -> PyResult<StepTuple> {
        self.step(&Action::Continuous(action))
    }

    /// The current state's reward.
    fn current_reward(&self) -> PyResult<f64> {
        self.env.current_reward().map_err(env_error)
    }
}

impl Environment {
    /// The Rust environment inside, for the trainer (`agents`).
    pub(crate) fn env_mut(&mut self) -> &mut dyn Env {
        self.env.as_mut()
    }

    fn new(env: Box<dyn Env + Send + Sync>) -> Self {
        Environment {
            env,
            // Replaced at the first seeded reset; the Python layer seeds the first reset.
            rng: Xoshiro256PlusPlus::seed_from_u64(0),
        }
    }

    fn step(&mut self, action: &Action) -> PyResult<StepTuple> {
        let step = self.env.step(action).map_err(env_error)?;
        let why = match step.info {
            StepInfo::Running => "running",
            StepInfo::ObjectiveReached => "objective-reached",
            StepInfo::BeamLost => "beam-lost",
            StepInfo::StepLimit => "step-limit",
        };
        Ok((
            step.observation,
            step.reward,
            step.terminated,
            step.truncated,
            why,
        ))
    }
}

fn space_tuple(space: Space) -> SpaceTuple {
    match space {
        Space::Box { low, high } => ("box", low, high, 0),
        Space::Discrete(n) => ("discrete", Vec::new(), Vec::new(), n),
        Space::MultiBinary(n) => ("multi-binary", Vec::new(), Vec::new(), n),
    }
}
