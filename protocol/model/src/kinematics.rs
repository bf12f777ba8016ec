//! Screw-based kinematics (eq 18-21, 38): forward kinematics (eq 18, a product of joint
//! screw displacements), the joint screws, the screw Jacobian and its time derivative, and
//! the tip-point Jacobian. Everything is in the base frame B; screw quantities use B's origin as
//! reference point, tip-point quantities use the tip frame's origin.
//!
//! [`Chain::forward_kinematics`] is eq 18 as it stands, a product of unit dual
//! quaternions. [`Chain::kinematics`], which the control law and the dynamics step on,
//! evaluates the same chain by composing the bodies' axis frames as rotation matrices:
//! joint i's screw (eq 20) is the z axis of its axis frame through that frame's origin,
//! ŝᵢ = (zᵢ, pᵢ × zᵢ), and the dynamics needs each body's rotation matrix anyway. Turning
//! a frame about its own z axis mixes two columns, where a dual-quaternion product and a
//! screw's adjoint take about twice the arithmetic. `tests/kinematics.rs` holds the
//! screws, poses and tip pose to eq 18-21 in dual quaternions.

use crate::chain::{Chain, JointKind};
use crate::screw::Motion;
use crate::udq::Pose;
use nalgebra::{
    DualQuaternion, Isometry3, IsometryMatrix3, Matrix3, Quaternion, Rotation3, SMatrix, SVector,
    Translation3, UnitQuaternion, Vector3,
};

/// The kinematic state of a chain at joint positions q.
#[derive(Clone, Copy, Debug)]
pub struct Kinematics<const N: usize> {
    /// Joint screws ŝᵢ = Ad(δ₁⋯δᵢ₋₁)·ŝᵢ₀ at q (eq 20): the columns of the screw Jacobian.
    pub screws: [Motion; N],
    /// Pose in B of each body's axis frame ([`Chain::axis_bodies`] are given in them).
    pub frames: [IsometryMatrix3<f64>; N],
    /// Pose of the tip frame E in B; [`Kinematics::pose`] gives it as x_c (eq 18).
    pub tip: IsometryMatrix3<f64>,
}

/// The screw displacement δ = exp(q/2·ŝ₀) of a joint with unit zero-configuration screw ŝ₀.
#[inline]
fn displacement(kind: JointKind, s0: &Motion, q: f64) -> Pose {
    let (real, dual) = match kind {
        JointKind::Revolute => {
            let (s, c) = libm::sincos(0.5 * q);
            (
                Quaternion::from_parts(c, s0.ang * s),
                Quaternion::from_parts(0.0, s0.lin * s),
            )
        }
        JointKind::Prismatic => (
            Quaternion::from_parts(1.0, Vector3::zeros()),
            Quaternion::from_parts(0.0, s0.lin * (0.5 * q)),
        ),
    };
    Pose::new_unchecked(DualQuaternion::from_real_and_dual(real, dual))
}

/// `r` turned about its own z axis by the angle whose sine and cosine are `(s, c)`: r·Rz.
#[inline]
fn turn_about_z(r: &mut Matrix3<f64>, (s, c): (f64, f64)) {
    for row in 0..3 {
        let (x, y) = (r[(row, 0)], r[(row, 1)]);
        r[(row, 0)] = c * x + s * y;
        r[(row, 1)] = c * y - s * x;
    }
}

