//! The study runner, once for every study: claim the output folder for one resolved config,
//! skip the jobs `runs.jsonl` already holds, run the rest on a thread pool with per-job seeds,
//! tell the [`RunObserver`]s (the `runs.jsonl` writer, the progress bar) of each finished job,
//! stop at the first error keeping what was written, and have the study write its report.
//!
//! A study says what its jobs are, how one runs and how the whole is reported ([`Study`]);
//! `study_a` is one. Each job draws from its own stream (the study seed mixed with the job's
//! key), so the numbers depend neither on the thread count nor on the order of the jobs.

use std::collections::BTreeSet;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;

pub mod contract;
mod lock;
pub mod shard;
pub use lock::{FolderLock, LOCK_FILE};
use shard::claim_shard;
pub use shard::{Shard, merge};

/// A study: its jobs, how to run one, and how to report them all.
pub trait Study: Sync {
    /// What identifies a job in `runs.jsonl`; its `Display` text seeds the job's stream.
    type Key: Clone + Ord + Send + Sync + std::fmt::Display;
    /// A finished job, one line of `runs.jsonl`.
    type Outcome: Serialize + DeserializeOwned + Send;

    /// The study's name in messages (`study-a`).
    fn name(&self) -> &str;
    /// The study seed.
    fn seed(&self) -> u64;
    /// Worker threads (0: all cores).
    fn threads(&self) -> usize;
    /// The resolved config, as `config.toml` stores it.
    fn resolved_config(&self) -> anyhow::Result<String>;
    /// Every job of the study, in the order to start them (longest first, so that the threads
    /// finish together).
    fn jobs(&self) -> Vec<Self::Key>;
    /// The key of a finished job.
    fn key(outcome: &Self::Outcome) -> Self::Key;
    /// Runs one job with its own `seed`.
    fn run(&self, key: &Self::Key, seed: u64) -> anyhow::Result<Self::Outcome>;
    /// A finished job in one line, for the log.
    fn describe(outcome: &Self::Outcome) -> String;
    /// Writes the study's report (summary, figures) from every finished job, sorted by key.
    fn report(&self, out: &Path, outcomes: &[Self::Outcome]) -> anyhow::Result<()>;
    /// The fields of a finished job's record that measure the machine rather than the result
    /// (wall times): two records of one job that differ only there are the same result.
    fn wall_clock_fields() -> &'static [&'static str] {
        &[]
    }
    /// The QPU access time a finished job reported, s (0: none, as from the built-in annealer).
    fn qpu_seconds(outcome: &Self::Outcome) -> f64 {
        let _ = outcome;
        0.0
    }
    /// The QPU time the study may spend in all, s (`None`: no limit); once the finished jobs
    /// (those of earlier runs included) have spent it, no job is started, and a later run with a
    /// larger budget goes on.
    fn qpu_budget(&self) -> Option<f64> {
        None
    }
}

/// Watches a running study. Called from the worker threads, one call at a time.
pub trait RunObserver<O>: Send {
    /// Before the first job: how many were done before and how many are to go.
    fn started(&mut self, done_before: usize, to_go: usize) {
        let _ = (done_before, to_go);
    }
    /// A job finished (`json`: its line in `runs.jsonl`, `description`: the study's one-line
    /// account of it); an error stops the study.
    fn finished(&mut self, outcome: &O, json: &str, description: &str) -> anyhow::Result<()>;
    /// After the last job, or on the first error.
    fn stopped(&mut self) {}
}

/// Loads a study config, naming the file in errors (unknown keys are the config type's to
/// refuse).
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text)
        .map_err(|e| crate::settings::located(&text, e))
        .with_context(|| format!("{}", path.display()))
}

/// A config's resolved text, its fingerprint's input: its TOML with every table's keys sorted,
/// so that the text follows the config's values only, not how its Rust type orders or nests
/// its fields.
pub fn resolved_text<T: Serialize>(config: &T) -> anyhow::Result<String> {
    Ok(toml::to_string(&toml::Table::try_from(config)?)?)
}

