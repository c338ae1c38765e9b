//! The studies' figures: every one is drawn with plotters into SVG text (no fonts or system
//! libraries needed), and a drawing error becomes the report's error through [`error`].
//! Study A's log-log panels and Study C's linear ones are here; Study B's and the search's
//! figures draw their own charts with the same backend.

use plotters::coord::combinators::BindKeyPoints as _;
use plotters::prelude::*;

/// A drawing error as the report's error.
pub fn error(e: impl std::fmt::Debug) -> anyhow::Error {
    anyhow::anyhow!("drawing a figure: {e:?}")
}

/// Draws `chart`'s legend at `position`: its series' labels on a pale box with a black border.
pub fn legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    DB: DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(error)
}

/// One line of points `(x, y, error)`, in x order.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points: x, y and the half-length of y's error bar.
    pub points: Vec<(f64, f64, f64)>,
}

/// One panel of series.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Its series.
    pub series: Vec<Series>,
}

/// The smallest y a log axis shows (optimalities of 0 sit on the floor).
const FLOOR: f64 = 1e-2;
/// One panel's size in pixels.
const PANEL: (u32, u32) = (420, 320);

/// The axes' ranges over every point of `panels`: x fitted with a tenth of a decade either side,
/// y from the floor (or the lowest point) to at least 1.
fn ranges(panels: &[Panel]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let points = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter()));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 1.0f64);
    for &(x, y, e) in points.filter(|p| p.0 > 0.0 && p.0.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min((y - e).max(FLOOR));
        y1 = y1.max(y + e);
    }
    if !x0.is_finite() {
        return (1.0..10.0, 0.1..1.0);
    }
    let pad = 10f64.powf(0.1);
    (x0 / pad..x1 * pad, y0 / 1.2..y1 * 1.2)
}

/// Panels side by side, log-log axes fitted to all their points (y floored at 1e-2), each
/// series a line with its points and error bars, a legend per panel.
pub fn loglog_panels(panels: &[Panel], x_label: &str, y_label: &str) -> anyhow::Result<String> {
    let (xs, ys) = ranges(panels);
    let mut text = String::new();
    {
        let size = (PANEL.0 * panels.len().max(1) as u32, PANEL.1);
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(error)?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (panel, area) in panels.iter().zip(&areas) {
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(
                    xs.clone().log_scale().with_key_points(ticks(&xs)),
                    ys.clone().log_scale().with_key_points(ticks(&ys)),
                )
                .map_err(error)?;
            chart
                .configure_mesh()
                .x_label_formatter(&|x| tick(*x))
                .y_label_formatter(&|y| tick(*y))
                .x_desc(x_label)
                .y_desc(y_label)
                .draw()
                .map_err(error)?;
            for (k, series) in panel.series.iter().enumerate() {
                draw_series(&mut chart, series, Palette99::pick(k).to_rgba(), FLOOR)?;
            }
            legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        root.present().map_err(error)?;
    }
    Ok(text)
}

/// Ticks at 1, 2 and 5 times the powers of ten inside `range`.
fn ticks(range: &std::ops::Range<f64>) -> Vec<f64> {
    (-3..=7)
        .flat_map(|d| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(d)))
        .filter(|t| range.contains(t))
        .collect()
}

/// A tick label: up to three significant digits, no trailing zeros.
fn tick(value: f64) -> String {
    if value.abs() >= 1000.0 {
        return format!("{value:.0}");
    }
    let text = format!("{value:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// Panels side by side with linear axes, each fitted to its own points (x from 0) and to its
/// dashed horizontal reference line where it has one (a threshold), each series a line with
/// its points and error bars, a legend per panel.
pub fn linear_panels(
    panels: &[(Panel, Option<(String, f64)>)],
    x_label: &str,
    y_label: &str,
) -> anyhow::Result<String> {
    let mut text = String::new();
    {
        let size = (PANEL.0 * panels.len().max(1) as u32, PANEL.1);
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(error)?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for ((panel, reference), area) in panels.iter().zip(&areas) {
            let (xs, ys) = linear_ranges(panel, reference.as_ref().map(|r| r.1));
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(xs.clone(), ys)
                .map_err(error)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .draw()
                .map_err(error)?;
            for (k, series) in panel.series.iter().enumerate() {
                draw_series(
                    &mut chart,
                    series,
                    Palette99::pick(k).to_rgba(),
                    f64::NEG_INFINITY,
                )?;
            }
            if let Some((label, y)) = reference {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(xs.start, *y), (xs.end, *y)],
                        6,
                        4,
                        BLACK.stroke_width(1),
                    ))
                    .map_err(error)?
                    .label(label)
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK));
            }
            legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        root.present().map_err(error)?;
    }
    Ok(text)
}

