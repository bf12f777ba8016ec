//! The controller daemon (feature `daemon`): loads the scenario, shakes hands with the
//! plant over iceoryx2, and runs the control loop on a real-time thread. The runtime
//! contract (services, timing modes, faults, exit statuses) is `protocol/RUNTIME.md`.
//!
//! - [`config`]: flags and the settings file;
//! - [`handshake`]: waiting for the plant's description and checking it;
//! - [`control_loop`]: the tick around `Controller::step`, the lifecycle, why the loop ends;
//! - [`timing`]: the timing modes that drive the tick;
//! - [`schedule`]: the tick index, slots, deadlines, overruns and host stalls;
//! - [`session`]: the plant's session as its states tell it (claim, holder, sequence);
//! - [`stale`]: how old a state may be, and the host stall it rides through;
//! - [`time`]: instants and spans of the loop's clock;
//! - [`goals`]: goals given at run time: the goal desk and the loop's side of it, on the control thread;
//! - [`stats`]: loop-timing histograms;
//! - [`contact`]: the plant's contact reports and `[control.contact]`'s policy.

pub mod config;
pub mod contact;
pub mod control_loop;
pub mod goals;
pub mod handshake;
pub mod schedule;
pub mod session;
pub mod stale;
pub mod stats;
pub mod time;
pub mod timing;

use crate::fault::Fault;
use crate::step::Controller;
use config::{DaemonArgs, DaemonConfig, Timing};
use control_loop::{Counters, Freshness, Loop, Stop};
use core::time::Duration;
use handshake::{Mismatch, Wait};
use protocol::controller_to_monitor::Metric;
use protocol::controller_to_plant::Mode;
use protocol::ipc::{ControllerPorts, Namespace, NamespaceError, OpenError, PortError};
use record::{self, Attachment, Columns, EventKind, Header, RecordError, RecordSummary, Recording};
use rt::{ExitStatus, HasExitStatus, RtRequired};
use scenario::check::Invalid;
use scenario::control::ContactAction;
use scenario::{ConfigError, Scenario};
use stale::Staleness;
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
    #[error(
        "no plant answered on prefix {prefix} within {seconds} s in the iceoryx2 namespace {}: start one there (`rac-plant --scenario … --prefix {prefix}`, or a bridge) before or within --plant-timeout; a plant started with another --ipc-root (or by another user) is in another namespace and cannot be seen",
        root.display()
    )]
    NoPlant {
        /// The prefix.
        prefix: String,
        /// The wait [s].
        seconds: f64,
        /// The namespace root looked in.
        root: std::path::PathBuf,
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
    /// The loop stopped on a lost or mismatched plant, or iceoryx2 (its status).
    #[error("{0}")]
    Stopped(Stop),
    /// The run ended cleanly but beyond the scenario's end-of-run limits (5).
    #[error("{file}: the run exceeded its [control.limits]: {}", findings.join("; "))]
    RunLimits {
        /// The scenario file.
        file: std::path::PathBuf,
        /// What was exceeded.
        findings: Vec<String>,
    },
    /// The loop stopped on a control fault (5), its joint named from the chain.
    #[error("control fault: {}", fault.named(joints))]
    Faulted {
        /// The fault.
        fault: Fault,
        /// The chain's joint names, base → tip.
        joints: Vec<String>,
    },
    /// The loop stopped on a stale state (5): why it was stale, and what to do.
    #[error("{stop}; {why}")]
    Stale {
        /// The stop (a [`Fault::StaleState`]).
        stop: Stop,
        /// Why.
        why: Staleness,
    },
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
            Self::Stopped(stop) | Self::Stale { stop, .. } => stop.exit_status(),
            Self::RunLimits { .. } => ExitStatus::Fault,
            Self::Faulted { .. } => ExitStatus::Fault,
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
    let joints = scenario.chain.dof();
    model::with_dof!(joints, run_n(&cfg, &scenario, &namespace), otherwise {
        Err(DaemonError::Joints { joints })
    })
}

