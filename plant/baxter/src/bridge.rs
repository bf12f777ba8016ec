//! `rac-baxter-bridge`: Baxter's arm over ROS 1 as a plant process, talking to the
//! controller daemon over iceoryx2 (`protocol/RUNTIME.md`) exactly as `rac-plant` does.
//! From its flags to its exit status: the scenario (the controller's chain and q₀) and the
//! bridge settings, connect the [`BaxterDriver`], optionally move to the start pose, the
//! shared protocol side ([`Endpoint`]), the real-time settings, run, report.

use crate::config::BridgeFile;
use crate::driver::{BaxterDriver, BridgeError, Latency};
use clap::Args;
use nalgebra::SVector;
use plant::driver::{Driver, SafeMode};
use plant::endpoint::{Endpoint, EndpointConfig, Pacing, RunReport};
use plant::process::{ProcessArgs, ProcessError};
use protocol::ipc::Namespace;
use ros1::{NodeOptions, RosError};
use rt::{ExitStatus, HasExitStatus};
use scenario::Scenario;
use scenario::check::Origin;
use std::path::PathBuf;
use std::sync::Arc;

/// Joints of one Baxter arm (the driver is generic; the bridge is built for Baxter).
pub const ARM_JOINTS: usize = 7;

/// `rac-baxter-bridge`'s flags.
#[derive(Args, Debug, Clone)]
pub struct BridgeArgs {
    /// Scenario file (the controller's): the chain (joint names, limits, model for G(q))
    /// and the start configuration q₀.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Bridge settings (TOML): side, gravity handling, topics, rates, start-up checks.
    #[arg(long, default_value = "configs/bridges/baxter.toml")]
    pub config: PathBuf,
    /// The ROS master (default: ROS_MASTER_URI, or the settings file's master_uri).
    #[arg(long)]
    pub master_uri: Option<String>,
    /// Before serving the controller, move the arm to the scenario's q₀ in position mode
    /// (at the settings' move_speed_rad_s) and wait until it is there.
    #[arg(long)]
    pub move_to_start: bool,
    /// Print the run's summary (latency added by the bridge, counters) as one JSON line
    /// on stdout at exit.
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
}

plant::from_process_errors!(RunError);

impl HasExitStatus for RunError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Process(e) => e.exit_status(),
            Self::Driver(e) => match e {
                BridgeError::JointCount { .. }
                | BridgeError::Side { .. }
                | BridgeError::Ros(RosError::Config(_) | RosError::BadUri(_)) => ExitStatus::Config,
                BridgeError::MissingJoints { .. } | BridgeError::NonFiniteStates { .. } => {
                    ExitStatus::PeerMismatch
                }
                BridgeError::NoRobot { .. }
                | BridgeError::NotHeard { .. }
                | BridgeError::Ros(RosError::NoMaster { .. }) => ExitStatus::PeerLost,
                BridgeError::Move(_) => ExitStatus::Fault,
                BridgeError::Stopped { .. } | BridgeError::Ros(RosError::Stopped { .. }) => {
                    ExitStatus::Clean
                }
                BridgeError::Ros(_) | BridgeError::Thread(..) => ExitStatus::Runtime,
            },
        }
    }
}

/// Runs the bridge to its end: `Ok` for a clean stop (a signal, `--duration`, or
/// `--check-config` passed). The arm is left holding its pose in position mode.
///
/// # Errors
/// [`RunError`], whose exit status the process exits with.
pub fn run(args: &BridgeArgs) -> Result<(), RunError> {
    rt::init_logging(args.process.log_format);
    let scenario = Scenario::load(&args.scenario)?;
    let mut bridge = BridgeFile::load(&args.config)?;
    if let Some(m) = &args.master_uri {
        ros1::parse_http_uri(m).map_err(|e| Origin::flag("--master-uri").invalid(e.to_string()))?;
        bridge.master_uri = Some(m.clone());
    }
    args.process.check_duration()?;
    let namespace = args.process.namespace()?;
    let joints = scenario.chain.dof();
    if joints != ARM_JOINTS {
        return Err(ProcessError::Joints {
            file: args.scenario.clone(),
            joints,
            expected: format!("a Baxter arm has {ARM_JOINTS}"),
        }
        .into());
    }
    run_arm::<ARM_JOINTS>(args, &scenario, &bridge, namespace)
}

