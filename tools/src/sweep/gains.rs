//! `gains.png`: the sweep's grid as maps, one per law (columns) and figure (rows: mean
//! orientation RMSE, mean position RMSE), K_p across and K_v up on log axes at the grid's
//! values. Each cell carries its value; feasible cells are coloured on a log scale shared
//! by the laws (viridis: its lightness rises with the value, so it reads in greyscale),
//! infeasible ones are left pale, faulted ones grey; each law's best gains are outlined.

use crate::plots::axis::{Axis, Scale, Tick, WIDE_DECADES, si_prefix};
use crate::plots::spec::{Anchor, Figure, Item, Key, LegendEntry, Marker, Panel, Part, Shape};
use crate::plots::style::{MUTED, size};
use crate::sweep::pareto::gain3;
use crate::sweep::report::{PointSummary, SweepReport};
use crate::table1::{law_legend, number};
use plotters::style::RGBColor;
use std::path::Path;

type Of = fn(&PointSummary) -> f64;

/// Pale: a cell whose point misses the criterion.
const INFEASIBLE: RGBColor = RGBColor(246, 246, 246);
/// Grey: a cell with a faulted draw.
const FAULTED: RGBColor = RGBColor(150, 150, 150);

/// Writes the figure to `path` (`draws`: the draws per gain point, for the note).
///
/// # Errors
/// A message naming the file.
pub fn write(report: &SweepReport, draws: usize, path: &Path) -> Result<(), String> {
    let mut fig = figure(report, draws);
    fig.file = path
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    crate::plots::render::render(&fig, path.parent().unwrap_or(Path::new(".")))
        .map(drop)
        .map_err(|e| e.to_string())
}

/// Viridis at `f` ∈ [0, 1], from its nine stops (matplotlib's values).
#[must_use]
pub fn viridis(f: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    } * 8.0;
    let (i, w) = ((f.floor() as usize).min(7), f - f.floor().min(7.0));
    let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * w).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black on light colours, white on dark ones.
fn ink(c: RGBColor) -> RGBColor {
    let lightness = 0.299 * f64::from(c.0) + 0.587 * f64::from(c.1) + 0.114 * f64::from(c.2);
    if lightness > 140.0 {
        RGBColor(0, 0, 0)
    } else {
        RGBColor(255, 255, 255)
    }
}

