//! `rac-ros2-bridge`: a ros2_control arm in effort mode as a plant process, talking to the
//! controller daemon over iceoryx2 (`protocol/RUNTIME.md`) exactly as `rac-plant` does.
//! From its flags to its exit status: the scenario (the controller's chain and q₀) and
//! the bridge settings, the [`Ros2Driver`] (join the domain, find the robot), the shared
//! protocol side ([`Endpoint`], robot-clocked at the joint-state rate), the real-time
//! settings, run, report.

use crate::config::BridgeFile;
use crate::driver::Ros2Driver;
use crate::gains::Gains;
use crate::link::{Counts, Latency, LinkError};
use clap::Args;
use nalgebra::SVector;
use plant::driver::Driver;
use plant::endpoint::{Endpoint, EndpointConfig, Pacing, RunReport};
use plant::process::{ProcessArgs, ProcessError};
use protocol::ipc::Namespace;
use rt::{ExitStatus, HasExitStatus};
use scenario::Scenario;
use std::path::PathBuf;
use std::sync::Arc;

/// `rac-ros2-bridge`'s flags.
#[derive(Args, Debug, Clone)]
pub struct BridgeArgs {
    /// Scenario file (the controller's): the chain (joint names, limits, model for G(q))
    /// and the start configuration q₀.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Bridge settings (TOML): domain, topics, the joint-state rate, gravity, watchdog,
    /// safe behaviour, start-up checks.
    #[arg(long, default_value = "configs/bridges/ros2.toml")]
    pub config: PathBuf,
    /// The ROS 2 domain, instead of the settings' `domain_id`.
    #[arg(long)]
    pub domain_id: Option<u16>,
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
    /// A flag, the scenario or the settings, a chain the protocol cannot carry, the
    /// protocol side, the signals, the real-time settings (the statuses of every plant
    /// process).
    #[error(transparent)]
    Process(#[from] ProcessError),
    /// The ROS 2 side's start (its status by cause).
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The joint states stopped for `lost_timeout_s` during the run (4).
    #[error(
        "the robot was lost: no joint states for {lost_timeout_s} s (the bridge left the stateless effort on the command topic)"
    )]
    RobotLost {
        /// The settings' `lost_timeout_s` [s].
        lost_timeout_s: f64,
    },
}

plant::from_process_errors!(RunError);

impl HasExitStatus for RunError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Process(e) => e.exit_status(),
            Self::Link(e) => match e {
                LinkError::MissingJoints { .. }
                | LinkError::BadStates { .. }
                | LinkError::Rate { .. } => ExitStatus::PeerMismatch,
                LinkError::NoRobot { .. } | LinkError::NotHeard { .. } => ExitStatus::PeerLost,
                LinkError::Ros { .. } | LinkError::Thread(..) => ExitStatus::Runtime,
            },
            Self::RobotLost { .. } => ExitStatus::PeerLost,
        }
    }
}