fn run_arm<const N: usize>(
    args: &BridgeArgs,
    scenario: &Scenario,
    bridge: &BridgeFile,
    namespace: Namespace,
) -> Result<(), RunError> {
    let names = args.process.service_names()?;
    let chain = scenario.chain::<N>()?;
    let q0: SVector<f64, N> = scenario.initial_state::<N>().q;
    let joint_names = scenario.chain.joint_names.clone();
    let side = format!("{}_", bridge.side);
    if let Some(other) = joint_names.iter().find(|n| !n.starts_with(&side)) {
        return Err(BridgeError::Side {
            side: bridge.side.clone(),
            joint: other.clone(),
        }
        .into());
    }
    if args.process.check_config {
        println!(
            "{} with {}: ok: {N} joints ({}), side {}, gravity {:?}, joint states {} at {} Hz, commands to {}, watchdog {} × {} s, start tolerance {} rad",
            args.scenario.display(),
            args.config.display(),
            joint_names.join(", "),
            bridge.side,
            bridge.gravity,
            bridge.joint_states_topic,
            bridge.sensor_rate_hz,
            bridge.command_topic(),
            bridge.command_timeout_periods,
            bridge.control_period(),
            bridge.start_tolerance_rad,
        );
        return Ok(());
    }

    let stop = rt::signal::stop_flag().map_err(ProcessError::Signals)?;
    let ros = NodeOptions::from_env(&bridge.node_name, bridge.master_uri.as_deref())
        .map_err(BridgeError::Ros)?;
    let mut driver =
        match BaxterDriver::<N>::connect(bridge, ros, chain, &joint_names, q0, Arc::clone(&stop)) {
            Ok(driver) => driver,
            Err(BridgeError::Stopped { what } | BridgeError::Ros(RosError::Stopped { what })) => {
                tracing::info!("stopped by a signal while waiting for {what}");
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        };
    if args.move_to_start {
        driver.move_to(
            &q0,
            bridge.move_speed_rad_s,
            (bridge.start_tolerance_rad / 4.0).clamp(0.005, 0.05),
            &stop,
        )?;
    }
    let config = EndpointConfig {
        names,
        namespace,
        pacing: Pacing::RealTime,
        safe_mode: SafeMode::Hold,
        command_timeout_periods: bridge.command_timeout_periods,
        control_period: bridge.control_period(),
        sensor_rate_hz: bridge.sensor_rate_hz,
        duration: args.process.duration,
        instance_id: plant::process::instance_id(),
    };
    let mut endpoint = Endpoint::open(&mut driver, &config, None)?;
    let _rt = rt::thread::apply_or_warn(&args.process.rt.options(), args.process.rt.require_rt)?;
    let report = endpoint.run(&stop)?;
    drop(endpoint);
    let latency = driver.latency();
    log_report(&report, &latency);
    if args.summary_json {
        println!(
            "{}",
            summary_json(&report, &latency, driver.info().joint_names.len())
        );
    }
    Ok(())
}

fn log_report(r: &RunReport, l: &Latency) {
    let t = &l.ros_in_to_ros_out;
    tracing::info!(
        stop = ?r.stop,
        wall_time_s = r.wall_time,
        states = r.states_published,
        held_states = r.held_states,
        commands = r.commands_received,
        safe_entries = r.safe_entries,
        torque_commands_sent = t.count,
        ros_in_to_ros_out_p50_us = t.p50_us,
        ros_in_to_ros_out_p99_us = t.p99_us,
        last_status = ?r.last_status.0,
        last_faults = ?r.last_status.1,
        "bridge stopped; the arm holds its pose in position mode"
    );
}

/// The `--summary-json` line.
fn summary_json(r: &RunReport, l: &Latency, joints: usize) -> serde_json::Value {
    serde_json::json!({
        "joints": joints,
        "stop": format!("{:?}", r.stop),
        "wall_time_s": r.wall_time,
        "states": r.states_published,
        "held_states": r.held_states,
        "commands": r.commands_received,
        "safe_entries": r.safe_entries,
        "latency": {
            "ros_in_to_ros_out": l.ros_in_to_ros_out,
            "ros_in_to_loop": l.ros_in_to_loop,
            "loop_to_write": l.loop_to_write,
            "write_to_ros_out": l.write_to_ros_out,
        },
    })
}
