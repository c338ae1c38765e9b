//! A search's report, from its journal: `summary.md` (best trial against the defaults, a rough
//! importance of each parameter, every trial), `trials.csv`, `best.toml` (the base config with
//! the best trial's values: ready for `cargo xtask experiment`), `search.svg` (score against
//! trial, with the best so far) and `importance.svg`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use super::Search;
use super::journal::{Journal, Status, Trial};
use super::space::Param;
use crate::plot::error as plot;
use crate::runner::write_report;
use crate::stats::{correlation, correlation_ratio, ranks};

/// Writes the report into the search folder (under the journal's lock, so that workers
/// finishing together write one consistent report); returns the summary's head.
pub fn write(search: &Search, out: &Path) -> anyhow::Result<String> {
    Journal::new(out).transact(|events| {
        let trials = super::journal::replay(events);
        let head = files(search, out, &trials)?;
        Ok((Vec::new(), head))
    })
}

/// A finished, complete (not pruned) trial's score and standard error.
fn complete(t: &Trial) -> Option<(f64, f64)> {
    match t.status {
        Status::Finished {
            score,
            stderr,
            pruned: false,
            ..
        } => Some((score, stderr)),
        _ => None,
    }
}

/// The best complete trial (ties: the lower number).
fn best<'t>(search: &Search, trials: &'t BTreeMap<usize, Trial>) -> Option<(usize, &'t Trial)> {
    trials
        .iter()
        .filter_map(|(&n, t)| complete(t).map(|(s, _)| (n, t, search.loss(s))))
        .min_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)))
        .map(|(n, t, _)| (n, t))
}

fn files(search: &Search, out: &Path, trials: &BTreeMap<usize, Trial>) -> anyhow::Result<String> {
    let validations = super::validation::latest(out)?;
    let mut head = head(search, trials);
    head.push_str(&validation_table(search, trials, &validations));
    let mut md = head.clone();
    md.push_str(&importance_table(search, trials));
    md.push_str(&trials_table(search, trials));
    write_report(&out.join("summary.md"), &md)?;
    write_report(&out.join("trials.csv"), &csv(search, trials))?;
    let validated = validations.iter().min_by(|a, b| {
        search
            .loss(a.score)
            .total_cmp(&search.loss(b.score))
            .then(a.trial.cmp(&b.trial))
    });
    let chosen = match validated {
        Some(v) => trials.get(&v.trial).map(|t| {
            let why = format!(
                "{:.4} +- {:.4} on the held-out seed {} ({} runs; {:.4} in the search)",
                v.score,
                v.stderr,
                v.seed,
                v.scores.len(),
                complete(t).unwrap_or_default().0
            );
            (v.trial, t, why)
        }),
        None => best(search, trials).map(|(n, t)| {
            let (score, stderr) = complete(t).unwrap_or_default();
            (
                n,
                t,
                format!("{score:.4} +- {stderr:.4} in the search (not validated)"),
            )
        }),
    };
    if let Some((n, t, why)) = chosen {
        let config = search.trial_config(&t.params)?;
        let text = format!(
            "# The best trial ({n}) of the {} search in {}: {why}; the score: {}.\n# \
             cargo xtask experiment {} --config {}\n{}",
            search.study,
            out.display(),
            search.objective.metric(),
            search.study,
            out.join("best.toml").display(),
            toml::to_string(&config)?
        );
        write_report(&out.join("best.toml"), &text)?;
    }
    write_report(&out.join("search.svg"), &search_svg(search, trials)?)?;
    write_report(
        &out.join("importance.svg"),
        &importance_svg(&importance(search, trials))?,
    )?;
    Ok(head)
}

