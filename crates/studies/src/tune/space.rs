//! The search space of a `[tune]` table and the sampler that proposes points of it: random
//! start-up trials, then TPE (the `tpe` crate, one univariate estimator per parameter, as
//! Optuna's default sampler), each trial's proposal drawn from its own seeded stream.

use std::collections::BTreeMap;

use anyhow::{Context, bail};
use rand::{RngExt as _, SeedableRng as _};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// One hyperparameter's range, named in `[tune.params]` by the config key it sets
/// (`"ferl.lr_start" = { type = "log-uniform", low = 1e-3, high = 0.3 }`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Param {
    /// A float uniform in `[low, high)`.
    Uniform {
        /// Lower end (inclusive).
        low: f64,
        /// Upper end (exclusive).
        high: f64,
    },
    /// A float whose logarithm is uniform: `[low, high)`, `0 < low`.
    LogUniform {
        /// Lower end (inclusive).
        low: f64,
        /// Upper end (exclusive).
        high: f64,
    },
    /// An integer uniform in `low..=high`.
    Int {
        /// Lowest value.
        low: i64,
        /// Highest value.
        high: i64,
    },
    /// One of a list of values: numbers, strings, booleans, or flat arrays of them (a network's
    /// hidden layers, `[128, 128]`).
    Categorical {
        /// The values.
        choices: Vec<toml::Value>,
    },
}

/// A point of the space: each parameter's value, by its config key.
pub type Point = BTreeMap<String, toml::Value>;

