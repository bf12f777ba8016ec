//! The closed loop in one process, no IPC: the plant's simulated arm and the controller's
//! pure step, at the scenario's control rate with zero-order-hold torques. Each tick k at
//! t = k·T: the sensor samples the arm, the controller steps, the arm moves for T.

use controller::fault::Fault;
use controller::law::{TipMotion, Tracking};
use controller::metrics::{TickFigures, TrackingStats, TrackingSummary, beyond_limits};
use controller::step::Controller;
use model::Limits;
use plant::sim::SimulatedArm;
use plant::sim::integrator::SimError;
use record::{Columns, Header, Row};
use scenario::{ConfigError, Scenario};

/// The time series of one run: one row per control tick, of the TRUE state and tip (the
/// sensor's noise and delay affect only what the controller sees).
#[derive(Clone, Debug)]
pub struct RunLog {
    /// Joint names, base → tip.
    pub joints: Vec<String>,
    /// Their limits (from the URDF), base → tip.
    pub limits: Vec<Limits>,
    /// Control period [s].
    pub period: f64,
    /// One row per control tick.
    pub rows: Vec<Row>,
    /// The fault that ended the run early, with its time [s].
    pub fault: Option<(f64, Fault)>,
}

impl RunLog {
    /// The time series' header (every column).
    #[must_use]
    pub fn header(&self) -> Header {
        Header::new(self.joints.clone(), Columns::Tracking)
    }

    /// Table 1's figures over t ∈ (from, to] [s].
    #[must_use]
    pub fn summary(&self, window: (f64, f64)) -> TrackingSummary {
        summarize(&self.rows, self.joints.len(), Some(&self.limits), window)
    }
}

/// Table 1's figures of recorded rows of `joints` joints over t ∈ (from, to] [s] (the same
/// accumulator as the live daemon's); the limit counts need the `limits`.
#[must_use]
pub fn summarize(
    rows: &[Row],
    joints: usize,
    limits: Option<&[Limits]>,
    window: (f64, f64),
) -> TrackingSummary {
    let mut stats = TrackingStats::new(window.0, window.1);
    for r in rows {
        stats.add(&tick_figures(r, joints, limits));
    }
    stats.summary()
}

/// One row's contribution to Table 1's figures (`joints` joints; the limit counts need
/// the `limits`).
#[must_use]
pub fn tick_figures(r: &Row, joints: usize, limits: Option<&[Limits]>) -> TickFigures {
    let (beyond_position_limit, beyond_velocity_limit) = limits.map_or((false, false), |l| {
        beyond_limits(l, &r.q[..joints], &r.qd[..joints])
    });
    TickFigures {
        t: r.t,
        position_error: r.position_error(),
        orientation_error: r.orientation_error(),
        max_abs_torque: r.tau[..joints].iter().fold(0.0, |m, t| t.abs().max(m)),
        saturated: r.saturated != 0,
        beyond_position_limit,
        beyond_velocity_limit,
    }
}

/// A run's Table 1 figures without its time series (what a sweep keeps of a run).
#[derive(Clone, Copy, Debug)]
pub struct RunFigures {
    /// Table 1's figures over the window.
    pub summary: TrackingSummary,
    /// Largest |τᵢ| commanded inside the window [N·m or N] (the summary's peak covers the
    /// whole run, start-up transient included).
    pub window_max_torque_nm: f64,
    /// The fault that ended the run early, with its time [s].
    pub fault: Option<(f64, Fault)>,
}

/// A run that could not be set up or simulated.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario does not work.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The simulation failed.
    #[error("simulation failed at t = {t} s: {source}")]
    Sim {
        /// When.
        t: f64,
        /// Why.
        source: SimError,
    },
    /// The run has more ticks than an in-process run keeps in memory.
    #[error(
        "{file}: run.duration × control.rate_hz gives {ticks} ticks; an in-process run keeps every row in memory and takes at most {MAX_IN_PROCESS_TICKS} (shorten run.duration, or run the daemon, which streams its record)"
    )]
    TooLong {
        /// The scenario file.
        file: std::path::PathBuf,
        /// Ticks asked for.
        ticks: usize,
    },
    /// The chain's joint count is out of range.
    #[error("{dof} joints: only 1 to {} are supported", protocol::MAX_JOINTS)]
    Dof {
        /// Joints found.
        dof: usize,
    },
}

/// Most ticks an in-process run takes: its log (about 0.5 kB a row) stays within 1 GB.
pub const MAX_IN_PROCESS_TICKS: usize = 2_000_000;

/// Runs a scenario to its end, or to its first fault.
///
/// # Errors
/// [`RunError`].
pub fn run(s: &Scenario) -> Result<RunLog, RunError> {
    let dof = s.chain.dof();
    model::with_dof!(dof, run_n(s), otherwise Err(RunError::Dof { dof }))
}

