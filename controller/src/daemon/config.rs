//! The daemon's settings: command-line flags over an optional TOML file (`--config`),
//! checked before anything starts, and the exit statuses a supervisor acts on.

pub use crate::rt::LogFormat;
use crate::rt::RtOptions;
use clap::{Args, ValueEnum};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Exit statuses (see `protocol/RUNTIME.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExitStatus {
    /// Clean stop: a signal, or the run's duration reached.
    Clean = 0,
    /// IPC or other runtime failure.
    Runtime = 1,
    /// A configuration error (file and field named).
    Config = 2,
    /// The plant differs in protocol version, joint count or joint names.
    PlantMismatch = 3,
    /// The plant stopped answering.
    PlantLost = 4,
    /// A control fault latched.
    ControlFault = 5,
    /// `--require-rt` and a real-time setting could not be applied.
    RealTime = 6,
}

/// How the loop is clocked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, ValueEnum, Default)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// Sleep to absolute deadlines at the control rate (default).
    #[default]
    Controller,
    /// Wake on each new joint state (hardware that sets the rate).
    Plant,
    /// Step once per state of a lockstep plant (deterministic, as fast as the CPU allows).
    Lockstep,
}

/// Command-line flags; each overrides the same key of the `--config` file.
#[derive(Args, Debug, Clone, Default)]
pub struct DaemonArgs {
    /// Scenario file (robot, trajectory, law, gains, rate).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Daemon settings file (TOML; keys as the long flags, with underscores).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Prefix of the iceoryx2 service names.
    #[arg(long)]
    pub prefix: Option<String>,
    /// Loop clocking.
    #[arg(long, value_enum)]
    pub timing: Option<Timing>,
    /// Stop after this many seconds of control (default: run until signalled).
    #[arg(long)]
    pub duration: Option<f64>,
    /// CPU core for the control thread.
    #[arg(long)]
    pub core: Option<usize>,
    /// SCHED_FIFO priority of the control thread (1-99).
    #[arg(long)]
    pub priority: Option<u8>,
    /// Lock the process's memory (mlockall).
    #[arg(long)]
    pub lock_memory: bool,
    /// Hold /dev/cpu_dma_latency at 0 while running (system-wide).
    #[arg(long)]
    pub cpu_latency_zero: bool,
    /// Make any real-time setting that fails fatal (exit 6) instead of a warning.
    #[arg(long)]
    pub require_rt: bool,
    /// Oldest joint state accepted, in control periods.
    #[arg(long)]
    pub max_state_age_periods: Option<f64>,
    /// Seconds to wait for the plant at start, and silence after which it is lost.
    #[arg(long)]
    pub plant_timeout: Option<f64>,
    /// Telemetry rate [Hz].
    #[arg(long)]
    pub telemetry_hz: Option<f64>,
    /// Write the tracking time series (CSV) here at exit.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Print the run's summary (tracking and latency) as one JSON line at exit.
    #[arg(long)]
    pub summary_json: bool,
    /// Validate the configuration and exit.
    #[arg(long)]
    pub check_config: bool,
    /// Log format.
    #[arg(long, value_enum)]
    pub log_format: Option<LogFormat>,
}

/// The `--config` file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct DaemonFile {
    prefix: Option<String>,
    timing: Option<Timing>,
    duration: Option<f64>,
    core: Option<usize>,
    priority: Option<u8>,
    lock_memory: Option<bool>,
    cpu_latency_zero: Option<bool>,
    require_rt: Option<bool>,
    max_state_age_periods: Option<f64>,
    plant_timeout: Option<f64>,
    telemetry_hz: Option<f64>,
    log_format: Option<LogFormat>,
}

/// The checked settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DaemonConfig {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Service prefix.
    pub prefix: String,
    /// Loop clocking.
    pub timing: Timing,
    /// Seconds of control before a clean stop; `None` runs until signalled.
    pub duration: Option<f64>,
    /// Real-time settings of the control thread.
    pub rt: RtOptions,
    /// Fatal real-time shortfalls.
    pub require_rt: bool,
    /// Oldest state accepted [control periods].
    pub max_state_age_periods: f64,
    /// Plant wait and silence limit [s].
    pub plant_timeout: f64,
    /// Telemetry rate [Hz].
    pub telemetry_hz: f64,
    /// Time series file.
    pub record: Option<PathBuf>,
    /// Summary on stdout at exit.
    pub summary_json: bool,
    /// Validate only.
    pub check_config: bool,
    /// Log format.
    pub log_format: LogFormat,
}

/// A flag or config key out of range, named as the user wrote it.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: {field}: {reason}")]
pub struct DaemonConfigError {
    /// `command line` or the config file.
    pub origin: String,
    /// The flag or key.
    pub field: String,
    /// What was expected and found.
    pub reason: String,
}

impl DaemonConfig {
    /// Merges the flags over the `--config` file and checks every value.
    pub fn resolve(args: &DaemonArgs) -> Result<Self, DaemonConfigError> {
        let file = match &args.config {
            Some(path) => read_file(path)?,
            None => DaemonFile::default(),
        };
        // An error names the value as the user gave it: `--flag` on the command line, or
        // `key` in the config file.
        let bad = |key: &str, from_flag: bool, reason: String| DaemonConfigError {
            origin: match (&args.config, from_flag) {
                (Some(path), false) => path.display().to_string(),
                _ => "command line".into(),
            },
            field: if from_flag {
                format!("--{}", key.replace('_', "-"))
            } else {
                key.into()
            },
            reason,
        };
        let number = |key: &str, flag: Option<f64>, in_file: Option<f64>, range: Range| {
            let Some(v) = flag.or(in_file) else {
                return Ok(None);
            };
            if v.is_finite() && range.0 <= v && v <= range.1 {
                Ok(Some(v))
            } else {
                let expected = format!("expected a number in [{}, {}]", range.0, range.1);
                Err(bad(key, flag.is_some(), format!("{expected}, got {v}")))
            }
        };
        let prefix = match (&args.prefix, file.prefix) {
            (Some(p), _) => (p.clone(), true),
            (None, Some(p)) => (p, false),
            (None, None) => (protocol::service::DEFAULT_PREFIX.into(), true),
        };
        protocol::service::validate_prefix(&prefix.0)
            .map_err(|e| bad("prefix", prefix.1, e.to_string()))?;
        let priority = args.priority.or(file.priority);
        if let Some(p) = priority.filter(|p| !(1..=99).contains(p)) {
            return Err(bad(
                "priority",
                args.priority.is_some(),
                format!("expected a SCHED_FIFO priority 1-99, got {p}"),
            ));
        }
        Ok(Self {
            scenario: args.scenario.clone(),
            prefix: prefix.0,
            timing: args.timing.or(file.timing).unwrap_or_default(),
            duration: number("duration", args.duration, file.duration, DURATION)?,
            rt: RtOptions {
                core: args.core.or(file.core),
                priority,
                lock_memory: args.lock_memory || file.lock_memory.unwrap_or(false),
                cpu_latency_zero: args.cpu_latency_zero || file.cpu_latency_zero.unwrap_or(false),
            },
            require_rt: args.require_rt || file.require_rt.unwrap_or(false),
            max_state_age_periods: number(
                "max_state_age_periods",
                args.max_state_age_periods,
                file.max_state_age_periods,
                STATE_AGE_PERIODS,
            )?
            .unwrap_or(3.0),
            plant_timeout: number(
                "plant_timeout",
                args.plant_timeout,
                file.plant_timeout,
                PLANT_TIMEOUT,
            )?
            .unwrap_or(5.0),
            telemetry_hz: number(
                "telemetry_hz",
                args.telemetry_hz,
                file.telemetry_hz,
                TELEMETRY_HZ,
            )?
            .unwrap_or(10.0),
            record: args.record.clone(),
            summary_json: args.summary_json,
            check_config: args.check_config,
            log_format: args.log_format.or(file.log_format).unwrap_or_default(),
        })
    }
}

/// An accepted interval, bounds included.
type Range = (f64, f64);
/// `duration` [s]: a millisecond to about eleven days.
const DURATION: Range = (1e-3, 1e6);
/// `max_state_age_periods`: a state at least one period old must pass (the controller
/// ticks just after the sensor instants), and at most 1000.
const STATE_AGE_PERIODS: Range = (1.0, 1000.0);
/// `plant_timeout` [s]: 10 ms to an hour.
const PLANT_TIMEOUT: Range = (0.01, 3600.0);
/// `telemetry_hz`: once every ten seconds to 1 kHz.
const TELEMETRY_HZ: Range = (0.1, 1000.0);

fn read_file(path: &Path) -> Result<DaemonFile, DaemonConfigError> {
    let err = |reason: String| DaemonConfigError {
        origin: path.display().to_string(),
        field: "file".into(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    toml::from_str(&text).map_err(|e| err(e.to_string()))
}
