//! Study B's summary: mean steps to the objective per algorithm and budget (the standard
//! deviation over instances and episodes, as the paper's band), failure rates, the paper's
//! statements beside them, the SVD correction as the reference, and the two figures.

use std::fmt::Write as _;

use plotters::prelude::*;
use serde::Serialize;

use super::{Algorithm, Evaluation, FINAL_BINS, INITIAL_BINS, RunResult, StudyConfig, grouped};
use crate::plot::error as plot;
use crate::stats::{mean, sd};

/// One algorithm at one budget, over its instances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// The budget.
    pub interactions: usize,
    /// Instances finished.
    pub instances: usize,
    /// Mean steps over instances and episodes.
    pub mean_steps: f64,
    /// Standard deviation over instances and episodes together.
    pub sd_steps: f64,
    /// Standard deviation of the instances' means.
    pub sd_instances: f64,
    /// Share of failed episodes.
    pub failure_rate: f64,
    /// Mean final rms, mm.
    pub final_rms_mm: f64,
    /// Mean anneals per instance (the hybrid agent's critic).
    pub sampler_calls: f64,
    /// Shares of all episodes (instances pooled) that reached the objective in 1, 2, 3 and 4 or
    /// more steps, and that failed: the paper's Fig. 12.
    pub step_shares: [f64; 5],
}

/// [`Row::step_shares`] of evaluations pooled.
fn step_shares<'e>(evaluations: impl Iterator<Item = &'e Evaluation>) -> [f64; 5] {
    let mut counts = [0usize; 5];
    for e in evaluations {
        // steps_counts[k]: reached in k steps (k >= 1); the last entry: failed.
        let failed = e.steps_counts.len().saturating_sub(1);
        for (k, &c) in e.steps_counts.iter().enumerate() {
            let slot = if k == failed { 4 } else { k.clamp(1, 4) - 1 };
            counts[slot] += c;
        }
    }
    let total = counts.iter().sum::<usize>().max(1) as f64;
    counts.map(|c| c as f64 / total)
}

/// One algorithm at one budget on one sim-to-real line, over its instances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RealRow {
    /// The `[[real]]` line, from 0.
    pub line: usize,
    /// The algorithm.
    pub algorithm: Algorithm,
    /// The budget.
    pub interactions: usize,
    /// Mean steps over instances and episodes.
    pub mean_steps: f64,
    /// Share of failed episodes.
    pub failure_rate: f64,
    /// Mean final rms, mm.
    pub final_rms_mm: f64,
}

/// The study's statistics.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// One row per algorithm and budget with instances.
    pub rows: Vec<Row>,
    /// The SVD correction from the nominal response, on the same initial states.
    pub svd: Evaluation,
    /// The trained actors on each `[[real]]` line.
    pub real: Vec<RealRow>,
    /// The SVD correction from the nominal response on each `[[real]]` line.
    pub real_svd: Vec<Evaluation>,
    /// Each algorithm's first near-perfect budget, with its bootstrap interval.
    pub near_perfect: Vec<super::near_perfect::NearPerfect>,
}

