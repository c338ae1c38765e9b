//! Anneal parameters as a user writes them (TOML), and their validation.

use serde::{Deserialize, Serialize};

use crate::error::{Result, SqaError, invalid};
use crate::schedule::Schedule;

/// What is annealed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Annealing {
    /// Simulated quantum annealing: fixed inverse temperature, transverse field `Gamma(t)`.
    TransverseField {
        /// Inverse temperature, fixed through the anneal.
        beta: f64,
        /// The transverse field at each step.
        gamma: Schedule,
    },
    /// Simulated annealing with a schedule of the inverse temperature `beta(t)` (one replica).
    InverseTemperature {
        /// The inverse temperature at each step.
        beta: Schedule,
    },
    /// Simulated annealing with a schedule of the temperature `kT(t)` (one replica); `kT = 0`
    /// accepts downhill and flat moves only.
    Temperature {
        /// The temperature at each step.
        temperature: Schedule,
    },
}

/// How the spins of a sweep are visited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SweepOrder {
    /// Every spin of every replica once, in order (replica by replica).
    #[default]
    Sequential,
    /// As many single-spin attempts as there are spins (of all replicas), each at a uniformly
    /// drawn site, with replacement: the simulated-annealing mode of the paper's annealer.
    RandomSite,
    /// Replica by replica, the spins in classes of mutually uncoupled spins (two for Chimera
    /// and other bipartite graphs, a greedy colouring otherwise), each class attempted eight
    /// spins at a time in vector lanes with a stream per lane: the fast order for one or a few
    /// reads of a sparse problem (a clamped QBM critic), where the other orders run one read
    /// per lane block. A different chain from `Sequential` (other order, other draws), with
    /// the same equilibrium.
    ColourClasses,
}

/// The arithmetic of the Metropolis kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Spins, fields and energy changes in `f64` (the default).
    #[default]
    F64,
    /// Spins, fields and energy changes in `f32`, 16 reads per 512-bit vector: about 1.5 times
    /// faster than `f64` on AVX-512. Decisions stay exactly libm's test for the `f32` energy
    /// change (see the crate docs); the fields accumulate `f32` rounding and are recomputed
    /// every 16 steps. A bias or coupling beyond `f32`'s range is an error.
    F32,
}

/// Parameters of an anneal, as loaded from TOML (unknown keys rejected). [`crate::Annealer::new`]
/// validates them.
///
/// ```
/// let params: sqa::AnnealParameters = toml::from_str(r#"
///     num_reads = 16
///     replicas = 5
///     steps = 100
///     [annealing]
///     type = "transverse-field"
///     beta = 0.5
///     gamma = { shape = "linear", start = 25.0, end = 0.5 }
/// "#)?;
/// let annealer = sqa::Annealer::new(params)?;
/// assert_eq!(annealer.parameters().replicas, 5);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnnealParameters {
    /// Independent reads per call.
    pub num_reads: usize,
    /// Trotter slices `N_r`; 1 for simulated annealing.
    pub replicas: usize,
    /// Annealing steps.
    pub steps: usize,
    /// Metropolis sweeps per annealing step.
    #[serde(default = "one")]
    pub sweeps_per_step: usize,
    /// How a sweep visits the spins.
    #[serde(default)]
    pub sweep: SweepOrder,
    /// Worker threads; 0 means all available cores. Results do not depend on it.
    #[serde(default)]
    pub threads: usize,
    /// What is annealed, and its schedule.
    pub annealing: Annealing,
    /// The kernels' arithmetic (`"f64"`, the default, or `"f32"`).
    #[serde(default)]
    pub precision: Precision,
}

fn one() -> usize {
    1
}

impl AnnealParameters {
    /// Parses and checks the shape of a TOML document (values are validated by
    /// [`crate::Annealer::new`]).
    pub fn from_toml(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| SqaError::Config(e.to_string()))
    }

    /// The paper code's FERL annealer as it really ran: one replica, so classical simulated
    /// annealing, `kT` from 41.41 on the logarithmic schedule fitted to 0 at step 180, 180
    /// steps of random-site sweeps, 16 reads.
    pub fn paper_ferl_simulated_annealing() -> Self {
        AnnealParameters {
            precision: Default::default(),
            num_reads: 16,
            replicas: 1,
            steps: 180,
            sweeps_per_step: 1,
            sweep: SweepOrder::RandomSite,
            threads: 1,
            annealing: Annealing::Temperature {
                temperature: Schedule::Logarithmic {
                    start: 41.41,
                    end: 0.0,
                },
            },
        }
    }
}

