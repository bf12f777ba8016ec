//! `rac report`: the paper's Table 1 reproduced in simulation (`crate::table1`), with the
//! time series (CSV) and the figures (PNG); or, `--from FILE`, Table 1's measures, the
//! time series (CSV) and the figures of a recorded run (what the daemon's `--record`
//! wrote, MCAP or CSV, against any plant), with the statistics code of the live run
//! (`closed_loop::summarize`, the daemon's `TrackingStats`).

use crate::closed_loop::{self, RunLog};
use crate::plots;
use crate::table1::{self, ReportConfig, ReportError};
use model::urdf::ChainDescription;
use record::{self, RecordError};
use rt::{ExitStatus, HasExitStatus};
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
            Self::Config(_) => ExitStatus::Config,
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
        table1::write_outputs(&results, &args.out)?
    };
    if args.json {
        println!("{}", table1::to_json(&results));
    } else {
        print!("{}", table1::to_table(&results, cfg.window));
        if !files.is_empty() {
            println!("\nwrote {} files under {}", files.len(), args.out.display());
        }
    }
    Ok(())
}

/// Table 1's measures and the figures of one recorded run.
fn from_recording(args: &ReportArgs, file: &Path) -> Result<(), ReportError> {
    let (header, rows, truncated) = read_recording(file, args.allow_truncated)?;
    let end = rows.last().map_or(0.0, |r| r.t);
    let limits = recorded_limits(file, &header)?;
    let summary = closed_loop::summarize(
        &rows,
        header.joints.len(),
        limits.as_deref(),
        (args.window_from, end),
    );
    let log = RunLog {
        period: rows.get(1).map_or(0.0, |r| r.t) - rows.first().map_or(0.0, |r| r.t),
        joints: header.joints,
        limits: limits.clone().unwrap_or_default(),
        rows,
        fault: None,
    };
    if args.json {
        let truncated = truncated
            .as_ref()
            .map(|d| serde_json::json!({ "offset": d.offset, "what": d.what, "cut": d.cut }));
        println!(
            "{}",
            serde_json::json!({ "file": file, "summary": summary, "truncated": truncated })
        );
    } else {
        println!(
            "{}: {} ticks; over t ∈ ({}, {end}] s: RMSE pos {:.4e} m (StD {:.4e}), RMSE orient {:.4e} rad (StD {:.4e}), max |τ| {:.4} N·m",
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
                log.rows.len(),
                d.offset,
                if d.cut { "is cut off" } else { "is damaged" },
                d.what
            );
        }
        match limits {
            Some(_) => println!(
                "limits: {} ticks saturated, {} beyond a position limit, {} beyond a velocity limit",
                summary.saturated_ticks, summary.position_limit_ticks, summary.velocity_limit_ticks
            ),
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
                &record::Header::new(log.joints.clone(), header.columns),
                &log.rows,
            )?;
        }
        let label = file.display().to_string();
        let curves = [plots::Curve {
            label: &label,
            log: &log,
        }];
        let figures = plots::write_figures(&curves, &args.out).map_err(|e| ReportError::Write {
            file: args.out.clone(),
            reason: e.to_string(),
        })?;
        if !args.json {
            println!(
                "wrote {} figures under {}",
                figures.len(),
                args.out.display()
            );
        }
    }
    Ok(())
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

/// The chain's URDF limits, from the recording alone: its attached URDF and the chain's
/// links (the `robot_base` and `robot_tip` metadata); `None` without them (a CSV, a
/// plant's recording), so that the position and velocity limit counts stay 0.
///
/// # Errors
/// [`RecordError::Mcap`] naming the file if the attached URDF does not give the recorded
/// chain.
pub fn recorded_limits(
    file: &Path,
    header: &record::Header,
) -> Result<Option<Vec<model::Limits>>, RecordError> {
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
    Ok(Some(chain.joints.iter().map(|j| j.limits).collect()))
}
