//! `rac-plant`: the simulated arm of a scenario as a plant process, talking to the
//! controller daemon over iceoryx2 (`protocol/RUNTIME.md`). Thin: parse the CLI and the
//! scenario, build the [`SimDriver`], apply the real-time settings, run [`node::run`],
//! write the record.
//!
//! Exit statuses: 0 clean stop (signal or `--duration`), 1 IPC or other runtime failure,
//! 2 configuration error (file and field, or flag, named), 6 `--require-rt` and a real-time
//! setting could not be applied.

use clap::{Parser, ValueEnum};
use controller::rt::{RtOptions, monotonic_ns};
use controller::scenario::{LoadedScenario, Scenario};
use plant::driver::{Driver, SafeMode};
use plant::node::{self, NodeConfig, PlantNode, RunReport, StopReason, Timing};
use plant::sim_driver::{DEFAULT_DAMPING_RATIO, DEFAULT_STIFFNESS, SimDriver};
use protocol::service::{DEFAULT_PREFIX, ServiceNames};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Rows recorded without `--duration`: ten minutes at the sensor rate.
const DEFAULT_RECORD_SECONDS: f64 = 600.0;

#[derive(Parser, Debug)]
#[command(
    version,
    allow_negative_numbers = true,
    about = "Simulated arm of a scenario as a plant process (iceoryx2): joint states out, torque commands in"
)]
struct Cli {
    /// Scenario file (TOML): robot, initial state, [plant] physics and mismatch, control rate.
    #[arg(long)]
    scenario: PathBuf,
    /// Service-name prefix: services are <prefix>/joint_state, <prefix>/torque_command, …
    #[arg(long, default_value = DEFAULT_PREFIX)]
    prefix: String,
    /// Lockstep: advance one control period per command answering the last state
    /// (deterministic, faster than real time).
    #[arg(long)]
    lockstep: bool,
    /// Safe-state behaviour: hold the position at entry (joint PD + gravity compensation)
    /// or damp to rest (gravity compensation + joint damping).
    #[arg(long, value_enum, default_value_t = SafeModeArg::Hold)]
    safe_mode: SafeModeArg,
    /// Watchdog: control periods without a fresh command before the safe state, counted in
    /// plant loop iterations.
    #[arg(long, default_value_t = 3)]
    command_timeout_periods: u32,
    /// Rate of the published joint states [Hz]; default the scenario's control rate.
    #[arg(long)]
    sensor_rate_hz: Option<f64>,
    /// Lockstep: wall-clock seconds to wait for the answer to a state before entering the
    /// safe state (the plant then keeps re-sending the state and waiting).
    #[arg(long, default_value_t = 1.0)]
    lockstep_timeout: f64,
    /// Pin the plant loop to this CPU core.
    #[arg(long)]
    core: Option<usize>,
    /// SCHED_FIFO priority of the plant loop (1-99).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// Lock all memory (mlockall).
    #[arg(long)]
    lock_memory: bool,
    /// Hold /dev/cpu_dma_latency at 0 while running (system-wide; lower wake-up latency).
    #[arg(long)]
    cpu_latency_zero: bool,
    /// Exit with status 6 if any real-time setting cannot be applied (otherwise: a warning).
    #[arg(long)]
    require_rt: bool,
    /// Stop after this much plant time [s]; default: run until SIGINT/SIGTERM.
    #[arg(long)]
    duration: Option<f64>,
    /// Write every published state's true joint state and the torque applied after it as
    /// CSV to this file at exit.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Check the scenario and the flags, print a summary and exit.
    #[arg(long)]
    check_config: bool,
    /// Log format on stderr (filter with RUST_LOG, default info).
    #[arg(long, value_enum, default_value_t = controller::rt::LogFormat::Human)]
    log_format: controller::rt::LogFormat,
    /// Hold stiffness per unit of effort limit [1/rad]: K_p = this × effort limit.
    #[arg(long, default_value_t = DEFAULT_STIFFNESS)]
    hold_stiffness: f64,
    /// Damping ratio of the safe modes: K_d = 2 ζ √(K_p H_ii(q0)).
    #[arg(long, default_value_t = DEFAULT_DAMPING_RATIO)]
    damping_ratio: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum SafeModeArg {
    Hold,
    Damp,
}

/// Why the plant stops early, with its exit status.
#[derive(Debug)]
enum Failure {
    /// 2: scenario or flags.
    Config(String),
    /// 1: IPC or other runtime failure.
    Runtime(String),
    /// 6: a required real-time setting failed.
    RealTime(String),
}

impl Failure {
    fn status(&self) -> u8 {
        match self {
            Self::Config(_) => 2,
            Self::Runtime(_) => 1,
            Self::RealTime(_) => 6,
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
                Failure::RealTime(m) => tracing::error!("real-time settings required: {m}"),
            }
            ExitCode::from(failure.status())
        }
    }
}

