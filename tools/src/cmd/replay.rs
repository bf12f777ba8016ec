//! `rac replay FILE.mcap`: a controller's recording replayed open loop through a fresh
//! `Controller::step` (`crate::replay`); exit 0 when every torque is reproduced bit for
//! bit, else the first difference (tick, joint, values) and a non-zero status. A file cut
//! off or damaged exits 2 naming the byte, unless `--allow-truncated`.

use crate::replay::{self, ReplayError};
use record::RecordError;
use rt::{ExitStatus, HasExitStatus};
use std::path::PathBuf;

/// `rac replay` options.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recording (`rac-controller --record FILE.mcap`).
    pub file: PathBuf,
    /// The scenario to replay against, as it is (default: the path the recording names,
    /// which must still hold the scenario and URDF it attached).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Print one JSON object instead of a sentence.
    #[arg(long)]
    pub json: bool,
    /// Replay the whole ticks before a cut-off or damaged part of the file (and say how
    /// many and why it stopped) instead of refusing the file.
    #[arg(long)]
    pub allow_truncated: bool,
}

/// Why `rac replay` did not succeed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayOutcome {
    /// The recording could not be replayed.
    #[error(transparent)]
    Failed(#[from] ReplayError),
    /// The replay differs from the recording (printed already).
    #[error("the replay differs from the recording")]
    Differs,
}

impl HasExitStatus for ReplayOutcome {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Failed(
                ReplayError::Scenario(_)
                | ReplayError::Refused { .. }
                | ReplayError::Record(RecordError::Mcap { .. } | RecordError::Damaged { .. }),
            ) => ExitStatus::Config,
            Self::Failed(ReplayError::Record(_)) => ExitStatus::Runtime,
            Self::Differs => ExitStatus::Fault,
        }
    }
}

/// What the gaps in a recording's time line are: periods the controller skipped, rows
/// the recorder dropped, or neither as far as the recording's telemetry tells.
fn missing_text(r: &replay::ReplayReport) -> String {
    let plural = |n: u64, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    let mut parts = Vec::new();
    if r.skipped_periods > 0 {
        parts.push(format!(
            "{} the controller skipped after a tick overran its deadline (counted as overruns; the recorder lost nothing there)",
            plural(r.skipped_periods, "control period", "control periods")
        ));
    }
    if r.dropped_rows > 0 {
        parts.push(format!(
            "{} the recorder dropped (its queue was full)",
            plural(r.dropped_rows, "row", "rows")
        ));
    }
    if r.unexplained_rows > 0 {
        parts.push(format!(
            "{} the recording's telemetry does not account for{}",
            r.unexplained_rows,
            if r.telemetry.is_none() {
                " (it has none)"
            } else {
                ""
            }
        ));
    }
    let counters = r.telemetry.map_or(String::new(), |c| {
        format!(
            "; the controller's last telemetry (t = {:.3} s): {} ticks, {} overruns, {} faults",
            c.t, c.ticks, c.overruns, c.faults
        )
    });
    format!(
        "{} missing from the recorded time line: {}{counters}",
        plural(r.missing_rows, "tick", "ticks"),
        parts.join(", ")
    )
}

/// Replays and prints the outcome.
///
/// # Errors
/// [`ReplayOutcome`].
pub fn run(args: &ReplayArgs) -> Result<(), ReplayOutcome> {
    let report = replay::replay(&args.file, args.scenario.as_deref(), args.allow_truncated)?;
    if args.json {
        println!("{}", serde_json::to_string(&report).unwrap_or_default());
    } else {
        match &report.first_difference {
            None => println!(
                "{}: {} ticks of the {} law replayed, every torque equal bit for bit",
                report.file.display(),
                report.ticks,
                report.law
            ),
            Some(d) => println!(
                "{}: first difference at tick {} (t = {} s): {} recorded {:e}, replayed {:e}{}",
                report.file.display(),
                d.tick,
                d.t,
                d.what,
                d.recorded,
                d.replayed,
                d.fault
                    .as_ref()
                    .map(|f| format!(" ({f})"))
                    .unwrap_or_default()
            ),
        }
        if let Some(s) = &report.truncated {
            println!(
                "{}: replayed the {} whole ticks before byte {}, where the file {}: {}",
                report.file.display(),
                report.ticks,
                s.offset,
                if s.cut { "is cut off" } else { "is damaged" },
                s.what
            );
        }
        if report.missing_rows > 0 {
            println!("{}", missing_text(&report));
        }
    }
    match report.first_difference {
        None => Ok(()),
        Some(_) => Err(ReplayOutcome::Differs),
    }
}
