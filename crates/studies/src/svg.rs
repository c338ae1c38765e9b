//! A minimal SVG writer for the studies' log-log plots (points with error bars, one panel per
//! setting); no fonts or libraries needed.

use std::fmt::Write as _;

/// One line of points `(x, y, error)`.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points, in x order.
    pub points: Vec<(f64, f64, f64)>,
}

/// One panel.
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Its series.
    pub series: Vec<Series>,
}

const COLOURS: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];

/// Panels side by side, log-log axes fitted to all points (y floored at 1e-2).
pub fn loglog_panels(panels: &[Panel], x_label: &str, y_label: &str) -> String {
    let (w, h, margin) = (420.0, 320.0, 60.0);
    let points = || {
        panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter()))
    };
    let (mut x0, mut x1) = (f64::INFINITY, 0.0f64);
    let (mut y0, mut y1) = (f64::INFINITY, 0.0f64);
    for &(x, y, _) in points() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y.max(1e-2));
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (1.0, 10.0, 0.1, 1.0);
    }
    let (lx0, lx1) = (x0.log10() - 0.1, x1.log10() + 0.1);
    let (ly0, ly1) = (y0.log10() - 0.05, y1.max(1.0).log10() + 0.05);
    let sx = |x: f64| margin + (x.log10() - lx0) / (lx1 - lx0) * (w - 1.5 * margin);
    let sy = |y: f64| h - margin - (y.max(1e-2).log10() - ly0) / (ly1 - ly0) * (h - 1.5 * margin);
    let total_w = w * panels.len().max(1) as f64;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{total_w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n"
    );
    for (p, panel) in panels.iter().enumerate() {
        let dx = p as f64 * w;
        let _ = writeln!(svg, "<g transform=\"translate({dx},0)\">");
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"20\" text-anchor=\"middle\">{}</text>",
            w / 2.0,
            panel.title
        );
        let _ = writeln!(
            svg,
            "<rect x=\"{margin}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>",
            margin / 2.0,
            w - 1.5 * margin,
            h - 1.5 * margin
        );
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{x_label}</text>",
            w / 2.0,
            h - 15.0
        );
        let _ = writeln!(
            svg,
            "<text x=\"15\" y=\"{}\" transform=\"rotate(-90 15 {})\" text-anchor=\"middle\">{y_label}</text>",
            h / 2.0,
            h / 2.0
        );
        for decade in (lx0.ceil() as i32)..=(lx1.floor() as i32) {
            let x = sx(10f64.powi(decade));
            let _ = writeln!(
                svg,
                "<text x=\"{x}\" y=\"{}\" text-anchor=\"middle\">1e{decade}</text>",
                h - margin + 15.0
            );
        }
        let ticks: Vec<f64> = if y1 > 1.5 {
            (-2..=6)
                .flat_map(|d| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(d)))
                .collect()
        } else {
            vec![0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
        };
        for tick in ticks {
            if tick.log10() >= ly0 && tick.log10() <= ly1 {
                let _ = writeln!(
                    svg,
                    "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{tick}</text>",
                    margin - 4.0,
                    sy(tick) + 4.0
                );
            }
        }
        for (k, series) in panel.series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let path: Vec<String> = series
                .points
                .iter()
                .map(|&(x, y, _)| format!("{:.1},{:.1}", sx(x), sy(y)))
                .collect();
            let _ = writeln!(
                svg,
                "<polyline fill=\"none\" stroke=\"{colour}\" points=\"{}\"/>",
                path.join(" ")
            );
            for &(x, y, e) in &series.points {
                let _ = writeln!(
                    svg,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{colour}\"/>",
                    sx(x),
                    sy(y)
                );
                let _ = writeln!(
                    svg,
                    "<line x1=\"{0:.1}\" x2=\"{0:.1}\" y1=\"{1:.1}\" y2=\"{2:.1}\" stroke=\"{colour}\"/>",
                    sx(x),
                    sy(y - e),
                    sy(y + e)
                );
            }
            let _ = writeln!(
                svg,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"end\" fill=\"{colour}\">{}</text>",
                w - margin / 2.0 - 6.0,
                margin / 2.0 + 18.0 * (k as f64 + 1.0),
                series.label
            );
        }
        svg.push_str("</g>\n");
    }
    svg.push_str("</svg>\n");
    svg
}