impl Param {
    /// Checks the range, naming the parameter.
    pub fn check(&self, name: &str) -> anyhow::Result<()> {
        match *self {
            Param::Uniform { low, high }
                if !(low.is_finite() && high.is_finite() && low < high) =>
            {
                bail!("[tune.params] {name}: uniform needs finite low < high (got {low}, {high})")
            }
            Param::LogUniform { low, high }
                if !(low.is_finite() && high.is_finite() && 0.0 < low && low < high) =>
            {
                bail!(
                    "[tune.params] {name}: log-uniform needs finite 0 < low < high (got {low}, \
                     {high})"
                )
            }
            Param::Int { low, high } if low > high || high.checked_sub(low).is_none() => {
                bail!("[tune.params] {name}: int needs low <= high (got {low}, {high})")
            }
            Param::Categorical { ref choices } if choices.is_empty() => {
                bail!("[tune.params] {name}: categorical needs at least one choice")
            }
            Param::Categorical { ref choices } => {
                let scalar = |v: &toml::Value| !(v.is_table() || v.is_array());
                let flat = |v: &toml::Value| v.as_array().is_none_or(|a| a.iter().all(scalar));
                if let Some(c) = choices.iter().find(|c| c.is_table() || !flat(c)) {
                    bail!(
                        "[tune.params] {name}: choice {c} is not a number, string, boolean or \
                         flat array of them"
                    );
                }
                if let Some((k, c)) = choices
                    .iter()
                    .enumerate()
                    .find(|(k, c)| choices[..*k].contains(c))
                {
                    bail!("[tune.params] {name}: choice {c} is listed twice (choice {k})");
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The TPE estimator's range of the parameter's internal coordinate.
    fn range(&self) -> anyhow::Result<tpe::range::Range> {
        let range = match self {
            Param::Uniform { low, high } => tpe::range(*low, *high),
            Param::LogUniform { low, high } => tpe::range(low.ln(), high.ln()),
            Param::Int { low, high } => tpe::range(*low as f64, *high as f64 + 1.0),
            Param::Categorical { choices } => tpe::categorical_range(choices.len()),
        };
        range.map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// The value at an internal coordinate.
    fn value(&self, x: f64) -> toml::Value {
        match self {
            Param::Uniform { low, high } => toml::Value::Float(x.clamp(*low, *high)),
            Param::LogUniform { low, high } => toml::Value::Float(x.exp().clamp(*low, *high)),
            Param::Int { low, high } => toml::Value::Integer((x.floor() as i64).clamp(*low, *high)),
            Param::Categorical { choices } => {
                choices[(x.floor().max(0.0) as usize).min(choices.len() - 1)].clone()
            }
        }
    }

    /// The internal coordinate of a value this parameter gave (`None`: not one of its values,
    /// as from an edited journal).
    pub fn coordinate(&self, value: &toml::Value) -> Option<f64> {
        match (self, value) {
            (Param::Uniform { .. }, v) => v.as_float(),
            (Param::LogUniform { .. }, v) => v.as_float().filter(|x| *x > 0.0).map(f64::ln),
            (Param::Int { .. }, v) => v.as_integer().map(|i| i as f64),
            (Param::Categorical { choices }, v) => {
                choices.iter().position(|c| c == v).map(|i| i as f64)
            }
        }
        .filter(|x| self.range().is_ok_and(|r| r.contains(*x)))
    }

    /// A value drawn uniformly (in the log for log-uniform).
    fn random(&self, rng: &mut Xoshiro256PlusPlus) -> toml::Value {
        match self {
            Param::Uniform { low, high } => toml::Value::Float(rng.random_range(*low..*high)),
            Param::LogUniform { low, high } => {
                toml::Value::Float(rng.random_range(low.ln()..high.ln()).exp())
            }
            Param::Int { low, high } => toml::Value::Integer(rng.random_range(*low..=*high)),
            Param::Categorical { choices } => choices[rng.random_range(0..choices.len())].clone(),
        }
    }

    /// The lowest and highest values (the first and last choice), each with the key that set
    /// it, to check a space against the study's config before any trial runs.
    pub fn extremes(&self) -> [(String, toml::Value); 2] {
        match self {
            Param::Uniform { low, high } | Param::LogUniform { low, high } => [
                ("low".into(), toml::Value::Float(*low)),
                ("high".into(), toml::Value::Float(*high)),
            ],
            Param::Int { low, high } => [
                ("low".into(), toml::Value::Integer(*low)),
                ("high".into(), toml::Value::Integer(*high)),
            ],
            Param::Categorical { choices } => [
                ("choices[0]".into(), choices[0].clone()),
                (
                    format!("choices[{}]", choices.len() - 1),
                    choices[choices.len() - 1].clone(),
                ),
            ],
        }
    }
}

/// A finished trial as the sampler sees it: its point and its loss (lower is better).
pub struct Observation<'a> {
    /// The point.
    pub point: &'a Point,
    /// The loss.
    pub loss: f64,
}

/// Proposes trial `number`'s point: uniformly random for the first `startup` trials, then by
/// TPE from `observed` (in trial order), from a stream of `seed` and the trial number only, so
/// that one worker's search is the same on every rerun.
pub fn propose(
    params: &BTreeMap<String, Param>,
    seed: u64,
    number: usize,
    startup: usize,
    observed: &[Observation<'_>],
) -> anyhow::Result<Point> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(crate::runner::job_seed(
        seed,
        &format!("trial|{number}"),
    ));
    let mut point = Point::new();
    for (name, param) in params {
        let value = if number < startup || observed.is_empty() {
            param.random(&mut rng)
        } else {
            let estimator = match param {
                Param::Categorical { .. } => tpe::histogram_estimator(),
                _ => tpe::parzen_estimator(),
            };
            let mut tpe = tpe::TpeOptimizer::new(estimator, param.range()?);
            for o in observed {
                if let Some(x) = o.point.get(name).and_then(|v| param.coordinate(v)) {
                    tpe.tell(x, o.loss)
                        .map_err(|e| anyhow::anyhow!("{e}"))
                        .with_context(|| format!("telling TPE of {name}"))?;
                }
            }
            let x = tpe
                .ask(&mut rng)
                .map_err(|e| anyhow::anyhow!("{e}"))
                .with_context(|| format!("asking TPE for {name}"))?;
            param.value(x)
        };
        point.insert(name.clone(), value);
    }
    Ok(point)
}

/// Sets `value` at the dotted config key `name` (`ferl.lr_start`) of `config`, creating tables
/// on the way; a key that names no setting is left to the study config's own parser to refuse.
pub fn set(config: &mut toml::Table, name: &str, value: toml::Value) -> anyhow::Result<()> {
    let mut parts: Vec<&str> = name.split('.').collect();
    let Some(last) = parts.pop().filter(|p| !p.is_empty()) else {
        bail!("[tune.params] {name:?}: not a config key");
    };
    let mut table = config;
    for (depth, part) in parts.iter().enumerate() {
        if part.is_empty() {
            bail!("[tune.params] {name:?}: not a config key");
        }
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = entry.as_table_mut().with_context(|| {
            format!(
                "[tune.params] {name}: {} is a value, not a table",
                parts[..=depth].join(".")
            )
        })?;
    }
    table.insert(last.to_owned(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> BTreeMap<String, Param> {
        let mut p = BTreeMap::new();
        p.insert(
            "x".into(),
            Param::Uniform {
                low: -5.0,
                high: 5.0,
            },
        );
        p.insert(
            "lr".into(),
            Param::LogUniform {
                low: 1e-4,
                high: 1.0,
            },
        );
        p.insert("n".into(), Param::Int { low: 1, high: 4 });
        let choices = vec!["a".into(), "b".into(), "c".into()];
        p.insert("c".into(), Param::Categorical { choices });
        p
    }

    fn loss(point: &Point) -> f64 {
        let x = point["x"].as_float().unwrap_or_default();
        let lr = point["lr"].as_float().unwrap_or(1.0);
        let c = if point["c"].as_str() == Some("b") {
            0.0
        } else {
            1.0
        };
        (x - 1.0).powi(2) + (lr.log10() + 2.0).powi(2) + c
    }

    #[test]
    fn proposals_stay_in_range_and_repeat_for_a_seed() {
        let space = space();
        for n in 0..50 {
            let p = propose(&space, 7, n, 10, &[]).unwrap();
            assert_eq!(p, propose(&space, 7, n, 10, &[]).unwrap());
            for (name, param) in &space {
                assert!(param.coordinate(&p[name]).is_some(), "{name} = {}", p[name]);
            }
        }
    }

    #[test]
    fn tpe_beats_random_search_on_a_smooth_loss() {
        // 40 trials (10 random start-up ones) against 40 random draws, on 30 seeds; the optimum
        // is 0 at x = 1, lr = 1e-2, c = b. A sampler that learns nothing wins each seed with
        // probability 1/2: at least 20 wins of 30 has probability 0.049 under that null
        // (binomial), so this fails a sampler that does not learn 95 % of the time. The seeds are
        // fixed, so the outcome is too (measured: 22 wins, median best 0.09 against 0.48).
        let space = space();
        let (mut wins, mut tpe, mut random) = (0, Vec::new(), Vec::new());
        for seed in 0..30 {
            let mut points: Vec<Point> = Vec::new();
            for n in 0..40 {
                let losses: Vec<f64> = points.iter().map(loss).collect();
                let observed: Vec<Observation> = points
                    .iter()
                    .zip(&losses)
                    .map(|(point, &loss)| Observation { point, loss })
                    .collect();
                points.push(propose(&space, seed, n, 10, &observed).unwrap());
            }
            let best = points.iter().map(loss).fold(f64::INFINITY, f64::min);
            let drawn = (0..40)
                .map(|n| loss(&propose(&space, seed + 100, n, 40, &[]).unwrap()))
                .fold(f64::INFINITY, f64::min);
            wins += usize::from(best < drawn);
            tpe.push(best);
            random.push(drawn);
        }
        assert!(
            wins >= 20,
            "TPE better on {wins}/30 seeds: {tpe:?} against {random:?}"
        );
    }

    #[test]
    fn values_are_set_at_dotted_keys_and_bad_keys_are_named() {
        let mut t: toml::Table = toml::from_str("a = 1\n[ferl]\nlr = 0.1\n").unwrap();
        set(&mut t, "ferl.lr", toml::Value::Float(0.5)).unwrap();
        set(&mut t, "annealer.annealing.beta", toml::Value::Float(2.0)).unwrap();
        assert_eq!(t["ferl"]["lr"].as_float(), Some(0.5));
        assert_eq!(t["annealer"]["annealing"]["beta"].as_float(), Some(2.0));
        let err = set(&mut t, "a.b", toml::Value::Integer(1))
            .unwrap_err()
            .to_string();
        assert!(err.contains("a is a value, not a table"), "{err}");
        for bad in ["", "ferl.", ".lr", "ferl..lr"] {
            assert!(
                set(&mut t, bad, toml::Value::Integer(1)).is_err(),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn bad_ranges_are_refused_by_name() {
        for (param, text) in [
            (
                Param::Uniform {
                    low: 1.0,
                    high: 1.0,
                },
                "uniform needs",
            ),
            (
                Param::LogUniform {
                    low: 0.0,
                    high: 1.0,
                },
                "log-uniform needs",
            ),
            (
                Param::Uniform {
                    low: f64::NAN,
                    high: 1.0,
                },
                "uniform needs",
            ),
            (Param::Int { low: 3, high: 2 }, "int needs"),
            (
                Param::Categorical { choices: vec![] },
                "at least one choice",
            ),
            (
                Param::Categorical {
                    choices: vec![toml::Value::Array(vec![toml::Value::Array(vec![])])],
                },
                "flat array",
            ),
            (
                Param::Categorical {
                    choices: vec![toml::Value::Table(toml::Table::new())],
                },
                "flat array",
            ),
            (
                Param::Categorical {
                    choices: vec![1i64.into(), 2i64.into(), 1i64.into()],
                },
                "listed twice (choice 2)",
            ),
        ] {
            let err = param.check("ferl.tau").unwrap_err().to_string();
            assert!(err.contains("ferl.tau") && err.contains(text), "{err}");
        }
    }
}
