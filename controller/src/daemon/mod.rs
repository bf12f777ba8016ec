//! The controller daemon (feature `daemon`): loads the scenario, shakes hands with the
//! plant over iceoryx2, and runs the control loop on a real-time thread. The runtime
//! contract (services, timing modes, faults, exit statuses) is `protocol/RUNTIME.md`.
//!
//! - [`config`]: flags and the settings file, exit statuses;
//! - [`ipc`]: the iceoryx2 ports and the handshake;
//! - [`control_loop`]: the tick around `Controller::step`, in three timing modes;
//! - [`stats`], [`record`]: loop-timing histograms, tracking statistics, the time series.

pub mod config;
pub mod control_loop;
pub mod ipc;
pub mod record;
pub mod stats;

use crate::scenario::{LoadedScenario, Scenario};
use crate::step::Controller;
use config::{DaemonArgs, DaemonConfig, ExitStatus, Timing};
use control_loop::{Loop, Stop};
use core::time::Duration;
use ipc::Ports;
use protocol::controller_to_plant::Mode;
use protocol::plant_to_controller::RobotDescription;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use tracing::{error, info, warn};

/// Runs the daemon to its end and returns the exit status.
pub fn main(args: &DaemonArgs) -> ExitStatus {
    let cfg = match DaemonConfig::resolve(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitStatus::Config;
        }
    };
    crate::rt::init_logging(cfg.log_format);
    let scenario = match Scenario::load(&cfg.scenario) {
        Ok(s) => s,
        Err(e) => {
            error!("{e}");
            return ExitStatus::Config;
        }
    };
    if cfg.check_config {
        info!(scenario = %cfg.scenario.display(), "configuration is valid");
        return ExitStatus::Clean;
    }
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(signal, Arc::clone(&stop)) {
            error!("cannot handle signal {signal}: {e}");
            return ExitStatus::Runtime;
        }
    }
    let dof = scenario.chain.dof();
    crate::with_dof!(dof, run(&cfg, &scenario, &stop), otherwise {
        error!("{dof} joints: the daemon handles 1 to {}", crate::model::MAX_DOF);
        ExitStatus::Config
    })
}

fn run<const N: usize>(
    cfg: &DaemonConfig,
    scenario: &LoadedScenario,
    stop: &Arc<AtomicBool>,
) -> ExitStatus {
    let controller = match scenario.chain::<N>().and_then(|chain| {
        let settings = scenario.settings(&chain)?;
        Ok(Controller::new(chain, settings))
    }) {
        Ok(c) => c,
        Err(e) => {
            error!("{e}");
            return ExitStatus::Config;
        }
    };
    let (cfg, scenario, stop) = (cfg.clone(), scenario.clone(), Arc::clone(stop));
    let thread = std::thread::Builder::new()
        .name("rac-control".into())
        .spawn(move || control_thread(&cfg, &scenario, controller, &stop));
    match thread.map(std::thread::JoinHandle::join) {
        Ok(Ok(status)) => status,
        _ => {
            error!("the control thread failed");
            ExitStatus::Runtime
        }
    }
}

