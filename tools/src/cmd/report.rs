//! `rac report`: the paper's Table 1 reproduced in simulation (`crate::table1`), with the
//! time series (CSV) and the figures (PNG); or, `--from FILE`, Table 1's measures, the
//! time series (CSV) and the figures of a recorded run (what the daemon's `--record`
//! wrote, MCAP or CSV, against any plant), with the statistics code of the live run
//! (`closed_loop::summarize`, the daemon's `TrackingStats`).

use crate::closed_loop::{self, RunLog};
use crate::plots;
use crate::table1::{self, ReportConfig, ReportError};
use controller::metrics::TrackingSummary;
use model::urdf::ChainDescription;
use record::{self, RecordError};
use rt::{ExitStatus, HasExitStatus};
use scenario::Gain;
use std::path::{Path, PathBuf};

/// `rac report` options.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportArgs {
    /// Report file: scenario, runs (law, gains, the paper's figures), mismatch sets.
    #[arg(long, default_value = "configs/report/table1.toml")]
    pub config: PathBuf,
    /// A recording (`rac-controller --record`, MCAP or CSV) to report on instead.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// The measures' window start [s] for `--from` (it ends with the recording).
    #[arg(long, default_value_t = 2.0)]
    pub window_from: f64,
    /// Also run every run under every declared model mismatch.
    #[arg(long)]
    pub mismatch: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Directory for the CSV time series and PNG figures.
    #[arg(long, default_value = "out/report")]
    pub out: PathBuf,
    /// Write neither CSV nor figures.
    #[arg(long)]
    pub no_files: bool,
    /// With `--from`: report on the whole ticks before a cut-off or damaged part of the
    /// file (and say how many and why it stopped) instead of refusing the file.
    #[arg(long)]
    pub allow_truncated: bool,
}

impl HasExitStatus for ReportError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Config(_) | Self::EmptyWindow { .. } => ExitStatus::Config,
            Self::Record(
                RecordError::Format { .. } | RecordError::Mcap { .. } | RecordError::Damaged { .. },
            ) => ExitStatus::Config,
            _ => ExitStatus::Runtime,
        }
    }
}

/// Makes the report and prints it.
///
/// # Errors
/// [`ReportError`].
pub fn run(args: &ReportArgs) -> Result<(), ReportError> {
    if let Some(file) = &args.from {
        return from_recording(args, file);
    }
    let (cfg, scenario) = ReportConfig::load(&args.config)?;
    let results = table1::run_all(&cfg, &scenario, args.mismatch)?;
    let files = if args.no_files {
        Vec::new()
    } else {
        table1::write_outputs(&results, cfg.window, &args.out)?
    };
    if args.json {
        println!("{}", table1::to_json(&results));
    } else {
        print!(
            "{}",
            table1::to_table(
                &results,
                cfg.window,
                &scenario.chain.joints,
                (
                    scenario.control.null_space.is_some(),
                    scenario.name.as_deref() == Some("paper")
                )
            )
        );
        if !files.is_empty() {
            println!(
                "\nwrote {} files under {} (the CSV time series of each run, Figs 2-5 as PNG)",
                files.len(),
                args.out.display()
            );
        }
    }
    Ok(())
}

/// A recorded run, read and measured.
struct Recorded {
    header: record::Header,
    /// The chain's joints (kinds, limits), if the recording holds its URDF and links.
    joints: Option<Vec<model::Joint>>,
    /// Legend text: the law and its gains.
    label: String,
    log: RunLog,
    summary: TrackingSummary,
    /// The recording's last time [s].
    end: f64,
}

/// Reads `file` (with `allow_truncated`, the whole rows before a damage, and where and
/// why reading stopped) and measures it over t ∈ (`window_from`, end].
fn measure(
    file: &Path,
    window_from: f64,
    allow_truncated: bool,
) -> Result<(Recorded, Option<record::Damage>), ReportError> {
    let (header, rows, truncated) = read_recording(file, allow_truncated)?;
    let end = rows.last().map_or(0.0, |r| r.t);
    // The window of `TrackingStats`: t > from (to within 1e-9 s).
    if !rows.iter().any(|r| r.t > window_from + 1e-9) {
        return Err(ReportError::EmptyWindow {
            file: file.to_path_buf(),
            window_from,
            rows: rows.len(),
            end,
            why: truncated
                .as_ref()
                .map(|d| {
                    let how = if d.cut { "cut" } else { "damaged" };
                    format!(", where the file is {how} ({d})")
                })
                .unwrap_or_default(),
        });
    }
    let joints = recorded_joints(file, &header)?;
    let limits: Option<Vec<model::Limits>> = joints
        .as_ref()
        .map(|j| j.iter().map(|j| j.limits).collect());
    let summary = closed_loop::summarize(
        &rows,
        header.joints.len(),
        limits.as_deref(),
        (window_from, end),
    );
    let log = RunLog {
        period: rows.get(1).map_or(0.0, |r| r.t) - rows.first().map_or(0.0, |r| r.t),
        joints: header.joints.clone(),
        limits: limits.unwrap_or_default(),
        rows,
        fault: None,
    };
    let recorded = Recorded {
        label: recorded_label(&header),
        header,
        joints,
        log,
        summary,
        end,
    };
    Ok((recorded, truncated))
}