pub(super) fn summarise(
    config: &StudyConfig,
    results: &[RunResult],
    mut svd: Vec<Evaluation>,
) -> Summary {
    let groups = grouped(results);
    let mut rows = Vec::new();
    let mut real = Vec::new();
    for &algorithm in &config.algorithms {
        for &interactions in &config.interactions {
            let Some(runs) = groups.get(&(algorithm, interactions)) else {
                continue;
            };
            let n = runs.len() as f64;
            let over =
                |value: fn(&&RunResult) -> f64| mean(&runs.iter().map(value).collect::<Vec<_>>());
            for line in 0..config.real.len() {
                let evaluations: Vec<&Evaluation> =
                    runs.iter().filter_map(|r| r.real.get(line)).collect();
                let over = |value: fn(&&Evaluation) -> f64| {
                    mean(&evaluations.iter().map(value).collect::<Vec<_>>())
                };
                real.push(RealRow {
                    line,
                    algorithm,
                    interactions,
                    mean_steps: over(|e| e.mean_steps),
                    failure_rate: over(|e| e.failure_rate),
                    final_rms_mm: over(|e| e.final_rms_mm),
                });
            }
            let means: Vec<f64> = runs.iter().map(|r| r.evaluation.mean_steps).collect();
            let mean_steps = mean(&means);
            // Pooled over instances and episodes: E[x^2] - E[x]^2 with equal episodes each.
            let second = runs
                .iter()
                .map(|r| r.evaluation.sd_steps.powi(2) + r.evaluation.mean_steps.powi(2))
                .sum::<f64>()
                / n;
            rows.push(Row {
                algorithm,
                interactions,
                instances: runs.len(),
                mean_steps,
                sd_steps: (second - mean_steps * mean_steps).max(0.0).sqrt(),
                sd_instances: sd(&means),
                failure_rate: over(|r| r.evaluation.failure_rate),
                final_rms_mm: over(|r| r.evaluation.final_rms_mm),
                sampler_calls: over(|r| r.sampler_calls as f64),
                step_shares: step_shares(runs.iter().map(|r| &r.evaluation)),
            });
        }
    }
    let real_svd = svd.split_off(1);
    let svd = svd.remove(0);
    let near_perfect = super::near_perfect::near_perfect(
        &config.algorithms,
        results,
        svd.mean_steps,
        config.settings.seed,
    );
    Summary {
        rows,
        svd,
        real,
        real_svd,
        near_perfect,
    }
}

/// What the paper reports for each algorithm (Figs. 9-10 and their text).
fn paper_says(algorithm: Algorithm) -> &'static str {
    match algorithm {
        Algorithm::Hybrid => {
            "near-perfect after 50 interactions; 2 steps in about 5-7 % of episodes after 50 and \
             after 70 (1 otherwise)"
        }
        Algorithm::Ddpg => {
            "near-perfect after about 70 interactions (always 1 step); after 50 it fails in about \
             8 % of episodes"
        }
    }
}

fn label(algorithm: Algorithm) -> &'static str {
    match algorithm {
        Algorithm::Hybrid => "hybrid A-C (QBM critic)",
        Algorithm::Ddpg => "DDPG",
    }
}

impl Summary {
    fn row(&self, algorithm: Algorithm, interactions: usize) -> Option<&Row> {
        self.rows
            .iter()
            .find(|r| r.algorithm == algorithm && r.interactions == interactions)
    }

    fn table(
        &self,
        config: &StudyConfig,
        cell: impl Fn(&Row) -> String,
        reference: Option<String>,
    ) -> String {
        table(config, |a, b| self.row(a, b).map(&cell), reference)
    }

