//! `cargo xtask tune STUDY --config FILE`: a hyperparameter search over a study's agent, as the
//! paper's searches were run (TPE after random start-up trials; a trial = the agent trained
//! `runs` times from scratch and scored by the study's metric).
//!
//! The config is a study config with a `[tune]` table (or a `[tune]` table alone whose `base`
//! names the study config); `[tune.params]` names each hyperparameter by the config key it sets.
//! The search lives in its folder: `journal.jsonl` ([`journal`]) holds every trial event, so
//! any number of workers (processes, Slurm tasks) run one search together and a stopped search
//! resumes; each worker writes the report (`report.rs`) when it runs out of trials.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use serde::Deserialize;

pub mod journal;
pub mod objective;
mod report;
pub mod settings;
pub mod space;
mod validation;

use crate::stats::{mean_and_stderr, median};
use journal::{Event, Journal, Status, Trial};
use objective::Objective;
pub use objective::TrialPlan;
pub use settings::{Pruning, TuneConfig};
use space::{Observation, Param, Point};

/// A search config file: `[tune]` and the study config's tables (none with `base`).
#[derive(Deserialize)]
struct TuneFile {
    tune: TuneConfig,
    #[serde(flatten)]
    rest: toml::Table,
}

/// A search ready to run: its study, its settings, the base config and the objective.
pub struct Search {
    study: String,
    tune: TuneConfig,
    base: toml::Table,
    objective: Box<dyn Objective>,
}

/// The most trials and runs a search takes (more is a typo).
const MAX_TRIALS: usize = 1_000_000;