/// The per-step quantities the kernel needs, computed once from validated parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Step {
    /// Inverse temperature of the Metropolis test (may be `+inf` at `kT = 0`).
    pub beta: f64,
    /// Transverse field (0 for simulated annealing).
    pub gamma: f64,
    /// Replica coupling `w_plus` (0 for one replica).
    pub w_plus: f64,
}

/// Validates the parameters and lays out the schedule as one [`Step`] per annealing step.
pub(crate) fn plan(p: &AnnealParameters) -> Result<Vec<Step>> {
    for (field, value) in [
        ("num_reads", p.num_reads),
        ("replicas", p.replicas),
        ("steps", p.steps),
        ("sweeps_per_step", p.sweeps_per_step),
    ] {
        if value == 0 {
            return Err(invalid(field, "must be at least 1", 0));
        }
    }
    // Bounds that keep the step plan, the generators and the replica stacks allocatable (the
    // spins of all reads of one call are held at once); far above any anneal that finishes.
    for (field, value, most) in [
        ("num_reads", p.num_reads, 10_000_000),
        ("replicas", p.replicas, 100_000),
        ("steps", p.steps, 100_000_000),
        ("sweeps_per_step", p.sweeps_per_step, 1_000_000),
    ] {
        if value > most {
            return Err(invalid(field, &format!("must be at most {most}"), value));
        }
    }
    match &p.annealing {
        Annealing::TransverseField { beta, gamma } => {
            if !(beta.is_finite() && *beta > 0.0) {
                return Err(invalid(
                    "annealing.beta",
                    "must be positive and finite",
                    beta,
                ));
            }
            let gammas = non_negative(gamma, p.steps, "annealing.gamma")?;
            Ok(gammas
                .iter()
                .map(|&g| Step {
                    beta: *beta,
                    gamma: g,
                    w_plus: ising_model::replica_coupling(*beta, g, p.replicas),
                })
                .collect())
        }
        Annealing::InverseTemperature { beta } => {
            classical_only(p)?;
            let betas = non_negative(beta, p.steps, "annealing.beta")?;
            Ok(betas
                .into_iter()
                .map(|beta| Step {
                    beta,
                    gamma: 0.0,
                    w_plus: 0.0,
                })
                .collect())
        }
        Annealing::Temperature { temperature } => {
            classical_only(p)?;
            let temps = non_negative(temperature, p.steps, "annealing.temperature")?;
            Ok(temps
                .into_iter()
                .map(|kt| Step {
                    beta: 1.0 / kt,
                    gamma: 0.0,
                    w_plus: 0.0,
                })
                .collect())
        }
    }
}

/// The schedule's values, each required to be non-negative (the error names the step).
fn non_negative(schedule: &Schedule, steps: usize, field: &str) -> Result<Vec<f64>> {
    let ends = schedule.ends();
    let named = ends.map_or_else(Vec::new, |(start, end)| {
        vec![("start", start), ("end", end)]
    });
    for (end_name, value) in named {
        if value < 0.0 {
            return Err(invalid(
                &format!("{field}.{end_name}"),
                "must be non-negative",
                value,
            ));
        }
    }
    let values = schedule.values(steps, field)?;
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        let shape = ends.map_or_else(String::new, |(start, end)| {
            format!(" (start = {start:e}, end = {end:e})")
        });
        return Err(invalid(
            &format!("{field}{shape}"),
            "must give a finite value at every step",
            format!("{} at step {i}", values[i]),
        ));
    }
    match values.iter().position(|v| *v < 0.0) {
        Some(i) => Err(invalid(
            &format!("{field} (step {i})"),
            "must be non-negative",
            values[i],
        )),
        None => Ok(values),
    }
}

