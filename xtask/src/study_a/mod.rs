//! Study A: FERL Q-learning against DQN on TT24-T4 target steering (the paper's Fig. 6).
//!
//! For each number of training steps, `runs` agents per algorithm and replay setting are trained
//! from scratch and their optimality measured. Every finished run is appended to
//! `runs.jsonl` at once, so a killed study resumes where it stopped; each run draws from its
//! own stream (the study seed mixed with the run's key), so the numbers do not depend on the
//! number of threads or on the order of the runs.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use beamline_envs::{Env, Terminals, Tt24, Tt24Binary, Tt24Config, Tt24Optics};
use qbm_rl::{DqnAgent, DqnConfig, FerlAgent, FerlConfig, Trainer, agent_rng};
use serde::{Deserialize, Serialize};

mod summary;
mod variants;
pub use crate::source::{SampleSource, SamplerChoice};
use sqa::AnnealParameters;
use summary::summarise;
pub use variants::{FerlSetup, Variant, ferl_setup};

/// The study's configuration (`configs/study-a.toml`; unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// Study seed.
    pub seed: u64,
    /// Agents per algorithm, setting and training length.
    pub runs: usize,
    /// Training lengths (environment steps).
    pub training_steps: Vec<usize>,
    /// States of the optimality grid.
    pub optimality_states: usize,
    /// Worker threads (0: all cores).
    #[serde(default)]
    pub threads: usize,
    /// Algorithms: `ferl`, `dqn`, and `ferl-NAME` for each FERL variant of `[variants]`.
    pub algorithms: Vec<String>,
    /// What the summary calls the `[ferl]` agent (default "FERL").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ferl_label: Option<String>,
    /// FERL variants: overlays of `[ferl]`, `[annealer]` and `[tt24]`, run as `ferl-NAME`.
    #[serde(default)]
    pub variants: BTreeMap<String, Variant>,
    /// What an algorithm runs where it differs from `replay` and `training_steps`.
    #[serde(default)]
    pub plans: BTreeMap<String, PlanOverride>,
    /// Replay settings to run.
    pub replay: Vec<bool>,
    /// `continuous` (the BPM reading) or `binary` (the appendix's 8 bits).
    #[serde(default = "continuous")]
    pub variant: String,
    /// Episode length of the DQN runs (the authors' code: 13; FERL's is `tt24.max_steps`).
    pub dqn_max_steps: usize,
    /// The environment.
    #[serde(default)]
    pub tt24: Tt24Config,
    /// The annealer of the FERL agents.
    pub annealer: AnnealParameters,
    /// Where the FERL agents' samples come from: `sqa` (default: `[annealer]` directly),
    /// `local-sapi` (`[annealer]` behind a local SAPI server) or `dwave` (a QPU).
    #[serde(default)]
    pub sampler: SamplerChoice,
    /// `DWaveSampler` settings for `local-sapi` and `dwave` (default: `[annealer]`'s reads and
    /// replicas, raw answers).
    #[serde(default)]
    pub dwave: Option<dwave_client::DWaveSamplerConfig>,
    /// FERL settings (`replay` is overridden by the study's `replay` list).
    pub ferl: FerlConfig,
    /// DQN settings (without replay: a buffer and batch of 1).
    pub dqn: DqnConfig,
    /// The descriptive-power scan (the paper's Fig. 7), if wanted.
    #[serde(default)]
    pub capacity: Option<CapacityScan>,
}

/// DQN with every layer count and width, with replay, otherwise the `dqn` settings; each
/// network is named `dqn-LxW` in `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapacityScan {
    /// Hidden layer counts.
    pub layers: Vec<usize>,
    /// Widths (every hidden layer of a network has the same width).
    pub widths: Vec<usize>,
}

/// An algorithm's own replay settings and training lengths (`[plans.NAME]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanOverride {
    /// Replay settings (default: the study's `replay`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay: Option<Vec<bool>>,
    /// Training lengths (default: the study's `training_steps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_steps: Option<Vec<usize>>,
    /// Training lengths of the runs with replay (default: `training_steps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay_training_steps: Option<Vec<usize>>,
}

