//! dwave-client's integration tests: the client against the local server (with and without
//! faults, through a proxy), the embedder, and the server's bounds. `tests/secrets.rs` stays a
//! binary of its own: it installs a process-wide log subscriber to search every log line for
//! the token.
//!
//! One test binary for the crate's integration tests: each module below was a binary of its own,
//! and every binary links the library and instantiates its generics again (`.ci/run`'s build
//! of the workspace's tests). One binary also runs the modules' tests side by side.

#[path = "../common/mod.rs"]
mod common;

mod batch_bounds;
mod config_file;
mod dwave_sampler;
mod embedding;
mod fault_matrix;
mod fuzz_qp;
mod proxy;
mod sapi_roundtrip;
mod server_control;
