//! `rac sim`: one scenario in-process (plant and controller, no IPC); its figures as JSON,
//! with the joints that left their URDF limits (`beyond_limits`, `crate::excursion`).

use crate::closed_loop::{self, RunError};
use record::{self, RecordError};
use rt::{ExitStatus, HasExitStatus};
use scenario::ConfigError;
use scenario::IntegratorKind;
use scenario::Scenario;
use std::path::PathBuf;

/// `rac sim` options.
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// Scenario file.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Start of the measuring window [s]; it ends with the run.
    #[arg(long, default_value_t = 2.0)]
    pub from: f64,
    /// Write the time series here (CSV, `record`).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Override `plant.physics_rate_hz` [Hz].
    #[arg(long)]
    pub physics_rate_hz: Option<f64>,
    /// Override `plant.integrator`: `rk4`, `semi_implicit_euler`, `euler_trapezoid` or
    /// `linear_acceleration`.
    #[arg(long, value_parser = crate::accuracy::parse_integrator)]
    pub integrator: Option<IntegratorKind>,
}

/// Why a simulation gave no figures.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario (2).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The run failed (1).
    #[error(transparent)]
    Run(#[from] RunError),
    /// The time series cannot be written (1).
    #[error(transparent)]
    Record(#[from] RecordError),
}

impl HasExitStatus for SimError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Config(_)
            | Self::Run(RunError::Config(_) | RunError::Dof { .. } | RunError::TooLong { .. }) => {
                ExitStatus::Config
            }
            Self::Run(_) | Self::Record(_) => ExitStatus::Runtime,
        }
    }
}

/// Runs the scenario and prints `{"summary":…,"fault":…,"beyond_limits":[…]}`.
///
/// # Errors
/// [`SimError`].
pub fn run(args: &SimArgs) -> Result<(), SimError> {
    let mut s = Scenario::load(&args.scenario)?;
    if let Some(rate) = args.physics_rate_hz {
        s.plant.physics_rate_hz = rate;
    }
    if let Some(integrator) = args.integrator {
        s.plant.integrator = integrator;
    }
    s.check()?;
    let log = closed_loop::run(&s)?;
    if let Some(file) = &args.csv {
        record::write_csv(file, &log.header(), &log.rows)?;
    }
    println!("{}", outcome(&s, &log, args.from));
    Ok(())
}

/// What `rac sim` prints of the run `log` of scenario `s`, measured from `window_from` [s]:
/// `{"summary":…,"fault":…,"beyond_limits":[…]}` (also `udq_rac.simulate`'s `json`).
#[must_use]
pub fn outcome(s: &Scenario, log: &closed_loop::RunLog, window_from: f64) -> serde_json::Value {
    let summary = log.summary((window_from, s.duration()));
    let fault = log.fault.map(|(t, f)| format!("t = {t:.3} s: {f}"));
    let beyond = crate::excursion::excursions(&log.rows, &log.joints, &s.chain.joints);
    serde_json::json!({ "summary": summary, "fault": fault, "beyond_limits": beyond })
}
