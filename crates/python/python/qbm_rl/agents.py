"""The agents in Stable-Baselines3's shape, trained by the Rust trainer on any Gymnasium
environment.

* ``FerlAgent`` (free-energy Q-learning on a clamped QBM) and ``DqnAgent`` (its classical twin):
  ``Box`` observations, ``Discrete`` actions;
* ``HybridActorCritic`` (a classical actor, a QBM critic: the paper's algorithm) and ``Ddpg``
  (its classical twin): ``Box`` observations and actions.

``Agent(env, seed=0, annealer=None, **config)``: ``config`` holds the Rust config's fields
(``qbm_rl::FerlConfig``, ``DqnConfig``; for the actor-critics the sections ``agent=`` and
``critic=`` of ``HybridConfig`` / ``DdpgConfig``), the studies' defaults where not given;
``annealer`` (the QBM agents) is a dict of ``sqa::AnnealParameters`` (the studies' annealer by
default); or ``sampler=`` any dimod sampler (this package's, dwave-samplers', ``dwave.system``'s
composites over a QPU or the local SAPI server), called with ``sample_kwargs`` (and ``seed``
where it takes one), ``sampler_replicas`` consecutive rows stacked as one read's replicas (as
the paper's code did on hardware). ``learn(total_timesteps)`` trains for that many environment steps, the agent's
schedules spanning them (as in Stable-Baselines3, each ``learn`` starts its schedules anew);
``predict(observation)`` returns ``(action, None)``, the greedy action; ``save(path)`` /
``Agent.load(path, env=None)`` keep everything (weights, optimiser state, replay, generator), so
a loaded agent goes on exactly as the saved one would have.

The environment's ``reset`` and ``step`` are called from the Rust trainer (seeded from the
agent's generator at every reset); this package's own environments, unwrapped or under
Gymnasium's checker wrappers only, run in Rust without a round trip through Python, so that a
training from Python is the Rust studies' training number for number. Observations are used as
the environment gives them (the QBM agents expect them in ``[-1, 1]``); ``Box`` actions come
from ``[-1, 1]`` and are mapped onto the action space's bounds.
"""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers.common import OrderEnforcing, PassiveEnvChecker

from . import _native
from .envs import BeamlineEnv

__all__ = ["FerlAgent", "DqnAgent", "HybridActorCritic", "Ddpg"]


def _native_env(env):
    """The Rust environment inside `env` if it is one of this package's, wrapped by nothing that
    changes what it does (Gymnasium's checker and order wrappers); else None."""
    inner = env
    while isinstance(inner, gym.Wrapper):
        if not isinstance(inner, (PassiveEnvChecker, OrderEnforcing)):
            return None
        inner = inner.env
    return inner._env if isinstance(inner, BeamlineEnv) else None


def _json(value, name="config"):
    """`value` as JSON for the Rust configs: JSON has no infinity, and the configs read `null`
    as the infinite clip; NaN and -inf are refused here, naming the field."""

    def clean(v, path):
        if isinstance(v, dict):
            return {k: clean(x, f"{path}.{k}") for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x, f"{path}[{i}]") for i, x in enumerate(v)]
        if isinstance(v, float) and not np.isfinite(v):
            if v == float("inf"):
                return None
            raise ValueError(f"{path}: {v} is not a usable value")
        return v

    return json.dumps(clean(value, name), allow_nan=False)


