//! Free-energy-based reinforcement learning with quantum Boltzmann machines.
//!
//! * [`ClampedQbm`] on a [`QbmLayout`] (hidden units on a Chimera graph, the paper's coupling
//!   pattern or full coupling): clamping a state-action input gives an Ising problem for any
//!   [`ising_model::Sampler`];
//! * [`QModel`]: what the annealer samples for a Q-value and which free energy Q is (the paper's
//!   `-F(H)`, the authors' code's negated sampling, and the self-consistent `F(-H)`, the
//!   default); [`ClampedQbm::q_value`] computes it;
//! * [`FreeEnergy`]: the estimate `F = <H_eff> - S / beta` from samples (natural or base-10
//!   logs, [`LogBase`]) and the sample means of the TD update;
//! * [`FreeEnergyPoint`]: where a free energy is evaluated (the sampler's final point, or a
//!   named override);
//! * [`Agent`]: the interface every agent implements; [`Trainer`] runs it (episodes, budgets,
//!   milestones, anneals counted by a [`CountingSampler`]), [`Observer`]s watch it, a [`Policy`]
//!   evaluates it;
//! * [`FerlAgent`]: FERL Q-learning (epsilon-greedy, target QBM with Polyak updates, replay),
//!   with [`ReplayBuffer`] and [`linear_schedule`];
//! * [`DqnAgent`]: the classical twin (Stable-Baselines3's DQN) on our own [`Mlp`] and [`Adam`];
//! * [`HybridActorCritic`]: the paper's hybrid actor-critic (a classical [`Actor`], a
//!   [`QbmCritic`]) and [`Ddpg`], its classical twin, both one [`ActorCritic`] loop over a
//!   [`Critic`].
//!
//! ```
//! use qbm_rl::{ClampedQbm, CouplingPattern, QbmLayout};
//! use rand::SeedableRng;
//! // The paper's FERL network: 1 x 2 Chimera cells, one state and one action input: 52 weights.
//! let layout = QbmLayout::chimera(1, 2, 1, 1, CouplingPattern::Shores)?;
//! assert_eq!(layout.num_weights(), 52);
//! let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
//! let qbm = ClampedQbm::random(layout, 0.1, &mut rng)?;
//! let problem = qbm.clamp(&[0.3, -1.0])?; // state 0.3, action -1
//! assert_eq!(problem.num_spins(), 16);
//! # Ok::<(), qbm_rl::RlError>(())
//! ```

mod actor_critic;
mod agent;
mod dqn;
mod error;
mod ferl;
mod free_energy;
mod hybrid;
mod mlp;
mod qbm;
mod replay;
mod trainer;

pub use actor_critic::{
    Actor, ActorCritic, ActorCriticConfig, Batch, Critic, LrClock, MlpCritic, UpdateSchedule,
    polynomial_decay,
};
pub use agent::{Agent, Context, EpisodeRecord, Observer, Progress, StepRecord};
pub use dqn::{DqnAgent, DqnConfig};
pub use error::{Result, RlError};
pub use ferl::{FerlAgent, FerlConfig, NextAction, Schedules, TargetInit, agent_rng, argmax};
pub use free_energy::{FreeEnergy, FreeEnergyPoint, LogBase, PointSource};
pub use hybrid::{
    ActionGradient, Ddpg, DdpgConfig, HybridActorCritic, HybridConfig, MlpCriticConfig, QbmCritic,
    QbmCriticConfig,
};
pub use mlp::{Activation, Adam, Mlp};
pub use qbm::{ClampedQbm, CouplingPattern, QModel, QValue, QbmLayout};
pub use replay::{
    ReplayBuffer, Transition, epsilon_greedy, linear_schedule, linspace_at, paper_code_epsilon,
};
pub use trainer::{CountingSampler, Policy, Trainer, TrainingLog};
