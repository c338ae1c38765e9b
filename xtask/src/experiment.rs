//! `cargo xtask experiment NAME`: the paper's studies (being built).

use std::path::Path;

use anyhow::{Context, bail};

use crate::runner::ForeignFiles;

/// How a study runs: its config file, its output folder, and what to do with foreign files
/// there.
type RunStudy = fn(&Path, &Path, ForeignFiles) -> anyhow::Result<()>;

/// The studies of the paper, by the name `cargo xtask experiment NAME` takes: what each is, and
/// how it runs (`None`: being built). Listing and dispatch both read this one table.
const EXPERIMENTS: &[(&str, &str, Option<RunStudy>)] = &[
    (
        "study-a",
        "FERL Q-learning vs DQN on TT24-T4 target steering (paper Figs. 6-7)",
        Some(study_a),
    ),
    (
        "study-b",
        "hybrid actor-critic vs DDPG on the AWAKE electron line (paper Figs. 9-10)",
        Some(study_b),
    ),
];

/// Study A from `config_path` into `out`.
fn study_a(config_path: &Path, out: &Path, foreign: ForeignFiles) -> anyhow::Result<()> {
    run_and_print("study-a", config_path, out, || {
        crate::study_a::run_with(&crate::runner::load_toml(config_path)?, out, foreign).map(drop)
    })
}

/// Study B from `config_path` into `out`.
fn study_b(config_path: &Path, out: &Path, foreign: ForeignFiles) -> anyhow::Result<()> {
    run_and_print("study-b", config_path, out, || {
        crate::study_b::run_with(&crate::runner::load_toml(config_path)?, out, foreign).map(drop)
    })
}

/// Runs a study, naming its config and folder in errors, and prints its summary.
fn run_and_print(
    name: &str,
    config_path: &Path,
    out: &Path,
    run: impl FnOnce() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let start = std::time::Instant::now();
    run().with_context(|| {
        format!(
            "{name} with --config {} --out {}",
            config_path.display(),
            out.display()
        )
    })?;
    let path = out.join("summary.md");
    let summary =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    println!(
        "{summary}\nwritten to {} in {:.0} s",
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Arguments of `experiment`.
#[derive(clap::Args)]
pub struct Args {
    /// The study's name (see `cargo xtask experiments`).
    name: String,
    /// Its config file (default `configs/NAME.toml`).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Output folder (default `results/` and the config file's name); an existing one is
    /// resumed, if it holds the runs of the same resolved config.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// Write into `--out` even if it holds files and no result of this tool (files of the
    /// result's names are overwritten; others are left alone).
    #[arg(long)]
    force: bool,
}

/// Prints the studies.
pub fn list() {
    println!("studies (cargo xtask experiment NAME):");
    for (name, what, _) in EXPERIMENTS {
        println!("  {name:<12} {what}");
    }
    println!(
        "\nother commands: cargo xtask bench-peers (annealer against openjij and dwave-samplers), \
         cargo xtask bench-agents (the agents' workloads end to end)"
    );
}

/// Runs a study.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let Some((_, _, runner)) = EXPERIMENTS.iter().find(|(n, _, _)| *n == args.name) else {
        list();
        bail!("unknown experiment {:?}", args.name);
    };
    let Some(runner) = runner else {
        bail!(
            "experiment {}: not implemented yet (see the open issues)",
            args.name
        );
    };
    let config_path = args
        .config
        .clone()
        .unwrap_or_else(|| format!("configs/{}.toml", args.name).into());
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::study_a::default_out(&config_path));
    let foreign = if args.force {
        ForeignFiles::Overwrite
    } else {
        ForeignFiles::Refuse
    };
    runner(&config_path, &out, foreign)
}
