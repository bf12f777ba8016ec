//! The `report` command: the paper's Table 1 reproduced in simulation. Runs each
//! configured law and gains on the paper scenario (and, on request, under each declared
//! model mismatch), and writes the table, the time series (CSV) and the figures.

use crate::closed_loop::{self, RunError, RunLog};
use crate::excursion::{self, Excursion};
use controller::metrics::TrackingSummary as Summary;
use record::{self, RecordError};
use scenario::ConfigError;
use scenario::MismatchConfig;
use scenario::Scenario;
use scenario::check::Origin;
use scenario::{Gain, LawKind};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The paper's own figures for one run (Table 1).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PaperFigures {
    /// RMSE of the orientation error angle [rad].
    pub rmse_orient_rad: f64,
    /// Its standard deviation [rad].
    pub std_orient_rad: f64,
    /// RMSE of the position error norm [m].
    pub rmse_pos_m: f64,
    /// Its standard deviation [m].
    pub std_pos_m: f64,
}

/// `[[run]]`: a law and its gains.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Column title.
    pub name: String,
    /// Coupled or decoupled.
    pub law: LawKind,
    /// K_p.
    pub kp: Gain,
    /// K_v.
    pub kv: Gain,
    /// The paper's figures for this run, if it is one of the paper's.
    #[serde(default)]
    pub paper: Option<PaperFigures>,
}

/// `[[mismatch]]`: a named set of plant mismatches.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MismatchSpec {
    /// Table title.
    pub name: String,
    /// The scenario's `[plant.mismatch]` keys to set.
    pub plant: MismatchConfig,
}

/// A report file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportConfig {
    /// The scenario file, relative to the report file.
    pub scenario: PathBuf,
    /// The time window (from, to] [s] of the measures.
    pub window: [f64; 2],
    /// The runs.
    pub run: Vec<RunSpec>,
    /// The mismatch sets.
    #[serde(default)]
    pub mismatch: Vec<MismatchSpec>,
}

/// One finished run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Which run.
    pub spec: RunSpec,
    /// Under which mismatch, if any.
    pub mismatch: Option<String>,
    /// Its figures.
    pub summary: Summary,
    /// Its time series.
    pub log: RunLog,
}

/// The JSON form of a run (`--json`).
#[derive(Serialize)]
struct RunJson<'a> {
    name: &'a str,
    law: &'static str,
    kp: Gain,
    kv: Gain,
    mismatch: Option<&'a str>,
    #[serde(flatten)]
    summary: Summary,
    fault: Option<String>,
    paper: Option<PaperFigures>,
}

/// Why the report cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The report or scenario file does not work.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A run failed.
    #[error("run '{name}': {source}")]
    Run {
        /// The run.
        name: String,
        /// Why.
        source: Box<RunError>,
    },
    /// An output file cannot be written.
    #[error("{file}: {reason}")]
    Write {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// A time series cannot be written or read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// `rac report --from`: the recording has no tick in the measures' window (a run shorter
    /// than `--window-from`, or one cut before it), so there is nothing to measure.
    #[error(
        "{file}: no ticks in the window t > {window_from} s (--window-from): its {rows} whole ticks end at t = {end:.3} s{why}; \
         give a --window-from below {end:.3}, or record a longer run"
    )]
    EmptyWindow {
        /// The recording.
        file: PathBuf,
        /// The window's start [s].
        window_from: f64,
        /// The whole ticks read.
        rows: usize,
        /// The time of the last of them [s] (0 without any).
        end: f64,
        /// Where reading stopped, for a cut or damaged file read with `--allow-truncated`
        /// (", where the file is cut: byte …"), else empty.
        why: String,
    },
}

