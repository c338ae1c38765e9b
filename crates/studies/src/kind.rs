//! A kind of study: everything the commands need to know of one (its name, its config, how it
//! is built, its runs' usage, what a search trial sets and how it is scored), so that
//! `experiment`, `merge`, `--estimate`, the search objective and the table of studies are each
//! written once, generic over it.
//!
//! A new study is a module with its config (the shared [`StudySettings`] flattened in beside
//! its own fields), an [`crate::runner::Study`] and an `impl StudyKind`, and one line in
//! [`crate::experiment`]'s table.

use std::fmt::Display;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::runner::{ForeignFiles, Launch, Study, load_toml};
use crate::settings::StudySettings;
use crate::tune::settings::TuneConfig;
pub use crate::usage::Usage;

/// The settings of a search that every study's trial takes, from `[tune]` and the command line.
#[derive(Debug, Clone)]
pub struct TrialPlan {
    /// The algorithm tuned, as the study names it.
    pub algorithm: String,
    /// Budgets (Study A: training steps; Study B: interactions); a run's score is its mean over
    /// them.
    pub budgets: Vec<usize>,
    /// Runs of the trial (the search's `[tune] runs`, or a validation's).
    pub runs: usize,
    /// The `[tune]` table, for a study's own settings in it (Study A's `replay`, Study B's
    /// `evaluation_episodes`).
    pub tune: TuneConfig,
    /// Worker threads of a trial's runs (None: the config's).
    pub threads: Option<usize>,
}

/// A kind of study, as the commands see it.
pub trait StudyKind: Send + Sync + 'static {
    /// The name `cargo xtask experiment NAME` takes (`study-a`).
    const NAME: &'static str;
    /// What it is, in one line, for the table of studies.
    const WHAT: &'static str;
    /// Whether a higher search score is better.
    const MAXIMISE: bool;
    /// Config keys that define the search's metric (a trial may not set them either).
    const METRIC_KEYS: &'static [&'static str] = &[];

    /// Its config (`configs/NAME.toml`), refusing unknown keys.
    type Config: DeserializeOwned + Clone + Sync;
    /// What identifies a job.
    type Key: Clone + Ord + Send + Sync + Display;
    /// A finished job, one line of `runs.jsonl`.
    type Outcome: Serialize + DeserializeOwned + Send;
    /// The study built from a config.
    type Study<'c>: Study<Key = Self::Key, Outcome = Self::Outcome>;
    /// What a search trial sets in the config itself: its fields are config keys, and their
    /// serialised names are the keys `[tune.params]` may not name.
    type Trial: Serialize;

    /// Checks the config and starts what the runs need (the sampler).
    fn build(config: &Self::Config) -> anyhow::Result<Self::Study<'_>>;
    /// Checks the config without starting anything (merging shards, reporting).
    fn unstarted(config: &Self::Config) -> anyhow::Result<Self::Study<'_>>;
    /// The settings every study shares (seed, runs per setting, threads, sampler).
    fn settings(config: &Self::Config) -> &StudySettings;
    /// The same, to change (`--estimate`, a search trial, a validation).
    fn settings_mut(config: &mut Self::Config) -> &mut StudySettings;
    /// A job's run index.
    fn run_of(key: &Self::Key) -> usize;
    /// A job's algorithm, by the name the config uses.
    fn algorithm(key: &Self::Key) -> String;
    /// What a finished job used.
    fn usage(outcome: &Self::Outcome) -> Usage;
    /// The config on the QPU code path (the local SAPI server and its timing model) with no
    /// QPU budget, for `--estimate`: the settings switched, and whatever else the study's
    /// agents need there (a free energy at the sampler's final point, which hardware does not
    /// report, pinned to the annealer's).
    fn on_qpu_path(config: &Self::Config) -> Self::Config {
        let mut config = config.clone();
        *Self::settings_mut(&mut config) = Self::settings(&config).on_local_sapi();
        config
    }

    /// Checks the study's own settings of `[tune]`, naming the key.
    fn check_tune(tune: &TuneConfig) -> anyhow::Result<()>;
    /// The search's metric in words, for the report.
    fn metric(plan: &TrialPlan) -> String;
    /// A finished job's score (a run's score is its mean over the budgets).
    fn score(outcome: &Self::Outcome) -> f64;
    /// What a trial of `plan` sets.
    fn trial(plan: &TrialPlan) -> Self::Trial;
    /// Sets `trial` in `config` and checks the result as the study would before a run.
    fn apply(config: &mut Self::Config, trial: Self::Trial) -> anyhow::Result<()>;
}