/// The flags, checked against the scenario.
struct Settings {
    names: ServiceNames,
    sensor_rate_hz: f64,
    timing: Timing,
    record_rows: usize,
}

fn check_flags(cli: &Cli, s: &LoadedScenario) -> Result<Settings, Failure> {
    let bad =
        |flag: &str, reason: String| Failure::Config(format!("command line: {flag}: {reason}"));
    let names = ServiceNames::new(&cli.prefix)
        .map_err(|e| bad("--prefix", format!("{:?}: {e}", cli.prefix)))?;
    let control_rate = s.scenario.control.rate_hz;
    let physics_rate = s.scenario.plant.physics_rate_hz;
    let sensor_rate_hz = cli.sensor_rate_hz.unwrap_or(control_rate);
    if !(sensor_rate_hz.is_finite() && sensor_rate_hz > 0.0 && sensor_rate_hz <= physics_rate) {
        return Err(bad(
            "--sensor-rate-hz",
            format!(
                "expected a rate > 0 Hz and at most plant.physics_rate_hz = {physics_rate} Hz of {}, got {sensor_rate_hz}",
                s.file.display()
            ),
        ));
    }
    if cli.lockstep && sensor_rate_hz != control_rate {
        return Err(bad(
            "--sensor-rate-hz",
            format!(
                "lockstep publishes one state per control period, so it must equal control.rate_hz = {control_rate} Hz of {}, got {sensor_rate_hz}",
                s.file.display()
            ),
        ));
    }
    if cli.command_timeout_periods == 0 {
        return Err(bad(
            "--command-timeout-periods",
            "expected at least 1 control period, got 0".into(),
        ));
    }
    if !(cli.lockstep_timeout.is_finite()
        && cli.lockstep_timeout > 0.0
        && cli.lockstep_timeout <= 3600.0)
    {
        return Err(bad(
            "--lockstep-timeout",
            format!(
                "expected seconds > 0 and at most 3600, got {}",
                cli.lockstep_timeout
            ),
        ));
    }
    if let Some(d) = cli.duration
        && !(d.is_finite() && d > 0.0 && d <= 1e7)
    {
        return Err(bad(
            "--duration",
            format!("expected seconds > 0 and at most 1e7, got {d}"),
        ));
    }
    // Without stiffness the hold only compensates gravity; without damping it rings.
    for (flag, v, max) in [
        ("--hold-stiffness", cli.hold_stiffness, 1e4),
        ("--damping-ratio", cli.damping_ratio, 10.0),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(bad(
                flag,
                format!("expected a number > 0 and at most {max}, got {v}"),
            ));
        }
    }
    let timing = if cli.lockstep {
        Timing::Lockstep {
            timeout: Duration::from_secs_f64(cli.lockstep_timeout),
        }
    } else {
        Timing::RealTime
    };
    let record_rows = match (&cli.record, cli.duration) {
        (None, _) => 0,
        (Some(_), Some(d)) => libm::ceil(d * sensor_rate_hz) as usize + 16,
        (Some(_), None) => libm::ceil(DEFAULT_RECORD_SECONDS * sensor_rate_hz) as usize,
    };
    Ok(Settings {
        names,
        sensor_rate_hz,
        timing,
        record_rows,
    })
}