impl Search {
    /// Reads a search config: a study config with `[tune]`, or `[tune]` with `base`; checks
    /// the space against the study (every parameter at both ends of its range) before anything
    /// runs.
    pub fn load(study: &str, path: &Path, threads: Option<usize>) -> anyhow::Result<Search> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Search::parse(study, &text, dir, threads).with_context(|| format!("{}", path.display()))
    }

    /// [`Search::load`] of a config's text, `base` relative to `dir`.
    pub fn parse(
        study: &str,
        text: &str,
        dir: &Path,
        threads: Option<usize>,
    ) -> anyhow::Result<Search> {
        // Read in one pass, so that an error in `[tune]` shows its line.
        let TuneFile { tune, rest: table } = toml::from_str(text)?;
        let base = match &tune.base {
            None => table,
            Some(base) => {
                if let Some(key) = table.keys().next() {
                    bail!(
                        "[tune] names base = {base:?}, so the file holds nothing else (found {key})"
                    );
                }
                let base_path = dir.join(base);
                let text = std::fs::read_to_string(&base_path)
                    .with_context(|| format!("reading {} ([tune] base)", base_path.display()))?;
                toml::from_str(&text).with_context(|| format!("{}", base_path.display()))?
            }
        };
        let plan = TrialPlan {
            algorithm: tune.algorithm.clone(),
            budgets: tune.budgets.clone(),
            runs: tune.runs,
            tune: tune.clone(),
            threads,
        };
        let search = Search {
            study: study.to_owned(),
            objective: crate::experiment::objective(study, plan)?,
            tune,
            base,
        };
        search.check()?;
        Ok(search)
    }

    /// Checks the settings and the space against the study.
    fn check(&self) -> anyhow::Result<()> {
        let t = &self.tune;
        if t.params.is_empty() {
            bail!("[tune.params] is empty: name at least one parameter");
        }
        if t.budgets.is_empty() || t.budgets.contains(&0) {
            bail!(
                "[tune] budgets = {:?}: needs budgets of at least 1",
                t.budgets
            );
        }
        for (key, value) in [("runs", t.runs), ("trials", t.trials)] {
            if !(1..=MAX_TRIALS).contains(&value) {
                bail!("[tune] {key} = {value}: must be in 1..={MAX_TRIALS}");
            }
        }
        if !(t.trial_timeout_s.is_finite() && t.trial_timeout_s > 0.0) {
            bail!(
                "[tune] trial_timeout_s = {}: must be positive",
                t.trial_timeout_s
            );
        }
        if let Some(p) = &t.prune
            && !(1..t.runs).contains(&p.after_runs)
        {
            bail!(
                "[tune.prune] after_runs = {}: must be in 1..runs ({})",
                p.after_runs,
                t.runs
            );
        }
        for (name, param) in &t.params {
            param.check(name)?;
            let top = name.split('.').next().unwrap_or_default();
            if self.objective.reserved().iter().any(|k| k == top) {
                bail!(
                    "[tune.params] {name}: {top} is set by the search itself (its keys: {})",
                    self.objective.reserved().join(", ")
                );
            }
        }
        // Every parameter at each end of its range, the others at their base values.
        self.objective
            .check(&self.base)
            .context("the base config as a trial")?;
        for (name, param) in &t.params {
            for (end, value) in param.extremes() {
                let mut point = Point::new();
                point.insert(name.clone(), value.clone());
                self.objective
                    .check(&self.trial_config(&point)?)
                    .with_context(|| format!("[tune.params] {name}: {end} = {value}"))?;
            }
        }
        if t.start_from_config {
            self.base_point()?;
        }
        Ok(())
    }

    /// The base config with a point's values set.
    fn trial_config(&self, point: &Point) -> anyhow::Result<toml::Table> {
        let mut table = self.base.clone();
        for (name, value) in point {
            space::set(&mut table, name, value.clone())?;
        }
        Ok(table)
    }

    /// The base config's own value of every parameter (trial 0 with `start_from_config`).
    fn base_point(&self) -> anyhow::Result<Point> {
        let mut point = Point::new();
        for (name, param) in &self.tune.params {
            let mut parts = name.split('.');
            let first = parts.next().and_then(|p| self.base.get(p));
            let value = parts.fold(first, |v, part| v.and_then(|v| v.get(part)));
            let value = value.cloned().with_context(|| {
                format!(
                    "[tune.params] {name}: the base config sets no value to start from; set it \
                     there or start_from_config = false"
                )
            })?;
            // An integer setting of a float parameter counts as its float.
            let value = match (param, &value) {
                (Param::Uniform { .. } | Param::LogUniform { .. }, toml::Value::Integer(i)) => {
                    toml::Value::Float(*i as f64)
                }
                _ => value,
            };
            if param.coordinate(&value).is_none() {
                bail!(
                    "[tune.params] {name}: the base config's {value} is outside the range; widen \
                     it or start_from_config = false"
                );
            }
            point.insert(name.clone(), value);
        }
        Ok(point)
    }

    /// What the folder stores as the search's config: the base study config and `[tune]`
    /// without `trials` (more trials continue a search) and `base` (resolved).
    fn resolved(&self) -> anyhow::Result<String> {
        let mut tune = self.tune.clone();
        tune.trials = 0;
        tune.base = None;
        let mut table = self.base.clone();
        table.insert("tune".into(), toml::Value::try_from(&tune)?);
        table.insert("study".into(), toml::Value::String(self.study.clone()));
        Ok(toml::to_string(&table)?)
    }

    /// [`Search::resolved`] as a TOML value (the config fuzz tests).
    #[cfg(test)]
    pub fn resolved_value(&self) -> anyhow::Result<toml::Value> {
        Ok(toml::from_str(&self.resolved()?)?)
    }

    /// The loss TPE minimises.
    fn loss(&self, score: f64) -> f64 {
        if self.objective.maximise() {
            -score
        } else {
            score
        }
    }
}

/// What `tune` is asked to do: run (or join) a search, write its report, validate it.
#[derive(Debug, Clone)]
pub struct Request {
    /// The study (`study-a`, `study-b`).
    pub study: String,
    /// The search config: a study config with a `[tune]` table.
    pub config: PathBuf,
    /// Trials in the search (default: `[tune] trials`).
    pub trials: Option<usize>,
    /// The search folder (default `results/` and the config file's name); workers given the
    /// same folder run one search.
    pub out: Option<PathBuf>,
    /// Worker threads of each trial's runs (default: the study config's `threads`).
    pub threads: Option<usize>,
    /// This worker is task I of N of one search (a Slurm array): trials are handed out by the
    /// journal, so the shard only names the worker.
    pub shard: Option<crate::runner::Shard>,
    /// Write the report from the journal and stop (the merge step of a sharded search).
    pub report: bool,
    /// Write into `--out` even if it holds files and no result of this tool.
    pub force: bool,
    /// After the search, score its top K trials and the defaults again on held-out seeds;
    /// `best.toml` is then the best there.
    pub validate: Option<usize>,
    /// Runs per validated trial (default: `[tune] runs`).
    pub validation_runs: Option<usize>,
    /// The study seed of the validation (default: the base config's seed + 1).
    pub validation_seed: Option<u64>,
}

