"""The agents from Python: the Rust trainer's numbers, save and load, a user's environment."""

import json

import gymnasium as gym
import numpy as np
import pytest

import qbm_rl
from qbm_rl import _native

# Small actors keep the suite fast; the critic and the annealer are the studies' defaults.
AGENT = {"actor_layers": [16, 16], "batch_size": 8, "random_steps": 5}
PROBES = [list(np.linspace(-0.5, 0.5, 10) * s) for s in (1.0, -0.3, 0.7)]


@pytest.mark.parametrize("cls,kind", [(qbm_rl.HybridActorCritic, "hybrid"), (qbm_rl.Ddpg, "ddpg")])
def test_a_training_from_python_is_the_rust_trainers_number_for_number(cls, kind):
    env = gym.make("qbm_rl/AWAKE-v0", initial_worse_than_objective=True)
    agent = cls(env, seed=11, agent=AGENT).learn(30)
    assert agent.num_timesteps == 30
    ours = [agent.predict(p)[0].tolist() for p in PROBES]
    annealer = _native.default_annealer("hybrid") if kind == "hybrid" else None
    config = json.dumps({"agent": AGENT})
    awake = json.dumps({"initial_worse_than_objective": True})
    reference = _native.reference_awake_training(kind, config, annealer, awake, 11, 30, PROBES)
    assert ours == reference
    # And the training did something: the actor moved from its initial outputs.
    fresh = cls(env, seed=11, agent=AGENT)
    assert [fresh.predict(p)[0].tolist() for p in PROBES] != ours


def test_a_loaded_agent_goes_on_as_the_saved_one(tmp_path):
    def env():
        return qbm_rl.AwakeEnv(initial_worse_than_objective=True)

    agent = qbm_rl.HybridActorCritic(env(), seed=3, agent=AGENT).learn(20)
    path = tmp_path / "hybrid.json"
    agent.save(path)
    loaded = qbm_rl.HybridActorCritic.load(path, env=env())
    assert loaded.num_timesteps == 20
    assert [loaded.predict(p)[0].tolist() for p in PROBES] == [agent.predict(p)[0].tolist() for p in PROBES]
    agent.env = env()
    agent.learn(15)
    loaded.learn(15)
    assert [loaded.predict(p)[0].tolist() for p in PROBES] == [agent.predict(p)[0].tolist() for p in PROBES]
    with pytest.raises(ValueError, match="holds a 'HybridActorCritic', not a Ddpg"):
        qbm_rl.Ddpg.load(path)


