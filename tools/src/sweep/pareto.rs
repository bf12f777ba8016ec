//! `pareto.png`: each gain point's mean tracking error against its largest torque inside
//! the window, one colour per law, the feasible points filled and each law's Pareto front
//! drawn; orientation on the left, position on the right, log axes.

use crate::plots::{COLOURS, FAMILY, font_registered, tick};
use crate::sweep::report::{PointSummary, SweepReport};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type Of = fn(&PointSummary) -> f64;

/// Writes the figure to `path`.
///
/// # Errors
/// A message naming the file.
pub fn write(report: &SweepReport, path: &Path) -> Result<(), String> {
    let failed = |e: String| format!("cannot write {}: {e}", path.display());
    font_registered().map_err(|()| failed("the embedded font is invalid".into()))?;
    draw(report, path).map_err(|e| failed(e.to_string()))
}

fn draw(report: &SweepReport, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(path, (1600, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let body = root.margin(12, 0, 0, 0).titled(
        "Tracking error against peak torque (means over the draws; filled: feasible; line: Pareto front)",
        (FAMILY, 26),
    )?;
    let halves = body.split_evenly((1, 2));
    let panels: [(&str, &str, Of); 2] = [
        ("orientation", "mean orientation RMSE [rad]", |p| {
            p.rmse_orient_rad.mean
        }),
        ("position", "mean position RMSE [m]", |p| p.rmse_pos_m.mean),
    ];
    for ((title, unit, of), area) in panels.into_iter().zip(&halves) {
        panel(area, report, title, unit, of)?;
    }
    root.present()?;
    Ok(())
}

/// The positive range of `values`, padded for a log axis.
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        1e-6..1.0
    } else {
        lo / 1.3..hi * 1.3
    }
}

/// The points of one law not dominated in (torque, error) by another of its feasible points.
fn front(points: &[&PointSummary], of: Of) -> Vec<(f64, f64)> {
    let mut xy: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.feasible)
        .map(|p| (p.window_max_torque_nm.mean, of(p)))
        .collect();
    xy.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut best = f64::INFINITY;
    xy.into_iter()
        .filter(|&(_, e)| {
            let keep = e < best;
            best = best.min(e);
            keep
        })
        .collect()
}

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    report: &SweepReport,
    title: &str,
    unit: &str,
    of: Of,
) -> Result<(), Box<dyn std::error::Error>> {
    let ok = |p: &&PointSummary| p.failed_runs == 0;
    let x = log_range(
        report
            .points
            .iter()
            .filter(ok)
            .map(|p| p.window_max_torque_nm.mean),
    );
    let y = log_range(report.points.iter().filter(ok).map(of));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, 22))
        .margin(16)
        .margin_right(28)
        .x_label_area_size(52)
        .y_label_area_size(90)
        .build_cartesian_2d(x.log_scale(), y.log_scale())?;
    chart
        .configure_mesh()
        .x_desc("mean max |τ| inside the window [N·m]")
        .y_desc(unit)
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .x_label_formatter(&|v| tick(v, 0.0))
        .y_label_formatter(&|v| tick(v, 0.0))
        .x_labels(10)
        .y_labels(10)
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()?;
    for (i, law) in report.best.iter().map(|b| b.law).enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let mine: Vec<&PointSummary> = report
            .points
            .iter()
            .filter(|p| p.law == law)
            .filter(ok)
            .collect();
        chart
            .draw_series(mine.iter().map(|p| {
                let style = if p.feasible {
                    colour.filled()
                } else {
                    colour.stroke_width(1)
                };
                Circle::new((p.window_max_torque_nm.mean, of(p)), 4, style)
            }))?
            .label(law)
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        chart.draw_series(LineSeries::new(front(&mine, of), colour.stroke_width(2)))?;
    }
    chart
        .configure_series_labels()
        .label_font((FAMILY, 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}