/// Runs `tune`.
pub fn run(args: &Request) -> anyhow::Result<()> {
    let mut search = Search::load(&args.study, &args.config, args.threads)?;
    if let Some(n) = args.trials {
        if !(1..=MAX_TRIALS).contains(&n) {
            bail!("--trials {n}: must be in 1..={MAX_TRIALS}");
        }
        search.tune.trials = n;
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::runner::default_out(&args.config));
    let foreign = if args.force {
        crate::runner::ForeignFiles::Overwrite
    } else {
        crate::runner::ForeignFiles::Refuse
    };
    let worker = worker_name(args.shard);
    let start = Instant::now();
    let done = if args.report {
        if !out.join("journal.jsonl").exists() {
            bail!(
                "--report: {} holds no search (no journal.jsonl)",
                out.display()
            );
        }
        open(&search, &out, foreign)?;
        0
    } else {
        work(&search, &out, foreign, &worker)?
    };
    if let Some(top) = args.validate {
        let runs = args.validation_runs.unwrap_or(search.tune.runs);
        if !(1..=MAX_TRIALS).contains(&runs) {
            bail!("--validation-runs {runs}: must be in 1..={MAX_TRIALS}");
        }
        let base_seed = search.base.get("seed").and_then(toml::Value::as_integer);
        let seed = match (args.validation_seed, base_seed) {
            (Some(s), _) => s,
            (None, Some(s)) => u64::try_from(s).unwrap_or_default().wrapping_add(1),
            (None, None) => {
                bail!("--validate: the base config has no seed; give --validation-seed")
            }
        };
        validation::validate(&search, &out, top, runs, seed)?;
    }
    let summary = report::write(&search, &out)?;
    println!(
        "{summary}\n{worker}: {done} trials run here; search written to {} in {:.0} s",
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `host:pid`, and the shard when one is given.
fn worker_name(shard: Option<crate::runner::Shard>) -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "localhost".into());
    let pid = std::process::id();
    match shard {
        Some(s) => format!("{host}:{pid}:{}", s),
        None => format!("{host}:{pid}"),
    }
}

/// Claims the search folder for this search (under the journal's lock: workers start together).
fn open(
    search: &Search,
    out: &Path,
    foreign: crate::runner::ForeignFiles,
) -> anyhow::Result<Journal> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let journal = Journal::new(out);
    let resolved = search.resolved()?;
    journal.transact(|_| {
        crate::runner::claim_ignoring(out, &resolved, foreign, &["journal.lock"])?;
        Ok((Vec::new(), ()))
    })?;
    Ok(journal)
}

/// Runs trials until the search has all of them; returns how many this worker ran.
pub fn work(
    search: &Search,
    out: &Path,
    foreign: crate::runner::ForeignFiles,
    worker: &str,
) -> anyhow::Result<usize> {
    let journal = open(search, out, foreign)?;
    let mut done = 0;
    while let Some((number, point)) = journal.transact(|events| ask(search, events, worker))? {
        let start = Instant::now();
        let event = with_heartbeat(&journal, search, number, worker, || {
            run_trial(search, &journal, &point)
        });
        let event = match event {
            Ok((scores, pruned)) => {
                let (score, stderr) = mean_and_stderr(&scores);
                eprintln!(
                    "{worker}: trial {number}: {score:.4} +- {stderr:.4}{} in {:.1} s",
                    if pruned { " (pruned)" } else { "" },
                    start.elapsed().as_secs_f64()
                );
                Event::Finished {
                    trial: number,
                    scores,
                    score,
                    stderr,
                    pruned,
                    seconds: start.elapsed().as_secs_f64(),
                    worker: worker.to_owned(),
                    at: journal::now(),
                }
            }
            Err(e) => {
                eprintln!("{worker}: trial {number} failed: {e:#}");
                Event::Failed {
                    trial: number,
                    error: format!("{e:#}"),
                    worker: worker.to_owned(),
                    at: journal::now(),
                }
            }
        };
        journal.append(event)?;
        done += 1;
    }
    Ok(done)
}

