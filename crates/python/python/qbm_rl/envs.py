"""The beam lines as Gymnasium environments.

* ``Tt24Env`` (``gymnasium.make("qbm_rl/TT24-v0")``): TT24-T4 target steering, a 1-D
  observation in ``[-1, 1]`` and two actions (kick one way or the other), the paper's FERL task;
* ``Tt24BinaryEnv`` (``"qbm_rl/TT24Binary-v0"``): the same with the observation as ``bits``
  bits (the paper's appendix: 8);
* ``AwakeEnv`` (``"qbm_rl/AWAKE-v0"``): the AWAKE electron line, 10 BPM readings and 10
  corrector kicks, all normalised to ``[-1, 1]``, the paper's hybrid actor-critic task; or any
  line of a MAD-X TWISS (TFS) file a user passes (``optics=``, with ``bpms=`` and
  ``correctors=`` choosing its elements), nominal or with seeded machine errors (``errors=``).

Keyword arguments are the fields of the Rust configs (``beamline_envs::Tt24Config``,
``beamline_envs::AwakeConfig``), with the same names and defaults; unknown ones raise
``TypeError``, bad values ``ValueError`` naming the field. ``reset(seed=s)`` gives the initial
state the Rust environment gives for seed ``s``; episodes end themselves (``terminated`` at the
objective or when the beam is lost, ``truncated`` at ``max_steps``), and ``info["reason"]`` says
why.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native

__all__ = ["Tt24Env", "Tt24BinaryEnv", "AwakeEnv", "register_environments"]


def _space(description, dtype=np.float64):
    kind, low, high, n = description
    if kind == "box":
        return spaces.Box(low=np.asarray(low, dtype=dtype), high=np.asarray(high, dtype=dtype), dtype=dtype)
    if kind == "discrete":
        return spaces.Discrete(n)
    return spaces.MultiBinary(n)


def _config(name: str, defaults: dict, extra: set, given: dict) -> str:
    known = set(defaults) | extra
    unknown = set(given) - known
    if unknown:
        raise TypeError(
            f"{name}: unknown argument(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(known))}"
        )
    return json.dumps(given)


class BeamlineEnv(gym.Env):
    """What the three environments share: the spaces, reset and step of a Rust environment."""

    metadata = {"render_modes": []}

    def __init__(self, native, render_mode=None):
        if render_mode is not None:
            raise ValueError(f"render_mode: {render_mode!r}; these environments render nothing (None only)")
        self.render_mode = None
        self._env = native
        self.observation_space = _space(native.observation_space())
        # Actions in float32 as Stable-Baselines3 recommends (the bounds +-1 are exact; the
        # environment computes in float64); observations in the environment's float64.
        self.action_space = _space(native.action_space(), np.float32)
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"options: {sorted(options)}; reset takes no options")
        if seed is not None:
            if not 0 <= int(seed) < 2**64:
                raise ValueError(f"seed: {seed} is outside 0..2**64")
            native_seed = int(seed)
        elif not self._seeded:
            native_seed = int(self.np_random.integers(2**63))
        else:
            native_seed = None
        self._seeded = True
        observation = self._env.reset(native_seed)
        return self._observation(observation), {}

    def step(self, action):
        if isinstance(self.action_space, spaces.Discrete):
            result = self._env.step_discrete(self._discrete(action))
        else:
            result = self._env.step_continuous(self._continuous(action))
        observation, reward, terminated, truncated, reason = result
        return self._observation(observation), float(reward), terminated, truncated, {"reason": reason}

    def _discrete(self, action) -> int:
        value = np.asarray(action)
        if value.shape != () or not np.issubdtype(value.dtype, np.integer):
            raise TypeError(f"action: expected an integer of {self.action_space}, got {action!r}")
        if not self.action_space.contains(value.item()):
            raise ValueError(f"action: {action!r} is outside {self.action_space}")
        return int(value)

    def _continuous(self, action) -> list:
        try:
            value = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"action: expected an array of {self.action_space}, got {action!r}") from None
        if value.shape != self.action_space.shape:
            raise ValueError(f"action: shape {value.shape}, expected {self.action_space.shape}")
        return value.tolist()

    def _observation(self, observation):
        if isinstance(self.observation_space, spaces.MultiBinary):
            return np.asarray(observation, dtype=np.int8)
        return np.asarray(observation, dtype=np.float64)


class Tt24Env(BeamlineEnv):
    """TT24-T4 target steering. Keyword arguments: ``beamline_envs::Tt24Config``'s fields
    (``kick_urad``, ``max_initial_angle_urad``, ``box_margin``, ``objective_fraction``,
    ``emittance_m``, ``initial_outside_objective``, ``max_steps``; the paper's values by
    default) and ``optics_csv`` (a file of the line's optics; the shipped TT24-T4 by default)."""

    def __init__(self, render_mode=None, optics_csv=None, **config):
        defaults = json.loads(_native.Environment.tt24_defaults())
        native = _native.Environment.tt24(_config("Tt24Env", defaults, set(), config), optics_csv, None)
        super().__init__(native, render_mode)


class Tt24BinaryEnv(BeamlineEnv):
    """TT24-T4 with the observation as ``bits`` bits (1 to 16; the paper's appendix: 8); other
    arguments as for `Tt24Env`."""

    def __init__(self, render_mode=None, bits=8, optics_csv=None, **config):
        defaults = json.loads(_native.Environment.tt24_defaults())
        native = _native.Environment.tt24(_config("Tt24BinaryEnv", defaults, set(), config), optics_csv, bits)
        super().__init__(native, render_mode)


class AwakeEnv(BeamlineEnv):
    """AWAKE trajectory correction. Keyword arguments: ``beamline_envs::AwakeConfig``'s fields:
    ``plane`` ('horizontal' or 'vertical'), ``optics`` (a MAD-X TWISS file of a user's line; the
    shipped TT43 by default), ``bpms`` and ``correctors`` (``{"keyword": "MONITOR"}``,
    ``{"name": "BPM*"}`` or ``{"list": [...]}``), ``objective_mm`` [1.6], ``loss_factor``,
    ``max_kick_urad``, ``initial_worse_than_objective``, ``max_steps`` [10] and ``errors`` (a
    dict of ``quad_gradient_rel``, ``bpm_noise_mm``, ``bpm_calibration_rel``,
    ``corrector_calibration_rel`` and ``seed``)."""

    def __init__(self, render_mode=None, **config):
        defaults = json.loads(_native.Environment.awake_defaults())
        if "optics" in config and config["optics"] is not None:
            config["optics"] = str(config["optics"])
        native = _native.Environment.awake(
            _config("AwakeEnv", defaults, {"optics", "bpms", "correctors"}, config)
        )
        super().__init__(native, render_mode)


def register_environments():
    """Registers the three environments with Gymnasium (done on ``import qbm_rl``)."""
    for name, entry in [
        ("qbm_rl/TT24-v0", "qbm_rl.envs:Tt24Env"),
        ("qbm_rl/TT24Binary-v0", "qbm_rl.envs:Tt24BinaryEnv"),
        ("qbm_rl/AWAKE-v0", "qbm_rl.envs:AwakeEnv"),
    ]:
        if name not in gym.registry:
            gym.register(id=name, entry_point=entry)