    /// The Markdown summary.
    pub fn markdown(&self, config: &StudyConfig) -> String {
        let a = &config.awake;
        let mut text = format!(
            "# Study B: hybrid actor-critic vs DDPG on the AWAKE electron line\n\n{} instances per point, each evaluated noise-free on the same {} initial states (rms above the {} mm objective, at most {} steps; a failure counts {} steps); seed {}. Columns: agent-environment interactions of training, random exploration ({} %) included.\n\n",
            config.settings.runs,
            config.evaluation_episodes,
            a.objective_mm,
            a.max_steps,
            a.max_steps,
            config.settings.seed,
            // To a tenth of a percent: 30 % stays "30", a searched 0.2156 is "21.6".
            (1000.0 * config.random_fraction).round() / 10.0
        );
        text.push_str("## Mean steps to the objective (+- standard deviation over instances and episodes)\n\n");
        let svd = &self.svd;
        text.push_str(&self.table(
            config,
            |r| format!("{:.2} +- {:.2}", r.mean_steps, r.sd_steps),
            Some(format!("{:.2} +- {:.2}", svd.mean_steps, svd.sd_steps)),
        ));
        let largest = config.interactions.iter().copied().max().unwrap_or(0);
        text.push_str(&super::near_perfect::section(
            &self.near_perfect,
            svd.mean_steps,
            largest,
        ));
        text.push_str("\n## Failed episodes (objective not reached)\n\n");
        text.push_str(&self.table(
            config,
            |r| format!("{:.1} %", 100.0 * r.failure_rate),
            Some(format!("{:.1} %", 100.0 * svd.failure_rate)),
        ));
        let _ = write!(
            text,
            "\n## Episodes by steps to the objective (the paper's Fig. 12: its D-Wave agent 80 / 18 / 2 % in 1 / 2 / 3 steps, all below 2 mm)\n\nShares of every instance's evaluation episodes together; an episode that reaches the objective ends below {} mm, a failed one does not.\n\n| agent | interactions | 1 step | 2 steps | 3 steps | 4 or more | failed (not below {} mm) |\n|---|---:|---:|---:|---:|---:|---:|\n",
            a.objective_mm, a.objective_mm
        );
        for r in &self.rows {
            let p = r.step_shares.map(|x| 100.0 * x);
            let _ = writeln!(
                text,
                "| {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1} % |",
                label(r.algorithm),
                r.interactions,
                p[0],
                p[1],
                p[2],
                p[3],
                p[4]
            );
        }
        text.push_str("\n## Mean final rms (mm)\n\n");
        text.push_str(&self.table(
            config,
            |r| format!("{:.2}", r.final_rms_mm),
            Some(format!("{:.2}", svd.final_rms_mm)),
        ));
        text.push_str("\n## Anneals per trained instance (the critic's sampler calls)\n\n");
        text.push_str(&self.table(config, |r| format!("{:.0}", r.sampler_calls), None));
        for (k, errors) in config.real.iter().enumerate() {
            let _ = write!(
                text,
                "\n## Sim-to-real, line {k}: quadrupole gradients {:.1} %, BPM noise {} mm, BPM and corrector calibrations {:.1} % / {:.1} % (seed {}); mean steps (failed episodes), no retraining\n\n",
                100.0 * errors.quad_gradient_rel,
                errors.bpm_noise_mm,
                100.0 * errors.bpm_calibration_rel,
                100.0 * errors.corrector_calibration_rel,
                errors.seed
            );
            let reference = self
                .real_svd
                .get(k)
                .map(|svd| format!("{:.2} ({:.1} %)", svd.mean_steps, 100.0 * svd.failure_rate));
            let cell = |a: Algorithm, b: usize| {
                self.real
                    .iter()
                    .find(|r| r.line == k && r.algorithm == a && r.interactions == b)
                    .map(|r| format!("{:.2} ({:.1} %)", r.mean_steps, 100.0 * r.failure_rate))
            };
            let table = table(config, cell, reference);
            text.push_str(&table);
        }
        text.push_str("\n## The paper\n\n| agent | the paper (Figs. 9-10, SQA, after its hyperparameter search) |\n|---|---|\n");
        for &alg in &config.algorithms {
            let _ = writeln!(text, "| {} | {} |", label(alg), paper_says(alg));
        }
        text.push_str("\n## Every setting\n\n| algorithm | interactions | instances | mean steps | sd (instances and episodes) | sd of instance means | failures | final rms mm |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
        for r in &self.rows {
            let _ = writeln!(
                text,
                "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
                r.algorithm,
                r.interactions,
                r.instances,
                r.mean_steps,
                r.sd_steps,
                r.sd_instances,
                r.failure_rate,
                r.final_rms_mm
            );
        }
        text
    }

    /// Mean steps against interactions, a band of one standard deviation (instances and
    /// episodes), the SVD correction as a dashed reference.
    pub fn convergence_svg(&self) -> anyhow::Result<String> {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (640, 420)).into_drawing_area();
            root.fill(&WHITE).map_err(plot)?;
            let x_max = self.rows.iter().map(|r| r.interactions).max().unwrap_or(10) as f64;
            let y_max = self
                .rows
                .iter()
                .map(|r| r.mean_steps + r.sd_steps)
                .fold(2.0, f64::max);
            let mut chart = ChartBuilder::on(&root)
                .caption("Study B: convergence", ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..x_max * 1.05, 0.0..y_max * 1.05)
                .map_err(plot)?;
            chart
                .configure_mesh()
                .x_desc("agent-environment interactions")
                .y_desc("mean steps to the objective")
                .draw()
                .map_err(plot)?;
            for (k, algorithm) in [Algorithm::Hybrid, Algorithm::Ddpg].into_iter().enumerate() {
                let rows: Vec<&Row> = self
                    .rows
                    .iter()
                    .filter(|r| r.algorithm == algorithm)
                    .collect();
                if rows.is_empty() {
                    continue;
                }
                let colour = Palette99::pick(if k == 0 { 1 } else { 0 }).to_rgba();
                let mut band: Vec<(f64, f64)> = rows
                    .iter()
                    .map(|r| (r.interactions as f64, r.mean_steps + r.sd_steps))
                    .collect();
                band.extend(
                    rows.iter()
                        .rev()
                        .map(|r| (r.interactions as f64, (r.mean_steps - r.sd_steps).max(0.0))),
                );
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        band,
                        colour.mix(0.2).filled(),
                    )))
                    .map_err(plot)?;
                let line: Vec<(f64, f64)> = rows
                    .iter()
                    .map(|r| (r.interactions as f64, r.mean_steps))
                    .collect();
                chart
                    .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
                    .map_err(plot)?
                    .label(label(algorithm))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(line.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                    .map_err(plot)?;
            }
            let svd = self.svd.mean_steps;
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, svd), (x_max * 1.05, svd)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(plot)?
                .label("SVD correction (nominal response)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
            crate::plot::legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
            root.present().map_err(plot)?;
        }
        Ok(text)
    }

    /// Histograms after the budgets the paper shows (50 and 70 interactions, or the two largest
    /// budgets without them): steps taken, initial rms, final rms, every algorithm, summed over
    /// its instances.
    pub fn histograms_svg(&self, results: &[RunResult]) -> anyhow::Result<String> {
        let mut budgets: Vec<usize> = self.rows.iter().map(|r| r.interactions).collect();
        budgets.sort_unstable();
        budgets.dedup();
        let shown: Vec<usize> = if budgets.contains(&50) && budgets.contains(&70) {
            vec![50, 70]
        } else {
            budgets.iter().rev().take(2).rev().copied().collect()
        };
        let mut series: Vec<(String, [Vec<f64>; 3])> = Vec::new();
        for algorithm in [Algorithm::Hybrid, Algorithm::Ddpg] {
            for &b in &shown {
                let runs: Vec<&RunResult> = results
                    .iter()
                    .filter(|r| r.key.algorithm == algorithm && r.key.interactions == b)
                    .collect();
                if runs.is_empty() {
                    continue;
                }
                series.push((
                    format!("{}, {b} interactions", label(algorithm)),
                    shares(runs.iter().map(|r| &r.evaluation)),
                ));
            }
        }
        histogram_panels(&series)
    }

    /// Sim-to-real (the paper's Fig. 14 analogue): the actors after the largest budget,
    /// evaluated on the nominal line and, without retraining, on every `[[real]]` line, one row
    /// of histograms (steps, initial rms, final rms) per algorithm. `None` without `[[real]]`
    /// lines.
    pub fn sim_to_real_svg(
        &self,
        config: &StudyConfig,
        results: &[RunResult],
    ) -> anyhow::Result<Option<String>> {
        let Some(&budget) = config.interactions.iter().max() else {
            return Ok(None);
        };
        if config.real.is_empty() {
            return Ok(None);
        }
        let mut rows = Vec::new();
        for &algorithm in &config.algorithms {
            let runs: Vec<&RunResult> = results
                .iter()
                .filter(|r| r.key.algorithm == algorithm && r.key.interactions == budget)
                .collect();
            if runs.is_empty() {
                continue;
            }
            let mut series = vec![(
                format!("{}, nominal line", label(algorithm)),
                shares(runs.iter().map(|r| &r.evaluation)),
            )];
            for (line, real) in config.real.iter().enumerate() {
                series.push((
                    format!(
                        "{}, errors {:.0} % / {} mm",
                        label(algorithm),
                        100.0 * real.quad_gradient_rel,
                        real.bpm_noise_mm
                    ),
                    shares(runs.iter().filter_map(|r| r.real.get(line))),
                ));
            }
            rows.push(histogram_panels(&series)?);
        }
        if rows.is_empty() {
            return Ok(None);
        }
        Ok(Some(stack_vertically(&rows)))
    }
}

