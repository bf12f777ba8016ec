//! The torque law (eq 2): τ = H·q̈* + C·q̇ + G with q̈* = J⁺(a_cmd − J̇·q̇), J⁺ a damped
//! least-squares inverse, an optional null-space posture task for redundant arms, and
//! saturation at the joints' effort limits.

use model::Limits;
use nalgebra::{Cholesky, Const, Matrix6, SMatrix, SVector, Vector6};

/// A damped least-squares inverse J⁺ = Jᵀ(J·Jᵀ + μ·I)⁻¹ = (JᵀJ + μ·I)⁻¹Jᵀ of a 6×N Jacobian.
#[derive(Clone, Copy, Debug)]
pub struct DampedInverse<const N: usize> {
    jacobian: SMatrix<f64, 6, N>,
    factor: Cholesky<f64, Const<6>>,
}

impl<const N: usize> DampedInverse<N> {
    /// Factors J·Jᵀ + μ·I; `None` when it is not positive definite (non-finite J, or μ ≤ 0
    /// at a singularity).
    #[must_use]
    pub fn new(jacobian: &SMatrix<f64, 6, N>, damping: f64) -> Option<Self> {
        let jjt: Matrix6<f64> = jacobian * jacobian.transpose() + Matrix6::identity() * damping;
        Some(Self {
            jacobian: *jacobian,
            factor: jjt.cholesky()?,
        })
    }

    /// J⁺·b.
    #[must_use]
    pub fn solve(&self, b: &Vector6<f64>) -> SVector<f64, N> {
        self.jacobian.transpose() * self.factor.solve(b)
    }
}

/// Regularisation ε of [`NullSpace`]: a tenth of the law's usual μ (Jacobian entries are
/// O(1): rad/s and m/s per unit joint rate on an arm of about a metre).
pub const PROJECTOR_REGULARIZATION: f64 = 1e-4;

/// The null-space projector P = I − Jᵀ(J·Jᵀ + ε·I)⁻¹·J of a 6×N Jacobian, ε =
/// [`PROJECTOR_REGULARIZATION`].
///
/// The posture leaks into the tip by ε/(σ² + ε) along each singular value σ of J, so ε
/// is not the law's μ: with μ = 10⁻³ in its place (the torque law before 2026-12-25) the
/// leak left 0.3-3 mm at the ends of Baxter's goals (`rac-bench goals --no-fr3 --goals
/// 100 --seed 2`: 67 of 80 within 1 mm, median 0.55 mm); at 10⁻⁴, 78 of 80 (median
/// 0.07 mm). Nor is it as small as it could be (P's eigenvalues lie in [0, 1] for any ε):
/// at 10⁻⁵ and 10⁻¹⁰ (79 of 80, median 0.03 mm) an arm held by a joint stop ran away,
/// the FR3 on franky-sim with joint 6 at its stop swinging joint 3 past its velocity
/// limit (2.63 rad/s, the velocity reflex faulting) where 10⁻⁴ and 10⁻³ kept it below
/// (`plant/franka/tests/franky_sim.rs`, the target past the stops; measured 2026-12-25).
#[derive(Clone, Copy, Debug)]
pub struct NullSpace<const N: usize> {
    jacobian: SMatrix<f64, 6, N>,
    factor: Cholesky<f64, Const<6>>,
}

impl<const N: usize> NullSpace<N> {
    /// Factors J·Jᵀ + ε·I; `None` for a non-finite J.
    #[must_use]
    pub fn new(jacobian: &SMatrix<f64, 6, N>) -> Option<Self> {
        let jjt: Matrix6<f64> =
            jacobian * jacobian.transpose() + Matrix6::identity() * PROJECTOR_REGULARIZATION;
        Some(Self {
            jacobian: *jacobian,
            factor: jjt.cholesky()?,
        })
    }

    /// P·z: the part of z that moves no task coordinate.
    #[must_use]
    pub fn project(&self, z: &SVector<f64, N>) -> SVector<f64, N> {
        z - self.jacobian.transpose() * self.factor.solve(&(self.jacobian * z))
    }
}

/// A joint-space posture task for redundant arms, run in the null space of the task:
/// z = K_p,n·(q_rest − q) − K_d,n·q̇.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NullSpaceTask<const N: usize> {
    /// Rest posture [rad or m].
    pub rest: SVector<f64, N>,
    /// Stiffness [1/s²].
    pub kp: f64,
    /// Damping [1/s].
    pub kd: f64,
}

