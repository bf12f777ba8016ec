//! Unit dual quaternions as poses and screw displacements (eq 7-16, 37).
//!
//! A pose is x = r + ε·½·t·r (nalgebra's [`UnitDualQuaternion`]): the rotation r
//! followed by the translation t [m], both in the frame the pose is expressed in.
//! This module adds what nalgebra lacks: the screw exponential and logarithm and
//! the adjoint action on motion vectors.

use crate::screw::Motion;
use nalgebra::{DualQuaternion, Quaternion, UnitDualQuaternion, UnitQuaternion, Vector3};

/// A rigid pose (or displacement) as a unit dual quaternion x = r + ε·½·t·r.
pub type Pose = UnitDualQuaternion<f64>;

/// Below this squared angle [rad²] `exp` and `log` switch to Taylor series;
/// the truncation error there is below 1e-17 relative.
const SMALL_ANGLE_SQ: f64 = 1e-4;

/// A pose from a position [m] and an orientation, both in the reference frame.
#[must_use]
pub fn from_position_rotation(p: Vector3<f64>, r: UnitQuaternion<f64>) -> Pose {
    Pose::from_parts(p.into(), r)
}

/// Position t [m] of a pose: t = 2·d·r*.
#[must_use]
#[inline]
pub fn position(x: &Pose) -> Vector3<f64> {
    let dq = x.as_ref();
    (dq.dual * dq.real.conjugate()).vector() * 2.0
}

/// A rotation's components in the order (w, x, y, z): the wire's and the files' order
/// (nalgebra's `coords` are (x, y, z, w)).
///
/// ```
/// # use nalgebra::{UnitQuaternion, Vector3};
/// let half_turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), core::f64::consts::PI);
/// let [w, x, y, z] = model::udq::wxyz(&half_turn);
/// assert!(w.abs() < 1e-15 && x == 0.0 && y == 0.0 && (z - 1.0).abs() < 1e-15);
/// ```
#[must_use]
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The same pose with a non-negative real scalar (x and −x are the same pose).
#[must_use]
pub fn canonical(x: &Pose) -> Pose {
    if x.as_ref().real.w < 0.0 {
        Pose::new_unchecked(-x.into_inner())
    } else {
        *x
    }
}

/// Screw exponential (eq 13-15): exp(ξ/2) for ξ = θ̂·ŝ = [θ·l ; θ·m + d·l], a motion
/// vector in the reference frame: rotation θ [rad] about, and translation d [m] along,
/// the line l + ε·m. Finite and exact for every finite ξ, including θ = 0.
///
/// ```
/// # use model::{screw::Motion, udq};
/// # use nalgebra::Vector3;
/// // A quarter turn about the z axis through (1, 0, 0) moves the origin to (1, -1, 0).
/// let l = Vector3::z();
/// let m = Vector3::new(1.0, 0.0, 0.0).cross(&l);
/// let x = udq::exp(&(Motion::new(l, m) * core::f64::consts::FRAC_PI_2));
/// assert!((udq::position(&x) - Vector3::new(1.0, -1.0, 0.0)).norm() < 1e-15);
/// ```
#[must_use]
pub fn exp(xi: &Motion) -> Pose {
    let (a, b) = (&xi.ang, &xi.lin);
    let theta_sq = a.norm_squared();
    let theta = libm::sqrt(theta_sq);
    let (sin_half, cos_half) = libm::sincos(0.5 * theta);
    // s = sin(θ/2)/θ, k = (cos(θ/2)/2 − s)/θ², both smooth at θ = 0.
    let (s, k) = if theta_sq < SMALL_ANGLE_SQ {
        (
            0.5 - theta_sq / 48.0 + theta_sq * theta_sq / 3840.0,
            -1.0 / 24.0 + theta_sq / 960.0 - theta_sq * theta_sq / 107_520.0,
        )
    } else {
        let s = sin_half / theta;
        (s, (0.5 * cos_half - s) / theta_sq)
    };
    let ab = a.dot(b);
    let real = Quaternion::from_parts(cos_half, a * s);
    let dual = Quaternion::from_parts(-0.5 * ab * s, b * s + a * (k * ab));
    Pose::new_unchecked(DualQuaternion::from_real_and_dual(real, dual))
}

/// Screw logarithm (eq 37): 2·ln x = [θ·l ; θ·m + d·l], the motion vector whose
/// [`exp`] is x, with θ ∈ [0, π]. The sign of x is fixed first (the double cover: x
/// and −x give the same result). Finite and exact at θ = 0, for tiny θ, at θ = π and
/// for pure translations (2·ln x = [0 ; t]).
///
/// ```
/// # use model::udq;
/// # use nalgebra::{UnitQuaternion, Vector3};
/// let x = udq::from_position_rotation(Vector3::new(0.1, 0.2, 0.3), UnitQuaternion::identity());
/// let xi = udq::log(&x);
/// assert_eq!(xi.ang, Vector3::zeros());
/// assert!((xi.lin - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-16);
/// ```
#[must_use]
pub fn log(x: &Pose) -> Motion {
    let x = canonical(x);
    let r = &x.as_ref().real;
    let w = r.w;
    let v = r.vector().into_owned();
    let n = v.norm(); // sin(θ/2)
    let theta = 2.0 * libm::atan2(n, w);
    let a = if n > 0.0 {
        v * (theta / n)
    } else {
        v * (2.0 / w)
    };
    let t = position(&x);
    let theta_sq = theta * theta;
    // β = (1 − (θ/2)·cot(θ/2)) / θ², from V⁻¹ = I − ½[a]× + β[a]×², smooth at θ = 0.
    let beta = if theta_sq < SMALL_ANGLE_SQ {
        1.0 / 12.0 + theta_sq / 720.0 + theta_sq * theta_sq / 30_240.0
    } else {
        (1.0 - 0.5 * theta * w / n) / theta_sq
    };
    let at = a.cross(&t);
    Motion::new(a, t - at * 0.5 + a.cross(&at) * beta)
}

