//! `rac-plant`: the simulated arm of a scenario as a plant process, from its flags to its
//! exit status. Parse and check the flags and the scenario, build the [`SimDriver`], open
//! the protocol side, apply the real-time settings, run, record.
//!
//! [`serve`] is the part after the driver is built, for any stepped driver: other
//! simulators (the MuJoCo plant, `plant/mujoco`) take the same flags and run through it.
//!
//! What every plant process shares (`rac-plant`, `rac-mujoco-plant`, the hardware
//! bridges): its common flags ([`ProcessArgs`], flattened into each one's own), its
//! error type ([`ProcessError`], with the exit statuses of `protocol/RUNTIME.md`) and its
//! [`instance_id`].

use crate::driver::{Clocking, Driver, SafeMode};
use crate::endpoint::{
    self, Endpoint, EndpointConfig, EndpointError, Pacing, PlantStop, RunReport,
};
use crate::safe::{DEFAULT_DAMPING_RATIO, DEFAULT_STIFFNESS};
use crate::sim::SimDriver;
use clap::{Args, ValueEnum};
use protocol::ipc::{Namespace, NamespaceError};
use protocol::service::{DEFAULT_PREFIX, ServiceNames};
use record::{self, Columns, Header, RecordError};
use rt::{ExitStatus, HasExitStatus, LogFormat, RtArgs, RtRequired, monotonic_ns};
use scenario::check::{Invalid, Origin, Range};
use scenario::{ConfigError, Scenario};
use std::path::PathBuf;
use std::time::Duration;

/// `rac-plant`'s flags.
#[derive(Args, Debug, Clone)]
pub struct PlantArgs {
    /// Scenario file (TOML): robot, initial state, `[plant]` physics and mismatch, control rate.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Lockstep: advance one control period per command answering the last state
    /// (deterministic, faster than real time).
    #[arg(long)]
    pub lockstep: bool,
    /// Safe-state behaviour: hold the position at entry (joint PD + gravity compensation)
    /// or damp to rest (gravity compensation + joint damping).
    #[arg(long, value_enum, default_value_t = SafeModeArg::Hold)]
    pub safe_mode: SafeModeArg,
    /// Watchdog: control periods without a fresh command before the safe state, counted in
    /// plant loop iterations.
    #[arg(long, default_value_t = 3)]
    pub command_timeout_periods: u32,
    /// Rate of the published joint states [Hz]; default the scenario's control rate.
    #[arg(long)]
    pub sensor_rate_hz: Option<f64>,
    /// Lockstep: wall-clock seconds to wait for the answer to a state before entering the
    /// safe state (the plant then keeps re-sending the state and waiting).
    #[arg(long, default_value_t = 1.0)]
    pub lockstep_timeout: f64,
    /// Lockstep: busy-wait up to this long [µs] for each answer before blocking (for a
    /// controller on another core: no wake-up when it answers in time; 0 = block at once).
    #[arg(long, default_value_t = 0.0)]
    pub spin_us: f64,
    /// Write every published state's true joint state and the torque applied after it to
    /// this file: MCAP if its name ends in `.mcap`, else CSV (`record`).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Hold stiffness per unit of effort limit [1/rad]: K_p = this × effort limit.
    #[arg(long, default_value_t = DEFAULT_STIFFNESS)]
    pub hold_stiffness: f64,
    /// Damping ratio of the safe modes: K_d = 2 ζ √(K_p H_ii(q0)).
    #[arg(long, default_value_t = DEFAULT_DAMPING_RATIO)]
    pub damping_ratio: f64,
    /// Serve on after a controller ends its run cleanly (its final `Hold` at the end of
    /// its `--duration`), for the next controller. Without it the plant exits 0 then, saying
    /// so; a lost or faulted controller (the safe state) never ends the plant.
    #[arg(long)]
    pub keep_serving: bool,
    /// The flags of every plant process.
    #[command(flatten)]
    pub process: ProcessArgs,
}

