//! `rac-franka-bridge`: a Franka arm over FCI as a plant process, talking to the controller
//! daemon over iceoryx2 (`protocol/RUNTIME.md`) exactly as `rac-plant` does. From its flags
//! to its exit status: the scenario (the controller's chain and q₀) and the bridge
//! settings, connect the [`FrankaDriver`], optionally move to the start pose, the shared
//! protocol side ([`Endpoint`], robot-clocked at 1 kHz), the real-time settings, run,
//! report.

use crate::config::{BridgeFile, JOINTS};
use crate::driver::{BridgeError, FciStats, FrankaDriver, Options, Percentiles};
use clap::Args;
use franka::RealtimeConfig;
use model::check::{Invalid, Origin, Range};
use model::scenario::{ConfigError, Scenario};
use plant::driver::{Driver, SafeMode};
use plant::endpoint::{Endpoint, EndpointConfig, EndpointError, Pacing, RunReport};
use protocol::ipc::{Namespace, NamespaceError};
use protocol::service::{DEFAULT_PREFIX, ServiceNames};
use rt::{ExitStatus, HasExitStatus, LogFormat, RtArgs, RtRequired, monotonic_ns};
use std::path::PathBuf;
use std::sync::Arc;

/// `rac-franka-bridge`'s flags.
#[derive(Args, Debug, Clone)]
pub struct BridgeArgs {
    /// Scenario file (the controller's): the chain (joint names, limits, model for G(q))
    /// and the start configuration q₀.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Bridge settings (TOML): the robot's address, watchdog, torque shaping, collision
    /// thresholds, start-up checks.
    #[arg(long, default_value = "configs/bridges/franka.toml")]
    pub config: PathBuf,
    /// The robot's FCI address (host or host:port), instead of the settings' `robot`.
    #[arg(long)]
    pub robot: Option<String>,
    /// Service-name prefix: services are <prefix>/joint_state, <prefix>/torque_command, …
    #[arg(long, default_value = DEFAULT_PREFIX)]
    pub prefix: String,
    /// The iceoryx2 root directory (default: under the user's runtime directory; see
    /// `protocol/RUNTIME.md`, "Namespace").
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
    /// Run on a kernel without real-time capabilities (franka-rs' `RealtimeConfig::Ignore`;
    /// default: refuse, as libfranka does). For simulation and trials only.
    #[arg(long)]
    pub realtime_ignore: bool,
    /// Call the robot's automatic error recovery when it is in Reflex mode (at start, and
    /// when a controller asks for torque mode). Default: refuse a robot in Reflex.
    #[arg(long)]
    pub recover_errors: bool,
    /// Before serving the controller, move the arm to the scenario's q₀ with the robot's
    /// joint-position motion generator (peak speed: the settings' move_speed_rad_s).
    #[arg(long)]
    pub move_to_start: bool,
    /// Stop after this long [s]; default: run until SIGINT/SIGTERM.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Print the run's summary (FCI latency, missed and held cycles, counters) as one JSON
    /// line on stdout at exit.
    #[arg(long)]
    pub summary_json: bool,
    /// Real-time settings of the bridge's loop.
    #[command(flatten)]
    pub rt: RtArgs,
    /// Check the scenario and the settings, print a summary and exit (no robot needed).
    #[arg(long)]
    pub check_config: bool,
    /// Log format on stderr (filter with RUST_LOG, default info).
    #[arg(long, value_enum, default_value_t = LogFormat::Human)]
    pub log_format: LogFormat,
}

/// Why the bridge did not end cleanly, each with its exit status.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A flag or a key of the settings file (2).
    #[error(transparent)]
    Setting(#[from] Invalid),
    /// The scenario (2).
    #[error(transparent)]
    Scenario(#[from] ConfigError),
    /// The iceoryx2 namespace is not the user's (2).
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// A chain that is not a Franka arm (2).
    #[error("{file}: the chain has {joints} joints; a Franka arm has {JOINTS}")]
    Joints {
        /// The scenario.
        file: PathBuf,
        /// Its chain's joints.
        joints: usize,
    },
    /// The driver's start (its status by cause).
    #[error(transparent)]
    Driver(#[from] BridgeError),
    /// The protocol side: the arm does not fit (2), or iceoryx2 failed (1).
    #[error(transparent)]
    Endpoint(#[from] EndpointError),
    /// SIGINT/SIGTERM cannot be handled (1).
    #[error("cannot handle SIGINT/SIGTERM: {0}")]
    Signals(std::io::Error),
    /// `--require-rt` and a real-time setting failed (6).
    #[error(transparent)]
    RealTime(#[from] RtRequired),
    /// The FCI connection was lost during the run (4).
    #[error(
        "the robot was lost (no state within franka-rs' 1 s UDP timeout, or the connection closed)"
    )]
    RobotLost,
}

impl HasExitStatus for RunError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Setting(_) | Self::Scenario(_) | Self::Joints { .. } | Self::Namespace(_) => {
                ExitStatus::Config
            }
            Self::Endpoint(e) => e.exit_status(),
            Self::Driver(e) => match e {
                BridgeError::Connect { error, .. } => match error {
                    franka::FrankaError::IncompatibleVersion { .. } => ExitStatus::PeerMismatch,
                    franka::FrankaError::Realtime(_) => ExitStatus::RealTime,
                    _ => ExitStatus::PeerLost,
                },
                BridgeError::Command { .. } => ExitStatus::PeerLost,
                BridgeError::InError { .. } | BridgeError::Move(_) => ExitStatus::Fault,
            },
            Self::Signals(_) => ExitStatus::Runtime,
            Self::RealTime(_) => ExitStatus::RealTime,
            Self::RobotLost => ExitStatus::PeerLost,
        }
    }
}

