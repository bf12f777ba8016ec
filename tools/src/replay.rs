//! Replay of a controller's recording (`rac replay`): the recorded joint states and times
//! fed, open loop, to a fresh [`Controller::step`] of the recording's scenario, and its
//! torques compared with the recorded ones bit for bit. The step is pure (state and time
//! in, command out), so any recording replays exactly, lockstep or real time, simulated
//! plant or hardware bridge; a difference means the code, the scenario or the robot is
//! not the one of the run.

use controller::step::Controller;
use model::ArmState;
use nalgebra::SVector;
use record::mcap::{self, Recorded};
use record::{Columns, RecordError, Row};
use scenario::{ConfigError, Scenario};
use std::path::{Path, PathBuf};

/// The first tick where the replay and the recording part.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Difference {
    /// Row index (0: the first recorded tick).
    pub tick: usize,
    /// Its time [s].
    pub t: f64,
    /// What differs: `tau[<joint>]`, `saturated`, or `fault` (the replayed step faulted).
    pub what: String,
    /// The recorded value (`tau` [N·m or N]; the saturation bits).
    pub recorded: f64,
    /// The replayed value, likewise (NaN for a fault).
    pub replayed: f64,
    /// The replayed step's fault, if it faulted.
    pub fault: Option<String>,
}

/// What a replay found.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ReplayReport {
    /// The recording.
    pub file: PathBuf,
    /// The scenario replayed.
    pub scenario: PathBuf,
    /// The law of the recording.
    pub law: String,
    /// Ticks replayed (all of them when no difference).
    pub ticks: usize,
    /// `None`: every torque equal bit for bit.
    pub first_difference: Option<Difference>,
    /// Why the file ends early, if it was cut off (the replay covers what it holds).
    pub truncated: Option<String>,
    /// Gaps in the recorded time (dropped rows), as the number of rows missing.
    pub missing_rows: u64,
}

/// A recording that cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file cannot be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The scenario cannot be loaded.
    #[error(transparent)]
    Scenario(#[from] ConfigError),
    /// The recording is not one that can be replayed, or its scenario is not the run's.
    #[error("{file}: {reason}")]
    Refused {
        /// The recording.
        file: PathBuf,
        /// Why.
        reason: String,
    },
}

/// Replays `file` (MCAP, a controller's) against `scenario`, by default the one the
/// recording names in its metadata, which must then still be the scenario and URDF it
/// attached (a scenario given explicitly is taken as it is: to compare with other gains).
///
/// # Errors
/// [`ReplayError`].
pub fn replay(file: &Path, scenario: Option<&Path>) -> Result<ReplayReport, ReplayError> {
    let refuse = |reason: String| ReplayError::Refused {
        file: file.to_owned(),
        reason,
    };
    let recorded = mcap::read(file)?;
    if recorded.header.columns != Columns::Tracking {
        return Err(refuse(
            "a plant's recording (applied torques): replay needs a controller's".into(),
        ));
    }
    let meta = &recorded.header.metadata;
    let path =
        match scenario {
            Some(p) => p.to_owned(),
            None => PathBuf::from(meta.get("scenario").ok_or_else(|| {
                refuse("no `scenario` in the rac metadata: pass --scenario".into())
            })?),
        };
    let loaded = Scenario::load(&path)?;
    if scenario.is_none() {
        check_attachment(&recorded, "scenario.toml", &path).map_err(&refuse)?;
        let urdf = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&loaded.robot.urdf);
        check_attachment(&recorded, "robot.urdf", &urdf).map_err(&refuse)?;
    }
    if loaded.chain.joint_names != recorded.header.joints {
        return Err(refuse(format!(
            "the recording's joints {:?} are not the scenario's {:?}",
            recorded.header.joints, loaded.chain.joint_names
        )));
    }
    let joints = loaded.chain.dof();
    let first_difference = model::with_dof!(joints, compare(&loaded, &recorded.rows, &recorded.goals), otherwise {
        return Err(refuse(format!("{joints} joints: a chain has 1 to 12")))
    })?;
    Ok(ReplayReport {
        file: file.to_owned(),
        scenario: path,
        law: meta.get("law").cloned().unwrap_or_default(),
        ticks: first_difference
            .as_ref()
            .map_or(recorded.rows.len(), |d| d.tick),
        first_difference,
        truncated: recorded.truncated.clone(),
        missing_rows: missing_rows(&recorded),
    })
}

