//! The paper's studies (`cargo xtask experiment NAME`): the table of them, and running,
//! merging and estimating one by name.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::kind::{self, StudyKind};
use crate::runner::{ForeignFiles, Launch, Progress, Shard};
use crate::tune::objective::{KindObjective, Objective, TrialPlan};

/// A study of the paper, by the name `cargo xtask experiment NAME` takes: what it is, how it
/// runs, how its shards are merged, its estimate and its search objective, each the generic
/// function of its [`StudyKind`]. Listing, dispatch, `merge` and `tune` all read
/// [`EXPERIMENTS`].
struct Experiment {
    name: &'static str,
    what: &'static str,
    /// Runs it from a config file into a folder.
    run: fn(&Path, &Path, &Launch) -> anyhow::Result<()>,
    /// Joins its shard folders (the config file, the shards, the result folder).
    merge: fn(&Path, &[PathBuf], &Path, ForeignFiles) -> anyhow::Result<()>,
    /// The QPU time it would use (`--estimate`).
    estimate: fn(&Path) -> anyhow::Result<String>,
    /// What a search of it runs and scores.
    objective: fn(TrialPlan) -> anyhow::Result<Box<dyn Objective>>,
}

impl Experiment {
    /// The row of kind `K`.
    const fn of<K: StudyKind>() -> Experiment {
        Experiment {
            name: K::NAME,
            what: K::WHAT,
            run: run_file::<K>,
            merge: merge_files::<K>,
            estimate: |config| kind::estimate::<K>(&kind::load::<K>(config)?),
            objective: |plan| Ok(Box::new(KindObjective::<K>::new(plan)?)),
        }
    }
}

/// Every study, one line each.
const EXPERIMENTS: &[Experiment] = &[
    Experiment::of::<crate::study_a::Kind>(),
    Experiment::of::<crate::study_b::Kind>(),
    Experiment::of::<crate::study_c::Kind>(),
];

/// Runs a study of kind `K` from its config file into `out`, and prints its summary.
fn run_file<K: StudyKind>(config: &Path, out: &Path, launch: &Launch) -> anyhow::Result<()> {
    run_and_print(K::NAME, config, out, launch.shard, || {
        kind::run_with::<K>(&kind::load::<K>(config)?, out, launch).map(drop)
    })
}

/// Merges the shards of a study of kind `K` into `out`, and prints its summary.
fn merge_files<K: StudyKind>(
    config: &Path,
    shards: &[PathBuf],
    out: &Path,
    foreign: ForeignFiles,
) -> anyhow::Result<()> {
    run_and_print(K::NAME, config, out, None, || {
        kind::merge::<K>(&kind::load::<K>(config)?, shards, out, foreign).map(drop)
    })
}

/// The search objective of the study named `study`.
pub fn objective(study: &str, plan: TrialPlan) -> anyhow::Result<Box<dyn Objective>> {
    let Some(experiment) = EXPERIMENTS.iter().find(|e| e.name == study) else {
        anyhow::bail!(
            "no search is defined for {study:?} ({})",
            names().join(", ")
        );
    };
    (experiment.objective)(plan)
}

/// The studies' names, in the table's order.
pub fn names() -> Vec<&'static str> {
    EXPERIMENTS.iter().map(|e| e.name).collect()
}

/// The study of this name.
fn find(name: &str) -> anyhow::Result<&'static Experiment> {
    EXPERIMENTS.iter().find(|e| e.name == name).ok_or_else(|| {
        list();
        anyhow::anyhow!("unknown experiment {name:?}")
    })
}

/// Runs a study, naming its config and folder in errors, and prints its summary.
fn run_and_print(
    name: &str,
    config_path: &Path,
    out: &Path,
    shard: Option<Shard>,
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
    if let Some(shard) = shard {
        println!(
            "shard {shard} of {name} written to {} in {:.0} s",
            out.display(),
            start.elapsed().as_secs_f64()
        );
        return Ok(());
    }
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

/// What `experiment` is asked to do: run a study (or one shard of it), or estimate its QPU
/// time.
#[derive(Debug, Clone)]
pub struct Request {
    /// The study's name (see [`list`]).
    pub name: String,
    /// Its config file (default `configs/NAME.toml`).
    pub config: Option<PathBuf>,
    /// The result folder (default `results/` and the config file's name); an existing one is
    /// resumed, if it holds the runs of the same resolved config.
    pub out: Option<PathBuf>,
    /// Write into `out` even if it holds files and no result of this tool (files of the
    /// result's names are overwritten; others are left alone).
    pub force: bool,
    /// Run only this shard of the study's jobs, into a folder of its own (default: the
    /// study's with `-shard-I-of-N`); [`merge`] joins the folders.
    pub shard: Option<Shard>,
    /// Print the QPU access time the study would use and stop: nothing is written.
    pub estimate: bool,
    /// Makes the run's progress watcher (the command line's bar); `None`: nobody watches.
    pub progress: Option<fn() -> Box<dyn Progress>>,
}

impl Request {
    /// The study `name` from its default config into its default folder.
    pub fn new(name: &str) -> Self {
        Request {
            name: name.to_owned(),
            config: None,
            out: None,
            force: false,
            shard: None,
            estimate: false,
            progress: None,
        }
    }
}

/// Prints the studies.
pub fn list() {
    println!("studies (cargo xtask experiment NAME):");
    for e in EXPERIMENTS {
        println!("  {:<12} {}", e.name, e.what);
    }
    println!(
        "\nother commands: cargo xtask tune (hyperparameter search), cargo xtask merge (join \
         shards), cargo xtask slurm (job arrays), cargo xtask bench-peers (annealer against \
         openjij and dwave-samplers), cargo xtask bench-agents (the agents' workloads end to end)"
    );
}

/// What to do with foreign files, from `--force`.
fn foreign(force: bool) -> ForeignFiles {
    if force {
        ForeignFiles::Overwrite
    } else {
        ForeignFiles::Refuse
    }
}

/// Runs a study (or one shard of it).
pub fn run(request: &Request) -> anyhow::Result<()> {
    let experiment = find(&request.name)?;
    let config_path = request
        .config
        .clone()
        .unwrap_or_else(|| format!("configs/{}.toml", request.name).into());
    let out = request.out.clone().unwrap_or_else(|| {
        let out = crate::runner::default_out(&config_path);
        match request.shard {
            None => out,
            Some(s) => format!("{}-shard-{}-of-{}", out.display(), s.index, s.count).into(),
        }
    });
    if request.estimate {
        let text = (experiment.estimate)(&config_path).with_context(|| {
            format!(
                "estimating {} with --config {}",
                request.name,
                config_path.display()
            )
        })?;
        println!("{text}");
        return Ok(());
    }
    let launch = Launch {
        foreign: foreign(request.force),
        shard: request.shard,
        progress: request.progress,
    };
    (experiment.run)(&config_path, &out, &launch)
}

/// Joins the shard folders of a sharded study into one result folder `out` (claimed as a
/// study run claims its folder; `force` as in [`Request::force`]).
pub fn merge(shards: &[PathBuf], out: &Path, force: bool) -> anyhow::Result<()> {
    let Some(first) = shards.first() else {
        anyhow::bail!("merge needs at least one shard folder");
    };
    let (name, config) = crate::runner::shard::shard_study(first)?;
    (find(&name)?.merge)(&config, shards, out, foreign(force))
}
