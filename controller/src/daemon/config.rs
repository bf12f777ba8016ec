//! The daemon's settings: command-line flags over an optional TOML file (`--config`),
//! checked before anything starts; a refusal names the flag or the file's key.

use clap::{Args, ValueEnum};
use protocol::service::ServiceNames;
use rt::{LogFormat, RtArgs, RtOptions};
use scenario::check::{Invalid, Origin, Range};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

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
    /// The iceoryx2 root directory (default: under the user's runtime directory; see
    /// `protocol/RUNTIME.md`, "Namespace").
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
    /// Loop clocking.
    #[arg(long, value_enum)]
    pub timing: Option<Timing>,
    /// Stop after this many seconds of control (default: run until signalled).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Real-time settings of the control thread.
    #[command(flatten)]
    pub rt: RtArgs,
    /// Oldest joint state accepted, in control periods.
    #[arg(long)]
    pub max_state_age_periods: Option<f64>,
    /// Seconds to wait for the plant at start, and silence after which it is lost.
    #[arg(long)]
    pub plant_timeout: Option<f64>,
    /// Telemetry rate [Hz].
    #[arg(long)]
    pub telemetry_hz: Option<f64>,
    /// Busy-wait for each state [µs] (for a plant on another core: no wake-up when it
    /// publishes in time). Plant-clocked and lockstep: up to this long before blocking;
    /// controller-clocked: from this long before the state's expected instant to this
    /// long after it (never past the slot's deadline, half a period after it).
    #[arg(long)]
    pub spin_us: Option<f64>,
    /// Record the run here: MCAP if the name ends in `.mcap` (every channel, the URDF and
    /// the scenario; `record::mcap`), else CSV (the tracking time series).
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
    ipc_root: Option<PathBuf>,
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
    spin_us: Option<f64>,
    log_format: Option<LogFormat>,
}

/// The checked settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DaemonConfig {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Service names (the prefix).
    pub names: ServiceNames,
    /// The iceoryx2 root directory; `None`: the default.
    pub ipc_root: Option<PathBuf>,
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
    /// Busy wait for a state before blocking (plant-clocked and lockstep).
    pub spin: Duration,
    /// Time series file.
    pub record: Option<PathBuf>,
    /// Summary on stdout at exit.
    pub summary_json: bool,
    /// Validate only.
    pub check_config: bool,
    /// Log format.
    pub log_format: LogFormat,
}

/// `duration` [s]: a millisecond to about eleven days.
pub const DURATION: Range = Range::closed(1e-3, 1e6, "s");
/// `max_state_age_periods`: a state at least one period old must pass (the controller
/// ticks just after the sensor instants), and at most 1000.
pub const STATE_AGE_PERIODS: Range = Range::closed(1.0, 1000.0, "periods");
/// `plant_timeout` [s]: 10 ms to an hour.
pub const PLANT_TIMEOUT: Range = Range::closed(0.01, 3600.0, "s");
/// `spin_us` [µs]: at most a hundred milliseconds of busy waiting per state.
pub const SPIN_US: Range = Range::closed(0.0, 100_000.0, "µs");
/// `telemetry_hz`: once every ten seconds to 1 kHz.
pub const TELEMETRY_HZ: Range = Range::closed(0.1, 1000.0, "Hz");

/// One setting as given: on the command line, else in the file, else absent.
struct Given<'a> {
    file: Option<&'a Path>,
}

impl Given<'_> {
    /// Where `key` was given: the flag if `from_flag`, else the file's key.
    fn origin(&self, key: &str, from_flag: bool) -> Origin {
        match (self.file, from_flag) {
            (Some(file), false) => Origin::key(file, key),
            _ => Origin::flag(&format!("--{}", key.replace('_', "-"))),
        }
    }

    /// The flag's value, else the file's, checked against `range`.
    fn number(
        &self,
        key: &str,
        flag: Option<f64>,
        file: Option<f64>,
        range: Range,
    ) -> Result<Option<f64>, Invalid> {
        match flag.or(file) {
            Some(v) => self.origin(key, flag.is_some()).check(v, range).map(Some),
            None => Ok(None),
        }
    }
}

impl DaemonConfig {
    /// Merges the flags over the `--config` file and checks every value.
    ///
    /// # Errors
    /// [`Invalid`] naming the flag or the file's key.
    pub fn resolve(args: &DaemonArgs) -> Result<Self, Invalid> {
        let file = match &args.config {
            Some(path) => read_file(path)?,
            None => DaemonFile::default(),
        };
        let given = Given {
            file: args.config.as_deref(),
        };
        let (prefix, from_flag) = match (&args.prefix, &file.prefix) {
            (Some(p), _) => (p.as_str(), true),
            (None, Some(p)) => (p.as_str(), false),
            (None, None) => (protocol::service::DEFAULT_PREFIX, true),
        };
        let names = ServiceNames::new(prefix)
            .map_err(|e| given.origin("prefix", from_flag).invalid(e.to_string()))?;
        let priority = args.rt.priority.or(file.priority);
        if let Some(p) = priority.filter(|p| !(1..=99).contains(p)) {
            return Err(given
                .origin("priority", args.rt.priority.is_some())
                .invalid(format!("expected a SCHED_FIFO priority 1-99, got {p}")));
        }
        let number = |key, flag, in_file, range| given.number(key, flag, in_file, range);
        let config = Self {
            scenario: args.scenario.clone(),
            names,
            ipc_root: args.ipc_root.clone().or(file.ipc_root),
            timing: args.timing.or(file.timing).unwrap_or_default(),
            duration: number("duration", args.duration, file.duration, DURATION)?,
            rt: RtOptions {
                core: args.rt.core.or(file.core),
                priority,
                lock_memory: args.rt.lock_memory || file.lock_memory.unwrap_or(false),
                cpu_latency_zero: args.rt.cpu_latency_zero
                    || file.cpu_latency_zero.unwrap_or(false),
            },
            require_rt: args.rt.require_rt || file.require_rt.unwrap_or(false),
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
            spin: Duration::from_secs_f64(
                number("spin_us", args.spin_us, file.spin_us, SPIN_US)?.unwrap_or(0.0) * 1e-6,
            ),
            record: args.record.clone(),
            summary_json: args.summary_json,
            check_config: args.check_config,
            log_format: args.log_format.or(file.log_format).unwrap_or_default(),
        };
        Ok(config)
    }
}

fn read_file(path: &Path) -> Result<DaemonFile, Invalid> {
    let origin = Origin::key(path, "file");
    let text = model::file::read_text(path).map_err(|e| origin.invalid(e.to_string()))?;
    toml::from_str(&text).map_err(|e| origin.invalid(e.to_string()))
}