fn run(cli: &Cli) -> Result<(), Failure> {
    let scenario = Scenario::load(&cli.scenario).map_err(|e| Failure::Config(e.to_string()))?;
    let settings = check_flags(cli, &scenario)?;
    let dof = scenario.chain.dof();
    controller::with_dof!(
        dof,
        run_n(cli, &scenario, settings),
        otherwise Err(Failure::Config(format!(
            "{}: the chain has {dof} joints; 1 to {} are supported",
            cli.scenario.display(),
            controller::model::MAX_DOF
        )))
    )
}

fn run_n<const N: usize>(
    cli: &Cli,
    scenario: &LoadedScenario,
    settings: Settings,
) -> Result<(), Failure> {
    let mut driver = SimDriver::<N>::from_scenario(scenario, cli.hold_stiffness, cli.damping_ratio)
        .map_err(|e| Failure::Config(e.to_string()))?;
    let instance_id = (monotonic_ns() ^ (u64::from(std::process::id()) << 40)).max(1);
    let description = node::describe(driver.info(), settings.sensor_rate_hz, instance_id)
        .map_err(|e| Failure::Config(format!("{}: {e}", cli.scenario.display())))?;
    let safe_mode = match cli.safe_mode {
        SafeModeArg::Hold => SafeMode::Hold,
        SafeModeArg::Damp => SafeMode::Damp,
    };
    let config = NodeConfig {
        names: settings.names,
        timing: settings.timing,
        safe_mode,
        command_timeout_periods: cli.command_timeout_periods,
        control_period: scenario.control_period(),
        sensor_rate_hz: settings.sensor_rate_hz,
        duration: cli.duration,
        record_rows: settings.record_rows,
        instance_id,
    };
    if cli.check_config {
        println!(
            "{}: ok: {N} joints ({}), physics {} Hz, sensor {} Hz, control {} Hz, {}, safe mode {:?}, K_p {:?}, K_d {:?}",
            cli.scenario.display(),
            driver.info().joint_names.join(", "),
            description.physics_rate_hz,
            description.sensor_rate_hz,
            scenario.scenario.control.rate_hz,
            if cli.lockstep {
                "lockstep"
            } else {
                "real time"
            },
            safe_mode,
            driver.gains().kp.as_slice(),
            driver.gains().kd.as_slice(),
        );
        return Ok(());
    }

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .map_err(|e| Failure::Runtime(format!("signal handler for {signal}: {e}")))?;
    }
    let node_failure = |e: node::NodeError| match e {
        node::NodeError::Description(m) => Failure::Config(m),
        e @ node::NodeError::Ipc { .. } => Failure::Runtime(e.to_string()),
    };
    let mut plant = PlantNode::open(&mut driver, &config).map_err(node_failure)?;

    // Real-time settings after the set-up, so that mlockall locks everything allocated.
    let rt = RtOptions {
        core: cli.core,
        priority: cli.priority,
        lock_memory: cli.lock_memory,
        cpu_latency_zero: cli.cpu_latency_zero,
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
    log_report(&report, cli.lockstep);
    if let (Some(path), Some(recorder)) = (&cli.record, &report.recorder) {
        if recorder.dropped() > 0 {
            tracing::warn!(
                dropped = recorder.dropped(),
                kept = recorder.len(),
                "the record buffer was full: later states were not recorded"
            );
        }
        recorder
            .write_csv(path, &driver.info().joint_names)
            .map_err(|e| Failure::Runtime(format!("--record {}: {e}", path.display())))?;
        tracing::info!(file = %path.display(), rows = recorder.len(), "record written");
    }
    Ok(())
}

fn log_report<const N: usize>(r: &RunReport<N>, lockstep: bool) {
    let reason = match r.stop {
        StopReason::Signal => "signal",
        StopReason::Duration => "duration reached",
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
        "plant stopped"
    );
}