/// What one algorithm of the study runs: its replay settings and training lengths.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plan {
    /// The algorithm's name in `runs.jsonl`.
    pub name: String,
    /// Replay settings.
    pub replay: Vec<bool>,
    /// Training lengths without replay.
    steps: Vec<usize>,
    /// Training lengths with replay.
    replay_steps: Vec<usize>,
}

impl Plan {
    /// The training lengths of the runs with or without replay.
    pub fn steps(&self, replay: bool) -> &[usize] {
        if replay {
            &self.replay_steps
        } else {
            &self.steps
        }
    }
}

/// Every algorithm of the study with what it runs.
fn algorithms(config: &StudyConfig) -> Vec<Plan> {
    let mut list: Vec<Plan> = config
        .algorithms
        .iter()
        .map(|a| {
            let plan = config.plans.get(a);
            let steps = plan
                .and_then(|p| p.training_steps.clone())
                .unwrap_or_else(|| config.training_steps.clone());
            Plan {
                name: a.clone(),
                replay: plan
                    .and_then(|p| p.replay.clone())
                    .unwrap_or_else(|| config.replay.clone()),
                replay_steps: plan
                    .and_then(|p| p.replay_training_steps.clone())
                    .unwrap_or_else(|| steps.clone()),
                steps,
            }
        })
        .collect();
    if let Some(scan) = &config.capacity {
        for &l in &scan.layers {
            for &w in &scan.widths {
                list.push(Plan {
                    name: format!("dqn-{l}x{w}"),
                    replay: vec![true],
                    steps: config.training_steps.clone(),
                    replay_steps: config.training_steps.clone(),
                });
            }
        }
    }
    list
}

/// What the summary calls an algorithm.
fn label(config: &StudyConfig, algorithm: &str) -> String {
    if algorithm == "ferl" {
        return config.ferl_label.clone().unwrap_or_else(|| "FERL".into());
    }
    if let Some(v) = variants::variant_name(algorithm).and_then(|n| config.variants.get(n)) {
        return format!("FERL, {}", v.label);
    }
    if algorithm == "dqn" {
        return "DQN".into();
    }
    algorithm.to_owned()
}

/// Checks every algorithm name and resolves every FERL setup, before anything is written; returns
/// the FERL setups by algorithm name.
fn check(config: &StudyConfig) -> anyhow::Result<HashMap<String, FerlSetup>> {
    for (field, empty) in [
        ("algorithms", config.algorithms.is_empty()),
        ("replay", config.replay.is_empty()),
        ("training_steps", config.training_steps.is_empty()),
    ] {
        if empty {
            bail!("{field} is empty: a study needs at least one");
        }
    }
    for (field, value) in [
        ("runs", config.runs),
        ("optimality_states", config.optimality_states),
        ("dqn_max_steps", config.dqn_max_steps),
    ] {
        if value == 0 {
            bail!("{field} = 0: must be at least 1");
        }
    }
    if config.training_steps.contains(&0) {
        bail!(
            "training_steps = {:?}: every length must be at least 1",
            config.training_steps
        );
    }
    for (name, plan) in &config.plans {
        if !config.algorithms.contains(name) {
            bail!(
                "[plans.{name}] names no algorithm of the study ({:?})",
                config.algorithms
            );
        }
        if plan.replay.as_ref().is_some_and(Vec::is_empty) {
            bail!("[plans.{name}] replay is empty: a plan needs at least one");
        }
        for (field, lengths) in [
            ("training_steps", &plan.training_steps),
            ("replay_training_steps", &plan.replay_training_steps),
        ] {
            if let Some(lengths) = lengths
                && (lengths.is_empty() || lengths.contains(&0))
            {
                bail!("[plans.{name}] {field} = {lengths:?}: needs lengths of at least 1");
            }
        }
    }
    for (name, variant) in &config.variants {
        if variant.label.trim().is_empty() {
            bail!("[variants.{name}] label must not be empty");
        }
    }
    if config.algorithms.iter().any(|a| a == "dqn") || config.capacity.is_some() {
        DqnAgent::new(config.dqn.clone(), 1, 2, &mut agent_rng(0, 0))
            .context("the [dqn] settings")?;
    }
    let mut setups = HashMap::new();
    for a in &config.algorithms {
        match a.as_str() {
            "dqn" => {}
            name if name == "ferl" || variants::variant_name(name).is_some() => {
                let setup = ferl_setup(config, name)?;
                sqa::Annealer::new(setup.annealer.clone())
                    .with_context(|| format!("the annealer of {name}"))?;
                qbm_rl::FerlAgent::new(setup.ferl.clone(), 1, 2, &mut agent_rng(0, 0))
                    .with_context(|| format!("the settings of {name}"))?;
                setups.insert(name.to_owned(), setup);
            }
            other => bail!("unknown algorithm {other:?} (ferl, ferl-NAME or dqn)"),
        }
    }
    Ok(setups)
}

