//! The safe behaviours a plant computes itself (the simulator, the MuJoCo plant, the fake
//! Baxter's position mode), in joint space, every torque in N·m (revolute) or N
//! (prismatic):
//!
//! - hold: τ = K_p·(q_entry − q) − K_d·q̇ + G(q), q_entry latched when the hold is entered;
//! - damp: τ = G(q) − K_d·q̇;
//!
//! each joint's τ clamped to its effort limit ([`EffortLimits`]). [`SafeBehaviour`] holds
//! which of torque mode, hold and damp the arm is in, and computes the safe torque from
//! (q, q̇, G(q)).
//!
//! # Gains ([`SafeGains::scaled`])
//! K_p,i = s·τ_max,i: the stiffness reaches the joint's effort limit τ_max,i at an error of
//! 1/s rad (default s = 1 rad⁻¹: Baxter's shoulder and elbow 50 N·m/rad, s1 100 N·m/rad,
//! wrist 15 N·m/rad). Scaling by the effort limit keeps every joint's hold within what
//! its motor can give for errors up to 1 rad, so strong joints are stiff and weak wrist joints
//! soft, without a hand-tuned table per robot. K_d,i = 2ζ·√(K_p,i·H_ii(q₀)) with the
//! diagonal of the plant's joint-space inertia at the initial state: each joint taken on
//! its own is damped with ratio ζ (default 1, critical: no overshoot when holding, and a
//! damp-to-rest time constant of about H_ii/K_d,i = √(H_ii/K_p,i)/(2ζ), 5…140 ms on Baxter).
//! Baxter's joints then have ω = √(K_p/H_ii) between about 4 rad/s (s0) and 160 rad/s (w2,
//! H_ii ≈ 6·10⁻⁴ kg·m²), so ω·h ≤ 0.16 at the 1 kHz physics step: the discrete PD (torque
//! recomputed every physics step) is far from its stability limit.
//!
//! # Non-finite input
//! A term of a joint's safe torque that is not finite (a non-finite q, q̇, G(q) or entry
//! pose) is left out of that joint's sum, so the safe torque is always finite: with q̇
//! unknown the hold still pulls and compensates gravity; with q unknown the joint gets no
//! torque.

use crate::driver::{DriverFault, SafeMode};
use model::{Chain, Limits};
use nalgebra::SVector;

/// Stiffness and damping of the safe modes, per joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafeGains<const N: usize> {
    /// K_p [N·m/rad or N/m], hold only.
    pub kp: SVector<f64, N>,
    /// K_d [N·m·s/rad or N·s/m], hold and damp.
    pub kd: SVector<f64, N>,
}

/// Default hold stiffness per unit of effort limit [1/rad or 1/m]: the effort limit is
/// reached at an error of 1 rad.
pub const DEFAULT_STIFFNESS: f64 = 1.0;
/// Default damping ratio of the safe modes: critical.
pub const DEFAULT_DAMPING_RATIO: f64 = 1.0;
/// Effort used for the stiffness of a joint whose URDF gives no effort limit [N·m or N].
pub const FALLBACK_EFFORT: f64 = 50.0;

impl<const N: usize> SafeGains<N> {
    /// K_p,i = `stiffness`·τ_max,i, K_d,i = 2·`damping_ratio`·√(K_p,i·H_ii(q)) on `chain` at
    /// `q` (see the module docs).
    #[must_use]
    pub fn scaled(
        chain: &Chain<N>,
        q: &SVector<f64, N>,
        stiffness: f64,
        damping_ratio: f64,
    ) -> Self {
        let h = chain.dynamics(&chain.kinematics(q)).mass_matrix();
        let limits = chain.limits();
        let kp = SVector::from_fn(|i, _| {
            let effort = limits[i].effort;
            stiffness
                * if effort > 0.0 {
                    effort
                } else {
                    FALLBACK_EFFORT
                }
        });
        let kd = SVector::from_fn(|i, _| 2.0 * damping_ratio * (kp[i] * h[(i, i)].max(0.0)).sqrt());
        Self { kp, kd }
    }

    /// The joint PD toward `target` without gravity: K_p·(target − q) − K_d·q̇, each term
    /// that is not finite left out (see the module docs).
    #[must_use]
    pub fn pd(
        &self,
        target: &SVector<f64, N>,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        SVector::from_fn(|i, _| {
            finite_or_zero(self.kp[i] * (target[i] - q[i])) - finite_or_zero(self.kd[i] * qd[i])
        })
    }
}