/// `text` in [`resolved_text`]'s form, its comment lines (a study's stamps) after it, in order;
/// `None` if it is no TOML. Two folders' configs are the same config when these agree, however
/// the version that wrote each laid its text out.
fn canonical(text: &str) -> Option<String> {
    let table: toml::Table = toml::from_str(text).ok()?;
    let mut canonical = toml::to_string(&table).ok()?;
    for comment in text.lines().filter(|l| l.trim_start().starts_with('#')) {
        canonical.push_str(comment);
        canonical.push('\n');
    }
    Some(canonical)
}

/// Whether the stored config text `stored` is the resolved config `resolved`, as
/// [`canonical`] compares them.
pub(crate) fn same_config(stored: &str, resolved: &str) -> bool {
    stored == resolved || canonical(stored).is_some_and(|s| Some(s) == canonical(resolved))
}

/// The default output folder of a study (or search) run from `config`: `results/` and the config file's
/// name without `.toml` (`configs/study-a-sqa.toml` writes `results/study-a-sqa/`).
pub fn default_out(config: &Path) -> PathBuf {
    let stem = config
        .file_stem()
        .map_or_else(|| "study".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("results").join(stem)
}

/// Writes a report file, naming it in errors.
pub fn write_report(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// A job's own seed: the study seed mixed with its key's text (FNV-1a), so that adding or
/// reordering jobs does not change the others.
pub fn job_seed(seed: u64, key: &str) -> u64 {
    key.bytes().fold(seed ^ 0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// `run_with` refusing a folder of foreign files, the whole study (the tests' entry).
#[cfg(test)]
pub fn run<S: Study>(study: &S, out: &Path) -> anyhow::Result<Vec<S::Outcome>> {
    run_with(study, out, &Launch::default())
}

/// How a study is launched: what to do with foreign files in its folder, which shard of its
/// jobs this process runs, and who watches its progress.
#[derive(Debug, Clone, Copy, Default)]
pub struct Launch {
    /// A folder of foreign files: refused (default) or written into (`--force`).
    pub foreign: ForeignFiles,
    /// The shard of the jobs to run (`--shard I/N`); `None`: all of them.
    pub shard: Option<Shard>,
    /// Makes the run's progress watcher (the command line's bar); `None`: nobody watches.
    pub progress: Option<fn() -> Box<dyn Progress>>,
}

/// What a study does with an output folder that holds files but no result of this tool.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ForeignFiles {
    /// Refuse it, naming a file found (the default: the user's own files are never touched).
    #[default]
    Refuse,
    /// Write into it all the same, overwriting files of the result's names (`--force`).
    Overwrite,
}

/// Runs (or resumes) `study` into `out` as `launch` says: the whole study, reported, or one
/// shard of its jobs, kept for `merge`; returns every finished job (of the shard), sorted by
/// key.
pub fn run_with<S: Study>(
    study: &S,
    out: &Path,
    launch: &Launch,
) -> anyhow::Result<Vec<S::Outcome>> {
    let keys = distinct_jobs(study)?;
    // Held until this function returns: one writer for the folder's whole run.
    let lock = FolderLock::take(out)?;
    let claimed = study
        .resolved_config()
        .and_then(|resolved| claim(out, &resolved, launch.foreign))
        .and_then(|()| claim_shard(out, study.name(), launch.shard));
    if let Err(refused) = claimed {
        lock.abandon();
        return Err(refused);
    }
    let runs_path = out.join("runs.jsonl");
    cut_torn_tail(&runs_path)?;
    let mut outcomes = finished_once::<S>(&runs_path)?;
    let done: BTreeSet<S::Key> = outcomes.iter().map(S::key).collect();
    let jobs: Vec<S::Key> = keys
        .into_iter()
        .filter(|k| launch.shard.is_none_or(|s| s.holds(&k.to_string())))
        .filter(|k| !done.contains(k))
        .collect();
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&runs_path)
        .with_context(|| format!("opening {}", runs_path.display()))?;
    let mut observers: Vec<Box<dyn RunObserver<S::Outcome>>> = vec![Box::new(JsonLines {
        file,
        path: runs_path,
    })];
    if let Some(watcher) = launch.progress {
        observers.push(Box::new(Watched {
            study: study.name().to_owned(),
            progress: watcher(),
        }));
    }
    for o in &mut observers {
        o.started(done.len(), jobs.len());
    }
    let budget = study
        .qpu_budget()
        .map(|limit| (outcomes.iter().map(S::qpu_seconds).sum::<f64>(), limit));
    let fresh = run_jobs(study, &jobs, &mut observers, budget);
    for o in &mut observers {
        o.stopped();
    }
    // The lock is held until the report is written (dropped when this function returns).
    let _lock = lock;
    let fresh = fresh.context("a study run failed; finished runs are kept in runs.jsonl")?;
    let left = jobs.len() - fresh.len();
    outcomes.extend(fresh);
    outcomes.sort_by_key(S::key);
    if let Some((_, limit)) = budget.filter(|_| left > 0) {
        let spent: f64 = outcomes.iter().map(S::qpu_seconds).sum();
        eprintln!(
            "{}: stopped at the QPU time budget ({spent:.1} of {limit:.1} s spent), {left} runs \
             left and kept for later: raise qpu_time_budget_s (it is not part of the resolved \
             config) and run again to go on",
            study.name()
        );
        return Ok(outcomes);
    }
    match launch.shard {
        None => study.report(out, &outcomes)?,
        Some(shard) => eprintln!(
            "{}: shard {shard} holds its {} runs in {}; join the shards with `cargo xtask merge \
             --out DIR SHARD_DIR...`",
            study.name(),
            outcomes.len(),
            out.display()
        ),
    }
    Ok(outcomes)
}

/// Runs the jobs `keys` of `study` on its threads, writing nothing (a search's trial), and
/// returns their outcomes sorted by key; the first error stops them.
pub fn run_in_memory<S: Study>(study: &S, keys: &[S::Key]) -> anyhow::Result<Vec<S::Outcome>> {
    let mut outcomes = run_jobs(study, keys, &mut [], None)?;
    outcomes.sort_by_key(S::key);
    Ok(outcomes)
}

/// The study's jobs in the order to start them, refused if one is listed twice.
fn distinct_jobs<S: Study>(study: &S) -> anyhow::Result<Vec<S::Key>> {
    let jobs = study.jobs();
    let mut keys = jobs.clone();
    keys.sort();
    if let Some(twice) = keys.windows(2).find(|w| w[0] == w[1]) {
        bail!(
            "{} job {} is listed twice: a list of the config repeats a value",
            study.name(),
            twice[0]
        );
    }
    Ok(jobs)
}

/// Runs `jobs` on the study's threads; every finished one goes to the observers.
/// With `budget` (QPU seconds spent before, the limit), no job starts once the spent time
/// reaches the limit (jobs running then finish).
fn run_jobs<S: Study>(
    study: &S,
    jobs: &[S::Key],
    observers: &mut [Box<dyn RunObserver<S::Outcome>>],
    budget: Option<(f64, f64)>,
) -> anyhow::Result<Vec<S::Outcome>> {
    let threads = match study.threads() {
        0 => std::thread::available_parallelism().map_or(1, usize::from),
        t => t,
    };
    let next = AtomicUsize::new(0);
    let observers = Mutex::new(observers);
    let fresh = Mutex::new(Vec::new());
    let failure = Mutex::new(None);
    let spent = Mutex::new(budget.map_or(0.0, |(before, _)| before));
    let over_budget =
        || budget.is_some_and(|(_, limit)| spent.lock().map_or(true, |s| *s >= limit));
    let stop = || failure.lock().map_or(true, |f| f.is_some()) || over_budget();
    std::thread::scope(|scope| {
        for _ in 0..threads.min(jobs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs.len() || stop() {
                        break;
                    }
                    let key = &jobs[i];
                    let outcome = study
                        .run(key, job_seed(study.seed(), &key.to_string()))
                        .with_context(|| format!("{} job {key}", study.name()))
                        .and_then(|outcome| {
                            let json = serde_json::to_string(&outcome)?;
                            let description = S::describe(&outcome);
                            let mut observers = observers
                                .lock()
                                .map_err(|_| anyhow::anyhow!("an observer panicked"))?;
                            for o in observers.iter_mut() {
                                o.finished(&outcome, &json, &description)?;
                            }
                            Ok(outcome)
                        });
                    match outcome {
                        Ok(outcome) => {
                            if let Ok(mut s) = spent.lock() {
                                *s += S::qpu_seconds(&outcome);
                            }
                            if let Ok(mut v) = fresh.lock() {
                                v.push(outcome);
                            }
                        }
                        Err(e) => {
                            if let Ok(mut f) = failure.lock() {
                                f.get_or_insert(e);
                            }
                        }
                    }
                }
            });
        }
    });
    match failure.into_inner().ok().flatten() {
        Some(e) => Err(e),
        None => Ok(fresh.into_inner().unwrap_or_default()),
    }
}

