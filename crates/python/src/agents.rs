//! The agents behind one Python class: built from their Rust configs, trained by the Rust
//! `Trainer` on a Gymnasium environment, saved and loaded whole.
//!
//! The trainer calls the environment: a Gymnasium environment through its Python `reset` and
//! `step` (the interpreter taken for each call, released in between), or, for this package's
//! own unwrapped environments, the Rust environment inside it directly, with the trainer's own
//! generator, so that a training from Python is the Rust study's training number for number.

use beamline_envs::{Action, Env, EnvError, Space, Step, StepInfo};
use ising_model::Sampler;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use qbm_rl::{
    Context, Ddpg, DdpgConfig, DqnAgent, DqnConfig, FerlAgent, FerlConfig, HybridActorCritic,
    HybridConfig, Trainer, agent_rng,
};
use rand::Rng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use sqa::{AnnealParameters, Annealer};

use crate::dimod_sampler::DimodSampler;
use crate::environments::Environment;
use crate::errors::value_error;

/// What a saved agent file says it is.
const FORMAT: &str = "qbm-rl agent";
const VERSION: u32 = 1;

/// One of the four agents.
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum Learner {
    Ferl(FerlAgent),
    Dqn(DqnAgent),
    Hybrid(HybridActorCritic),
    Ddpg(Ddpg),
}

impl Learner {
    fn as_agent(&mut self) -> &mut dyn qbm_rl::Agent {
        match self {
            Learner::Ferl(a) => a,
            Learner::Dqn(a) => a,
            Learner::Hybrid(a) => a,
            Learner::Ddpg(a) => a,
        }
    }
}

/// Everything a saved agent holds: the agent (weights, optimiser moments, replay), the
/// generator, the annealer's parameters and the spaces it was built for.
#[derive(Serialize, Deserialize)]
struct Saved {
    format: String,
    version: u32,
    learner: Learner,
    annealer: Option<AnnealParameters>,
    rng: Xoshiro256PlusPlus,
    state_dim: usize,
    /// `Discrete(n)` agents: `n`; actor-critics: the action's components.
    actions: usize,
    steps_learned: usize,
}

/// A trainable agent (`qbm_rl.agents` wraps it in Stable-Baselines3's shape).
#[pyclass(module = "qbm_rl._native")]
pub(crate) struct Agent {
    saved: Saved,
    annealer: Option<Annealer>,
    /// A dimod sampler given from Python, in the annealer's place (not saved).
    dimod: Option<DimodSampler>,
}

#[pymethods]
impl Agent {
    /// A fresh agent: `kind` `"ferl"`, `"dqn"`, `"hybrid"` or `"ddpg"`, its config as JSON of
    /// the Rust config (`FerlConfig`, `DqnConfig`, `HybridConfig`, `DdpgConfig`: unknown keys
    /// refused), `annealer` (JSON of `sqa::AnnealParameters`) for the QBM agents, the
    /// observation's size, the number of actions (discrete agents) or action components
    /// (actor-critics), and the seed of the generator that initialises and then trains it.
    #[new]
    #[pyo3(signature = (kind, config, annealer, state_dim, actions, seed))]
    fn new(
        kind: &str,
        config: &str,
        annealer: Option<&str>,
        state_dim: usize,
        actions: usize,
        seed: u64,
    ) -> PyResult<Self> {
        let mut rng = agent_rng(seed, 0);
        let parse = |what: &str| -> PyResult<Option<AnnealParameters>> {
            match annealer {
                Some(text) => serde_json::from_str(text)
                    .map(Some)
                    .map_err(|e| value_error(format!("annealer: {e}"))),
                None => Err(value_error(format!("annealer: the {what} needs one"))),
            }
        };
        let config_error = |e: serde_json::Error| value_error(format!("config: {e}"));
        let rl_error = |e: qbm_rl::RlError| value_error(e);
        let (learner, annealer) = match kind {
            "ferl" => {
                let config: FerlConfig = serde_json::from_str(config).map_err(config_error)?;
                let agent =
                    FerlAgent::new(config, state_dim, actions, &mut rng).map_err(rl_error)?;
                (Learner::Ferl(agent), parse("FERL agent")?)
            }
            "dqn" => {
                let config: DqnConfig = serde_json::from_str(config).map_err(config_error)?;
                let agent =
                    DqnAgent::new(config, state_dim, actions, &mut rng).map_err(rl_error)?;
                (Learner::Dqn(agent), None)
            }
            "hybrid" => {
                let config: HybridConfig = serde_json::from_str(config).map_err(config_error)?;
                let agent = HybridActorCritic::hybrid(config, state_dim, actions, &mut rng)
                    .map_err(rl_error)?;
                (Learner::Hybrid(agent), parse("hybrid actor-critic")?)
            }
            "ddpg" => {
                let config: DdpgConfig = serde_json::from_str(config).map_err(config_error)?;
                let agent = Ddpg::ddpg(config, state_dim, actions, &mut rng).map_err(rl_error)?;
                (Learner::Ddpg(agent), None)
            }
            other => {
                return Err(value_error(format!(
                    "kind: unknown agent {other:?}; expected \"ferl\", \"dqn\", \"hybrid\" or \"ddpg\""
                )));
            }
        };
        let saved = Saved {
            format: FORMAT.into(),
            version: VERSION,
            learner,
            annealer,
            rng,
            state_dim,
            actions,
            steps_learned: 0,
        };
        Agent::from_saved(saved)
    }

