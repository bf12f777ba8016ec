//! `pareto.png`: each gain point's mean tracking error against its largest torque after
//! the start-up, orientation on the left, position on the right, log axes. One marker
//! shape and colour per law, filled where the point meets the criterion, open where not;
//! each law's Pareto front of the feasible points, its gains written beside the front's
//! points; each law's best gains as a star with their values; the criterion's torque
//! limit as a dashed line. The axes cover the feasible points (the region that matters):
//! points beyond them sit on the edge as triangles, counted in the legend.

use crate::plots::axis::Axis;
use crate::plots::place::Placer;
use crate::plots::spec::{Anchor, Figure, Item, Key, LegendEntry, Marker, Panel, Part, Shape};
use crate::plots::style::{Dash, LineStyle, MUTED, SERIES, size};
use crate::sweep::config::{Criterion, Figure as Minimised};
use crate::sweep::report::{PointSummary, SweepReport};
use crate::table1::{law_legend, number};
use plotters::style::RGBColor;
use std::path::Path;

type Of = fn(&PointSummary) -> f64;

/// Writes the figure to `path` (`draws`: the draws per gain point, for the title).
///
/// # Errors
/// A message naming the file.
pub fn write(
    report: &SweepReport,
    criterion: &Criterion,
    draws: usize,
    path: &Path,
) -> Result<(), String> {
    let mut fig = figure(report, criterion, draws);
    let dir = path.parent().unwrap_or(Path::new("."));
    fig.file = path
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    crate::plots::render::render(&fig, dir)
        .map(drop)
        .map_err(|e| e.to_string())
}

/// A law's marker shape: circles, squares, then triangles.
fn shape(law: usize) -> Shape {
    [Shape::Circle, Shape::Square, Shape::TriangleUp][law % 3]
}

/// The figure's specification.
#[must_use]
pub fn figure(report: &SweepReport, criterion: &Criterion, draws: usize) -> Figure {
    let laws: Vec<&str> = report.best.iter().map(|b| b.law).collect();
    let panels: [(&str, &str, &str, Of); 2] = [
        ("orientation", "mean orientation RMSE", "rad", |p| {
            p.rmse_orient_rad.mean
        }),
        ("position", "mean position RMSE", "m", |p| p.rmse_pos_m.mean),
    ];
    let mut off_scale = 0;
    let mut limit_shown = false;
    let panels: Vec<Panel> = panels
        .into_iter()
        .map(|(title, quantity, unit, of)| {
            let (part, beyond) = panel(report, criterion, &laws, (quantity, unit), of);
            off_scale = off_scale.max(beyond);
            limit_shown |= part.x.contains(criterion.max_window_torque_nm);
            Panel {
                title: title.into(),
                parts: vec![part],
            }
        })
        .collect();
    let mut legend: Vec<LegendEntry> = laws
        .iter()
        .enumerate()
        .map(|(i, law)| LegendEntry {
            key: Key::Marker(Marker {
                shape: shape(i),
                size: 6,
                colour: SERIES[i % SERIES.len()],
                filled: true,
            }),
            label: law_legend(law),
        })
        .collect();
    legend.push(LegendEntry {
        key: Key::Marker(Marker {
            shape: Shape::Circle,
            size: 6,
            colour: MUTED,
            filled: false,
        }),
        label: "open: infeasible".into(),
    });
    legend.push(LegendEntry {
        key: Key::Line(LineStyle::series(0)),
        label: "Pareto front, labelled K_p/K_v".into(),
    });
    legend.push(LegendEntry {
        key: Key::Marker(best_marker(0)),
        label: format!(
            "best gains: least mean {}",
            match criterion.minimise {
                Minimised::RmseOrient => "orientation RMSE",
                Minimised::RmsePos => "position RMSE",
            }
        ),
    });
    legend.push(LegendEntry {
        key: Key::Line(limit_style()),
        label: format!(
            "torque limit {} N·m{}",
            number(criterion.max_window_torque_nm),
            if limit_shown {
                ""
            } else {
                " (beyond the axis)"
            }
        ),
    });
    if off_scale > 0 {
        legend.push(LegendEntry {
            key: Key::Marker(Marker {
                shape: Shape::TriangleUp,
                size: 6,
                colour: MUTED,
                filled: false,
            }),
            label: format!("{off_scale} points beyond the axes, on their edge"),
        });
    }
    let failed = report.points.iter().filter(|p| p.failed_runs > 0).count();
    Figure {
        file: "pareto".into(),
        title: format!(
            "Tracking error against peak torque after the start-up, per gain point (means over {draws} draws)"
        ),
        size: (1800, 860),
        legend,
        cols: 2,
        panels,
        note: Some(format!(
            "Feasible (filled): every draw runs without a fault, saturates on at most {} % of its ticks and commands at most {} N·m after the start-up.{}",
            number(100.0 * criterion.max_saturated_fraction),
            number(criterion.max_window_torque_nm),
            match failed {
                0 => String::new(),
                1 => " 1 gain point with a faulted draw is not shown.".into(),
                n => format!(" {n} gain points with a faulted draw are not shown."),
            }
        )),
    }
}

