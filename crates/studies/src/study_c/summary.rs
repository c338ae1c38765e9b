//! Study C's report: per task, each agent's returns (and goal rate) at every budget, its first
//! budget meeting the task's threshold with a bootstrap interval over the instances, and the
//! ratio of DDPG's first budget to the hybrid agent's, the study's answer.

use std::fmt::Write as _;

use rand::SeedableRng as _;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;

use super::{Algorithm, Evaluation, RunResult, StudyConfig, Task};
use crate::plot::{Panel, Series};
use crate::stats::{
    bootstrap_first_budgets, budget_interval, first_budget, mean_and_stderr, quantile_index,
};

/// Bootstrap resamples of the instances.
const RESAMPLES: usize = 2000;

/// One agent at one budget of one task, over its instances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The task.
    pub task: Task,
    /// The agent.
    pub algorithm: Algorithm,
    /// Its budget.
    pub interactions: usize,
    /// Instances.
    pub instances: usize,
    /// Mean over instances of the mean return.
    pub mean_return: f64,
    /// Its standard error over the instances.
    pub return_stderr: f64,
    /// Mean over instances of the goal rate.
    pub goal_rate: f64,
    /// Its standard error over the instances.
    pub goal_stderr: f64,
    /// Mean episode length.
    pub mean_steps: f64,
    /// Mean wall time of an instance (training and evaluation), s.
    pub seconds: f64,
}

/// One agent's first budget meeting its task's threshold.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Threshold {
    /// The task.
    pub task: Task,
    /// The agent.
    pub algorithm: Algorithm,
    /// The first budget meeting it over all instances (`None`: none does).
    pub first: Option<usize>,
    /// 2.5 and 97.5 percentiles of the first budget over the bootstrap (`None`: beyond the
    /// largest budget).
    pub interval: (Option<usize>, Option<usize>),
}

/// The answer for one task: DDPG's first budget over the hybrid agent's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ratio {
    /// The task.
    pub task: Task,
    /// The ratio of the first budgets (`None`: either agent meets the threshold at no budget).
    pub ratio: Option<f64>,
    /// 2.5 and 97.5 percentiles over the bootstrap (the two agents' instances resampled
    /// independently); infinite where DDPG meets the threshold at no budget and the hybrid does,
    /// 0 the other way round; resamples where neither does are left out.
    pub interval: (f64, f64),
    /// Resamples where neither agent met the threshold.
    pub neither: usize,
}

/// Everything the report shows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Per task, agent and budget.
    pub rows: Vec<Row>,
    /// Per task and agent.
    pub thresholds: Vec<Threshold>,
    /// Per task where both agents ran.
    pub ratios: Vec<Ratio>,
}

/// The budgets of `task` for `algorithm`, ascending, each with its instances.
fn groups(
    results: &[RunResult],
    task: Task,
    algorithm: Algorithm,
) -> Vec<(usize, Vec<&RunResult>)> {
    let mut by_budget: std::collections::BTreeMap<usize, Vec<&RunResult>> = Default::default();
    for r in results
        .iter()
        .filter(|r| r.key.task == task && r.key.algorithm == algorithm)
    {
        by_budget.entry(r.key.interactions).or_default().push(r);
    }
    by_budget.into_iter().collect()
}

/// One budget's row from its instances.
fn row(task: Task, algorithm: Algorithm, interactions: usize, runs: &[&RunResult]) -> Row {
    let of =
        |f: fn(&RunResult) -> f64| mean_and_stderr(&runs.iter().map(|r| f(r)).collect::<Vec<_>>());
    let (mean_return, return_stderr) = of(|r| r.evaluation.mean_return);
    let (goal_rate, goal_stderr) = of(|r| r.evaluation.goal_rate);
    Row {
        task,
        algorithm,
        interactions,
        instances: runs.len(),
        mean_return,
        return_stderr,
        goal_rate,
        goal_stderr,
        mean_steps: of(|r| r.evaluation.mean_steps).0,
        seconds: of(|r| r.seconds).0,
    }
}