/// Appends every finished job to `runs.jsonl` and flushes it: a killed study resumes from it.
pub struct JsonLines {
    /// The open file.
    pub file: std::fs::File,
    /// Its path, for errors.
    pub path: std::path::PathBuf,
}

impl<O> RunObserver<O> for JsonLines {
    fn finished(&mut self, _: &O, json: &str, _: &str) -> anyhow::Result<()> {
        // One complete line in one write: a kill leaves whole records or a torn tail that the
        // next resume cuts (`cut_torn_tail`), never a record glued onto the next.
        let line = format!("{json}\n");
        self.file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.flush())
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// Watches a run's progress for a person (the command line's progress bar): the jobs done
/// before and to go, every finished job in one line, the end. It sees no outcome, so one
/// watcher serves every study; the library itself prints nothing while a study runs.
pub trait Progress: Send {
    /// Before the first job of `study`.
    fn started(&mut self, study: &str, done_before: usize, to_go: usize);
    /// A job finished, described in one line.
    fn finished(&mut self, description: &str);
    /// After the last job, or on the first error.
    fn stopped(&mut self) {}
}

/// A run's progress watcher as an observer of its jobs.
struct Watched {
    study: String,
    progress: Box<dyn Progress>,
}

impl<O> RunObserver<O> for Watched {
    fn started(&mut self, done_before: usize, to_go: usize) {
        self.progress.started(&self.study, done_before, to_go);
    }