/// A gain with three significant digits (whole from 1000 on): 167, 7.53, 2154.
#[must_use]
pub fn gain3(v: f64) -> String {
    if v.abs() >= 1000.0 || v == 0.0 || !v.is_finite() {
        return format!("{v:.0}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    match s.contains('.') {
        true => s.trim_end_matches('0').trim_end_matches('.').to_owned(),
        false => s,
    }
}

/// The plotting area of one panel of this 1800 × 860 figure, about [px] (for placing
/// labels clear of the markers).
const PLOT: (f64, f64) = (780.0, 590.0);

fn limit_style() -> LineStyle {
    LineStyle::guide(RGBColor(60, 60, 60), Dash::Dashed)
}

fn best_marker(law: usize) -> Marker {
    Marker {
        shape: Shape::Star,
        size: 11,
        colour: SERIES[law % SERIES.len()],
        filled: true,
    }
}

/// (x, y) of a point: its mean window torque and `of`.
fn xy(p: &PointSummary, of: Of) -> (f64, f64) {
    (p.window_max_torque_nm.mean, of(p))
}

/// The points of one law not dominated in (torque, error) by another of its feasible points,
/// by increasing torque.
fn front<'p>(points: &[&'p PointSummary], of: Of) -> Vec<&'p PointSummary> {
    let mut feasible: Vec<&PointSummary> = points.iter().copied().filter(|p| p.feasible).collect();
    feasible.sort_by(|a, b| {
        let (a, b) = (xy(a, of), xy(b, of));
        a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1))
    });
    let mut best = f64::INFINITY;
    feasible
        .into_iter()
        .filter(|p| {
            let keep = of(p) < best;
            best = best.min(of(p));
            keep
        })
        .collect()
}

