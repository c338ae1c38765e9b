//! The paper's studies as a library: what `cargo xtask experiment`, `merge`, `tune` and `slurm`
//! run, callable from any program.
//!
//! - [`experiment`]: the table of studies (Study A, Study B) and the entry points that run one
//!   from a config file into a result folder, merge its shards, or estimate its QPU time;
//! - [`runner`]: what every study shares: the result folder's claim and resume, shards, job
//!   seeds, the QPU budget and the progress bar;
//! - [`tune`]: the hyperparameter search (TPE, its journal, validation on held-out seeds);
//! - [`slurm`]: a study's shards or a search's workers as a Slurm job array;
//! - [`settings`]: what every study's config shares (seed, runs, threads, sampler);
//! - [`source`]: the sampler a study's config names (the built-in annealer, the local SAPI
//!   server, a D-Wave QPU);
//! - [`study_a`] (FERL against DQN on TT24-T4) and [`study_b`] (the hybrid actor-critic against
//!   DDPG on AWAKE), [`study_c`] (both on nonlinear Gymnasium tasks: the paper's open
//!   question).
//!
//! ```no_run
//! use std::path::Path;
//! use studies::experiment::{self, Request};
//!
//! // Study A from its committed config into results/study-a (resumed if it is there).
//! let request = Request {
//!     config: Some(Path::new("configs/study-a.toml").into()),
//!     ..Request::new("study-a")
//! };
//! experiment::run(&request)?;
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod experiment;
pub mod kind;
pub mod plot;
pub mod runner;
pub mod settings;
pub mod slurm;
pub mod source;
pub mod stats;
pub mod study_a;
pub mod study_b;
pub mod study_c;
pub mod tune;
pub mod usage;

#[cfg(test)]
mod config_fuzz;
