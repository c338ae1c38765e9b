//! The settings every study shares, declared once: the study seed, runs, worker threads and
//! where the samples come from. Each study's config flattens them in, so a config file keeps
//! them at its top level:
//!
//! ```toml
//! seed = 2022
//! runs = 15
//! sampler = "local-sapi"   # optional: `sqa` by default
//! qpu_time_budget_s = 60   # optional
//! ```
//!
//! serde's `flatten` buffers these keys before they reach [`StudySettings`], which strips
//! TOML's position from an error in one of them; [`named`] (the flattened field's
//! `deserialize_with`) puts the key's name back into the message, and the config loader
//! ([`crate::runner::load_toml`]) the line it is on.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize};

use crate::source::{LocalSolver, SamplerChoice};

/// How a study runs, whatever it studies (the algorithms it compares and their settings are
/// the study's own).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySettings {
    /// Study seed: every run's stream derives from it and the run's key.
    pub seed: u64,
    /// Runs (agents trained from scratch) per algorithm and setting (the paper: 15).
    pub runs: usize,
    /// Worker threads (0: all cores). Not part of the resolved config: the numbers do not
    /// depend on it, so a run may resume with another thread count.
    #[serde(default, skip_serializing)]
    pub threads: usize,
    /// Where the annealer's samples come from: `sqa` (default: `[annealer]` directly),
    /// `local-sapi` (`[annealer]` behind a local SAPI server) or `dwave` (a QPU).
    #[serde(default)]
    pub sampler: SamplerChoice,
    /// The QPU time the study may spend, s: once its finished runs (earlier runs' included)
    /// have spent it, no run is started; a later run with a larger budget (or none) goes on,
    /// nothing lost or repeated. Not part of the resolved config, so that it can change.
    #[serde(default, skip_serializing)]
    pub qpu_time_budget_s: Option<f64>,
    /// `DWaveSampler` settings for `local-sapi` and `dwave` (default: `[annealer]`'s reads and
    /// replicas, raw answers).
    #[serde(default)]
    pub dwave: Option<dwave_client::DWaveSamplerConfig>,
    /// The local SAPI server's graph for `local-sapi`: `"chimera-16"` (default), `"pegasus-16"`
    /// (Advantage, through the native Chimera-in-Pegasus placement), `"zephyr-12"`, ...
    #[serde(default, skip_serializing_if = "LocalSolver::is_default")]
    pub local_solver: LocalSolver,
}

impl StudySettings {
    /// These settings on the QPU code path (the local SAPI server and its timing model) with no
    /// QPU budget: what `--estimate` runs.
    pub fn on_local_sapi(&self) -> StudySettings {
        StudySettings {
            sampler: SamplerChoice::LocalSapi,
            qpu_time_budget_s: None,
            ..self.clone()
        }
    }
}

/// Deserialises a flattened field, naming the key at fault in an error (`seed`, `dwave.num_reads`).
pub fn named<'de, D, T>(deserializer: D) -> Result<T, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let path = e.path().to_string();
        if path == "." {
            D::Error::custom(e.into_inner())
        } else {
            D::Error::custom(format!("`{path}`: {}", e.into_inner()))
        }
    })
}

/// A TOML error in `text` as the user should read it: an error that [`named`] gave a key, and a
/// top-level key no field takes (which the flattened config reports without a position), are
/// placed on the key's line (TOML's own position is then the document's start); any other is
/// TOML's own, with its position.
pub(crate) fn located(text: &str, error: toml::de::Error) -> anyhow::Error {
    let message = error.message();
    let named_key = message
        .strip_prefix('`')
        .and_then(|rest| rest.split_once("`: "))
        .map(|(path, _)| path);
    let unknown_key = message
        .strip_prefix("unknown field `")
        .and_then(|rest| rest.strip_suffix('`'));
    match named_key
        .or(unknown_key)
        .and_then(|path| line_of(text, path))
    {
        Some((number, line)) => anyhow::anyhow!("line {number} (`{}`): {message}", line.trim()),
        None => error.into(),
    }
}