/// Runs (or resumes) a study of kind `K`, or the shard of it that `launch` names, into `out`;
/// every finished job (of the shard), sorted by key.
pub fn run_with<K: StudyKind>(
    config: &K::Config,
    out: &Path,
    launch: &Launch,
) -> anyhow::Result<Vec<K::Outcome>> {
    crate::runner::run_with(&K::build(config)?, out, launch)
}

/// Joins the shard folders of a sharded run of `config` into `out` and reports them.
pub fn merge<K: StudyKind>(
    config: &K::Config,
    shards: &[PathBuf],
    out: &Path,
    foreign: ForeignFiles,
) -> anyhow::Result<Vec<K::Outcome>> {
    crate::runner::merge(&K::unstarted(config)?, shards, out, foreign)
}

/// `experiment --estimate`: run 0 of every setting on the QPU code path (the local SAPI server
/// with its timing model), in memory, and the QPU time the whole study would use.
pub fn estimate<K: StudyKind>(config: &K::Config) -> anyhow::Result<String> {
    let config = K::on_qpu_path(config);
    let study = K::build(&config)?;
    let keys: Vec<K::Key> = study
        .jobs()
        .into_iter()
        .filter(|k| K::run_of(k) == 0)
        .collect();
    let outcomes = crate::runner::run_in_memory(&study, &keys)?;
    let rows = outcomes
        .iter()
        .map(|o| (K::algorithm(&key_of(&study, o)), K::usage(o)));
    Ok(crate::usage::estimate_table(
        K::settings(&config).runs,
        rows,
    ))
}

/// The config file at `path` as kind `K`'s config (unknown keys refused), naming the file.
pub fn load<K: StudyKind>(path: &Path) -> anyhow::Result<K::Config> {
    load_toml(path)
}

/// The key of a finished job of `study`.
pub(crate) fn key_of<S: Study>(_study: &S, outcome: &S::Outcome) -> S::Key {
    S::key(outcome)
}

/// The keys a trial of `K` sets itself, which `[tune.params]` may not name: the fields of its
/// [`StudyKind::Trial`], the metric's keys, the study seed (a validation sets it) and `tune`.
pub fn reserved<K: StudyKind>(plan: &TrialPlan) -> Vec<String> {
    // A `Trial` is a plain struct of config values: it always serialises.
    #[allow(clippy::expect_used)]
    let trial = serde_json::to_value(K::trial(plan)).expect("a Trial serialises to JSON");
    let mut keys: Vec<String> = trial
        .as_object()
        .map(|fields| fields.keys().cloned().collect())
        .unwrap_or_default();
    keys.extend(
        K::METRIC_KEYS
            .iter()
            .chain(&["seed", "tune"])
            .map(|k| (*k).to_owned()),
    );
    keys.sort();
    keys.dedup();
    keys
}

/// A trial's config: `table` (the base config with the trial's parameters) with what the trial
/// of `plan` sets, for `runs` runs, checked.
pub fn trial_config<K: StudyKind>(
    table: &toml::Table,
    plan: &TrialPlan,
    runs: usize,
) -> anyhow::Result<K::Config> {
    let mut config: K::Config = toml::Value::Table(table.clone())
        .try_into()
        .with_context(|| format!("the {} config of a trial", K::NAME))?;
    let plan = TrialPlan {
        runs,
        ..plan.clone()
    };
    K::apply(&mut config, K::trial(&plan))?;
    Ok(config)
}