    /// Trains for `steps` environment steps (the agent's schedules spanning them, as in the
    /// studies), on `env` (a Gymnasium environment) or, when `native` is given, on that
    /// package environment's Rust environment directly. The interpreter is released except
    /// while the environment runs.
    #[pyo3(signature = (env, steps, native = None, box_bounds = None))]
    fn learn(
        &mut self,
        py: Python<'_>,
        env: Py<PyAny>,
        steps: usize,
        native: Option<Py<Environment>>,
        box_bounds: Option<(Vec<f64>, Vec<f64>)>,
    ) -> PyResult<()> {
        let mut env = PythonEnv::new(env, native, self.spaces(), box_bounds);
        let (saved, sampler) = self.split();
        let result = py.detach(|| {
            let mut trainer = Trainer::new(&mut env, steps);
            if let Some(sampler) = sampler {
                trainer = trainer.with_sampler(sampler);
            }
            let agent = saved.learner.as_agent();
            trainer.train(agent, &mut saved.rng, &mut ())?;
            trainer.end_training(agent, &mut saved.rng)
        });
        if let Some(error) = env.error.take() {
            return Err(error);
        }
        result.map_err(value_error)?;
        self.saved.steps_learned += steps;
        Ok(())
    }

    /// The greedy action in `observation` (an index, or the action's components in
    /// `[-1, 1]`); the QBM agents anneal for it.
    fn predict(&mut self, py: Python<'_>, observation: Vec<f64>) -> PyResult<Py<PyAny>> {
        if observation.len() != self.saved.state_dim {
            return Err(PyValueError::new_err(format!(
                "observation: {} components, the agent was built for {}",
                observation.len(),
                self.saved.state_dim
            )));
        }
        let (saved, sampler) = self.split();
        let action = py
            .detach(|| {
                saved
                    .learner
                    .as_agent()
                    .greedy(&observation, &mut Context::new(sampler, &mut saved.rng))
            })
            .map_err(value_error)?;
        match action {
            Action::Discrete(a) => Ok(a.into_pyobject(py)?.into_any().unbind()),
            Action::Continuous(v) => Ok(v.into_pyobject(py)?.into_any().unbind()),
        }
    }

    /// Anneals with `sampler` (a dimod sampler) from now on, `parameters` given to each of
    /// its calls, `replicas` consecutive rows stacked as one read; `None` goes back to the
    /// built-in annealer.
    #[pyo3(signature = (sampler, parameters, replicas))]
    fn use_sampler(
        &mut self,
        py: Python<'_>,
        sampler: Option<Py<PyAny>>,
        parameters: Py<pyo3::types::PyDict>,
        replicas: usize,
    ) -> PyResult<()> {
        if self.saved.annealer.is_none() {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "sampler: a classical agent anneals nothing",
            ));
        }
        self.dimod = match sampler {
            Some(sampler) => Some(DimodSampler::new(py, sampler, parameters, replicas)?),
            None => None,
        };
        Ok(())
    }

    /// Steps trained so far (over every `learn`).
    #[getter]
    fn steps_learned(&self) -> usize {
        self.saved.steps_learned
    }

    /// The whole agent as JSON (`save` writes it; `from_json` reads it back).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.saved).map_err(value_error)
    }

    /// An agent from `to_json`'s text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let saved: Saved = serde_json::from_str(text)
            .map_err(|e| value_error(format!("not a saved qbm-rl agent: {e}")))?;
        if saved.format != FORMAT || saved.version != VERSION {
            return Err(value_error(format!(
                "a saved agent of format {:?} version {}; this package reads {FORMAT:?} version {VERSION}",
                saved.format, saved.version
            )));
        }
        Agent::from_saved(saved)
    }
}