/// A recording's header and rows, whole (a file cut off or damaged is an error naming the
/// byte), or with `allow_truncated` the whole rows before the damage and where and why
/// reading stopped.
///
/// # Errors
/// [`RecordError`] naming the file.
pub fn read_recording(
    file: &Path,
    allow_truncated: bool,
) -> Result<(record::Header, Vec<record::Row>, Option<record::Damage>), RecordError> {
    if allow_truncated {
        record::read_prefix(file)
    } else {
        record::read(file).map(|(h, rows)| (h, rows, None))
    }
}

/// Writes the paper's Figs 2-5 of the recording `file` into `out`, the time axes broken
/// at `window_from` [s]; returns their paths.
///
/// # Errors
/// [`ReportError`] naming the file that could not be read or written.
pub fn recording_figures(
    file: &Path,
    window_from: f64,
    out: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    figures_of(
        &measure(file, window_from, false)?.0,
        file,
        window_from,
        out,
    )
}

fn figures_of(
    r: &Recorded,
    file: &Path,
    window_from: f64,
    out: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    let curves = [plots::Curve {
        label: r.label.clone(),
        log: &r.log,
        paper: None,
    }];
    let opts = plots::Options {
        window_from,
        context: Some(format!(
            "recorded in {}",
            file.file_name().unwrap_or_default().to_string_lossy()
        )),
    };
    plots::write_figures(&curves, &opts, out).map_err(|e| ReportError::Write {
        file: out.to_owned(),
        reason: e.to_string(),
    })
}

/// Table 1's measures and the figures of one recorded run.
fn from_recording(args: &ReportArgs, file: &Path) -> Result<(), ReportError> {
    let (r, truncated) = measure(file, args.window_from, args.allow_truncated)?;
    let (summary, end, label) = (&r.summary, r.end, &r.label);
    if args.json {
        let truncated = truncated
            .as_ref()
            .map(|d| serde_json::json!({ "offset": d.offset, "what": d.what, "cut": d.cut }));
        println!(
            "{}",
            serde_json::json!({ "file": file, "run": label, "summary": summary, "truncated": truncated })
        );
    } else {
        println!(
            "{} ({label}): {} ticks; over t ∈ ({}, {end}] s: RMSE pos {:.4e} m (StD {:.4e}), RMSE orient {:.4e} rad (StD {:.4e}), max |τ| {:.4} N·m",
            file.display(),
            summary.ticks,
            args.window_from,
            summary.rmse_pos_m,
            summary.std_pos_m,
            summary.rmse_orient_rad,
            summary.std_orient_rad,
            summary.max_torque_nm,
        );
        if let Some(d) = &truncated {
            println!(
                "used the {} whole ticks before byte {}, where the file {}: {}",
                r.log.rows.len(),
                d.offset,
                if d.cut { "is cut off" } else { "is damaged" },
                d.what
            );
        }
        match &r.joints {
            Some(joints) => {
                println!(
                    "limits, whole run: {} ticks saturated, {} with a joint beyond its position limits, {} beyond its velocity limit",
                    summary.saturated_ticks,
                    summary.position_limit_ticks,
                    summary.velocity_limit_ticks
                );
                let ex = crate::excursion::excursions(&r.log.rows, &r.log.joints, joints);
                for line in crate::excursion::lines(&ex) {
                    println!("  {line}");
                }
                if !ex.is_empty() {
                    println!(
                        "{}",
                        crate::excursion::why(
                            recorded_null_space(&r.header) == Some(true),
                            false,
                            recorded_name(&r.header).as_deref() == Some("paper")
                        )
                    );
                }
            }
            None => println!(
                "limits: {} ticks saturated; position and velocity limit counts need the URDF and the chain's links (an MCAP recording of the controller)",
                summary.saturated_ticks
            ),
        }
    }
    if !args.no_files {
        std::fs::create_dir_all(&args.out).map_err(|e| ReportError::Write {
            file: args.out.clone(),
            reason: e.to_string(),
        })?;
        if record::is_mcap(file) {
            let stem = file.file_stem().unwrap_or_default().to_string_lossy();
            let csv = args.out.join(format!("{stem}.csv"));
            record::write_csv(
                &csv,
                &record::Header::new(r.log.joints.clone(), r.header.columns),
                &r.log.rows,
            )?;
        }
        let figures = figures_of(&r, file, args.window_from, &args.out)?;
        if !args.json {
            println!(
                "wrote {} figures (Figs 2-5 of the paper) under {}",
                figures.len(),
                args.out.display()
            );
        }
    }
    Ok(())
}

/// The recording's scenario (its `scenario.toml` attachment), parsed as TOML.
fn attached_scenario(header: &record::Header) -> Option<toml::Table> {
    let a = header
        .attachments
        .iter()
        .find(|a| a.name == "scenario.toml")?;
    std::str::from_utf8(&a.data).ok()?.parse().ok()
}

