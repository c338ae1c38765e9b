//! Shards of a study (`--shard I/N`) and their merge (`cargo xtask merge`).
//!
//! A job belongs to shard `hash(key) mod N`, the hash a stable one of the key's text (the same
//! text that seeds the job's stream), so the shards split the jobs whatever their order and
//! whatever else the config holds, and every job runs exactly as in one process: the union of
//! the N shards' `runs.jsonl` is the single-process run, number for number. A shard's folder
//! holds `shard.json` (the study and the shard) beside the usual `config.toml` and
//! `runs.jsonl`, and no report; [`merge`] checks that every shard of one config is there and
//! complete, writes the union into a result folder and reports it as the study would.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use super::{
    FolderLock, ForeignFiles, Study, claim, distinct_jobs, fingerprint, finished_once, job_seed,
    write_report,
};

/// One of `count` shards of a study's jobs: `index/count` on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// Which shard, from 0.
    pub index: usize,
    /// How many shards the jobs are split into.
    pub count: usize,
}

/// The most shards a study is split into (a job array larger than this is a typo).
const MAX_SHARDS: usize = 100_000;

impl std::str::FromStr for Shard {
    type Err = anyhow::Error;

    fn from_str(text: &str) -> anyhow::Result<Shard> {
        let parsed = text.split_once('/').and_then(|(i, n)| {
            Some(Shard {
                index: i.trim().parse().ok()?,
                count: n.trim().parse().ok()?,
            })
        });
        match parsed {
            Some(s) if s.count >= 1 && s.count <= MAX_SHARDS && s.index < s.count => Ok(s),
            Some(s) => bail!(
                "--shard {text}: needs 0 <= I < N <= {MAX_SHARDS} (got I = {}, N = {})",
                s.index,
                s.count
            ),
            None => bail!("--shard {text}: expected I/N, e.g. 0/4 (shards 0, 1, 2, 3 of 4)"),
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether the job of this key text belongs to the shard.
    pub fn holds(&self, key: &str) -> bool {
        shard_of(key, self.count) == self.index
    }
}

/// The shard of a key text among `count`: FNV-1a of the text, finished with splitmix64's mixer
/// so that the low bits (keys differ mostly in their last characters) spread evenly.
fn shard_of(key: &str, count: usize) -> usize {
    // FNV-1a from its offset basis is `job_seed` with seed 0.
    let mut h = job_seed(0, key);
    h ^= h >> 30;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^= h >> 31;
    (h % count as u64) as usize
}

/// What `shard.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShardFile {
    /// The study's name (`study-a`).
    study: String,
    /// The shard.
    #[serde(flatten)]
    shard: Shard,
}

/// Marks `out` as a shard's folder (or checks it is this shard's), or, for a whole run, checks
/// that it is no shard's: a folder never mixes two shards' jobs or a shard's with a report.
pub(crate) fn claim_shard(out: &Path, study: &str, shard: Option<Shard>) -> anyhow::Result<()> {
    let path = out.join("shard.json");
    let stored = read_shard_file(out)?;
    match (stored, shard) {
        (None, None) => Ok(()),
        (Some(s), Some(shard)) if s.shard == shard && s.study == study => Ok(()),
        (Some(s), _) => bail!(
            "{} holds shard {} of {}; run {} into its own folder",
            out.display(),
            s.shard,
            s.study,
            shard.map_or_else(|| "the whole study".to_owned(), |x| format!("shard {x}"))
        ),
        (None, Some(shard)) => {
            if std::fs::metadata(out.join("runs.jsonl")).is_ok_and(|m| m.len() > 0) {
                bail!(
                    "{} holds the runs of a whole study; run shard {shard} into its own folder",
                    out.display()
                );
            }
            let file = ShardFile {
                study: study.to_owned(),
                shard,
            };
            write_report(&path, &(serde_json::to_string(&file)? + "\n"))
        }
    }
}

/// `shard.json` of a folder, if it has one.
fn read_shard_file(dir: &Path) -> anyhow::Result<Option<ShardFile>> {
    let path = dir.join("shard.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .with_context(|| format!("reading {}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// The study named by a shard folder's `shard.json`, and its `config.toml`: what `merge` needs
/// to build the study before merging.
pub fn shard_study(dir: &Path) -> anyhow::Result<(String, PathBuf)> {
    let file = read_shard_file(dir)?.with_context(|| {
        format!(
            "{} is no shard folder (no shard.json): pass the folders written with --shard I/N",
            dir.display()
        )
    })?;
    Ok((file.study, dir.join("config.toml")))
}

/// Joins the shard folders `shards` of `study` into the result folder `out` (claimed as a run
/// would claim it) and reports them: refused unless they are all N shards of this very config,
/// each complete (every job of its share has its record) and holding only its own jobs.
pub fn merge<S: Study>(
    study: &S,
    shards: &[PathBuf],
    out: &Path,
    foreign: ForeignFiles,
) -> anyhow::Result<Vec<S::Outcome>> {
    let resolved = study.resolved_config()?;
    let found = shard_folders(study.name(), &resolved, shards)?;
    let count = found.values().next().map_or(0, |(s, _)| s.count);
    let mut by_key: BTreeMap<S::Key, S::Outcome> = BTreeMap::new();
    for (shard, dir) in found.values() {
        for outcome in finished_once::<S>(&dir.join("runs.jsonl"))? {
            let key = S::key(&outcome);
            if !shard.holds(&key.to_string()) {
                bail!(
                    "{} (shard {shard}) holds job {key}, which is shard {}'s: not a shard this \
                     tool wrote",
                    dir.display(),
                    shard_of(&key.to_string(), count)
                );
            }
            by_key.entry(key).or_insert(outcome);
        }
    }
    let jobs = distinct_jobs(study)?;
    let missing: Vec<&S::Key> = jobs.iter().filter(|k| !by_key.contains_key(k)).collect();
    if let Some(first) = missing.first() {
        let shard = shard_of(&first.to_string(), count);
        bail!(
            "{} of the study's {} jobs have no record (the first, {first}, is shard {shard}/{count}'s, \
             in {}): run the incomplete shards again (they resume) before merging",
            missing.len(),
            jobs.len(),
            found[&shard].1.display()
        );
    }
    if read_shard_file(out)?.is_some() {
        bail!(
            "{} is a shard folder: merge into a folder of its own",
            out.display()
        );
    }
    let lock = FolderLock::take(out)?;
    if let Err(refused) = claim(out, &resolved, foreign) {
        lock.abandon();
        return Err(refused);
    }
    let mut text = String::new();
    for outcome in by_key.values() {
        text.push_str(&serde_json::to_string(outcome)?);
        text.push('\n');
    }
    // Written whole and renamed into place: a killed merge leaves the old file or the new one.
    let runs = out.join("runs.jsonl");
    let partial = out.join("runs.jsonl.partial");
    write_report(&partial, &text)?;
    std::fs::rename(&partial, &runs).with_context(|| format!("writing {}", runs.display()))?;
    let outcomes: Vec<S::Outcome> = by_key.into_values().collect();
    study.report(out, &outcomes)?;
    Ok(outcomes)
}

/// The shard folders by index, checked to be every shard of one split of this study's config.
fn shard_folders(
    study: &str,
    resolved: &str,
    shards: &[PathBuf],
) -> anyhow::Result<BTreeMap<usize, (Shard, PathBuf)>> {
    let mut found: BTreeMap<usize, (Shard, PathBuf)> = BTreeMap::new();
    for dir in shards {
        let file = read_shard_file(dir)?
            .with_context(|| format!("{} is no shard folder (no shard.json)", dir.display()))?;
        if file.study != study {
            bail!(
                "{} holds a shard of {}, not of {study}",
                dir.display(),
                file.study
            );
        }
        let config_path = dir.join("config.toml");
        let config = std::fs::read_to_string(&config_path)
            .with_context(|| format!("reading {}", config_path.display()))?;
        if !super::same_config(&config, resolved) {
            bail!(
                "{} holds the shard of another config (hash {}, the first shard's {})",
                dir.display(),
                fingerprint(&config),
                fingerprint(resolved)
            );
        }
        super::contract::check(dir)?;
        if let Some((first, _)) = found.values().next()
            && first.count != file.shard.count
        {
            bail!(
                "{} is shard {} but the first folder is of {} shards",
                dir.display(),
                file.shard,
                first.count
            );
        }
        if let Some((_, other)) = found.get(&file.shard.index) {
            bail!(
                "{} and {} are both shard {}",
                other.display(),
                dir.display(),
                file.shard
            );
        }
        found.insert(file.shard.index, (file.shard, dir.clone()));
    }
    let Some((first, _)) = found.values().next() else {
        bail!("no shard folders to merge");
    };
    let count = first.count;
    if let Some(absent) = (0..count).find(|i| !found.contains_key(i)) {
        bail!(
            "shard {absent}/{count} is not among the {} folders given: pass every shard's folder",
            found.len()
        );
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_as_i_of_n_and_bad_ones_are_named() {
        assert_eq!(
            "2/4".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 4 }
        );
        for bad in ["4/4", "0/0", "a/4", "3", "-1/4", "1/1000001"] {
            let err = format!("{:#}", bad.parse::<Shard>().unwrap_err());
            assert!(err.contains(&format!("--shard {bad}")), "{bad}: {err}");
        }
    }

    #[test]
    fn every_key_belongs_to_exactly_one_shard_and_the_shards_are_balanced() {
        let keys: Vec<String> = (0..4000)
            .map(|i| format!("ferl|true|{}|{}", i % 9, i))
            .collect();
        let shards: Vec<Shard> = (0..4).map(|index| Shard { index, count: 4 }).collect();
        let mut sizes = [0usize; 4];
        for k in &keys {
            let owners: Vec<usize> = shards
                .iter()
                .filter(|s| s.holds(k))
                .map(|s| s.index)
                .collect();
            assert_eq!(owners.len(), 1, "{k}");
            sizes[owners[0]] += 1;
        }
        // 1000 expected per shard, binomial sd sqrt(4000 * 1/4 * 3/4) = 27: 5 sd is 137.
        for s in sizes {
            assert!((863..=1137).contains(&s), "{sizes:?}");
        }
    }
}
