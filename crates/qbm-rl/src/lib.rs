//! Free-energy-based reinforcement learning with quantum Boltzmann machines.
//!
//! This crate will own the clamped QBM (its Q-function is the negative free energy estimated
//! from the samples of any [`ising_model::Sampler`]), FERL Q-learning, the hybrid actor-critic
//! (classical actor, QBM critic), their classical twins DQN and DDPG, replay buffers, the small
//! MLPs they share, and the evaluation metrics of the studies.
//!
//! Nothing is implemented yet; the crate exists so that the workspace has its final shape.