/// A FERL algorithm of a running study: its settings and the started source of its samples.
struct FerlRun {
    setup: FerlSetup,
    source: SampleSource,
}

/// Starts the sample source of every FERL setup (the config's `sampler`, each its annealer).
fn start_ferl(
    config: &StudyConfig,
    setups: HashMap<String, FerlSetup>,
) -> anyhow::Result<HashMap<String, FerlRun>> {
    setups
        .into_iter()
        .map(|(name, setup)| {
            let source =
                SampleSource::start(config.sampler, &setup.annealer, config.dwave.as_ref())
                    .with_context(|| format!("starting the sampler of {name}"))?;
            Ok((name, FerlRun { setup, source }))
        })
        .collect()
}

/// The hidden layers of a `dqn-LxW` name.
fn capacity_layers(name: &str) -> Option<Vec<usize>> {
    let (l, w) = name.strip_prefix("dqn-")?.split_once('x')?;
    Some(vec![w.parse().ok()?; l.parse().ok()?])
}

/// Weights and biases of a DQN with these hidden layers on TT24 (1 input, 2 outputs).
fn dqn_weights(state_dim: usize, layers: &[usize]) -> usize {
    let mut sizes = vec![state_dim];
    sizes.extend(layers);
    sizes.push(2);
    sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
}

fn continuous() -> String {
    "continuous".into()
}

/// One training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// `ferl` or `dqn`.
    pub algorithm: String,
    /// Replay on or off.
    pub replay: bool,
    /// Training steps.
    pub steps: usize,
    /// Run index.
    pub run: usize,
    /// Optimality of the trained agent: the share of states where it takes the fewest steps to
    /// the objective (the paper's metric).
    pub optimality: f64,
    /// The share of states where it takes the return-optimal action of the exactly solved MDP
    /// (its own discount and terminal handling).
    pub return_optimality: f64,
    /// Episodes during training.
    pub episodes: usize,
    /// Sampler calls during training (FERL).
    pub anneals: usize,
    /// Wall time of training and evaluation, s.
    pub seconds: f64,
}

impl RunResult {
    fn key(&self) -> (String, bool, usize, usize) {
        (self.algorithm.clone(), self.replay, self.steps, self.run)
    }
}

