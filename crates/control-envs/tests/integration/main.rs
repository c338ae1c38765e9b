//! control-envs' integration tests: both environments against Gymnasium, and what a trainer
//! relies on beyond the equations.
//!
//! One test binary for the crate's integration tests: each module below was a binary of its own,
//! and every binary links the library and instantiates its generics again (`.ci/run`'s build
//! of the workspace's tests). One binary also runs the modules' tests side by side.

mod behaviour;
mod gymnasium;