impl<const N: usize> NullSpaceTask<N> {
    /// The posture acceleration z at (q, q̇).
    #[must_use]
    pub fn accel(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        (self.rest - q) * self.kp - qd * self.kd
    }
}

/// Clamps τ to the effort limits (joints with a zero limit are not clamped) and returns
/// the clamped torques with a bit set for every joint that was saturated.
///
/// ```
/// # use controller::torque::saturate;
/// # use model::Limits;
/// # use nalgebra::SVector;
/// let limit = |effort| Limits { lower: -1.0, upper: 1.0, velocity: 1.0, effort };
/// let limits = [limit(10.0), limit(10.0), limit(0.0)];
/// let (tau, saturated) = saturate(&SVector::from([12.0, -3.0, 500.0]), &limits);
/// assert_eq!(tau, SVector::from([10.0, -3.0, 500.0]));
/// assert_eq!(saturated, 0b001);
/// ```
#[must_use]
pub fn saturate<const N: usize>(
    tau: &SVector<f64, N>,
    limits: &[Limits; N],
) -> (SVector<f64, N>, u32) {
    let mut out = *tau;
    let mut mask = 0u32;
    for i in 0..N {
        let e = limits[i].effort;
        if e > 0.0 && out[i].abs() > e {
            out[i] = out[i].clamp(-e, e);
            mask |= 1 << i;
        }
    }
    (out, mask)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_damped_inverse_is_both_textbook_forms() {
        let j = SMatrix::<f64, 6, 7>::from_fn(|r, c| ((r * 7 + c) as f64 * 0.37).sin());
        let mu = 1e-3;
        let inv = DampedInverse::new(&j, mu).unwrap();
        let b = Vector6::new(0.1, -0.2, 0.3, 1.0, -0.5, 0.25);
        let jtj = j.transpose() * j + SMatrix::<f64, 7, 7>::identity() * mu;
        let other = jtj.cholesky().unwrap().solve(&(j.transpose() * b));
        assert!((inv.solve(&b) - other).norm() < 1e-10);
        assert!(DampedInverse::new(&(j * f64::NAN), mu).is_none());
    }

    #[test]
    fn the_projector_moves_no_task_coordinate_and_is_idempotent() {
        let j = SMatrix::<f64, 6, 7>::from_fn(|r, c| ((r * 7 + c) as f64 * 0.37).sin());
        let p = NullSpace::new(&j).unwrap();
        let z = SVector::<f64, 7>::from_fn(|i, _| i as f64 - 3.0);
        let pz = p.project(&z);
        // Leaking ε/(σ² + ε) into the task: a tenth of what the law's damped inverse at
        // μ = 10ε leaves (this J's singular values are all large beside ε and μ).
        let damped = DampedInverse::new(&j, 10.0 * PROJECTOR_REGULARIZATION).unwrap();
        let leak = (j * (z - damped.solve(&(j * z)))).norm();
        let ours = (j * pz).norm();
        println!("leak: projector {ours:e}, damped inverse {leak:e}");
        assert!(
            ours < 1e-3 * z.norm() && leak > 8.0 * ours,
            "{ours} against {leak}"
        );
        // Nearly idempotent (exactly so as ε → 0).
        assert!((p.project(&pz) - pz).norm() < 1e-3 * z.norm());
        // A 7-joint arm has a one-dimensional null space: what is left of z is along it.
        assert!(pz.norm() > 1e-3 && pz.norm() <= z.norm());
        // At a singularity (two equal rows: rank 5) the factor stays defined.
        let mut singular = j;
        let row = j.row(0).into_owned();
        singular.set_row(1, &row);
        let at_singularity = NullSpace::new(&singular).unwrap().project(&z);
        assert!(at_singularity.norm() <= z.norm() * (1.0 + 1e-12));
        assert!((singular * at_singularity).norm() < 1e-3 * z.norm());
        assert!(NullSpace::new(&(j * f64::NAN)).is_none());
    }

    #[test]
    fn saturation_clamps_and_reports_each_joint() {
        let lim = |e| Limits {
            lower: -1.0,
            upper: 1.0,
            velocity: 1.0,
            effort: e,
        };
        let (t, m) = saturate(
            &SVector::<f64, 3>::new(60.0, -10.0, -80.0),
            &[lim(50.0), lim(50.0), lim(0.0)],
        );
        assert_eq!((t, m), (SVector::<f64, 3>::new(50.0, -10.0, -80.0), 0b001));
    }
}
