//! The controller daemon (feature `daemon`): loads the scenario, shakes hands with the
//! plant over iceoryx2, and runs the control loop on a real-time thread. The runtime
//! contract (services, timing modes, faults, exit statuses) is `protocol/RUNTIME.md`.
//!
//! - [`config`]: flags and the settings file;
//! - [`handshake`]: waiting for the plant's description and checking it;
//! - [`control_loop`]: the tick around `Controller::step`, the lifecycle, why the loop ends;
//! - [`timing`]: the timing modes that drive the tick;
//! - [`goals`]: goals given at run time: the goal thread and the loop's side of it;
//! - [`stats`]: loop-timing histograms.

pub mod config;
pub mod control_loop;
pub mod goals;
pub mod handshake;
pub mod stats;
pub mod timing;

use crate::step::Controller;
use config::{DaemonArgs, DaemonConfig, Timing};
use control_loop::{Freshness, Loop, Stop};
use core::time::Duration;
use handshake::{Mismatch, Wait};
use protocol::controller_to_monitor::Metric;
use protocol::controller_to_plant::Mode;
use protocol::ipc::{ControllerPorts, Namespace, NamespaceError, OpenError, PortError};
use record::{self, Attachment, Columns, EventKind, Header, RecordError, RecordSummary, Recording};
use rt::{ExitStatus, HasExitStatus, RtRequired};
use scenario::check::Invalid;
use scenario::{ConfigError, Scenario};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use tracing::{error, info, warn};