/// A linear panel's ranges: x from 0 to a twentieth past its largest point, y over its points'
/// error bars and the reference, with a tenth of the span either side.
fn linear_ranges(
    panel: &Panel,
    reference: Option<f64>,
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let points = panel.series.iter().flat_map(|s| s.points.iter());
    let finite = points.filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite());
    let (mut x1, mut y0, mut y1) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y, e) in finite {
        x1 = x1.max(x);
        y0 = y0.min(y - e);
        y1 = y1.max(y + e);
    }
    if let Some(r) = reference.filter(|r| r.is_finite()) {
        y0 = y0.min(r);
        y1 = y1.max(r);
    }
    if !(y0.is_finite() && y1.is_finite()) {
        return (0.0..1.0, 0.0..1.0);
    }
    let pad = ((y1 - y0) * 0.1).max(1e-9);
    (0.0..(x1 * 1.05).max(1.0), y0 - pad..y1 + pad)
}

/// One series: its line, its points with error bars (y at least `floor`: a log axis's), and
/// its legend entry.
fn draw_series<X, Y>(
    chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<X, Y>>,
    series: &Series,
    colour: RGBAColor,
    floor: f64,
) -> anyhow::Result<()>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    let at = |&(x, y, _): &(f64, f64, f64)| (x, y.max(floor));
    chart
        .draw_series(LineSeries::new(
            series.points.iter().map(at),
            colour.stroke_width(2),
        ))
        .map_err(error)?
        .label(&series.label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
    chart
        .draw_series(series.points.iter().map(|&(x, y, e)| {
            let (low, high) = ((y - e).max(floor), (y + e).max(floor));
            ErrorBar::new_vertical(x, low, y.max(floor), high, colour.filled(), 6)
        }))
        .map_err(error)?;
    chart
        .draw_series(
            series
                .points
                .iter()
                .map(|p| Circle::new(at(p), 3, colour.filled())),
        )
        .map_err(error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(title: &str, label: &str, points: Vec<(f64, f64, f64)>) -> Panel {
        Panel {
            title: title.into(),
            series: vec![Series {
                label: label.into(),
                points,
            }],
        }
    }

    #[test]
    fn log_log_panels_name_their_series_and_axes() {
        let panels = [
            panel(
                "with replay",
                "FERL",
                vec![(10.0, 0.5, 0.1), (100.0, 1.0, 0.0)],
            ),
            panel(
                "without replay",
                "DQN",
                vec![(10.0, 0.0, 0.0), (1000.0, 0.3, 0.05)],
            ),
        ];
        let svg = loglog_panels(&panels, "training steps", "optimality").unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for text in [
            "with replay",
            "without replay",
            "FERL",
            "DQN",
            "training steps",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        // Two panels side by side.
        assert!(
            svg.contains(&format!("width=\"{}\"", 2 * PANEL.0)),
            "{}",
            &svg[..200]
        );
    }

    #[test]
    fn ticks_are_1_2_5_per_decade_with_short_labels() {
        assert_eq!(ticks(&(0.15..12.0)), [0.2, 0.5, 1.0, 2.0, 5.0, 10.0]);
        let labels: Vec<String> = [0.01, 0.5, 1.0, 20.0, 5000.0].map(tick).to_vec();
        assert_eq!(labels, ["0.01", "0.5", "1", "20", "5000"]);
    }

    #[test]
    fn the_axes_cover_every_point_and_survive_empty_panels() {
        let (xs, ys) = ranges(&[panel("p", "s", vec![(20.0, 0.0, 0.0), (500.0, 3.0, 1.0)])]);
        assert!(xs.start < 20.0 && xs.end > 500.0, "{xs:?}");
        assert!(ys.start < FLOOR && ys.end > 4.0, "{ys:?}");
        assert_eq!(ranges(&[]), (1.0..10.0, 0.1..1.0));
        assert!(loglog_panels(&[], "x", "y").unwrap().contains("<svg"));
    }
}