/// Per-joint effort limits [N·m or N]: |τ_i| ≤ max_i, ∞ for a joint without a limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EffortLimits<const N: usize>(SVector<f64, N>);

impl<const N: usize> EffortLimits<N> {
    /// The effort limits of `limits`; a joint whose effort is not positive (the URDF gives
    /// none) has no limit.
    #[must_use]
    pub fn from_limits(limits: &[Limits; N]) -> Self {
        Self(SVector::from_fn(|i, _| {
            let e = limits[i].effort;
            if e > 0.0 { e } else { f64::INFINITY }
        }))
    }

    /// `tau` with each joint's value clamped to ±its limit (a NaN stays NaN).
    #[must_use]
    pub fn clamp(&self, tau: &SVector<f64, N>) -> SVector<f64, N> {
        tau.zip_map(&self.0, |t, max| t.clamp(-max, max))
    }
}

/// What the arm is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Behaviour<const N: usize> {
    /// Applying the controller's torque.
    Torque,
    /// Holding the pose latched when the hold was entered [rad or m].
    Hold {
        /// The entry pose.
        target: SVector<f64, N>,
    },
    /// Coming to rest.
    Damp,
}

/// Torque mode or one of the safe modes, with the gains and effort limits of the safe ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafeBehaviour<const N: usize> {
    gains: SafeGains<N>,
    effort: EffortLimits<N>,
    behaviour: Behaviour<N>,
}

impl<const N: usize> SafeBehaviour<N> {
    /// Holding `q` [rad or m] with `gains`, clamped to `effort`.
    #[must_use]
    pub fn holding(gains: SafeGains<N>, effort: EffortLimits<N>, q: &SVector<f64, N>) -> Self {
        Self {
            gains,
            effort,
            behaviour: Behaviour::Hold { target: *q },
        }
    }

    /// The safe-mode gains.
    #[must_use]
    pub fn gains(&self) -> &SafeGains<N> {
        &self.gains
    }

    /// What the arm is doing.
    #[must_use]
    pub fn behaviour(&self) -> Behaviour<N> {
        self.behaviour
    }

    /// Whether the arm takes the controller's torque.
    #[must_use]
    pub fn is_torque(&self) -> bool {
        self.behaviour == Behaviour::Torque
    }

    /// What a driver's `write` answers before taking a torque.
    ///
    /// # Errors
    /// [`DriverFault::Unsupported`] in a safe mode: torques are refused there.
    pub fn check_write(&self) -> Result<(), DriverFault> {
        if self.is_torque() {
            Ok(())
        } else {
            Err(DriverFault::Unsupported)
        }
    }

    /// Enters `mode` at the pose `q` [rad or m] (the hold's entry pose).
    pub fn enter(&mut self, mode: SafeMode, q: &SVector<f64, N>) {
        self.behaviour = match mode {
            SafeMode::Hold => Behaviour::Hold { target: *q },
            SafeMode::Damp => Behaviour::Damp,
        };
    }

    /// Back to torque mode.
    pub fn leave(&mut self) {
        self.behaviour = Behaviour::Torque;
    }

    /// The torque of the current safe mode at (`q`, `qd`) with gravity torques G(q) from
    /// `gravity` (called only in a safe mode), clamped and finite; `None` in torque mode.
    #[must_use]
    pub fn torque(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        gravity: impl FnOnce() -> SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        let g = || gravity().map(finite_or_zero);
        let tau = match self.behaviour {
            Behaviour::Torque => return None,
            Behaviour::Hold { target } => self.gains.pd(&target, q, qd) + g(),
            Behaviour::Damp => g() - qd.zip_map(&self.gains.kd, |v, k| finite_or_zero(k * v)),
        };
        Some(self.effort.clamp(&tau))
    }
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::Limits;

    const N: usize = 2;

    fn limits(effort: [f64; N]) -> [Limits; N] {
        effort.map(|effort| Limits {
            lower: -3.0,
            upper: 3.0,
            velocity: 2.0,
            effort,
        })
    }

    fn safe(effort: [f64; N]) -> SafeBehaviour<N> {
        let gains = SafeGains {
            kp: SVector::from([40.0, 10.0]),
            kd: SVector::from([4.0, 2.0]),
        };
        SafeBehaviour::holding(
            gains,
            EffortLimits::from_limits(&limits(effort)),
            &SVector::from([0.5, -0.25]),
        )
    }

