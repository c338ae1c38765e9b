//! `cargo xtask bench-peers`: the annealer against the samplers people use today, in one run,
//! one thread each, on the same random Chimera problems.
//!
//! Peers: openjij's `SQASampler` (with a sparse model, its fast path) for simulated quantum
//! annealing and dwave-samplers' `SimulatedAnnealingSampler` (all reads in one native call) for
//! simulated annealing. Each configuration is timed at several sweep counts; the slope of time
//! against spin updates is the marginal cost per update (what the kernel costs), the intercept
//! the fixed cost per call. At the paper's sizes the whole call is reported too.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use benches::{bench_parameters, random_chimera_problem};
use ising_model::Ising;
use sqa::{AnnealParameters, Annealer};

const PEERS_SCRIPT: &str = include_str!("bench_peers.py");

/// How the peers run: the arguments `bench-peers` and `bench-agents` share.
#[derive(clap::Args)]
pub struct PeerArgs {
    /// The Python interpreter that creates the peers' virtual environment.
    #[arg(long, default_value = "python3")]
    python: String,
    /// Only time this crate (no Python needed).
    #[arg(long)]
    no_peers: bool,
}

impl PeerArgs {
    /// The peers' timings of `cases` (`sampler`: this crate's mode), in the virtual environment
    /// under `target/bench-peers/`; none with `--no-peers`, or (the reason on stderr, as
    /// `command`) where Python or the packages fail.
    pub(crate) fn time(
        &self,
        command: &str,
        cases: &[Case],
        problems: &[(String, Ising)],
    ) -> anyhow::Result<Vec<Case>> {
        if self.no_peers {
            return Ok(Vec::new());
        }
        let dir: PathBuf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-peers");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(match time_peers(&self.python, &dir, cases, problems) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{command}: peers skipped ({e:#}); showing this crate alone");
                Vec::new()
            }
        })
    }
}

/// Arguments of `bench-peers`.
#[derive(clap::Args)]
pub struct Args {
    /// Fewer sweep counts and repetitions (a quick look, not a measurement).
    #[arg(long)]
    quick: bool,
    #[command(flatten)]
    peers: PeerArgs,
    /// The annealer's arithmetic: f64 (the default) or f32.
    #[arg(long, default_value = "f64", value_parser = ["f64", "f32"])]
    precision: String,
}

impl Args {
    fn precision(&self) -> sqa::Precision {
        if self.precision == "f32" {
            sqa::Precision::F32
        } else {
            sqa::Precision::F64
        }
    }
}

/// One timing to take: a sampler on a problem with a number of reads and sweeps.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Case {
    pub(crate) problem: String,
    pub(crate) sampler: String,
    pub(crate) replicas: usize,
    pub(crate) reads: usize,
    pub(crate) sweeps: usize,
    pub(crate) repeats: usize,
    #[serde(default)]
    pub(crate) seconds: f64,
}

impl Case {
    fn updates(&self, spins: usize) -> f64 {
        (self.reads * self.sweeps * self.replicas * spins) as f64
    }
}

/// The problems: random Chimera `m x m x 4`, h and J uniform in [-1, 1].
fn problems() -> anyhow::Result<Vec<(String, Ising)>> {
    [(1, 2), (4, 4), (16, 16)]
        .into_iter()
        .map(|(m, n)| {
            Ok((
                format!("chimera_{m}x{n}x4"),
                random_chimera_problem(m, n, 2026)?,
            ))
        })
        .collect()
}

/// Throughput cases (100 reads, several sweep counts) and the paper's whole calls.
fn cases(quick: bool) -> Vec<Case> {
    let repeats = if quick { 1 } else { 3 };
    let mut cases = Vec::new();
    for (problem, sweeps) in [
        (
            "chimera_4x4x4",
            if quick {
                vec![10, 100]
            } else {
                vec![10, 100, 1000]
            },
        ),
        (
            "chimera_16x16x4",
            if quick {
                vec![10, 50]
            } else {
                vec![10, 100, 300]
            },
        ),
    ] {
        for (sampler, replicas) in [("sqa", 5), ("sa", 1)] {
            for &s in &sweeps {
                cases.push(Case {
                    problem: problem.into(),
                    sampler: sampler.into(),
                    replicas,
                    reads: 100,
                    sweeps: s,
                    repeats,
                    seconds: 0.0,
                });
            }
        }
    }
    // The paper's calls: 16 and 128 qubits, 16 reads, 100 steps.
    for problem in ["chimera_1x2x4", "chimera_4x4x4"] {
        for (sampler, replicas) in [("sqa", 5), ("sa", 1)] {
            cases.push(Case {
                problem: problem.into(),
                sampler: format!("{sampler}-call"),
                replicas,
                reads: 16,
                sweeps: 100,
                repeats: if quick { 3 } else { 20 },
                seconds: 0.0,
            });
        }
    }
    cases
}

