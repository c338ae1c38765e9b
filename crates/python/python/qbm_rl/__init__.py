"""qbm_rl: free-energy-based reinforcement learning for beam lines, from Python.

The Rust workspace `qbm-rl` behind the APIs this field uses:

* dimod samplers: `SqaSampler` (simulated quantum annealing), `SaSampler` (simulated
  annealing), and `StructuredSqaSampler` / `StructuredSaSampler` on D-Wave's hardware graphs
  (Pegasus-16 by default), which `dwave.system.EmbeddingComposite` runs on;
* agents in Stable-Baselines3's shape, trained by the Rust trainer on any Gymnasium
  environment: `FerlAgent`, `DqnAgent`, `HybridActorCritic`, `Ddpg`;
* Gymnasium environments: `Tt24Env`, `Tt24BinaryEnv`, `AwakeEnv`, registered on import as
  ``qbm_rl/TT24-v0``, ``qbm_rl/TT24Binary-v0`` and ``qbm_rl/AWAKE-v0``.

Every number comes from the Rust crates (`sqa`, `ising-model`, `beamline-envs`, `qbm-rl`); this package
only translates.
"""

from .agents import Ddpg, DqnAgent, FerlAgent, HybridActorCritic
from .envs import AwakeEnv, Tt24BinaryEnv, Tt24Env, register_environments
from .samplers import SaSampler, SqaSampler, StructuredSaSampler, StructuredSqaSampler

__all__ = [
    "SqaSampler",
    "SaSampler",
    "StructuredSqaSampler",
    "StructuredSaSampler",
    "Tt24Env",
    "Tt24BinaryEnv",
    "AwakeEnv",
    "register_environments",
    "FerlAgent",
    "DqnAgent",
    "HybridActorCritic",
    "Ddpg",
]

register_environments()
