//! The paper's Figs 2-5 as PNG files: pose error, velocity error, error norms and joint
//! torques against time, one colour per run. Text is drawn with the embedded DejaVu Sans
//! (`assets/`), so no system font libraries are needed.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};

use crate::closed_loop::RunLog;
use record::Row;

/// DejaVu Sans, see `assets/DejaVuSans-LICENSE.txt`.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The family name the font is registered under.
pub(crate) const FAMILY: &str = "sans-serif";
/// Tableau 10: distinct on white and for most colour-vision deficiencies.
pub(crate) const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One run to draw: a legend label and its log.
#[derive(Clone, Copy, Debug)]
pub struct Curve<'a> {
    /// Legend label.
    pub label: &'a str,
    /// The run.
    pub log: &'a RunLog,
}

/// A figure that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output directory could not be created.
    #[error("cannot create directory {}: {source}", .dir.display())]
    Dir {
        /// The directory.
        dir: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Drawing or encoding a figure failed.
    #[error("cannot write {}: {message}", .path.display())]
    Draw {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// Writes the paper's Figs 2-5 as PNG files into `dir` (created if missing) and returns
/// their paths:
/// - `fig2_pose_error.png`: position error x, y, z [m] and orientation error (rotation
///   vector of q_d·q_c*) x, y, z [rad];
/// - `fig3_velocity_error.png`: angular velocity error x, y, z [rad/s] and linear tip
///   velocity error x, y, z [m/s];
/// - `fig4_error_norms.png`: ‖p_d − p_c‖ [m] and the orientation error angle [rad], linear
///   like the paper, and `fig4_error_norms_log.png`, the same on a log axis so that the
///   small post-transient differences are visible;
/// - `fig5_joint_torques.png`: the commanded torque of every joint [N·m], one panel each,
///   titled by joint name (joints of the run with the most).
///
/// All runs share each panel's axes, in distinct colours, with one legend per figure.
pub fn write_figures(curves: &[Curve<'_>], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Dir {
        dir: dir.to_owned(),
        source,
    })?;
    type Of = fn(&Row) -> [f64; 3];
    let axes = ["x", "y", "z"];
    let xyz = |groups: [(&str, &'static str, Of); 2]| -> Vec<Panel> {
        let panel = |(what, unit, value): (&str, &'static str, Of), i: usize| {
            Panel::new(curves, format!("{what} {}", axes[i]), unit, move |s| {
                value(s)[i]
            })
        };
        groups
            .into_iter()
            .flat_map(|g| (0..3).map(move |i| panel(g, i)))
            .collect()
    };
    let pose = xyz([
        ("position error", "p_d − p_c [m]", |s| {
            [s.pose_error[0], s.pose_error[1], s.pose_error[2]]
        }),
        (
            "orientation error",
            "rotation vector of q_d·q_c* [rad]",
            |s| [s.pose_error[3], s.pose_error[4], s.pose_error[5]],
        ),
    ]);
    let velocity = xyz([
        ("angular velocity error", "ω_d − ω_c [rad/s]", |s| {
            [
                s.velocity_error[0],
                s.velocity_error[1],
                s.velocity_error[2],
            ]
        }),
        ("linear velocity error", "v_d − v_c [m/s]", |s| {
            [
                s.velocity_error[3],
                s.velocity_error[4],
                s.velocity_error[5],
            ]
        }),
    ]);
    let norms = || {
        vec![
            Panel::new(
                curves,
                "position error norm".into(),
                "‖p_d − p_c‖ [m]",
                |s| s.position_error(),
            ),
            Panel::new(
                curves,
                "orientation error angle".into(),
                "angle of q_d·q_c* [rad]",
                |s| s.orientation_error(),
            ),
        ]
    };
    let joints = curves
        .iter()
        .map(|c| &c.log.joints)
        .max_by_key(|j| j.len())
        .cloned()
        .unwrap_or_default();
    let torques: Vec<Panel> = joints
        .iter()
        .enumerate()
        .map(|(j, name)| Panel {
            title: name.clone(),
            unit: "τ [N·m]",
            series: curves
                .iter()
                .map(|c| match j < c.log.joints.len() {
                    true => points(c.log, |s| s.tau[j]),
                    false => Vec::new(),
                })
                .collect(),
        })
        .collect();
    let (rows, cols) = grid(torques.len());
    let figures = [
        Figure::new(
            "fig2_pose_error",
            "Fig. 2 — pose error (desired − current)",
            3,
            pose,
        ),
        Figure::new(
            "fig3_velocity_error",
            "Fig. 3 — velocity error (desired − current)",
            3,
            velocity,
        ),
        Figure::new(
            "fig4_error_norms",
            "Fig. 4 — position and orientation error norms",
            2,
            norms(),
        ),
        Figure {
            log_y: true,
            ..Figure::new(
                "fig4_error_norms_log",
                "Fig. 4 (log scale) — position and orientation error norms",
                2,
                norms(),
            )
        },
        Figure {
            size: ((cols as u32 * 420).max(900), rows as u32 * 420 + 130),
            ..Figure::new(
                "fig5_joint_torques",
                "Fig. 5 — commanded joint torques",
                cols,
                torques,
            )
        },
    ];
    let labels: Vec<&str> = curves.iter().map(|c| c.label).collect();
    figures.iter().map(|f| f.write(&labels, dir)).collect()
}

/// Rows and columns for `n` panels: at most 4 columns, rows as even as possible.
fn grid(n: usize) -> (usize, usize) {
    let rows = n.div_ceil(4).max(1);
    (rows, n.div_ceil(rows).max(1))
}

/// One chart of a figure: a title, a y-axis label and one time series per run.
struct Panel {
    title: String,
    unit: &'static str,
    series: Vec<Vec<(f64, f64)>>,
}

impl Panel {
    fn new(
        curves: &[Curve<'_>],
        title: String,
        unit: &'static str,
        value: impl Fn(&Row) -> f64,
    ) -> Self {
        let series = curves.iter().map(|c| points(c.log, &value)).collect();
        Self {
            title,
            unit,
            series,
        }
    }
}

/// (t, value) of every sample with a finite value.
fn points(log: &RunLog, value: impl Fn(&Row) -> f64) -> Vec<(f64, f64)> {
    log.rows
        .iter()
        .map(|s| (s.t, value(s)))
        .filter(|(_, v)| v.is_finite())
        .collect()
}

/// One PNG: a title, the legend, and its panels in a grid.
struct Figure {
    file: &'static str,
    title: &'static str,
    size: (u32, u32),
    cols: usize,
    log_y: bool,
    panels: Vec<Panel>,
}

impl Figure {
    fn new(file: &'static str, title: &'static str, cols: usize, panels: Vec<Panel>) -> Self {
        let rows = panels.len().div_ceil(cols.max(1)).max(1) as u32;
        Self {
            file,
            title,
            size: (1600, rows * 420 + 130),
            cols: cols.max(1),
            log_y: false,
            panels,
        }
    }

    fn write(&self, labels: &[&str], dir: &Path) -> Result<PathBuf, PlotError> {
        let path = dir.join(format!("{}.png", self.file));
        let failed = |message: String| PlotError::Draw {
            path: path.clone(),
            message,
        };
        if font_registered().is_err() {
            return Err(failed("the embedded font is invalid".into()));
        }
        self.draw(labels, &path)
            .map_err(|e| failed(e.to_string()))?;
        Ok(path)
    }

    fn draw(&self, labels: &[&str], path: &Path) -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(path, self.size).into_drawing_area();
        root.fill(&WHITE)?;
        // ab_glyph draws text about a quarter of its size above its anchor: keep clear of the top.
        let body = root.margin(12, 0, 0, 0).titled(self.title, (FAMILY, 32))?;
        let (legend, body) = body.split_vertically(44);
        draw_legend(&legend, labels)?;
        let rows = self.panels.len().div_ceil(self.cols).max(1);
        let cells = body.split_evenly((rows, self.cols));
        let t_end = self
            .panels
            .iter()
            .flat_map(|p| p.series.iter().filter_map(|s| s.last()))
            .map(|&(t, _)| t)
            .fold(0.0, f64::max);
        let t = 0.0..if t_end > 0.0 { t_end } else { 1.0 };
        for (panel, cell) in self.panels.iter().zip(&cells) {
            if self.log_y {
                let (lo, hi) = log_range(panel);
                draw_panel(
                    cell,
                    panel,
                    t.clone(),
                    (lo..hi).log_scale(),
                    |v| v.max(lo),
                    |v| format!("{v:e}"),
                )?;
            } else {
                let (lo, hi) = linear_range(panel);
                let zero = 1e-9 * (hi - lo);
                draw_panel(
                    cell,
                    panel,
                    t.clone(),
                    lo..hi,
                    |v| v,
                    move |v| tick(v, zero),
                )?;
            }
        }
        root.present()?;
        Ok(())
    }
}

/// Draws one panel: all runs of `panel` on the same axes, `clamp` mapping values into the
/// y range (log axes) and `label` formatting the y ticks.
fn draw_panel<Y>(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
    t: std::ops::Range<f64>,
    y: Y,
    clamp: impl Fn(f64) -> f64,
    label: impl Fn(&f64) -> String,
) -> Result<(), Box<dyn std::error::Error>>
where
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FAMILY, 22))
        .margin(12)
        .margin_right(24)
        .x_label_area_size(48)
        .y_label_area_size(84)
        .build_cartesian_2d(t, y)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(panel.unit)
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .x_label_formatter(&|v| tick(v, 1e-9))
        .y_label_formatter(&label)
        .x_labels(10)
        .y_labels(8)
        .max_light_lines(4)
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()?;
    for (i, series) in panel.series.iter().enumerate() {
        // Segment by segment: plotters fills a wide polyline as one outline, which leaves
        // holes and gaps where the curve doubles back steeply (the transient).
        let style = COLOURS[i % COLOURS.len()].stroke_width(2);
        let segment = |w: &[(f64, f64)]| {
            PathElement::new([(w[0].0, clamp(w[0].1)), (w[1].0, clamp(w[1].1))], style)
        };
        chart.draw_series(series.windows(2).map(segment))?;
    }
    Ok(())
}