impl ReportConfig {
    /// Reads a report file and the scenario it names.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn load(file: &Path) -> Result<(Self, Scenario), ConfigError> {
        let config: Self = scenario::read_toml(file)?;
        let invalid = |key: &str, reason: &str| Origin::key(file, key).invalid(reason);
        let [from, to] = config.window;
        if !(from.is_finite() && to.is_finite() && from < to) {
            return Err(invalid(
                "window",
                "expected [from, to] with from < to, in seconds",
            ))?;
        }
        if config.run.is_empty() {
            return Err(invalid("run", "expected at least one [[run]]"))?;
        }
        let scenario = Scenario::load(
            &file
                .parent()
                .unwrap_or(Path::new("."))
                .join(&config.scenario),
        )?;
        Ok((config, scenario))
    }
}

/// The scenario with a run's law and gains and a mismatch set applied, re-checked.
fn variant(
    base: &Scenario,
    run: &RunSpec,
    mismatch: Option<&MismatchSpec>,
) -> Result<Scenario, ConfigError> {
    let mut s = base.clone();
    s.control.law = run.law;
    s.control.kp = run.kp;
    s.control.kv = run.kv;
    if let Some(m) = mismatch {
        s.plant.mismatch = m.plant.clone();
    }
    s.check()?;
    Ok(s)
}

/// Runs every run (and with `with_mismatch` every run under every mismatch set), two at a
/// time, in the configured order.
pub fn run_all(
    config: &ReportConfig,
    base: &Scenario,
    with_mismatch: bool,
) -> Result<Vec<RunResult>, ReportError> {
    let mut jobs = Vec::new();
    for m in std::iter::once(None).chain(
        with_mismatch
            .then(|| config.mismatch.iter().map(Some))
            .into_iter()
            .flatten(),
    ) {
        for r in &config.run {
            jobs.push((r, m, variant(base, r, m)?));
        }
    }
    let window = (config.window[0], config.window[1]);
    let results: Vec<Result<RunResult, ReportError>> = std::thread::scope(|scope| {
        let workers = std::thread::available_parallelism()
            .map_or(2, |n| n.get())
            .min(jobs.len());
        let chunks: Vec<Vec<(usize, &_)>> = (0..workers)
            .map(|w| {
                jobs.iter()
                    .enumerate()
                    .filter(|(i, _)| i % workers == w)
                    .collect()
            })
            .collect();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .into_iter()
                        .map(|(i, (r, m, s))| {
                            let log = closed_loop::run(s).map_err(|source| ReportError::Run {
                                name: r.name.clone(),
                                source: Box::new(source),
                            });
                            (
                                i,
                                log.map(|log| RunResult {
                                    spec: (*r).clone(),
                                    mismatch: m.map(|m| m.name.clone()),
                                    summary: log.summary(window),
                                    log,
                                }),
                            )
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        let mut all: Vec<_> = handles
            .into_iter()
            .flat_map(|h| h.join().expect("run thread"))
            .collect();
        all.sort_by_key(|(i, _)| *i);
        all.into_iter().map(|(_, r)| r).collect()
    });
    results.into_iter().collect()
}

/// A file-name form of a title: lower case, alphanumerics and dashes.
#[must_use]
pub fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    out.trim_end_matches('-').to_owned()
}

/// A law's name as the files write it.
#[must_use]
pub fn law_name(l: LawKind) -> &'static str {
    match l {
        LawKind::Coupled => "coupled",
        LawKind::Decoupled => "decoupled",
    }
}

/// A law's legend name: `coupled (eq 35)` or `decoupled (eq 39)` (the paper's equations),
/// else the name as it is.
#[must_use]
pub fn law_legend(law: &str) -> String {
    match law {
        "coupled" => "coupled (eq 35)".into(),
        "decoupled" => "decoupled (eq 39)".into(),
        other => other.into(),
    }
}

/// A run's legend text: its law and gains, e.g. `coupled (eq 35), K_p = 190, K_v = 6`.
#[must_use]
pub fn run_label(law: &str, kp: &str, kv: &str) -> String {
    format!("{}, K_p = {kp}, K_v = {kv}", law_legend(law))
}