/// The report of `results`, the bootstrap seeded by the study seed.
pub(super) fn summarise(config: &StudyConfig, results: &[RunResult]) -> Summary {
    let mut summary = Summary {
        rows: Vec::new(),
        thresholds: Vec::new(),
        ratios: Vec::new(),
    };
    for &task in &config.tasks {
        let meets = |e: &[Evaluation]| task.meets(e);
        // Per agent: its first budget and its resampled first budgets.
        let mut firsts = Vec::new();
        for &algorithm in &config.algorithms {
            let by_budget = groups(results, task, algorithm);
            for (interactions, runs) in &by_budget {
                summary.rows.push(row(task, algorithm, *interactions, runs));
            }
            let evaluations: Vec<(usize, Vec<Evaluation>)> = by_budget
                .iter()
                .map(|(b, runs)| (*b, runs.iter().map(|r| r.evaluation).collect()))
                .collect();
            let seed = config.settings.seed ^ (algorithm as u64) ^ ((task as u64) << 8);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let resampled = bootstrap_first_budgets(&evaluations, meets, RESAMPLES, &mut rng);
            let first = first_budget(&evaluations, meets);
            summary.thresholds.push(Threshold {
                task,
                algorithm,
                first,
                interval: budget_interval(&resampled),
            });
            firsts.push((algorithm, first, resampled));
        }
        let of = |a: Algorithm| firsts.iter().find(|(x, ..)| *x == a);
        if let (Some(hybrid), Some(ddpg)) = (of(Algorithm::Hybrid), of(Algorithm::Ddpg)) {
            summary
                .ratios
                .push(ratio(task, hybrid.1, ddpg.1, &hybrid.2, &ddpg.2));
        }
    }
    summary
}

/// The ratio of DDPG's first budget to the hybrid agent's, and its bootstrap interval from the
/// two agents' resampled first budgets, paired resample by resample.
fn ratio(
    task: Task,
    hybrid: Option<usize>,
    ddpg: Option<usize>,
    hybrid_resampled: &[Option<usize>],
    ddpg_resampled: &[Option<usize>],
) -> Ratio {
    let mut ratios: Vec<f64> = hybrid_resampled
        .iter()
        .zip(ddpg_resampled)
        .filter_map(|pair| match pair {
            (Some(h), Some(d)) => Some(*d as f64 / *h as f64),
            (Some(_), None) => Some(f64::INFINITY),
            (None, Some(_)) => Some(0.0),
            (None, None) => None,
        })
        .collect();
    let neither = hybrid_resampled.len() - ratios.len();
    ratios.sort_by(f64::total_cmp);
    let at = |q: f64| {
        ratios
            .get(quantile_index(q, ratios.len()))
            .copied()
            .unwrap_or(f64::NAN)
    };
    Ratio {
        task,
        ratio: hybrid.zip(ddpg).map(|(h, d)| d as f64 / h as f64),
        interval: (at(0.025), at(0.975)),
        neither,
    }
}

/// A budget, or "> largest" for none.
fn budget(b: Option<usize>, largest: usize) -> String {
    b.map_or(format!("> {largest}"), |b| b.to_string())
}

/// A ratio or an interval end.
fn ratio_text(r: f64) -> String {
    if r.is_infinite() {
        "inf".into()
    } else if r.is_nan() {
        "-".into()
    } else {
        format!("{r:.2}")
    }
}

