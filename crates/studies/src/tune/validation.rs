//! The best trials scored again on held-out seeds (`tune --validate K`).
//!
//! Every trial of a search runs on the same seeds (the study's per-run seeds), so its best score
//! is biased upward: of 100 trials each scored by 15 runs, the top one is partly the luckiest on
//! those seeds (the winner's curse). `--validate K` scores the top K trials, and the defaults
//! (trial 0), on a study seed the search never used, into `validation.jsonl`; the report then
//! shows both scores and `best.toml` takes the best trial on the held-out seeds.

use std::io::Write as _;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::Search;
use super::journal::{Journal, Status};
use crate::stats::mean_and_stderr;

/// One trial scored on held-out seeds: a line of `validation.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Validation {
    /// The trial.
    pub trial: usize,
    /// The study seed of the validation runs.
    pub seed: u64,
    /// Every run's score.
    pub scores: Vec<f64>,
    /// Their mean.
    pub score: f64,
    /// Its standard error.
    pub stderr: f64,
}

/// Where the validations go.
fn path(out: &Path) -> std::path::PathBuf {
    out.join("validation.jsonl")
}

/// Every validation of the search folder (none if it has no file).
pub fn read(out: &Path) -> anyhow::Result<Vec<Validation>> {
    let path = path(out);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .with_context(|| format!("{} line {}: not a validation", path.display(), i + 1))
        })
        .collect()
}

/// Scores the `top` best complete trials and trial 0 (the defaults, with `start_from_config`)
/// with `runs` runs on study seed `seed`, skipping those already validated with that seed and
/// as many runs; returns how many were scored now.
pub fn validate(
    search: &Search,
    out: &Path,
    top: usize,
    runs: usize,
    seed: u64,
) -> anyhow::Result<usize> {
    let trials = super::journal::replay(&Journal::new(out).read()?);
    let mut ranked: Vec<(usize, f64)> = trials
        .iter()
        .filter_map(|(&n, t)| match t.status {
            Status::Finished {
                score,
                pruned: false,
                ..
            } => Some((n, search.loss(score))),
            _ => None,
        })
        .collect();
    ranked.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let mut chosen: Vec<usize> = ranked.iter().take(top).map(|(n, _)| *n).collect();
    if search.tune.start_from_config && ranked.iter().any(|(n, _)| *n == 0) && !chosen.contains(&0)
    {
        chosen.push(0);
    }
    // A line torn by a kill is cut first (its trial is validated again), then the rest read.
    crate::runner::cut_torn_tail(&path(out))?;
    let done = read(out)?;
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path(out))
        .with_context(|| format!("opening {}", path(out).display()))?;
    let mut scored = 0;
    for n in chosen {
        if done
            .iter()
            .any(|v| v.trial == n && v.seed == seed && v.scores.len() == runs)
        {
            continue;
        }
        let mut config = search.trial_config(&trials[&n].params)?;
        let study_seed = i64::try_from(seed)
            .with_context(|| format!("--validation-seed {seed}: at most {}", i64::MAX))?;
        config.insert("seed".into(), toml::Value::Integer(study_seed));
        let scores = search
            .objective
            .scores(&config, 0..runs)
            .with_context(|| format!("validating trial {n}"))?;
        let (score, stderr) = mean_and_stderr(&scores);
        eprintln!("validation: trial {n}: {score:.4} +- {stderr:.4} on seed {seed}");
        let line = serde_json::to_string(&Validation {
            trial: n,
            seed,
            scores,
            score,
            stderr,
        })? + "\n";
        file.write_all(line.as_bytes())
            .and_then(|()| file.sync_data())
            .with_context(|| format!("writing {}", path(out).display()))?;
        scored += 1;
    }
    Ok(scored)
}

/// The latest set of validations (the seed and run count of the last one written), if any.
pub fn latest(out: &Path) -> anyhow::Result<Vec<Validation>> {
    let all = read(out)?;
    let Some(last) = all.last() else {
        return Ok(Vec::new());
    };
    let (seed, runs) = (last.seed, last.scores.len());
    let mut set: Vec<Validation> = Vec::new();
    for v in all {
        if v.seed == seed && v.scores.len() == runs {
            set.retain(|w| w.trial != v.trial);
            set.push(v);
        }
    }
    set.sort_by_key(|v| v.trial);
    Ok(set)
}