/// A row of (line, label) entries, centred in `area`.
fn draw_legend(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    labels: &[&str],
) -> Result<(), Box<dyn std::error::Error>> {
    let style = TextStyle::from((FAMILY, 20).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let (line, gap, space) = (36, 10, 40);
    let widths = labels
        .iter()
        .map(|l| area.estimate_text_size(l, &style).map(|(w, _)| w as i32))
        .collect::<Result<Vec<_>, _>>()?;
    let total: i32 = widths.iter().map(|w| line + gap + w + space).sum::<i32>() - space;
    let y = area.dim_in_pixel().1 as i32 / 2;
    let mut x = (area.dim_in_pixel().0 as i32 - total).max(0) / 2;
    for (i, (label, w)) in labels.iter().zip(widths).enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        area.draw(&PathElement::new(
            [(x, y), (x + line, y)],
            colour.stroke_width(4),
        ))?;
        area.draw(&Text::new(
            label.to_string(),
            (x + line + gap, y),
            style.clone(),
        ))?;
        x += line + gap + w + space;
    }
    Ok(())
}

/// The y range of a linear panel: all its values with 5 % padding.
fn linear_range(panel: &Panel) -> (f64, f64) {
    let values = panel.series.iter().flatten().map(|&(_, v)| v);
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo > hi {
        return (-1.0, 1.0);
    }
    let pad = match hi - lo {
        d if d > 1e-12 * hi.abs().max(lo.abs()) && d > 0.0 => 0.05 * d,
        _ => 0.1 * hi.abs().max(1e-9),
    };
    (lo - pad, hi + pad)
}