/// A trial a worker took: its number and point.
type Asked = (usize, Point);

/// Under the lock: the trial this worker runs next (a silent worker's, or a new one), with the
/// event that records it; `None` when every trial is taken.
fn ask(
    search: &Search,
    events: &[Event],
    worker: &str,
) -> anyhow::Result<(Vec<Event>, Option<Asked>)> {
    let trials = journal::replay(events);
    journal::check_numbers(&trials)?;
    let now = journal::now();
    let stale = trials.iter().find(|(_, t)| {
        matches!(t.status, Status::Running { seen } if now - seen > search.tune.trial_timeout_s)
    });
    let (number, point) = match stale {
        Some((&n, t)) => {
            eprintln!("{worker}: trial {n}'s worker is silent; asking it again");
            (n, t.params.clone())
        }
        None if trials.len() >= search.tune.trials => return Ok((Vec::new(), None)),
        None => {
            let n = trials.len();
            let point = if n == 0 && search.tune.start_from_config {
                search.base_point()?
            } else {
                propose(search, n, &trials)?
            };
            (n, point)
        }
    };
    let event = Event::Asked {
        trial: number,
        params: point.clone(),
        worker: worker.to_owned(),
        at: now,
    };
    Ok((vec![event], Some((number, point))))
}

/// TPE's (or the start-up's) point for trial `number`, from the finished trials.
fn propose(
    search: &Search,
    number: usize,
    trials: &BTreeMap<usize, Trial>,
) -> anyhow::Result<Point> {
    let observed: Vec<Observation> = trials
        .values()
        .filter_map(|t| match t.status {
            Status::Finished { score, .. } => Some(Observation {
                point: &t.params,
                loss: search.loss(score),
            }),
            _ => None,
        })
        .collect();
    let t = &search.tune;
    space::propose(&t.params, t.seed, number, t.startup_trials, &observed)
}

/// Runs `f` while a thread tells the journal every quarter timeout that this worker is alive.
fn with_heartbeat<T>(
    journal: &Journal,
    search: &Search,
    trial: usize,
    worker: &str,
    f: impl FnOnce() -> T,
) -> T {
    let period = std::time::Duration::from_secs_f64((search.tune.trial_timeout_s / 4.0).max(0.01));
    let (stop, stopped) = std::sync::mpsc::channel::<()>();
    std::thread::scope(|scope| {
        scope.spawn(move || {
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(period)
            {
                let alive = Event::Alive {
                    trial,
                    worker: worker.to_owned(),
                    at: journal::now(),
                };
                if let Err(e) = journal.append(alive) {
                    eprintln!("{worker}: could not tell the journal trial {trial} is alive: {e:#}");
                }
            }
        });
        let value = f();
        drop(stop);
        value
    })
}

