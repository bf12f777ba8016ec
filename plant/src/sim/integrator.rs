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
    /// Semi-implicit (symplectic) Euler, the velocity step implicit in the joint losses:
    /// q̇⁺ = q̇ + h·q̈, q⁺ = q + h·q̇⁺. One ABA call per step.
    SemiImplicitEuler,
    /// The same velocity step, the position by the trapezoidal rule:
    /// q⁺ = q + h·(q̇ + q̇⁺)/2 = q + h·q̇ + h²/2·q̈, exact for a constant acceleration (what a
    /// step of a control period under a held torque nearly is). One ABA call per step.
    EulerTrapezoid,
    /// Newmark's linear-acceleration method (β = 1/6, γ = 1/2) in explicit
    /// predictor-corrector form: the Euler-trapezoid step predicts the step's end, and the
    /// state follows an acceleration varying linearly from the start's q̈₀ to the predicted
    /// end's q̈₁: q̇⁺ = q̇ + h·(q̈₀ + q̈₁)/2, q⁺ = q + h·q̇ + h²·(q̈₀/3 + q̈₁/6). Second order
    /// over a run where the Euler steps are first (a step's own error O(h³) in q̇, O(h⁴) in
    /// q; theirs O(h²), O(h³)). Both calls take the joint losses implicit as the Euler
    /// steps do (armature h·∂τ/∂q̇, a backward-Euler weight): stable with stiff damping,
    /// but first order in the loss terms; second order on a lossless plant. Two ABA calls.
    LinearAcceleration,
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
        SVector::from_fn(|i, _| self.joint(i, qd[i]).0)
    }

    /// Joint `i`'s loss torque at velocity `v` and its slope −∂τ_loss/∂v ≥ 0
    /// (b + (f_c/v_c)·sech²(v/v_c)).
    #[inline]
    fn joint(&self, i: usize, v: f64) -> (f64, f64) {
        let b = self.damping[i];
        match self.coulomb[i] {
            0.0 => (-b * v, b),
            f => {
                let t = libm::tanh(v / self.coulomb_velocity);
                (
                    -b * v - f * t,
                    b + f / self.coulomb_velocity * (1.0 - t * t),
                )
            }
        }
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

    /// Joint accelerations under the applied torque plus the joint losses, the losses
    /// implicit over a step of `implicit_h` [s] (0: explicit): linearised at q̇ (as MuJoCo's
    /// Euler treats damping), (H + h·K)·q̈ = τ + τ_loss(q̇) − C·q̇ − G with K = −∂τ_loss/∂q̇
    /// diagonal and ≥ 0, which ABA takes as armature. Explicit, a joint's loss slope over
    /// its inertia limits the step (with Baxter's URDF damping on its light wrist, explicit
    /// 5 ms steps diverge); implicit, a step of the control period stays stable.
    fn accel(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
        implicit_h: f64,
    ) -> Result<SVector<f64, N>, SimError> {
        finite(q, qd)?;
        if self.lossless {
            return Ok(self.bodies.forward_dynamics(q, qd, tau)?);
        }
        let (mut total, mut armature) = (*tau, SVector::zeros());
        for i in 0..N {
            let (loss, slope) = self.losses.joint(i, qd[i]);
            total[i] += loss;
            armature[i] = implicit_h * slope;
        }
        Ok(self
            .bodies
            .forward_dynamics_with_armature(q, qd, &total, &armature)?)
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
                    qd += self.accel(&q, &qd, tau, h)? * h;
                    q += qd * h;
                }
                Integrator::EulerTrapezoid => {
                    let before = qd;
                    qd += self.accel(&q, &qd, tau, h)? * h;
                    q += (before + qd) * (0.5 * h);
                }
                Integrator::LinearAcceleration => {
                    let a0 = self.accel(&q, &qd, tau, h)?;
                    let end_q = q + qd * h + a0 * (0.5 * h * h);
                    let a1 = self.accel(&end_q, &(qd + a0 * h), tau, h)?;
                    q += qd * h + (a0 * (1.0 / 3.0) + a1 * (1.0 / 6.0)) * (h * h);
                    qd += (a0 + a1) * (0.5 * h);
                }
                Integrator::Rk4 => {
                    let k1v = self.accel(&q, &qd, tau, 0.0)?;
                    let k1q = qd;
                    let k2q = qd + k1v * (0.5 * h);
                    let k2v = self.accel(&(q + k1q * (0.5 * h)), &k2q, tau, 0.0)?;
                    let k3q = qd + k2v * (0.5 * h);
                    let k3v = self.accel(&(q + k2q * (0.5 * h)), &k3q, tau, 0.0)?;
                    let k4q = qd + k3v * h;
                    let k4v = self.accel(&(q + k3q * h), &k4q, tau, 0.0)?;
                    q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
                    qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
                }
            }
        }
        finite(&q, &qd)?;
        self.state = ArmState { q, qd };
        self.time += duration;
        Ok(())
    }
}

/// A state (or an integrator stage's) that blew up is a divergence, not a question for ABA.
#[inline]
fn finite<const N: usize>(q: &SVector<f64, N>, qd: &SVector<f64, N>) -> Result<(), SimError> {
    if q.iter().chain(qd.iter()).all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SimError::Diverged)
    }
}