/// The studies' annealer for `kind`'s QBM, as JSON: FERL's is the paper code's simulated
/// annealing (`AnnealParameters::paper_ferl_simulated_annealing`), the hybrid critic's Study B's
/// (`configs/study-b.toml`: 1 read, 5 replicas, 100 steps of colour-class sweeps, beta 5, the
/// transverse field linear from 25 to 0.5).
#[pyfunction]
pub(crate) fn default_annealer(kind: &str) -> PyResult<String> {
    let params = match kind {
        "ferl" => AnnealParameters::paper_ferl_simulated_annealing(),
        "hybrid" => AnnealParameters {
            num_reads: 1,
            replicas: 5,
            steps: 100,
            sweeps_per_step: 1,
            sweep: sqa::SweepOrder::ColourClasses,
            threads: 1,
            annealing: sqa::Annealing::TransverseField {
                beta: 5.0,
                gamma: sqa::Schedule::Linear {
                    start: 25.0,
                    end: 0.5,
                },
            },
            precision: sqa::Precision::F64,
        },
        other => return Err(value_error(format!("kind: {other:?} anneals nothing"))),
    };
    serde_json::to_string(&params).map_err(value_error)
}

/// The reference the Python path is checked against: the Rust trainer alone on a Rust AWAKE
/// environment (`awake`: JSON of `AwakeConfig`), as Study B trains an instance, with a
/// `hybrid` or `ddpg` agent built from `config` and seeded with `seed`; returns the trained
/// actor's actions in `probes`.
#[pyfunction]
#[pyo3(signature = (kind, config, annealer, awake, seed, steps, probes))]
// A Python function's arguments, each named at the call.
#[allow(clippy::too_many_arguments)]
pub(crate) fn reference_awake_training(
    py: Python<'_>,
    kind: &str,
    config: &str,
    annealer: Option<&str>,
    awake: &str,
    seed: u64,
    steps: usize,
    probes: Vec<Vec<f64>>,
) -> PyResult<Vec<Vec<f64>>> {
    let awake: beamline_envs::AwakeConfig = serde_json::from_str(awake).map_err(value_error)?;
    let mut env = beamline_envs::Awake::new(awake).map_err(value_error)?;
    let (dim_s, dim_a) = (
        env.observation_space().dimension(),
        env.action_space().dimension(),
    );
    let annealer = match annealer {
        Some(text) => Some(
            Annealer::new(serde_json::from_str(text).map_err(value_error)?).map_err(value_error)?,
        ),
        None => None,
    };
    let mut rng = agent_rng(seed, 0);
    py.detach(|| {
        let sampler = annealer.as_ref().map(|a| a as &dyn Sampler);
        let mut trainer = Trainer::new(&mut env, steps);
        if let Some(sampler) = sampler {
            trainer = trainer.with_sampler(sampler);
        }
        match kind {
            "hybrid" => {
                let config: HybridConfig = serde_json::from_str(config).map_err(value_error)?;
                let agent = HybridActorCritic::hybrid(config, dim_s, dim_a, &mut rng)
                    .map_err(value_error)?;
                train_and_probe(agent, &mut trainer, &mut rng, &probes)
            }
            "ddpg" => {
                let config: DdpgConfig = serde_json::from_str(config).map_err(value_error)?;
                let agent = Ddpg::ddpg(config, dim_s, dim_a, &mut rng).map_err(value_error)?;
                train_and_probe(agent, &mut trainer, &mut rng, &probes)
            }
            other => Err(value_error(format!(
                "kind: {other:?} is not an actor-critic"
            ))),
        }
    })
}

/// Trains `agent` to the trainer's horizon (a cut last episode still gets its updates, as in
/// Study B) and returns its actor's actions in `probes`.
fn train_and_probe<C: qbm_rl::Critic>(
    mut agent: qbm_rl::ActorCritic<C>,
    trainer: &mut Trainer<'_>,
    rng: &mut Xoshiro256PlusPlus,
    probes: &[Vec<f64>],
) -> PyResult<Vec<Vec<f64>>> {
    trainer
        .train(&mut agent, rng, &mut ())
        .map_err(value_error)?;
    trainer.end_training(&mut agent, rng).map_err(value_error)?;
    Ok(probes.iter().map(|p| agent.policy(p)).collect())
}

impl Agent {
    /// The agent's state, and what anneals for it: the dimod sampler if one was given, else
    /// the built-in annealer.
    fn split(&mut self) -> (&mut Saved, Option<&dyn Sampler>) {
        let sampler = match &self.dimod {
            Some(d) => Some(d as &dyn Sampler),
            None => self.annealer.as_ref().map(|a| a as &dyn Sampler),
        };
        (&mut self.saved, sampler)
    }

    fn from_saved(saved: Saved) -> PyResult<Self> {
        let annealer = match &saved.annealer {
            Some(params) => Some(
                Annealer::new(params.clone()).map_err(|e| value_error(format!("annealer: {e}")))?,
            ),
            None => None,
        };
        Ok(Agent {
            saved,
            annealer,
            dimod: None,
        })
    }

