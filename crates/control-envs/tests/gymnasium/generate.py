"""Writes trajectories.json: Gymnasium's own Pendulum-v1 and MountainCarContinuous-v0 under
seeded actions, for control-envs' test against them (tests/integration/gymnasium.rs).

    target/py-dev/bin/python crates/control-envs/tests/gymnasium/generate.py [OUT]

(OUT: where to write, default trajectories.json beside this script; `tests/integration/gymnasium.rs` writes
a fresh copy elsewhere to hold the committed one to Gymnasium's output, where it can.)

Each episode starts from `gymnasium.make(id).reset(seed=...)` and records, per step, the action
(in the crate's normalised [-1, 1]), Gymnasium's observation, reward, terminated and truncated,
and the unwrapped environment's state after the step. Actions are float64 arrays: Gymnasium then
computes in float64 throughout, as the crate does (a float32 action takes some of Gymnasium's
arithmetic into float32 under NumPy 2's promotion rules). Policies: uniform random actions,
random actions at the bounds, and energy pumping (the sign of the velocity, at full torque or
force), which drives Pendulum into its speed clip and MountainCar to its goal and left wall.
"""

import json
import pathlib
import platform
import sys

import gymnasium as gym
import numpy as np

SCALE = {"Pendulum-v1": 2.0, "MountainCarContinuous-v0": 1.0}


def velocity(env_id, state):
    return float(state[1])


def episode(env_id, seed, policy):
    env = gym.make(env_id)
    observation, _ = env.reset(seed=seed)
    rng = np.random.default_rng(10_000 + seed)
    record = {
        "env": env_id,
        "seed": seed,
        "policy": policy,
        "initial_state": [float(x) for x in env.unwrapped.state],
        "initial_observation": [float(x) for x in observation],
        "steps": [],
    }
    state = env.unwrapped.state
    while True:
        if policy == "bounds" and len(record["steps"]) == 300:
            break  # long enough to cover the bounds; the uniform episode covers the time limit
        if policy == "uniform":
            a = float(rng.uniform(-1.0, 1.0))
        elif policy == "bounds":
            a = float(rng.choice([-1.0, 1.0]))
        else:  # pumping
            a = 1.0 if velocity(env_id, state) >= 0.0 else -1.0
        action = np.array([SCALE[env_id] * a], dtype=np.float64)
        observation, reward, terminated, truncated, _ = env.step(action)
        state = env.unwrapped.state
        record["steps"].append(
            {
                "action": a,
                "observation": [float(x) for x in observation],
                "reward": float(reward),
                "terminated": bool(terminated),
                "truncated": bool(truncated),
                "state": [float(x) for x in state],
            }
        )
        if terminated or truncated:
            break
    env.close()
    return record


def main():
    episodes = []
    for seed, policy in [(0, "uniform"), (1, "uniform"), (2, "bounds"), (3, "pumping")]:
        episodes.append(episode("Pendulum-v1", seed, policy))
    for seed, policy in [(0, "uniform"), (1, "pumping"), (2, "bounds"), (3, "pumping")]:
        episodes.append(episode("MountainCarContinuous-v0", seed, policy))
    out = {
        "generator": "crates/control-envs/tests/gymnasium/generate.py",
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "episodes": episodes,
    }
    if len(sys.argv) > 1:
        path = pathlib.Path(sys.argv[1])
    else:
        path = pathlib.Path(__file__).with_name("trajectories.json")
    path.write_text(json.dumps(out, separators=(",", ":")) + "\n")
    for e in episodes:
        steps = e["steps"]
        print(
            e["env"], e["seed"], e["policy"], len(steps), "steps,",
            "terminated" if steps[-1]["terminated"] else "truncated" if steps[-1]["truncated"] else "?",
            file=sys.stderr,
        )


if __name__ == "__main__":
    main()