/// The line (1-based) and text of key `path` (`seed`, `dwave.num_reads`) in `text`, found by
/// TOML's own parser: a `key = ...` line, a `[table]` header, a dotted or an inline key.
fn line_of<'t>(text: &'t str, path: &str) -> Option<(usize, &'t str)> {
    let document = toml::de::DeTable::parse(text).ok()?;
    let mut table = document.get_ref();
    let mut start = None;
    let mut parts = path.split('.').peekable();
    while let Some(part) = parts.next() {
        let (key, value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == part)?;
        start = Some(key.span().start);
        if parts.peek().is_some() {
            table = value.get_ref().as_table()?;
        }
    }
    let number = text[..start?].matches('\n').count() + 1;
    Some((number, text.lines().nth(number - 1)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Config {
        #[serde(flatten, deserialize_with = "named")]
        settings: StudySettings,
        interactions: Vec<usize>,
    }

    fn error_of(text: &str) -> String {
        let error = toml::from_str::<Config>(text).unwrap_err();
        format!("{:#}", located(text, error))
    }

    #[test]
    fn a_flattened_settings_error_names_its_key_and_line() {
        let text = "# a study\nruns = 3\nseed = \"x\"\ninteractions = [1]\n";
        let error = error_of(text);
        assert!(
            error.starts_with("line 3 (`seed = \"x\"`): `seed`: "),
            "{error}"
        );
        assert!(error.contains("expected u64"), "{error}");

        let text = "seed = 1\nruns = 3\ninteractions = [1]\n[dwave]\nnum_reedz = 4\n";
        let error = error_of(text);
        assert!(
            error.starts_with("line 5 (`num_reedz = 4`): `dwave.num_reedz`: "),
            "{error}"
        );

        let text = "seed = 1\nruns = 3\ninteractions = [1]\ndwave = { num_reedz = 4 }\n";
        let error = error_of(text);
        assert!(
            error.starts_with("line 4 (`dwave = { num_reedz = 4 }`): `dwave.num_reedz`: "),
            "{error}"
        );

        let text = "seed = 1\nruns = 3\nsampler = \"qpu\"\ninteractions = [1]\n";
        let error = error_of(text);
        assert!(
            error.contains("line 3") && error.contains("`sampler`"),
            "{error}"
        );
    }

    #[test]
    fn unknown_and_missing_keys_are_named() {
        let error = error_of("seed = 1\nruns = 3\nrunz = 3\ninteractions = [1]\n");
        assert!(
            error.starts_with("line 3 (`runz = 3`): unknown field `runz`"),
            "{error}"
        );
        let error = error_of("seed = 1\nruns = 3\ninteractions = [1]\n[awak]\nx = 1\n");
        assert!(
            error.starts_with("line 4 (`[awak]`): unknown field `awak`"),
            "{error}"
        );
        let error = error_of("seed = 1\ninteractions = [1]\n");
        assert!(error.contains("missing field `runs`"), "{error}");
    }

    #[test]
    fn a_study_own_key_keeps_toml_position() {
        let error = error_of("seed = 1\nruns = 3\ninteractions = [\"a\"]\n");
        assert!(error.contains("line 3, column"), "{error}");
    }

    #[test]
    fn the_settings_parse_at_the_top_level_with_their_defaults() {
        let config: Config = toml::from_str("seed = 7\nruns = 2\ninteractions = [1]\n").unwrap();
        assert_eq!(config.settings.seed, 7);
        assert_eq!(config.settings.runs, 2);
        assert_eq!(config.settings.threads, 0);
        assert_eq!(config.settings.sampler, SamplerChoice::Sqa);
        assert_eq!(config.settings.qpu_time_budget_s, None);
        assert_eq!(config.interactions, vec![1]);
    }
}
