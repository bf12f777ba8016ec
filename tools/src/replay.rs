//! Replay of a controller's recording (`rac replay`): the recorded joint states and times
//! fed, open loop, to a fresh [`Controller::step`] of the recording's scenario, and its
//! torques compared with the recorded ones bit for bit. The step is pure (state and time
//! in, command out), so any recording replays exactly, lockstep or real time, simulated
//! plant or hardware bridge; a difference means the code, the scenario or the robot is
//! not the one of the run.

use controller::step::Controller;
use model::ArmState;
use nalgebra::SVector;
use record::mcap::{self, Counters, Recorded};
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
    /// Gaps in the recorded time, as the number of rows missing: the sum of the three
    /// below.
    pub missing_rows: u64,
    /// Of the missing rows: control periods the controller skipped after overruns (a tick
    /// that ran past the next deadline skips that period; its telemetry counts them as
    /// overruns, controller-clocked timing only).
    pub skipped_periods: u64,
    /// Of the missing rows: rows the recorder dropped (its queue was full): the ticks the
    /// controller's telemetry counts, less its faulted ticks, less the rows recorded.
    pub dropped_rows: u64,
    /// Of the missing rows: those the recording's telemetry does not account for (it ends
    /// before the rows, or there is none).
    pub unexplained_rows: u64,
    /// The controller's counters in the recording's last telemetry sample, if any.
    pub telemetry: Option<Counters>,
}