/// Builds the controller (so that `--check-config` judges all that a run would), then runs.
fn run_n<const N: usize>(
    cfg: &DaemonConfig,
    scenario: &Scenario,
    namespace: &Namespace,
) -> Result<(), DaemonError> {
    let chain = scenario.chain::<N>()?;
    let controller = Controller::new(chain.clone(), crate::scenario::settings(scenario, &chain)?);
    if cfg.check_config {
        info!(scenario = %cfg.scenario.display(), "configuration is valid");
        return Ok(());
    }
    let stop = &rt::signal::stop_flag().map_err(DaemonError::Signals)?;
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
    // Goals: the status thread opens its port first, the control thread the requests' (a
    // failure stops the start).
    let done = Arc::new(AtomicBool::new(false));
    let (status_sender, status_thread) =
        goals::statuses::spawn(cfg.names, namespace.clone(), statuses, Arc::clone(&done))?;
    let goals = (
        crate::goal::Executor::new(
            crate::scenario::goal_settings(scenario),
            crate::scenario::idle(scenario),
        ),
        goals::desk::Context::of_scenario(
            scenario,
            &chain,
            cfg.names,
            namespace.clone(),
            status_sender,
        ),
        applied,
    );
    let (thread_cfg, control_hz, names) = (
        cfg.clone(),
        scenario.control.rate_hz,
        scenario.chain.joint_names.clone(),
    );
    let thread_stop = Arc::clone(stop);
    let namespace = namespace.clone();
    let contact_policy = contact::ContactPolicy::from_config(&scenario.control.contact);
    let report = std::thread::Builder::new()
        .name("rac-control".into())
        .spawn(move || {
            control_thread(
                &thread_cfg,
                &namespace,
                controller,
                &names,
                control_hz,
                (recording, goals, contact_policy),
                &thread_stop,
            )
        })
        .map_err(|_| DaemonError::Thread)?
        .join()
        .map_err(|_| DaemonError::Thread);
    done.store(true, std::sync::atomic::Ordering::Release);
    match status_thread.join() {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => warn!("the goal status thread failed: {e}"),
        Err(_) => warn!("the goal status thread panicked"),
    }
    let mut report = report??;
    drop(report.recording.take());
    let recorded = writer.map(record::RecordWriter::finish);
    // A run that saturated on most ticks or ended far from its goal says so, and fails
    // where the scenario asks (`[control.limits]`, `max_*`).
    let findings = crate::scenario::judge(&scenario.control.limits, &report.tracking);
    let joints = &scenario.chain.joint_names;
    report.log(cfg, joints, recorded.as_ref(), &findings);
    if let Some(Err(e)) = recorded {
        return Err(e.into());
    }
    match (report.stop, report.staleness) {
        (stop @ Stop::Fault(Fault::StaleState { .. }), Some(why)) => {
            Err(DaemonError::Stale { stop, why })
        }
        (Stop::Fault(fault), _) => Err(DaemonError::Faulted {
            fault,
            joints: joints.clone(),
        }),
        (stop, _)
            if stop.exit_status() == ExitStatus::Clean && findings.iter().any(|f| f.fails) =>
        {
            Err(DaemonError::RunLimits {
                file: cfg.scenario.clone(),
                findings: findings
                    .iter()
                    .filter(|f| f.fails)
                    .map(ToString::to_string)
                    .collect(),
            })
        }
        (stop, _) if stop.exit_status() == ExitStatus::Clean => Ok(()),
        (stop, _) => Err(DaemonError::Stopped(stop)),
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
    /// Why the state of a stale-state fault was stale.
    staleness: Option<Staleness>,
    timing: Timing,
    counters: Counters,
    freshness: Freshness,
    rate_hz: f64,
    uptime_s: f64,
    tracking: crate::metrics::TrackingSummary,
    /// Per [`Metric::ALL`].
    latency: [Percentiles; 4],
    /// The plant's contact reports as the loop counted them.
    contact: contact::ContactWatch,
    recording: Option<Recording>,
    /// What the goal desk counted (`None`: its ports failed).
    goals: Option<goals::desk::GoalSummary>,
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
    /// Logs how the run ended (a fault's joint by its name in `joints`; what it exceeded of
    /// `[control.limits]`) and, with
    /// `--summary-json`, prints the summary.
    fn log(
        &self,
        cfg: &DaemonConfig,
        joints: &[String],
        recorded: Option<&Result<RecordSummary, RecordError>>,
        findings: &[crate::scenario::Finding],
    ) {
        let Counters {
            ticks,
            overruns,
            host_stalls,
            ..
        } = self.counters;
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
                    overruns,
                    late,
                    reused,
                    skipped,
                    host_stalls,
                    "stopped by signal; safe stop sent"
                )
            }
            Stop::Duration if self.timing == Timing::Lockstep => info!(ticks, "duration reached"),
            Stop::Duration => {
                info!(
                    ticks,
                    overruns, late, reused, skipped, host_stalls, "duration reached; hold sent"
                )
            }
            Stop::Fault(f) => error!(
                ticks,
                host_stalls,
                "control fault: {}; safe stop sent",
                f.named(joints)
            ),
            other => error!(ticks, host_stalls, "{other}"),
        }
        let contact = &self.contact;
        if contact.over_ticks > 0 && contact.policy().action == ContactAction::Warn {
            warn!(
                scenario = %cfg.scenario.display(),
                ticks = contact.over_ticks,
                max_force_n = contact.max_force_n,
                "the plant reported a contact force above control.contact.max_force = {} N on {} ticks (largest {:.1} N)",
                contact.policy().max_force.unwrap_or(f64::INFINITY),
                contact.over_ticks,
                contact.max_force_n
            );
        } else if contact.ticks > 0 {
            info!(
                ticks = contact.ticks,
                max_force_n = contact.max_force_n,
                "the plant reported contact on {} of {ticks} ticks (largest force {:.1} N)",
                contact.ticks,
                contact.max_force_n
            );
        }
        for f in findings {
            warn!(scenario = %cfg.scenario.display(), key = f.key, value = f.value, limit = f.limit, "{f}");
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
            let c = &self.counters;
            let summary = serde_json::json!({
                "ticks": c.ticks, "overruns": c.overruns, "faults": c.faults,
                "host_stalls": c.host_stalls,
                "late_states": self.freshness.late, "reused_states": self.freshness.reused,
                "skipped_states": self.freshness.skipped, "held_states": self.freshness.held,
                "rate_hz": self.rate_hz, "uptime_s": self.uptime_s,
                "stop": format!("{:?}", self.stop),
                "tracking": self.tracking,
                "findings": findings.iter().map(|f| serde_json::json!({
                    "key": f.key, "value": f.value, "limit": f.limit, "fails": f.fails,
                    "message": f.to_string(),
                })).collect::<Vec<_>>(),
                "wake_latency_us": wake, "compute_us": compute,
                "state_age_us": age, "state_to_torque_us": to_torque,
                "goals": self.goals,
                "contact": {
                    "ticks": contact.ticks, "max_force_n": contact.max_force_n,
                    "over_max_force_ticks": contact.over_ticks,
                },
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
    (recording, (executor, desk, applied), contact_policy): (
        Option<Recording>,
        (
            crate::goal::Executor,
            goals::desk::Context<N>,
            Option<record::GoalRecording>,
        ),
        contact::ContactPolicy,
    ),
    stop: &AtomicBool,
) -> Result<Report, DaemonError> {
    let _rt = rt::thread::apply_or_warn(&cfg.rt, cfg.require_rt)?;
    let ports = ControllerPorts::open(&cfg.names, namespace)?;
    let mut goals =
        goals::hook::GoalLoop::open(executor, &controller.settings().trajectory, desk, applied)?;
    let prefix = cfg.names.prefix();
    info!(prefix, "waiting for the plant's robot description");
    let wait = Duration::from_secs_f64(cfg.plant_timeout);
    let description = match handshake::wait_for_plant_while(&ports, wait, stop, || goals.idle()) {
        Ok(d) => d,
        Err(Wait::Stopped) => return Err(DaemonError::Stopped(Stop::Signal)),
        Err(Wait::TimedOut) => {
            return Err(DaemonError::NoPlant {
                prefix: prefix.to_owned(),
                seconds: cfg.plant_timeout,
                root: namespace.root().to_owned(),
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
    let mut control = Loop::new(cfg, &ports, controller, period, &description, recording)
        .with_goals(goals)
        .with_contact(contact_policy);
    info!(
        law,
        rate_hz = 1.0 / period,
        timing = ?cfg.timing,
        spin_us = cfg.spin.as_micros(),
        joints = N,
        "plant accepted, control running"
    );

    let reason = control.run(stop);
    let reason = control.check_plant_lost(reason);
    control.finish_goals(&reason);
    control.note(EventKind::Stop, format_args!("{reason}"));
    // A lockstep plant steps on the answer to its last state; a final command now would
    // overwrite that answer (the torque topic keeps only the newest sample).
    let lockstep_done = reason == Stop::Duration && cfg.timing == Timing::Lockstep;
    let mode: Mode = reason.final_mode();
    let uptime_s = control.uptime();
    let goals = control
        .goal_summary()
        .and_then(|(summary, error)| match error {
            None => Some(summary),
            Some(e) => {
                warn!("the goal desk stopped serving: {e}");
                None
            }
        });
    if lockstep_done {
        // No final command, but the last telemetry and histogram snapshot still go out:
        // telemetry is published by the wall clock, so without this the ticks since the
        // last publish (most of a fast lockstep run's) never reach the monitors.
        if let Err(e) = control.publish_telemetry(time::Instant::now(), None) {
            warn!("could not publish the final telemetry: {e}");
        }
    } else {
        if let Err(e) = control.send_final(mode) {
            warn!("could not send the final {mode:?} command: {e}");
        }
        // A plant gone or replaced cannot show that it received the command.
        let plant_there = !matches!(reason, Stop::PlantLost(_) | Stop::PlantRestarted { .. });
        if plant_there && let Err(e) = control.await_delivery() {
            warn!("could not wait for the plant after the final command: {e}");
        }
    }
    let counters = control.counters();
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
        staleness: control.staleness(),
        timing: cfg.timing,
        counters,
        freshness,
        rate_hz: 1.0 / period,
        uptime_s,
        tracking: control.tracking.summary(),
        latency: Metric::ALL.map(percentiles),
        contact: control.contact,
        stop: reason,
        recording: control.recording.take(),
        goals,
    })
}
