//! FERL variants: named overlays of the study's `[ferl]`, `[annealer]` and `[tt24]` sections,
//! each run beside the configured FERL agent as the algorithm `ferl-NAME`.
//!
//! ```toml
//! algorithms = ["ferl", "ferl-honest", "dqn"]
//! [variants.honest]
//! label = "self-consistent, terminals honoured"
//! ferl = { bootstrap_terminal = false }
//! ```
//!
//! An overlay replaces the keys it names (a nested table such as `annealing` as a whole) and is
//! checked as the full section would be: unknown keys and bad values are errors naming the
//! variant, before the study writes anything.

use anyhow::{Context, bail};

use super::Algorithm;
use beamline_envs::Tt24Config;
use qbm_rl::FerlConfig;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use sqa::AnnealParameters;

use super::StudyConfig;

/// One FERL variant of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// What the summary calls it.
    pub label: String,
    /// Keys replacing the study's `[ferl]` ones.
    #[serde(default)]
    pub ferl: toml::Table,
    /// Keys replacing the study's `[annealer]` ones.
    #[serde(default)]
    pub annealer: toml::Table,
    /// Keys replacing the study's `[tt24]` ones.
    #[serde(default)]
    pub tt24: toml::Table,
}

/// The resolved settings of one FERL algorithm of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct FerlSetup {
    /// The agent.
    pub ferl: FerlConfig,
    /// Its annealer.
    pub annealer: AnnealParameters,
    /// Its environment.
    pub tt24: Tt24Config,
}

/// The settings of the FERL algorithm `algorithm` (`ferl` or `ferl-NAME`).
pub fn ferl_setup(config: &StudyConfig, algorithm: &Algorithm) -> anyhow::Result<FerlSetup> {
    let base = FerlSetup {
        ferl: config.ferl.clone(),
        annealer: config.annealer.clone(),
        tt24: config.tt24.clone(),
    };
    let name = match algorithm {
        Algorithm::Ferl => return Ok(base),
        Algorithm::FerlVariant(name) => name,
        other => bail!("{other} is not a FERL algorithm"),
    };
    let Some(variant) = config.variants.get(name) else {
        bail!(
            "algorithm \"{algorithm}\" names the variant {name:?}, which [variants] does not \
             define (defined: {:?})",
            config.variants.keys().collect::<Vec<_>>()
        );
    };
    let context = |section: &str| format!("[variants.{name}] {section}");
    Ok(FerlSetup {
        ferl: overlay(&base.ferl, &variant.ferl).with_context(|| context("ferl"))?,
        annealer: overlay(&base.annealer, &variant.annealer)
            .with_context(|| context("annealer"))?,
        tt24: overlay(&base.tt24, &variant.tt24).with_context(|| context("tt24"))?,
    })
}

/// `base` with the keys of `keys` replaced.
fn overlay<T: Serialize + DeserializeOwned>(base: &T, keys: &toml::Table) -> anyhow::Result<T> {
    let mut table = toml::Table::try_from(base)?;
    for (key, value) in keys {
        table.insert(key.clone(), value.clone());
    }
    Ok(table.try_into()?)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn an_overlay_replaces_only_its_keys_and_rejects_unknown_ones() {
        let base = FerlConfig::default();
        assert!(base.bootstrap_terminal && base.lr_start != 0.1);
        let keys: toml::Table =
            toml::from_str("bootstrap_terminal = false\nlr_start = 0.1").unwrap();
        let changed = overlay(&base, &keys).unwrap();
        assert_eq!(
            changed,
            FerlConfig {
                bootstrap_terminal: false,
                lr_start: 0.1,
                ..base.clone()
            }
        );
        let typo: toml::Table = toml::from_str("bootstrap_terminals = true").unwrap();
        let err = format!("{:#}", overlay(&base, &typo).unwrap_err());
        assert!(err.contains("bootstrap_terminals"), "{err}");
    }
}