/// Runs the bridge to its end: `Ok` for a clean stop (a signal, `--duration`, or
/// `--check-config` passed). The command topic is left with the stateless effort (zero,
/// or G(q) at the last pose: `crate::driver`).
///
/// # Errors
/// [`RunError`], whose exit status the process exits with.
pub fn run(args: &BridgeArgs) -> Result<(), RunError> {
    init_logging(args.process.log_format);
    let scenario = Scenario::load(&args.scenario)?;
    let mut bridge = BridgeFile::load(&args.config)?;
    if let Some(d) = args.domain_id {
        if d > crate::config::MAX_DOMAIN_ID {
            return Err(scenario::check::Origin::flag("--domain-id")
                .invalid(format!(
                    "expected a ROS 2 domain id 0…{}, got {d}",
                    crate::config::MAX_DOMAIN_ID
                ))
                .into());
        }
        bridge.domain_id = d;
    }
    args.process.check_duration()?;
    let namespace = args.process.namespace()?;
    let joints = scenario.chain.dof();
    match joints {
        1 => run_arm::<1>(args, &scenario, &bridge, namespace),
        2 => run_arm::<2>(args, &scenario, &bridge, namespace),
        3 => run_arm::<3>(args, &scenario, &bridge, namespace),
        4 => run_arm::<4>(args, &scenario, &bridge, namespace),
        5 => run_arm::<5>(args, &scenario, &bridge, namespace),
        6 => run_arm::<6>(args, &scenario, &bridge, namespace),
        7 => run_arm::<7>(args, &scenario, &bridge, namespace),
        8 => run_arm::<8>(args, &scenario, &bridge, namespace),
        9 => run_arm::<9>(args, &scenario, &bridge, namespace),
        10 => run_arm::<10>(args, &scenario, &bridge, namespace),
        11 => run_arm::<11>(args, &scenario, &bridge, namespace),
        12 => run_arm::<12>(args, &scenario, &bridge, namespace),
        _ => Err(ProcessError::unsupported_joints(&args.scenario, joints).into()),
    }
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
    if args.process.check_config {
        println!(
            "{} with {}: ok: {N} joints ({}), domain {}, joint states {} at {} Hz, efforts to {}, gravity {:?}, safe {:?}, watchdog {} × {} s, safe state after {} s and lost after {} s of silence, start tolerance {} rad",
            args.scenario.display(),
            args.config.display(),
            joint_names.join(", "),
            bridge.domain_id,
            bridge.joint_states_topic,
            bridge.sensor_rate_hz,
            bridge.command_topic,
            bridge.gravity,
            bridge.safe.behaviour,
            bridge.command_timeout_periods,
            bridge.control_period(),
            bridge.state_timeout(),
            bridge.lost_timeout_s,
            bridge.start_tolerance_rad,
        );
        return Ok(());
    }
    let stop = rt::signal::stop_flag().map_err(ProcessError::Signals)?;
    let mut driver = Ros2Driver::<N>::connect(bridge, chain, &joint_names, q0, Gains::of(bridge))?;
    driver.stop_when_lost(Arc::clone(&stop));
    let config = EndpointConfig {
        names,
        namespace,
        pacing: Pacing::RealTime,
        safe_mode: bridge.safe.mode(),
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
    let (latency, counts) = (driver.link().latency(), driver.link().counts());
    log_report(&report, &latency, &counts);
    if args.summary_json {
        println!(
            "{}",
            summary_json(&report, &latency, &counts, driver.info().joint_names.len())
        );
    }
    if driver.lost() {
        return Err(RunError::RobotLost {
            lost_timeout_s: bridge.lost_timeout_s,
        });
    }
    Ok(())
}

/// `rt::init_logging`, with the DDS stack quieter unless `RUST_LOG` names it (the bridge
/// and `rac-ros2-gateway` share it): RustDDS logs every discovery and locator change at
/// info and, without multicast, a warning per remote reader every second (kept: the one saying that no multicast join succeeded);
/// `ros2-client` warns at every start that `ROS_DISTRO` is not set, which it never is
/// without a ROS installation.
pub fn init_logging(format: rt::LogFormat) {
    let env = std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into());
    let mut filter = tracing_subscriber::EnvFilter::try_new(&env)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    for quiet in [
        "rustdds=warn",
        "rustdds::rtps::writer=error",
        "ros2_client=warn",
        "ros2_client::distributions=error",
    ] {
        if !env.contains(quiet.split('=').next().unwrap_or(quiet))
            && let Ok(d) = quiet.parse()
        {
            filter = filter.add_directive(d);
        }
    }
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr);
    match format {
        rt::LogFormat::Human => builder.init(),
        rt::LogFormat::Json => builder.json().init(),
    }
}

fn log_report(r: &RunReport, l: &Latency, c: &Counts) {
    let t = &l.ros_in_to_ros_out;
    tracing::info!(
        stop = ?r.stop,
        wall_time_s = r.wall_time,
        states = r.states_published,
        held_states = r.held_states,
        commands = r.commands_received,
        safe_entries = r.safe_entries,
        joint_state_messages = c.messages,
        efforts = c.efforts,
        torque_efforts = t.count,
        ros_in_to_ros_out_p50_us = t.p50_us,
        ros_in_to_ros_out_p99_us = t.p99_us,
        last_status = ?r.last_status.0,
        last_faults = ?r.last_status.1,
        "bridge stopped; the command topic holds the stateless effort"
    );
}

/// The `--summary-json` line.
fn summary_json(r: &RunReport, l: &Latency, c: &Counts, joints: usize) -> serde_json::Value {
    serde_json::json!({
        "joints": joints,
        "stop": format!("{:?}", r.stop),
        "wall_time_s": r.wall_time,
        "states": r.states_published,
        "held_states": r.held_states,
        "commands": r.commands_received,
        "safe_entries": r.safe_entries,
        "last_status": r.last_status.0.bits(),
        "last_faults": r.last_status.1.bits(),
        "ros": c,
        "latency": l,
    })
}