/// Why the daemon did not end cleanly, each with its exit status (`protocol/RUNTIME.md`).
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// A flag or a key of the settings file (2).
    #[error(transparent)]
    Setting(#[from] Invalid),
    /// The scenario (2).
    #[error(transparent)]
    Scenario(#[from] ConfigError),
    /// A chain the daemon cannot run (2).
    #[error("{joints} joints: the daemon handles 1 to {}", protocol::MAX_JOINTS)]
    Joints {
        /// The chain's joint count.
        joints: usize,
    },
    /// The iceoryx2 namespace is not the user's (2).
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// SIGINT/SIGTERM cannot be handled (1).
    #[error("cannot handle SIGINT/SIGTERM: {0}")]
    Signals(std::io::Error),
    /// `--require-rt` and a real-time setting failed (6).
    #[error(transparent)]
    RealTime(#[from] RtRequired),
    /// The services cannot be opened (1).
    #[error("iceoryx2: {0}")]
    Open(#[from] OpenError),
    /// No plant answered within `--plant-timeout` (4).
    #[error("no plant answered on prefix {prefix} within {seconds} s")]
    NoPlant {
        /// The prefix.
        prefix: String,
        /// The wait [s].
        seconds: f64,
    },
    /// The plant is not the robot of the scenario (3).
    #[error("plant refused: {0}")]
    Mismatch(#[from] Mismatch),
    /// The time series cannot be written (1): the run is not a success.
    #[error("--record: {0}")]
    Record(#[from] RecordError),
    /// The control thread failed (1).
    #[error("the control thread failed")]
    Thread,
    /// The loop stopped on a fault, a lost or mismatched plant, or iceoryx2 (its status).
    #[error("{0}")]
    Stopped(Stop),
}

impl From<PortError> for DaemonError {
    fn from(e: PortError) -> Self {
        Self::Stopped(Stop::Ipc(e))
    }
}

impl HasExitStatus for DaemonError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Setting(_) | Self::Scenario(_) | Self::Joints { .. } | Self::Namespace(_) => {
                ExitStatus::Config
            }
            Self::Signals(_) | Self::Open(_) | Self::Record(_) | Self::Thread => {
                ExitStatus::Runtime
            }
            Self::RealTime(_) => ExitStatus::RealTime,
            Self::NoPlant { .. } => ExitStatus::PeerLost,
            Self::Mismatch(_) => ExitStatus::PeerMismatch,
            Self::Stopped(stop) => stop.exit_status(),
        }
    }
}

/// Runs the daemon to its end: `Ok` for a clean stop (a signal, `--duration`, or
/// `--check-config` passed).
///
/// # Errors
/// [`DaemonError`], whose [`exit_status`](HasExitStatus::exit_status) the process exits with.
pub fn run(args: &DaemonArgs) -> Result<(), DaemonError> {
    let cfg = DaemonConfig::resolve(args)?;
    rt::init_logging(cfg.log_format);
    let scenario = Scenario::load(&cfg.scenario)?;
    let namespace = Namespace::open(cfg.ipc_root.as_deref())?;
    if cfg.check_config {
        info!(scenario = %cfg.scenario.display(), "configuration is valid");
        return Ok(());
    }
    let stop = rt::signal::stop_flag().map_err(DaemonError::Signals)?;
    let joints = scenario.chain.dof();
    model::with_dof!(joints, run_n(&cfg, &scenario, &namespace, &stop), otherwise {
        Err(DaemonError::Joints { joints })
    })
}

fn run_n<const N: usize>(
    cfg: &DaemonConfig,
    scenario: &Scenario,
    namespace: &Namespace,
    stop: &Arc<AtomicBool>,
) -> Result<(), DaemonError> {
    let chain = scenario.chain::<N>()?;
    let controller = Controller::new(chain.clone(), crate::scenario::settings(scenario, &chain)?);
    // The record's writer thread starts here, before the control thread takes on its
    // real-time settings (a thread inherits them).
    let recording = match &cfg.record {
        Some(file) => Some(record::start_with_goals(
            file,
            record_header(cfg, scenario, controller.settings().law.name())?,
            record_capacity(scenario.control.rate_hz),
            GOAL_RECORD_CAPACITY,
        )?),
        None => None,
    };
    let (recording, goal_recordings, writer) = match recording {
        Some((r, [applied, statuses], w)) => (Some(r), Some((applied, statuses)), Some(w)),
        None => (None, None, None),
    };
    let (applied, statuses) = goal_recordings.unzip();
    // Goals: the goal thread opens its ports first (a failure stops the start here).
    let (loop_link, desk_link) = goals::link::link(&controller.settings().trajectory);
    let done = Arc::new(AtomicBool::new(false));
    let goal_thread = goals::thread::spawn(goals::thread::Context {
        names: cfg.names,
        namespace: namespace.clone(),
        checker: goals::check::Checker::new(
            chain.clone(),
            scenario.chain.joint_names.clone(),
            crate::scenario::bounds(scenario),
            crate::scenario::default_limits(scenario),
            crate::scenario::follow_settings(scenario),
            crate::scenario::goal_settings(scenario),
        ),
        accept: scenario.goals.resolve().accept,
        link: desk_link,
        recording: statuses,
        done: Arc::clone(&done),
    })?;
    let goal_loop = goals::hook::GoalLoop::new(
        crate::goal::Executor::new(
            crate::scenario::goal_settings(scenario),
            crate::scenario::idle(scenario),
        ),
        loop_link,
        applied,
    );
    let (thread_cfg, control_hz, names) = (
        cfg.clone(),
        scenario.control.rate_hz,
        scenario.chain.joint_names.clone(),
    );
    let thread_stop = Arc::clone(stop);
    let namespace = namespace.clone();
    let report = std::thread::Builder::new()
        .name("rac-control".into())
        .spawn(move || {
            control_thread(
                &thread_cfg,
                &namespace,
                controller,
                &names,
                control_hz,
                (recording, goal_loop),
                &thread_stop,
            )
        })
        .map_err(|_| DaemonError::Thread)?
        .join()
        .map_err(|_| DaemonError::Thread);
    done.store(true, std::sync::atomic::Ordering::Release);
    let goals = goal_thread.join().map_err(|_| DaemonError::Thread)?;
    let mut report = report??;
    report.goals = match goals {
        Ok(summary) => Some(summary),
        Err(e) => {
            warn!("the goal thread failed: {e}");
            None
        }
    };
    drop(report.recording.take());
    let recorded = writer.map(record::RecordWriter::finish);
    report.log(cfg, recorded.as_ref());
    if let Some(Err(e)) = recorded {
        return Err(e.into());
    }
    match report.stop.exit_status() {
        ExitStatus::Clean => Ok(()),
        _ => Err(DaemonError::Stopped(report.stop)),
    }
}

/// The recording's header: the joints, what the run is (`scenario`: the scenario file's
/// absolute path, `law`, `robot_base` and `robot_tip` (the chain's links), `timing`,
/// `control_rate_hz`, `source`), the URDF and the scenario as attachments (MCAP).
fn record_header(
    cfg: &DaemonConfig,
    scenario: &Scenario,
    law: &str,
) -> Result<Header, RecordError> {
    let mut header = Header::new(scenario.chain.joint_names.clone(), Columns::Tracking);
    let path = std::fs::canonicalize(&scenario.file).unwrap_or_else(|_| scenario.file.clone());
    let urdf = path
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .join(&scenario.robot.urdf);
    let m = &mut header.metadata;
    m.insert("source".into(), "rac-controller".into());
    m.insert("scenario".into(), path.display().to_string());
    m.insert("law".into(), law.into());
    m.insert("robot_base".into(), scenario.robot.base.clone());
    m.insert("robot_tip".into(), scenario.robot.tip.clone());
    m.insert("timing".into(), format!("{:?}", cfg.timing).to_lowercase());
    m.insert(
        "control_rate_hz".into(),
        format!("{:e}", scenario.control.rate_hz),
    );
    if record::is_mcap(cfg.record.as_deref().unwrap_or(std::path::Path::new(""))) {
        header.attachments = vec![
            Attachment::read(&urdf, "robot.urdf", record::mcap::URDF_MEDIA_TYPE)?,
            Attachment::read(&path, "scenario.toml", "application/toml")?,
        ];
    }
    Ok(header)
}

/// Goal entries each goal queue of a recording holds (applied goals; statuses).
const GOAL_RECORD_CAPACITY: usize = 4096;

/// Rows the record queue holds: two seconds of ticks, at least 4096.
fn record_capacity(rate_hz: f64) -> usize {
    ((2.0 * rate_hz) as usize).max(4096)
}

/// What the control thread hands back.
struct Report {
    stop: Stop,
    timing: Timing,
    ticks: u64,
    overruns: u64,
    faults: u64,
    freshness: Freshness,
    rate_hz: f64,
    uptime_s: f64,
    tracking: crate::metrics::TrackingSummary,
    /// Per [`Metric::ALL`].
    latency: [Percentiles; 4],
    recording: Option<Recording>,
    /// What the goal thread counted (`None`: it failed).
    goals: Option<goals::thread::GoalSummary>,
}

/// One loop-timing metric as the summary prints it [µs].
#[derive(Clone, Copy, Debug, serde::Serialize)]
struct Percentiles {
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
}

impl Report {
    /// Logs how the run ended and, with `--summary-json`, prints the summary.
    fn log(&self, cfg: &DaemonConfig, recorded: Option<&Result<RecordSummary, RecordError>>) {
        let (ticks, overruns) = (self.ticks, self.overruns);
        let Freshness {
            late,
            reused,
            skipped,
            ..
        } = self.freshness;
        match &self.stop {
            Stop::Signal => {
                info!(
                    ticks,
                    overruns, late, reused, skipped, "stopped by signal; safe stop sent"
                )
            }
            Stop::Duration if self.timing == Timing::Lockstep => info!(ticks, "duration reached"),
            Stop::Duration => {
                info!(
                    ticks,
                    overruns, late, reused, skipped, "duration reached; hold sent"
                )
            }
            Stop::Fault(f) => error!(ticks, "control fault: {f}; safe stop sent"),
            other => error!(ticks, "{other}"),
        }
        match (recorded, &cfg.record) {
            (Some(Ok(s)), Some(file)) if s.dropped > 0 => warn!(
                file = %file.display(), rows = s.rows, dropped = s.dropped,
                "time series written; the record queue overflowed"
            ),
            (Some(Ok(s)), Some(file)) => {
                info!(file = %file.display(), rows = s.rows, "time series written")
            }
            _ => {}
        }
        if cfg.summary_json {
            let [wake, compute, age, to_torque] = self.latency;
            let summary = serde_json::json!({
                "ticks": self.ticks, "overruns": self.overruns, "faults": self.faults,
                "late_states": self.freshness.late, "reused_states": self.freshness.reused,
                "skipped_states": self.freshness.skipped, "held_states": self.freshness.held,
                "rate_hz": self.rate_hz, "uptime_s": self.uptime_s,
                "stop": format!("{:?}", self.stop),
                "tracking": self.tracking,
                "wake_latency_us": wake, "compute_us": compute,
                "state_age_us": age, "state_to_torque_us": to_torque,
                "goals": self.goals,
                "record": match recorded {
                    Some(Ok(s)) => serde_json::json!({ "rows": s.rows, "dropped": s.dropped }),
                    Some(Err(e)) => serde_json::json!({ "error": e.to_string() }),
                    None => serde_json::Value::Null,
                },
            });
            println!("{summary}");
        }
    }
}

/// Everything on the control thread: real-time set-up, ports, handshake, loop, stop.
fn control_thread<const N: usize>(
    cfg: &DaemonConfig,
    namespace: &Namespace,
    controller: Controller<N>,
    names: &[String],
    control_hz: f64,
    (recording, goals): (Option<Recording>, goals::hook::GoalLoop),
    stop: &AtomicBool,
) -> Result<Report, DaemonError> {
    let _rt = rt::thread::apply_or_warn(&cfg.rt, cfg.require_rt)?;
    let ports = ControllerPorts::open(&cfg.names, namespace)?;
    let prefix = cfg.names.prefix();
    info!(prefix, "waiting for the plant's robot description");
    let wait = Duration::from_secs_f64(cfg.plant_timeout);
    let description = match handshake::wait_for_plant(&ports, wait, stop) {
        Ok(d) => d,
        Err(Wait::Stopped) => return Err(DaemonError::Stopped(Stop::Signal)),
        Err(Wait::TimedOut) => {
            return Err(DaemonError::NoPlant {
                prefix: prefix.to_owned(),
                seconds: cfg.plant_timeout,
            });
        }
        Err(Wait::Port(e)) => return Err(e.into()),
    };
    handshake::check_plant(&description, names, cfg.timing, control_hz)?;
    let period = match cfg.timing {
        Timing::Plant => 1.0 / description.sensor_rate_hz,
        Timing::Controller | Timing::Lockstep => 1.0 / control_hz,
    };
    ports.connect()?;
    let law = controller.settings().law.name();
    let mut control =
        Loop::new(cfg, &ports, controller, period, &description, recording).with_goals(goals);
    info!(
        law,
        rate_hz = 1.0 / period,
        timing = ?cfg.timing,
        spin_us = cfg.spin.as_micros(),
        joints = N,
        "plant accepted, control running"
    );

    let reason = control.run(stop);
    control.finish_goals(&reason);
    control.note(EventKind::Stop, format_args!("{reason}"));
    // A lockstep plant steps on the answer to its last state; a final command now would
    // overwrite that answer (the torque topic keeps only the newest sample).
    let lockstep_done = reason == Stop::Duration && cfg.timing == Timing::Lockstep;
    let mode: Mode = reason.final_mode();
    let uptime_s = control.uptime();
    if !lockstep_done {
        if let Err(e) = control.send_final(mode) {
            warn!("could not send the final {mode:?} command: {e}");
        }
        // A plant gone or replaced cannot show that it received the command.
        let plant_there = !matches!(reason, Stop::PlantLost(_) | Stop::PlantRestarted { .. });
        if plant_there && let Err(e) = control.await_delivery() {
            warn!("could not wait for the plant after the final command: {e}");
        }
    }
    let (ticks, overruns, faults) = control.counters();
    let freshness = control.freshness();
    let percentiles = |m| {
        let s = control.times.stats(m);
        Percentiles {
            p50: s.p50_ns as f64 / 1e3,
            p99: s.p99_ns as f64 / 1e3,
            p999: s.p999_ns as f64 / 1e3,
            max: s.max_ns as f64 / 1e3,
        }
    };
    Ok(Report {
        timing: cfg.timing,
        ticks,
        overruns,
        faults,
        freshness,
        rate_hz: 1.0 / period,
        uptime_s,
        tracking: control.tracking.summary(),
        latency: Metric::ALL.map(percentiles),
        stop: reason,
        recording: control.recording.take(),
        goals: None,
    })
}