/// The flags every plant process takes (`rac-plant`, `rac-mujoco-plant`, the bridges).
#[derive(Args, Debug, Clone)]
pub struct ProcessArgs {
    /// Service-name prefix: services are `<prefix>/joint_state`, `<prefix>/torque_command`, …
    #[arg(long, default_value = DEFAULT_PREFIX)]
    pub prefix: String,
    /// The iceoryx2 root directory (default: under the user's runtime directory; see
    /// `protocol/RUNTIME.md`, "Namespace").
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
    /// Stop after this long [s] (a simulator: of plant time); default: run until
    /// SIGINT/SIGTERM.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Real-time settings of the process's loop.
    #[command(flatten)]
    pub rt: RtArgs,
    /// Check the scenario, the flags and the settings, print a summary and exit (no
    /// robot, ROS or controller needed).
    #[arg(long)]
    pub check_config: bool,
    /// Log format on stderr (filter with RUST_LOG, default info).
    #[arg(long, value_enum, default_value_t = LogFormat::Human)]
    pub log_format: LogFormat,
}

impl ProcessArgs {
    /// The service names of `--prefix`, checked.
    ///
    /// # Errors
    /// [`Invalid`] naming `--prefix` if it is not a valid service-name prefix.
    pub fn service_names(&self) -> Result<ServiceNames, Invalid> {
        ServiceNames::new(&self.prefix)
            .map_err(|e| Origin::flag("--prefix").invalid(format!("{:?}: {e}", self.prefix)))
    }

    /// The iceoryx2 namespace at `--ipc-root` (default: the user's).
    ///
    /// # Errors
    /// [`NamespaceError`] if it is not the user's.
    pub fn namespace(&self) -> Result<Namespace, NamespaceError> {
        Namespace::open(self.ipc_root.as_deref())
    }

    /// `--duration`, checked against [`DURATION`].
    ///
    /// # Errors
    /// [`Invalid`] naming `--duration` if it is out of range.
    pub fn check_duration(&self) -> Result<(), Invalid> {
        if let Some(d) = self.duration {
            Origin::flag("--duration").check(d, DURATION)?;
        }
        Ok(())
    }
}

/// A fresh instance id for the handshake: the monotonic clock and the process id, never 0.
#[must_use]
pub fn instance_id() -> u64 {
    (monotonic_ns() ^ (u64::from(std::process::id()) << 40)).max(1)
}

/// `--safe-mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SafeModeArg {
    /// Joint PD to the position at entry, plus gravity compensation.
    Hold,
    /// Gravity compensation and joint damping, to rest.
    Damp,
}