    fn finished(&mut self, _: &O, _: &str, description: &str) -> anyhow::Result<()> {
        self.progress.finished(description);
        Ok(())
    }

    fn stopped(&mut self) {
        self.progress.stopped();
    }
}

/// Cuts a record torn by a kill (the bytes after the last newline) off `runs.jsonl`, so that
/// appended records start on a line of their own; the torn job runs again.
pub(crate) fn cut_torn_tail(path: &Path) -> anyhow::Result<()> {
    let bytes = match std::fs::read(path) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    if bytes.last().is_none_or(|&b| b == b'\n') {
        return Ok(());
    }
    let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    eprintln!(
        "{}: cutting a torn last record ({} bytes) left by an interrupted run",
        path.display(),
        bytes.len() - keep
    );
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(keep as u64))
        .with_context(|| format!("cutting the torn tail of {}", path.display()))
}

/// The jobs already in `runs.jsonl`, each once: a key found twice with equal records (two runs
/// of one config that wrote the folder together, before it was locked; equal but for the study's
/// [wall-clock fields](Study::wall_clock_fields)) keeps its first record; a key found twice with
/// different results is refused, naming it, since which one is right cannot be told.
pub(crate) fn finished_once<S: Study>(path: &Path) -> anyhow::Result<Vec<S::Outcome>> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let mut by_key: std::collections::BTreeMap<S::Key, (serde_json::Value, S::Outcome)> =
        std::collections::BTreeMap::new();
    // A line that does not parse is ignored, as `finished` does: its job runs again.
    let parsed = text.lines().filter_map(|line| {
        let mut value = serde_json::from_str::<serde_json::Value>(line).ok()?;
        let outcome = serde_json::from_str::<S::Outcome>(line).ok()?;
        if let Some(fields) = value.as_object_mut() {
            for field in S::wall_clock_fields() {
                fields.remove(*field);
            }
        }
        Some((value, outcome))
    });
    for (value, outcome) in parsed {
        let key = S::key(&outcome);
        match by_key.get(&key) {
            Some((kept, _)) if *kept == value => {}
            Some(_) => bail!(
                "{} holds two different records of job {key}: remove the wrong line (or the \
                 folder) and run again",
                path.display()
            ),
            None => {
                by_key.insert(key, (value, outcome));
            }
        }
    }
    Ok(by_key.into_values().map(|(_, outcome)| outcome).collect())
}

