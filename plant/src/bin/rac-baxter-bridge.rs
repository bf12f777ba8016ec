//! `rac-baxter-bridge`: Baxter's arm over ROS 1 as a plant process, talking to the
//! controller daemon over iceoryx2 (`protocol/RUNTIME.md`) exactly as `rac-plant` does.
//! Thin: parse the CLI, the scenario (the controller's: chain, q₀) and the bridge settings,
//! connect the [`BaxterDriver`], optionally move to the start pose, apply the real-time
//! settings, run [`PlantNode`] (the shared protocol side), report. See the README ("Running on a real Baxter").
//!
//! Exit statuses: 0 clean stop (signal or `--duration`), 1 IPC, ROS or other runtime
//! failure, 2 configuration error (file and field, or flag, named), 3 the robot lacks
//! configured joints (named), 4 no robot (no ROS master, or no joint states within
//! `robot_timeout_s`), 5 `--move-to-start` failed, 6 `--require-rt` and a real-time setting
//! could not be applied.

use clap::Parser;
use controller::rt::{RtOptions, monotonic_ns};
use controller::scenario::{LoadedScenario, Scenario};
use nalgebra::SVector;
use plant::baxter::config::BridgeFile;
use plant::baxter::{BaxterDriver, BridgeError};
use plant::driver::{Driver, SafeMode};
use plant::node::{self, NodeConfig, PlantNode, RunReport, StopReason, Timing};
use plant::ros::{NodeOptions, RosError};
use protocol::service::{DEFAULT_PREFIX, ServiceNames};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Joints of one Baxter arm (the driver is generic; the binary is built for Baxter).
const ARM_JOINTS: usize = 7;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Baxter's arm over ROS 1 as a plant process (iceoryx2): joint states from /robot/joint_states, torque commands to /robot/limb/<side>/joint_command"
)]
struct Cli {
    /// Scenario file (the controller's): the chain (joint names, limits, model for G(q))
    /// and the start configuration q₀.
    #[arg(long)]
    scenario: PathBuf,
    /// Bridge settings (TOML): side, gravity handling, topics, rates, start-up checks.
    #[arg(long, default_value = "configs/bridges/baxter.toml")]
    config: PathBuf,
    /// Service-name prefix: services are <prefix>/joint_state, <prefix>/torque_command, …
    #[arg(long, default_value = DEFAULT_PREFIX)]
    prefix: String,
    /// The ROS master (default: ROS_MASTER_URI, or the settings file's master_uri).
    #[arg(long)]
    master_uri: Option<String>,
    /// Before serving the controller, move the arm to the scenario's q₀ in position mode
    /// (at the settings' move_speed_rad_s) and wait until it is there.
    #[arg(long)]
    move_to_start: bool,
    /// Stop after this long [s]; default: run until SIGINT/SIGTERM.
    #[arg(long)]
    duration: Option<f64>,
    /// Print the run's summary (latency added by the bridge, counters) as one JSON line
    /// on stdout at exit.
    #[arg(long)]
    summary_json: bool,
    /// Pin the loop to this CPU core.
    #[arg(long)]
    core: Option<usize>,
    /// SCHED_FIFO priority of the loop (1-99).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// Lock all memory (mlockall).
    #[arg(long)]
    lock_memory: bool,
    /// Exit with status 6 if any real-time setting cannot be applied.
    #[arg(long)]
    require_rt: bool,
    /// Check the scenario and the settings, print a summary and exit (no ROS needed).
    #[arg(long)]
    check_config: bool,
    /// Log format on stderr (filter with RUST_LOG, default info).
    #[arg(long, value_enum, default_value_t = controller::rt::LogFormat::Human)]
    log_format: controller::rt::LogFormat,
}

/// Why the bridge stops early, with its exit status.
#[derive(Debug)]
enum Failure {
    Runtime(String),
    Config(String),
    RobotMismatch(String),
    NoRobot(String),
    Move(String),
    RealTime(String),
}