/// A run's own seed: the study seed mixed with its key (FNV-1a), so that adding or reordering
/// runs does not change the others.
fn run_seed(seed: u64, key: &(String, bool, usize, usize)) -> u64 {
    let text = format!("{}|{}|{}|{}", key.0, key.1, key.2, key.3);
    text.bytes().fold(seed ^ 0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn environment(
    config: &StudyConfig,
    tt24: &Tt24Config,
    max_steps: usize,
) -> anyhow::Result<Box<dyn Env>> {
    let env = Tt24::new(
        Tt24Optics::paper()?,
        Tt24Config {
            max_steps,
            ..tt24.clone()
        },
    )?;
    Ok(match config.variant.as_str() {
        "continuous" => Box::new(env),
        "binary" => Box::new(Tt24Binary::new(env, 8)?),
        other => bail!("variant must be continuous or binary, got {other:?}"),
    })
}

/// Both metrics over the continuous observation grid (the binary variant sees the bits of
/// it), the policy asked once per state: `(optimality, return optimality)`.
fn optimality(
    config: &StudyConfig,
    tt24: &Tt24Config,
    (discount, terminals): (f64, Terminals),
    mut policy: impl FnMut(&[f64]) -> anyhow::Result<usize>,
) -> anyhow::Result<(f64, f64)> {
    let env = Tt24::new(Tt24Optics::paper()?, tt24.clone())?;
    let binary = Tt24Binary::new(env.clone(), 8)?;
    let is_binary = config.variant == "binary";
    let mut chosen: HashMap<u64, usize> = HashMap::new();
    let mut failure = None;
    let mut act = |s: &[f64]| {
        *chosen.entry(s[0].to_bits()).or_insert_with(|| {
            let answer = if is_binary {
                policy(&binary.encode(s[0]))
            } else {
                policy(s)
            };
            answer.unwrap_or_else(|e| {
                failure.get_or_insert(e);
                0
            })
        })
    };
    let paper = env.optimality(config.optimality_states, &mut act);
    let mdp = env.return_optimality(config.optimality_states, discount, terminals, &mut act);
    match failure {
        Some(e) => Err(e),
        None => Ok((paper, mdp)),
    }
}

fn train_one(
    config: &StudyConfig,
    ferl: &HashMap<String, FerlRun>,
    key: &(String, bool, usize, usize),
) -> anyhow::Result<RunResult> {
    let start = Instant::now();
    let (algorithm, replay, steps, run) = key.clone();
    let mut rng = agent_rng(run_seed(config.seed, key), 0);
    let state_dim = if config.variant == "binary" { 8 } else { 1 };
    let ((optimality, return_optimality), log) = match algorithm.as_str() {
        name if ferl.contains_key(name) => {
            let FerlRun { setup, source } = &ferl[name];
            let sampler = source.sampler()?;
            let sampler = sampler.as_ref();
            let mut env = environment(config, &setup.tt24, setup.tt24.max_steps)?;
            let mut agent = FerlAgent::new(
                FerlConfig {
                    replay,
                    ..setup.ferl.clone()
                },
                state_dim,
                2,
                &mut rng,
            )?;
            let mut trainer = Trainer::new(env.as_mut(), steps).with_sampler(sampler);
            let log = trainer.train(&mut agent, &mut rng, &mut ())?;
            let terminals = if setup.ferl.bootstrap_terminal {
                Terminals::Bootstrapped
            } else {
                Terminals::Honoured
            };
            let mut policy = trainer.policy(&mut agent, &mut rng);
            let metrics = optimality(config, &setup.tt24, (setup.ferl.discount, terminals), |s| {
                Ok(policy.discrete(s)?)
            })?;
            (metrics, log)
        }
        name if name.starts_with("dqn") => {
            let mut dqn = config.dqn.clone();
            if name != "dqn" {
                dqn.layers = capacity_layers(name)
                    .with_context(|| format!("algorithm {name:?} is not dqn-LxW"))?;
            }
            let dqn = if replay {
                dqn
            } else {
                DqnConfig {
                    buffer_size: 1,
                    batch_size: 1,
                    ..dqn
                }
            };
            let mut env = environment(config, &config.tt24, config.dqn_max_steps)?;
            let mut agent = DqnAgent::new(dqn, state_dim, 2, &mut rng)?;
            let log = Trainer::new(env.as_mut(), steps).train(&mut agent, &mut rng, &mut ())?;
            let point = (config.dqn.discount, Terminals::Honoured);
            let metrics = optimality(config, &config.tt24, point, |s| Ok(agent.greedy_action(s)))?;
            (metrics, log)
        }
        other => bail!("unknown algorithm {other:?} (ferl, ferl-NAME or dqn)"),
    };
    Ok(RunResult {
        algorithm,
        replay,
        steps,
        run,
        optimality,
        return_optimality,
        episodes: log.episodes,
        anneals: log.anneals,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Reads the runs already in `runs.jsonl` (a torn last line from a kill is ignored).
fn finished_runs(path: &Path) -> anyhow::Result<Vec<RunResult>> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(Vec::new());
    };
    Ok(text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect())
}

/// FNV-1a of a resolved config's text: its fingerprint in `config.hash`.
fn fingerprint(text: &str) -> String {
    let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{hash:016x}")
}

/// Takes `out` for the resolved config `resolved`: a new folder gets `config.toml` and
/// `config.hash`; a folder holding the runs of another config is refused, naming both configs'
/// hashes and their first differing line, so that a resume never mixes two configs' runs.
fn claim(out: &Path, resolved: &str) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let stored_path = out.join("config.toml");
    match std::fs::read_to_string(&stored_path) {
        Ok(stored) if stored != resolved => {
            let differs = stored
                .lines()
                .zip(resolved.lines())
                .find(|(a, b)| a != b)
                .map_or_else(
                    || "one is longer".to_owned(),
                    |(a, b)| format!("`{a}` there, `{b}` here"),
                );
            bail!(
                "{} holds the runs of another config (hash {}, this one {}; first difference: \
                 {differs}); resume it with its own config or choose another --out",
                out.display(),
                fingerprint(&stored),
                fingerprint(resolved)
            );
        }
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if std::fs::metadata(out.join("runs.jsonl")).is_ok_and(|m| m.len() > 0) {
                bail!(
                    "{} holds runs.jsonl but no config.toml: its runs cannot be told apart from \
                     another config's; choose another --out",
                    out.display()
                );
            }
        }
        Err(e) => return Err(e).with_context(|| format!("reading {}", stored_path.display())),
    }
    std::fs::write(&stored_path, resolved)
        .with_context(|| format!("writing {}", stored_path.display()))?;
    let hash_path = out.join("config.hash");
    std::fs::write(&hash_path, fingerprint(resolved) + "\n")
        .with_context(|| format!("writing {}", hash_path.display()))
}

/// Appends one finished run to `runs.jsonl` and flushes it.
fn append(file: &Mutex<std::fs::File>, result: &RunResult, path: &Path) -> anyhow::Result<()> {
    let line = serde_json::to_string(result)?;
    let mut f = file
        .lock()
        .map_err(|_| anyhow::anyhow!("{}: a writer panicked", path.display()))?;
    writeln!(f, "{line}")
        .and_then(|()| f.flush())
        .with_context(|| format!("writing {}", path.display()))
}

/// Runs (or resumes) the study into `out`.
pub fn run(config: &StudyConfig, out: &Path) -> anyhow::Result<Vec<RunResult>> {
    let setups = check(config)?;
    claim(out, &toml::to_string(config)?)?;
    let runs_path = out.join("runs.jsonl");
    let mut results = finished_runs(&runs_path)?;
    let done: BTreeSet<_> = results.iter().map(RunResult::key).collect();
    let mut jobs = Vec::new();
    for plan in algorithms(config) {
        for &replay in &plan.replay {
            for &steps in plan.steps(replay) {
                for run in 0..config.runs {
                    let key = (plan.name.clone(), replay, steps, run);
                    if !done.contains(&key) {
                        jobs.push(key);
                    }
                }
            }
        }
    }
    // Longest runs first, so that the threads finish together.
    jobs.sort_by_key(|k| std::cmp::Reverse((k.0.starts_with("ferl") && k.1, k.2)));
    let total = jobs.len();
    eprintln!("study-a: {} runs done before, {total} to go", done.len());
    let file = Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&runs_path)?,
    );
    let ferl = start_ferl(config, setups)?;
    let next = AtomicUsize::new(0);
    let fresh = Mutex::new(Vec::new());
    let failure = Mutex::new(None);
    let threads = match config.threads {
        0 => std::thread::available_parallelism().map_or(1, usize::from),
        t => t,
    };
    // The bar draws on a terminal only; each finished run is also printed above it, so a log
    // file (or CI) keeps a line per run.
    let bar = indicatif::ProgressBar::new(total as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs, {elapsed} elapsed, about {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..threads.min(total.max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= total || failure.lock().is_ok_and(|f| f.is_some()) {
                        break;
                    }
                    let outcome = train_one(config, &ferl, &jobs[i]).and_then(|result| {
                        append(&file, &result, &runs_path)?;
                        Ok(result)
                    });
                    match outcome {
                        Ok(result) => {
                            bar.inc(1);
                            bar.suspend(|| eprintln!(
                                "[{:>4}/{total}] {:>5.0} s  {} replay={} steps={} run={} optimality={:.3} return-optimality={:.3}",
                                i + 1,
                                start.elapsed().as_secs_f64(),
                                result.algorithm,
                                result.replay,
                                result.steps,
                                result.run,
                                result.optimality,
                                result.return_optimality
                            ));
                            if let Ok(mut v) = fresh.lock() {
                                v.push(result);
                            }
                        }
                        Err(e) => {
                            if let Ok(mut f) = failure.lock() {
                                *f = Some(e);
                            }
                        }
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e.context("a study run failed; finished runs are kept in runs.jsonl"));
    }
    results.extend(fresh.into_inner().unwrap_or_default());
    results.sort_by_key(RunResult::key);
    let summary = summarise(config, &results);
    std::fs::write(out.join("summary.md"), summary.markdown(config))?;
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    std::fs::write(
        out.join("optimality.svg"),
        crate::svg::loglog_panels(&summary.panels(config), "training steps", "optimality"),
    )?;
    if let Some(panel) = summary.capacity_panel(config) {
        let svg = crate::svg::loglog_panels(&[panel], "weights", "training steps to 100 %");
        std::fs::write(out.join("capacity.svg"), svg)?;
    }
    Ok(results)
}

/// Loads a config file, naming it in errors.
pub fn load(path: &Path) -> anyhow::Result<StudyConfig> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("{}", path.display()))
}

