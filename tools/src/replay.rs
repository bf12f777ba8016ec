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
    /// Where and why reading stopped, if the file is cut off or damaged and the replay was
    /// told to use the whole ticks before that (`--allow-truncated`).
    pub truncated: Option<Stopped>,
    /// Rows missing: gaps in the recorded time longer than one control period (ticks the
    /// loop skipped, or rows the recorder dropped), as rows at the control rate.
    pub missing_rows: u64,
}

/// Where and why a recording stops being readable.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Stopped {
    /// The byte offset of what is wrong.
    pub offset: u64,
    /// What is wrong.
    pub what: String,
    /// True if the file is cut off (ends early), false if it holds damaged bytes.
    pub cut: bool,
}

impl From<record::Damage> for Stopped {
    fn from(d: record::Damage) -> Self {
        Self {
            offset: d.offset,
            what: d.what,
            cut: d.cut,
        }
    }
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
/// A file cut off or damaged is refused, unless `allow_truncated`: then the whole ticks
/// before the damage are replayed and [`ReplayReport::truncated`] says where and why
/// reading stopped.
///
/// # Errors
/// [`ReplayError`].
pub fn replay(
    file: &Path,
    scenario: Option<&Path>,
    allow_truncated: bool,
) -> Result<ReplayReport, ReplayError> {
    let refuse = |reason: String| ReplayError::Refused {
        file: file.to_owned(),
        reason,
    };
    let recorded = if allow_truncated {
        mcap::read_prefix(file)?
    } else {
        mcap::read(file)?
    };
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
    let first_difference = model::with_dof!(joints, compare(&loaded, &recorded.rows), otherwise {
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
        truncated: recorded.truncated.clone().map(Stopped::from),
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

/// Rows missing between recorded times at the control rate the metadata gives (0 without
/// a finite, positive rate; each gap counted up to `u64::MAX` in all, as the rows' times
/// and the rate come from the file).
fn missing_rows(recorded: &Recorded) -> u64 {
    let rate: f64 = recorded
        .header
        .metadata
        .get("control_rate_hz")
        .and_then(|r| r.parse().ok())
        .unwrap_or(0.0);
    if !(rate.is_finite() && rate > 0.0) {
        return 0;
    }
    recorded
        .rows
        .windows(2)
        .map(|w| (((w[1].t - w[0].t) * rate).round() as u64).saturating_sub(1))
        .fold(0, u64::saturating_add)
}

/// Steps a fresh controller on every row; the first difference.
fn compare<const N: usize>(
    scenario: &Scenario,
    rows: &[Row],
) -> Result<Option<Difference>, ConfigError> {
    let chain = scenario.chain::<N>()?;
    let names = scenario.chain.joint_names.clone();
    let mut controller = Controller::new(
        chain.clone(),
        controller::scenario::settings(scenario, &chain)?,
    );
    for (tick, r) in rows.iter().enumerate() {
        let state = ArmState {
            q: SVector::<f64, N>::from_column_slice(&r.q[..N]),
            qd: SVector::<f64, N>::from_column_slice(&r.qd[..N]),
        };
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