/// All zeros, the frames' starting value before the kinematics fill them in: zeroing
/// takes fewer instructions than copying identities (its rotation is not a rotation).
const UNFILLED: IsometryMatrix3<f64> = IsometryMatrix3::from_parts(
    Translation3::new(0.0, 0.0, 0.0),
    Rotation3::from_matrix_unchecked(Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
);

impl<const N: usize> Chain<N> {
    /// Tip pose x_c in B at joint positions q (eq 18).
    ///
    /// The pendulum of [`Chain::new`] turned a quarter turn about y: its tip, 1 m along x
    /// at q = 0, is 1 m below the base (a turn about y takes x to −z):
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
    /// # use nalgebra::{SVector, UnitQuaternion};
    /// let x = pendulum.forward_kinematics(&SVector::from([core::f64::consts::FRAC_PI_2]));
    /// assert!((model::udq::position(&x) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
    /// let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), core::f64::consts::FRAC_PI_2);
    /// assert!(x.rotation().angle_to(&turn) < 1e-15);
    /// ```
    #[must_use]
    pub fn forward_kinematics(&self, q: &SVector<f64, N>) -> Pose {
        let mut x = Pose::identity();
        for i in 0..N {
            x *= displacement(self.joints()[i].kind, &self.screws0()[i], q[i]);
        }
        x * self.tip0()
    }

    /// Joint screws, body axis frames and tip pose at joint positions q.
    ///
    /// At q = π/2 the pendulum of [`Chain::new`] turning at 1 rad/s moves its tip (at
    /// (0, 0, −1) m) with ω × p = (−1, 0, 0) m/s; its screw about the base origin has no
    /// linear part, the axis passing through it:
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
    /// # use nalgebra::SVector;
    /// let k = pendulum.kinematics(&SVector::from([core::f64::consts::FRAC_PI_2]));
    /// let j = k.point_jacobian();
    /// let expected = [0.0, 1.0, 0.0, -1.0, 0.0, 0.0];
    /// assert!(j.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-15), "{j}");
    /// assert!(k.jacobian().fixed_rows::<3>(3).norm() < 1e-15);
    /// assert!((k.twist(&SVector::from([1.0])).ang - Vector3::y()).norm() < 1e-15);
    /// ```
    #[must_use]
    pub fn kinematics(&self, q: &SVector<f64, N>) -> Kinematics<N> {
        // Filled in place: the result is large (N screws and N frames), so no copies.
        let mut k = Kinematics {
            screws: [Motion::ZERO; N],
            frames: [UNFILLED; N],
            tip: UNFILLED,
        };
        // The joints' sines and cosines first: none waits for the frames' chain of products.
        let turns: [(f64, f64); N] = core::array::from_fn(|i| match self.joints()[i].kind {
            JointKind::Revolute => libm::sincos(q[i]),
            JointKind::Prismatic => (0.0, 1.0),
        });
        let mut frame = IsometryMatrix3::identity();
        for i in 0..N {
            frame *= self.axis_frames0()[i];
            let z = frame.rotation.matrix().column(2).into_owned();
            let p = &mut frame.translation.vector;
            match self.joints()[i].kind {
                JointKind::Revolute => {
                    k.screws[i] = Motion::new(z, p.cross(&z));
                    // Turned about its own axis, the matrix stays a rotation.
                    turn_about_z(frame.rotation.matrix_mut_unchecked(), turns[i]);
                }
                JointKind::Prismatic => {
                    k.screws[i] = Motion::new(Vector3::zeros(), z);
                    *p += z * q[i];
                }
            }
            k.frames[i] = frame;
        }
        k.tip = frame * self.axis_tip();
        k
    }
}

impl<const N: usize> Kinematics<N> {
    /// Tip pose x_c = δ₁⋯δₙ·x_c0 (eq 18) as a unit dual quaternion.
    #[must_use]
    pub fn pose(&self) -> Pose {
        Pose::from_isometry(&Isometry3::from_parts(
            self.tip.translation,
            UnitQuaternion::from_rotation_matrix(&self.tip.rotation),
        ))
    }

    /// Tip position in B [m].
    #[must_use]
    pub fn position(&self) -> Vector3<f64> {
        self.tip.translation.vector
    }

    /// Screw Jacobian (eq 19), 6×N, rows [ω; v₀]: the tip's screw velocity is J·q̇.
    #[must_use]
    pub fn jacobian(&self) -> SMatrix<f64, 6, N> {
        SMatrix::from_fn(|r, c| {
            let s = &self.screws[c];
            if r < 3 { s.ang[r] } else { s.lin[r - 3] }
        })
    }

    /// Screw velocity of the tip ω̂ = J·q̇ [rad/s; m/s].
    #[must_use]
    pub fn twist(&self, qd: &SVector<f64, N>) -> Motion {
        let mut v = Motion::ZERO;
        for i in 0..N {
            v += self.screws[i] * qd[i];
        }
        v
    }

    /// Time derivative of the screw Jacobian (eq 38): column i is ω̂ᵢ ×ₘ ŝᵢ with ω̂ᵢ the
    /// screw velocity of body i.
    #[must_use]
    pub fn jacobian_dot(&self, qd: &SVector<f64, N>) -> SMatrix<f64, 6, N> {
        let mut jd = SMatrix::<f64, 6, N>::zeros();
        let mut v = Motion::ZERO;
        for i in 0..N {
            v += self.screws[i] * qd[i];
            let c = v.cross(&self.screws[i]).to_vector();
            jd.set_column(i, &c);
        }
        jd
    }

    /// J̇·q̇: the tip's spatial acceleration when q̈ = 0 [rad/s²; m/s²].
    #[must_use]
    pub fn jdot_qd(&self, qd: &SVector<f64, N>) -> Motion {
        let mut v = Motion::ZERO;
        let mut a = Motion::ZERO;
        for i in 0..N {
            let sq = self.screws[i] * qd[i];
            a += v.cross(&sq);
            v += sq;
        }
        a
    }

    /// Tip-point ("hybrid") Jacobian, 6×N, rows [ω; ṗ]: ṗ is the velocity of the tip
    /// frame's origin p, ṗ = v₀ + ω × p.
    #[must_use]
    pub fn point_jacobian(&self) -> SMatrix<f64, 6, N> {
        let p = self.position();
        SMatrix::from_fn(|r, c| {
            let s = &self.screws[c];
            if r < 3 {
                s.ang[r]
            } else {
                s.at_point(&p)[r - 3]
            }
        })
    }

    /// Tip-point acceleration bias [ω̇; p̈] at q̈ = 0 (eq 23-24):
    /// ω̇ = (J̇q̇)_ω and p̈ = (J̇q̇)_v₀ + (J̇q̇)_ω × p + ω × ṗ.
    #[must_use]
    pub fn point_jdot_qd(&self, qd: &SVector<f64, N>) -> Motion {
        let p = self.position();
        let v = self.twist(qd);
        let a = self.jdot_qd(qd);
        Motion::new(a.ang, a.at_point(&p) + v.ang.cross(&v.at_point(&p)))
    }
}
