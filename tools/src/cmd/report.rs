//! `rac report`: the paper's Table 1 reproduced in simulation (`crate::table1`), with the
//! time series (CSV) and the figures (PNG); or, `--from FILE`, Table 1's measures, the
//! time series (CSV) and the figures of a recorded run (what the daemon's `--record`
//! wrote, MCAP or CSV, against any plant), with the statistics code of the live run
//! (`closed_loop::summarize`, the daemon's `TrackingStats`).

use crate::closed_loop::{self, RunLog};
use crate::plots;
use crate::table1::{self, ReportConfig, ReportError};
use model::record;
use rt::{ExitStatus, HasExitStatus};
use std::path::PathBuf;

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
}

impl HasExitStatus for ReportError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Config(_) => ExitStatus::Config,
            Self::Record(
                model::record::RecordError::Format { .. } | model::record::RecordError::Mcap { .. },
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
fn from_recording(args: &ReportArgs, file: &std::path::Path) -> Result<(), ReportError> {
    let (header, rows) = record::read(file)?;
    let end = rows.last().map_or(0.0, |r| r.t);
    let summary = closed_loop::summarize(&rows, header.joints.len(), None, (args.window_from, end));
    let log = RunLog {
        period: rows.get(1).map_or(0.0, |r| r.t) - rows.first().map_or(0.0, |r| r.t),
        joints: header.joints,
        limits: Vec::new(),
        rows,
        fault: None,
    };
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "file": file, "summary": summary })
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