/// Where the missing rows of a recording went.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Gaps {
    /// Rows missing between recorded times.
    pub missing: u64,
    /// Of those, periods the controller skipped.
    pub skipped: u64,
    /// Of those, rows the recorder dropped.
    pub dropped: u64,
    /// Of those, neither as far as the telemetry tells.
    pub unexplained: u64,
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
    let first_difference = model::with_dof!(joints, compare(&loaded, &recorded.rows, &recorded.goals), otherwise {
        return Err(refuse(format!("{joints} joints: a chain has 1 to 12")))
    })?;
    let rate: f64 = meta
        .get("control_rate_hz")
        .and_then(|r| r.parse().ok())
        .unwrap_or(0.0);
    let telemetry = recorded.last_telemetry;
    let gaps = gaps(
        &recorded.rows,
        rate,
        meta.get("timing").is_some_and(|t| t == "controller"),
        telemetry,
    );
    Ok(ReplayReport {
        file: file.to_owned(),
        scenario: path,
        law: meta.get("law").cloned().unwrap_or_default(),
        ticks: first_difference
            .as_ref()
            .map_or(recorded.rows.len(), |d| d.tick),
        first_difference,
        truncated: recorded.truncated.clone().map(Stopped::from),
        missing_rows: gaps.missing,
        skipped_periods: gaps.skipped,
        dropped_rows: gaps.dropped,
        unexplained_rows: gaps.unexplained,
        telemetry,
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

/// Where the rows missing between recorded times (at `rate_hz`) went, from the
/// controller's own counters in its last telemetry sample: the periods it skipped
/// (overruns, in `controller_clocked` timing only), then the rows the recorder dropped
/// (ticks, less faulted ticks, less the rows recorded up to the sample), the rest
/// unexplained.
#[must_use]
pub fn gaps(rows: &[Row], rate_hz: f64, controller_clocked: bool, last: Option<Counters>) -> Gaps {
    if rate_hz <= 0.0 {
        return Gaps::default();
    }
    let missing: u64 = rows
        .windows(2)
        .map(|w| (((w[1].t - w[0].t) * rate_hz).round() as u64).saturating_sub(1))
        .fold(0, u64::saturating_add);
    let Some(c) = last else {
        return Gaps {
            missing,
            unexplained: missing,
            ..Gaps::default()
        };
    };
    let half_period = 0.5 / rate_hz;
    let recorded = rows.iter().filter(|r| r.t <= c.t + half_period).count() as u64;
    let skipped = if controller_clocked { c.overruns } else { 0 }.min(missing);
    let dropped = c
        .ticks
        .saturating_sub(c.faults)
        .saturating_sub(recorded)
        .min(missing - skipped);
    Gaps {
        missing,
        skipped,
        dropped,
        unexplained: missing - skipped - dropped,
    }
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
                // As the goal hook does: the goal tolerance is checked on this error.
                executor.observe(c.tracking.position_norm(), c.tracking.orientation_angle());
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::run;
    use protocol::controller_to_monitor::Telemetry;
    use record::{self, Header};
    use scenario::Scenario;

    const SCENARIO: &str = "../configs/scenarios/paper.toml";

    fn row(t: f64) -> Row {
        Row { t, ..Row::ZERO }
    }

    fn counters(ticks: u64, overruns: u64, faults: u64) -> Option<Counters> {
        Some(Counters {
            t: 1.0,
            ticks,
            overruns,
            faults,
            ..Counters::default()
        })
    }

    /// 201 ticks over 1 s at 200 Hz, 3 rows missing: what the counters say they are.
    #[test]
    fn gaps_tell_skipped_periods_from_dropped_rows() {
        let rows: Vec<Row> = (0..=200)
            .filter(|k| ![50, 51, 120].contains(k))
            .map(|k| row(f64::from(k) * 0.005))
            .collect();
        // Two overruns skipped two periods; the ticks stepped (199) less the rows (198): one dropped.
        let g = gaps(&rows, 200.0, true, counters(199, 2, 0));
        assert_eq!(
            (g.missing, g.skipped, g.dropped, g.unexplained),
            (3, 2, 1, 0)
        );
        // Plant-clocked timing skips no period: an overrun there is a slow tick, not a gap.
        let g = gaps(&rows, 200.0, false, counters(201, 2, 0));
        assert_eq!(
            (g.missing, g.skipped, g.dropped, g.unexplained),
            (3, 0, 3, 0)
        );
        // No telemetry: nothing can be told.
        let g = gaps(&rows, 200.0, true, None);
        assert_eq!((g.missing, g.unexplained), (3, 3));
        // A faulted tick records no row and is not a drop.
        let g = gaps(&rows, 200.0, true, counters(200, 2, 1));
        assert_eq!((g.skipped, g.dropped), (2, 1));
    }

    /// A recording of the paper's run (the in-process loop's rows, written by the live
    /// recorder as the daemon writes them) with two skipped periods and one row the
    /// recorder lost, its telemetry counting as the daemon's does: the replay is exact
    /// and tells the three apart from the file alone.
    #[test]
    fn a_recording_with_skipped_periods_and_a_dropped_row_replays_and_says_which() {
        let scenario = Scenario::load(SCENARIO.as_ref()).unwrap();
        let log = run(&scenario).unwrap();
        let dir = std::env::temp_dir().join(format!("rac-replay-gaps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("gaps.mcap");
        let mut header = Header::new(log.joints.clone(), Columns::Tracking);
        for (k, v) in [
            ("law", "coupled"),
            ("timing", "controller"),
            ("control_rate_hz", "2e2"),
        ] {
            header.metadata.insert(k.into(), v.into());
        }
        let (mut recording, writer) = record::start(&file, header, 8192).unwrap();
        let (skipped, dropped) = ([1000, 1001], 3000);
        let mut telemetry = Telemetry::default();
        for (k, r) in log.rows.iter().enumerate() {
            if skipped.contains(&k) {
                telemetry.overruns += 1;
                continue;
            }
            telemetry.ticks += 1;
            if k != dropped {
                recording.push(r);
            }
            if k % 20 == 0 || k == log.rows.len() - 1 {
                telemetry.sequence += 1;
                recording.push_telemetry(&telemetry);
            }
        }
        writer.finish().unwrap();
        let report = replay(&file, Some(SCENARIO.as_ref()), false).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(report.first_difference, None, "{report:?}");
        assert_eq!(report.ticks, log.rows.len() - 3);
        assert_eq!(
            (
                report.missing_rows,
                report.skipped_periods,
                report.dropped_rows,
                report.unexplained_rows
            ),
            (3, 2, 1, 0)
        );
        let c = report.telemetry.unwrap();
        assert_eq!((c.ticks, c.overruns, c.faults), (4001 - 2, 2, 0));
    }
}
