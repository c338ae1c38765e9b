//! What a trial runs and how it is scored: the study's agent of `[tune] algorithm` trained
//! `runs` times at the `[tune] budgets`, with the study's own per-run seeds (so every trial
//! sees the same seeds: common random numbers, and the best trial's numbers are what
//! `cargo xtask experiment` gives with `best.toml`), each run scored by the study's metric.
//! Written once for every [`StudyKind`].

use std::marker::PhantomData;
use std::ops::Range;

use anyhow::bail;

pub use crate::kind::TrialPlan;
use crate::kind::{StudyKind, reserved, trial_config};
use crate::runner::{Study, run_in_memory};

/// A study as a search sees it.
pub trait Objective: Sync {
    /// Whether a higher score is better.
    fn maximise(&self) -> bool;
    /// The score in words, for the report.
    fn metric(&self) -> String;
    /// The top-level config keys a trial sets itself, which `[tune.params]` must not name.
    fn reserved(&self) -> &[String];
    /// Checks a trial's config as the study would before a run, naming the offending key.
    fn check(&self, config: &toml::Table) -> anyhow::Result<()>;
    /// The scores of runs `runs` (by run index, beyond `[tune] runs` too: a validation) of a
    /// trial's config, in run order.
    fn scores(&self, config: &toml::Table, runs: Range<usize>) -> anyhow::Result<Vec<f64>>;
}

/// The objective of a study of kind `K`.
pub struct KindObjective<K> {
    plan: TrialPlan,
    reserved: Vec<String>,
    kind: PhantomData<fn() -> K>,
}

impl<K: StudyKind> KindObjective<K> {
    /// The objective of `plan`, its `[tune]` settings checked against the study.
    pub fn new(plan: TrialPlan) -> anyhow::Result<Self> {
        K::check_tune(&plan.tune)?;
        Ok(KindObjective {
            reserved: reserved::<K>(&plan),
            plan,
            kind: PhantomData,
        })
    }
}

impl<K: StudyKind> Objective for KindObjective<K> {
    fn maximise(&self) -> bool {
        K::MAXIMISE
    }

    fn metric(&self) -> String {
        K::metric(&self.plan)
    }

    fn reserved(&self) -> &[String] {
        &self.reserved
    }

    fn check(&self, table: &toml::Table) -> anyhow::Result<()> {
        trial_config::<K>(table, &self.plan, self.plan.runs).map(drop)
    }

    fn scores(&self, table: &toml::Table, runs: Range<usize>) -> anyhow::Result<Vec<f64>> {
        let config = trial_config::<K>(table, &self.plan, runs.end.max(1))?;
        let study = K::build(&config)?;
        let keys: Vec<K::Key> = study
            .jobs()
            .into_iter()
            .filter(|k| runs.contains(&K::run_of(k)))
            .collect();
        let outcomes = run_in_memory(&study, &keys)?;
        let pairs = outcomes
            .iter()
            .map(|o| (K::run_of(&crate::kind::key_of(&study, o)), K::score(o)));
        run_means(by_run(&runs, pairs), self.plan.budgets.len())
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

/// Groups `(run, score)` pairs by run into `runs`' order.
fn by_run(runs: &Range<usize>, pairs: impl Iterator<Item = (usize, f64)>) -> Vec<Vec<f64>> {
    let mut per_run = vec![Vec::new(); runs.len()];
    for (run, score) in pairs {
        per_run[run - runs.start].push(score);
    }
    per_run
}
