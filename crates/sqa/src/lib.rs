//! Simulated quantum annealing by path-integral Monte Carlo.
//!
//! This crate will own the annealer every QBM evaluation relies on: `N_r` Trotter slices of an
//! [`ising_model::Ising`] problem coupled along imaginary time by
//! [`ising_model::replica_coupling`], a transverse-field schedule from `gamma_start` to
//! `gamma_end`, Metropolis sweeps, independent reads seeded from `(seed, read)` so that results
//! do not depend on the thread count, and plain simulated annealing as its one-replica case.
//! It implements [`ising_model::Sampler`].
//!
//! Nothing is implemented yet; the crate exists so that the workspace has its final shape.