    fn v(x: [f64; N]) -> SVector<f64, N> {
        SVector::from(x)
    }

    #[test]
    fn hold_brings_a_unit_inertia_back_to_the_entry_pose() {
        let s = safe([0.0; N]);
        let entry = v([0.5, -0.25]);
        // Unit inertia per joint, no gravity, semi-implicit Euler at 1 ms for 10 s (the
        // slower joint decays as e^(−K_d·t/2) = e^(−t)).
        let (mut q, mut qd) = (v([1.5, 0.75]), v([0.0, 0.0]));
        let first = s.torque(&q, &qd, SVector::zeros).unwrap();
        assert!(first[0] < 0.0 && first[1] < 0.0, "{first}");
        for _ in 0..10_000 {
            let tau = s.torque(&q, &qd, SVector::zeros).unwrap();
            qd += tau * 1e-3;
            q += qd * 1e-3;
        }
        assert!((q - entry).amax() < 1e-3, "{q}");
    }

    #[test]
    fn hold_adds_gravity_and_entering_latches_the_pose() {
        let mut s = safe([0.0; N]);
        let g = v([3.0, -1.0]);
        s.leave();
        assert_eq!(s.torque(&v([0.0; N]), &v([0.0; N]), || g), None);
        s.enter(SafeMode::Hold, &v([0.1, 0.2]));
        assert_eq!(
            s.behaviour(),
            Behaviour::Hold {
                target: v([0.1, 0.2])
            }
        );
        // At the entry pose, at rest: gravity compensation only.
        assert_eq!(s.torque(&v([0.1, 0.2]), &v([0.0; N]), || g), Some(g));
    }

    #[test]
    fn damp_opposes_velocity_and_has_no_position_target() {
        let mut s = safe([0.0; N]);
        s.enter(SafeMode::Damp, &v([0.0; N]));
        let qd = v([1.0, -2.0]);
        let far = s.torque(&v([2.0, -2.0]), &qd, SVector::zeros).unwrap();
        let near = s.torque(&v([0.0, 0.0]), &qd, SVector::zeros).unwrap();
        assert_eq!(far, near);
        assert_eq!(far, v([-4.0, 4.0]));
        let g = v([3.0, -1.0]);
        assert_eq!(s.torque(&v([0.0; N]), &v([0.0; N]), || g), Some(g));
    }

    #[test]
    fn effort_limits_clamp_and_zero_means_no_limit() {
        let s = safe([5.0, 0.0]);
        let tau = s
            .torque(&v([-10.0, -10.0]), &v([0.0; N]), SVector::zeros)
            .unwrap();
        // 40·10.5 = 420 clamped to 5; 10·9.75 = 97.5 unlimited.
        assert_eq!(tau, v([5.0, 97.5]));
        let e = EffortLimits::from_limits(&limits([5.0, -1.0]));
        assert_eq!(e.clamp(&v([-7.0, -1e9])), v([-5.0, -1e9]));
    }

    #[test]
    fn torque_mode_refuses_nothing_and_safe_modes_refuse_writes() {
        let mut s = safe([0.0; N]);
        assert_eq!(s.check_write(), Err(DriverFault::Unsupported));
        s.leave();
        assert!(s.is_torque());
        assert_eq!(s.check_write(), Ok(()));
        s.enter(SafeMode::Damp, &v([0.0; N]));
        assert_eq!(s.check_write(), Err(DriverFault::Unsupported));
    }

    #[test]
    fn non_finite_input_gives_finite_torque() {
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        for mode in [SafeMode::Hold, SafeMode::Damp] {
            for x in bad {
                let mut s = safe([5.0, 0.0]);
                s.enter(mode, &v([x, 0.0]));
                for (q, qd, g) in [
                    (v([x, 0.0]), v([0.0; N]), v([0.0; N])),
                    (v([0.0; N]), v([x, x]), v([0.0; N])),
                    (v([0.0; N]), v([0.0; N]), v([x, x])),
                ] {
                    let tau = s.torque(&q, &qd, || g).unwrap();
                    assert!(tau.iter().all(|t| t.is_finite()), "{mode:?} {x}: {tau}");
                }
            }
        }
        // q̇ unknown: the hold still pulls toward its pose.
        let s = safe([0.0; N]);
        let tau = s
            .torque(&v([0.0, 0.0]), &v([f64::NAN; N]), SVector::zeros)
            .unwrap();
        assert_eq!(tau, v([20.0, -2.5]));
    }
}
