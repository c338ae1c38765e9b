//! Study A's summary: mean optimality per setting, steps to reliably reach 100 %, the Markdown
//! table beside the paper's numbers, and the plots' data.

use std::fmt::Write as _;

use serde::Serialize;

use super::{RunResult, StudyConfig, algorithms, dqn_weights};

/// Mean and standard error of the optimality per algorithm, replay setting and length.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// `(algorithm, replay, steps, runs, mean, standard error)`.
    pub rows: Vec<(String, bool, usize, usize, f64, f64)>,
}

pub(super) fn summarise(config: &StudyConfig, results: &[RunResult]) -> Summary {
    let mut rows = Vec::new();
    for (algorithm, replays) in algorithms(config) {
        for replay in replays {
            for &steps in &config.training_steps {
                let values: Vec<f64> = results
                    .iter()
                    .filter(|r| r.algorithm == algorithm && r.replay == replay && r.steps == steps)
                    .map(|r| r.optimality)
                    .collect();
                if values.is_empty() {
                    continue;
                }
                let n = values.len() as f64;
                let mean = values.iter().sum::<f64>() / n;
                let var =
                    values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
                rows.push((
                    algorithm.clone(),
                    replay,
                    steps,
                    values.len(),
                    mean,
                    (var / n).sqrt(),
                ));
            }
        }
    }
    Summary { rows }
}

impl Summary {
    /// The shortest training length from which every run (and every longer length's) reached
    /// 100 % optimality: "reliably reaches 100 %".
    pub fn reliable_steps(&self, algorithm: &str, replay: bool) -> Option<usize> {
        let rows: Vec<_> = self
            .rows
            .iter()
            .filter(|r| r.0 == algorithm && r.1 == replay)
            .collect();
        let mut answer = None;
        for row in rows.iter().rev() {
            if row.4 >= 1.0 - 1e-12 {
                answer = Some(row.2);
            } else {
                break;
            }
        }
        answer
    }

    pub(super) fn panels(&self) -> Vec<crate::svg::Panel> {
        [true, false]
            .into_iter()
            .map(|replay| crate::svg::Panel {
                title: if replay {
                    "with experience replay".into()
                } else {
                    "without experience replay".into()
                },
                series: ["ferl", "dqn"]
                    .into_iter()
                    .map(|a| crate::svg::Series {
                        label: a.to_uppercase(),
                        points: self
                            .rows
                            .iter()
                            .filter(|r| r.0 == a && r.1 == replay)
                            .map(|r| (r.2 as f64, r.4, r.5))
                            .collect(),
                    })
                    .filter(|s| !s.points.is_empty())
                    .collect(),
            })
            .filter(|p| !p.series.is_empty())
            .collect()
    }

    /// The Markdown summary: the table beside the paper's numbers, then every row.
    pub fn markdown(&self, config: &StudyConfig) -> String {
        let mut text = format!(
            "# Study A: FERL vs DQN on TT24-T4 ({} variant)\n\n{} runs per point, optimality over {} states; seed {}.\n\n",
            config.variant, config.runs, config.optimality_states, config.seed
        );
        let paper = |a: &str, replay: bool| match (config.variant.as_str(), a, replay) {
            ("continuous", "ferl", true) => "10",
            ("continuous", "dqn", true) => "380",
            ("continuous", "ferl", false) => "~100 (10x replay gain)",
            ("continuous", "dqn", false) => "~150000 (400x replay gain)",
            ("binary", "ferl", _) => "~100",
            ("binary", "dqn", _) => "~220",
            _ => "-",
        };
        text.push_str("| algorithm | replay | steps to reliably reach 100 % (ours) | paper |\n|---|---|---:|---:|\n");
        for a in &config.algorithms {
            for &r in &config.replay {
                let ours = self.reliable_steps(a, r).map_or_else(
                    || {
                        format!(
                            "> {}",
                            config.training_steps.iter().max().copied().unwrap_or(0)
                        )
                    },
                    |s| s.to_string(),
                );
                let _ = writeln!(text, "| {a} | {r} | {ours} | {} |", paper(a, r));
            }
        }
        text.push_str("\n| algorithm | replay | steps | runs | mean optimality | standard error |\n|---|---|---:|---:|---:|---:|\n");
        if let Some(scan) = &config.capacity {
            text.push_str("\n## Descriptive power (the paper's Fig. 7)\n\nSteps to reliably reach 100 % optimality with replay, against the number of weights.\n\n| network | weights | steps |\n|---|---:|---:|\n");
            let steps = |name: &str| {
                self.reliable_steps(name, true)
                    .map_or_else(|| "> max".to_owned(), |s| s.to_string())
            };
            let ferl_weights = ferl_weights(config);
            if config.algorithms.iter().any(|a| a == "ferl") {
                let _ = writeln!(
                    text,
                    "| FERL QBM {}x{} cells | {} | {} |",
                    config.ferl.cell_rows,
                    config.ferl.cell_cols,
                    ferl_weights,
                    steps("ferl")
                );
            }
            for &l in &scan.layers {
                for &w in &scan.widths {
                    let name = format!("dqn-{l}x{w}");
                    let _ = writeln!(
                        text,
                        "| DQN {l} x {w} | {} | {} |",
                        dqn_weights(state_dim(config), &vec![w; l]),
                        steps(&name)
                    );
                }
            }
        }
        text.push_str("\n| algorithm | replay | steps | runs | mean optimality | standard error |\n|---|---|---:|---:|---:|---:|\n");
        for (a, r, s, n, m, e) in &self.rows {
            let _ = writeln!(text, "| {a} | {r} | {s} | {n} | {m:.3} | {e:.3} |");
        }
        text
    }

    /// Steps to 100 % against weights: one series per layer count, and the FERL point.
    pub(super) fn capacity_panel(&self, config: &StudyConfig) -> Option<crate::svg::Panel> {
        let scan = config.capacity.as_ref()?;
        let mut series: Vec<crate::svg::Series> = scan
            .layers
            .iter()
            .map(|&l| crate::svg::Series {
                label: format!("DQN, {l} hidden layer{}", if l == 1 { "" } else { "s" }),
                points: scan
                    .widths
                    .iter()
                    .filter_map(|&w| {
                        let steps = self.reliable_steps(&format!("dqn-{l}x{w}"), true)?;
                        Some((
                            dqn_weights(state_dim(config), &vec![w; l]) as f64,
                            steps as f64,
                            0.0,
                        ))
                    })
                    .collect(),
            })
            .collect();
        if let Some(steps) = self.reliable_steps("ferl", true) {
            series.push(crate::svg::Series {
                label: format!("FERL ({} weights)", ferl_weights(config)),
                points: vec![(ferl_weights(config) as f64, steps as f64, 0.0)],
            });
        }
        Some(crate::svg::Panel {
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
    if config.variant == "binary" { 8 } else { 1 }
}