/// Adjoint action (eq 11): Ad(x)·ŝ = x·ŝ·x*, the motion ŝ given in frame m re-expressed
/// in frame n when x = ⁿxₘ (reference point moved to n's origin).
#[must_use]
#[inline]
pub fn adjoint(x: &Pose, s: &Motion) -> Motion {
    let r = x.rotation();
    let ang = r * s.ang;
    Motion::new(ang, r * s.lin + position(x).cross(&ang))
}

/// Ad(x*)·ŝ = x*·ŝ·x: the inverse of [`adjoint`].
#[must_use]
#[inline]
pub fn adjoint_inv(x: &Pose, s: &Motion) -> Motion {
    let r = x.rotation();
    let t = position(x);
    Motion::new(
        r.inverse_transform_vector(&s.ang),
        r.inverse_transform_vector(&(s.lin - t.cross(&s.ang))),
    )
}

/// The motion ŝ as the pure dual quaternion ω + ε·v₀.
#[must_use]
pub fn to_pure(s: &Motion) -> DualQuaternion<f64> {
    DualQuaternion::from_real_and_dual(
        Quaternion::from_parts(0.0, s.ang),
        Quaternion::from_parts(0.0, s.lin),
    )
}

/// The vector parts of a dual quaternion as a motion (its scalar parts dropped).
#[must_use]
pub fn vector_parts(x: &DualQuaternion<f64>) -> Motion {
    Motion::new(x.real.vector().into_owned(), x.dual.vector().into_owned())
}

