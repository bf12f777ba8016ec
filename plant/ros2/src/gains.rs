//! The bridge's own behaviours (the damp safe state, the hold) and their gains, chosen to
//! be stable as the bridge applies them: each effort computed from one joint state and
//! held by the robot until the next, over DDS, i.e. a discrete joint-space controller at
//! the joint-state period T, a few periods late on a loaded host (the fake arm's efforts
//! arrive about 0.5 ms at the median and 6-10 ms at p99 after the state they answer,
//! measured under load).
//!
//! Both are weighted by the arm's joint-space inertia H(q) at the state, so that every
//! direction of motion is damped (and held) alike:
//!
//! - **damp**: τ = G(q) − D(q)·q̇ with D(q) = (a/T)·H(q): each mode loses the fraction a of
//!   its velocity per period (`safe.decay_per_period`, default 0.25);
//! - **hold**: τ = G(q) + H(q)·(ω²·(q_entry − q) − 2ζω·q̇) with ω·T =
//!   `hold.omega_per_period` (default 0.1) and ζ = `hold.damping_ratio` (default 1);
//!
//! each clamped to the effort limits. Why not a diagonal, per-joint damping (or the
//! simulator's per-joint PD): a joint's damping acts on the others through the coupled
//! inertia, so D_ii·T/H_ii says nothing about stability; with D_ii = 0.25·H_ii/T on
//! Baxter's arm the damped arm oscillated and reached the effort limits within 2 s in the
//! tests (`tests` shows it on a two-joint inertia). With the inertia weighting every mode
//! is the unit-mass case, simulated with a zero-order hold and d periods of delay: a =
//! 0.25 is stable up to 5 periods, a = 0.5 (the most accepted) up to 2; the hold at ω·T
//! = 0.1, ζ = 1 up to 5, at the largest accepted ω·T = 0.2 up to 3.

use crate::config::{BridgeFile, SafeKind};
use nalgebra::{SMatrix, SVector};

/// The gains of the bridge's behaviours, in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// a/T of the damp [1/s] (0 for `zero`).
    pub decay: f64,
    /// ω of the hold [rad/s].
    pub omega: f64,
    /// ζ of the hold.
    pub zeta: f64,
}

impl Gains {
    /// The settings' gains at their joint-state period.
    #[must_use]
    pub fn of(cfg: &BridgeFile) -> Self {
        let period = 1.0 / cfg.sensor_rate_hz;
        Self {
            decay: match cfg.safe.behaviour {
                SafeKind::Zero => 0.0,
                SafeKind::Damp | SafeKind::Hold => cfg.safe.decay_per_period / period,
            },
            omega: cfg.hold.omega_per_period / period,
            zeta: cfg.hold.damping_ratio,
        }
    }

    /// The damp's effort at (q̇, G(q), H(q)) [N·m or N]: G − (a/T)·H·q̇, non-finite parts
    /// left out.
    #[must_use]
    pub fn damp<const N: usize>(
        &self,
        qd: &SVector<f64, N>,
        g: &SVector<f64, N>,
        h: &SMatrix<f64, N, N>,
    ) -> SVector<f64, N> {
        finite(g) - finite(&(h * qd * self.decay))
    }

    /// The hold's effort toward `target` at (q, q̇, G(q), H(q)) [N·m or N]:
    /// G + H·(ω²·(target − q) − 2ζω·q̇), non-finite parts left out.
    #[must_use]
    pub fn hold<const N: usize>(
        &self,
        target: &SVector<f64, N>,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        g: &SVector<f64, N>,
        h: &SMatrix<f64, N, N>,
    ) -> SVector<f64, N> {
        let pull = finite(&((target - q) * (self.omega * self.omega)));
        let damp = finite(&(qd * (2.0 * self.zeta * self.omega)));
        finite(g) + finite(&(h * (pull - damp)))
    }
}

/// Each entry of `v`, 0 where it is not finite.
#[must_use]
pub fn finite<const N: usize>(v: &SVector<f64, N>) -> SVector<f64, N> {
    v.map(|x| if x.is_finite() { x } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    const T: f64 = 0.002;

    /// The largest |q̇| after `periods` of a two-joint arm with constant inertia `h`
    /// starting at q̇ = (1, −1), under `effort(q, q̇)` computed from the state `delay`
    /// periods old and held for a period (10 semi-implicit Euler sub-steps).
    fn run(
        h: Matrix2<f64>,
        delay: usize,
        periods: usize,
        effort: impl Fn(&Vector2<f64>, &Vector2<f64>) -> Vector2<f64>,
    ) -> f64 {
        let inv = h.try_inverse().unwrap();
        let (mut q, mut qd) = (Vector2::zeros(), Vector2::new(1.0, -1.0));
        let mut past = vec![(q, qd); delay + 1];
        for _ in 0..periods {
            let (qs, qds) = past[past.len() - 1 - delay];
            let qdd = inv * effort(&qs, &qds);
            for _ in 0..10 {
                qd += qdd * (T / 10.0);
                q += qd * (T / 10.0);
            }
            past.push((q, qd));
        }
        qd.amax()
    }

    /// A shoulder and a light distal joint, strongly coupled (like Baxter's s1 and e1).
    fn coupled() -> Matrix2<f64> {
        Matrix2::new(2.0, 0.6, 0.6, 0.2)
    }

    #[test]
    fn inertia_weighted_damping_brings_a_coupled_arm_to_rest_a_diagonal_one_does_not() {
        let h = coupled();
        let gains = Gains {
            decay: 0.25 / T,
            omega: 0.1 / T,
            zeta: 1.0,
        };
        let g = Vector2::zeros();
        for delay in [0, 1, 3, 5] {
            let rest = run(h, delay, 2000, |_, qd| gains.damp(qd, &g, &h));
            assert!(rest < 1e-6, "delay {delay}: |q̇| {rest}");
        }
        // The per-joint damping with the same a per joint on its own inertia grows.
        let diagonal = Matrix2::from_diagonal(&Vector2::new(h[(0, 0)], h[(1, 1)])) * (0.25 / T);
        let grows = run(h, 3, 500, |_, qd| -(diagonal * qd));
        assert!(grows > 1.0, "{grows}");
    }

    #[test]
    fn the_hold_returns_to_its_target_and_adds_gravity() {
        let h = coupled();
        let gains = Gains {
            decay: 0.25 / T,
            omega: 0.1 / T,
            zeta: 1.0,
        };
        let target = Vector2::new(0.1, -0.2);
        let g = Vector2::zeros();
        for delay in [0, 3, 5] {
            let end = run(h, delay, 2000, |q, qd| gains.hold(&target, q, qd, &g, &h));
            assert!(end < 1e-6, "delay {delay}: |q̇| {end}");
        }
        // At the target at rest: gravity only; non-finite input gives a finite effort.
        let g = Vector2::new(3.0, -1.0);
        assert_eq!(gains.hold(&target, &target, &Vector2::zeros(), &g, &h), g);
        let bad = Vector2::new(f64::NAN, 0.0);
        let tau = gains.hold(&target, &bad, &bad, &g, &h);
        assert!(tau.iter().all(|v| v.is_finite()), "{tau}");
        assert!(gains.damp(&bad, &g, &h).iter().all(|v| v.is_finite()));
    }
}