impl Summary {
    /// The report in Markdown.
    pub fn markdown(&self, config: &StudyConfig) -> String {
        let mut text = format!(
            "# Study C: does the hybrid actor-critic's advantage grow with nonlinear dynamics?\n\n\
             {} instances per task, agent and budget; each evaluated noise-free on the same {} \
             initial states; sampler `{:?}`, study seed {}. Intervals: 95 % (1.96 standard \
             errors over the instances in the tables; 2.5 and 97.5 percentiles of {RESAMPLES} \
             bootstrap resamples of each budget's instances for the first budgets and ratios).\n",
            config.settings.runs,
            config.evaluation_episodes,
            config.settings.sampler,
            config.settings.seed
        );
        for &task in &config.tasks {
            let largest = config
                .interactions
                .of(task)
                .iter()
                .copied()
                .max()
                .unwrap_or(0);
            let _ = write!(
                text,
                "\n## {task} (`{}`)\n\nThreshold: {}.\n\n| agent | interactions | instances | mean return | 95 % CI | goal rate | mean episode length | s per instance |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
                task.gymnasium_id(),
                task.threshold()
            );
            for row in self.rows.iter().filter(|r| r.task == task) {
                let _ = writeln!(
                    text,
                    "| {} | {} | {} | {:.1} | +- {:.1} | {:.1} % | {:.1} | {:.1} |",
                    row.algorithm,
                    row.interactions,
                    row.instances,
                    row.mean_return,
                    1.96 * row.return_stderr,
                    100.0 * row.goal_rate,
                    row.mean_steps,
                    row.seconds
                );
            }
            text.push_str("\n| agent | first budget meeting the threshold | 95 % interval |\n|---|---:|---:|\n");
            for t in self.thresholds.iter().filter(|t| t.task == task) {
                let _ = writeln!(
                    text,
                    "| {} | {} | {} to {} |",
                    t.algorithm,
                    budget(t.first, largest),
                    budget(t.interval.0, largest),
                    budget(t.interval.1, largest)
                );
            }
        }
        if !self.ratios.is_empty() {
            text.push_str("\n## The answer: DDPG's first budget over the hybrid agent's\n\nAbove 1: the hybrid agent needs fewer interactions.\n\n| task | ratio | 95 % interval | resamples where neither met it |\n|---|---:|---:|---:|\n");
            for r in &self.ratios {
                let met = |a: Algorithm| {
                    self.thresholds
                        .iter()
                        .any(|t| t.task == r.task && t.algorithm == a && t.first.is_some())
                };
                let point = match (r.ratio, met(Algorithm::Hybrid), met(Algorithm::Ddpg)) {
                    (Some(ratio), ..) => ratio_text(ratio),
                    (None, true, false) => "inf (only the hybrid meets it)".into(),
                    (None, false, true) => "0 (only DDPG meets it)".into(),
                    (None, ..) => "- (neither meets it)".into(),
                };
                let _ = writeln!(
                    text,
                    "| {} | {} | {} to {} | {} of {RESAMPLES} |",
                    r.task,
                    point,
                    ratio_text(r.interval.0),
                    ratio_text(r.interval.1),
                    r.neither
                );
            }
        }
        text
    }

