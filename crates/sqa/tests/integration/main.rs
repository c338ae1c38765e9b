//! sqa's integration tests: equilibrium sampling and ground states against exact enumeration.
//! `tests/process_kernel.rs` stays a binary of its own: it sets the kernel variable, which only
//! a process with one test thread may do.
//!
//! One test binary for the crate's integration tests: each module below was a binary of its own,
//! and every binary links the library and instantiates its generics again (`.ci/run`'s build
//! of the workspace's tests). One binary also runs the modules' tests side by side.

#[path = "../common/mod.rs"]
mod common;

mod equilibrium;
mod ground_state;