/// The ranges that show the feasible points: x up to the torque limit when it is near,
/// y up to twice the largest feasible error.
fn ranges(report: &SweepReport, criterion: &Criterion, of: Of) -> ((f64, f64), (f64, f64)) {
    let ok: Vec<&PointSummary> = report
        .points
        .iter()
        .filter(|p| p.failed_runs == 0)
        .collect();
    let anchor: Vec<&PointSummary> = match ok.iter().any(|p| p.feasible) {
        true => ok.iter().copied().filter(|p| p.feasible).collect(),
        false => ok.clone(),
    };
    let fold = |v: &mut dyn Iterator<Item = f64>| {
        v.filter(|v| v.is_finite() && *v > 0.0)
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (_, y_hi) = fold(&mut anchor.iter().map(|p| of(p)));
    let (_, x_feasible) = fold(&mut anchor.iter().map(|p| xy(p, of).0));
    let limit = criterion.max_window_torque_nm;
    let x_hi = if limit <= 2.0 * x_feasible {
        limit.max(x_feasible) * 1.1
    } else {
        x_feasible * 1.15
    };
    let y_hi = y_hi * 2.0;
    let inside = |p: &PointSummary| xy(p, of).0 <= x_hi && of(p) <= y_hi;
    let (x_lo, _) = fold(&mut ok.iter().filter(|p| inside(p)).map(|p| xy(p, of).0));
    let (y_lo, _) = fold(&mut ok.iter().filter(|p| inside(p)).map(|p| of(p)));
    if !(x_lo.is_finite() && y_lo.is_finite() && x_hi > 0.0 && y_hi > 0.0) {
        return ((1.0, 100.0), (1e-6, 1.0));
    }
    ((x_lo / 1.03, x_hi), (y_lo / 1.5, y_hi))
}

/// One panel and the count of its points beyond the axes.
fn panel(
    report: &SweepReport,
    criterion: &Criterion,
    laws: &[&str],
    (quantity, unit): (&str, &str),
    of: Of,
) -> (Part, usize) {
    let (xr, yr) = ranges(report, criterion, of);
    let x = Axis::log("largest |τ| after the start-up, mean", "N·m", xr);
    let y = Axis::log(quantity, unit, yr);
    let mut items = Vec::new();
    if x.contains(criterion.max_window_torque_nm) {
        items.push(Item::VLine {
            x: criterion.max_window_torque_nm,
            style: limit_style(),
        });
    }
    let mut beyond = 0;
    let mut fronts = Vec::new();
    for (i, law) in laws.iter().enumerate() {
        let colour = SERIES[i % SERIES.len()];
        let mine: Vec<&PointSummary> = report
            .points
            .iter()
            .filter(|p| p.law == *law && p.failed_runs == 0)
            .collect();
        let marker = |filled: bool, shape: Shape| Marker {
            shape,
            size: 5,
            colour,
            filled,
        };
        let (inside, outside): (Vec<_>, Vec<_>) = mine
            .iter()
            .map(|p| (xy(p, of), p.feasible))
            .partition(|&((px, py), _)| px <= x.range.1 && py <= y.range.1);
        beyond += outside.len();
        for filled in [false, true] {
            items.push(Item::Markers {
                points: inside
                    .iter()
                    .filter(|(_, f)| *f == filled)
                    .map(|(p, _)| *p)
                    .collect(),
                marker: marker(filled, shape(i)),
            });
        }
        // Beyond the axes: just inside the top edge (▲) or the right one (▶), open.
        let inward = |v: f64, (lo, hi): (f64, f64)| v.min(hi / (hi / lo).powf(0.02));
        for ((px, py), _) in outside {
            let shape = if py > y.range.1 {
                Shape::TriangleUp
            } else {
                Shape::TriangleRight
            };
            items.push(Item::Markers {
                points: vec![(inward(px, x.range), inward(py, y.range))],
                marker: marker(false, shape),
            });
        }
        let front = front(&mine, of);
        items.push(Item::Line {
            points: front.iter().map(|p| xy(p, of)).collect(),
            style: LineStyle::series(i),
        });
        fronts.push(front);
    }
    let mut placer = Placer::new(&x, &y, PLOT, &items);
    // Each best as a star, its gains beside it where they cover no marker.
    for (i, b) in report.best.iter().enumerate() {
        let Some(p) = b.point.map(|k| &report.points[k]) else {
            continue;
        };
        let at = xy(p, of);
        if !(x.contains(at.0) && y.contains(at.1)) {
            continue;
        }
        items.push(Item::Markers {
            points: vec![at],
            marker: best_marker(i),
        });
        placer.obstacle(at, 14.0);
        let text = format!(
            "{} best: K_p = {}, K_v = {}{}",
            b.law,
            gain3(p.kp),
            gain3(p.kv),
            if b.on_edge {
                " (on the grid's edge)"
            } else {
                ""
            }
        );
        let candidates: Vec<((i32, i32), Anchor)> = [24, 48, 72, 96]
            .into_iter()
            .flat_map(|d| {
                [
                    ((18, -d), Anchor::Left),
                    ((18, d), Anchor::Left),
                    ((-18, -d), Anchor::Right),
                    ((-18, d), Anchor::Right),
                ]
            })
            .collect();
        let (offset, anchor) = placer
            .place(at, &text, size::NOTE, &candidates)
            .unwrap_or(candidates[0]);
        items.push(Item::Text {
            at,
            offset,
            text,
            size: size::NOTE,
            colour: SERIES[i % SERIES.len()],
            anchor,
        });
    }
    // The front's gains, left or right of each point, where they cover no marker and no
    // other label (the best has its own).
    for (i, front) in fronts.iter().enumerate() {
        let best = report.best[i].point.map(|k| &report.points[k]);
        for p in front {
            let at = xy(p, of);
            if best.is_some_and(|b| std::ptr::eq(b, *p)) || !(x.contains(at.0) && y.contains(at.1))
            {
                continue;
            }
            let text = format!("{}/{}", gain3(p.kp), gain3(p.kv));
            let candidates = [((-10, 0), Anchor::Right), ((10, 0), Anchor::Left)];
            if let Some((offset, anchor)) = placer.place(at, &text, size::NOTE - 2, &candidates) {
                items.push(Item::Text {
                    at,
                    offset,
                    text,
                    size: size::NOTE - 2,
                    colour: SERIES[i % SERIES.len()],
                    anchor,
                });
            }
        }
    }
    (
        Part {
            items,
            ..Part::new(x, y)
        },
        beyond,
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::plots::axis::Scale;
    use crate::sweep::config::SweepConfig;
    use crate::sweep::report;
    use crate::sweep::runner::Sweep;

    /// The small sweep of `tools/tests/sweep.rs` with a window torque limit of 60 N·m, so
    /// that some points are infeasible and the limit falls inside the axis.
    pub(crate) fn small() -> (SweepReport, Criterion, usize) {
        let (mut config, base) =
            SweepConfig::load("tests/fixtures/sweep/small.toml".as_ref()).unwrap();
        config.criterion.max_window_torque_nm = 60.0;
        let sweep = Sweep::new(config, base);
        let runs = sweep.run_all(2, false);
        let r = report::report(&sweep, &runs);
        (r, sweep.config.criterion, sweep.draws.len())
    }

    #[test]
    fn pareto_marks_the_best_gains_the_limit_and_the_points_beyond_the_axes() {
        let (r, criterion, draws) = small();
        let fig = figure(&r, &criterion, draws);
        assert!(fig.title.contains("means over 2 draws"), "{}", fig.title);
        for (panel, of) in fig.panels.iter().zip([
            (|p: &PointSummary| p.rmse_orient_rad.mean) as Of,
            |p: &PointSummary| p.rmse_pos_m.mean,
        ]) {
            let part = &panel.parts[0];
            assert_eq!((part.x.scale, part.y.scale), (Scale::Log, Scale::Log));
            for a in [&part.x, &part.y] {
                assert!(a.ticks.len() >= 3, "{a:?}");
                assert!(a.ticks.iter().all(|t| !t.label.contains('e')), "{a:?}");
            }
            // The y axis ends at twice the largest feasible error.
            let feasible = r.points.iter().filter(|p| p.feasible).map(of);
            let worst = feasible.fold(0.0, f64::max);
            assert!((part.y.range.1 - 2.0 * worst).abs() < 1e-12 * worst);
            // The limit is a vertical line at 60 N·m.
            let vlines: Vec<f64> = part
                .items
                .iter()
                .filter_map(|i| match i {
                    Item::VLine { x, .. } => Some(*x),
                    _ => None,
                })
                .collect();
            assert_eq!(vlines, [60.0]);
            // Each law's best is a star at its point, its gains written beside it.
            let stars: Vec<(f64, f64)> = part
                .items
                .iter()
                .filter_map(|i| match i {
                    Item::Markers { points, marker } if marker.shape == Shape::Star => {
                        Some(points[0])
                    }
                    _ => None,
                })
                .collect();
            let bests: Vec<&PointSummary> =
                r.best.iter().map(|b| &r.points[b.point.unwrap()]).collect();
            assert_eq!(stars, bests.iter().map(|p| xy(p, of)).collect::<Vec<_>>());
            for (b, p) in r.best.iter().zip(&bests) {
                let text = format!(
                    "{} best: K_p = {}, K_v = {}",
                    b.law,
                    gain3(p.kp),
                    gain3(p.kv)
                );
                assert!(
                    part.items
                        .iter()
                        .any(|i| matches!(i, Item::Text { text: t, .. } if t.starts_with(&text))),
                    "no {text:?}"
                );
            }
            // Every point that did not fault is drawn once: inside, or on an edge.
            let drawn: usize = part
                .items
                .iter()
                .filter_map(|i| match i {
                    Item::Markers { points, marker } if marker.shape != Shape::Star => {
                        Some(points.len())
                    }
                    _ => None,
                })
                .sum();
            let ok = r.points.iter().filter(|p| p.failed_runs == 0).count();
            assert_eq!(drawn, ok);
        }
        assert!(fig.legend.iter().any(|e| e.label == "torque limit 60 N·m"));
    }

    #[test]
    fn gains_are_written_with_three_digits() {
        assert_eq!(gain3(2154.43), "2154");
        assert_eq!(gain3(88.11), "88.1");
        assert_eq!(gain3(7.533), "7.53");
        assert_eq!(gain3(166.81), "167");
        assert_eq!(gain3(200.0), "200");
    }
}