/// An error if the recording attached `name` and `file` now holds something else.
fn check_attachment(recorded: &Recorded, name: &str, file: &Path) -> Result<(), String> {
    let Some(a) = recorded.header.attachments.iter().find(|a| a.name == name) else {
        return Ok(());
    };
    match std::fs::read(file) {
        Ok(now) if now == a.data => Ok(()),
        Ok(_) => Err(format!(
            "{} is not the {name} the run used (it changed since): pass --scenario with the run's",
            file.display()
        )),
        Err(e) => Err(format!("{}: {e}", file.display())),
    }
}

/// Rows missing between recorded times at the control rate the metadata gives.
fn missing_rows(recorded: &Recorded) -> u64 {
    let rate: f64 = recorded
        .header
        .metadata
        .get("control_rate_hz")
        .and_then(|r| r.parse().ok())
        .unwrap_or(0.0);
    if rate <= 0.0 {
        return 0;
    }
    recorded
        .rows
        .windows(2)
        .map(|w| (((w[1].t - w[0].t) * rate).round() as u64).saturating_sub(1))
        .sum()
}

/// Steps a fresh controller on every row, applying the recorded goals at the ticks the
/// loop applied them, as the daemon's goal hook does (an idle trajectory started at the
/// first row's tip pose; the tick's goals in order, then the executor's time-driven
/// events; `controller::daemon::goals::hook`); the first difference.
fn compare<const N: usize>(
    scenario: &Scenario,
    rows: &[Row],
    goals: &[record::Applied],
) -> Result<Option<Difference>, ConfigError> {
    let chain = scenario.chain::<N>()?;
    let names = scenario.chain.joint_names.clone();
    let mut controller = Controller::new(
        chain.clone(),
        controller::scenario::settings(scenario, &chain)?,
    );
    let mut executor = controller::goal::Executor::new(
        controller::scenario::goal_settings(scenario),
        controller::scenario::idle(scenario),
    );
    let mut goals = goals.iter().enumerate().peekable();
    let mut ignore = |_: controller::goal::Report| {};
    for (tick, r) in rows.iter().enumerate() {
        let state = ArmState {
            q: SVector::<f64, N>::from_column_slice(&r.q[..N]),
            qd: SVector::<f64, N>::from_column_slice(&r.qd[..N]),
        };
        if tick == 0 {
            let tip = controller.chain().forward_kinematics(&state.q);
            executor.start(controller.trajectory_mut(), r.t, &tip);
        }
        while let Some((i, g)) = goals.next_if(|(_, g)| g.t <= r.t) {
            let op = controller::goal::Op {
                order: i as u64 + 1,
                request: g.request,
            };
            executor.apply(controller.trajectory_mut(), r.t, &op, &mut ignore);
        }
        executor.advance(controller.trajectory_mut(), r.t, &mut ignore);
        let diff = |what: String, recorded: f64, replayed: f64, fault: Option<String>| {
            Some(Difference {
                tick,
                t: r.t,
                what,
                recorded,
                replayed,
                fault,
            })
        };
        match controller.step(&state, r.t) {
            Err(f) => {
                return Ok(diff(
                    "fault".into(),
                    f64::NAN,
                    f64::NAN,
                    Some(f.to_string()),
                ));
            }
            Ok(c) => {
                for (i, name) in names.iter().enumerate() {
                    if c.tau[i].to_bits() != r.tau[i].to_bits() {
                        return Ok(diff(format!("tau[{name}]"), r.tau[i], c.tau[i], None));
                    }
                }
                if c.saturated != r.saturated {
                    let (a, b) = (f64::from(r.saturated), f64::from(c.saturated));
                    return Ok(diff("saturated".into(), a, b, None));
                }
            }
        }
    }
    Ok(None)
}