    /// Per task, the threshold's metric (Pendulum: mean return; MountainCar: goal rate, %)
    /// against interactions, 95 % intervals over the instances, the threshold dashed.
    pub fn convergence_svg(&self) -> anyhow::Result<String> {
        let mut tasks: Vec<Task> = self.rows.iter().map(|r| r.task).collect();
        tasks.dedup();
        let panels: Vec<(Panel, Option<(String, f64)>)> = tasks
            .iter()
            .map(|&task| {
                let series = [Algorithm::Hybrid, Algorithm::Ddpg]
                    .into_iter()
                    .filter_map(|algorithm| {
                        let points: Vec<(f64, f64, f64)> = self
                            .rows
                            .iter()
                            .filter(|r| r.task == task && r.algorithm == algorithm)
                            .map(|r| {
                                let x = r.interactions as f64;
                                match task {
                                    Task::Pendulum => (x, r.mean_return, 1.96 * r.return_stderr),
                                    Task::MountainCar => {
                                        (x, 100.0 * r.goal_rate, 196.0 * r.goal_stderr)
                                    }
                                }
                            })
                            .collect();
                        (!points.is_empty()).then(|| Series {
                            label: algorithm.to_string(),
                            points,
                        })
                    })
                    .collect();
                let (title, reference) = match task {
                    Task::Pendulum => ("Pendulum-v1: mean return", super::PENDULUM_RETURN),
                    Task::MountainCar => (
                        "MountainCarContinuous-v0: goal rate (%)",
                        100.0 * super::MOUNTAIN_CAR_GOALS,
                    ),
                };
                (
                    Panel {
                        title: title.into(),
                        series,
                    },
                    Some(("threshold".to_owned(), reference)),
                )
            })
            .collect();
        crate::plot::linear_panels(&panels, "agent-environment interactions", "")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study_c::RunKey;

    fn result(algorithm: Algorithm, interactions: usize, run: usize, ret: f64) -> RunResult {
        RunResult {
            key: RunKey {
                task: Task::Pendulum,
                algorithm,
                interactions,
                run,
            },
            evaluation: Evaluation {
                mean_return: ret,
                sd_return: 0.0,
                goal_rate: 0.0,
                mean_steps: 200.0,
            },
            episodes: 1,
            updates: 1,
            sampler_calls: 0,
            sampler_seconds: 0.0,
            qpu_access_seconds: 0.0,
            seconds: 1.0,
        }
    }

    #[test]
    fn the_first_budgets_and_their_ratio_follow_the_instances() {
        let config: StudyConfig = crate::kind::load::<crate::study_c::Kind>(
            &std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../configs/study-c.toml"),
        )
        .unwrap();
        let mut config = config;
        config.tasks = vec![Task::Pendulum];
        // The hybrid agent is past -200 from 2000 interactions on, DDPG from 5000, every
        // instance alike: the ratio is 2.5 and every resample agrees.
        let mut results = Vec::new();
        for run in 0..5 {
            for (b, hybrid, ddpg) in [
                (1000, -900.0, -1200.0),
                (2000, -150.0, -800.0),
                (5000, -140.0, -160.0),
            ] {
                results.push(result(Algorithm::Hybrid, b, run, hybrid));
                results.push(result(Algorithm::Ddpg, b, run, ddpg));
            }
        }
        let summary = summarise(&config, &results);
        let first = |a: Algorithm| {
            summary
                .thresholds
                .iter()
                .find(|t| t.algorithm == a)
                .unwrap()
        };
        assert_eq!(first(Algorithm::Hybrid).first, Some(2000));
        assert_eq!(first(Algorithm::Hybrid).interval, (Some(2000), Some(2000)));
        assert_eq!(first(Algorithm::Ddpg).first, Some(5000));
        assert_eq!(summary.ratios[0].ratio, Some(2.5));
        assert_eq!(summary.ratios[0].interval, (2.5, 2.5));
        // DDPG at 2000 nearer, one instance past the threshold (-100, four at -300): the pooled
        // mean (-260) stays below it, but resamples drawing the good one three or more times
        // out of five (5.8 % of them) cross it, so the interval widens down to a ratio of 1.
        for r in &mut results {
            if r.key.algorithm == Algorithm::Ddpg && r.key.interactions == 2000 {
                r.evaluation.mean_return = if r.key.run == 0 { -100.0 } else { -300.0 };
            }
        }
        let summary = summarise(&config, &results);
        assert_eq!(summary.ratios[0].ratio, Some(2.5));
        assert_eq!(summary.ratios[0].interval.0, 1.0);
        // No budget meets it for DDPG: the ratio is unknown and the report says "> 5000".
        let never: Vec<RunResult> = results
            .iter()
            .cloned()
            .map(|mut r| {
                if r.key.algorithm == Algorithm::Ddpg {
                    r.evaluation.mean_return = -1000.0;
                }
                r
            })
            .collect();
        let summary = summarise(&config, &never);
        assert_eq!(summary.ratios[0].ratio, None);
        assert_eq!(summary.ratios[0].interval, (f64::INFINITY, f64::INFINITY));
        let text = summary.markdown(&config);
        assert!(
            text.contains("| ddpg | > 10000 | > 10000 to > 10000 |"),
            "{text}"
        );
        assert!(
            text.contains("| pendulum | inf (only the hybrid meets it) |"),
            "{text}"
        );
    }
}
