//! `rac-franka-bridge`: a Franka arm over FCI as a plant process, talking to the controller
//! daemon over iceoryx2 (`protocol/RUNTIME.md`) exactly as `rac-plant` does. From its flags
//! to its exit status: the scenario (the controller's chain and q₀) and the bridge
//! settings, connect the [`FrankaDriver`], optionally move to the start pose, the shared
//! protocol side ([`Endpoint`], robot-clocked at 1 kHz), the real-time settings, run,
//! report.

use crate::config::{BridgeFile, JOINTS};
use crate::driver::{BridgeError, FciStats, FrankaDriver, Options};
use clap::Args;
use franka::{RealtimeConfig, RobotMode};
use plant::driver::{Driver, SafeMode};
use plant::endpoint::{Endpoint, EndpointConfig, Pacing, RunReport};
use plant::process::{ProcessArgs, ProcessError};
use rt::{ExitStatus, HasExitStatus};
use scenario::Scenario;
use scenario::check::Origin;
use std::path::PathBuf;
use std::sync::Arc;

/// `--wait-for-robot` [s].
pub const WAIT_FOR_ROBOT: scenario::check::Range = scenario::check::Range::closed(0.0, 3600.0, "s");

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
    /// Run on a kernel without real-time capabilities (franka-rs' `RealtimeConfig::Ignore`;
    /// default: refuse, as libfranka does). For simulation and trials only.
    #[arg(long)]
    pub realtime_ignore: bool,
    /// Call the robot's automatic error recovery when it is in Reflex mode (at start, and
    /// when a controller asks for torque mode). Default: refuse a robot in Reflex.
    #[arg(long)]
    pub recover_errors: bool,
    /// Before serving the controller, move the arm to the scenario's q₀ with the robot's
    /// joint-position motion generator (peak speed: the settings' move_speed_rad_s). The
    /// bridge offers itself to a controller only once there: a controller started
    /// meanwhile waits up to its --plant-timeout.
    #[arg(long)]
    pub move_to_start: bool,
    /// While nothing listens at the robot's address (or it does not answer the handshake),
    /// try again every 0.5 s for up to this many seconds (a simulator still starting, a
    /// robot still booting); default: fail at once, saying so.
    #[arg(long, value_name = "SECONDS")]
    pub wait_for_robot: Option<f64>,
    /// Print the run's summary (FCI latency, missed and held cycles, counters) as one JSON
    /// line on stdout at exit.
    #[arg(long)]
    pub summary_json: bool,
    /// The flags of every plant process.
    #[command(flatten)]
    pub process: ProcessArgs,
}

/// Why the bridge did not end cleanly, each with its exit status.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A flag, the scenario or the settings, a chain of the wrong size, the protocol side,
    /// the signals, the real-time settings (the statuses of every plant process).
    #[error(transparent)]
    Process(#[from] ProcessError),
    /// The driver's start (its status by cause).
    #[error(transparent)]
    Driver(#[from] BridgeError),
    /// The FCI connection was lost during the run (4).
    #[error("the robot was lost: {0}")]
    RobotLost(crate::Loss),
}

plant::from_process_errors!(RunError);

impl HasExitStatus for RunError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Process(e) => e.exit_status(),
            Self::Driver(e) => match e {
                BridgeError::Connect { error, .. } => match error {
                    franka::FrankaError::IncompatibleVersion { .. } => ExitStatus::PeerMismatch,
                    franka::FrankaError::Realtime(_) => ExitStatus::RealTime,
                    _ => ExitStatus::PeerLost,
                },
                BridgeError::NothingListens { .. }
                | BridgeError::Unreachable { .. }
                | BridgeError::NoAnswer { .. }
                | BridgeError::Command { .. } => ExitStatus::PeerLost,
                BridgeError::Stopped { .. } => ExitStatus::Clean,
                BridgeError::Guard(_) => ExitStatus::Runtime,
                BridgeError::InError { .. } | BridgeError::Move(_) => ExitStatus::Fault,
            },
            Self::RobotLost(_) => ExitStatus::PeerLost,
        }
    }
}

