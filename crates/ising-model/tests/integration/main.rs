//! ising-model's integration tests: hardware graphs against dwave-networkx, problems from
//! arbitrary input, and the Trotter partition function's limit.
//!
//! One test binary for the crate's integration tests: each module below was a binary of its own,
//! and every binary links the library and instantiates its generics again (`.ci/run`'s build
//! of the workspace's tests). One binary also runs the modules' tests side by side.

mod fuzz_problems;
mod topology_reference;
mod trotter_convergence;