/// The validated trials: the search's score beside the held-out one.
fn validation_table(
    search: &Search,
    trials: &BTreeMap<usize, Trial>,
    validations: &[super::validation::Validation],
) -> String {
    let Some(first) = validations.first() else {
        return String::new();
    };
    let mut md = format!(
        "## Validation on held-out seeds\n\nThe top trials and the defaults scored again on study \
         seed {} with {} runs (`--validate`): the search's own best is biased upward, since every \
         trial ran on the same seeds and the best is partly the luckiest there. `best.toml` is the \
         best trial here. Against the defaults: the mean of the per-run differences (the runs share \
         their seeds, so the difference is paired) and its standard error.\n\n| trial | search score \
         | held-out score | +- | against the defaults |\n|---|---|---|---|---|\n",
        first.seed,
        first.scores.len()
    );
    let defaults = validations
        .iter()
        .find(|v| v.trial == 0 && search.tune.start_from_config);
    let mut sorted: Vec<&super::validation::Validation> = validations.iter().collect();
    sorted.sort_by(|a, b| {
        search
            .loss(a.score)
            .total_cmp(&search.loss(b.score))
            .then(a.trial.cmp(&b.trial))
    });
    for v in sorted {
        let searched = trials
            .get(&v.trial)
            .and_then(complete)
            .map_or_else(|| "-".to_owned(), |(s, e)| format!("{s:.4} +- {e:.4}"));
        let label = if v.trial == 0 && search.tune.start_from_config {
            " (defaults)"
        } else {
            ""
        };
        let paired = defaults
            .filter(|d| d.trial != v.trial && d.scores.len() == v.scores.len())
            .map_or_else(
                || "-".to_owned(),
                |d| {
                    let diff: Vec<f64> =
                        v.scores.iter().zip(&d.scores).map(|(a, b)| a - b).collect();
                    let (m, e) = crate::stats::mean_and_stderr(&diff);
                    format!("{m:+.4} +- {e:.4}")
                },
            );
        let _ = writeln!(
            md,
            "| {}{label} | {searched} | {:.4} | {:.4} | {paired} |",
            v.trial, v.score, v.stderr
        );
    }
    md.push('\n');
    md
}

/// Counts, the best trial and the defaults.
fn head(search: &Search, trials: &BTreeMap<usize, Trial>) -> String {
    let count = |f: fn(&Status) -> bool| trials.values().filter(|t| f(&t.status)).count();
    let finished = count(|s| matches!(s, Status::Finished { pruned: false, .. }));
    let pruned = count(|s| matches!(s, Status::Finished { pruned: true, .. }));
    let failed = count(|s| matches!(s, Status::Failed { .. }));
    let running = count(|s| matches!(s, Status::Running { .. }));
    let better = if search.objective.maximise() {
        "higher"
    } else {
        "lower"
    };
    let mut md = format!(
        "# Search: {}, {}\n\nScore: {} ({better} is better), {} runs per trial.\n\nTrials: {} of \
         {}: {finished} complete, {pruned} pruned, {failed} failed, {running} running.\n\n",
        search.study,
        search.tune.algorithm,
        search.objective.metric(),
        search.tune.runs,
        trials.len(),
        search.tune.trials
    );
    let Some((n, best_trial)) = best(search, trials) else {
        md.push_str("No trial is complete yet.\n\n");
        return md;
    };
    let (score, stderr) = complete(best_trial).unwrap_or_default();
    let _ = writeln!(
        md,
        "Best in the search (on its own seeds): trial {n}, {score:.4} +- {stderr:.4}."
    );
    let defaults = trials
        .get(&0)
        .filter(|_| search.tune.start_from_config)
        .and_then(|t| complete(t).map(|c| (t, c)));
    if let Some((_, (s, e))) = defaults {
        let _ = writeln!(
            md,
            "Defaults (trial 0, the base config's values): {s:.4} +- {e:.4}."
        );
    }
    md.push_str("\n| parameter | range | defaults | best in the search |\n|---|---|---|---|\n");
    for (name, param) in &search.tune.params {
        let default = defaults.map_or_else(|| "-".to_owned(), |(t, _)| show(&t.params[name]));
        let _ = writeln!(
            md,
            "| {name} | {} | {default} | {} |",
            range(param),
            show(&best_trial.params[name])
        );
    }
    md.push('\n');
    md
}

fn range(param: &Param) -> String {
    match param {
        Param::Uniform { low, high } => format!("uniform [{low}, {high})"),
        Param::LogUniform { low, high } => format!("log-uniform [{low}, {high})"),
        Param::Int { low, high } => format!("int {low}..={high}"),
        Param::Categorical { choices } => {
            let c: Vec<String> = choices.iter().map(show).collect();
            format!("one of {}", c.join(", "))
        }
    }
}