/// `--duration` [s].
pub const DURATION: Range = Range::above(0.0, 1e6, "s");

/// Runs the bridge to its end: `Ok` for a clean stop (a signal, `--duration`, or
/// `--check-config` passed). The arm is left idle, holding its pose.
///
/// # Errors
/// [`RunError`], whose exit status the process exits with.
pub fn run(args: &BridgeArgs) -> Result<(), RunError> {
    rt::init_logging(args.log_format);
    let scenario = Scenario::load(&args.scenario)?;
    let mut bridge = BridgeFile::load(&args.config)?;
    if let Some(robot) = &args.robot {
        bridge.robot.clone_from(robot);
        bridge
            .check(&args.config)
            .map_err(|e| Origin::flag("--robot").invalid(e.reason))?;
    }
    if let Some(d) = args.duration {
        Origin::flag("--duration").check(d, DURATION)?;
    }
    let names = ServiceNames::new(&args.prefix)
        .map_err(|e| Origin::flag("--prefix").invalid(format!("{:?}: {e}", args.prefix)))?;
    let namespace = Namespace::open(args.ipc_root.as_deref())?;
    let joints = scenario.chain.dof();
    if joints != JOINTS {
        return Err(RunError::Joints {
            file: args.scenario.clone(),
            joints,
        });
    }
    let chain = scenario.chain::<JOINTS>()?;
    let q0 = scenario.initial_state::<JOINTS>().q;
    let joint_names = scenario.chain.joint_names.clone();
    if args.check_config {
        println!(
            "{} with {}: ok: {JOINTS} joints ({}), robot {}, watchdog {} × {} s, shaping {:?}, start tolerance {} rad, realtime {}",
            args.scenario.display(),
            args.config.display(),
            joint_names.join(", "),
            bridge.robot,
            bridge.command_timeout_periods,
            bridge.control_period(),
            bridge.shaping,
            bridge.start_tolerance_rad,
            if args.realtime_ignore {
                "ignore"
            } else {
                "enforce"
            },
        );
        return Ok(());
    }
    let stop = rt::signal::stop_flag().map_err(RunError::Signals)?;
    let options = Options {
        realtime: if args.realtime_ignore {
            RealtimeConfig::Ignore
        } else {
            RealtimeConfig::Enforce
        },
        recover_errors: args.recover_errors,
    };
    let mut driver = FrankaDriver::connect(&bridge, options, chain, &joint_names, q0)?;
    if args.move_to_start {
        let tolerance = (bridge.start_tolerance_rad / 4.0).clamp(0.002, 0.05);
        driver.move_to(&q0, bridge.move_speed_rad_s, tolerance, &stop)?;
    }
    driver.stop_when_lost(Arc::clone(&stop));
    let config = EndpointConfig {
        names,
        namespace,
        pacing: Pacing::RealTime,
        safe_mode: SafeMode::Hold,
        command_timeout_periods: bridge.command_timeout_periods,
        control_period: bridge.control_period(),
        sensor_rate_hz: 1.0 / crate::config::FCI_PERIOD_S,
        duration: args.duration,
        instance_id: (monotonic_ns() ^ (u64::from(std::process::id()) << 40)).max(1),
    };
    let mut endpoint = Endpoint::open(&mut driver, &config, None)?;
    let _rt = rt::thread::apply_or_warn(&args.rt.options(), args.rt.require_rt)?;
    let report = endpoint.run(&stop)?;
    drop(endpoint);
    let stats = driver.stats();
    log_report(&report, &stats);
    if args.summary_json {
        println!(
            "{}",
            summary_json(&report, &stats, driver.info().joint_names.len())
        );
    }
    if driver.lost() {
        return Err(RunError::RobotLost);
    }
    Ok(())
}

fn log_report(r: &RunReport, s: &FciStats) {
    tracing::info!(
        stop = ?r.stop,
        wall_time_s = r.wall_time,
        states = r.states_published,
        held_states = r.held_states,
        commands = r.commands_received,
        safe_entries = r.safe_entries,
        fresh_cycles = s.fresh,
        held_cycles = s.held,
        missed_cycles = s.missed_cycles,
        state_to_torque_p50_us = s.state_to_fresh_torque.p50_us,
        state_to_torque_p99_us = s.state_to_fresh_torque.p99_us,
        last_status = ?r.last_status.0,
        last_faults = ?r.last_status.1,
        "bridge stopped; the robot is idle, holding its pose"
    );
}

/// The `--summary-json` line.
fn summary_json(r: &RunReport, s: &FciStats, joints: usize) -> serde_json::Value {
    let p = |p: &Percentiles| {
        serde_json::json!({
            "count": p.count, "p50_us": p.p50_us, "p99_us": p.p99_us,
            "p999_us": p.p999_us, "max_us": p.max_us,
        })
    };
    serde_json::json!({
        "joints": joints,
        "stop": format!("{:?}", r.stop),
        "wall_time_s": r.wall_time,
        "states": r.states_published,
        "held_states": r.held_states,
        "commands": r.commands_received,
        "safe_entries": r.safe_entries,
        "last_faults": r.last_status.1.bits(),
        "fci": {
            "states": s.states,
            "missed_cycles": s.missed_cycles,
            "fresh_cycles": s.fresh,
            "held_cycles": s.held,
        },
        "latency": {
            "state_to_fresh_torque": p(&s.state_to_fresh_torque),
            "state_to_held_torque": p(&s.state_to_held_torque),
        },
    })
}