fn classical_only(p: &AnnealParameters) -> Result<()> {
    if p.replicas != 1 {
        return Err(invalid(
            "replicas",
            "must be 1 for simulated annealing (a temperature or beta schedule)",
            p.replicas,
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quantum() -> AnnealParameters {
        AnnealParameters {
            precision: Default::default(),
            num_reads: 4,
            replicas: 5,
            steps: 10,
            sweeps_per_step: 1,
            sweep: SweepOrder::Sequential,
            threads: 1,
            annealing: Annealing::TransverseField {
                beta: 0.5,
                gamma: Schedule::Linear {
                    start: 25.0,
                    end: 0.5,
                },
            },
        }
    }

    #[test]
    fn toml_round_trip_and_unknown_keys() {
        let p = quantum();
        let text = toml::to_string(&p).unwrap();
        assert_eq!(AnnealParameters::from_toml(&text).unwrap(), p);
        let err = AnnealParameters::from_toml(&format!("{text}\nsweeps = 3\n")).unwrap_err();
        assert!(err.to_string().contains("sweeps"), "{err}");
        let bad = text.replace("shape = \"linear\"", "shape = \"linear\"\nstep = 2");
        let err = AnnealParameters::from_toml(&bad).unwrap_err();
        assert!(err.to_string().contains("step"), "{err}");
        let sa = AnnealParameters::paper_ferl_simulated_annealing();
        let text = toml::to_string(&sa).unwrap();
        assert!(
            text.contains("random-site") && text.contains("logarithmic"),
            "{text}"
        );
        assert_eq!(AnnealParameters::from_toml(&text).unwrap(), sa);
    }

    #[test]
    fn validation_names_the_field() {
        type Mutation = Box<dyn Fn(&mut AnnealParameters)>;
        let cases: Vec<(Mutation, &str)> = vec![
            (Box::new(|p| p.num_reads = 0), "num_reads"),
            (Box::new(|p| p.replicas = 0), "replicas"),
            (Box::new(|p| p.steps = 0), "steps"),
            (Box::new(|p| p.sweeps_per_step = 0), "sweeps_per_step"),
            (
                Box::new(|p| {
                    p.annealing = Annealing::TransverseField {
                        beta: -1.0,
                        gamma: Schedule::Linear {
                            start: 1.0,
                            end: 0.0,
                        },
                    }
                }),
                "annealing.beta",
            ),
            (
                Box::new(|p| {
                    p.annealing = Annealing::TransverseField {
                        beta: 1.0,
                        gamma: Schedule::Linear {
                            start: 1.0,
                            end: -1.0,
                        },
                    }
                }),
                "annealing.gamma.end",
            ),
            (
                Box::new(|p| {
                    p.annealing = Annealing::Temperature {
                        temperature: Schedule::Linear {
                            start: 1.0,
                            end: 0.0,
                        },
                    }
                }),
                "replicas",
            ),
        ];
        for (mutate, field) in cases {
            let mut p = quantum();
            mutate(&mut p);
            let err = plan(&p).unwrap_err();
            assert!(err.to_string().starts_with(field), "{field}: {err}");
        }
        // Sizes that could not be allocated are refused by name before anything is.
        for field in ["steps", "num_reads", "replicas"] {
            let mut p = quantum();
            match field {
                "steps" => p.steps = usize::MAX,
                "num_reads" => p.num_reads = 1 << 40,
                _ => p.replicas = 1 << 40,
            }
            let err = plan(&p).unwrap_err();
            assert!(err.to_string().starts_with(field), "{field}: {err}");
        }
    }

    #[test]
    fn temperature_zero_is_infinite_beta() {
        let mut p = quantum();
        p.replicas = 1;
        p.annealing = Annealing::Temperature {
            temperature: Schedule::Linear {
                start: 2.0,
                end: 0.0,
            },
        };
        let steps = plan(&p).unwrap();
        assert_eq!(steps[0].beta, 0.5);
        assert_eq!(steps[9].beta, f64::INFINITY);
        assert!(steps.iter().all(|s| s.w_plus == 0.0));
    }
}
