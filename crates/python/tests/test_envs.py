"""The environments against Gymnasium's own checker, and their bad input."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import qbm_rl

IDS = ["qbm_rl/TT24-v0", "qbm_rl/TT24Binary-v0", "qbm_rl/AWAKE-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasiums_checker_passes(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_a_seed_gives_the_same_episode(env_id):
    def episode(seed):
        env = gym.make(env_id)
        env.action_space.seed(seed)
        observation, _ = env.reset(seed=seed)
        trace = [observation]
        for _ in range(30):
            observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
            trace.append(observation)
            if terminated or truncated:
                assert info["reason"] in ("objective-reached", "beam-lost", "step-limit")
                break
        return np.concatenate([np.ravel(t) for t in trace])

    assert np.array_equal(episode(4), episode(4))
    assert not np.array_equal(episode(4), episode(5))


def test_the_spaces_are_the_papers():
    tt24 = qbm_rl.Tt24Env()
    assert tt24.action_space == gym.spaces.Discrete(2)
    assert tt24.observation_space.shape == (1,)
    binary = qbm_rl.Tt24BinaryEnv(bits=8)
    assert binary.observation_space == gym.spaces.MultiBinary(8)
    awake = qbm_rl.AwakeEnv()
    assert awake.observation_space.shape == (10,) and awake.action_space.shape == (10,)
    assert np.all(awake.action_space.low == -1.0) and np.all(awake.action_space.high == 1.0)


def test_steering_towards_the_centre_reaches_the_target():
    env = qbm_rl.Tt24Env()
    observation, _ = env.reset(seed=1)
    for _ in range(15):
        observation, reward, terminated, truncated, info = env.step(int(observation[0] > 0.0))
        if terminated or truncated:
            break
    assert info["reason"] == "objective-reached"


def test_a_users_own_line_from_its_tfs_file(repository):
    tfs = repository / "crates/beamline-envs/data/awake_electron_tt43_twiss.tfs"
    own = qbm_rl.AwakeEnv(optics=tfs)
    shipped = qbm_rl.AwakeEnv()
    assert np.array_equal(own.reset(seed=3)[0], shipped.reset(seed=3)[0])
    half = repository / "crates/beamline-envs/tests/data/tt43_first_half_twiss.tfs"
    first_half = qbm_rl.AwakeEnv(optics=half)
    assert first_half.observation_space.shape[0] < 10
    noisy = qbm_rl.AwakeEnv(errors={"quad_gradient_rel": 0.05, "bpm_noise_mm": 0.01, "seed": 7})
    assert not np.array_equal(noisy.reset(seed=3)[0], shipped.reset(seed=3)[0])
    with pytest.raises(ValueError, match="missing.tfs"):
        qbm_rl.AwakeEnv(optics=repository / "missing.tfs")


def test_bad_input_is_a_python_exception_naming_it():
    with pytest.raises(TypeError, match="unknown argument.*kick_mrad"):
        qbm_rl.Tt24Env(kick_mrad=1.0)
    with pytest.raises(ValueError, match="objective_mm"):
        qbm_rl.AwakeEnv(objective_mm=-1.0)
    with pytest.raises(ValueError, match="bits"):
        qbm_rl.Tt24BinaryEnv(bits=0)
    with pytest.raises(ValueError, match="render_mode"):
        qbm_rl.Tt24Env(render_mode="human")
    awake = qbm_rl.AwakeEnv()
    awake.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(9,\), expected \(10,\)"):
        awake.step(np.zeros(9))
    with pytest.raises(ValueError, match=r"action\[2\] = 1.5 outside \[-1, 1\]"):
        awake.step([0, 0, 1.5, 0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        awake.step([np.nan] * 10)
    tt24 = qbm_rl.Tt24Env()
    tt24.reset(seed=0)
    with pytest.raises(ValueError, match="outside Discrete"):
        tt24.step(2)
    with pytest.raises(TypeError, match="expected an integer"):
        tt24.step(0.5)


def test_a_finished_episode_must_be_reset():
    env = qbm_rl.AwakeEnv(max_steps=1)
    env.reset(seed=0)
    _, _, terminated, truncated, _ = env.step(np.zeros(10))
    assert terminated or truncated
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(10))