/// True when all eight components are finite.
#[must_use]
pub fn is_finite(x: &Pose) -> bool {
    let dq = x.as_ref();
    dq.real
        .coords
        .iter()
        .chain(dq.dual.coords.iter())
        .all(|c| c.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Matrix6, Translation3, Vector6};
    use proptest::prelude::*;

    fn adjoint_matrix(iso: &Isometry3<f64>) -> Matrix6<f64> {
        let r = iso.rotation.to_rotation_matrix().into_inner();
        let t = iso.translation.vector;
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(t.cross_matrix() * r));
        m
    }

    fn close(a: &Pose, b: &Pose, tol: f64) -> bool {
        // x and −x are the same pose.
        let (a, b) = (a.into_inner(), b.into_inner());
        let d = |s: f64| {
            (a.real.coords - b.real.coords * s).norm() + (a.dual.coords - b.dual.coords * s).norm()
        };
        d(1.0).min(d(-1.0)) < tol
    }

    fn pose_strategy() -> impl Strategy<Value = Pose> {
        // Angles concentrated on the hard cases: 0, tiny, near π, π, plus uniform.
        let angle = prop_oneof![
            Just(0.0),
            Just(1e-12),
            Just(1e-7),
            Just(1e-3),
            Just(core::f64::consts::PI),
            Just(core::f64::consts::PI - 1e-9),
            Just(core::f64::consts::PI - 1e-4),
            0.0..core::f64::consts::PI,
        ];
        let axis = (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("non-zero axis", |(x, y, z)| x * x + y * y + z * z > 1e-4);
        let trans = prop_oneof![
            Just((0.0, 0.0, 0.0)),
            (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64)
        ];
        (angle, axis, trans, any::<bool>()).prop_map(|(th, (ax, ay, az), (tx, ty, tz), neg)| {
            let axis = nalgebra::Unit::new_normalize(Vector3::new(ax, ay, az));
            let x = from_position_rotation(
                Vector3::new(tx, ty, tz),
                UnitQuaternion::from_axis_angle(&axis, th),
            );
            if neg {
                Pose::new_unchecked(-x.into_inner())
            } else {
                x
            }
        })
    }

    fn motion_strategy() -> impl Strategy<Value = Motion> {
        prop::array::uniform6(-3.0..3.0f64)
            .prop_map(|a| Motion::from_vector(&Vector6::from_column_slice(&a)))
    }

    proptest! {
        #[test]
        fn exp_of_log_is_the_pose(x in pose_strategy()) {
            let xi = log(&x);
            prop_assert!(xi.is_finite());
            prop_assert!(xi.ang.norm() <= core::f64::consts::PI + 1e-12);
            prop_assert!(close(&exp(&xi), &x, 1e-13), "{:?} -> {:?}", x, exp(&xi));
        }

        #[test]
        fn log_ignores_the_double_cover(x in pose_strategy()) {
            let neg = Pose::new_unchecked(-x.into_inner());
            let (a, b) = (log(&x), log(&neg));
            // At θ = π exactly both signs are valid and give ±l; elsewhere identical.
            if x.as_ref().real.w.abs() > 1e-12 {
                prop_assert_eq!(a, b);
            }
        }

        #[test]
        fn log_of_exp_is_the_motion(xi in motion_strategy()) {
            // Within the principal range θ < π, log inverts exp.
            prop_assume!(xi.ang.norm() < core::f64::consts::PI - 1e-6);
            let back = log(&exp(&xi));
            prop_assert!((back.to_vector() - xi.to_vector()).norm() < 1e-12);
        }

        #[test]
        fn adjoint_is_the_6x6_adjoint_of_the_isometry(x in pose_strategy(), s in motion_strategy()) {
            let m = adjoint_matrix(&x.to_isometry());
            prop_assert!((adjoint(&x, &s).to_vector() - m * s.to_vector()).norm() < 1e-12);
            // ... is x·ŝ·x* as a dual quaternion product (eq 11) ...
            let prod = x.into_inner() * to_pure(&s) * x.conjugate().into_inner();
            prop_assert!((vector_parts(&prod).to_vector() - m * s.to_vector()).norm() < 1e-12);
            prop_assert!(prod.real.w.abs() < 1e-12 && prod.dual.w.abs() < 1e-12);
            // ... and adjoint_inv undoes it.
            prop_assert!((adjoint_inv(&x, &adjoint(&x, &s)).to_vector() - s.to_vector()).norm() < 1e-12);
        }

        #[test]
        fn composition_and_conjugation(a in pose_strategy(), b in pose_strategy(), s in motion_strategy()) {
            // Ad is a homomorphism: Ad(a·b) = Ad(a)·Ad(b).
            let ab = adjoint(&(a * b), &s);
            let a_b = adjoint(&a, &adjoint(&b, &s));
            prop_assert!((ab.to_vector() - a_b.to_vector()).norm() < 1e-12);
            // x·x* = 1, and the conjugate is the inverse isometry.
            prop_assert!(close(&(a * a.conjugate()), &Pose::identity(), 1e-14));
            let inv = a.to_isometry().inverse();
            prop_assert!(close(&a.conjugate(), &Pose::from_isometry(&inv), 1e-13));
            // Composition matches isometry composition.
            let iso = a.to_isometry() * b.to_isometry();
            prop_assert!(close(&(a * b), &Pose::from_isometry(&iso), 1e-13));
            // exp of the adjoint screw is the conjugated displacement: exp(Ad(a)ξ) = a·exp(ξ)·a*.
            let lhs = exp(&adjoint(&a, &s));
            let rhs = a * exp(&s) * a.conjugate();
            prop_assert!(close(&lhs, &rhs, 1e-12));
        }

        #[test]
        fn isometry_round_trip(x in pose_strategy()) {
            let iso = x.to_isometry();
            prop_assert!(close(&Pose::from_isometry(&iso), &x, 1e-14));
            prop_assert!((position(&x) - iso.translation.vector).norm() < 1e-14);
        }
    }

    #[test]
    fn log_is_exact_at_the_identity_and_for_translations() {
        assert_eq!(log(&Pose::identity()), Motion::ZERO);
        let t = Vector3::new(0.3, -0.2, 1.5);
        let x = Pose::from_parts(Translation3::from(t), UnitQuaternion::identity());
        let xi = log(&x);
        assert_eq!(xi.ang, Vector3::zeros());
        assert!((xi.lin - t).norm() <= 1e-16);
    }

    #[test]
    fn log_of_a_half_turn_has_angle_pi() {
        let r = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), core::f64::consts::PI);
        let x = from_position_rotation(Vector3::new(0.0, 0.0, 1.0), r);
        let xi = log(&x);
        assert!((xi.ang.norm() - core::f64::consts::PI).abs() < 1e-15);
        assert!(close(&exp(&xi), &x, 1e-15));
    }

    #[test]
    fn tiny_rotations_keep_their_axis() {
        // A 1e-10 rad turn about x with a translation: the axis must stay x.
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 1e-10);
        let x = from_position_rotation(Vector3::new(0.0, 1.0, 0.0), r);
        let xi = log(&x);
        assert!((xi.ang - Vector3::new(1e-10, 0.0, 0.0)).norm() < 1e-25);
        assert!((xi.lin - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-10);
    }

    #[test]
    fn pitch_of_a_screw_is_recovered() {
        // θ = 1 rad about z through (0, 1, 0), d = 0.5 m along z.
        let l = Vector3::z();
        let m = Vector3::new(0.0, 1.0, 0.0).cross(&l);
        let xi = Motion::new(l, m + l * 0.5);
        let x = exp(&xi);
        let back = log(&x);
        assert!((back.to_vector() - xi.to_vector()).norm() < 1e-15);
        // d = l · t
        assert!((position(&x).z - 0.5).abs() < 1e-15);
    }
}
