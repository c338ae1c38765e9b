//! The first budget at which an agent is near-perfect, with a bootstrap interval over its
//! instances: the paper's claim ("near-perfect after 50 interactions", DDPG "after about 70")
//! as one number per agent that a rerun can be held to.
//!
//! **Near-perfect**, defined once: over an algorithm's instances at a budget, the mean steps to
//! the objective within [`STEPS_MARGIN`] of the SVD correction's on the same initial states, and
//! at most [`MAX_FAILURES`] of the evaluation episodes failed.

use std::fmt::Write as _;

use rand::SeedableRng as _;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;

use super::{Algorithm, RunResult};
use crate::stats::{first_budget_meeting, mean};

/// How far above the SVD correction's mean steps a near-perfect agent may be.
pub const STEPS_MARGIN: f64 = 0.2;
/// The largest share of failed episodes a near-perfect agent may have.
pub const MAX_FAILURES: f64 = 0.01;
/// Bootstrap resamples of the instances.
const RESAMPLES: usize = 2000;

/// One algorithm's first near-perfect budget and its interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NearPerfect {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// The first budget meeting the definition over all its instances (`None`: none does).
    pub first: Option<usize>,
    /// The 2.5 and 97.5 percentiles of the first budget over resamples of the instances (each
    /// budget's instances resampled with replacement); `None`: beyond the largest budget.
    pub interval: (Option<usize>, Option<usize>),
}

/// `(mean steps, failure rate)` of one instance.
type Instance = (f64, f64);

fn meets(instances: &[Instance], svd_steps: f64) -> bool {
    let steps = mean(&instances.iter().map(|i| i.0).collect::<Vec<_>>());
    let failures = mean(&instances.iter().map(|i| i.1).collect::<Vec<_>>());
    !instances.is_empty() && steps <= svd_steps + STEPS_MARGIN && failures <= MAX_FAILURES
}

/// Every algorithm's first near-perfect budget, the bootstrap seeded by `seed`.
pub fn near_perfect(
    algorithms: &[Algorithm],
    results: &[RunResult],
    svd_steps: f64,
    seed: u64,
) -> Vec<NearPerfect> {
    algorithms
        .iter()
        .map(|&algorithm| {
            let mut budgets: Vec<usize> = results
                .iter()
                .filter(|r| r.key.algorithm == algorithm)
                .map(|r| r.key.interactions)
                .collect();
            budgets.sort_unstable();
            budgets.dedup();
            let groups: Vec<(usize, Vec<Instance>)> = budgets
                .iter()
                .map(|&b| {
                    let instances = results
                        .iter()
                        .filter(|r| r.key.algorithm == algorithm && r.key.interactions == b)
                        .map(|r| (r.evaluation.mean_steps, r.evaluation.failure_rate))
                        .collect();
                    (b, instances)
                })
                .collect();
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ algorithm as u64);
            let (first, interval) = first_budget_meeting(
                &groups,
                |instances| meets(instances, svd_steps),
                RESAMPLES,
                &mut rng,
            );
            NearPerfect {
                algorithm,
                first,
                interval,
            }
        })
        .collect()
}

/// The paper's first near-perfect budget for `algorithm`.
fn paper(algorithm: Algorithm) -> &'static str {
    match algorithm {
        Algorithm::Hybrid => "50",
        Algorithm::Ddpg => "about 70",
    }
}

/// The summary's section.
pub fn section(rows: &[NearPerfect], svd_steps: f64, largest: usize) -> String {
    let shown = |b: Option<usize>| b.map_or(format!("> {largest}"), |b| b.to_string());
    let mut text = format!(
        "\n## First near-perfect budget\n\nNear-perfect: over an agent's instances, mean steps at most {:.2} (the SVD correction's {svd_steps:.2} + {STEPS_MARGIN}) and at most {:.0} % failed episodes. The interval: 2.5 and 97.5 percentiles of the first such budget over {RESAMPLES} bootstrap resamples of each budget's instances.\n\n| agent | first near-perfect budget | 95 % interval | the paper |\n|---|---:|---:|---:|\n",
        svd_steps + STEPS_MARGIN,
        100.0 * MAX_FAILURES
    );
    for row in rows {
        let _ = writeln!(
            text,
            "| {} | {} | {} to {} | {} |",
            row.algorithm,
            shown(row.first),
            shown(row.interval.0),
            shown(row.interval.1),
            paper(row.algorithm)
        );
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(algorithm: Algorithm, interactions: usize, run: usize, steps: f64) -> RunResult {
        let mut r: RunResult = serde_json::from_str(
            r#"{"algorithm":"hybrid","interactions":1,"run":0,"mean_steps":1.0,"sd_steps":0.0,
            "failure_rate":0.0,"initial_rms_mm":3.0,"final_rms_mm":1.0,"steps_counts":[],
            "final_rms_counts":[],"initial_rms_counts":[],"episodes":1,"updates":1,
            "sampler_calls":0,"sampler_seconds":0.0,"seconds":0.0}"#,
        )
        .unwrap();
        r.key.algorithm = algorithm;
        r.key.interactions = interactions;
        r.key.run = run;
        r.evaluation.mean_steps = steps;
        r.evaluation.failure_rate = if steps > 1.5 { 0.1 } else { 0.0 };
        r
    }

    #[test]
    fn the_first_budget_and_its_interval_follow_the_instances() {
        // Hybrid: every instance near-perfect from 50. DDPG: at 70 one instance of four takes
        // 1.6 steps and fails 10 % of its episodes; the pooled steps pass ((3 x 1.0 + 1.6) / 4
        // = 1.15 <= 1.2), the pooled failures (2.5 %) do not.
        let mut results = Vec::new();
        for i in 0..4 {
            results.push(run(Algorithm::Hybrid, 30, i, 3.0));
            results.push(run(Algorithm::Hybrid, 50, i, 1.0));
            results.push(run(Algorithm::Hybrid, 70, i, 1.0));
            results.push(run(Algorithm::Ddpg, 30, i, 4.0));
            results.push(run(Algorithm::Ddpg, 70, i, if i == 0 { 1.6 } else { 1.0 }));
            results.push(run(Algorithm::Ddpg, 100, i, 1.0));
        }
        let rows = near_perfect(&[Algorithm::Hybrid, Algorithm::Ddpg], &results, 1.0, 7);
        assert_eq!(rows[0].first, Some(50));
        assert_eq!(rows[0].interval, (Some(50), Some(50)));
        assert_eq!(rows[1].first, Some(100));
        assert_eq!(rows[1].interval.1, Some(100));
        // Resamples without the odd instance pass at 70: (3/4)^4 = 32 % of them.
        assert_eq!(rows[1].interval.0, Some(70));
        let text = section(&rows, 1.0, 100);
        assert!(text.contains("| hybrid | 50 | 50 to 50 | 50 |"), "{text}");
        // No budget near-perfect: shown beyond the largest.
        let none = near_perfect(&[Algorithm::Ddpg], &results[..0], 1.0, 7);
        assert_eq!(none[0].first, None);
        assert!(section(&none, 1.0, 100).contains("| ddpg | > 100 | > 100 to > 100 |"));
    }
}