/// Runs a scenario to its end, or to its first fault, keeping only Table 1's figures over
/// t ∈ (from, to] [s]: nothing is allocated per tick and nothing grows with the duration.
///
/// # Errors
/// [`RunError`]; a failed simulation is an error, a control fault is in the figures.
pub fn run_figures(s: &Scenario, window: (f64, f64)) -> Result<RunFigures, RunError> {
    let dof = s.chain.dof();
    model::with_dof!(dof, figures_n(s, window), otherwise Err(RunError::Dof { dof }))
}

/// The controller and the arm of a scenario, at its initial state.
fn parts<const N: usize>(
    s: &Scenario,
) -> Result<(Controller<N>, SimulatedArm<N>, Vec<Limits>), RunError> {
    let chain = s.chain::<N>()?;
    let settings = controller::scenario::settings(s, &chain)?;
    let arm = SimulatedArm::<N>::from_scenario(s)?;
    let limits = chain.limits().to_vec();
    Ok((Controller::new(chain, settings), arm, limits))
}

/// Control ticks of a run, within [`MAX_IN_PROCESS_TICKS`].
fn ticks(s: &Scenario) -> Result<usize, RunError> {
    let ticks = (s.duration() / s.control_period()).round() as usize + 1;
    if ticks > MAX_IN_PROCESS_TICKS {
        return Err(RunError::TooLong {
            file: s.file.clone(),
            ticks,
        });
    }
    Ok(ticks)
}

fn run_n<const N: usize>(s: &Scenario) -> Result<RunLog, RunError> {
    let (mut controller, mut arm, limits) = parts::<N>(s)?;
    let period = s.control_period();
    let ticks = ticks(s)?;
    let mut log = RunLog {
        joints: s.chain.joint_names.clone(),
        limits,
        period,
        rows: Vec::with_capacity(ticks),
        fault: None,
    };
    closed_loop(&mut controller, &mut arm, period, ticks, &mut log)?;
    Ok(log)
}

fn figures_n<const N: usize>(s: &Scenario, window: (f64, f64)) -> Result<RunFigures, RunError> {
    let (mut controller, mut arm, limits) = parts::<N>(s)?;
    let period = s.control_period();
    let mut stats = TrackingStats::new(window.0, window.1);
    let mut window_max_torque_nm = 0.0_f64;
    let fault = drive(&mut controller, &mut arm, period, ticks(s)?, |row| {
        let f = tick_figures(row, N, Some(&limits));
        if row.t > window.0 && row.t <= window.1 {
            window_max_torque_nm = window_max_torque_nm.max(f.max_abs_torque);
        }
        stats.add(&f);
    })?;
    Ok(RunFigures {
        summary: stats.summary(),
        window_max_torque_nm,
        fault,
    })
}

/// The loop itself, allocation-free given a log with capacity for `ticks` rows.
///
/// # Errors
/// [`RunError::Sim`] if the simulation fails.
pub fn closed_loop<const N: usize>(
    controller: &mut Controller<N>,
    arm: &mut SimulatedArm<N>,
    period: f64,
    ticks: usize,
    log: &mut RunLog,
) -> Result<(), RunError> {
    log.fault = drive(controller, arm, period, ticks, |row| log.rows.push(*row))?;
    Ok(())
}

/// `ticks` control ticks of period `period` [s], each tick's row (the true state and tip
/// against the command's reference) handed to `on_tick`; returns the control fault that
/// ended the run early, if any. Allocates nothing itself.
///
/// # Errors
/// [`RunError::Sim`] if the simulation fails.
pub fn drive<const N: usize>(
    controller: &mut Controller<N>,
    arm: &mut SimulatedArm<N>,
    period: f64,
    ticks: usize,
    mut on_tick: impl FnMut(&Row),
) -> Result<Option<(f64, Fault)>, RunError> {
    for k in 0..ticks {
        let t = k as f64 * period;
        let measured = arm.measure();
        let command = match controller.step(&measured, t) {
            Ok(c) => c,
            Err(f) => return Ok(Some((t, f))),
        };
        let truth = *arm.truth();
        let kin = controller.chain().kinematics(&truth.q);
        let tip = TipMotion {
            pose: kin.pose(),
            twist: kin.twist(&truth.qd),
        };
        // Recorded as the true tip and state, against the command's reference.
        let seen = controller::step::Command {
            pose: tip.pose,
            tracking: Tracking::new(&command.reference, &tip),
            ..command
        };
        on_tick(&seen.to_row(t, 0, &truth));
        arm.advance(&command.tau, period)
            .map_err(|source| RunError::Sim { t, source })?;
    }
    Ok(None)
}