impl Failure {
    fn status(&self) -> u8 {
        match self {
            Self::Runtime(_) => 1,
            Self::Config(_) => 2,
            Self::RobotMismatch(_) => 3,
            Self::NoRobot(_) => 4,
            Self::Move(_) => 5,
            Self::RealTime(_) => 6,
        }
    }
}

impl From<BridgeError> for Failure {
    fn from(e: BridgeError) -> Self {
        match e {
            BridgeError::Config(_) | BridgeError::Ros(RosError::Config(_)) => {
                Self::Config(e.to_string())
            }
            BridgeError::MissingJoints { .. } => Self::RobotMismatch(e.to_string()),
            BridgeError::NoRobot { .. } | BridgeError::NotHeard { .. } => {
                Self::NoRobot(e.to_string())
            }
            BridgeError::Ros(RosError::Protocol(ref m)) if m.contains("does not answer") => {
                Self::NoRobot(e.to_string())
            }
            BridgeError::Ros(_) => Self::Runtime(e.to_string()),
            BridgeError::Move(_) => Self::Move(e.to_string()),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    controller::rt::init_logging(cli.log_format);
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            match &failure {
                Failure::Config(m) => tracing::error!("configuration error: {m}"),
                Failure::Runtime(m) => tracing::error!("runtime failure: {m}"),
                Failure::RobotMismatch(m) => tracing::error!("robot refused: {m}"),
                Failure::NoRobot(m) => tracing::error!("no robot: {m}"),
                Failure::Move(m) => tracing::error!("{m}"),
                Failure::RealTime(m) => tracing::error!("real-time settings required: {m}"),
            }
            ExitCode::from(failure.status())
        }
    }
}

fn run(cli: &Cli) -> Result<(), Failure> {
    let scenario = Scenario::load(&cli.scenario).map_err(|e| Failure::Config(e.to_string()))?;
    let mut bridge = BridgeFile::load(&cli.config).map_err(|e| Failure::Config(e.to_string()))?;
    if let Some(m) = &cli.master_uri {
        plant::ros::parse_http_uri(m)
            .map_err(|e| Failure::Config(format!("command line: --master-uri: {e}")))?;
        bridge.master_uri = Some(m.clone());
    }
    if let Some(d) = cli.duration
        && !(d.is_finite() && d > 0.0 && d <= 1e7)
    {
        return Err(Failure::Config(format!(
            "--duration: expected seconds > 0 and at most 1e7, got {d}"
        )));
    }
    let dof = scenario.chain.dof();
    if dof != ARM_JOINTS {
        return Err(Failure::Config(format!(
            "{}: the chain has {dof} joints; a Baxter arm has {ARM_JOINTS}",
            cli.scenario.display()
        )));
    }
    run_n::<ARM_JOINTS>(cli, &scenario, &bridge)
}

