//! The closed loop in one process, no IPC: the plant's simulated arm and the controller's
//! pure step, at the scenario's control rate with zero-order-hold torques. Each tick k at
//! t = k·T: the sensor samples the arm, the controller steps, the arm moves for T.

use controller::fault::Fault;
use controller::law::{TipMotion, Tracking};
use controller::model::{Limits, MAX_DOF};
use controller::scenario::{ConfigError, LoadedScenario};
use controller::step::Controller;
use controller::udq::{self, Pose};
use plant::arm::SimulatedArm;
use plant::sim::SimError;

/// One control tick of a run. Poses and errors are of the TRUE tip (the sensor's noise and
/// delay affect only what the controller sees). Joint arrays hold `n` valid entries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// Desired tip position [m] and orientation (w, x, y, z).
    pub desired: ([f64; 3], [f64; 4]),
    /// Actual tip position [m] and orientation (w, x, y, z).
    pub actual: ([f64; 3], [f64; 4]),
    /// Tracking error: position, orientation (rotation vector), velocity.
    pub tracking: Tracking,
    /// Joint positions [rad or m].
    pub q: [f64; MAX_DOF],
    /// Joint velocities [rad/s or m/s].
    pub qd: [f64; MAX_DOF],
    /// Commanded joint torques [N·m or N].
    pub tau: [f64; MAX_DOF],
    /// Bit i set when joint i's torque was saturated.
    pub saturated: u32,
}

/// The time series of one run.
#[derive(Clone, Debug)]
pub struct RunLog {
    /// Joint names, base → tip.
    pub joints: Vec<String>,
    /// Their limits (from the URDF), base → tip.
    pub limits: Vec<Limits>,
    /// Control period [s].
    pub period: f64,
    /// One sample per control tick.
    pub samples: Vec<Sample>,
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
    /// The chain's joint count is out of range.
    #[error("{dof} joints: only 1 to {MAX_DOF} are supported")]
    Dof {
        /// Joints found.
        dof: usize,
    },
}

fn pose_row(x: &Pose) -> ([f64; 3], [f64; 4]) {
    let x = udq::canonical(x);
    let (p, r) = (udq::position(&x), x.rotation());
    ([p.x, p.y, p.z], [r.w, r.i, r.j, r.k])
}

fn array<const N: usize>(v: &nalgebra::SVector<f64, N>) -> [f64; MAX_DOF] {
    let mut a = [0.0; MAX_DOF];
    a[..N].copy_from_slice(v.as_slice());
    a
}

/// Runs a scenario to its end, or to its first fault.
pub fn run(s: &LoadedScenario) -> Result<RunLog, RunError> {
    controller::with_dof!(s.chain.dof(), run_n(s), otherwise Err(RunError::Dof { dof: s.chain.dof() }))
}

fn run_n<const N: usize>(s: &LoadedScenario) -> Result<RunLog, RunError> {
    let chain = s.chain::<N>()?;
    let settings = s.settings(&chain)?;
    let mut arm = SimulatedArm::<N>::from_scenario(s)?;
    let mut controller = Controller::new(chain.clone(), settings);
    let period = s.control_period();
    let ticks = (s.duration() / period).round() as usize + 1;
    let mut log = RunLog {
        joints: s.chain.joint_names.clone(),
        limits: chain.limits().to_vec(),
        period,
        samples: Vec::with_capacity(ticks),
        fault: None,
    };
    closed_loop(&mut controller, &mut arm, period, ticks, &mut log)?;
    Ok(log)
}

/// The loop itself, allocation-free given a log with capacity for `ticks` samples.
pub fn closed_loop<const N: usize>(
    controller: &mut Controller<N>,
    arm: &mut SimulatedArm<N>,
    period: f64,
    ticks: usize,
    log: &mut RunLog,
) -> Result<(), RunError> {
    for k in 0..ticks {
        let t = k as f64 * period;
        let measured = arm.measure();
        let command = match controller.step(&measured, t) {
            Ok(c) => c,
            Err(f) => {
                log.fault = Some((t, f));
                return Ok(());
            }
        };
        let truth = *arm.truth();
        let kin = controller.chain().kinematics(&truth.q);
        let tip = TipMotion {
            pose: kin.pose,
            twist: kin.twist(&truth.qd),
        };
        log.samples.push(Sample {
            t,
            desired: pose_row(&command.reference.pose),
            actual: pose_row(&tip.pose),
            tracking: Tracking::new(&command.reference, &tip),
            q: array(&truth.q),
            qd: array(&truth.qd),
            tau: array(&command.tau),
            saturated: command.saturated,
        });
        arm.advance(&command.tau, period)
            .map_err(|source| RunError::Sim { t, source })?;
    }
    Ok(())
}
