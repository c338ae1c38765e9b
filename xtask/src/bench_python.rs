//! `cargo xtask bench-python`: the Python package's samplers against openjij's and
//! dwave-samplers' through dimod, one thread, whole calls (`crates/python/bench/bench_samplers.py`).
//!
//! It makes (once) a virtual environment under `target/bench-python/` with the peers, installs
//! the package from `crates/python` into it (`pip install`, which builds the extension optimised
//! with maturin; later runs rebuild only what changed) and runs the script there.

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, bail};

use crate::bench_peers::python_env;

/// Arguments of `bench-python`.
#[derive(clap::Args)]
pub struct Args {
    /// The Python interpreter that creates the virtual environment.
    #[arg(long, default_value = "python3")]
    python: String,
    /// Runs of each call (the best is reported).
    #[arg(long, default_value_t = 7)]
    repeats: usize,
    /// A small Chimera problem and three runs: a check that it all works.
    #[arg(long)]
    quick: bool,
}

/// Installs the package beside the peers and runs the benchmark script.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = root.join("target/bench-python");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let python = python_env(
        "bench-python",
        &args.python,
        &dir.join("venv"),
        "import openjij, dwave.samplers, dimod, gymnasium",
        &["openjij", "dwave-samplers", "dimod", "gymnasium"],
    )?;
    eprintln!(
        "bench-python: installing crates/python into {}",
        dir.join("venv").display()
    );
    let status = Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--force-reinstall",
        ])
        .arg(root.join("crates/python"))
        .status()
        .context("running pip")?;
    if !status.success() {
        bail!("pip install crates/python failed with {status}");
    }
    let mut script = Command::new(&python);
    script
        .arg(root.join("crates/python/bench/bench_samplers.py"))
        .args(["--repeats", &args.repeats.to_string()])
        .env("OMP_NUM_THREADS", "1");
    if args.quick {
        script.arg("--quick");
    }
    let status = script.status().context("running the benchmark script")?;
    if !status.success() {
        bail!("the benchmark script failed with {status}");
    }
    Ok(())
}