/// FNV-1a of a resolved config's text: its fingerprint in `config.hash`.
pub(crate) fn fingerprint(text: &str) -> String {
    let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{hash:016x}")
}

/// Takes `out` for the resolved config `resolved`: a new folder gets `config.toml`,
/// `config.hash` and the annealer's stream contract ([`contract::CONTRACT_FILE`]); a folder
/// holding the runs of another config is refused, naming both configs' hashes and their first
/// differing line, and so is one whose runs were sampled under another stream contract, so
/// that a resume never mixes two configs' runs or two contracts' numbers.
pub fn claim(out: &Path, resolved: &str, foreign: ForeignFiles) -> anyhow::Result<()> {
    claim_ignoring(out, resolved, foreign, &[])
}

/// [`claim`], not counting the files named `own` (the caller's, made before the claim) as
/// foreign.
pub fn claim_ignoring(
    out: &Path,
    resolved: &str,
    foreign: ForeignFiles,
    own: &[&str],
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let stored_path = out.join("config.toml");
    match std::fs::read_to_string(&stored_path) {
        Ok(stored) if !same_config(&stored, resolved) => {
            let (stored_lines, resolved_lines) = (
                canonical(&stored).unwrap_or_else(|| stored.clone()),
                canonical(resolved).unwrap_or_else(|| resolved.to_owned()),
            );
            let differs = stored_lines
                .lines()
                .zip(resolved_lines.lines())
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
        Ok(_) => contract::check(out)?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if std::fs::metadata(out.join("runs.jsonl")).is_ok_and(|m| m.len() > 0) {
                bail!(
                    "{} holds runs.jsonl but no config.toml: its runs cannot be told apart from \
                     another config's; choose another --out",
                    out.display()
                );
            }
            // A folder with files of its own and no result of ours: never write over them.
            let found = std::fs::read_dir(out)
                .with_context(|| format!("reading {}", out.display()))?
                .filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .find(|name| {
                    name != "config.hash"
                        && name != contract::CONTRACT_FILE
                        && name != LOCK_FILE
                        && !own.contains(&name.as_str())
                });
            if let Some(name) = found.filter(|_| foreign == ForeignFiles::Refuse) {
                bail!(
                    "{} is not empty ({name}) and is no result folder of this tool (no \
                     config.toml): choose another --out, or pass --force to write into it",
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
        .with_context(|| format!("writing {}", hash_path.display()))?;
    contract::record(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Squares 0..n; job 3 fails when asked to.
    struct Squares {
        n: u64,
        fail_at: Option<u64>,
    }

    #[derive(Debug, Clone, PartialEq, serde::Deserialize, Serialize)]
    struct Square {
        x: u64,
        square: u64,
        seed: u64,
    }

    impl Study for Squares {
        type Key = u64;
        type Outcome = Square;
        fn name(&self) -> &str {
            "squares"
        }
        fn seed(&self) -> u64 {
            5
        }
        fn threads(&self) -> usize {
            3
        }
        fn resolved_config(&self) -> anyhow::Result<String> {
            Ok(format!("n = {}\n", self.n))
        }
        fn jobs(&self) -> Vec<u64> {
            (0..self.n).rev().collect()
        }
        fn key(o: &Square) -> u64 {
            o.x
        }
        fn run(&self, &x: &u64, seed: u64) -> anyhow::Result<Square> {
            if self.fail_at == Some(x) {
                bail!("asked to fail");
            }
            Ok(Square {
                x,
                square: x * x,
                seed,
            })
        }
        fn describe(o: &Square) -> String {
            format!("{} -> {}", o.x, o.square)
        }
        fn report(&self, out: &Path, outcomes: &[Square]) -> anyhow::Result<()> {
            let text: Vec<String> = outcomes.iter().map(Self::describe).collect();
            Ok(std::fs::write(out.join("report.txt"), text.join("\n"))?)
        }
    }

    #[test]
    fn jobs_run_once_with_their_own_seeds_and_a_failure_keeps_what_was_written() {
        let out = std::env::temp_dir().join(format!("xtask-runner-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let failing = Squares {
            n: 8,
            fail_at: Some(3),
        };
        let err = format!("{:#}", run(&failing, &out).unwrap_err());
        assert!(
            err.contains("squares job 3") && err.contains("asked to fail"),
            "{err}"
        );
        let kept = finished_once::<Squares>(&out.join("runs.jsonl")).unwrap();
        assert!(kept.iter().all(|s| s.x != 3));
        // The resume runs only what is missing; every job's seed is its key's.
        let all = run(
            &Squares {
                n: 8,
                fail_at: None,
            },
            &out,
        )
        .unwrap();
        assert_eq!(
            all.iter().map(|s| s.x).collect::<Vec<_>>(),
            (0..8).collect::<Vec<_>>()
        );
        for s in &all {
            assert_eq!(s.seed, job_seed(5, &s.x.to_string()));
        }
        let lines = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
        assert_eq!(lines.lines().count(), 8);
        assert!(
            std::fs::read_to_string(out.join("report.txt"))
                .unwrap()
                .contains("7 -> 49")
        );
        let err = format!(
            "{:#}",
            run(
                &Squares {
                    n: 9,
                    fail_at: None
                },
                &out
            )
            .unwrap_err()
        );
        assert!(err.contains("`n = 8` there, `n = 9` here"), "{err}");
        let _ = std::fs::remove_dir_all(&out);
        // A folder of the user's own files is never written into.
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("summary.md"), "my notes").unwrap();
        let err = format!(
            "{:#}",
            run(
                &Squares {
                    n: 2,
                    fail_at: None
                },
                &out
            )
            .unwrap_err()
        );
        assert!(err.contains("is not empty (summary.md)"), "{err}");
        assert_eq!(
            std::fs::read_to_string(out.join("summary.md")).unwrap(),
            "my notes"
        );
        assert!(!out.join("config.toml").exists());
        assert!(
            !out.join(LOCK_FILE).exists(),
            "the refused run left its lock file"
        );
        // Unless told to write into it (`--force`): the user's other files stay.
        std::fs::write(out.join("notes.txt"), "keep me").unwrap();
        let squares = Squares {
            n: 2,
            fail_at: None,
        };
        let launch = Launch {
            foreign: ForeignFiles::Overwrite,
            progress: Some(Counted::make),
            ..Launch::default()
        };
        run_with(&squares, &out, &launch).unwrap();
        // The watcher saw the start, both jobs and the end.
        let seen = COUNTED.load(std::sync::atomic::Ordering::Relaxed);
        assert_eq!(seen, 1000 + 2 + 100_000, "started, two finished, stopped");
        assert!(out.join("config.toml").exists() && out.join("report.txt").exists());
        assert_eq!(
            std::fs::read_to_string(out.join("notes.txt")).unwrap(),
            "keep me"
        );
        // From then on it is a result folder of its config: resumed without --force.
        assert_eq!(run(&squares, &out).unwrap().len(), 2);
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn a_resume_into_runs_of_another_stream_contract_is_refused_and_keeps_them() {
        let out =
            std::env::temp_dir().join(format!("xtask-runner-contract-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let study = Squares {
            n: 2,
            fail_at: None,
        };
        run(&study, &out).unwrap();
        let file = out.join(contract::CONTRACT_FILE);
        assert_eq!(
            std::fs::read_to_string(&file).unwrap(),
            format!("{}\n", sqa::STREAM_CONTRACT)
        );
        let runs = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
        // Runs of another contract, and runs from before contracts were recorded (contract 1).
        for stored in [Some("1\n"), None] {
            match stored {
                Some(text) => std::fs::write(&file, text).unwrap(),
                None => std::fs::remove_file(&file).unwrap(),
            }
            let err = format!("{:#}", run(&study, &out).unwrap_err());
            assert!(err.contains("stream contract 1"), "{err}");
            assert_eq!(
                std::fs::read_to_string(out.join("runs.jsonl")).unwrap(),
                runs
            );
        }
        // Marked as this build's contract by hand (where the change touched nothing it uses),
        // it resumes.
        std::fs::write(&file, format!("{}\n", sqa::STREAM_CONTRACT)).unwrap();
        assert_eq!(run(&study, &out).unwrap().len(), 2);
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn a_folder_of_the_same_values_in_another_layout_resumes_and_any_other_is_refused() {
        let out = std::env::temp_dir().join(format!("xtask-runner-layout-{}", std::process::id()));
        let resolved = "a = 1\nb = [2]\n\n[t]\nx = 0.5\n# line stamp 7\n";
        let claim_over = |stored: &str| {
            let _ = std::fs::remove_dir_all(&out);
            std::fs::create_dir_all(&out).unwrap();
            std::fs::write(out.join("config.toml"), stored).unwrap();
            std::fs::write(
                out.join(contract::CONTRACT_FILE),
                format!("{}\n", sqa::STREAM_CONTRACT),
            )
            .unwrap();
            claim(&out, resolved, ForeignFiles::Refuse).map_err(|e| format!("{e:#}"))
        };
        // Written by a version that ordered (or nested and flattened) its fields otherwise:
        // the same config, taken over in this version's text and fingerprint.
        claim_over("b = [2]\na = 1\n[t]\nx = 0.5\n# line stamp 7\n").unwrap();
        assert_eq!(
            std::fs::read_to_string(out.join("config.toml")).unwrap(),
            resolved
        );
        assert_eq!(
            std::fs::read_to_string(out.join("config.hash")).unwrap(),
            fingerprint(resolved) + "\n"
        );
        // Another value, another table, another stamp: refused, the difference named.
        let err = claim_over("b = [2]\na = 2\n[t]\nx = 0.5\n# line stamp 7\n").unwrap_err();
        assert!(
            err.contains("first difference: `a = 2` there, `a = 1` here"),
            "{err}"
        );
        let err = claim_over("a = 1\nb = [2]\n[u]\nx = 0.5\n# line stamp 7\n").unwrap_err();
        assert!(err.contains("holds the runs of another config"), "{err}");
        let err = claim_over("a = 1\nb = [2]\n[t]\nx = 0.5\n# line stamp 8\n").unwrap_err();
        assert!(
            err.contains("`# line stamp 8` there, `# line stamp 7` here"),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn a_record_torn_by_a_kill_is_cut_and_its_job_runs_again() {
        let out = std::env::temp_dir().join(format!("xtask-runner-torn-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let study = Squares {
            n: 4,
            fail_at: None,
        };
        run(&study, &out).unwrap();
        let path = out.join("runs.jsonl");
        let text = std::fs::read_to_string(&path).unwrap();
        // A kill in the middle of the third record's write: two whole lines and half a line.
        let lines: Vec<&str> = text.lines().collect();
        let torn = format!(
            "{}\n{}\n{}",
            lines[0],
            lines[1],
            &lines[2][..lines[2].len() / 2]
        );
        std::fs::write(&path, &torn).unwrap();
        let all = run(&study, &out).unwrap();
        assert_eq!(all.len(), 4);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.ends_with('\n'));
        let parsed: Vec<Square> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
            .collect();
        assert_eq!(parsed.len(), 4, "{text}");
        let mut xs: Vec<u64> = parsed.iter().map(|s| s.x).collect();
        xs.sort_unstable();
        assert_eq!(xs, vec![0, 1, 2, 3]);
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn a_job_recorded_twice_is_kept_once_when_equal_and_refused_when_not() {
        let out = std::env::temp_dir().join(format!("xtask-runner-twice-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let study = Squares {
            n: 3,
            fail_at: None,
        };
        run(&study, &out).unwrap();
        let path = out.join("runs.jsonl");
        let text = std::fs::read_to_string(&path).unwrap();
        // Two runs that wrote the folder together: every record twice.
        std::fs::write(&path, format!("{text}{text}")).unwrap();
        let all = run(&study, &out).unwrap();
        assert_eq!(all.iter().map(|s| s.x).collect::<Vec<_>>(), vec![0, 1, 2]);
        assert!(
            std::fs::read_to_string(out.join("report.txt"))
                .unwrap()
                .lines()
                .count()
                == 3
        );
        // The same key with another result: which one is right cannot be told.
        let first = text.lines().next().unwrap();
        let mut other: serde_json::Value = serde_json::from_str(first).unwrap();
        other["square"] = serde_json::json!(99);
        std::fs::write(&path, format!("{text}{other}\n")).unwrap();
        let err = format!("{:#}", run(&study, &out).unwrap_err());
        let job = other["x"].as_u64().unwrap();
        assert!(
            err.contains(&format!("two different records of job {job}")),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&out);
    }

    /// What the one test's `Counted` watcher saw: 1000 per start, 1 per job, 100000 per stop.
    static COUNTED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

    /// A progress watcher that counts what it is told.
    struct Counted;

    impl Counted {
        fn make() -> Box<dyn Progress> {
            Box::new(Counted)
        }
    }

    impl Progress for Counted {
        fn started(&mut self, study: &str, done_before: usize, to_go: usize) {
            assert_eq!((study, done_before, to_go), ("squares", 0, 2));
            COUNTED.fetch_add(1000, std::sync::atomic::Ordering::Relaxed);
        }
        fn finished(&mut self, description: &str) {
            assert!(description.contains(" -> "), "{description}");
            COUNTED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        fn stopped(&mut self) {
            COUNTED.fetch_add(100_000, std::sync::atomic::Ordering::Relaxed);
        }
    }

    /// Jobs 1, 2, 1: a config list that repeats a value.
    struct Twice;

    impl Study for Twice {
        type Key = u64;
        type Outcome = Square;
        fn name(&self) -> &str {
            "twice"
        }
        fn seed(&self) -> u64 {
            1
        }
        fn threads(&self) -> usize {
            1
        }
        fn resolved_config(&self) -> anyhow::Result<String> {
            Ok(String::new())
        }
        fn jobs(&self) -> Vec<u64> {
            vec![1, 2, 1]
        }
        fn key(o: &Square) -> u64 {
            o.x
        }
        fn run(&self, &x: &u64, seed: u64) -> anyhow::Result<Square> {
            Ok(Square { x, square: x, seed })
        }
        fn describe(_: &Square) -> String {
            String::new()
        }
        fn report(&self, _: &Path, _: &[Square]) -> anyhow::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_job_listed_twice_is_refused_before_anything_is_written() {
        let out = std::env::temp_dir().join(format!("xtask-runner-twice-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let err = format!("{:#}", run(&Twice, &out).unwrap_err());
        assert!(err.contains("twice job 1 is listed twice"), "{err}");
        assert!(!out.exists());
    }
}