class _Agent:
    _kind = ""
    _discrete = True
    _anneals = False

    def __init__(
        self,
        env,
        *,
        seed: int = 0,
        annealer: dict | None = None,
        sampler=None,
        sampler_replicas: int = 1,
        sample_kwargs: dict | None = None,
        **config,
    ):
        if env is None:
            raise TypeError(f"{type(self).__name__}: env: an environment is needed to build the agent")
        self.env = env
        state_dim, actions = self._check_spaces(env)
        if annealer is not None and not self._anneals:
            raise TypeError(f"{type(self).__name__}: annealer: a classical agent anneals nothing")
        annealer_json = None
        if self._anneals:
            annealer_json = _json(annealer) if annealer is not None else _native.default_annealer(self._kind)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
            raise TypeError(f"seed: expected an int in 0..2**64, got {seed!r}")
        try:
            self._agent = _native.Agent(self._kind, _json(config), annealer_json, state_dim, actions, int(seed))
        except ValueError as e:
            # The Rust config names the unknown field and every known one.
            if str(e).startswith("config: unknown field"):
                raise TypeError(f"{type(self).__name__}: {e}") from None
            raise
        self._use_sampler(sampler, sampler_replicas, sample_kwargs)

    def _use_sampler(self, sampler, replicas, kwargs):
        if sampler is None:
            return
        if not self._anneals:
            raise TypeError(f"{type(self).__name__}: sampler: a classical agent anneals nothing")
        if isinstance(replicas, bool) or not isinstance(replicas, (int, np.integer)):
            raise TypeError(f"sampler_replicas: expected an int, got {replicas!r}")
        self._agent.use_sampler(sampler, dict(kwargs or {}), int(replicas))

    @classmethod
    def _check_spaces(cls, env):
        if env is None:
            return None, None
        observation, action = env.observation_space, env.action_space
        if not isinstance(observation, spaces.Box) or len(observation.shape) != 1:
            raise TypeError(f"observation_space: {cls.__name__} needs a 1-D Box, got {observation}")
        if cls._discrete:
            if not isinstance(action, spaces.Discrete):
                raise TypeError(f"action_space: {cls.__name__} needs a Discrete space, got {action}")
            return observation.shape[0], int(action.n)
        if not isinstance(action, spaces.Box) or len(action.shape) != 1:
            raise TypeError(f"action_space: {cls.__name__} needs a 1-D Box, got {action}")
        return observation.shape[0], action.shape[0]

    def _bounds(self):
        action = self.env.action_space
        if self._discrete or (np.all(action.low == -1.0) and np.all(action.high == 1.0)):
            return None
        if not (np.all(np.isfinite(action.low)) and np.all(np.isfinite(action.high))):
            raise ValueError(f"action_space: {action} has infinite bounds; the actor's actions lie in [-1, 1]")
        return (action.low.astype(np.float64).tolist(), action.high.astype(np.float64).tolist())

    def learn(self, total_timesteps: int, **_ignored):
        """Trains for `total_timesteps` environment steps; returns the agent."""
        if self.env is None:
            raise ValueError("env: this agent was loaded without one; pass env= to load or set agent.env")
        if isinstance(total_timesteps, bool) or not isinstance(total_timesteps, (int, np.integer)) or total_timesteps < 1:
            raise ValueError(f"total_timesteps: {total_timesteps!r} is not a positive int")
        self._check_spaces(self.env)
        self._agent.learn(self.env, int(total_timesteps), _native_env(self.env), self._bounds())
        return self

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """The greedy action in `observation`, as ``(action, None)`` (Stable-Baselines3's
        shape; the policy is deterministic whatever `deterministic` says)."""
        values = np.asarray(observation, dtype=np.float64)
        if values.ndim != 1:
            raise ValueError(f"observation: shape {values.shape}; one observation, 1-D")
        if not np.all(np.isfinite(values)):
            raise ValueError("observation: must be finite")
        action = self._agent.predict(values.tolist())
        if self._discrete:
            return np.int64(action), None
        action = np.asarray(action, dtype=np.float64)
        bounds = self._bounds() if self.env is not None else None
        if bounds is not None:
            low, high = (np.asarray(b) for b in bounds)
            action = low + (action + 1.0) * 0.5 * (high - low)
        return action, None

    @property
    def num_timesteps(self) -> int:
        """Environment steps trained so far."""
        return self._agent.steps_learned

    def save(self, path):
        """Writes the whole agent to `path` (JSON)."""
        text = json.dumps({"class": type(self).__name__, "agent": json.loads(self._agent.to_json())})
        tmp = f"{os.fspath(path)}.partial"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path, env=None, sampler=None, sampler_replicas: int = 1, sample_kwargs: dict | None = None):
        """An agent saved by `save`, on `env` (needed to go on learning); a dimod `sampler` is
        not saved and is given again here (else the saved annealer anneals)."""
        with open(path) as f:
            try:
                data = json.load(f)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}: not a saved qbm_rl agent ({e})") from None
        if not isinstance(data, dict) or "agent" not in data:
            raise ValueError(f"{path}: not a saved qbm_rl agent (no 'agent' entry)")
        if data.get("class") != cls.__name__:
            raise ValueError(f"{path}: holds a {data.get('class')!r}, not a {cls.__name__}")
        agent = cls.__new__(cls)
        agent._agent = _native.Agent.from_json(json.dumps(data["agent"]))
        agent.env = env
        if env is not None:
            cls._check_spaces(env)
        agent._use_sampler(sampler, sampler_replicas, sample_kwargs)
        return agent


class FerlAgent(_Agent):
    """FERL Q-learning: the Q-function the negative free energy of a clamped QBM, sampled by the
    annealer (``qbm_rl::FerlAgent``; config fields of ``FerlConfig``)."""

    _kind, _discrete, _anneals = "ferl", True, True


class DqnAgent(_Agent):
    """DQN, FERL's classical twin (``qbm_rl::DqnAgent``; config fields of ``DqnConfig``)."""

    _kind, _discrete, _anneals = "dqn", True, False


class HybridActorCritic(_Agent):
    """The paper's hybrid actor-critic: a classical actor, a clamped-QBM critic
    (``qbm_rl::HybridActorCritic``; ``agent=`` and ``critic=`` of ``HybridConfig``)."""

    _kind, _discrete, _anneals = "hybrid", False, True


class Ddpg(_Agent):
    """DDPG, the hybrid's classical twin (``qbm_rl::Ddpg``; ``agent=`` and ``critic=`` of
    ``DdpgConfig``)."""

    _kind, _discrete, _anneals = "ddpg", False, False