/// A value as the tables show it (floats to 4 decimals, small or large ones in scientific
/// form).
fn show(value: &toml::Value) -> String {
    match value {
        toml::Value::Float(x) if *x != 0.0 && (x.abs() < 1e-2 || x.abs() >= 1e5) => {
            format!("{x:.3e}")
        }
        toml::Value::Float(x) => {
            let text = format!("{x:.4}");
            text.trim_end_matches('0').trim_end_matches('.').to_owned()
        }
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The parameter names joined by `separator`.
fn joined(names: &[&String], separator: &str) -> String {
    names
        .iter()
        .map(|s| s.as_str())
        .collect::<Vec<_>>()
        .join(separator)
}

/// Every trial, in number order.
fn trials_table(search: &Search, trials: &BTreeMap<usize, Trial>) -> String {
    let names: Vec<&String> = search.tune.params.keys().collect();
    let mut md = format!(
        "## Trials\n\n| trial | status | score | +- | {} |\n|---|---|---|---|{}\n",
        joined(&names, " | "),
        "---|".repeat(names.len())
    );
    for (n, t) in trials {
        let (status, score, stderr) = status_columns(t);
        let values: Vec<String> = names
            .iter()
            .map(|k| t.params.get(*k).map_or_else(String::new, show))
            .collect();
        let _ = writeln!(
            md,
            "| {n} | {status} | {score} | {stderr} | {} |",
            values.join(" | ")
        );
    }
    md
}

fn status_columns(t: &Trial) -> (String, String, String) {
    match &t.status {
        Status::Finished {
            score,
            stderr,
            pruned,
            scores,
        } => (
            if *pruned {
                format!("pruned after {}", scores.len())
            } else {
                "complete".to_owned()
            },
            format!("{score:.4}"),
            format!("{stderr:.4}"),
        ),
        Status::Failed { error } => (
            format!("failed: {}", error.replace('|', "/")),
            String::new(),
            String::new(),
        ),
        Status::Running { .. } => ("running".into(), String::new(), String::new()),
    }
}

/// `trials.csv`: trial, status, score, stderr, runs, then the parameters.
fn csv(search: &Search, trials: &BTreeMap<usize, Trial>) -> String {
    let names: Vec<&String> = search.tune.params.keys().collect();
    let mut text = format!("trial,status,score,stderr,runs,{}\n", joined(&names, ","));
    for (n, t) in trials {
        let (status, score, stderr, runs) = match &t.status {
            Status::Finished {
                score,
                stderr,
                pruned,
                scores,
            } => (
                if *pruned { "pruned" } else { "complete" },
                score.to_string(),
                stderr.to_string(),
                scores.len().to_string(),
            ),
            Status::Failed { .. } => ("failed", String::new(), String::new(), String::new()),
            Status::Running { .. } => ("running", String::new(), String::new(), String::new()),
        };
        let values: Vec<String> = names
            .iter()
            .map(|k| {
                t.params.get(*k).map_or_else(String::new, |v| match v {
                    toml::Value::String(s) => format!("\"{}\"", s.replace('"', "\"\"")),
                    // An array's commas would split it: quoted as one field.
                    toml::Value::Array(_) => format!("\"{}\"", v.to_string().replace('"', "\"\"")),
                    other => other.to_string(),
                })
            })
            .collect();
        let _ = writeln!(
            text,
            "{n},{status},{score},{stderr},{runs},{}",
            values.join(",")
        );
    }
    text
}

/// A rough importance per parameter over the complete trials, in [0, 1]: for a number, the
/// absolute Spearman rank correlation of its value with the score; for a categorical, the
/// correlation ratio of the score's ranks over its choices. Sorted, most important first.
fn importance(search: &Search, trials: &BTreeMap<usize, Trial>) -> Vec<(String, f64)> {
    let done: Vec<(&Trial, f64)> = trials
        .values()
        .filter_map(|t| complete(t).map(|(s, _)| (t, s)))
        .collect();
    if done.len() < 3 {
        return Vec::new();
    }
    let score_ranks = ranks(&done.iter().map(|(_, s)| *s).collect::<Vec<_>>());
    let mut list: Vec<(String, f64)> = search
        .tune
        .params
        .iter()
        .map(|(name, param)| {
            let x: Vec<f64> = done
                .iter()
                .map(|(t, _)| {
                    t.params
                        .get(name)
                        .and_then(|v| param.coordinate(v))
                        .unwrap_or(f64::NAN)
                })
                .collect();
            let value = match param {
                Param::Categorical { .. } => correlation_ratio(&x, &score_ranks),
                _ => correlation(&ranks(&x), &score_ranks).abs(),
            };
            (name.clone(), value)
        })
        .collect();
    list.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    list
}

fn importance_table(search: &Search, trials: &BTreeMap<usize, Trial>) -> String {
    let list = importance(search, trials);
    if list.is_empty() {
        return String::new();
    }
    let mut md = "## Importance\n\nA rough measure over the complete trials, in [0, 1]: |Spearman \
                  rank correlation| of a number with the score; for a categorical, the correlation \
                  ratio of the score's ranks over its choices.\n\n| parameter | importance |\n|---|---|\n"
        .to_owned();
    for (name, value) in list {
        let _ = writeln!(md, "| {name} | {value:.2} |");
    }
    md.push('\n');
    md
}

/// Score against trial number (pruned trials grey), and the best so far.
fn search_svg(search: &Search, trials: &BTreeMap<usize, Trial>) -> anyhow::Result<String> {
    let points: Vec<(f64, f64, bool)> = trials
        .iter()
        .filter_map(|(&n, t)| match t.status {
            Status::Finished { score, pruned, .. } => Some((n as f64, score, pruned)),
            _ => None,
        })
        .collect();
    let mut best_line = Vec::new();
    let mut best = f64::INFINITY;
    for &(n, s, pruned) in &points {
        if !pruned && search.loss(s) < best {
            best = search.loss(s);
        }
        if best.is_finite() {
            best_line.push((
                n,
                if search.objective.maximise() {
                    -best
                } else {
                    best
                },
            ));
        }
    }
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.05).max(1e-3);
    let x_max = (trials.len().max(2)) as f64;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (640, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(plot)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{} search: {}", search.study, search.tune.algorithm),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..x_max, (lo - pad)..(hi + pad))
            .map_err(plot)?;
        chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc("score")
            .draw()
            .map_err(plot)?;
        let colour = Palette99::pick(0).to_rgba();
        chart
            .draw_series(points.iter().map(|&(n, s, pruned)| {
                let c = if pruned {
                    RGBAColor(150, 150, 150, 1.0)
                } else {
                    colour
                };
                Circle::new((n, s), 3, c.filled())
            }))
            .map_err(plot)?
            .label("trial (grey: pruned)")
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
        let red = Palette99::pick(1).to_rgba();
        chart
            .draw_series(LineSeries::new(best_line, red.stroke_width(2)))
            .map_err(plot)?
            .label("best so far")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red.stroke_width(2)));
        crate::plot::legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
        root.present().map_err(plot)?;
    }
    Ok(text)
}