/// The y range of a log panel: its positive values, at most 9 decades below the largest.
fn log_range(panel: &Panel) -> (f64, f64) {
    let values = panel
        .series
        .iter()
        .flatten()
        .map(|&(_, v)| v)
        .filter(|&v| v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo > hi {
        return (1e-6, 1.0);
    }
    (lo.max(hi * 1e-9) / 1.5, hi * 1.5)
}

/// A tick label: up to 4 significant digits, exponent form for tiny or huge values, and
/// "0" for anything within `zero` of it (rounding noise of the tick positions).
pub(crate) fn tick(v: &f64, zero: f64) -> String {
    if v.abs() <= zero {
        return "0".into();
    }
    let r: f64 = format!("{v:.3e}").parse().unwrap_or(*v);
    match r.abs() {
        a if !(1e-3..1e5).contains(&a) => format!("{r:e}"),
        _ => format!("{r}"),
    }
}

/// Registers the embedded font with plotters, once per process.
pub(crate) fn font_registered() -> Result<(), ()> {
    static REGISTERED: OnceLock<Result<(), ()>> = OnceLock::new();
    *REGISTERED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).map_err(|_| ()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::run;
    use scenario::Scenario;
    use scenario::{Gain, LawKind};

    fn paper_run(law: LawKind, kp: f64, kv: f64) -> RunLog {
        let mut s = Scenario::load("../configs/scenarios/paper.toml".as_ref()).unwrap();
        s.control.law = law;
        s.control.kp = Gain::Uniform(kp);
        s.control.kv = Gain::Uniform(kv);
        run(&s).unwrap()
    }

    #[test]
    fn plots_writes_the_papers_figures() {
        let coupled = paper_run(LawKind::Coupled, 190.0, 6.0);
        let decoupled = paper_run(LawKind::Decoupled, 270.0, 8.0);
        let curves = [
            Curve {
                label: "coupled (UDQ), Kp = 190, Kv = 6",
                log: &coupled,
            },
            Curve {
                label: "decoupled, Kp = 270, Kv = 8",
                log: &decoupled,
            },
        ];
        let dir = std::env::temp_dir().join(format!("udq-plots-{}", std::process::id()));
        let files = write_figures(&curves, &dir).unwrap();
        let names: Vec<_> = files
            .iter()
            .map(|f| f.file_name().unwrap().to_str().unwrap())
            .collect();
        assert_eq!(
            names,
            [
                "fig2_pose_error.png",
                "fig3_velocity_error.png",
                "fig4_error_norms.png",
                "fig4_error_norms_log.png",
                "fig5_joint_torques.png"
            ]
        );
        for file in &files {
            let bytes = std::fs::read(file).unwrap();
            assert!(
                bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
                "{} is not a PNG",
                file.display()
            );
            assert!(
                bytes.len() > 20_000,
                "{} is only {} bytes",
                file.display(),
                bytes.len()
            );
            assert!(
                bytes.len() < 1_000_000,
                "{} is {} bytes",
                file.display(),
                bytes.len()
            );
        }
        if std::env::var_os("UDQ_KEEP_PLOTS").is_none() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }

    #[test]
    fn plots_error_names_the_file() {
        let log = paper_run(LawKind::Coupled, 190.0, 6.0);
        let dir = std::env::temp_dir().join(format!("udq-plots-blocked-{}", std::process::id()));
        let blocked = dir.join("fig2_pose_error.png");
        std::fs::create_dir_all(&blocked).unwrap(); // a directory where the PNG should go
        let err = write_figures(
            &[Curve {
                label: "run",
                log: &log,
            }],
            &dir,
        )
        .unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(matches!(err, PlotError::Draw { .. }), "{err:?}");
        assert!(
            err.to_string().contains(&*blocked.to_string_lossy()),
            "{err}"
        );
    }

    #[test]
    fn plots_tick_labels_are_short() {
        assert_eq!(tick(&0.30000000000000004, 1e-12), "0.3");
        assert_eq!(tick(&1.5e-17, 1e-12), "0");
        assert_eq!(tick(&-0.00025, 1e-12), "-2.5e-4");
        assert_eq!(grid(7), (2, 4));
        assert_eq!(grid(6), (2, 3));
        assert_eq!(grid(1), (1, 1));
    }
}
