//! Project automation: `cargo xtask <command>`.
//!
//! The command line only: the studies' commands (`experiment`, `experiments`, `merge`, `tune`,
//! `slurm`, `critic-terms`) parse their arguments here ([`cli`]) and run in the `studies`
//! library, a study run watched by [`progress`]'s bar; the bench drivers are one module each:
//! [`bench_peers`] (the annealer against the samplers people use today), [`bench_agents`] (the
//! agents' own workloads end to end), [`bench_embedding`] (the minor embedder against
//! minorminer), [`bench_python`] (the Python package's samplers against their Python peers);
//! [`sapi_serve`] serves the local SAPI server.

mod bench_agents;
mod bench_embedding;
mod bench_peers;
mod bench_python;
mod cli;
mod graph_families;
mod progress;
mod sapi_serve;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "Studies and benchmark drivers of the qbm-rl workspace"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// List the studies `experiment` runs.
    Experiments,
    /// Run a study: `cargo xtask experiment NAME [--config configs/NAME.toml]`.
    Experiment(cli::ExperimentArgs),
    /// Search a study's hyperparameters (TPE): `cargo xtask tune STUDY --config FILE`.
    Tune(cli::TuneArgs),
    /// Write (and with --submit submit) a Slurm job array of a study's shards or a search's
    /// workers, and a merge job after it.
    Slurm(cli::SlurmArgs),
    /// Join the shard folders of a study run with `--shard I/N` into one result folder.
    Merge(cli::MergeArgs),
    /// Time the annealer against openjij's SQASampler and dwave-samplers' SA, one thread.
    BenchPeers(bench_peers::Args),
    /// Time the agents' own workloads (FERL, the hybrid critic) end to end, with peers.
    BenchAgents(bench_agents::Args),
    /// Time the Python package's samplers against openjij's and dwave-samplers' through dimod.
    BenchPython(bench_python::Args),
    /// Time the minor embedder against minorminer on the same graphs, one thread.
    BenchEmbedding(bench_embedding::Args),
    /// Serve a local SAPI-compatible endpoint on 127.0.0.1 that anneals with sqa.
    SapiServe(sapi_serve::Args),
    /// Take a Study B config's hybrid critic apart: each free-energy term's signal and noise
    /// on the config's own sampler, at the free-energy points asked for.
    CriticTerms(cli::CriticTermsArgs),
}

fn main() -> anyhow::Result<()> {
    // `SQA_KERNEL` forces a kernel on every annealer of every command.
    sqa::Kernel::force_from_env()?;
    match Cli::parse().command {
        None | Some(Command::Experiments) => {
            studies::experiment::list();
            Ok(())
        }
        Some(Command::Experiment(args)) => studies::experiment::run(&args.into()),
        Some(Command::Tune(args)) => studies::tune::run(&args.into()),
        Some(Command::Slurm(args)) => studies::slurm::run(&args.into()),
        Some(Command::Merge(args)) => {
            studies::experiment::merge(&args.shards, &args.out, args.force)
        }
        Some(Command::BenchPeers(args)) => bench_peers::run(&args),
        Some(Command::BenchAgents(args)) => bench_agents::run(&args),
        Some(Command::BenchEmbedding(args)) => bench_embedding::run(&args),
        Some(Command::BenchPython(args)) => bench_python::run(&args),
        Some(Command::SapiServe(args)) => sapi_serve::run(&args),
        Some(Command::CriticTerms(args)) => studies::study_b::critic_terms::run(&args.into()),
    }
}