/// The three histograms of evaluations summed over instances, as shares of episodes.
fn shares<'a>(evaluations: impl Iterator<Item = &'a Evaluation> + Clone) -> [Vec<f64>; 3] {
    let sum = |f: &dyn Fn(&Evaluation) -> &Vec<usize>| -> Vec<f64> {
        let mut total: Vec<f64> = Vec::new();
        for e in evaluations.clone() {
            let counts = f(e);
            total.resize(total.len().max(counts.len()), 0.0);
            for (t, &c) in total.iter_mut().zip(counts) {
                *t += c as f64;
            }
        }
        let all: f64 = total.iter().sum();
        total.iter().map(|t| t / all.max(1.0)).collect()
    };
    [
        sum(&|e| &e.steps_counts),
        sum(&|e| &e.initial_rms_counts),
        sum(&|e| &e.final_rms_counts),
    ]
}

/// Width and height of one row of histograms (`histogram_panels`), px.
const HISTOGRAM_ROW: (u32, u32) = (1200, 400);

/// Rows of histograms (`histogram_panels`' documents) stacked top to bottom into one.
fn stack_vertically(parts: &[String]) -> String {
    let (width, height) = (HISTOGRAM_ROW.0, HISTOGRAM_ROW.1 as usize);
    let total = height * parts.len();
    let mut text = format!(
        "<svg width=\"{width}\" height=\"{total}\" viewBox=\"0 0 {width} {total}\" xmlns=\"http://www.w3.org/2000/svg\">\n"
    );
    for (k, part) in parts.iter().enumerate() {
        let _ = writeln!(text, "<g transform=\"translate(0,{})\">", k * height);
        // The inner document's own <svg> element nests as it is.
        text.push_str(part.trim_start_matches(|c| c != '<'));
        text.push_str("\n</g>\n");
    }
    text.push_str("</svg>\n");
    text
}