/// Why a plant process did not end cleanly, each with its exit status
/// (`protocol/RUNTIME.md`, "Exit statuses"). A process with errors of its own (a bridge's
/// driver) wraps this one and takes its `From` conversions with [`from_process_errors!`](crate::from_process_errors).
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// A flag or a key of a settings file (2).
    #[error(transparent)]
    Setting(#[from] Invalid),
    /// The scenario (2).
    #[error(transparent)]
    Scenario(#[from] ConfigError),
    /// The iceoryx2 namespace is not the user's (2).
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// A chain the plant cannot run (2).
    #[error("{file}: the chain has {joints} joints; {expected}")]
    Joints {
        /// The scenario.
        file: PathBuf,
        /// Its chain's joints.
        joints: usize,
        /// What the plant runs ("1 to 12 are supported", "a Baxter arm has 7").
        expected: String,
    },
    /// The protocol side: the arm does not fit (2), or iceoryx2 failed (1).
    #[error(transparent)]
    Endpoint(#[from] EndpointError),
    /// SIGINT/SIGTERM cannot be handled (1).
    #[error("cannot handle SIGINT/SIGTERM: {0}")]
    Signals(std::io::Error),
    /// `--record` cannot be written (1).
    #[error("--record: {0}")]
    Record(#[from] RecordError),
    /// `--require-rt` and a real-time setting failed (6).
    #[error(transparent)]
    RealTime(#[from] RtRequired),
}

impl ProcessError {
    /// A chain of `joints` joints in `file`, beyond the protocol's 1 to
    /// [`protocol::MAX_JOINTS`].
    #[must_use]
    pub fn unsupported_joints(file: &std::path::Path, joints: usize) -> Self {
        Self::Joints {
            file: file.to_path_buf(),
            joints,
            expected: format!("1 to {} are supported", protocol::MAX_JOINTS),
        }
    }
}

/// The errors a [`ProcessError`] is made from, for [`from_process_errors!`](crate::from_process_errors).
pub mod sources {
    pub use crate::endpoint::EndpointError;
    pub use protocol::ipc::NamespaceError;
    pub use record::RecordError;
    pub use rt::RtRequired;
    pub use scenario::ConfigError;
    pub use scenario::check::Invalid;
}

/// `impl From<E> for $error` through `$error::Process` for every error `E` a
/// [`ProcessError`](crate::process::ProcessError) is made from, so that `?` works in a
/// process whose error type wraps it (`Process(#[from] ProcessError)`).
/// `from_process_errors!(E: Invalid, ConfigError)` takes only the listed ones (names
/// in [`sources`]).
#[macro_export]
macro_rules! from_process_errors {
    ($error:ty: $($source:ident),+) => {
        $(impl ::core::convert::From<$crate::process::sources::$source> for $error {
            fn from(e: $crate::process::sources::$source) -> Self {
                Self::Process(e.into())
            }
        })+
    };
    ($error:ty) => {
        $crate::from_process_errors!($error: Invalid, ConfigError, NamespaceError,
            EndpointError, RecordError, RtRequired);
    };
}

impl HasExitStatus for ProcessError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Setting(_) | Self::Scenario(_) | Self::Joints { .. } | Self::Namespace(_) => {
                ExitStatus::Config
            }
            Self::Endpoint(e) => e.exit_status(),
            Self::Signals(_) | Self::Record(_) => ExitStatus::Runtime,
            Self::RealTime(_) => ExitStatus::RealTime,
        }
    }
}

/// `--sensor-rate-hz` [Hz] (and at most the physics rate).
pub const SENSOR_RATE: Range = Range::closed(1.0, 20_000.0, "Hz");
/// `--lockstep-timeout` [s].
pub const LOCKSTEP_TIMEOUT: Range = Range::above(0.0, 3600.0, "s");
/// `--spin-us` [µs]: at most a hundred milliseconds of busy waiting per answer.
pub const SPIN_US: Range = Range::closed(0.0, 100_000.0, "µs");
/// `--duration` [s] (a simulator's: of plant time).
pub const DURATION: Range = Range::above(0.0, 1e6, "s");
/// `--hold-stiffness` [1/rad]: without stiffness the hold only compensates gravity.
pub const HOLD_STIFFNESS: Range = Range::above(0.0, 1e4, "1/rad");
/// `--damping-ratio`: without damping the hold rings.
pub const DAMPING_RATIO: Range = Range::above(0.0, 10.0, "");

/// The flags, checked against the scenario.
struct Checked {
    names: ServiceNames,
    sensor_rate_hz: f64,
    pacing: Pacing,
}

fn check(args: &PlantArgs, s: &Scenario, physics_rate: f64) -> Result<Checked, Invalid> {
    let flag = Origin::flag;
    let names = args.process.service_names()?;
    let control_rate = s.control.rate_hz;
    let sensor_rate_hz = match args.sensor_rate_hz {
        Some(r) => flag("--sensor-rate-hz").check(r, SENSOR_RATE)?,
        None => control_rate,
    };
    if sensor_rate_hz > physics_rate {
        return Err(flag("--sensor-rate-hz").invalid(format!(
            "expected at most the physics rate, {physics_rate} Hz, of {}, got {sensor_rate_hz}",
            s.file.display()
        )));
    }
    if args.lockstep && sensor_rate_hz != control_rate {
        return Err(flag("--sensor-rate-hz").invalid(format!(
            "lockstep publishes one state per control period, so it must equal control.rate_hz = {control_rate} Hz of {}, got {sensor_rate_hz}",
            s.file.display()
        )));
    }
    if args.command_timeout_periods == 0 {
        return Err(
            flag("--command-timeout-periods").invalid("expected at least 1 control period, got 0")
        );
    }
    let lockstep_timeout =
        flag("--lockstep-timeout").check(args.lockstep_timeout, LOCKSTEP_TIMEOUT)?;
    args.process.check_duration()?;
    flag("--hold-stiffness").check(args.hold_stiffness, HOLD_STIFFNESS)?;
    flag("--damping-ratio").check(args.damping_ratio, DAMPING_RATIO)?;
    let spin_us = flag("--spin-us").check(args.spin_us, SPIN_US)?;
    if spin_us > 0.0 && !args.lockstep {
        return Err(flag("--spin-us").invalid("applies to --lockstep only"));
    }
    let pacing = if args.lockstep {
        Pacing::Lockstep {
            timeout: Duration::from_secs_f64(lockstep_timeout),
            spin: Duration::from_secs_f64(spin_us * 1e-6),
        }
    } else {
        Pacing::RealTime
    };
    Ok(Checked {
        names,
        sensor_rate_hz,
        pacing,
    })
}

/// Runs `rac-plant` to its end: `Ok` for a clean stop (a signal, `--duration`, the
/// controller's clean end of its session without `--keep-serving`, or `--check-config`
/// passed).
///
/// # Errors
/// [`ProcessError`], whose exit status the process exits with.
pub fn run(args: &PlantArgs) -> Result<(), ProcessError> {
    rt::init_logging(args.process.log_format);
    let scenario = Scenario::load(&args.scenario)?;
    let joints = scenario.chain.dof();
    model::with_dof!(joints, run_n(args, &scenario), otherwise {
        Err(ProcessError::unsupported_joints(&args.scenario, joints))
    })
}

fn run_n<const N: usize>(args: &PlantArgs, scenario: &Scenario) -> Result<(), ProcessError> {
    let mut driver =
        SimDriver::<N>::from_scenario(scenario, args.hold_stiffness, args.damping_ratio)?;
    let gains = safe_gains_text(
        scenario,
        args,
        driver.gains().kp.as_slice(),
        driver.gains().kd.as_slice(),
    );
    serve(args, scenario, &mut driver, &gains).map(drop)
}

/// The safe state's joint gains as `--check-config` prints them, labelled as the plant's
/// own (from `--hold-stiffness` and `--damping-ratio`), not the controller's `kp`/`kv`.
fn safe_gains_text(scenario: &Scenario, args: &PlantArgs, kp: &[f64], kd: &[f64]) -> String {
    let list = |v: &[f64]| {
        let items: Vec<String> = v
            .iter()
            .map(|x| format!("{}", (x * 1000.0).round() / 1000.0))
            .collect();
        items.join(", ")
    };
    let revolute = scenario
        .chain
        .joints
        .iter()
        .all(|j| j.kind == model::JointKind::Revolute);
    let (k, d) = if revolute {
        ("N·m/rad", "N·m·s/rad")
    } else {
        ("N·m/rad or N/m", "N·m·s/rad or N·s/m")
    };
    format!(
        "the plant's safe-state joint gains (not the controller's kp, kv): hold K_p = {}/rad × effort limit = [{}] {k}, K_d = 2·{}·√(K_p·H_ii(q₀)) = [{}] {d}",
        args.hold_stiffness,
        list(kp),
        args.damping_ratio,
        list(kd)
    )
}

/// Serves `driver` (a [`Clocking::Stepped`] one, set up for `scenario`) under `args` to
/// the end of the run: checks the flags against the scenario and the driver's physics
/// rate, opens the namespace and the protocol side, records, applies the real-time
/// settings, runs and logs the report. With `--check-config` it prints the summary
/// (ending with `extra`) and returns `Ok(None)`.
///
/// # Errors
/// [`ProcessError`], whose exit status the process exits with.
pub fn serve<const N: usize, D: Driver<N>>(
    args: &PlantArgs,
    scenario: &Scenario,
    driver: &mut D,
    extra: &str,
) -> Result<Option<RunReport>, ProcessError> {
    let physics_rate = match driver.info().clocking {
        Clocking::Stepped { physics_rate_hz } => physics_rate_hz,
        Clocking::Robot { driver_rate_hz, .. } => driver_rate_hz,
    };
    let checked = check(args, scenario, physics_rate)?;
    let namespace = args.process.namespace()?;
    let instance_id = instance_id();
    let description = endpoint::describe(driver.info(), checked.sensor_rate_hz, instance_id)
        .map_err(EndpointError::from)?;
    let safe_mode = match args.safe_mode {
        SafeModeArg::Hold => SafeMode::Hold,
        SafeModeArg::Damp => SafeMode::Damp,
    };
    let config = EndpointConfig {
        names: checked.names,
        namespace,
        pacing: checked.pacing,
        safe_mode,
        command_timeout_periods: args.command_timeout_periods,
        control_period: scenario.control_period(),
        sensor_rate_hz: checked.sensor_rate_hz,
        duration: args.process.duration,
        instance_id,
    };
    if args.process.check_config {
        println!(
            "{}: ok: {N} joints ({}), physics {} Hz, sensor {} Hz, control {} Hz, {}, safe mode {safe_mode:?}, {extra}",
            args.scenario.display(),
            driver.info().joint_names.join(", "),
            description.physics_rate_hz,
            description.sensor_rate_hz,
            scenario.control.rate_hz,
            if args.lockstep {
                "lockstep"
            } else {
                "real time"
            },
        );
        return Ok(None);
    }
    let stop = rt::signal::stop_flag().map_err(ProcessError::Signals)?;
    // The record's writer thread starts before the loop takes on real-time settings.
    let recording = match &args.record {
        Some(file) => Some(record::start(
            file,
            plant_header(driver.info().joint_names.clone()),
            (2.0 * checked.sensor_rate_hz).max(4096.0) as usize,
        )?),
        None => None,
    };
    let (recording, writer) = recording.unzip();
    let mut endpoint = Endpoint::open(driver, &config, recording)?;
    endpoint.end_with_session(!args.keep_serving);
    // Real-time settings after the set-up, so that mlockall locks everything allocated.
    let _rt = rt::thread::apply_or_warn(&args.process.rt.options(), args.process.rt.require_rt)?;
    let report = endpoint.run(&stop)?;
    drop(endpoint);
    log_report(&report, args.lockstep, driver.contact_names());
    if let Some(writer) = writer {
        let summary = writer.finish()?;
        if summary.dropped > 0 {
            tracing::warn!(
                dropped = summary.dropped,
                kept = summary.rows,
                "the record queue overflowed: rows were dropped"
            );
        }
        if let Some(file) = &args.record {
            tracing::info!(file = %file.display(), rows = summary.rows, "record written");
        }
    }
    Ok(Some(report))
}

/// A plant's recording header: its joints, each row a published state and the torque
/// applied after it (MCAP: `source` = this binary).
fn plant_header(joints: Vec<String>) -> Header {
    let mut header = Header::new(joints, Columns::Joints);
    let source = std::env::args().next().unwrap_or_default();
    header.metadata.insert("source".into(), source);
    header
}

fn log_report(r: &RunReport, lockstep: bool, contact_names: &[String]) {
    let reason = match r.stop {
        PlantStop::Signal => "signal",
        PlantStop::Duration => "duration reached",
        PlantStop::SessionEnded => {
            "the controller ended its session cleanly (a Hold at the end of its run); \
             --keep-serving serves the next controller instead"
        }
    };
    let rate = if r.wall_time > 0.0 {
        r.steps as f64 / r.wall_time
    } else {
        0.0
    };
    tracing::info!(
        reason,
        plant_time_s = r.plant_time_ns as f64 * 1e-9,
        wall_time_s = r.wall_time,
        states = r.states_published,
        held_states = r.held_states,
        resends = r.resends,
        commands = r.commands_received,
        steps = r.steps,
        steps_per_s = rate,
        safe_entries = r.safe_entries,
        overruns = r.overruns,
        skipped_steps = r.skipped_steps,
        lateness_p50_us = r.lateness.p50_ns as f64 * 1e-3,
        lateness_p99_us = r.lateness.p99_ns as f64 * 1e-3,
        lateness_p999_us = r.lateness.p999_ns as f64 * 1e-3,
        lateness_max_us = r.lateness.max_ns as f64 * 1e-3,
        lockstep,
        last_status = ?r.last_status.0,
        last_faults = ?r.last_status.1,
        contact_states = r.contact.states,
        "plant stopped"
    );
    let strongest = &r.contact.strongest;
    if strongest.in_contact {
        tracing::warn!(
            states = r.contact.states,
            strongest_n = strongest.force,
            pair = %crate::endpoint::Pair(strongest.pair, contact_names),
            "the arm touched something in {} of {} states",
            r.contact.states,
            r.states_published
        );
    }
}