class Centre(gym.Env):
    """A pure-Python line: x in [-1, 1], the action moves it by 0.3 a, the reward is -|x|, the
    episode succeeds near 0 and stops after 10 steps."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.x, self.t = 0.0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(self.np_random.choice([-1, 1]) * self.np_random.uniform(0.3, 1.0))
        self.t = 0
        return np.array([self.x]), {}

    def step(self, action):
        self.x = float(np.clip(self.x + 0.3 * float(np.asarray(action)[0]), -1.0, 1.0))
        self.t += 1
        done = abs(self.x) < 0.1
        return np.array([self.x]), -abs(self.x), done, self.t >= 10 and not done, {}


def test_a_hybrid_learns_a_users_own_environment():
    # A critic of 1 x 2 Chimera cells (16 hidden units) suits a 1-D line; 300 steps. Seeds 0
    # to 4 all reached every probe while this test was written (4 s each); seed 3 is checked, one
    # whose untrained actor pushes every state the same way.
    critic = {"cell_rows": 1, "cell_cols": 2}
    agent_config = {"actor_layers": [16, 16], "random_steps": 20}
    agent = qbm_rl.HybridActorCritic(Centre(), seed=3, agent=agent_config, critic=critic)
    probes = [x for x in np.linspace(-1.0, 1.0, 21) if abs(x) > 0.15]

    def right():
        return [bool(np.sign(agent.predict([x])[0][0]) == -np.sign(x)) for x in probes]

    # Before training: every action one way (half the probes right).
    assert np.mean(right()) <= 0.6
    agent.learn(300)
    # A policy that steers towards the centre from (nearly) every state.
    assert np.mean(right()) >= 0.9, right()


class BadShape(Centre):
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.array([self.x, 0.0]), {}


def test_bad_input_is_a_python_exception_naming_it():
    awake = qbm_rl.AwakeEnv()
    with pytest.raises(TypeError, match="unknown field `learning_rate`"):
        qbm_rl.Ddpg(awake, learning_rate=1e-3)
    with pytest.raises(TypeError, match="unknown field `actor_lr`"):
        qbm_rl.Ddpg(awake, agent={"actor_lr": 1e-3})
    with pytest.raises(TypeError, match="needs a Discrete space"):
        qbm_rl.DqnAgent(awake)
    with pytest.raises(TypeError, match="needs a 1-D Box"):
        qbm_rl.HybridActorCritic(qbm_rl.Tt24Env())
    with pytest.raises(TypeError, match="anneals nothing"):
        qbm_rl.Ddpg(awake, annealer={})
    with pytest.raises(ValueError, match="annealer"):
        qbm_rl.FerlAgent(qbm_rl.Tt24Env(), annealer={"num_reads": 0})
    with pytest.raises(ValueError, match=r"observation: shape \[2\] from the environment"):
        qbm_rl.Ddpg(BadShape(), agent=AGENT).learn(5)
    agent = qbm_rl.Ddpg(awake, agent=AGENT)
    with pytest.raises(ValueError, match="observation: 3 components, the agent was built for 10"):
        agent.predict([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="total_timesteps"):
        agent.learn(0)


def test_a_file_that_is_not_a_saved_agent_is_refused_naming_it(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text('{"class": "Ddpg", "agent": {"format": "qbm-rl agent"')
    with pytest.raises(ValueError, match="broken.json: not a saved qbm_rl agent"):
        qbm_rl.Ddpg.load(broken)
    other = tmp_path / "other.json"
    other.write_text('{"class": "Ddpg", "agent": {"format": "something else", "version": 1}}')
    with pytest.raises(ValueError, match="not a saved qbm-rl agent"):
        qbm_rl.Ddpg.load(other)
    with pytest.raises(FileNotFoundError, match="missing.json"):
        qbm_rl.Ddpg.load(tmp_path / "missing.json")


def test_ferl_learns_tt24_in_twenty_steps_and_dqn_trains():
    # Study A: FERL is reliable from 20 steps. Kicking towards the centre is action 1 for a
    # positive observation (beamline-envs' own example). Seeds 0 to 3 all reached every probe
    # while this test was written; seed 1's untrained QBM gets every probe wrong.
    probes = [x for x in np.linspace(-1.0, 1.0, 21) if abs(x) > 0.15]

    def right(agent):
        return float(np.mean([agent.predict([x])[0] == int(x > 0) for x in probes]))

    ferl = qbm_rl.FerlAgent(gym.make("qbm_rl/TT24-v0"), seed=1)
    assert right(ferl) <= 0.5
    ferl.learn(20)
    assert right(ferl) >= 0.9
    # DQN needs about 80 steps (Study A): here only that its path trains and acts.
    dqn = qbm_rl.DqnAgent(gym.make("qbm_rl/TT24-v0"), seed=1).learn(20)
    assert dqn.num_timesteps == 20 and dqn.predict([0.5])[0] in (0, 1)


def test_a_dimod_sampler_in_the_annealers_place():
    # This package's SqaSampler set to the hybrid's default annealer (1 read of 5 slices, 100
    # steps of colour-class sweeps at beta 5, Gamma 25 -> 0.5), every slice a row, 5 rows one
    # read: the same anneals through dimod, so the same training number for number.
    env = qbm_rl.AwakeEnv(initial_worse_than_objective=True)
    built_in = qbm_rl.HybridActorCritic(env, seed=4, agent=AGENT).learn(15)
    sampler = qbm_rl.SqaSampler(
        num_reads=1, num_replicas=5, num_sweeps=100, beta=5.0, gamma_range=(25.0, 0.5),
        sweep="colour-classes", num_threads=1, return_slices=True,
    )
    env = qbm_rl.AwakeEnv(initial_worse_than_objective=True)
    through_dimod = qbm_rl.HybridActorCritic(env, seed=4, agent=AGENT, sampler=sampler, sampler_replicas=5).learn(15)
    assert [through_dimod.predict(p)[0].tolist() for p in PROBES] == [built_in.predict(p)[0].tolist() for p in PROBES]
    # A foreign sampler (dwave-samplers' SA, one replica per read) runs too; the free energy
    # needs a point, which dwave-samplers does not report: the config names it.
    from dwave.samplers import SimulatedAnnealingSampler

    ferl = qbm_rl.FerlAgent(
        qbm_rl.Tt24Env(), seed=1, sampler=SimulatedAnnealingSampler(),
        sample_kwargs={"num_reads": 16, "num_sweeps": 180},
        free_energy_point="override", free_energy_beta=0.746, free_energy_gamma=0.0,
    ).learn(10)
    assert ferl.predict([0.5])[0] in (0, 1)
    with pytest.raises(TypeError, match="anneals nothing"):
        qbm_rl.Ddpg(env, sampler=sampler)
