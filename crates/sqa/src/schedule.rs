//! Annealing schedules: the value of the annealed parameter (transverse field, inverse
//! temperature or temperature) at each annealing step.

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// How a parameter moves from `start` to `end` over the annealing steps `t = 0 .. steps - 1`.
///
/// ```
/// use sqa::Schedule;
/// let linear = Schedule::Linear { start: 3.0, end: 1.0 }.values(3, "gamma")?;
/// assert_eq!(linear, vec![3.0, 2.0, 1.0]);
/// # Ok::<(), sqa::SqaError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Schedule {
    /// Evenly spaced, both ends included (`numpy.linspace`).
    Linear {
        /// Value at the first step.
        start: f64,
        /// Value at the last step.
        end: f64,
    },
    /// Evenly spaced in the logarithm, both ends included (`numpy.geomspace`); both ends must
    /// be positive.
    Geometric {
        /// Value at the first step.
        start: f64,
        /// Value at the last step.
        end: f64,
    },
    /// `c / ln(t + 2) + d` with `c`, `d` fitted to `start` at `t = 0` and `end` at
    /// `t = steps`, evaluated at `t = 0 .. steps - 1`: the schedule of the paper's code, whose
    /// last step therefore stays slightly above `end`.
    Logarithmic {
        /// Value at `t = 0`.
        start: f64,
        /// Value the fit reaches at `t = steps`.
        end: f64,
    },
    /// `c / sqrt(t + 1) + d`, fitted like [`Schedule::Logarithmic`] (also in the paper's code).
    Sqrt {
        /// Value at `t = 0`.
        start: f64,
        /// Value the fit reaches at `t = steps`.
        end: f64,
    },
    /// One value per annealing step, given.
    Values {
        /// The values; there must be exactly `steps` of them.
        values: Vec<f64>,
    },
}

impl Schedule {
    /// `(start, end)` of a shaped schedule (`None` for given values).
    pub fn ends(&self) -> Option<(f64, f64)> {
        match *self {
            Schedule::Linear { start, end }
            | Schedule::Geometric { start, end }
            | Schedule::Logarithmic { start, end }
            | Schedule::Sqrt { start, end } => Some((start, end)),
            Schedule::Values { .. } => None,
        }
    }

    /// The value at every step; `field` names the schedule in error messages.
    pub fn values(&self, steps: usize, field: &str) -> Result<Vec<f64>> {
        if steps == 0 {
            return Err(invalid("steps", "must be at least 1", 0));
        }
        let ends = |start: f64, end: f64| -> Result<()> {
            for (name, v) in [("start", start), ("end", end)] {
                if !v.is_finite() {
                    return Err(invalid(&format!("{field}.{name}"), "must be finite", v));
                }
            }
            Ok(())
        };
        let at = |t: usize| t as f64;
        let last = (steps - 1).max(1) as f64;
        let values: Vec<f64> = match *self {
            Schedule::Linear { start, end } => {
                ends(start, end)?;
                (0..steps)
                    .map(|t| start + (end - start) * at(t) / last)
                    .collect()
            }
            Schedule::Geometric { start, end } => {
                ends(start, end)?;
                for (name, v) in [("start", start), ("end", end)] {
                    if v <= 0.0 {
                        return Err(invalid(
                            &format!("{field}.{name}"),
                            "must be positive for a geometric schedule",
                            v,
                        ));
                    }
                }
                let ratio = (end / start).ln();
                (0..steps)
                    .map(|t| start * (ratio * at(t) / last).exp())
                    .collect()
            }
            Schedule::Logarithmic { start, end } => {
                ends(start, end)?;
                let shape = |t: f64| 1.0 / (t + 2.0).ln();
                fitted(start, end, steps, shape)
            }
            Schedule::Sqrt { start, end } => {
                ends(start, end)?;
                fitted(start, end, steps, |t| 1.0 / (t + 1.0).sqrt())
            }
            Schedule::Values { ref values } => {
                if values.len() != steps {
                    return Err(invalid(
                        &format!("{field}.values"),
                        &format!("must have one value per step ({steps})"),
                        format!("{} values", values.len()),
                    ));
                }
                if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                    return Err(invalid(
                        &format!("{field}.values[{i}]"),
                        "must be finite",
                        values[i],
                    ));
                }
                values.clone()
            }
        };
        Ok(values)
    }
}

/// `c shape(t) + d` through `(0, start)` and `(steps, end)`, at `t = 0 .. steps - 1`.
fn fitted(start: f64, end: f64, steps: usize, shape: impl Fn(f64) -> f64) -> Vec<f64> {
    let c = (end - start) / (shape(steps as f64) - shape(0.0));
    let d = start - c * shape(0.0);
    (0..steps).map(|t| c * shape(t as f64) + d).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_reach_their_ends() {
        let g = Schedule::Geometric {
            start: 8.0,
            end: 1.0,
        }
        .values(4, "beta")
        .unwrap();
        for (a, b) in g.iter().zip([8.0, 4.0, 2.0, 1.0]) {
            assert!((a - b).abs() < 1e-12, "{g:?}");
        }
        assert_eq!(
            Schedule::Linear {
                start: 2.0,
                end: 0.0
            }
            .values(1, "x")
            .unwrap(),
            vec![2.0]
        );
        // The paper's FERL schedule: kT 41.41 at t = 0, fitted to 0 at t = 180.
        let log = Schedule::Logarithmic {
            start: 41.41,
            end: 0.0,
        }
        .values(180, "kT")
        .unwrap();
        assert!((log[0] - 41.41).abs() < 1e-12);
        let c = -41.41 / (1.0 / 182f64.ln() - 1.0 / 2f64.ln());
        let expected_last = c / 181f64.ln() + 41.41 - c / 2f64.ln();
        assert!(
            (log[179] - expected_last).abs() < 1e-12 && log[179] > 0.0,
            "{}",
            log[179]
        );
        assert!(log.windows(2).all(|w| w[1] < w[0]));
        let sqrt = Schedule::Sqrt {
            start: 4.0,
            end: 1.0,
        }
        .values(3, "g")
        .unwrap();
        assert!((sqrt[0] - 4.0).abs() < 1e-12 && sqrt[2] > 1.0);
    }

    #[test]
    fn bad_schedules_name_their_field() {
        let err = Schedule::Geometric {
            start: 0.0,
            end: 1.0,
        }
        .values(3, "beta")
        .unwrap_err();
        assert!(err.to_string().starts_with("beta.start"), "{err}");
        let err = Schedule::Linear {
            start: f64::NAN,
            end: 1.0,
        }
        .values(3, "gamma")
        .unwrap_err();
        assert!(err.to_string().starts_with("gamma.start"), "{err}");
        let err = Schedule::Values { values: vec![1.0] }
            .values(3, "gamma")
            .unwrap_err();
        assert!(err.to_string().contains("one value per step (3)"), "{err}");
        let err = Schedule::Values {
            values: vec![1.0, f64::INFINITY],
        }
        .values(2, "g")
        .unwrap_err();
        assert!(err.to_string().starts_with("g.values[1]"), "{err}");
    }
}