/// A config value of a trial that a study's `[tune]` names by string (an algorithm), as the
/// config's own type, naming the `[tune]` key in errors.
pub fn parsed<T: DeserializeOwned>(key: &str, value: &str) -> anyhow::Result<T> {
    toml::Value::String(value.to_owned())
        .try_into()
        .with_context(|| format!("[tune] {key} = {value:?}"))
}

/// A trial field that the trial empties (a list of extra settings, an optional scan).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Cleared;

#[cfg(test)]
mod tests {
    use super::*;

    /// A trial plan of `algorithm` at two budgets.
    fn plan(algorithm: &str) -> TrialPlan {
        let tune: TuneConfig = toml::from_str(&format!(
            "algorithm = {algorithm:?}\nbudgets = [10, 20]\n[params]\n"
        ))
        .unwrap();
        TrialPlan {
            algorithm: algorithm.into(),
            budgets: tune.budgets.clone(),
            runs: 3,
            tune,
            threads: Some(1),
        }
    }

    /// Every reserved key of `K` (but `tune`) is a key of its config: a config that holds it is
    /// never refused as holding an unknown field, so a renamed config field cannot silently
    /// fall out of the reserved keys.
    fn reserved_keys_are_config_keys<K: StudyKind>(shipped: &str, algorithm: &str) {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../../configs/{shipped}.toml"));
        let base: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let reserved = reserved::<K>(&plan(algorithm));
        assert!(reserved.len() > 4, "{reserved:?}");
        for key in reserved.iter().filter(|k| *k != "tune") {
            let mut table = base.clone();
            // A value of a type no config key takes: the error must then be about its type,
            // not about an unknown field.
            table.insert(
                key.clone(),
                toml::Value::Datetime("1979-05-27".parse().unwrap()),
            );
            let err = match toml::Value::Table(table).try_into::<K::Config>() {
                Ok(_) => continue,
                Err(e) => e.to_string(),
            };
            assert!(!err.contains("unknown field"), "{} {key}: {err}", K::NAME);
        }
        // And a key no config has is refused as unknown (the check above can fail).
        let mut table = base.clone();
        table.insert("no_such_key".into(), toml::Value::Integer(1));
        let err = toml::Value::Table(table)
            .try_into::<K::Config>()
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("unknown field"), "{err}");
    }

    #[test]
    fn every_reserved_key_is_a_key_of_the_study_config() {
        reserved_keys_are_config_keys::<crate::study_a::Kind>("study-a", "dqn");
        reserved_keys_are_config_keys::<crate::study_b::Kind>("study-b", "ddpg");
        reserved_keys_are_config_keys::<crate::study_c::Kind>("study-c", "hybrid");
    }

    #[test]
    fn a_trial_sets_what_the_plan_says_and_keeps_the_rest() {
        let path =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/study-b.toml");
        let base: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let config = trial_config::<crate::study_b::Kind>(&base, &plan("ddpg"), 7).unwrap();
        assert_eq!(config.settings.runs, 7);
        assert_eq!(config.interactions, [10, 20]);
        assert_eq!(config.settings.threads, 1);
        assert!(config.real.is_empty());
        let shipped: crate::study_b::StudyConfig = toml::Value::Table(base).try_into().unwrap();
        assert_eq!(config.evaluation_episodes, shipped.evaluation_episodes);
        assert_eq!(config.settings.seed, shipped.settings.seed);
        let err = trial_config::<crate::study_b::Kind>(&toml::Table::new(), &plan("ddpg"), 1)
            .unwrap_err();
        assert!(
            format!("{err:#}").contains("study-b config of a trial"),
            "{err:#}"
        );
        let bad = trial_config::<crate::study_b::Kind>(
            &toml::from_str(
                &std::fs::read_to_string(
                    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                        .join("../../configs/study-b.toml"),
                )
                .unwrap(),
            )
            .unwrap(),
            &plan("nope"),
            1,
        )
        .unwrap_err();
        assert!(
            format!("{bad:#}").contains("[tune] algorithm = \"nope\""),
            "{bad:#}"
        );
    }
}