/// The importance of each parameter as bars.
fn importance_svg(list: &[(String, f64)]) -> anyhow::Result<String> {
    let mut text = String::new();
    {
        let height = 80 + 28 * list.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut text, (640, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot)?;
        let (labels, bars) = root.split_horizontally(220);
        let mut chart = ChartBuilder::on(&bars)
            .caption("parameter importance", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(30)
            .build_cartesian_2d(0.0..1.0, 0.0..list.len().max(1) as f64)
            .map_err(plot)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .draw()
            .map_err(plot)?;
        let colour = Palette99::pick(0).to_rgba();
        chart
            .draw_series(list.iter().enumerate().map(|(i, (_, v))| {
                let y = (list.len() - 1 - i) as f64;
                Rectangle::new([(0.0, y + 0.15), (*v, y + 0.85)], colour.filled())
            }))
            .map_err(plot)?;
        let plot_top = 12 + 18 + 12;
        let row = (height as i32 - plot_top - 30 - 12) / list.len().max(1) as i32;
        for (i, (name, _)) in list.iter().enumerate() {
            labels
                .draw(&Text::new(
                    name.clone(),
                    (8, plot_top + row * i as i32 + row / 2 - 6),
                    ("sans-serif", 13),
                ))
                .map_err(plot)?;
        }
        root.present().map_err(plot)?;
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_average_ties_and_correlations_are_bounded() {
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((correlation(&a, &[2.0, 4.0, 6.0, 8.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&a, &[8.0, 6.0, 4.0, 2.0]) + 1.0).abs() < 1e-12);
        assert_eq!(correlation(&a, &[1.0; 4]), 0.0);
        // Two groups that split the values exactly: ratio 1; the same mean in each: 0.
        assert!(
            (correlation_ratio(&[0.0, 0.0, 1.0, 1.0], &[1.0, 1.0, 5.0, 5.0]) - 1.0).abs() < 1e-12
        );
        assert_eq!(
            correlation_ratio(&[0.0, 1.0, 0.0, 1.0], &[1.0, 1.0, 5.0, 5.0]),
            0.0
        );
    }
}