/// Three significant digits, no exponent.
fn short(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// The sorted distinct values of a gain over the points.
fn values(points: &[PointSummary], gain: fn(&PointSummary) -> f64) -> Vec<f64> {
    let mut v: Vec<f64> = points.iter().map(gain).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Cell edges around grid values: geometric midpoints, half a step beyond the ends.
fn edges(v: &[f64]) -> Vec<f64> {
    match v {
        [] => vec![1.0, 10.0],
        [only] => vec![only / 1.5, only * 1.5],
        _ => {
            let mid: Vec<f64> = v.windows(2).map(|w| (w[0] * w[1]).sqrt()).collect();
            let first = v[0] * v[0] / mid[0];
            let last = v[v.len() - 1] * v[v.len() - 1] / mid[mid.len() - 1];
            std::iter::once(first)
                .chain(mid)
                .chain(std::iter::once(last))
                .collect()
        }
    }
}

/// A log axis with a tick at each grid value.
fn grid_axis(label: &str, v: &[f64]) -> Axis {
    let e = edges(v);
    Axis {
        label: label.into(),
        range: (e[0], e[e.len() - 1]),
        scale: Scale::Log,
        ticks: v
            .iter()
            .map(|&value| Tick {
                value,
                label: gain3(value),
            })
            .collect(),
        minor: Vec::new(),
    }
}

/// The figure's specification.
#[must_use]
pub fn figure(report: &SweepReport, draws: usize) -> Figure {
    let rows: [(&str, &str, Of); 2] = [
        ("mean orientation RMSE", "rad", |p| p.rmse_orient_rad.mean),
        ("mean position RMSE", "m", |p| p.rmse_pos_m.mean),
    ];
    let mut panels = Vec::new();
    for (what, unit, of) in rows {
        // One colour scale for the row: the feasible points of every law.
        let feasible = report.points.iter().filter(|p| p.feasible).map(of);
        let (lo, hi) = feasible
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        let (lo, hi) = if lo <= hi {
            (lo, hi.max(lo * 1.01))
        } else {
            (1e-3, 1.0)
        };
        let (factor, prefix) = si_prefix(hi);
        for b in &report.best {
            let mine: Vec<PointSummary> = report
                .points
                .iter()
                .filter(|p| p.law == b.law)
                .cloned()
                .collect();
            let best = b.point.map(|k| &report.points[k]);
            panels.push(Panel {
                title: format!("{}: {what} [{prefix}{unit}]", law_legend(b.law)),
                parts: vec![
                    map(&mine, of, (lo, hi), factor, best),
                    colour_bar(unit, (lo, hi)),
                ],
            });
        }
    }
    Figure {
        file: "gains".into(),
        title: "Tracking error over the sweep's gains, each law and gain point".into(),
        size: (1800, 1060),
        legend: vec![
            LegendEntry {
                key: Key::Fill(viridis(0.4)),
                label: "feasible: the value's colour".into(),
            },
            LegendEntry {
                key: Key::Fill(INFEASIBLE),
                label: "infeasible (the criterion's limits)".into(),
            },
            LegendEntry {
                key: Key::Fill(FAULTED),
                label: "a draw faulted".into(),
            },
            LegendEntry {
                key: Key::Marker(Marker {
                    shape: Shape::Square,
                    size: 8,
                    colour: RGBColor(0, 0, 0),
                    filled: false,
                }),
                label: "outlined: the law's best gains".into(),
            },
        ],
        cols: report.best.len().max(1),
        panels,
        note: Some(format!(
            "Each cell: the mean over {draws} draws of the declared mismatch, in the panel's unit; the colour scale is shared by the laws."
        )),
    }
}

/// One law's map: a cell per gain point, coloured by `of` on [lo, hi] when feasible.
fn map(
    points: &[PointSummary],
    of: Of,
    (lo, hi): (f64, f64),
    factor: f64,
    best: Option<&PointSummary>,
) -> Part {
    let (kp, kv) = (values(points, |p| p.kp), values(points, |p| p.kv));
    let (ekp, ekv) = (edges(&kp), edges(&kv));
    let mut items = Vec::new();
    let mut outline = None;
    for p in points {
        let (Some(i), Some(j)) = (
            kp.iter().position(|&v| v == p.kp),
            kv.iter().position(|&v| v == p.kv),
        ) else {
            continue;
        };
        let (x, y) = ((ekp[i], ekp[i + 1]), (ekv[j], ekv[j + 1]));
        let value = of(p);
        let (fill, text) = if p.failed_runs > 0 {
            (FAULTED, "fault".to_owned())
        } else if p.feasible {
            let f = (value / lo).ln() / (hi / lo).ln();
            (viridis(f), short(value * factor))
        } else {
            (INFEASIBLE, short(value * factor))
        };
        items.push(Item::Rect {
            x,
            y,
            fill: Some(fill),
            outline: Some((RGBColor(255, 255, 255), 1)),
        });
        items.push(Item::Text {
            at: ((x.0 * x.1).sqrt(), (y.0 * y.1).sqrt()),
            offset: (0, 0),
            text,
            size: size::NOTE - 2,
            colour: if p.feasible && p.failed_runs == 0 {
                ink(fill)
            } else if p.failed_runs > 0 {
                RGBColor(255, 255, 255)
            } else {
                MUTED
            },
            anchor: Anchor::Centre,
        });
        if best.is_some_and(|b| b.kp == p.kp && b.kv == p.kv) {
            outline = Some((x, y));
        }
    }
    if let Some((x, y)) = outline {
        for (colour, width) in [(RGBColor(0, 0, 0), 7), (RGBColor(255, 255, 255), 3)] {
            items.push(Item::Rect {
                x,
                y,
                fill: None,
                outline: Some((colour, width)),
            });
        }
    }
    Part {
        items,
        ..Part::new(grid_axis("K_p [1/s²]", &kp), grid_axis("K_v [1/s]", &kv))
    }
}

/// The colour scale, as a narrow chart with the value's log axis.
fn colour_bar(unit: &str, (lo, hi): (f64, f64)) -> Part {
    // The panel's title names the quantity and unit; the bar's ticks are enough.
    let mut y = Axis {
        label: String::new(),
        ..Axis::log("", unit, (lo, hi))
    };
    // A wide range labels decades in the base unit: relabel them in the cells' unit.
    if (hi / lo).log10() >= WIDE_DECADES {
        let (factor, _) = si_prefix(hi);
        for t in &mut y.ticks {
            t.label = number(t.value * factor);
        }
    }
    let steps = 64;
    let items = (0..steps)
        .map(|k| {
            let (a, b) = (
                f64::from(k) / f64::from(steps),
                f64::from(k + 1) / f64::from(steps),
            );
            let at = |f: f64| lo * (hi / lo).powf(f);
            Item::Rect {
                x: (0.0, 1.0),
                y: (at(a), at(b)),
                fill: Some(viridis((a + b) / 2.0)),
                outline: None,
            }
        })
        .collect();
    Part {
        weight: 0.12,
        subtitle: None,
        x: Axis {
            label: String::new(),
            range: (0.0, 1.0),
            scale: Scale::Linear,
            ticks: Vec::new(),
            minor: Vec::new(),
        },
        y,
        items,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::pareto::tests::small;

    #[test]
    fn the_map_has_a_cell_per_point_and_outlines_each_best() {
        let (r, _, draws) = small();
        let fig = figure(&r, draws);
        assert_eq!(fig.panels.len(), 2 * r.best.len());
        for (k, panel) in fig.panels.iter().enumerate() {
            let (law, of): (&str, Of) = match k / r.best.len() {
                0 => (r.best[k % 2].law, |p| p.rmse_orient_rad.mean),
                _ => (r.best[k % 2].law, |p| p.rmse_pos_m.mean),
            };
            let map = &panel.parts[0];
            let mine: Vec<&PointSummary> = r.points.iter().filter(|p| p.law == law).collect();
            let filled: Vec<RGBColor> = map
                .items
                .iter()
                .filter_map(|i| match i {
                    Item::Rect { fill: Some(f), .. } => Some(*f),
                    _ => None,
                })
                .collect();
            assert_eq!(filled.len(), mine.len(), "{}", panel.title);
            let pale = filled.iter().filter(|c| **c == INFEASIBLE).count();
            let infeasible = mine
                .iter()
                .filter(|p| !p.feasible && p.failed_runs == 0)
                .count();
            assert_eq!(pale, infeasible);
            // The texts are the values in the panel's unit.
            let unit = if panel.title.contains("[mrad]") || panel.title.contains("[mm]") {
                1e3
            } else {
                1.0
            };
            for p in mine.iter().filter(|p| p.failed_runs == 0) {
                let text = short(of(p) * unit);
                assert!(
                    map.items
                        .iter()
                        .any(|i| matches!(i, Item::Text { text: t, .. } if *t == text)),
                    "{}: no {text}",
                    panel.title
                );
            }
            // The best is outlined (black, then white inside).
            let outlines = map
                .items
                .iter()
                .filter(|i| matches!(i, Item::Rect { fill: None, .. }))
                .count();
            assert_eq!(outlines, 2);
            assert_eq!(map.x.tick_values(), values(&r.points, |p| p.kp));
        }
    }

    #[test]
    fn viridis_is_dark_to_light() {
        let lightness =
            |c: RGBColor| 0.299 * f64::from(c.0) + 0.587 * f64::from(c.1) + 0.114 * f64::from(c.2);
        let l: Vec<f64> = (0..=10)
            .map(|k| lightness(viridis(f64::from(k) / 10.0)))
            .collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]), "{l:?}");
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(edges(&[1.0, 100.0]), [0.1, 10.0, 1000.0]);
    }
}