fn peer_name(ours: &str) -> &'static str {
    if ours.starts_with("sqa") {
        "openjij-sqa"
    } else {
        "dwave-sa"
    }
}

/// Times this crate on every case, in this process, one thread.
fn time_ours(
    cases: &[Case],
    problems: &[(String, Ising)],
    precision: sqa::Precision,
) -> anyhow::Result<Vec<Case>> {
    let mut out = Vec::new();
    for case in cases {
        let ising = &problems
            .iter()
            .find(|(n, _)| *n == case.problem)
            .context("problem")?
            .1;
        let params = AnnealParameters {
            precision,
            ..bench_parameters(case.replicas, case.sweeps, case.reads)
        };
        let annealer = Annealer::new(params)?;
        let mut best = f64::INFINITY;
        for repeat in 0..case.repeats {
            let start = Instant::now();
            std::hint::black_box(annealer.anneal(ising, repeat as u64)?);
            best = best.min(start.elapsed().as_secs_f64());
        }
        out.push(Case {
            seconds: best,
            ..case.clone()
        });
    }
    Ok(out)
}

/// Creates (once) a virtual environment with the peers, runs the script, reads its timings.
/// A case's sampler is this crate's mode (`sqa...` or `sa...`); the answers name the peer.
fn time_peers(
    python: &str,
    dir: &Path,
    cases: &[Case],
    problems: &[(String, Ising)],
) -> anyhow::Result<Vec<Case>> {
    let venv_python = python_env(
        "bench-peers",
        python,
        &dir.join("venv"),
        "import openjij, dwave.samplers",
        &["openjij", "dwave-samplers"],
    )?;
    let problems_json: serde_json::Map<String, serde_json::Value> = problems
        .iter()
        .map(|(name, ising)| Ok((name.clone(), serde_json::to_value(ising)?)))
        .collect::<anyhow::Result<_>>()?;
    let peer_cases: Vec<Case> = cases
        .iter()
        .map(|c| Case {
            sampler: peer_name(&c.sampler).into(),
            ..c.clone()
        })
        .collect();
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write("problems.json", &serde_json::to_string(&problems_json)?)?;
    write("cases.json", &serde_json::to_string(&peer_cases)?)?;
    write("peers.py", PEERS_SCRIPT)?;
    let output = Command::new(&venv_python)
        .arg(dir.join("peers.py"))
        .arg(dir.join("problems.json"))
        .arg(dir.join("cases.json"))
        .env("OMP_NUM_THREADS", "1")
        .output()
        .context("running the peers' script")?;
    if !output.status.success() {
        bail!(
            "peers' script failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let text = String::from_utf8(output.stdout)?;
    text.lines().map(|l| Ok(serde_json::from_str(l)?)).collect()
}

/// The Python of a virtual environment at `venv` holding `packages`: created with `python`
/// and filled by pip the first time `imports` fails there.
pub(crate) fn python_env(
    command: &str,
    python: &str,
    venv: &Path,
    imports: &str,
    packages: &[&str],
) -> anyhow::Result<PathBuf> {
    let venv_python = venv.join("bin/python");
    if !venv_python.exists() {
        eprintln!(
            "{command}: creating {} (pip install {})",
            venv.display(),
            packages.join(" ")
        );
        checked(Command::new(python).args(["-m", "venv"]).arg(venv))?;
    }
    let probe = Command::new(&venv_python).args(["-c", imports]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        checked(
            Command::new(&venv_python)
                .args(["-m", "pip", "install", "--quiet"])
                .args(packages),
        )?;
    }
    Ok(venv_python)
}

fn checked(command: &mut Command) -> anyhow::Result<()> {
    let status = command
        .status()
        .with_context(|| format!("starting {command:?}"))?;
    if !status.success() {
        bail!("{command:?} failed with {status}");
    }
    Ok(())
}

/// Least-squares line `seconds = fixed + per_update * updates` over one configuration's sweeps.
fn fit(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = points.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let slope = sxy / sxx;
    (my - slope * mx, slope)
}

/// The table: per configuration, ns per update and fixed cost for each sampler, and ratios.
fn report(ours: &[Case], peers: &[Case], problems: &[(String, Ising)]) -> String {
    let spins = |p: &str| {
        problems
            .iter()
            .find(|(n, _)| n == p)
            .map_or(0, |(_, i)| i.num_spins())
    };
    let mut text = String::new();
    let _ = writeln!(
        text,
        "marginal cost per spin update (slope over sweep counts), one thread, 100 reads:\n"
    );
    let _ = writeln!(
        text,
        "| problem | mode | this crate ns/update | peer | peer ns/update | speed-up | fixed per call (ours / peer) |"
    );
    let _ = writeln!(text, "|---|---|---:|---|---:|---:|---|");
    for problem in ["chimera_4x4x4", "chimera_16x16x4"] {
        for mode in ["sqa", "sa"] {
            let line = |set: &[Case], sampler: &str| -> Option<(f64, f64)> {
                let pts: Vec<(f64, f64)> = set
                    .iter()
                    .filter(|c| c.problem == problem && c.sampler == sampler)
                    .map(|c| (c.updates(spins(problem)), c.seconds))
                    .collect();
                (pts.len() >= 2).then(|| fit(&pts))
            };
            let Some((our_fixed, our_slope)) = line(ours, mode) else {
                continue;
            };
            let peer = peer_name(mode);
            let (peer_ns, ratio, fixed) = match line(peers, peer) {
                Some((f, s)) => (
                    format!("{:.2}", s * 1e9),
                    format!("{:.1}x", s / our_slope),
                    format!("{:.0} us / {:.0} us", our_fixed * 1e6, f * 1e6),
                ),
                None => (
                    "-".into(),
                    "-".into(),
                    format!("{:.0} us / -", our_fixed * 1e6),
                ),
            };
            let _ = writeln!(
                text,
                "| {problem} | {mode} | {:.2} | {peer} | {peer_ns} | {ratio} | {fixed} |",
                our_slope * 1e9
            );
        }
    }
    let _ = writeln!(
        text,
        "\nwhole call at the paper's sizes (16 reads, 100 steps; best of repeats):\n"
    );
    let _ = writeln!(
        text,
        "| problem | mode | this crate | peer | peer | speed-up |"
    );
    let _ = writeln!(text, "|---|---|---:|---|---:|---:|");
    for c in ours.iter().filter(|c| c.sampler.ends_with("-call")) {
        let peer = peer_name(&c.sampler);
        let theirs = peers
            .iter()
            .find(|p| p.problem == c.problem && p.sampler == peer && p.reads == 16);
        let (peer_us, ratio) = match theirs {
            Some(p) => (
                format!("{:.0} us", p.seconds * 1e6),
                format!("{:.1}x", p.seconds / c.seconds),
            ),
            None => ("-".into(), "-".into()),
        };
        let mode = c.sampler.trim_end_matches("-call");
        let _ = writeln!(
            text,
            "| {} | {mode} | {:.0} us | {peer} | {peer_us} | {ratio} |",
            c.problem,
            c.seconds * 1e6
        );
    }
    text
}

/// Wall time of one anneal with 1 and with 2 threads (best of 5), and their ratio.
fn thread_scaling(
    problems: &[(String, Ising)],
    quick: bool,
    precision: sqa::Precision,
) -> anyhow::Result<String> {
    let ising = &problems
        .iter()
        .find(|(n, _)| n == "chimera_16x16x4")
        .context("problem")?
        .1;
    let mut text = String::from(
        "\nthreads (chimera_16x16x4, 5 replicas, 100 steps, best of 5; threads get whole lane \
         blocks of 16 reads, 8 for a thread's last few in f64, so the speed-up is bounded by \
         how evenly the blocks split):\n\n",
    );
    text.push_str("| reads | 1 thread | 2 threads | speed-up |\n|---:|---:|---:|---:|\n");
    for reads in [16, 100, 256] {
        let mut seconds = [0.0; 2];
        for (slot, threads) in seconds.iter_mut().zip([1, 2]) {
            let mut params = bench_parameters(5, if quick { 20 } else { 100 }, reads);
            params.precision = precision;
            params.threads = threads;
            let annealer = Annealer::new(params)?;
            let mut best = f64::INFINITY;
            for repeat in 0..5 {
                let start = Instant::now();
                std::hint::black_box(annealer.anneal(ising, repeat)?);
                best = best.min(start.elapsed().as_secs_f64());
            }
            *slot = best;
        }
        let _ = writeln!(
            text,
            "| {reads} | {:.1} ms | {:.1} ms | {:.2}x |",
            seconds[0] * 1e3,
            seconds[1] * 1e3,
            seconds[0] / seconds[1]
        );
    }
    Ok(text)
}

/// The kernel this crate's annealers run, as the reports state it.
pub fn kernel_line() -> anyhow::Result<String> {
    let forced = sqa::Kernel::forced_for_process();
    let kernel = forced.unwrap_or_else(sqa::Kernel::best);
    let how = if forced.is_some() {
        "forced by SQA_KERNEL"
    } else {
        "the fastest here; SQA_KERNEL=scalar|baseline|avx2|avx512 forces one"
    };
    Ok(format!("kernel: {kernel} ({how})"))
}

/// Runs the comparison and prints the tables.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let problems = problems()?;
    if cfg!(debug_assertions) {
        eprintln!(
            "bench-peers: a debug build; for numbers to report use `cargo xtask-release bench-peers`"
        );
    }
    let cases = cases(args.quick);
    let ours = time_ours(&cases, &problems, args.precision())?;
    let peers = args.peers.time("bench-peers", &cases, &problems)?;
    print!("{}", report(&ours, &peers, &problems));
    println!(
        "this crate's precision: {}; {}",
        args.precision,
        kernel_line()?
    );
    print!(
        "{}",
        thread_scaling(&problems, args.quick, args.precision())?
    );
    Ok(())
}
