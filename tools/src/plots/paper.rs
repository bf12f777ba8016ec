//! The paper's Figs 2-5 (Chandra et al., IFAC 2020) from runs: pose error, velocity
//! error, error norms (linear, as the paper, and log with the paper's Table 1 beside the
//! runs), joint torques. Where the run is longer than Table 1's window start, the time
//! axes of Figs 2-4 break there: the start-up transient at its scale on the left, the
//! window at its own scale on the right, so that neither is flat.

use super::axis::Axis;
use super::spec::{Figure, Item, Key, LegendEntry, Panel, Part};
use super::style::{Dash, LineStyle, SHADE};
use crate::closed_loop::RunLog;
use crate::table1::PaperFigures;
use plotters::style::RGBColor;
use record::Row;

/// One run to draw.
#[derive(Clone, Debug)]
pub struct Curve<'a> {
    /// Legend text: the law and its gains (`crate::table1::run_label`).
    pub label: String,
    /// The run.
    pub log: &'a RunLog,
    /// The paper's Table 1 figures for this run, if it is one of the paper's.
    pub paper: Option<PaperFigures>,
}

/// What every figure of a set shares.
#[derive(Clone, Debug)]
pub struct Options {
    /// Start of Table 1's window [s] (it ends with the run): the time axes of Figs 2-4
    /// break there, and the time before it is shaded elsewhere.
    pub window_from: f64,
    /// What the runs are (a mismatch set, a recording's file), appended to each title.
    pub context: Option<String>,
}

/// A quantity of a row: panel title, symbol, SI unit, the value.
type Quantity = (String, &'static str, &'static str, fn(&Row) -> f64);

/// The figures' specifications, in file order: `fig2_pose_error`, `fig3_velocity_error`,
/// `fig4_error_norms`, `fig4_error_norms_log`, `fig5_joint_torques`.
#[must_use]
pub fn figures(curves: &[Curve<'_>], opts: &Options) -> Vec<Figure> {
    let set = Set::new(curves, opts);
    let xyz = ["x", "y", "z"];
    let component = |what: &str, i: usize| format!("{what}, {}", xyz[i]);
    let pose: [Vec<Quantity>; 2] = [
        vec![
            (component("position error", 0), "p_d − p_c", "m", |r| {
                r.pose_error[0]
            }),
            (component("position error", 1), "p_d − p_c", "m", |r| {
                r.pose_error[1]
            }),
            (component("position error", 2), "p_d − p_c", "m", |r| {
                r.pose_error[2]
            }),
        ],
        vec![
            (
                component("orientation error", 0),
                "rot. vector of q_d·q_c*",
                "rad",
                |r| r.pose_error[3],
            ),
            (
                component("orientation error", 1),
                "rot. vector of q_d·q_c*",
                "rad",
                |r| r.pose_error[4],
            ),
            (
                component("orientation error", 2),
                "rot. vector of q_d·q_c*",
                "rad",
                |r| r.pose_error[5],
            ),
        ],
    ];
    let velocity: [Vec<Quantity>; 2] = [
        vec![
            (
                component("angular velocity error", 0),
                "ω_d − ω_c",
                "rad/s",
                |r| r.velocity_error[0],
            ),
            (
                component("angular velocity error", 1),
                "ω_d − ω_c",
                "rad/s",
                |r| r.velocity_error[1],
            ),
            (
                component("angular velocity error", 2),
                "ω_d − ω_c",
                "rad/s",
                |r| r.velocity_error[2],
            ),
        ],
        vec![
            (
                component("tip velocity error", 0),
                "v_d − v_c",
                "m/s",
                |r| r.velocity_error[3],
            ),
            (
                component("tip velocity error", 1),
                "v_d − v_c",
                "m/s",
                |r| r.velocity_error[4],
            ),
            (
                component("tip velocity error", 2),
                "v_d − v_c",
                "m/s",
                |r| r.velocity_error[5],
            ),
        ],
    ];
    let norms: [Quantity; 2] = [
        (
            "position error norm".into(),
            "‖p_d − p_c‖",
            "m",
            |r| r.position_error(),
        ),
        (
            "orientation error angle".into(),
            "angle of q_d·q_c*",
            "rad",
            |r| r.orientation_error(),
        ),
    ];
    // Two columns (the groups), the components x, y, z down the rows.
    let rows_of = |groups: &[Vec<Quantity>; 2]| -> Vec<Panel> {
        let [a, b] = groups.each_ref().map(|g| set.signed_row(g));
        a.into_iter().zip(b).flat_map(|(a, b)| [a, b]).collect()
    };
    let (rows, cols) = grid(set.joints.len());
    vec![
        Figure {
            size: (1800, 3 * 400 + 170),
            ..set.figure(
                "fig2_pose_error",
                "Fig. 2 — pose error, desired − current",
                2,
                rows_of(&pose),
            )
        },
        Figure {
            size: (1800, 3 * 400 + 170),
            ..set.figure(
                "fig3_velocity_error",
                "Fig. 3 — velocity error, desired − current",
                2,
                rows_of(&velocity),
            )
        },
        set.figure(
            "fig4_error_norms",
            "Fig. 4 — position and orientation error norms",
            2,
            norms.iter().map(|q| set.norm_panel(q)).collect(),
        ),
        set.log_norms(&norms),
        Figure {
            size: ((cols as u32 * 440).max(900), rows as u32 * 430 + 160),
            ..set.torques(cols)
        },
    ]
}

/// Rows and columns for `n` panels: at most 4 columns, rows as even as possible.
#[must_use]
pub fn grid(n: usize) -> (usize, usize) {
    let rows = n.div_ceil(4).max(1);
    (rows, n.div_ceil(rows).max(1))
}

/// The runs and what the figures share.
struct Set<'c, 'a> {
    curves: &'c [Curve<'a>],
    context: Option<String>,
    /// Table 1's window start, if the time axes break there.
    split: Option<f64>,
    window_from: f64,
    end: f64,
    joints: Vec<String>,
}