/// A gain as the legend writes it: one number (four significant digits, no exponent), or
/// the six axes' `(rot x, y, z; trans x, y, z)`.
#[must_use]
pub fn gain(g: &Gain) -> String {
    match g {
        Gain::Uniform(k) => number(*k),
        Gain::Diagonal(k) => {
            let n: Vec<String> = k.iter().map(|v| number(*v)).collect();
            format!("({}; {})", n[..3].join(", "), n[3..].join(", "))
        }
    }
}

/// `v` with four significant digits (whole numbers from 1000 on), trailing zeros dropped.
#[must_use]
pub fn number(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    if v.abs() >= 1000.0 {
        return format!("{v:.0}");
    }
    let digits = (3 - v.abs().log10().floor().max(-6.0) as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    match s.contains('.') {
        true => s.trim_end_matches('0').trim_end_matches('.').to_owned(),
        false => s,
    }
}

/// The runs as one JSON object `{"runs":[...]}`.
#[must_use]
pub fn to_json(results: &[RunResult]) -> String {
    let runs: Vec<RunJson<'_>> = results
        .iter()
        .map(|r| RunJson {
            name: &r.spec.name,
            law: law_name(r.spec.law),
            kp: r.spec.kp,
            kv: r.spec.kv,
            mismatch: r.mismatch.as_deref(),
            summary: r.summary,
            fault: r.log.fault.map(|(t, f)| format!("t = {t:.3} s: {f}")),
            paper: r.spec.paper.filter(|_| r.mismatch.is_none()),
        })
        .collect();
    serde_json::json!({ "runs": runs }).to_string()
}

/// A figure for the table: integers as such, others with four significant digits.
fn figure(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{v:.0}")
    } else if v.abs() >= 0.01 {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

/// The results grouped by mismatch set, in order of first appearance.
fn groups(results: &[RunResult]) -> Vec<(Option<&str>, Vec<&RunResult>)> {
    let mut groups: Vec<(Option<&str>, Vec<&RunResult>)> = Vec::new();
    for r in results {
        match groups.iter_mut().find(|(m, _)| *m == r.mismatch.as_deref()) {
            Some((_, g)) => g.push(r),
            None => groups.push((r.mismatch.as_deref(), vec![r])),
        }
    }
    groups
}

/// Table 1 in the paper's form, one table per mismatch set (the first without), each
/// followed by the joints that left their limits (`joints`: the chain's, base → tip) and,
/// if any did, why (`null_space`: whether the scenario has a null-space task; `paper`:
/// whether it is the paper's).
#[must_use]
pub fn to_table(
    results: &[RunResult],
    window: [f64; 2],
    joints: &[model::Joint],
    (null_space, paper): (bool, bool),
) -> String {
    let mut out = String::new();
    let mut any_excursion = false;
    for (mismatch, runs) in groups(results) {
        let title = mismatch.map_or("exact model".to_owned(), |m| format!("mismatch: {m}"));
        let _ = writeln!(
            out,
            "\nTable 1, {title}; measures over t ∈ ({}, {}] s",
            window[0], window[1]
        );
        let paper = mismatch.is_none() && runs.iter().any(|r| r.spec.paper.is_some());
        let _ = write!(out, "{:<26}", "");
        for r in &runs {
            let _ = write!(out, "{:>18}", r.spec.name);
            if paper {
                let _ = write!(out, "{:>9}", "paper");
            }
        }
        out.push('\n');
        type Row = (
            &'static str,
            fn(&Summary) -> f64,
            Option<fn(&PaperFigures) -> f64>,
        );
        let rows: [Row; 10] = [
            (
                "RMSE orient (rad)",
                |s| s.rmse_orient_rad,
                Some(|p| p.rmse_orient_rad),
            ),
            (
                "StD orient (rad)",
                |s| s.std_orient_rad,
                Some(|p| p.std_orient_rad),
            ),
            ("RMSE pos (m)", |s| s.rmse_pos_m, Some(|p| p.rmse_pos_m)),
            ("StD pos (m)", |s| s.std_pos_m, Some(|p| p.std_pos_m)),
            ("final orient (rad)", |s| s.final_orient_err_rad, None),
            ("final pos (m)", |s| s.final_pos_err_m, None),
            ("max |τ| (N·m)", |s| s.max_torque_nm, None),
            ("saturated ticks", |s| s.saturated_ticks as f64, None),
            (
                "ticks beyond q limits",
                |s| s.position_limit_ticks as f64,
                None,
            ),
            (
                "ticks beyond q̇ limits",
                |s| s.velocity_limit_ticks as f64,
                None,
            ),
        ];
        let excursions: Vec<Vec<Excursion>> = runs
            .iter()
            .map(|r| excursion::excursions(&r.log.rows, &r.log.joints, joints))
            .collect();
        for (label, ours, theirs) in rows {
            let _ = write!(out, "{label:<26}");
            for r in &runs {
                let _ = write!(out, "{:>18}", figure(ours(&r.summary)));
                if paper {
                    let p = theirs
                        .zip(r.spec.paper)
                        .map_or(String::new(), |(f, p)| format!("{:.4}", f(&p)));
                    let _ = write!(out, "{p:>9}");
                }
            }
            out.push('\n');
            // Under each limit count, the joints behind it: ticks beyond, and how far.
            let velocity = match label {
                "ticks beyond q limits" => false,
                "ticks beyond q̇ limits" => true,
                _ => continue,
            };
            for name in &runs[0].log.joints {
                let of = |ex: &[Excursion]| ex.iter().find(|e| &e.joint == name).cloned();
                let mine: Vec<Option<Excursion>> = excursions.iter().map(|ex| of(ex)).collect();
                let Some(any) = mine.iter().flatten().find(|e| {
                    if velocity {
                        e.velocity_ticks > 0
                    } else {
                        e.position_ticks > 0
                    }
                }) else {
                    continue;
                };
                any_excursion = true;
                let _ = write!(out, "  {:<24}", excursion::row_label(any, velocity));
                for e in &mine {
                    let _ = write!(out, "{:>18}", excursion::cell(e.as_ref(), velocity));
                    if paper {
                        let _ = write!(out, "{:>9}", "");
                    }
                }
                out.push('\n');
            }
        }
        for r in runs.iter().filter(|r| r.log.fault.is_some()) {
            let (t, f) = r.log.fault.expect("filtered");
            let _ = writeln!(
                out,
                "  {}: stopped by a fault at t = {t:.3} s: {f}",
                r.spec.name
            );
        }
    }
    if any_excursion {
        let _ = writeln!(out, "\n{}", excursion::why(null_space, true, paper));
    }
    out
}

/// Writes every run's CSV and the figures of each group (exact model, then each mismatch
/// set) under `dir`, the figures' time axes broken at the start of `window`; returns the
/// files written.
pub fn write_outputs(
    results: &[RunResult],
    window: [f64; 2],
    dir: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    for (mismatch, runs) in groups(results) {
        let sub = mismatch.map_or_else(|| dir.to_owned(), |m| dir.join(slug(m)));
        std::fs::create_dir_all(&sub).map_err(|e| ReportError::Write {
            file: sub.clone(),
            reason: e.to_string(),
        })?;
        for r in &runs {
            let file = sub.join(format!("{}.csv", slug(&r.spec.name)));
            record::write_csv(&file, &r.log.header(), &r.log.rows)?;
            written.push(file);
        }
        let curves: Vec<crate::plots::Curve<'_>> = runs
            .iter()
            .map(|r| crate::plots::Curve {
                label: run_label(law_name(r.spec.law), &gain(&r.spec.kp), &gain(&r.spec.kv)),
                log: &r.log,
                paper: r.spec.paper.filter(|_| mismatch.is_none()),
            })
            .collect();
        let opts = crate::plots::Options {
            window_from: window[0],
            context: mismatch.map(|m| format!("mismatch: {m}")),
        };
        let figures =
            crate::plots::write_figures(&curves, &opts, &sub).map_err(|e| ReportError::Write {
                file: sub.clone(),
                reason: e.to_string(),
            })?;
        written.extend(figures);
    }
    Ok(written)
}
