//! Study A's algorithms and observation variants by name, as the TOML and `runs.jsonl` spell
//! them.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// An algorithm of Study A: `ferl`, `ferl-NAME` (a FERL variant of `[variants]`), `dqn`, or
/// `dqn-LxW` (DQN with L hidden layers of width W, as the capacity scan names them).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Algorithm {
    /// The `[ferl]` agent.
    Ferl,
    /// A FERL variant, by its name in `[variants]`.
    FerlVariant(String),
    /// The `[dqn]` agent.
    Dqn,
    /// `[dqn]` with `layers` hidden layers of `width` units.
    DqnNetwork {
        /// Hidden layers.
        layers: usize,
        /// Units per hidden layer.
        width: usize,
    },
}

impl Algorithm {
    /// Whether it is a FERL agent (trained on samples).
    pub fn is_ferl(&self) -> bool {
        matches!(self, Algorithm::Ferl | Algorithm::FerlVariant(_))
    }
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Algorithm::Ferl => f.write_str("ferl"),
            Algorithm::FerlVariant(name) => write!(f, "ferl-{name}"),
            Algorithm::Dqn => f.write_str("dqn"),
            Algorithm::DqnNetwork { layers, width } => write!(f, "dqn-{layers}x{width}"),
        }
    }
}

impl FromStr for Algorithm {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        let unknown = || format!("unknown algorithm {name:?} (ferl, ferl-NAME, dqn or dqn-LxW)");
        Ok(match name {
            "ferl" => Algorithm::Ferl,
            "dqn" => Algorithm::Dqn,
            _ => {
                if let Some(variant) = name.strip_prefix("ferl-").filter(|v| !v.is_empty()) {
                    Algorithm::FerlVariant(variant.to_owned())
                } else if let Some((l, w)) =
                    name.strip_prefix("dqn-").and_then(|n| n.split_once('x'))
                {
                    let layers = l.parse().map_err(|_| unknown())?;
                    let width = w.parse().map_err(|_| unknown())?;
                    if layers == 0 || width == 0 {
                        return Err(format!(
                            "{name:?}: a DQN needs layers and widths of at least 1"
                        ));
                    }
                    Algorithm::DqnNetwork { layers, width }
                } else {
                    return Err(unknown());
                }
            }
        })
    }
}

impl TryFrom<String> for Algorithm {
    type Error = String;

    fn try_from(name: String) -> Result<Self, String> {
        name.parse()
    }
}

impl From<Algorithm> for String {
    fn from(a: Algorithm) -> String {
        a.to_string()
    }
}

/// What the agents observe of TT24.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Observation {
    /// The BPM reading.
    #[default]
    Continuous,
    /// The appendix's 8 bits of it.
    Binary,
}

impl Observation {
    /// Inputs of the agents.
    pub fn state_dim(self) -> usize {
        match self {
            Observation::Continuous => 1,
            Observation::Binary => 8,
        }
    }
}

impl fmt::Display for Observation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Observation::Continuous => "continuous",
            Observation::Binary => "binary",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_ones_are_refused() {
        for name in ["ferl", "ferl-honest", "dqn", "dqn-2x16"] {
            let a: Algorithm = name.parse().unwrap();
            assert_eq!(a.to_string(), name);
        }
        assert!(!Algorithm::Dqn.is_ferl() && Algorithm::FerlVariant("x".into()).is_ferl());
        for bad in ["ferl-", "dqn-2x", "dqn-0x4", "ddpg", "FERL"] {
            let err = bad.parse::<Algorithm>().unwrap_err();
            assert!(err.contains(&format!("{bad:?}")), "{err}");
        }
    }
}
