//! One control step as a pure function of its inputs: measured joint state and time in,
//! joint torques out. No clock, no I/O, no logging, no allocation.

use crate::fault::{Fault, Stage};
use crate::law::{Law, TaskForm, TipMotion, Tracking};
use crate::torque::{self, DampedInverse, NullSpace, NullSpaceTask};
use crate::trajectory::{Reference, Trajectory};
use model::udq::{self, Pose};
use model::{ArmState, Chain};
use nalgebra::SVector;

/// What one step commands, with what it saw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<const N: usize> {
    /// Joint torques after saturation [N·m or N].
    pub tau: SVector<f64, N>,
    /// Bit i set when joint i's torque was clamped to its effort limit.
    pub saturated: u32,
    /// The desired motion at this step's time.
    pub reference: Reference,
    /// The measured tip pose.
    pub pose: Pose,
    /// Tracking errors (the same measure for both laws).
    pub tracking: Tracking,
}

/// Reflexes on the measured state; `None` switches one off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyLimits {
    /// Fault when |q̇ᵢ| exceeds this multiple of the joint's velocity limit.
    pub velocity_scale: Option<f64>,
    /// Fault when qᵢ is further than this [rad or m] outside its position limits.
    pub position_margin: Option<f64>,
}

/// Everything that shapes the step besides the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings<const N: usize> {
    /// The control law and its gains.
    pub law: Law,
    /// The desired tip motion.
    pub trajectory: Trajectory,
    /// μ of the damped least-squares inverse (the authors used 1e-3).
    pub damping: f64,
    /// Posture task in the null space of the tip task (redundant arms), if any.
    pub null_space: Option<NullSpaceTask<N>>,
    /// Reflexes on the measured state.
    pub limits: SafetyLimits,
}

/// The controller: a chain model and settings, with a latching fault.
#[derive(Clone, Debug)]
pub struct Controller<const N: usize> {
    chain: Chain<N>,
    settings: Settings<N>,
    fault: Option<Fault>,
}

impl<const N: usize> Controller<N> {
    /// A controller for `chain` with `settings`, not faulted.
    #[must_use]
    pub fn new(chain: Chain<N>, settings: Settings<N>) -> Self {
        Self {
            chain,
            settings,
            fault: None,
        }
    }

    /// The model the controller uses.
    #[must_use]
    pub fn chain(&self) -> &Chain<N> {
        &self.chain
    }

    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &Settings<N> {
        &self.settings
    }

    /// The desired tip motion, to change or replace while the controller runs (goals given
    /// at run time). The time base stays the run's: a later step's `t` is still counted
    /// from the start of the run, so a plan changed at t₀ must be valid for times from t₀
    /// on (change it at the time of the next step). A latched fault stays latched.
    /// Changing it allocates nothing.
    pub fn trajectory_mut(&mut self) -> &mut Trajectory {
        &mut self.settings.trajectory
    }

    /// The latched fault, if any.
    #[must_use]
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// Latches a fault found outside the step (stale state, lost plant).
    pub fn latch(&mut self, fault: Fault) {
        self.fault.get_or_insert(fault);
    }

    /// Clears the latched fault: the explicit request to resume.
    pub fn clear_fault(&mut self) {
        self.fault = None;
    }

    /// One control step at time `t` [s] since the start of the trajectory. Once a fault
    /// is latched every step returns it until [`Controller::clear_fault`].
    ///
    /// A pendulum (one hinge about y, a 1 kg rod with its centre of mass 0.5 m out) held
    /// where it is, at rest: no error, so the torque is the one that holds it against
    /// gravity, G = −m·g·l = −4.905 N·m. A NaN in the measured state faults the step,
    /// naming the joint, and the fault latches:
    ///
    /// ```
    /// # use model::chain::{Chain, Joint, JointKind, Limits};
    /// # use model::inertia::RigidBody;
    /// # use nalgebra::{Isometry3, Matrix3, Vector3};
    /// # let joint = Joint {
    /// #     kind: JointKind::Revolute,
    /// #     origin: Isometry3::identity(),
    /// #     axis: Vector3::y(),
    /// #     limits: Limits { lower: -3.0, upper: 3.0, velocity: 2.0, effort: 50.0 },
    /// #     damping: 0.0,
    /// #     friction: 0.0,
    /// # };
    /// # let rod = RigidBody {
    /// #     mass: 1.0,
    /// #     com: Vector3::new(0.5, 0.0, 0.0),
    /// #     inertia: Matrix3::from_diagonal_element(0.01),
    /// # };
    /// # let pendulum = Chain::new([joint], [rod], Isometry3::translation(1.0, 0.0, 0.0)).unwrap();
    /// # use controller::fault::Fault;
    /// # use controller::law::{Gains, Law};
    /// # use controller::step::{Controller, SafetyLimits, Settings};
    /// # use controller::trajectory::Trajectory;
    /// # use model::ArmState;
    /// # use nalgebra::SVector;
    /// let rest = ArmState { q: SVector::zeros(), qd: SVector::zeros() };
    /// let settings = Settings {
    ///     law: Law::Coupled(Gains::uniform(190.0, 6.0)),
    ///     trajectory: Trajectory::Hold(pendulum.forward_kinematics(&rest.q)),
    ///     damping: 1e-3,
    ///     null_space: None,
    ///     limits: SafetyLimits { velocity_scale: None, position_margin: None },
    /// };
    /// let mut controller = Controller::new(pendulum, settings);
    /// let command = controller.step(&rest, 0.0).unwrap();
    /// assert!((command.tau[0] - -4.905).abs() < 1e-9, "{}", command.tau);
    /// assert_eq!(command.saturated, 0);
    ///
    /// let broken = ArmState { q: SVector::from([f64::NAN]), ..rest };
    /// assert!(matches!(
    ///     controller.step(&broken, 0.005),
    ///     Err(Fault::NonFiniteState { joint: 0, .. })
    /// ));
    /// assert!(controller.step(&rest, 0.010).is_err(), "latched");
    /// controller.clear_fault();
    /// assert!(controller.step(&rest, 0.015).is_ok());
    /// ```
    pub fn step(&mut self, state: &ArmState<N>, t: f64) -> Result<Command<N>, Fault> {
        if let Some(f) = self.fault {
            return Err(f);
        }
        self.compute(state, t)
            .inspect_err(|f| self.fault = Some(*f))
    }