/// Runs the bridge to its end: `Ok` for a clean stop (a signal, also one during a wait for
/// the robot, `--duration`, or `--check-config` passed). The arm is left idle, holding its
/// pose, unless the robot stopped itself (a reflex) or was lost; the last log line says
/// which.
///
/// # Errors
/// [`RunError`], whose exit status the process exits with.
pub fn run(args: &BridgeArgs) -> Result<(), RunError> {
    rt::init_logging(args.process.log_format);
    let scenario = Scenario::load(&args.scenario)?;
    let mut bridge = BridgeFile::load(&args.config)?;
    if let Some(robot) = &args.robot {
        bridge.robot.clone_from(robot);
        bridge
            .check(&args.config)
            .map_err(|e| Origin::flag("--robot").invalid(e.reason))?;
    }
    args.process.check_duration()?;
    let wait_for_robot = args.wait_for_robot.unwrap_or(0.0);
    Origin::flag("--wait-for-robot").check(wait_for_robot, WAIT_FOR_ROBOT)?;
    let names = args.process.service_names()?;
    let namespace = args.process.namespace()?;
    let joints = scenario.chain.dof();
    if joints != JOINTS {
        return Err(ProcessError::Joints {
            file: args.scenario.clone(),
            joints,
            expected: format!("a Franka arm has {JOINTS}"),
        }
        .into());
    }
    let chain = scenario.chain::<JOINTS>()?;
    let q0 = scenario.initial_state::<JOINTS>().q;
    let joint_names = scenario.chain.joint_names.clone();
    if args.process.check_config {
        println!(
            "{} with {}: ok: {JOINTS} joints ({}), robot {} (answers within {} s), watchdog {} × {} s, shaping {:?}, start tolerance {} rad, realtime {}",
            args.scenario.display(),
            args.config.display(),
            joint_names.join(", "),
            bridge.robot,
            bridge.response_timeout_s,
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
    let stop = rt::signal::stop_flag().map_err(ProcessError::Signals)?;
    let options = Options {
        realtime: if args.realtime_ignore {
            RealtimeConfig::Ignore
        } else {
            RealtimeConfig::Enforce
        },
        recover_errors: args.recover_errors,
        wait_for_robot: core::time::Duration::from_secs_f64(wait_for_robot),
    };
    let started =
        FrankaDriver::connect(&bridge, options, chain, &joint_names, q0, Arc::clone(&stop))
            .and_then(|mut driver| {
                if args.move_to_start {
                    let tolerance = (bridge.start_tolerance_rad / 4.0).clamp(0.002, 0.05);
                    driver.move_to(&q0, bridge.move_speed_rad_s, tolerance, &stop)?;
                }
                Ok(driver)
            });
    let mut driver = match started {
        Ok(driver) => driver,
        Err(BridgeError::Stopped { what }) => {
            tracing::info!(robot = %bridge.robot, "stopped by a signal while waiting for {what}");
            return Ok(());
        }
        Err(e) => return Err(e.into()),
    };
    driver.stop_when_lost(Arc::clone(&stop));
    let config = EndpointConfig {
        names,
        namespace,
        pacing: Pacing::RealTime,
        safe_mode: SafeMode::Hold,
        command_timeout_periods: bridge.command_timeout_periods,
        control_period: bridge.control_period(),
        sensor_rate_hz: 1.0 / crate::config::FCI_PERIOD_S,
        duration: args.process.duration,
        instance_id: plant::process::instance_id(),
    };
    let mut endpoint = Endpoint::open(&mut driver, &config, None)?;
    let _rt = rt::thread::apply_or_warn(&args.process.rt.options(), args.process.rt.require_rt)?;
    let report = endpoint.run(&stop)?;
    drop(endpoint);
    let stats = driver.stats();
    let end = End::of(&report, &driver);
    log_report(&report, &stats, &end);
    if args.summary_json {
        println!(
            "{}",
            summary_json(&report, &stats, &end, driver.info().joint_names.len())
        );
    }
    match driver.lost() {
        // A signal that had to cut a wait on the robot is still a stop by signal.
        Some(crate::Loss::Stopped { .. }) | None => Ok(()),
        Some(loss) => Err(RunError::RobotLost(loss.clone())),
    }
}

/// How the run ended, as the log and the summary tell it.
struct End {
    /// `Signal`, `Duration`, or `RobotLost`.
    stop: String,
    /// Why the robot was lost, if it was.
    lost: Option<String>,
    /// What the robot is doing now, as far as the bridge knows.
    robot: String,
}

impl End {
    fn of(r: &RunReport, driver: &FrankaDriver) -> Self {
        let (mode, errors) = driver.robot_mode();
        let Some(loss) = driver.lost() else {
            let robot = match mode {
                RobotMode::Reflex => format!(
                    "the robot stopped itself with a reflex ({errors:?}) and is in Reflex mode: clear it in Desk, or restart the bridge with --recover-errors once the cause is understood"
                ),
                RobotMode::UserStopped => {
                    "the robot is user-stopped (the enabling device or the emergency stop): release it in Desk".into()
                }
                _ => "the robot is idle, holding its pose".into(),
            };
            return Self {
                stop: format!("{:?}", r.stop),
                lost: None,
                robot,
            };
        };
        Self {
            stop: if matches!(loss, crate::Loss::Stopped { .. }) {
                "Signal".into()
            } else {
                "RobotLost".into()
            },
            lost: Some(loss.to_string()),
            robot: "the bridge no longer reaches the robot: its state is unknown (a real FR3 stops itself when its commands stop: communication_constraints_violation)".into(),
        }
    }
}

fn log_report(r: &RunReport, s: &FciStats, end: &End) {
    tracing::info!(
        stop = %end.stop,
        lost = end.lost.as_deref(),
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
        "bridge stopped; {}",
        end.robot
    );
}

/// The `--summary-json` line.
fn summary_json(r: &RunReport, s: &FciStats, end: &End, joints: usize) -> serde_json::Value {
    serde_json::json!({
        "joints": joints,
        "stop": end.stop,
        "lost": end.lost,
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
            "state_to_fresh_torque": s.state_to_fresh_torque,
            "state_to_held_torque": s.state_to_held_torque,
        },
    })
}
