//! beamline-envs' integration tests: the shipped beam lines, a user's own line, and their
//! optics files from hostile input.
//!
//! One test binary for the crate's integration tests: each module below was a binary of its own,
//! and every binary links the library and instantiates its generics again (`.ci/run`'s build
//! of the workspace's tests). One binary also runs the modules' tests side by side.

mod awake;
mod fuzz_optics;
mod own_line;
mod tt24;
