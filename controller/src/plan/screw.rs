//! Screw interpolation between two poses: x(s) = x₀ ⊗ (x₀* ⊗ x₁)^s = x₀ ⊗ exp(s·ξ/2), with
//! ξ = 2·ln(x₀* ⊗ x₁) (eq 37) the constant body screw per unit s, and its exact twist and
//! acceleration for any time scaling s(t).
//!
//! With ẋ = ½·ω·x (the base-frame convention of [`crate::trajectory::Reference`]), the
//! twist is ω = ṡ·Ad(x(s))·ξ, and since exp(s·ξ/2) commutes with ξ that is ṡ·Ad(x₀)·ξ: one
//! fixed spatial screw. Hence ω̇ = s̈·Ad(x₀)·ξ exactly (the bracket term ω ×ₘ ω vanishes),
//! and the tip-frame twist x*·ω·x is ṡ·ξ throughout.

use crate::trajectory::Reference;
use model::screw::Motion;
use model::udq::{self, Pose};

/// The screw path from one pose to another, parametrised by s ∈ [0, 1] (s outside that
/// range continues along the same screw).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScrewPath {
    start: Pose,
    /// ξ: the screw per unit s in the start pose's tip frame [rad; m].
    body: Motion,
    /// Ad(x₀)·ξ: the same screw in B about B's origin [rad; m].
    spatial: Motion,
}

impl ScrewPath {
    /// The path from `from` to `to` (both in B). The rotation part of the displacement
    /// takes the short way (angle ≤ π, [`udq::log`]).
    #[must_use]
    pub fn between(from: &Pose, to: &Pose) -> Self {
        let body = udq::log(&(from.conjugate() * to));
        Self {
            start: *from,
            body,
            spatial: udq::adjoint(from, &body),
        }
    }

    /// The pose at s = 0.
    #[must_use]
    pub fn start(&self) -> &Pose {
        &self.start
    }

    /// ξ, the screw per unit s in the start pose's tip frame [rad; m]: its angular part's
    /// length is the rotation angle, its linear part's length the distance the tip point
    /// travels when the path has no rotation.
    #[must_use]
    pub fn body(&self) -> &Motion {
        &self.body
    }

    /// Ad(x₀)·ξ, the same screw in B about B's origin.
    #[must_use]
    pub fn spatial(&self) -> &Motion {
        &self.spatial
    }

    /// x(s) = x₀ ⊗ exp(s·ξ/2).
    #[must_use]
    pub fn pose(&self, s: f64) -> Pose {
        self.start * udq::exp(&(self.body * s))
    }

    /// Pose, twist ω = ṡ·Ad(x₀)·ξ and acceleration ω̇ = s̈·Ad(x₀)·ξ at parameter `s` with
    /// rate `rate` = ṡ [1/s] and `accel` = s̈ [1/s²].
    #[must_use]
    pub fn reference(&self, s: f64, rate: f64, accel: f64) -> Reference {
        Reference {
            pose: self.pose(s),
            twist: self.spatial * rate,
            accel: self.spatial * accel,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    /// The twist ω of ẋ = ½·ω·x from central differences of a pose function.
    pub(crate) fn fd_twist(pose: impl Fn(f64) -> Pose, t: f64, h: f64) -> Motion {
        let (a, b) = (pose(t - h).into_inner(), pose(t + h).into_inner());
        let b = if a.real.coords.dot(&b.real.coords) < 0.0 {
            -b
        } else {
            b
        };
        let x = pose(t).into_inner();
        let x = if x.real.coords.dot(&a.real.coords) < 0.0 {
            -x
        } else {
            x
        };
        let xdot = (b - a) * (0.5 / h);
        udq::vector_parts(&(xdot * x.conjugate() * 2.0))
    }

    pub(crate) fn pose(p: [f64; 3], axis: [f64; 3], angle: f64) -> Pose {
        udq::from_position_rotation(
            Vector3::from(p),
            UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(Vector3::from(axis)),
                angle,
            ),
        )
    }

    fn close(a: &Pose, b: &Pose) -> f64 {
        let (a, b) = (
            udq::canonical(a).into_inner(),
            udq::canonical(b).into_inner(),
        );
        (a.real.coords - b.real.coords).norm() + (a.dual.coords - b.dual.coords).norm()
    }

    #[test]
    fn the_path_joins_the_two_poses_and_stays_on_one_screw() {
        let (a, b) = (
            pose([0.6, -0.4, 0.2], [0.2, 1.0, -0.3], 2.5),
            pose([0.3, -0.9, 0.5], [-1.0, 0.1, 0.4], 0.7),
        );
        let path = ScrewPath::between(&a, &b);
        assert!(close(&path.pose(0.0), &a) < 1e-15);
        assert!(close(&path.pose(1.0), &b) < 1e-14);
        // Halfway twice is the whole way: (x₀*x₁)^½ squared.
        let half = ScrewPath::between(&a, &path.pose(0.5));
        assert!(close(&half.pose(2.0), &b) < 1e-14);
        // The tip-frame twist is ṡ·ξ everywhere along the path.
        for s in [0.1, 0.4, 0.9] {
            let r = path.reference(s, 0.7, 0.0);
            let body = udq::adjoint_inv(&r.pose, &r.twist);
            assert!((body.to_vector() - path.body().to_vector() * 0.7).norm() < 1e-14);
        }
    }

    #[test]
    fn twist_and_acceleration_are_derivatives_of_the_pose_for_any_time_scaling() {
        let path = ScrewPath::between(
            &pose([0.6, -0.4, 0.2], [0.2, 1.0, -0.3], 2.5),
            &pose([0.3, -0.9, 0.5], [-1.0, 0.1, 0.4], 0.7),
        );
        // s(t) = sin(t) + t²/3: rate and acceleration both vary.
        let s = |t: f64| {
            (
                t.sin() + t * t / 3.0,
                t.cos() + 2.0 * t / 3.0,
                -t.sin() + 2.0 / 3.0,
            )
        };
        let at = |t: f64| {
            let (p, v, a) = s(t);
            path.reference(p, v, a)
        };
        for t in [0.05, 0.5, 1.1, 1.9] {
            let r = at(t);
            let fd = fd_twist(|t| at(t).pose, t, 1e-5);
            assert!((fd.to_vector() - r.twist.to_vector()).norm() < 1e-9, "{t}");
            let h = 1e-5;
            let fd_acc = (at(t + h).twist.to_vector() - at(t - h).twist.to_vector()) / (2.0 * h);
            assert!((fd_acc - r.accel.to_vector()).norm() < 1e-9, "{t}");
        }
    }

    #[test]
    fn a_pure_translation_moves_the_tip_point_in_a_straight_line() {
        let r = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let (p0, p1) = (Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.4, -0.2, 0.5));
        let path = ScrewPath::between(
            &udq::from_position_rotation(p0, r),
            &udq::from_position_rotation(p1, r),
        );
        assert_eq!(path.body().ang, Vector3::zeros());
        assert!((path.body().lin.norm() - (p1 - p0).norm()).abs() < 1e-15);
        let x = path.pose(0.25);
        assert!((udq::position(&x) - (p0 + (p1 - p0) * 0.25)).norm() < 1e-15);
        // The tip point's velocity ṡ·(p1 − p0).
        let v = path.reference(0.25, 2.0, 0.0).point().velocity;
        assert!((v - (p1 - p0) * 2.0).norm() < 1e-14);
    }
}