/// Everything on the control thread: real-time set-up, ports, handshake, loop, stop.
fn control_thread<const N: usize>(
    cfg: &DaemonConfig,
    scenario: &LoadedScenario,
    controller: Controller<N>,
    stop: &AtomicBool,
) -> ExitStatus {
    let (_rt, shortfalls) = crate::rt::apply(&cfg.rt);
    for s in &shortfalls {
        if cfg.require_rt {
            error!("real-time setting failed: {s}");
        } else {
            warn!("real-time setting failed, running without it: {s}");
        }
    }
    if cfg.require_rt && !shortfalls.is_empty() {
        return ExitStatus::RealTime;
    }
    let ports = match Ports::open(&cfg.prefix) {
        Ok(p) => p,
        Err(e) => {
            error!("{e}");
            return ExitStatus::Runtime;
        }
    };
    info!(prefix = %cfg.prefix, "waiting for the plant's robot description");
    let description = match ports.wait_description(Duration::from_secs_f64(cfg.plant_timeout)) {
        Ok(Some(d)) => d,
        Ok(None) => {
            error!(prefix = %cfg.prefix, "no plant answered within {} s", cfg.plant_timeout);
            return ExitStatus::PlantLost;
        }
        Err(e) => {
            error!("{e}");
            return ExitStatus::Runtime;
        }
    };
    let rate = scenario.scenario.control.rate_hz;
    if let Err(why) = check_plant(&description, &scenario.chain.joint_names, cfg.timing, rate) {
        error!("plant refused: {why}");
        return ExitStatus::PlantMismatch;
    }
    let period = match cfg.timing {
        Timing::Plant => 1.0 / description.sensor_rate_hz,
        Timing::Controller | Timing::Lockstep => scenario.control_period(),
    };
    if let Err(e) = ports.connect() {
        error!("{e}");
        return ExitStatus::Runtime;
    }
    let law = controller.settings().law.name();
    let mut control = Loop::new(cfg, &ports, controller, period, description.instance_id);
    info!(law, rate_hz = 1.0 / period, timing = ?cfg.timing, joints = N, "plant accepted, control running");

    let reason = control.run(cfg.timing, stop);
    let (mode, status) = match &reason {
        Stop::Signal => (Mode::SafeStop, ExitStatus::Clean),
        Stop::Duration => (Mode::Hold, ExitStatus::Clean),
        Stop::Fault(_) => (Mode::SafeStop, ExitStatus::ControlFault),
        Stop::PlantLost(_) => (Mode::SafeStop, ExitStatus::PlantLost),
        Stop::Ipc(_) => (Mode::SafeStop, ExitStatus::Runtime),
    };
    // A lockstep plant steps on the answer to its last state; a final command now would
    // overwrite that answer (the torque topic keeps only the newest sample).
    let lockstep_done = matches!(reason, Stop::Duration) && cfg.timing == Timing::Lockstep;
    if !lockstep_done && let Err(e) = control.send_final(mode) {
        warn!("could not send the final {mode:?} command: {e}");
    }
    let (ticks, overruns, faults) = control.counters();
    match &reason {
        Stop::Signal => info!(ticks, overruns, "stopped by signal; safe stop sent"),
        Stop::Duration if lockstep_done => info!(ticks, "duration reached"),
        Stop::Duration => info!(ticks, overruns, "duration reached; hold sent"),
        Stop::Fault(f) => error!(ticks, "control fault: {f}; safe stop sent"),
        Stop::PlantLost(why) => error!(ticks, "plant lost: {why}"),
        Stop::Ipc(e) => error!(ticks, "{e}"),
    }
    if let (Some(file), Some(rec)) = (&cfg.record, &control.recorder) {
        match rec.write(file, &scenario.chain.joint_names) {
            Ok(()) if rec.dropped() > 0 => {
                warn!(file = %file.display(), dropped = rec.dropped(), "time series full")
            }
            Ok(()) => info!(file = %file.display(), "time series written"),
            Err(e) => error!(file = %file.display(), "cannot write the time series: {e}"),
        }
    }
    if cfg.summary_json {
        let latency = |m| {
            let s = control.times.stats(m);
            serde_json::json!({ "p50": s.p50_ns as f64 / 1e3, "p99": s.p99_ns as f64 / 1e3,
                                "p999": s.p999_ns as f64 / 1e3, "max": s.max_ns as f64 / 1e3 })
        };
        use protocol::controller_to_monitor::Metric;
        let summary = serde_json::json!({
            "ticks": ticks, "overruns": overruns, "faults": faults,
            "rate_hz": 1.0 / period, "uptime_s": control.uptime(),
            "stop": format!("{reason:?}"),
            "tracking": control.tracking.summary(),
            "wake_latency_us": latency(Metric::WakeLateness),
            "compute_us": latency(Metric::ComputeTime),
            "state_age_us": latency(Metric::StateAge),
            "state_to_torque_us": latency(Metric::StateToTorque),
        });
        println!("{summary}");
    }
    status
}

/// Refuses a plant whose protocol version, joint count or joint names differ from the
/// controller's, or (lockstep) whose sensor rate is not the control rate.
fn check_plant(
    d: &RobotDescription,
    names: &[String],
    timing: Timing,
    rate: f64,
) -> Result<(), String> {
    if d.protocol_version != protocol::PROTOCOL_VERSION {
        return Err(format!(
            "protocol version {} (the controller speaks {})",
            d.protocol_version,
            protocol::PROTOCOL_VERSION
        ));
    }
    d.validate()
        .map_err(|e| format!("invalid robot description: {e}"))?;
    if d.joint_count as usize != names.len() {
        return Err(format!(
            "{} joints (the controller's chain has {})",
            d.joint_count,
            names.len()
        ));
    }
    for (i, want) in names.iter().enumerate() {
        let got = d.joint_name(i).unwrap_or("<invalid>");
        if got != want {
            return Err(format!(
                "joint {i} is '{got}' (the controller's chain has '{want}')"
            ));
        }
    }
    if timing == Timing::Lockstep && (d.sensor_rate_hz - rate).abs() > 1e-9 * rate {
        return Err(format!(
            "lockstep needs the plant's sensor rate ({} Hz) to equal the control rate ({rate} Hz)",
            d.sensor_rate_hz
        ));
    }
    Ok(())
}
