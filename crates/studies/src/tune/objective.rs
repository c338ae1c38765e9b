//! What a trial runs and how it is scored, per study: the study's agent of `[tune] algorithm`
//! trained `runs` times at the `[tune] budgets`, with the study's own per-run seeds (so every
//! trial sees the same seeds: common random numbers, and the best trial's numbers are what
//! `cargo xtask experiment` gives with `best.toml`), each run scored by the study's metric.

use std::ops::Range;

use anyhow::{Context, bail};

use crate::runner::run_in_memory;

/// A study as a search sees it.
pub trait Objective: Sync {
    /// Whether a higher score is better.
    fn maximise(&self) -> bool;
    /// The score in words, for the report.
    fn metric(&self) -> String;
    /// The top-level config keys a trial sets itself, which `[tune.params]` must not name.
    fn reserved(&self) -> &'static [&'static str];
    /// Checks a trial's config as the study would before a run, naming the offending key.
    fn check(&self, config: &toml::Table) -> anyhow::Result<()>;
    /// The scores of runs `runs` (by run index, beyond `[tune] runs` too: a validation) of a
    /// trial's config, in run order.
    fn scores(&self, config: &toml::Table, runs: Range<usize>) -> anyhow::Result<Vec<f64>>;
}

/// The settings every study's objective takes from `[tune]` and the command line.
#[derive(Debug, Clone)]
pub struct TrialPlan {
    /// The algorithm tuned, as the study names it.
    pub algorithm: String,
    /// Budgets (Study A: training steps; Study B: interactions); a run's score is its mean over
    /// them.
    pub budgets: Vec<usize>,
    /// Runs per trial.
    pub runs: usize,
    /// Study A: replay on or off.
    pub replay: bool,
    /// Study B: evaluation episodes per instance (None: the config's).
    pub evaluation_episodes: Option<usize>,
    /// Worker threads of a trial's runs (None: the config's).
    pub threads: Option<usize>,
}

/// The objective of the study named `study`.
pub fn for_study(study: &str, plan: TrialPlan) -> anyhow::Result<Box<dyn Objective>> {
    match study {
        "study-a" => Ok(Box::new(StudyA(plan))),
        "study-b" => Ok(Box::new(StudyB(plan))),
        other => bail!("no search is defined for {other:?} (study-a, study-b)"),
    }
}

/// The mean of each run's scores over the budgets: `per_run[k]` holds run `runs.start + k`'s
/// scores.
fn run_means(per_run: Vec<Vec<f64>>, budgets: usize) -> anyhow::Result<Vec<f64>> {
    per_run
        .into_iter()
        .map(|scores| {
            if scores.len() != budgets {
                bail!("a run has {} scores for {budgets} budgets", scores.len());
            }
            Ok(scores.iter().sum::<f64>() / budgets as f64)
        })
        .collect()
}

/// Runs the jobs of `study` whose run index (`run_of`) is in `runs`, in memory, and gives each
/// run its mean `score` over the budgets.
fn study_scores<S: crate::runner::Study>(
    study: &S,
    runs: &Range<usize>,
    run_of: impl Fn(&S::Key) -> usize,
    score: impl Fn(&S::Outcome) -> (usize, f64),
    budgets: usize,
) -> anyhow::Result<Vec<f64>> {
    let keys: Vec<S::Key> = study
        .jobs()
        .into_iter()
        .filter(|k| runs.contains(&run_of(k)))
        .collect();
    let outcomes = run_in_memory(study, &keys)?;
    run_means(by_run(runs, outcomes.iter().map(score)), budgets)
}

/// Groups `(run, score)` pairs by run into `runs`' order.
fn by_run(runs: &Range<usize>, pairs: impl Iterator<Item = (usize, f64)>) -> Vec<Vec<f64>> {
    let mut per_run = vec![Vec::new(); runs.len()];
    for (run, score) in pairs {
        per_run[run - runs.start].push(score);
    }
    per_run
}

/// Study A: optimality (the paper's metric) of the trained agent, averaged over the budgets
/// (one budget: the optimality there; several: the area under the optimality curve over them,
/// normalised).
struct StudyA(TrialPlan);

