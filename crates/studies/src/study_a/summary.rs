//! Study A's summary: mean optimality per setting under both metrics, steps to reliably reach
//! 100 %, the Markdown tables beside the paper's and the paper code's numbers, and the plots'
//! data.

use std::fmt::Write as _;

use serde::Serialize;

use super::{Algorithm, Observation, RunResult, StudyConfig, algorithms, dqn_weights, label};

/// A mean over runs and its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Standard error of the mean.
    pub se: f64,
}

impl Stat {
    fn of(values: &[f64]) -> Stat {
        let (mean, se) = crate::stats::mean_and_stderr(values);
        Stat { mean, se }
    }
}

/// One setting of the study: an algorithm, a replay setting and a training length.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Replay on or off.
    pub replay: bool,
    /// Training steps.
    pub steps: usize,
    /// Runs finished.
    pub runs: usize,
    /// The paper's metric: fewest steps to the objective.
    pub optimality: Stat,
    /// The exactly solved MDP's optimal action.
    pub return_optimality: Stat,
}

/// The two metrics of a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Fewest steps to the objective (the paper's).
    Paper,
    /// The MDP's return-optimal action.
    Return,
}

impl Row {
    fn stat(&self, metric: Metric) -> Stat {
        match metric {
            Metric::Paper => self.optimality,
            Metric::Return => self.return_optimality,
        }
    }
}

/// Every setting's statistics.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// One row per setting with runs.
    pub rows: Vec<Row>,
}

pub(super) fn summarise(config: &StudyConfig, results: &[RunResult]) -> Summary {
    let mut rows = Vec::new();
    for plan in algorithms(config) {
        for &replay in &plan.replay {
            for &steps in plan.steps(replay) {
                let runs: Vec<&RunResult> = results
                    .iter()
                    .filter(|r| {
                        let k = &r.key;
                        k.algorithm == plan.name && k.replay == replay && k.steps == steps
                    })
                    .collect();
                if runs.is_empty() {
                    continue;
                }
                let paper: Vec<f64> = runs.iter().map(|r| r.optimality).collect();
                let mdp: Vec<f64> = runs.iter().map(|r| r.return_optimality).collect();
                rows.push(Row {
                    algorithm: plan.name.clone(),
                    replay,
                    steps,
                    runs: runs.len(),
                    optimality: Stat::of(&paper),
                    return_optimality: Stat::of(&mdp),
                });
            }
        }
    }
    Summary { rows }
}

/// One training length of the paper authors' code as re-run: the mean optimality over its runs
/// and their standard deviation.
struct AuthorsCodePoint {
    steps: usize,
    mean: f64,
    sd: f64,
}

const fn point(steps: usize, mean: f64, sd: f64) -> AuthorsCodePoint {
    AuthorsCodePoint { steps, mean, sd }
}

/// The paper authors' code re-run on this kind of machine (FERL with replay, continuous
/// variant, `run_ferl.py` settings, 10 runs, their optimality helper fed the flattened states,
/// 100 random states).
const AUTHORS_CODE: &[AuthorsCodePoint] = &[
    point(3, 0.53, 0.15),
    point(5, 0.65, 0.15),
    point(10, 0.89, 0.10),
    point(20, 1.0, 0.0),
    point(50, 1.0, 0.0),
];

/// The paper's steps to reliably reach 100 % (Fig. 6; the appendix for the binary variant), for
/// its two agents, as the summary quotes them.
fn paper_steps(variant: Observation, algorithm: &Algorithm, replay: bool) -> Option<&'static str> {
    use Observation::{Binary, Continuous};
    Some(match (variant, algorithm, replay) {
        (Continuous, Algorithm::Ferl, true) => "10",
        (Continuous, Algorithm::Dqn, true) => "380",
        (Continuous, Algorithm::Ferl, false) => "~100 (10x replay gain)",
        (Continuous, Algorithm::Dqn, false) => "~150000 (400x replay gain)",
        (Binary, Algorithm::Ferl, _) => "~100",
        (Binary, Algorithm::Dqn, _) => "~220",
        _ => return None,
    })
}

/// The row of the authors' code as re-run (FERL with replay, continuous variant).
fn authors_code_row(text: &mut String, columns: &[usize]) {
    text.push_str(
        "| the authors' code, re-run: FERL, with replay (10 runs; mean +- standard deviation) |",
    );
    for c in columns {
        match AUTHORS_CODE.iter().find(|p| p.steps == *c) {
            Some(p) => {
                let _ = write!(text, " {:.0} +- {:.0} % |", 100.0 * p.mean, 100.0 * p.sd);
            }
            None => text.push_str(" - |"),
        }
    }
    text.push_str(" 20 (100 % at 20 and 50) |\n");
}

