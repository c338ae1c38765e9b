//! The training evolution of one instance per algorithm (the paper's Fig. 11): steps per
//! episode, and the rms at each episode's start and end, over the training of instance 0 at
//! the study's largest budget.

use std::fmt::Write as _;

use plotters::prelude::*;

use super::{Algorithm, RunResult, TrainingEpisode};
use crate::plot::error as plot;

/// The recorded trainings, one per algorithm, in the config's order.
fn recorded<'r>(
    algorithms: &[Algorithm],
    results: &'r [RunResult],
) -> Vec<(&'r RunResult, &'r [TrainingEpisode])> {
    algorithms
        .iter()
        .filter_map(|&a| {
            results
                .iter()
                .find(|r| r.key.algorithm == a && !r.training.is_empty())
                .map(|r| (r, r.training.as_slice()))
        })
        .collect()
}

/// The first episode (from 0) from which every episode reached the objective, `None` if the
/// last one did not.
pub fn reliable_from(episodes: &[TrainingEpisode]) -> Option<usize> {
    let last_failure = episodes.iter().rposition(|e| !e.reached);
    match last_failure {
        None => Some(0),
        Some(i) if i + 1 < episodes.len() => Some(i + 1),
        Some(_) => None,
    }
}

/// The summary's section on the recorded trainings (empty when none was recorded).
pub fn section(algorithms: &[Algorithm], results: &[RunResult], objective_mm: f64) -> String {
    let trainings = recorded(algorithms, results);
    if trainings.is_empty() {
        return String::new();
    }
    let mut text = format!(
        "\n## Training evolution (`training.svg`, the paper's Fig. 11)\n\nInstance 0 at the largest budget, episode by episode (random exploration included; a last episode the budget cut is left out); objective {objective_mm} mm.\n\n| agent | interactions | episodes | reached the objective | every episode reaches it from episode |\n|---|---:|---:|---:|---:|\n"
    );
    for (run, episodes) in trainings {
        let reached = episodes.iter().filter(|e| e.reached).count();
        let from = reliable_from(episodes).map_or("never".to_string(), |i| i.to_string());
        let _ = writeln!(
            text,
            "| {} | {} | {} | {reached} | {from} |",
            run.key.algorithm,
            run.key.interactions,
            episodes.len()
        );
    }
    text
}

/// `training.svg`: per recorded algorithm a row of two panels, the steps of each episode and
/// its initial and final rms with the objective dashed. `None` when nothing was recorded.
pub fn svg(
    algorithms: &[Algorithm],
    results: &[RunResult],
    objective_mm: f64,
) -> anyhow::Result<Option<String>> {
    let trainings = recorded(algorithms, results);
    if trainings.is_empty() {
        return Ok(None);
    }
    let row_height = 360;
    let mut text = String::new();
    {
        let size = (1100, row_height * trainings.len() as u32);
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot)?;
        let rows = root.split_evenly((trainings.len(), 2));
        for (k, (run, episodes)) in trainings.iter().enumerate() {
            let n = episodes.len() as f64;
            let name = format!(
                "{}, {} interactions",
                run.key.algorithm, run.key.interactions
            );
            let max_steps = episodes.iter().map(|e| e.steps).max().unwrap_or(1) as f64;
            let mut steps = ChartBuilder::on(&rows[2 * k])
                .caption(format!("{name}: steps per episode"), ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(40)
                .build_cartesian_2d(-0.5..n - 0.5, 0.0..max_steps + 1.0)
                .map_err(plot)?;
            steps
                .configure_mesh()
                .x_desc("episode")
                .y_desc("steps")
                .draw()
                .map_err(plot)?;
            steps
                .draw_series(episodes.iter().enumerate().map(|(i, e)| {
                    let colour = if e.reached { BLUE } else { RED };
                    let x = i as f64;
                    Rectangle::new(
                        [(x - 0.4, 0.0), (x + 0.4, e.steps as f64)],
                        colour.mix(0.6).filled(),
                    )
                }))
                .map_err(plot)?;
            let rms_max = episodes
                .iter()
                .map(|e| e.initial_rms_mm.max(e.final_rms_mm))
                .fold(objective_mm, f64::max);
            let mut rms = ChartBuilder::on(&rows[2 * k + 1])
                .caption(format!("{name}: rms (mm)"), ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(40)
                .build_cartesian_2d(-0.5..n - 0.5, 0.0..rms_max * 1.05)
                .map_err(plot)?;
            rms.configure_mesh()
                .x_desc("episode")
                .y_desc("mm")
                .draw()
                .map_err(plot)?;
            for (label, colour, value) in [
                (
                    "initial",
                    BLACK,
                    (|e: &TrainingEpisode| e.initial_rms_mm) as fn(&_) -> f64,
                ),
                ("final", BLUE, |e: &TrainingEpisode| e.final_rms_mm),
            ] {
                let points: Vec<(f64, f64)> = episodes
                    .iter()
                    .enumerate()
                    .map(|(i, e)| (i as f64, value(e)))
                    .collect();
                rms.draw_series(LineSeries::new(points.clone(), colour.stroke_width(1)))
                    .map_err(plot)?
                    .label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
                rms.draw_series(points.iter().map(|&p| Circle::new(p, 2, colour.filled())))
                    .map_err(plot)?;
            }
            rms.draw_series(DashedLineSeries::new(
                vec![(-0.5, objective_mm), (n - 0.5, objective_mm)],
                6,
                4,
                RED.stroke_width(1),
            ))
            .map_err(plot)?
            .label("objective")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
            crate::plot::legend(&mut rms, SeriesLabelPosition::MiddleRight)?;
        }
        root.present().map_err(plot)?;
    }
    Ok(Some(text))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(reached: bool) -> TrainingEpisode {
        TrainingEpisode {
            steps: 1,
            initial_rms_mm: 3.0,
            final_rms_mm: if reached { 1.0 } else { 3.0 },
            reached,
        }
    }

    #[test]
    fn reliable_from_is_the_episode_after_the_last_failure() {
        let e = |pattern: &[bool]| pattern.iter().map(|&r| episode(r)).collect::<Vec<_>>();
        assert_eq!(reliable_from(&e(&[true, true])), Some(0));
        assert_eq!(
            reliable_from(&e(&[false, true, false, true, true])),
            Some(3)
        );
        assert_eq!(reliable_from(&e(&[true, false])), None);
        assert_eq!(reliable_from(&[]), Some(0));
    }
}