/// A trial's runs, stopped after the first ones by the median rule if it says so: the scores
/// and whether it was pruned.
fn run_trial(
    search: &Search,
    journal: &Journal,
    point: &Point,
) -> anyhow::Result<(Vec<f64>, bool)> {
    let config = search.trial_config(point)?;
    let runs = search.tune.runs;
    let Some(prune) = &search.tune.prune else {
        return Ok((search.objective.scores(&config, 0..runs)?, false));
    };
    let first = prune.after_runs;
    let mut scores = search.objective.scores(&config, 0..first)?;
    let trials = journal.transact(|events| Ok((Vec::new(), journal::replay(events))))?;
    let mut peers: Vec<f64> = trials
        .values()
        .filter_map(|t| match &t.status {
            Status::Finished {
                scores,
                pruned: false,
                ..
            } if scores.len() >= first => Some(search.loss(mean_and_stderr(&scores[..first]).0)),
            _ => None,
        })
        .collect();
    if peers.len() >= prune.min_trials
        && search.loss(mean_and_stderr(&scores).0) > median(&mut peers)
    {
        return Ok((scores, true));
    }
    scores.extend(search.objective.scores(&config, first..runs)?);
    Ok((scores, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A search config over the Slurm check's tiny Study A, with `extra` lines in `[tune]`.
    fn search(dir: &Path, extra: &str, params: &str) -> anyhow::Result<Search> {
        let base =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.ci/slurm/study-a-tiny.toml");
        // The fixture's `[tune]` lines, each replaced by a line of `extra` with its key.
        let given: Vec<&str> = extra.lines().filter(|l| !l.trim().is_empty()).collect();
        let key = |line: &str| line.split('=').next().unwrap_or_default().trim().to_owned();
        let defaults = [
            format!("base = {:?}", base.display().to_string()),
            "algorithm = \"ferl\"".into(),
            "budgets = [3]".into(),
            "runs = 2".into(),
            "trials = 6".into(),
            "startup_trials = 3".into(),
            "seed = 5".into(),
        ];
        let mut lines: Vec<String> = defaults
            .into_iter()
            .filter(|d| !given.iter().any(|g| key(g) == key(d)))
            .collect();
        lines.extend(given.iter().map(|g| g.to_string()));
        let text = format!("[tune]\n{}\n[tune.params]\n{params}\n", lines.join("\n"));
        std::fs::create_dir_all(dir)?;
        let path = dir.join("search.toml");
        std::fs::write(&path, text)?;
        Search::load("study-a", &path, Some(1))
    }

    const PARAMS: &str = "\"ferl.lr_start\" = { type = \"log-uniform\", low = 1e-3, high = 0.3 }\n\
                          \"ferl.batch_size\" = { type = \"int\", low = 2, high = 8 }\n";

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("xtask-tune-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// Every trial's (number, point, score bits) from a search folder's journal.
    fn results(out: &Path) -> Vec<(usize, Point, u64)> {
        let events = Journal::new(out).read().unwrap();
        journal::replay(&events)
            .into_iter()
            .map(|(n, t)| match t.status {
                Status::Finished { score, .. } => (n, t.params, score.to_bits()),
                other => panic!("trial {n} is {other:?}"),
            })
            .collect()
    }

    fn refuse() -> crate::runner::ForeignFiles {
        crate::runner::ForeignFiles::Refuse
    }

    #[test]
    fn one_workers_search_repeats_exactly_and_a_stopped_one_resumes_where_it_stopped() {
        let dir = temp("repeat");
        let mut s = search(&dir, "", PARAMS).unwrap();
        assert_eq!(work(&s, &dir.join("a"), refuse(), "w").unwrap(), 6);
        s.tune.trials = 4;
        assert_eq!(work(&s, &dir.join("b"), refuse(), "w").unwrap(), 4);
        s.tune.trials = 6;
        assert_eq!(work(&s, &dir.join("b"), refuse(), "w").unwrap(), 2);
        let (a, b) = (results(&dir.join("a")), results(&dir.join("b")));
        assert_eq!(a.len(), 6);
        assert_eq!(a, b);
        // Trial 0 is the base config's values; the others differ from it.
        assert_eq!(a[0].1["ferl.lr_start"].as_float(), Some(0.04778));
        assert_eq!(a[0].1["ferl.batch_size"].as_integer(), Some(4));
        assert!(a[1..].iter().all(|t| t.1 != a[0].1));
        // The report names the best trial and writes a config the study loads.
        report::write(&s, &dir.join("a")).unwrap();
        let best: crate::study_a::StudyConfig =
            crate::runner::load_toml(&dir.join("a/best.toml")).unwrap();
        let top = a
            .iter()
            .max_by(|x, y| {
                f64::from_bits(x.2)
                    .total_cmp(&f64::from_bits(y.2))
                    .then(y.0.cmp(&x.0))
            })
            .unwrap();
        assert_eq!(
            Some(best.ferl.batch_size as i64),
            top.1["ferl.batch_size"].as_integer()
        );
        assert_eq!(
            best.training_steps,
            s.base["training_steps"]
                .clone()
                .try_into::<Vec<usize>>()
                .unwrap()
        );
        let summary = std::fs::read_to_string(dir.join("a/summary.md")).unwrap();
        assert!(
            summary.contains(&format!(
                "Best in the search (on its own seeds): trial {}",
                top.0
            )),
            "{summary}"
        );
        // Another search's folder is refused.
        let other = search(&dir.join("other"), "trial_timeout_s = 99", PARAMS).unwrap();
        let err = format!(
            "{:#}",
            work(&other, &dir.join("a"), refuse(), "w").unwrap_err()
        );
        assert!(err.contains("holds the runs of another config"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_killed_workers_trial_is_asked_again_and_no_trial_counts_twice() {
        let dir = temp("killed");
        let s = search(&dir, "trial_timeout_s = 30", PARAMS).unwrap();
        let out = dir.join("out");
        let mut short = search(&dir, "trial_timeout_s = 30", PARAMS).unwrap();
        short.tune.trials = 2;
        work(&short, &out, refuse(), "first").unwrap();
        let journal = Journal::new(&out);
        // A worker took trial 2 a minute ago and died without a word; its line was torn.
        let point = propose(&s, 2, &journal::replay(&journal.read().unwrap())).unwrap();
        journal
            .append(Event::Asked {
                trial: 2,
                params: point.clone(),
                worker: "dead".into(),
                at: journal::now() - 60.0,
            })
            .unwrap();
        let path = out.join("journal.jsonl");
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("{\"event\":\"alive\",\"tri");
        std::fs::write(&path, text).unwrap();
        assert_eq!(work(&s, &out, refuse(), "second").unwrap(), 4);
        let events = journal.read().unwrap();
        let asked = |n: usize| {
            events
                .iter()
                .filter(|e| matches!(e, Event::Asked { trial, .. } if *trial == n))
                .count()
        };
        // The finished trials 0 and 1 never ran again; trial 2 ran again with its point.
        assert_eq!((asked(0), asked(1), asked(2), asked(3)), (1, 1, 2, 1));
        let trials = results(&out);
        assert_eq!(trials.len(), 6);
        assert_eq!(trials[2].1, point);
        // The dead worker answers after all: the first answer stands.
        let late = Event::Finished {
            trial: 2,
            scores: vec![-1.0],
            score: -1.0,
            stderr: 0.0,
            pruned: false,
            seconds: 1.0,
            worker: "dead".into(),
            at: journal::now(),
        };
        journal.append(late).unwrap();
        assert_eq!(results(&out), trials);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn two_workers_share_one_journal_and_run_every_trial_once() {
        let dir = temp("two");
        let s = search(&dir, "", PARAMS).unwrap();
        let out = dir.join("out");
        let counts: Vec<usize> = std::thread::scope(|scope| {
            let workers: Vec<_> = ["w0", "w1"]
                .map(|w| {
                    let (s, out) = (&s, &out);
                    scope.spawn(move || work(s, out, refuse(), w).unwrap())
                })
                .into_iter()
                .collect();
            workers.into_iter().map(|w| w.join().unwrap()).collect()
        });
        assert_eq!(counts.iter().sum::<usize>(), 6, "{counts:?}");
        let events = Journal::new(&out).read().unwrap();
        let asked = events
            .iter()
            .filter(|e| matches!(e, Event::Asked { .. }))
            .count();
        assert_eq!(asked, 6);
        assert_eq!(results(&out).len(), 6);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_median_rule_stops_trials_worse_than_the_median_after_their_first_runs() {
        let dir = temp("prune");
        // Ten trials: a trial is pruned only when strictly worse than the median, and the tiny
        // study's first trials may all score 0 (under stream contract 2 the first three did).
        let s = search(
            &dir,
            "prune = { after_runs = 1, min_trials = 2 }\ntrials = 10",
            PARAMS,
        )
        .unwrap();
        let out = dir.join("out");
        work(&s, &out, refuse(), "w").unwrap();
        let trials = journal::replay(&Journal::new(&out).read().unwrap());
        // One worker: trial n was judged against the complete trials before it.
        let mut peers: Vec<f64> = Vec::new();
        let mut pruned = 0;
        for (n, t) in &trials {
            let Status::Finished {
                scores, pruned: p, ..
            } = &t.status
            else {
                panic!("trial {n}: {t:?}");
            };
            let mut sorted = peers.clone();
            sorted.sort_by(f64::total_cmp);
            let k = sorted.len();
            let expected = k >= 2 && -scores[0] > (sorted[(k - 1) / 2] + sorted[k / 2]) / 2.0;
            assert_eq!(*p, expected, "trial {n}: {scores:?} against {peers:?}");
            assert_eq!(scores.len(), if *p { 1 } else { 2 });
            if !*p {
                peers.push(-scores[0]);
            }
            pruned += usize::from(*p);
        }
        assert!(pruned >= 1, "no trial was pruned: {trials:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn validation_rescores_the_top_trials_on_held_out_seeds_and_best_toml_follows_it() {
        let dir = temp("validate");
        let s = search(&dir, "", PARAMS).unwrap();
        let out = dir.join("out");
        work(&s, &out, refuse(), "w").unwrap();
        assert_eq!(validation::validate(&s, &out, 2, 3, 99).unwrap(), 3);
        // Done already: nothing runs again, even after a kill tore a last line.
        let path = out.join("validation.jsonl");
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("{\"trial\": 7, \"se");
        std::fs::write(&path, text).unwrap();
        assert_eq!(validation::validate(&s, &out, 2, 3, 99).unwrap(), 0);
        let validated = validation::latest(&out).unwrap();
        assert_eq!(validated.len(), 3);
        assert!(validated.iter().any(|v| v.trial == 0));
        let trials = results(&out);
        for v in &validated {
            // The same point on seed 99 with 3 runs, computed directly.
            let mut config = s.trial_config(&trials[v.trial].1).unwrap();
            config.insert("seed".into(), toml::Value::Integer(99));
            assert_eq!(s.objective.scores(&config, 0..3).unwrap(), v.scores);
        }
        report::write(&s, &out).unwrap();
        let top = validated
            .iter()
            .max_by(|a, b| a.score.total_cmp(&b.score).then(b.trial.cmp(&a.trial)))
            .unwrap();
        let best = std::fs::read_to_string(out.join("best.toml")).unwrap();
        assert!(
            best.starts_with(&format!("# The best trial ({})", top.trial)),
            "{best}"
        );
        assert!(best.contains("held-out seed 99"), "{best}");
        let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
        assert!(
            summary.contains("## Validation on held-out seeds"),
            "{summary}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn every_shipped_search_config_loads() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/tune");
        let mut found = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            // A search config is named after its study: `study-c-pendulum-ddpg` is Study C's.
            let study = crate::experiment::names()
                .into_iter()
                .find(|s| name.starts_with(&format!("{s}-")))
                .unwrap_or_else(|| panic!("{name}: no study's name starts it"));
            Search::load(study, &path, None).unwrap_or_else(|e| panic!("{name}: {e:#}"));
            found += 1;
        }
        assert!(found >= 9, "{found}");
    }

    #[test]
    fn bad_search_configs_are_refused_by_name() {
        let dir = temp("bad");
        for (extra, params, text) in [
            (
                "",
                "\"ferl.lr_strt\" = { type = \"uniform\", low = 0.1, high = 0.2 }",
                "lr_strt",
            ),
            (
                "",
                "\"runs\" = { type = \"int\", low = 1, high = 3 }",
                "runs is set by the search",
            ),
            (
                "",
                "\"seed.x\" = { type = \"int\", low = 1, high = 3 }",
                "its keys: algorithms, capacity, optimality_states, plans, replay, runs, seed, \
                 threads, training_steps, tune)",
            ),
            (
                "",
                "\"ferl.batch_size\" = { type = \"uniform\", low = 2, high = 8 }",
                "ferl.batch_size: low = 2",
            ),
            (
                "",
                "\"ferl.tau\" = { type = \"uniform\", low = 0.5, high = 0.1 }",
                "uniform needs",
            ),
            (
                "",
                "\"ferl.tau\" = { type = \"uniform\", low = 0.5, high = 0.9 }",
                "outside the range",
            ),
            ("", "\"ferl.tau\" = { type = \"gaussian\" }", "gaussian"),
            ("trails = 5", PARAMS, "trails"),
            ("budgets = []", PARAMS, "budgets = []"),
            ("budgets = [3, 0]", PARAMS, "budgets = [3, 0]"),
            ("runs = 0", PARAMS, "runs = 0"),
            ("trial_timeout_s = nan", PARAMS, "trial_timeout_s = NaN"),
            ("prune = { after_runs = 2 }", PARAMS, "after_runs = 2"),
            ("algorithm = \"ferl-nope\"", PARAMS, "ferl-nope"),
            (
                "evaluation_episodes = 50",
                PARAMS,
                "evaluation_episodes is Study B's",
            ),
        ] {
            let err = match search(&dir, extra, params) {
                Ok(_) => panic!("{extra} {params}: accepted"),
                Err(e) => format!("{e:#}"),
            };
            assert!(err.contains(text), "{extra} {params}: {err}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
