//! A search's settings: the `[tune]` table of a search config ([`TuneConfig`]) and its median
//! rule ([`Pruning`]), read by the search and by every study kind (each checks its own keys).

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::space::Param;

/// The `[tune]` table (unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneConfig {
    /// The study config the trials start from, relative to this file (default: this file's
    /// other tables are the study config).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<PathBuf>,
    /// The algorithm tuned, as the study names it (`ferl`, `dqn`, `hybrid`, `ddpg`).
    pub algorithm: String,
    /// The budgets a trial trains at (Study A: training steps; Study B: interactions); a run's
    /// score is its mean over them.
    pub budgets: Vec<usize>,
    /// Runs (agents trained from scratch) per trial.
    #[serde(default = "default_runs")]
    pub runs: usize,
    /// Trials in the search (`--trials` overrides; a finished search resumed with more
    /// continues).
    #[serde(default = "default_trials")]
    pub trials: usize,
    /// Trials drawn uniformly before TPE takes over (Optuna's default: 10).
    #[serde(default = "default_startup")]
    pub startup_trials: usize,
    /// Trial 0 is the base config's own values (the defaults, scored beside the search).
    #[serde(default = "default_true")]
    pub start_from_config: bool,
    /// The sampler's seed.
    #[serde(default)]
    pub seed: u64,
    /// A running trial whose worker is silent this long is asked again, s.
    #[serde(default = "default_timeout")]
    pub trial_timeout_s: f64,
    /// Study A: train with replay (default) or without.
    #[serde(default = "default_true")]
    pub replay: bool,
    /// Study B: evaluation episodes of each trained instance during the search (default: the
    /// study's own); fewer make trials cheaper, and the final numbers come from the study run
    /// with the tuned config.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation_episodes: Option<usize>,
    /// Study C: the task tuned (`pendulum`, `mountain-car`; default: every task of the
    /// config, a run's score then their mean).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<String>,
    /// The median rule on the first runs, if wanted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prune: Option<Pruning>,
    /// The search space, by config key.
    pub params: BTreeMap<String, Param>,
}

impl TuneConfig {
    /// The checks of the `[tune]` keys an actor-critic study (Study B, Study C) shares, naming
    /// `study` in errors: it always trains from a replay buffer, and evaluates at least once.
    pub fn check_actor_critic(&self, study: &str) -> anyhow::Result<()> {
        if !self.replay {
            anyhow::bail!(
                "[tune] replay = false is Study A's ({study} always trains from a replay buffer)"
            );
        }
        if self.evaluation_episodes == Some(0) {
            anyhow::bail!("[tune] evaluation_episodes = 0: must be at least 1");
        }
        Ok(())
    }
}

/// The median rule: after its first `after_runs` runs, a trial whose mean score is worse than
/// the median of the finished trials' means over their first `after_runs` runs stops there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pruning {
    /// Runs before the rule is applied.
    pub after_runs: usize,
    /// Finished trials needed before any is pruned.
    #[serde(default = "default_startup")]
    pub min_trials: usize,
}

fn default_runs() -> usize {
    15
}
fn default_trials() -> usize {
    100
}
fn default_startup() -> usize {
    10
}
fn default_true() -> bool {
    true
}
fn default_timeout() -> f64 {
    3600.0
}