    fn compute(&self, state: &ArmState<N>, t: f64) -> Result<Command<N>, Fault> {
        self.check_state(state)?;
        let nonfinite = |stage| Fault::NonFinite { stage };
        let s = &self.settings;
        if !t.is_finite() {
            return Err(nonfinite(Stage::Reference));
        }
        let reference = s.trajectory.sample(t);
        if !(udq::is_finite(&reference.pose)
            && reference.twist.is_finite()
            && reference.accel.is_finite())
        {
            return Err(nonfinite(Stage::Reference));
        }

        let terms = self.chain.terms(&state.q, &state.qd);
        let tip = TipMotion {
            pose: terms.kinematics.pose(),
            twist: terms.twist,
        };
        if !(udq::is_finite(&tip.pose) && tip.twist.is_finite()) {
            return Err(nonfinite(Stage::Model));
        }
        let task = s.law.command(&reference, &tip);
        if !task.accel.is_finite() {
            return Err(nonfinite(Stage::Law));
        }
        let (jacobian, bias) = match task.form {
            TaskForm::Spatial => (terms.jacobian, terms.jdot_qd),
            TaskForm::Point => (
                terms.kinematics.point_jacobian(),
                terms.kinematics.point_jdot_qd(&state.qd),
            ),
        };
        let inverse = DampedInverse::new(&jacobian, s.damping).ok_or(nonfinite(Stage::Solve))?;
        let mut qdd = inverse.solve(&(task.accel - bias).to_vector());
        if let Some(posture) = &s.null_space {
            let projector = NullSpace::new(&jacobian).ok_or(nonfinite(Stage::Solve))?;
            qdd += projector.project(&posture.accel(&state.q, &state.qd));
        }
        if !qdd.iter().all(|x| x.is_finite()) {
            return Err(nonfinite(Stage::Solve));
        }
        let tau = terms.mass_matrix * qdd + terms.coriolis + terms.gravity;
        if !tau.iter().all(|x| x.is_finite()) {
            return Err(nonfinite(Stage::Torque));
        }
        let (tau, saturated) = torque::saturate(&tau, &self.chain.limits());
        Ok(Command {
            tau,
            saturated,
            reference,
            pose: tip.pose,
            tracking: Tracking::new(&reference, &tip),
        })
    }

    fn check_state(&self, state: &ArmState<N>) -> Result<(), Fault> {
        let limits = &self.settings.limits;
        for (i, j) in self.chain.joints().iter().enumerate() {
            let (q, qd) = (state.q[i], state.qd[i]);
            if !(q.is_finite() && qd.is_finite()) {
                return Err(Fault::NonFiniteState { joint: i, q, qd });
            }
            if let Some(scale) = limits.velocity_scale
                && j.limits.velocity > 0.0
                && qd.abs() > scale * j.limits.velocity
            {
                return Err(Fault::JointVelocityLimit {
                    joint: i,
                    qd,
                    limit: scale * j.limits.velocity,
                });
            }
            if let Some(margin) = limits.position_margin {
                let (lower, upper) = (j.limits.lower - margin, j.limits.upper + margin);
                if q < lower || q > upper {
                    return Err(Fault::JointPositionLimit {
                        joint: i,
                        q,
                        lower,
                        upper,
                    });
                }
            }
        }
        Ok(())
    }
}