/// The training lengths the summary tables show.
const COLUMNS: &[usize] = &[3, 5, 10, 20, 40];

impl Summary {
    fn rows_of<'a>(
        &'a self,
        algorithm: &'a Algorithm,
        replay: bool,
    ) -> impl Iterator<Item = &'a Row> {
        self.rows
            .iter()
            .filter(move |r| r.algorithm == *algorithm && r.replay == replay)
    }

    /// The shortest training length from which every run (and every longer length's) reached
    /// 100 % under `metric`: "reliably reaches 100 %".
    pub fn reliable_steps(
        &self,
        algorithm: &Algorithm,
        replay: bool,
        metric: Metric,
    ) -> Option<usize> {
        let rows: Vec<&Row> = self.rows_of(algorithm, replay).collect();
        let mut answer = None;
        for row in rows.iter().rev() {
            if row.stat(metric).mean >= 1.0 - 1e-12 {
                answer = Some(row.steps);
            } else {
                break;
            }
        }
        answer
    }

    pub(super) fn panels(&self, config: &StudyConfig) -> Vec<crate::plot::Panel> {
        [true, false]
            .into_iter()
            .map(|replay| crate::plot::Panel {
                title: if replay {
                    "with experience replay".into()
                } else {
                    "without experience replay".into()
                },
                series: config
                    .algorithms
                    .iter()
                    .map(|a| crate::plot::Series {
                        label: label(config, a),
                        points: self
                            .rows_of(a, replay)
                            .map(|r| (r.steps as f64, r.optimality.mean, r.optimality.se))
                            .collect(),
                    })
                    .filter(|s| !s.points.is_empty())
                    .collect(),
            })
            .filter(|p| !p.series.is_empty())
            .collect()
    }

    /// The table of one metric: the paper's and the authors' code's rows (paper metric only),
    /// then ours, one row per algorithm and replay setting.
    fn metric_table(&self, config: &StudyConfig, metric: Metric) -> String {
        let columns: Vec<usize> = {
            let shown: Vec<usize> = COLUMNS
                .iter()
                .copied()
                .filter(|c| self.rows.iter().any(|r| r.steps == *c))
                .collect();
            if shown.is_empty() {
                let mut all: Vec<usize> = self.rows.iter().map(|r| r.steps).collect();
                all.sort_unstable();
                all.dedup();
                all
            } else {
                shown
            }
        };
        let mut text = String::from("| agent |");
        for c in &columns {
            let _ = write!(text, " {c} steps |");
        }
        text.push_str(" steps to reliably reach 100 % |\n|---|");
        text.push_str(&"---:|".repeat(columns.len() + 1));
        text.push('\n');
        let continuous = config.variant == Observation::Continuous;
        let paper_row = |text: &mut String, agent: &str, reliable: &str| {
            let _ = writeln!(
                text,
                "| {agent} |{} {reliable} |",
                " - |".repeat(columns.len())
            );
        };
        for plan in algorithms(config)
            .iter()
            .filter(|p| !matches!(p.name, Algorithm::DqnNetwork { .. }))
        {
            let a = &plan.name;
            for &replay in &plan.replay {
                if self.rows_of(a, replay).next().is_none() {
                    continue;
                }
                let with = if replay { "with" } else { "without" };
                let paper = paper_steps(config.variant, a, replay);
                if let (Metric::Paper, Some(steps)) = (metric, paper) {
                    let agent = format!("paper: {}, {with} replay", a.to_string().to_uppercase());
                    paper_row(&mut text, &agent, steps);
                    if continuous && *a == Algorithm::Ferl && replay {
                        authors_code_row(&mut text, &columns);
                    }
                }
                let _ = write!(text, "| ours: {}, {with} replay |", label(config, a));
                for c in &columns {
                    match self.rows_of(a, replay).find(|r| r.steps == *c) {
                        Some(r) => {
                            let s = r.stat(metric);
                            let _ =
                                write!(text, " {:.1} +- {:.1} % |", 100.0 * s.mean, 100.0 * s.se);
                        }
                        None => text.push_str(" - |"),
                    }
                }
                let reliable = self.reliable_steps(a, replay, metric).map_or_else(
                    || {
                        let longest = self.rows_of(a, replay).map(|r| r.steps).max();
                        format!("> {}", longest.unwrap_or(0))
                    },
                    |s| s.to_string(),
                );
                let _ = writeln!(text, " {reliable} |");
            }
        }
        text
    }

    /// The Markdown summary: a table per metric, the descriptive-power scan, then every row.
    pub fn markdown(&self, config: &StudyConfig) -> String {
        let mut text = format!(
            "# Study A: FERL vs DQN on TT24-T4 ({} variant)\n\n{} runs per point, optimality over {} states; seed {}. Ours: mean +- standard error over the runs.\n\n",
            config.variant, config.settings.runs, config.optimality_states, config.settings.seed
        );
        text.push_str("## Optimality: the share of states where the agent takes the fewest steps to the objective (the paper's metric)\n\n");
        text.push_str(&self.metric_table(config, Metric::Paper));
        text.push_str("\n## Return optimality: the share of states where the agent takes the optimal action of the MDP solved exactly\n\nValue iteration on the lattice of angles each state reaches, with each agent's discount and terminal handling: where terminals are honoured, dumping the beam is return-optimal near the box edges, which the paper's metric scores as wrong.\n\n");
        text.push_str(&self.metric_table(config, Metric::Return));
        if let Some(scan) = &config.capacity {
            text.push_str("\n## Descriptive power (the paper's Fig. 7)\n\nSteps to reliably reach 100 % optimality with replay, against the number of weights.\n\n| network | weights | steps |\n|---|---:|---:|\n");
            let steps = |name: &Algorithm| {
                self.reliable_steps(name, true, Metric::Paper)
                    .map_or_else(|| "> max".to_owned(), |s| s.to_string())
            };
            let ferl_weights = ferl_weights(config);
            if config.algorithms.contains(&Algorithm::Ferl) {
                let _ = writeln!(
                    text,
                    "| FERL QBM {}x{} cells | {} | {} |",
                    config.ferl.cell_rows,
                    config.ferl.cell_cols,
                    ferl_weights,
                    steps(&Algorithm::Ferl)
                );
            }
            for &l in &scan.layers {
                for &w in &scan.widths {
                    let name = Algorithm::DqnNetwork {
                        layers: l,
                        width: w,
                    };
                    let _ = writeln!(
                        text,
                        "| {} | {} | {} |",
                        label(config, &name),
                        dqn_weights(state_dim(config), &vec![w; l]),
                        steps(&name)
                    );
                }
            }
        }
        text.push_str("\n## Every setting\n\n| algorithm | replay | steps | runs | optimality | standard error | return optimality | standard error |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
        for r in &self.rows {
            let _ = writeln!(
                text,
                "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                r.algorithm,
                r.replay,
                r.steps,
                r.runs,
                r.optimality.mean,
                r.optimality.se,
                r.return_optimality.mean,
                r.return_optimality.se
            );
        }
        text
    }

    /// Steps to 100 % against weights: one series per layer count, and the FERL point.
    pub(super) fn capacity_panel(&self, config: &StudyConfig) -> Option<crate::plot::Panel> {
        let scan = config.capacity.as_ref()?;
        let mut series: Vec<crate::plot::Series> = scan
            .layers
            .iter()
            .map(|&l| crate::plot::Series {
                label: format!("DQN, {l} hidden layer{}", if l == 1 { "" } else { "s" }),
                points: scan
                    .widths
                    .iter()
                    .filter_map(|&w| {
                        let name = Algorithm::DqnNetwork {
                            layers: l,
                            width: w,
                        };
                        let steps = self.reliable_steps(&name, true, Metric::Paper)?;
                        Some((
                            dqn_weights(state_dim(config), &vec![w; l]) as f64,
                            steps as f64,
                            0.0,
                        ))
                    })
                    .collect(),
            })
            .collect();
        if let Some(steps) = self.reliable_steps(&Algorithm::Ferl, true, Metric::Paper) {
            series.push(crate::plot::Series {
                label: format!("FERL ({} weights)", ferl_weights(config)),
                points: vec![(ferl_weights(config) as f64, steps as f64, 0.0)],
            });
        }
        Some(crate::plot::Panel {
            title: "descriptive power".into(),
            series,
        })
    }
}

/// Weights of the study's FERL QBM.
fn ferl_weights(config: &StudyConfig) -> usize {
    let f = &config.ferl;
    qbm_rl::QbmLayout::chimera(f.cell_rows, f.cell_cols, state_dim(config), 1, f.pattern)
        .map_or(0, |l| l.num_weights())
}

fn state_dim(config: &StudyConfig) -> usize {
    config.variant.state_dim()
}
