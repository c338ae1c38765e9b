//! An async client for D-Wave's SAPI, minor embedding, and a local SAPI-compatible server.
//!
//! * [`Client`]: solvers, submission in the `qp` encoding ([`codec`]), long polling, answers,
//!   cancellation, with the retry rules of the official Python client; configured by
//!   [`ClientConfig`] (explicit options, `DWAVE_*` environment variables, `dwave.conf`).
//! * [`embedding`]: the native embeddings (Chimera on Chimera, Chimera in Pegasus) and a
//!   Cai-Macready-Roy heuristic for any graph; chains, chain strength, unembedding.
//! * [`DWaveSampler`]: an [`ising_model::Sampler`] on a QPU, so every agent and study runs on
//!   hardware by changing one line of config.
//! * `server` (cargo feature `server`): a SAPI-compatible server on loopback that anneals with
//!   `sqa`, with fault injection, so that all of the above runs offline and in tests. A plain
//!   client compiles neither the server (axum) nor the annealer.
//!
//! ```no_run
//! use dwave_client::{Client, ClientConfig, ConfigOptions, Job, SolverFilter};
//! use dwave_client::codec::{ProblemType, StructuredProblem};
//! # async fn demo() -> dwave_client::Result<()> {
//! let client = Client::new(ClientConfig::load(ConfigOptions::default())?)?;
//! let solver = client.select_solver(&SolverFilter::default()).await?;
//! let (a, b) = solver.properties.couplers[0];
//! let problem = StructuredProblem::new(ProblemType::Ising, [(a, 0.5)], [(a, b, -1.0)], 0.0)?;
//! let job = Job::new(problem).param("num_reads", 100).param("answer_mode", "histogram");
//! let answers = client.sample(&solver, &[job], None).await?;
//! println!("lowest energy {}", answers[0].as_ref().map(|a| a.energies[0]).unwrap_or(f64::NAN));
//! # Ok(()) }
//! ```

mod client;
pub mod codec;
mod config;
pub mod embedding;
mod error;
pub mod media;
mod sampler;
#[cfg(feature = "server")]
pub mod server;
mod solver;
pub mod timing;

pub use client::{Client, Job, ProblemStatus, Region, SUBMIT_BATCH, decode_answer, resolve_region};
pub use config::{
    ApiToken, ClientConfig, ConfigOptions, DEFAULT_ENDPOINT, DEFAULT_METADATA_ENDPOINT,
    DEFAULT_REGION, KNOWN_REGIONS, PollStrategy, ProxyConfig, RetryPolicy, check_endpoint,
    redact_userinfo, region_endpoint,
};
pub use error::{ClientError, Result};
pub use sampler::{AnswerMode, DWaveSampler, DWaveSamplerConfig};
pub use solver::{
    SolverDescription, SolverFilter, SolverIdentity, SolverProperties, SolverVersion,
    TopologyDescription,
};