impl StudyA {
    fn config(
        &self,
        table: &toml::Table,
        runs: usize,
    ) -> anyhow::Result<crate::study_a::StudyConfig> {
        let mut config: crate::study_a::StudyConfig = toml::Value::Table(table.clone())
            .try_into()
            .context("the study-a config of a trial")?;
        let plan = &self.0;
        config.algorithms = vec![
            toml::Value::String(plan.algorithm.clone())
                .try_into()
                .with_context(|| format!("[tune] algorithm = {:?}", plan.algorithm))?,
        ];
        config.training_steps = plan.budgets.clone();
        config.replay = vec![plan.replay];
        config.plans.clear();
        config.capacity = None;
        config.runs = runs;
        if let Some(t) = plan.threads {
            config.threads = t;
        }
        crate::study_a::validate(&config)?;
        Ok(config)
    }
}

impl Objective for StudyA {
    fn maximise(&self) -> bool {
        true
    }

    fn metric(&self) -> String {
        format!(
            "optimality of {} (replay {}) after {:?} training steps, mean over runs",
            self.0.algorithm, self.0.replay, self.0.budgets
        )
    }

    fn reserved(&self) -> &'static [&'static str] {
        &[
            "seed",
            "runs",
            "training_steps",
            "algorithms",
            "replay",
            "plans",
            "capacity",
            "threads",
            "optimality_states",
            "tune",
        ]
    }

    fn check(&self, table: &toml::Table) -> anyhow::Result<()> {
        self.config(table, self.0.runs).map(drop)
    }

    fn scores(&self, table: &toml::Table, runs: Range<usize>) -> anyhow::Result<Vec<f64>> {
        let config = self.config(table, runs.end.max(1))?;
        let study = crate::study_a::StudyA::new(&config)?;
        let score = |o: &crate::study_a::RunResult| (o.key.run, o.optimality);
        study_scores(&study, &runs, |k| k.run, score, self.0.budgets.len())
    }
}

/// Study B: mean steps to the objective over the evaluation episodes, averaged over the budgets
/// (lower is better).
struct StudyB(TrialPlan);

impl StudyB {
    fn config(
        &self,
        table: &toml::Table,
        runs: usize,
    ) -> anyhow::Result<crate::study_b::StudyConfig> {
        let mut config: crate::study_b::StudyConfig = toml::Value::Table(table.clone())
            .try_into()
            .context("the study-b config of a trial")?;
        let plan = &self.0;
        config.algorithms = vec![
            toml::Value::String(plan.algorithm.clone())
                .try_into()
                .with_context(|| format!("[tune] algorithm = {:?}", plan.algorithm))?,
        ];
        config.interactions = plan.budgets.clone();
        config.real.clear();
        config.runs = runs;
        if let Some(episodes) = plan.evaluation_episodes {
            config.evaluation_episodes = episodes;
        }
        if let Some(t) = plan.threads {
            config.threads = t;
        }
        crate::study_b::validate(&config)?;
        Ok(config)
    }
}

impl Objective for StudyB {
    fn maximise(&self) -> bool {
        false
    }

    fn metric(&self) -> String {
        format!(
            "mean steps to the objective of {} after {:?} interactions, mean over runs",
            self.0.algorithm, self.0.budgets
        )
    }

    fn reserved(&self) -> &'static [&'static str] {
        &[
            "seed",
            "runs",
            "interactions",
            "algorithms",
            "real",
            "threads",
            "evaluation_episodes",
            "tune",
        ]
    }

    fn check(&self, table: &toml::Table) -> anyhow::Result<()> {
        self.config(table, self.0.runs).map(drop)
    }

    fn scores(&self, table: &toml::Table, runs: Range<usize>) -> anyhow::Result<Vec<f64>> {
        let config = self.config(table, runs.end.max(1))?;
        let study = crate::study_b::StudyB::new(&config)?;
        let score = |o: &crate::study_b::RunResult| (o.key.run, o.evaluation.mean_steps);
        study_scores(&study, &runs, |k| k.run, score, self.0.budgets.len())
    }
}