    /// The spaces the agent was built for.
    fn spaces(&self) -> (Space, Space) {
        let observation = Space::unit_box(self.saved.state_dim);
        let action = match self.saved.learner {
            Learner::Ferl(_) | Learner::Dqn(_) => Space::Discrete(self.saved.actions),
            Learner::Hybrid(_) | Learner::Ddpg(_) => Space::unit_box(self.saved.actions),
        };
        (observation, action)
    }
}

/// A Gymnasium environment as the trainer's `Env`. A Python exception raised inside is kept
/// and raised again once the trainer has returned.
struct PythonEnv {
    env: Py<PyAny>,
    native: Option<Py<Environment>>,
    observation: Space,
    action: Space,
    /// A user's `Box` action bounds, where they are not `[-1, 1]`: the agent's actions are
    /// mapped onto them as Stable-Baselines3 does.
    bounds: Option<(Vec<f64>, Vec<f64>)>,
    error: Option<PyErr>,
}

impl PythonEnv {
    fn new(
        env: Py<PyAny>,
        native: Option<Py<Environment>>,
        (observation, action): (Space, Space),
        bounds: Option<(Vec<f64>, Vec<f64>)>,
    ) -> Self {
        PythonEnv {
            env,
            native,
            observation,
            action,
            bounds,
            error: None,
        }
    }

    /// Runs `call` with the interpreter; a Python error is kept and becomes an `EnvError`.
    fn with_python<T>(
        &mut self,
        call: impl FnOnce(Python<'_>, &Self) -> PyResult<T>,
    ) -> beamline_envs::Result<T> {
        let result = Python::attach(|py| call(py, self));
        result.map_err(|error| {
            let message = error.to_string();
            self.error = Some(error);
            EnvError::Line {
                file: "the Python environment".into(),
                message,
            }
        })
    }

    fn observation_of(&self, value: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let numpy = value.py().import("numpy")?;
        let flat = numpy.call_method1("asarray", (value, "float64"))?;
        let shape: Vec<usize> = flat.getattr("shape")?.extract()?;
        let expected = self.observation.dimension();
        if shape != [expected] {
            return Err(PyValueError::new_err(format!(
                "observation: shape {shape:?} from the environment, the agent was built for ({expected},)"
            )));
        }
        flat.call_method0("tolist")?.extract()
    }
}

impl Env for PythonEnv {
    fn observation_space(&self) -> Space {
        self.observation.clone()
    }

    fn action_space(&self) -> Space {
        self.action.clone()
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> beamline_envs::Result<Vec<f64>> {
        if let Some(native) = &self.native {
            return Python::attach(|py| native.bind(py).borrow_mut().env_mut().reset(rng));
        }
        // A user's environment is seeded from the trainer's generator at every reset.
        let seed = rng.next_u64() >> 1;
        self.with_python(|py, this| {
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("seed", seed)?;
            let out = this.env.bind(py).call_method("reset", (), Some(&kwargs))?;
            this.observation_of(&out.get_item(0)?)
        })
    }

    fn step(&mut self, action: &Action) -> beamline_envs::Result<Step> {
        if let Some(native) = &self.native {
            return Python::attach(|py| native.bind(py).borrow_mut().env_mut().step(action));
        }
        let action = action.clone();
        self.with_python(|py, this| {
            let argument = match &action {
                Action::Discrete(a) => a.into_pyobject(py)?.into_any(),
                Action::Continuous(v) => {
                    let scaled: Vec<f64> = match &this.bounds {
                        Some((low, high)) => v
                            .iter()
                            .zip(low.iter().zip(high))
                            .map(|(a, (l, h))| l + (a + 1.0) * 0.5 * (h - l))
                            .collect(),
                        None => v.clone(),
                    };
                    py.import("numpy")?.call_method1("asarray", (scaled,))?
                }
            };
            let out = this.env.bind(py).call_method1("step", (argument,))?;
            let observation = this.observation_of(&out.get_item(0)?)?;
            let reward: f64 = out.get_item(1)?.extract()?;
            let terminated: bool = out.get_item(2)?.is_truthy()?;
            let truncated: bool = out.get_item(3)?.is_truthy()?;
            if !reward.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "reward: {reward} from the environment; rewards must be finite"
                )));
            }
            Ok(Step {
                observation,
                reward,
                terminated,
                truncated,
                // A Gymnasium environment does not say why; the trainer reads only the flags.
                info: if truncated {
                    StepInfo::StepLimit
                } else {
                    StepInfo::Running
                },
            })
        })
    }

    fn current_reward(&self) -> beamline_envs::Result<f64> {
        Err(EnvError::Line {
            file: "the Python environment".into(),
            message: "a Gymnasium environment has no current reward outside its steps".into(),
        })
    }
}