/// One row of three bar charts (steps, initial rms, final rms), a bar group per series.
fn histogram_panels(series: &[(String, [Vec<f64>; 3])]) -> anyhow::Result<String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, HISTOGRAM_ROW).into_drawing_area();
        root.fill(&WHITE).map_err(plot)?;
        let panels = root.split_evenly((1, 3));
        let titles = [
            ("steps taken (last bar: failed)", 1.0, "steps"),
            ("initial rms", INITIAL_BINS.0, "mm"),
            ("final rms", FINAL_BINS.0, "mm"),
        ];
        for (p, (panel, (title, width, unit))) in panels.iter().zip(titles).enumerate() {
            let bins = series.first().map_or(1, |s| s.1[p].len());
            let y_max = series
                .iter()
                .flat_map(|s| s.1[p].iter().copied())
                .fold(0.1, f64::max);
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(45)
                .build_cartesian_2d(0.0..bins as f64 * width, 0.0..y_max * 1.1)
                .map_err(plot)?;
            chart
                .configure_mesh()
                .x_desc(unit)
                .y_desc("share of episodes")
                .draw()
                .map_err(plot)?;
            let group = series.len().max(1) as f64;
            for (k, (name, data)) in series.iter().enumerate() {
                let colour = Palette99::pick(k).to_rgba();
                let bar = width / group;
                let rects = data[p].iter().enumerate().map(|(i, &v)| {
                    let x0 = i as f64 * width + k as f64 * bar;
                    Rectangle::new([(x0, 0.0), (x0 + bar, v)], colour.mix(0.7).filled())
                });
                let drawn = chart.draw_series(rects).map_err(plot)?;
                if p == 0 {
                    drawn.label(name.clone()).legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                    });
                }
            }
            if p == 0 {
                crate::plot::legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
            }
        }
        root.present().map_err(plot)?;
    }
    Ok(text)
}

/// A table with a row per algorithm and a column per budget (`cell`: `None` shows `-`), and the
/// SVD reference's row when given.
fn table(
    config: &StudyConfig,
    cell: impl Fn(Algorithm, usize) -> Option<String>,
    reference: Option<String>,
) -> String {
    let mut text = String::from("| agent |");
    for b in &config.interactions {
        let _ = write!(text, " {b} |");
    }
    text.push_str("\n|---|");
    text.push_str(&"---:|".repeat(config.interactions.len()));
    text.push('\n');
    for &a in &config.algorithms {
        let _ = write!(text, "| {} |", label(a));
        for &b in &config.interactions {
            let _ = write!(text, " {} |", cell(a, b).unwrap_or_else(|| "-".into()));
        }
        text.push('\n');
    }
    if let Some(reference) = reference {
        let _ = writeln!(
            text,
            "| SVD correction (nominal response) |{}",
            format!(" {reference} |").repeat(config.interactions.len())
        );
    }
    text
}
