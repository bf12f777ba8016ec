//! Figures as PNG files a paper could print: the paper's Figs 2-5 from runs (`paper`),
//! the sweep's (`crate::sweep::pareto`, `crate::sweep::gains`). A figure is first data
//! (`spec`: panels, axes with their ticks, items, legend), then drawn (`render`) with one
//! look (`style`): the embedded DejaVu Sans (`assets/`, so no system font libraries are
//! needed), labelled axes with units and readable ticks (`axis`), the legend in a strip
//! off the data, colours and dashes that stay distinct in greyscale.

pub mod axis;
pub mod paper;
pub mod place;
pub mod render;
pub mod spec;
pub mod style;

pub use paper::{Curve, Options};

use std::path::{Path, PathBuf};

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

/// Writes `figures` into `dir` (created if missing); returns their paths.
///
/// # Errors
/// [`PlotError`] naming the directory or the file.
pub fn write_all(figures: &[spec::Figure], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Dir {
        dir: dir.to_owned(),
        source,
    })?;
    figures.iter().map(|f| render::render(f, dir)).collect()
}

/// Writes the paper's Figs 2-5 of `curves` into `dir` ([`paper::figures`]):
/// `fig2_pose_error.png`, `fig3_velocity_error.png`, `fig4_error_norms.png`,
/// `fig4_error_norms_log.png`, `fig5_joint_torques.png`; returns their paths.
///
/// # Errors
/// [`PlotError`] naming the directory or the file.
pub fn write_figures(
    curves: &[Curve<'_>],
    opts: &Options,
    dir: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    write_all(&paper::figures(curves, opts), dir)
}

#[cfg(test)]
mod tests {
    use super::axis::Scale;
    use super::spec::{Figure, Item, Key};
    use super::*;
    use crate::closed_loop::{RunLog, run};
    use crate::table1::PaperFigures;
    use scenario::Scenario;
    use scenario::{Gain, LawKind};

    fn paper_run(law: LawKind, kp: f64, kv: f64) -> RunLog {
        let mut s = Scenario::load("../configs/scenarios/paper.toml".as_ref()).unwrap();
        s.control.law = law;
        s.control.kp = Gain::Uniform(kp);
        s.control.kv = Gain::Uniform(kv);
        run(&s).unwrap()
    }

    const COUPLED_PAPER: PaperFigures = PaperFigures {
        rmse_orient_rad: 0.1852,
        std_orient_rad: 0.0718,
        rmse_pos_m: 0.0089,
        std_pos_m: 0.0026,
    };

    fn options() -> Options {
        Options {
            window_from: 2.0,
            context: None,
        }
    }

    fn by_file<'f>(figures: &'f [Figure], file: &str) -> &'f Figure {
        figures.iter().find(|f| f.file == file).unwrap()
    }

    #[test]
    fn plots_writes_the_papers_figures() {
        let coupled = paper_run(LawKind::Coupled, 190.0, 6.0);
        let decoupled = paper_run(LawKind::Decoupled, 270.0, 8.0);
        let curves = [
            Curve {
                label: "coupled (UDQ), Kp = 190, Kv = 6".into(),
                log: &coupled,
                paper: Some(COUPLED_PAPER),
            },
            Curve {
                label: "decoupled, Kp = 270, Kv = 8".into(),
                log: &decoupled,
                paper: None,
            },
        ];
        let dir = std::env::temp_dir().join(format!("udq-plots-{}", std::process::id()));
        let files = write_figures(&curves, &options(), &dir).unwrap();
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

    /// Fig 2 is not flat after the transient: the window's side has its own y range,
    /// within the window's values, in a finer unit than the start-up's.
    #[test]
    fn plots_break_the_time_axis_at_the_window() {
        let log = paper_run(LawKind::Coupled, 190.0, 6.0);
        let curves = [Curve {
            label: "coupled".into(),
            log: &log,
            paper: None,
        }];
        let figures = paper::figures(&curves, &options());
        let fig2 = by_file(&figures, "fig2_pose_error");
        assert_eq!(fig2.panels.len(), 6);
        let x = &fig2.panels[0];
        assert_eq!(x.title, "position error, x");
        let [start, window] = &x.parts[..] else {
            panic!("two parts: {:?}", x.parts.len())
        };
        assert_eq!((start.x.range, window.x.range), ((0.0, 2.0), (2.0, 20.0)));
        let in_window = log
            .rows
            .iter()
            .filter(|r| r.t >= 2.0)
            .map(|r| r.pose_error[0].abs())
            .fold(0.0, f64::max);
        let overall = log
            .rows
            .iter()
            .map(|r| r.pose_error[0].abs())
            .fold(0.0, f64::max);
        assert!(in_window < overall / 100.0, "{in_window} against {overall}");
        let (lo, hi) = window.y.range;
        assert!(hi >= in_window || -lo >= in_window);
        assert!(
            hi.max(-lo) < 1.2 * in_window,
            "{:?} for {in_window}",
            window.y.range
        );
        assert_eq!(start.y.label, "p_d − p_c [mm]");
        assert_eq!(window.y.label, "p_d − p_c [µm]");
        // Every tick label is a plain number, on every axis of every figure.
        for f in &figures {
            for p in f.parts() {
                for a in [&p.x, &p.y] {
                    assert!(a.ticks.len() >= 3, "{}: {a:?}", f.file);
                    assert!(
                        a.ticks.iter().all(|t| !t.label.contains('e')),
                        "{}: {a:?}",
                        f.file
                    );
                }
            }
        }
    }

    /// The log Fig 4 labels decades and carries the paper's RMSE over the window.
    #[test]
    fn plots_set_the_papers_table_1_beside_the_run() {
        let log = paper_run(LawKind::Coupled, 190.0, 6.0);
        let curves = [Curve {
            label: "coupled (eq 35), K_p = 190, K_v = 6".into(),
            log: &log,
            paper: Some(COUPLED_PAPER),
        }];
        let figures = paper::figures(&curves, &options());
        let fig4 = by_file(&figures, "fig4_error_norms_log");
        assert_eq!(fig4.legend[0].label, "coupled (eq 35), K_p = 190, K_v = 6");
        assert!(
            fig4.legend
                .iter()
                .any(|e| e.label.contains("paper's RMSE") && matches!(e.key, Key::Line(_)))
        );
        let expected = [COUPLED_PAPER.rmse_pos_m, COUPLED_PAPER.rmse_orient_rad];
        for (panel, paper) in fig4.panels.iter().zip(expected) {
            let part = &panel.parts[0];
            assert_eq!(part.y.scale, Scale::Log);
            assert!(part.y.ticks.iter().all(|t| t.label.starts_with("10")));
            assert!(part.y.contains(paper));
            let lines: Vec<_> = part
                .items
                .iter()
                .filter_map(|i| match i {
                    Item::HLine { y, x, .. } => Some((*y, *x)),
                    _ => None,
                })
                .collect();
            assert_eq!(lines, [(paper, Some((2.0, 20.0)))]);
        }
        // Fig 5: the shoulder's transient reaches Baxter's 50 N·m: its limit is drawn.
        let fig5 = by_file(&figures, "fig5_joint_torques");
        let s0 = &fig5.panels[0].parts[0];
        let limits: Vec<f64> = s0
            .items
            .iter()
            .filter_map(|i| match i {
                Item::HLine { y, .. } => Some(*y),
                _ => None,
            })
            .collect();
        assert_eq!(limits, [50.0, -50.0]);
        assert!(fig5.legend.iter().any(|e| e.label.contains("effort limit")));
    }

    #[test]
    fn plots_error_names_the_file() {
        let log = paper_run(LawKind::Coupled, 190.0, 6.0);
        let dir = std::env::temp_dir().join(format!("udq-plots-blocked-{}", std::process::id()));
        let blocked = dir.join("fig2_pose_error.png");
        std::fs::create_dir_all(&blocked).unwrap(); // a directory where the PNG should go
        let err = write_figures(
            &[Curve {
                label: "run".into(),
                log: &log,
                paper: None,
            }],
            &options(),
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
    fn plots_grid_of_joint_panels() {
        use super::paper::grid;
        assert_eq!(grid(7), (2, 4));
        assert_eq!(grid(6), (2, 3));
        assert_eq!(grid(1), (1, 1));
    }
}
