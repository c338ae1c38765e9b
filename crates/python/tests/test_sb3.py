"""The environments under Stable-Baselines3, where it is installed (it pulls in torch, too heavy
for CI: this module is skipped there, saying so)."""

import pytest

sb3 = pytest.importorskip(
    "stable_baselines3",
    reason="Stable-Baselines3 is not installed (it brings torch); pip install stable-baselines3 to run these",
)
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402

import gymnasium as gym  # noqa: E402

import qbm_rl  # noqa: E402


class Random:
    """A policy drawing uniform actions: the baseline a trained one must beat."""

    def __init__(self, space):
        self.space = space
        space.seed(0)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import numpy as np

        return np.array([self.space.sample() for _ in range(len(observation))]), None


@pytest.mark.parametrize("env_id", ["qbm_rl/TT24-v0", "qbm_rl/TT24Binary-v0", "qbm_rl/AWAKE-v0"])
def test_stable_baselines_checker_passes(env_id):
    check_env(gym.make(env_id).unwrapped, warn=True)


def test_sb3_dqn_learns_tt24():
    env = qbm_rl.Tt24Env()
    model = sb3.DQN("MlpPolicy", env, learning_starts=100, exploration_fraction=0.3, seed=1, verbose=0)
    model.learn(total_timesteps=3000)
    mean, _ = evaluate_policy(model, qbm_rl.Tt24Env(), n_eval_episodes=50, deterministic=True)
    random, _ = evaluate_policy(Random(env.action_space), qbm_rl.Tt24Env(), n_eval_episodes=50)
    print(f"SB3 DQN on TT24-T4 after 3000 steps: mean episode reward {mean:.2f} (random {random:.2f})")
    assert mean > random


def test_sb3_ddpg_learns_awake():
    env = qbm_rl.AwakeEnv(initial_worse_than_objective=True)
    model = sb3.DDPG("MlpPolicy", env, learning_starts=100, seed=1, verbose=0)
    model.learn(total_timesteps=3000)
    mean, _ = evaluate_policy(model, qbm_rl.AwakeEnv(initial_worse_than_objective=True), n_eval_episodes=50)
    random, _ = evaluate_policy(Random(env.action_space), qbm_rl.AwakeEnv(initial_worse_than_objective=True), n_eval_episodes=50)
    print(f"SB3 DDPG on AWAKE after 3000 steps: mean episode reward {mean:.2f} (random {random:.2f})")
    assert mean > random