impl<'c, 'a> Set<'c, 'a> {
    fn new(curves: &'c [Curve<'a>], opts: &Options) -> Self {
        let end = curves
            .iter()
            .filter_map(|c| c.log.rows.last())
            .map(|r| r.t)
            .fold(0.0, f64::max);
        let end = if end > 0.0 { end } else { 1.0 };
        let w = opts.window_from;
        let joints = curves
            .iter()
            .map(|c| &c.log.joints)
            .max_by_key(|j| j.len())
            .cloned()
            .unwrap_or_default();
        Self {
            curves,
            context: opts.context.clone(),
            split: (w > 0.0 && w < 0.8 * end).then_some(w),
            window_from: w,
            end,
            joints,
        }
    }

    /// A figure with the runs' legend (and `extra` entries after it).
    fn figure(&self, file: &str, title: &str, cols: usize, panels: Vec<Panel>) -> Figure {
        self.figure_with(file, title, cols, panels, Vec::new())
    }

    fn figure_with(
        &self,
        file: &str,
        title: &str,
        cols: usize,
        panels: Vec<Panel>,
        extra: Vec<LegendEntry>,
    ) -> Figure {
        let rows = panels.len().div_ceil(cols.max(1)).max(1) as u32;
        let mut legend: Vec<LegendEntry> = self
            .curves
            .iter()
            .enumerate()
            .map(|(i, c)| LegendEntry {
                key: Key::Line(LineStyle::series(i)),
                label: c.label.clone(),
            })
            .collect();
        legend.extend(extra);
        let note = self.split.map(|w| {
            format!(
                "Each panel: the start-up transient (t ≤ {w} s) at its scale, then Table 1's window ({w}, {}] s at its own; laid out as the paper's figure.",
                tidy(self.end)
            )
        });
        Figure {
            file: file.into(),
            title: match &self.context {
                Some(c) => format!("{title} — {c}"),
                None => title.into(),
            },
            size: (1800, rows * 440 + 170),
            legend,
            cols,
            panels,
            note,
        }
    }

    /// (t, value) of every row of every run with a finite value, per run.
    fn series(&self, value: fn(&Row) -> f64) -> Vec<Vec<(f64, f64)>> {
        self.curves
            .iter()
            .map(|c| {
                c.log
                    .rows
                    .iter()
                    .map(|r| (r.t, value(r)))
                    .filter(|(_, v)| v.is_finite())
                    .collect()
            })
            .collect()
    }

    /// The lines of `series` between `from` and `to` [s].
    fn lines(series: &[Vec<(f64, f64)>], (from, to): (f64, f64)) -> Vec<Item> {
        series
            .iter()
            .enumerate()
            .map(|(i, s)| Item::Line {
                points: s
                    .iter()
                    .copied()
                    .filter(|&(t, _)| t >= from && t <= to)
                    .collect(),
                style: LineStyle::series(i),
            })
            .collect()
    }

    /// A group of signed components sharing their units: each panel split at the window's
    /// start (each side in the prefixed unit of the row's largest value there), or whole.
    fn signed_row(&self, group: &[Quantity]) -> Vec<Panel> {
        let all: Vec<_> = group.iter().map(|q| self.series(q.3)).collect();
        let spans = self.spans();
        let largest: Vec<f64> = spans
            .iter()
            .map(|&s| {
                all.iter()
                    .map(|series| max_abs(series, s))
                    .fold(0.0, f64::max)
            })
            .collect();
        group
            .iter()
            .zip(&all)
            .map(|(q, series)| Panel {
                title: q.0.clone(),
                parts: spans
                    .iter()
                    .zip(&largest)
                    .map(|(&span, &big)| {
                        let y = Axis::linear(q.1, q.2, padded(series, span, false), Some(big));
                        self.time_part(span, y, Self::lines(series, span))
                    })
                    .collect(),
            })
            .collect()
    }

    /// Fig 4's linear panel of a norm, from 0, split like [`Self::signed_row`].
    fn norm_panel(&self, q: &Quantity) -> Panel {
        let series = self.series(q.3);
        Panel {
            title: q.0.clone(),
            parts: self
                .spans()
                .into_iter()
                .map(|span| {
                    let range = padded(&series, span, true);
                    let y = Axis::linear(q.1, q.2, range, Some(range.1));
                    self.time_part(span, y, Self::lines(&series, span))
                })
                .collect(),
        }
    }

    /// Fig 4 on log axes over the whole run, the start-up shaded, and the paper's RMSE
    /// over Table 1's window dashed in each paper run's colour.
    fn log_norms(&self, norms: &[Quantity; 2]) -> Figure {
        let paper = |p: &PaperFigures, i: usize| [p.rmse_pos_m, p.rmse_orient_rad][i];
        let panels = norms
            .iter()
            .enumerate()
            .map(|(k, q)| {
                let series = self.series(q.3);
                let positive = series
                    .iter()
                    .flatten()
                    .map(|&(_, v)| v)
                    .filter(|v| *v > 0.0);
                let mut lo = positive.clone().fold(f64::INFINITY, f64::min);
                let mut hi = positive.fold(0.0, f64::max);
                for p in self.curves.iter().filter_map(|c| c.paper.as_ref()) {
                    hi = hi.max(paper(p, k));
                    lo = lo.min(paper(p, k));
                }
                let lo = lo.max(hi * 1e-9);
                let y = Axis::log(q.1, q.2, (lo / 1.5, hi * 1.5));
                let mut items = self.shade(&y);
                items.extend(Self::lines(&series, (0.0, self.end)));
                for (i, c) in self.curves.iter().enumerate() {
                    if let Some(p) = &c.paper {
                        items.push(Item::HLine {
                            y: paper(p, k),
                            x: Some((self.window_from.max(0.0), self.end)),
                            style: LineStyle {
                                dash: Dash::Dashed,
                                ..LineStyle::series(i)
                            },
                        });
                    }
                }
                Panel {
                    title: q.0.clone(),
                    parts: vec![Part {
                        items,
                        ..Part::new(self.time_axis((0.0, self.end)), y)
                    }],
                }
            })
            .collect();
        let mut extra = self.shade_entry();
        if self.curves.iter().any(|c| c.paper.is_some()) {
            extra.push(LegendEntry {
                key: Key::Line(LineStyle::guide(RGBColor(60, 60, 60), Dash::Dashed)),
                label: format!(
                    "the paper's RMSE over ({}, {}] s on the real Baxter (Table 1), in its run's colour",
                    tidy(self.window_from),
                    tidy(self.end)
                ),
            });
        }
        Figure {
            note: None,
            ..self.figure_with(
                "fig4_error_norms_log",
                if self.curves.iter().any(|c| c.paper.is_some()) {
                    "Fig. 4, log scale — error norms beside the paper's Table 1"
                } else {
                    "Fig. 4, log scale — position and orientation error norms"
                },
                2,
                panels,
                extra,
            )
        }
    }

    /// Fig 5: each joint's commanded torque over the whole run, the start-up shaded, the
    /// URDF's effort limit drawn where a run comes within 60 % of it.
    fn torques(&self, cols: usize) -> Figure {
        let mut limit_drawn = false;
        let panels = self
            .joints
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let series: Vec<Vec<(f64, f64)>> = self
                    .curves
                    .iter()
                    .map(|c| {
                        c.log
                            .rows
                            .iter()
                            .filter(|_| j < c.log.joints.len())
                            .map(|r| (r.t, r.tau[j]))
                            .filter(|(_, v)| v.is_finite())
                            .collect()
                    })
                    .collect();
                let (mut lo, mut hi) = padded(&series, (0.0, self.end), false);
                let effort = self
                    .curves
                    .iter()
                    .filter_map(|c| c.log.limits.get(j))
                    .map(|l| l.effort)
                    .find(|e| e.is_finite() && *e > 0.0);
                let limit = effort.filter(|&e| max_abs(&series, (0.0, self.end)) >= 0.6 * e);
                if let Some(e) = limit {
                    (lo, hi) = (lo.min(-1.05 * e), hi.max(1.05 * e));
                    limit_drawn = true;
                }
                let y = Axis::linear("τ", "N·m", (lo, hi), None);
                let mut items = self.shade(&y);
                items.extend(Self::lines(&series, (0.0, self.end)));
                for e in limit.into_iter().flat_map(|e| [e, -e]) {
                    items.push(Item::HLine {
                        y: e,
                        x: None,
                        style: LineStyle::guide(RGBColor(60, 60, 60), Dash::DashDot),
                    });
                }
                Panel {
                    title: name.clone(),
                    parts: vec![Part {
                        items,
                        ..Part::new(self.time_axis((0.0, self.end)), y)
                    }],
                }
            })
            .collect();
        let mut extra = self.shade_entry();
        if limit_drawn {
            extra.push(LegendEntry {
                key: Key::Line(LineStyle::guide(RGBColor(60, 60, 60), Dash::DashDot)),
                label: "±effort limit (URDF)".into(),
            });
        }
        Figure {
            note: None,
            ..self.figure_with(
                "fig5_joint_torques",
                "Fig. 5 — commanded joint torques",
                cols,
                panels,
                extra,
            )
        }
    }

    /// The time spans of a split panel, or the whole run.
    fn spans(&self) -> Vec<(f64, f64)> {
        match self.split {
            Some(w) => vec![(0.0, w), (w, self.end)],
            None => vec![(0.0, self.end)],
        }
    }

    /// A time chart over `span` with `y` and `items`: the start-up narrow, the window wide.
    fn time_part(&self, span: (f64, f64), y: Axis, items: Vec<Item>) -> Part {
        let (weight, subtitle) = match self.split {
            Some(w) if span.1 <= w => (1.0, format!("start-up, t ≤ {} s", tidy(w))),
            Some(w) => (
                2.0,
                format!("Table 1's window, {} < t ≤ {} s", tidy(w), tidy(self.end)),
            ),
            None => (1.0, String::new()),
        };
        // The start-up's short axis: about two steps (0, 1, 2 s), the window's about six.
        let x = Axis::linear_with("t", "s", span, None, if weight < 1.5 { 2 } else { 6 });
        Part {
            weight,
            subtitle: (!subtitle.is_empty()).then_some(subtitle),
            items,
            ..Part::new(x, y)
        }
    }

    fn time_axis(&self, span: (f64, f64)) -> Axis {
        Axis::linear("t", "s", span, None)
    }

    /// The start-up (before the window) shaded over the whole height of `y`.
    fn shade(&self, y: &Axis) -> Vec<Item> {
        (self.window_from > 0.0 && self.window_from < self.end)
            .then_some(Item::Rect {
                x: (0.0, self.window_from),
                y: y.range,
                fill: Some(SHADE),
                outline: None,
            })
            .into_iter()
            .collect()
    }

    fn shade_entry(&self) -> Vec<LegendEntry> {
        (self.window_from > 0.0 && self.window_from < self.end)
            .then(|| LegendEntry {
                key: Key::Fill(SHADE),
                label: format!(
                    "start-up, before Table 1's window (t ≤ {} s)",
                    tidy(self.window_from)
                ),
            })
            .into_iter()
            .collect()
    }
}

/// The largest |value| of `series` inside `span`.
fn max_abs(series: &[Vec<(f64, f64)>], (from, to): (f64, f64)) -> f64 {
    series
        .iter()
        .flatten()
        .filter(|&&(t, _)| t >= from && t <= to)
        .map(|&(_, v)| v.abs())
        .fold(0.0, f64::max)
}

/// The values of `series` inside `span` with 6 % padding (from 0 if `from_zero`).
fn padded(series: &[Vec<(f64, f64)>], (from, to): (f64, f64), from_zero: bool) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flatten()
        .filter(|&&(t, _)| t >= from && t <= to)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, v)| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    let pad = 0.06
        * (hi - lo)
            .max(1e-12 * hi.abs().max(lo.abs()))
            .max(f64::MIN_POSITIVE);
    if from_zero {
        (0.0, hi + pad)
    } else {
        (lo - pad, hi + pad)
    }
}

/// A time for a caption: "2", "20", "0.5".
fn tidy(t: f64) -> String {
    let s = format!("{t:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_owned()
}