/// The default output folder of a study run from `config`: `results/` and the config file's
/// name without `.toml` (`configs/study-a-sqa.toml` writes `results/study-a-sqa/`).
pub fn default_out(config: &Path) -> PathBuf {
    let stem = config
        .file_stem()
        .map_or_else(|| "study".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("results").join(stem)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sqa::Annealer;

    fn tiny() -> StudyConfig {
        let mut config =
            load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/study-a.toml"))
                .unwrap();
        config.runs = 2;
        config.training_steps = vec![3, 6];
        config.optimality_states = 20;
        config.threads = 2;
        config.ferl.batch_size = 4;
        config.annealer.steps = 30;
        // ferl and dqn as the study's lists say; each variant with replay at 3 steps.
        config.plans.clear();
        for name in config.variants.keys() {
            let plan = PlanOverride {
                replay: Some(vec![true]),
                training_steps: Some(vec![3]),
                replay_training_steps: None,
            };
            config.plans.insert(format!("ferl-{name}"), plan);
        }
        config
    }

    #[test]
    fn a_tiny_study_writes_its_files_and_resumes() {
        let out = std::env::temp_dir().join(format!("qbm-rl-study-a-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let config = tiny();
        let mut config = config;
        config.capacity = Some(CapacityScan {
            layers: vec![1],
            widths: vec![4],
        });
        let first = run(&config, &out).unwrap();
        // ferl and dqn with and without replay, and dqn-1x4 with replay; 2 lengths, 2 runs; the
        // two FERL variants with replay at 3 steps, 2 runs.
        assert_eq!(config.variants.len(), 2);
        assert_eq!(first.len(), (2 * 2 + 1) * 2 * 2 + 2 * 2);
        let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
        assert!(
            summary.contains("| ours: FERL, paper-code mode (the authors' code), with replay |")
        );
        assert!(summary.contains("| the authors' code, re-run: FERL, with replay"));
        // The paper's number beside each of its agents and replay settings.
        for (agent, steps) in [
            ("FERL, with replay", "10"),
            ("FERL, without replay", "~100 (10x replay gain)"),
            ("DQN, with replay", "380"),
            ("DQN, without replay", "~150000 (400x replay gain)"),
        ] {
            let row = format!("| paper: {agent} | - | {steps} |");
            assert!(summary.contains(&row), "{row}\n{summary}");
        }
        assert!(summary.contains("## Return optimality"));
        assert!(out.join("capacity.svg").exists());
        assert!(
            std::fs::read_to_string(out.join("summary.md"))
                .unwrap()
                .contains("| DQN 1 x 4 | 18 |")
        );
        for file in [
            "config.toml",
            "runs.jsonl",
            "summary.md",
            "summary.json",
            "optimality.svg",
        ] {
            assert!(out.join(file).exists(), "{file}");
        }
        let resolved: StudyConfig =
            toml::from_str(&std::fs::read_to_string(out.join("config.toml")).unwrap()).unwrap();
        assert_eq!(resolved, config);
        assert!(
            std::fs::read_to_string(out.join("summary.md"))
                .unwrap()
                .contains("| ferl | true |")
        );
        assert!(
            std::fs::read_to_string(out.join("optimality.svg"))
                .unwrap()
                .starts_with("<svg")
        );
        // Resume: drop half the lines and a torn one; the rerun redoes exactly those, with the
        // same numbers.
        let lines: Vec<String> = std::fs::read_to_string(out.join("runs.jsonl"))
            .unwrap()
            .lines()
            .map(str::to_owned)
            .collect();
        let kept = lines[..8].join("\n") + "\n{\"algorithm\": \"fe";
        std::fs::write(out.join("runs.jsonl"), kept).unwrap();
        let second = run(&config, &out).unwrap();
        assert_eq!(second.len(), first.len());
        for (a, b) in first.iter().zip(&second) {
            assert_eq!(
                (a.key(), a.optimality, a.episodes),
                (b.key(), b.optimality, b.episodes)
            );
        }
        // One thread gives the same numbers.
        let out1 = out.join("one-thread");
        let single = run(
            &StudyConfig {
                threads: 1,
                ..config
            },
            &out1,
        )
        .unwrap();
        for (a, b) in first.iter().zip(&single) {
            assert_eq!((a.key(), a.optimality), (b.key(), b.optimality));
        }
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn a_resume_with_another_config_is_refused_and_write_errors_fail_the_run() {
        let out = std::env::temp_dir().join(format!("qbm-rl-study-a-claim-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let mut config = tiny();
        config.algorithms = vec!["dqn".into()];
        config.plans.clear();
        config.replay = vec![true];
        config.training_steps = vec![3];
        config.runs = 1;
        run(&config, &out).unwrap();
        let lines = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
        let other = StudyConfig {
            runs: 2,
            ..config.clone()
        };
        let err = format!("{:#}", run(&other, &out).unwrap_err());
        assert!(!err.contains("  "), "{err}");
        assert!(
            err.contains("another config") && err.contains("`runs = 1` there, `runs = 2` here"),
            "{err}"
        );
        // Nothing of the earlier runs was touched; the same config still resumes.
        assert_eq!(
            std::fs::read_to_string(out.join("runs.jsonl")).unwrap(),
            lines
        );
        assert_eq!(run(&config, &out).unwrap().len(), 1);
        // A full disk: appending a run is an error naming the file (the workers stop the study
        // on it, keeping what was written).
        let result = run(&config, &out).unwrap().remove(0);
        let disk = std::fs::OpenOptions::new()
            .append(true)
            .open("/dev/full")
            .unwrap();
        let err = append(&Mutex::new(disk), &result, &out.join("runs.jsonl")).unwrap_err();
        let err = format!("{err:#}");
        assert!(err.contains("runs.jsonl") && err.contains("space"), "{err}");
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn the_default_folder_is_named_after_the_config_file() {
        assert_eq!(
            default_out(Path::new("configs/study-a-sqa.toml")),
            PathBuf::from("results/study-a-sqa")
        );
    }

    #[test]
    fn the_local_sapi_code_path_gives_the_sqa_numbers() {
        // The same FERL runs with samples from the annealer directly and through SAPI (the
        // local server, DWaveSampler, qp encoding, polling, unembedding): identical results.
        let mut config = tiny();
        config.algorithms = vec!["ferl".into()];
        config.plans.clear();
        config.replay = vec![true];
        config.training_steps = vec![4];
        config.runs = 1;
        let key = ("ferl".to_string(), true, 4, 0);
        let start = |sampler| {
            let config = StudyConfig {
                sampler,
                ..config.clone()
            };
            start_ferl(&config, check(&config).unwrap()).unwrap()
        };
        let a = train_one(&config, &start(SamplerChoice::Sqa), &key).unwrap();
        let b = train_one(&config, &start(SamplerChoice::LocalSapi), &key).unwrap();
        assert_eq!(
            (a.optimality, a.episodes, a.anneals),
            (b.optimality, b.episodes, b.anneals)
        );
        assert!(a.anneals > 0);
        // One line of config switches a study over.
        let text = std::fs::read_to_string(
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/study-a.toml"),
        )
        .unwrap();
        assert_eq!(text.matches("sampler = \"sqa\"").count(), 1);
        let switched = text.replace("sampler = \"sqa\"", "sampler = \"local-sapi\"");
        let with_line: StudyConfig = toml::from_str(&switched).unwrap();
        assert_eq!(with_line.sampler, SamplerChoice::LocalSapi);
    }

    #[test]
    fn every_study_a_config_loads() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs");
        let mut loaded = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with("study-a") && name.ends_with(".toml") {
                let config = load(&path).unwrap();
                Annealer::new(config.annealer.clone()).unwrap();
                loaded += 1;
            }
        }
        assert!(loaded >= 3, "{loaded}");
    }

    #[test]
    fn bad_configs_are_rejected_by_name() {
        let text = std::fs::read_to_string(
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/study-a.toml"),
        )
        .unwrap();
        let err = toml::from_str::<StudyConfig>(&format!("{text}\nrunz = 3\n")).unwrap_err();
        assert!(err.to_string().contains("runz"), "{err}");
        // A variant's unknown key, a bad value in it, and an algorithm naming no variant: each
        // refused by name before anything is written.
        let out = std::env::temp_dir().join(format!("qbm-rl-bad-variant-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let bad = |edit: &dyn Fn(&mut StudyConfig)| {
            let mut config: StudyConfig = toml::from_str(&text).unwrap();
            edit(&mut config);
            let err = format!("{:#}", run(&config, &out).unwrap_err());
            assert!(!out.exists(), "{err}");
            err
        };
        let err = bad(&|c| {
            let v = c.variants.get_mut("honest").unwrap();
            v.ferl
                .insert("bootstrap_terminals".into(), toml::Value::Boolean(false));
        });
        assert!(
            err.contains("[variants.honest] ferl") && err.contains("bootstrap_terminals"),
            "{err}"
        );
        let err = bad(&|c| {
            let v = c.variants.get_mut("honest").unwrap();
            v.ferl.insert("tau".into(), toml::Value::Float(1.5));
        });
        assert!(err.contains("ferl-honest") && err.contains("tau"), "{err}");
        let err = bad(&|c| c.algorithms.push("ferl-missing".into()));
        assert!(err.contains("\"missing\""), "{err}");
        // An empty study, or one that would score nothing, is an error, not a summary.
        assert!(bad(&|c| c.runs = 0).contains("runs = 0"));
        assert!(bad(&|c| c.optimality_states = 0).contains("optimality_states = 0"));
        assert!(bad(&|c| c.training_steps.clear()).contains("training_steps is empty"));
        assert!(bad(&|c| c.algorithms.clear()).contains("algorithms is empty"));
        assert!(bad(&|c| c.dqn_max_steps = 0).contains("dqn_max_steps = 0"));
        let err = bad(&|c| c.ferl.clip = f64::NAN);
        assert!(err.contains("clip"), "{err}");
        let err = bad(&|c| {
            let plan = c.plans.get_mut("ferl").unwrap();
            plan.replay_training_steps = Some(vec![3, 0]);
        });
        assert!(
            err.contains("[plans.ferl] replay_training_steps = [3, 0]"),
            "{err}"
        );
        let err = bad(&|c| c.plans.get_mut("ferl-honest").unwrap().training_steps = Some(vec![]));
        assert!(
            err.contains("[plans.ferl-honest] training_steps = []"),
            "{err}"
        );
        let err = bad(&|c| c.dqn.lr = f64::NAN);
        assert!(err.contains("[dqn]") && err.contains("lr"), "{err}");
    }
}