/// The recorded run's legend: its law (the `law` metadata) and gains (the attached
/// scenario's `[control]` kp and kv), or as much of it as the recording holds.
fn recorded_label(header: &record::Header) -> String {
    let law = header
        .metadata
        .get("law")
        .map_or("recorded run", String::as_str);
    let scenario = attached_scenario(header);
    let control = scenario.as_ref().and_then(|s| s.get("control"));
    let gain = |key: &str| {
        let g: Gain = control?.get(key)?.clone().try_into().ok()?;
        Some(table1::gain(&g))
    };
    match (gain("kp"), gain("kv")) {
        (Some(kp), Some(kv)) => table1::run_label(law, &kp, &kv),
        _ => table1::law_legend(law),
    }
}

/// The attached scenario's `name`, if any.
fn recorded_name(header: &record::Header) -> Option<String> {
    Some(attached_scenario(header)?.get("name")?.as_str()?.to_owned())
}

/// Whether the attached scenario has a null-space task (`None`: no scenario attached).
fn recorded_null_space(header: &record::Header) -> Option<bool> {
    let scenario = attached_scenario(header)?;
    Some(
        scenario
            .get("control")
            .and_then(|c| c.get("null_space"))
            .is_some(),
    )
}

/// The chain's URDF limits, from the recording alone (its URDF and links).
///
/// # Errors
/// As for the recording's joints: none without its URDF and links.
pub fn recorded_limits(
    file: &Path,
    header: &record::Header,
) -> Result<Option<Vec<model::Limits>>, RecordError> {
    Ok(recorded_joints(file, header)?.map(|j| j.iter().map(|j| j.limits).collect()))
}

/// The chain's joints (kinds and URDF limits), from the recording alone: its attached
/// URDF and the chain's links (the `robot_base` and `robot_tip` metadata); `None` without
/// them (a CSV, a plant's recording), so that the position and velocity limit counts
/// stay 0.
///
/// # Errors
/// [`RecordError::Mcap`] naming the file if the attached URDF does not give the recorded
/// chain.
fn recorded_joints(
    file: &Path,
    header: &record::Header,
) -> Result<Option<Vec<model::Joint>>, RecordError> {
    let m = &header.metadata;
    let (Some(base), Some(tip)) = (m.get("robot_base"), m.get("robot_tip")) else {
        return Ok(None);
    };
    let urdf = header
        .attachments
        .iter()
        .find(|a| a.media_type == record::mcap::URDF_MEDIA_TYPE);
    let Some(urdf) = urdf else {
        return Ok(None);
    };
    let bad = |reason: String| RecordError::Mcap {
        file: file.to_owned(),
        reason: format!("attachment {}: {reason}", urdf.name),
    };
    let text = std::str::from_utf8(&urdf.data).map_err(|e| bad(e.to_string()))?;
    let chain = ChainDescription::from_text(text, Path::new(&urdf.name), base, tip)
        .map_err(|e| bad(e.to_string()))?;
    if chain.joint_names != header.joints {
        return Err(bad(format!(
            "the chain {base} → {tip} has the joints {:?}, the recording {:?}",
            chain.joint_names, header.joints
        )));
    }
    Ok(Some(chain.joints))
}

#[cfg(test)]
mod tests {
    use super::*;
    use record::{Attachment, Columns, Header};

    fn header(law: Option<&str>, scenario: Option<&str>) -> Header {
        let mut h = Header::new(vec!["j1".into()], Columns::Tracking);
        if let Some(l) = law {
            h.metadata.insert("law".into(), l.into());
        }
        if let Some(s) = scenario {
            h.attachments.push(Attachment {
                name: "scenario.toml".into(),
                media_type: "application/toml".into(),
                data: s.as_bytes().to_vec(),
            });
        }
        h
    }

    /// The legend of a recording's figures names its law and its gains, read from the
    /// recording alone (the `law` metadata, the attached scenario's `[control]`).
    #[test]
    fn a_recordings_legend_names_the_law_and_the_gains() {
        let paper = std::fs::read_to_string("../configs/scenarios/paper.toml").unwrap();
        assert_eq!(
            recorded_label(&header(Some("coupled"), Some(&paper))),
            "coupled (eq 35), K_p = 190, K_v = 6"
        );
        let diagonal =
            "[control]\nlaw = \"decoupled\"\nkp = [270, 270, 270, 300, 300, 300]\nkv = 7.5\n";
        assert_eq!(
            recorded_label(&header(Some("decoupled"), Some(diagonal))),
            "decoupled (eq 39), K_p = (270, 270, 270; 300, 300, 300), K_v = 7.5"
        );
        assert_eq!(
            recorded_label(&header(Some("decoupled"), None)),
            "decoupled (eq 39)"
        );
        assert_eq!(recorded_label(&header(None, None)), "recorded run");
        assert_eq!(
            recorded_null_space(&header(None, Some("[control.null_space]\nkp = 1.0\n"))),
            Some(true)
        );
        assert_eq!(
            recorded_null_space(&header(None, Some(&paper))),
            Some(false)
        );
        assert_eq!(
            recorded_name(&header(None, Some(&paper))).as_deref(),
            Some("paper")
        );
    }
}
