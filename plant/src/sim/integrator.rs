//! The simulated arm: articulated-body forward dynamics integrated with a fixed step,
//! joint torques held constant (zero-order hold) over each call to [`Simulator::advance`].

use crate::sim::aba::{ArticulatedBodies, Singular};
use model::ArmState;
use model::Chain;
use nalgebra::SVector;

/// How the state is stepped in time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Classical fourth-order Runge-Kutta: four ABA calls per step.
    Rk4,
    /// Semi-implicit (symplectic) Euler: one ABA call per step.
    SemiImplicitEuler,
}

/// Joint losses the plant applies and the controller's model may not know about:
/// τ_loss = −b·q̇ − f_c·tanh(q̇ / v_c).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLosses<const N: usize> {
    /// Viscous damping b [N·m·s/rad or N·s/m].
    pub damping: SVector<f64, N>,
    /// Coulomb friction f_c [N·m or N].
    pub coulomb: SVector<f64, N>,
    /// Velocity v_c below which Coulomb friction fades out smoothly [rad/s or m/s].
    pub coulomb_velocity: f64,
}

impl<const N: usize> JointLosses<N> {
    /// No losses.
    #[must_use]
    pub fn none() -> Self {
        Self {
            damping: SVector::zeros(),
            coulomb: SVector::zeros(),
            coulomb_velocity: 0.01,
        }
    }

    /// The damping and friction the URDF gives for each joint.
    #[must_use]
    pub fn from_urdf(chain: &Chain<N>) -> Self {
        Self {
            damping: SVector::from_fn(|i, _| chain.joints()[i].damping),
            coulomb: SVector::from_fn(|i, _| chain.joints()[i].friction),
            coulomb_velocity: 0.01,
        }
    }

    /// The loss torques at velocity q̇.
    #[must_use]
    pub fn torque(&self, qd: &SVector<f64, N>) -> SVector<f64, N> {
        SVector::from_fn(|i, _| {
            let coulomb = match self.coulomb[i] {
                0.0 => 0.0,
                f => f * libm::tanh(qd[i] / self.coulomb_velocity),
            };
            -self.damping[i] * qd[i] - coulomb
        })
    }

    /// Whether every loss is zero.
    #[must_use]
    pub fn is_none(&self) -> bool {
        self.damping
            .iter()
            .chain(self.coulomb.iter())
            .all(|&x| x == 0.0)
    }
}

/// Why the simulation cannot go on.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The applied torque is NaN or infinite.
    #[error("joint {joint}: applied torque is not finite")]
    NonFiniteTorque {
        /// Joint index.
        joint: usize,
    },
    /// Forward dynamics is undefined.
    #[error(transparent)]
    Singular(#[from] Singular),
    /// The state diverged to NaN or infinity.
    #[error("the simulated state is no longer finite")]
    Diverged,
}

/// A simulated arm.
#[derive(Clone, Debug)]
pub struct Simulator<const N: usize> {
    bodies: ArticulatedBodies<N>,
    losses: JointLosses<N>,
    /// No joint losses: none are computed.
    lossless: bool,
    integrator: Integrator,
    max_step: f64,
    state: ArmState<N>,
    time: f64,
}

impl<const N: usize> Simulator<N> {
    /// A simulation of `plant` (its bodies and gravity) with joint `losses`, stepped by
    /// `integrator` in steps of at most `max_step` [s], starting at `initial` at time 0.
    #[must_use]
    pub fn new(
        plant: &Chain<N>,
        losses: JointLosses<N>,
        integrator: Integrator,
        max_step: f64,
        initial: ArmState<N>,
    ) -> Self {
        Self {
            bodies: ArticulatedBodies::new(plant),
            lossless: losses.is_none(),
            losses,
            integrator,
            max_step,
            state: initial,
            time: 0.0,
        }
    }

    /// The true joint state.
    #[must_use]
    pub fn state(&self) -> &ArmState<N> {
        &self.state
    }

    /// Simulated time since the start [s].
    #[must_use]
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Joint accelerations under the applied torque plus the joint losses.
    fn accel(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Singular> {
        if self.lossless {
            return self.bodies.forward_dynamics(q, qd, tau);
        }
        self.bodies
            .forward_dynamics(q, qd, &(tau + self.losses.torque(qd)))
    }

    /// Advances by `duration` [s] under the constant torque τ, in equal sub-steps of at
    /// most the maximum step. On error the state is left as it was.
    pub fn advance(&mut self, tau: &SVector<f64, N>, duration: f64) -> Result<(), SimError> {
        if let Some(joint) = tau.iter().position(|t| !t.is_finite()) {
            return Err(SimError::NonFiniteTorque { joint });
        }
        let steps = libm::ceil(duration / self.max_step - 1e-9).max(1.0) as usize;
        let h = duration / steps as f64;
        let (mut q, mut qd) = (self.state.q, self.state.qd);
        for _ in 0..steps {
            match self.integrator {
                Integrator::SemiImplicitEuler => {
                    qd += self.accel(&q, &qd, tau)? * h;
                    q += qd * h;
                }
                Integrator::Rk4 => {
                    let k1v = self.accel(&q, &qd, tau)?;
                    let k1q = qd;
                    let k2q = qd + k1v * (0.5 * h);
                    let k2v = self.accel(&(q + k1q * (0.5 * h)), &k2q, tau)?;
                    let k3q = qd + k2v * (0.5 * h);
                    let k3v = self.accel(&(q + k2q * (0.5 * h)), &k3q, tau)?;
                    let k4q = qd + k3v * h;
                    let k4v = self.accel(&(q + k3q * h), &k4q, tau)?;
                    q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
                    qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
                }
            }
        }
        if !(q.iter().chain(qd.iter()).all(|x| x.is_finite())) {
            return Err(SimError::Diverged);
        }
        self.state = ArmState { q, qd };
        self.time += duration;
        Ok(())
    }
}
