//! qbm-rl's integration tests: the clamped QBM against exact free energies, and every agent on
//! problems whose optimum is known.
//!
//! One test binary for the crate's integration tests: each module below was a binary of its own,
//! and every binary links the library and instantiates its generics again (`.ci/run`'s build
//! of the workspace's tests). One binary also runs the modules' tests side by side.

mod qbm;
mod steering_toy;
mod tiny_mdp;