fn run_n<const N: usize>(
    cli: &Cli,
    scenario: &LoadedScenario,
    bridge: &BridgeFile,
) -> Result<(), Failure> {
    let names = ServiceNames::new(&cli.prefix)
        .map_err(|e| Failure::Config(format!("--prefix: {:?}: {e}", cli.prefix)))?;
    let chain = scenario
        .chain::<N>()
        .map_err(|e| Failure::Config(e.to_string()))?;
    let q0: SVector<f64, N> = scenario.initial_state::<N>().q;
    let joint_names = scenario.chain.joint_names.clone();
    let prefix = format!("{}_", bridge.side);
    if let Some(other) = joint_names.iter().find(|n| !n.starts_with(&prefix)) {
        return Err(Failure::Config(format!(
            "{}: side = {:?}, but the scenario's chain has joint {other:?}",
            cli.config.display(),
            bridge.side
        )));
    }
    if cli.check_config {
        println!(
            "{} with {}: ok: {N} joints ({}), side {}, gravity {:?}, joint states {} at {} Hz, commands to {}, watchdog {} × {} s, start tolerance {} rad",
            cli.scenario.display(),
            cli.config.display(),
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

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .map_err(|e| Failure::Runtime(format!("signal handler for {signal}: {e}")))?;
    }
    let ros = NodeOptions::from_env(&bridge.node_name, bridge.master_uri.as_deref())
        .map_err(|e| Failure::Config(e.to_string()))?;
    let mut driver = BaxterDriver::<N>::connect(bridge, ros, chain, &joint_names, q0)?;
    if cli.move_to_start {
        driver.move_to(
            &q0,
            bridge.move_speed_rad_s,
            (bridge.start_tolerance_rad / 4.0).clamp(0.005, 0.05),
            &stop,
        )?;
    }
    let instance_id = (monotonic_ns() ^ (u64::from(std::process::id()) << 40)).max(1);
    let config = NodeConfig {
        names,
        timing: Timing::RealTime,
        safe_mode: SafeMode::Hold,
        command_timeout_periods: bridge.command_timeout_periods,
        control_period: bridge.control_period(),
        sensor_rate_hz: bridge.sensor_rate_hz,
        duration: cli.duration,
        record_rows: 0,
        instance_id,
    };
    let node_failure = |e: node::NodeError| match e {
        node::NodeError::Description(m) => Failure::Config(m),
        e @ node::NodeError::Ipc { .. } => Failure::Runtime(e.to_string()),
    };
    let mut plant = PlantNode::open(&mut driver, &config).map_err(node_failure)?;

    let rt = RtOptions {
        core: cli.core,
        priority: cli.priority,
        lock_memory: cli.lock_memory,
        cpu_latency_zero: false,
    };
    let (_rt_guard, shortfalls) = controller::rt::apply(&rt);
    if cli.require_rt && !shortfalls.is_empty() {
        let list: Vec<String> = shortfalls.iter().map(ToString::to_string).collect();
        return Err(Failure::RealTime(list.join("; ")));
    }
    for s in &shortfalls {
        tracing::warn!(setting = s.setting, reason = %s.reason, "real-time setting not applied");
    }

    let report = plant.run(&stop).map_err(node_failure)?;
    drop(plant);
    let latency = driver.latency();
    log_report(&report, &latency);
    if cli.summary_json {
        let summary = serde_json_line(&report, &latency, driver.info().joint_names.len());
        println!("{summary}");
    }
    Ok(())
}

fn log_report<const N: usize>(r: &RunReport<N>, l: &plant::baxter::Latency) {
    let reason = match r.stop {
        StopReason::Signal => "signal",
        StopReason::Duration => "duration reached",
    };
    let t = &l.ros_in_to_ros_out;
    tracing::info!(
        reason,
        wall_time_s = r.wall_time,
        states = r.states_published,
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

/// The `--summary-json` line (hand-written: the plant crate has no JSON dependency).
fn serde_json_line<const N: usize>(
    r: &RunReport<N>,
    l: &plant::baxter::Latency,
    joints: usize,
) -> String {
    let p = |p: &plant::baxter::Percentiles| {
        format!(
            "{{\"count\":{},\"p50_us\":{:.1},\"p99_us\":{:.1},\"p999_us\":{:.1},\"max_us\":{:.1}}}",
            p.count, p.p50_us, p.p99_us, p.p999_us, p.max_us
        )
    };
    format!(
        "{{\"joints\":{joints},\"stop\":\"{:?}\",\"wall_time_s\":{:.3},\"states\":{},\"commands\":{},\"safe_entries\":{},\"latency\":{{\"ros_in_to_ros_out\":{},\"ros_in_to_loop\":{},\"loop_to_write\":{},\"write_to_ros_out\":{}}}}}",
        r.stop,
        r.wall_time,
        r.states_published,
        r.commands_received,
        r.safe_entries,
        p(&l.ros_in_to_ros_out),
        p(&l.ros_in_to_loop),
        p(&l.loop_to_write),
        p(&l.write_to_ros_out),
    )
}
