//! Six-dimensional motion and force vectors (Featherstone's spatial algebra).
//!
//! A vector here carries no frame of its own: every function states the frame
//! and reference point its arguments share. In this crate that is the base
//! frame with its origin as reference point unless a doc comment says otherwise.

use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};
use nalgebra::{Vector3, Vector6};

/// A spatial motion vector [ω; v₀]: a twist, screw velocity or spatial acceleration.
///
/// `ang` is the angular part ω [rad/s, or rad/s² for accelerations]; `lin` is v₀
/// [m/s, or m/s²], the velocity of the body point instantaneously at the reference
/// point (not the velocity of any point the body carries along). As a pure dual
/// quaternion it reads ω + ε v₀; a unit line l + ε m is the motion with ω = l, v₀ = m.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Motion {
    /// Angular part ω.
    pub ang: Vector3<f64>,
    /// Linear part v₀ at the reference point.
    pub lin: Vector3<f64>,
}

/// A spatial force vector [n; f]: moment n [N·m] about the reference point and force f [N].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Force {
    /// Moment about the reference point.
    pub ang: Vector3<f64>,
    /// Force.
    pub lin: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Self = Self {
        ang: Vector3::new(0.0, 0.0, 0.0),
        lin: Vector3::new(0.0, 0.0, 0.0),
    };

    /// A motion from its angular and linear parts.
    #[must_use]
    pub const fn new(ang: Vector3<f64>, lin: Vector3<f64>) -> Self {
        Self { ang, lin }
    }

    /// The 6-vector [ω; v₀].
    #[must_use]
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z,
        )
    }

    /// The motion of a 6-vector [ω; v₀].
    #[must_use]
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self::new(v.fixed_rows::<3>(0).into(), v.fixed_rows::<3>(3).into())
    }

    /// Motion cross product `self ×ₘ m` (eq 12): the rate of change of `m` when it
    /// is carried along by a body moving with `self`.
    ///
    /// ```
    /// # use model::screw::Motion;
    /// # use nalgebra::Vector3;
    /// let a = Motion::new(Vector3::z(), Vector3::zeros());
    /// let b = Motion::new(Vector3::zeros(), Vector3::x());
    /// assert_eq!(a.cross(&b), Motion::new(Vector3::zeros(), Vector3::y()));
    /// ```
    #[must_use]
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion::new(
            self.ang.cross(&m.ang),
            self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
        )
    }

    /// Dual cross product `self ×* f`: the rate of change of force `f` carried by `self`.
    #[must_use]
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force::new(
            self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
            self.ang.cross(&f.lin),
        )
    }

    /// Power `self · f` [W] delivered by force `f` on a body moving with `self`.
    #[must_use]
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.ang.dot(&f.ang) + self.lin.dot(&f.lin)
    }

    /// The same motion seen at another reference point `p` (same axes): the
    /// velocity of the body point at `p`, ṗ = v₀ + ω × p.
    #[must_use]
    #[inline]
    pub fn at_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.lin + self.ang.cross(p)
    }

    /// Component-wise product with a diagonal gain [k_ω (3); k_v (3)].
    #[must_use]
    #[inline]
    pub fn scaled(&self, k: &Vector6<f64>) -> Motion {
        Motion::new(
            self.ang.component_mul(&k.fixed_rows::<3>(0)),
            self.lin.component_mul(&k.fixed_rows::<3>(3)),
        )
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.ang
            .iter()
            .chain(self.lin.iter())
            .all(|x| x.is_finite())
    }
}

impl Force {
    /// The zero force.
    pub const ZERO: Self = Self {
        ang: Vector3::new(0.0, 0.0, 0.0),
        lin: Vector3::new(0.0, 0.0, 0.0),
    };

    /// A force from its moment and linear parts.
    #[must_use]
    pub const fn new(ang: Vector3<f64>, lin: Vector3<f64>) -> Self {
        Self { ang, lin }
    }

    /// The 6-vector [n; f].
    #[must_use]
    #[inline]
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z,
        )
    }
}

macro_rules! vector_ops {
    ($t:ident) => {
        impl Add for $t {
            type Output = $t;
            #[inline]
            fn add(self, o: $t) -> $t {
                $t::new(self.ang + o.ang, self.lin + o.lin)
            }
        }
        impl Sub for $t {
            type Output = $t;
            #[inline]
            fn sub(self, o: $t) -> $t {
                $t::new(self.ang - o.ang, self.lin - o.lin)
            }
        }
        impl AddAssign for $t {
            #[inline]
            fn add_assign(&mut self, o: $t) {
                self.ang += o.ang;
                self.lin += o.lin;
            }
        }
        impl SubAssign for $t {
            #[inline]
            fn sub_assign(&mut self, o: $t) {
                self.ang -= o.ang;
                self.lin -= o.lin;
            }
        }
        impl Neg for $t {
            type Output = $t;
            #[inline]
            fn neg(self) -> $t {
                $t::new(-self.ang, -self.lin)
            }
        }
        impl Mul<f64> for $t {
            type Output = $t;
            #[inline]
            fn mul(self, s: f64) -> $t {
                $t::new(self.ang * s, self.lin * s)
            }
        }
    };
}
vector_ops!(Motion);
vector_ops!(Force);

#[cfg(test)]
mod tests {
    use super::*;

    fn m(a: [f64; 6]) -> Motion {
        Motion::from_vector(&Vector6::from_column_slice(&a))
    }

    #[test]
    fn cross_matches_the_6x6_matrix_of_eq_12() {
        let a = m([0.3, -1.2, 0.7, 2.0, 0.1, -0.4]);
        let b = m([-0.5, 0.2, 1.1, 0.3, -0.8, 0.9]);
        let mut x = nalgebra::Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&a.ang.cross_matrix());
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&a.lin.cross_matrix());
        x.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&a.ang.cross_matrix());
        assert!((a.cross(&b).to_vector() - x * b.to_vector()).norm() < 1e-15);
        // ×* is −(×)ᵀ
        let f = Force::new(b.ang, b.lin);
        let fx = -x.transpose()
            * Vector6::from_column_slice(&[f.ang.x, f.ang.y, f.ang.z, f.lin.x, f.lin.y, f.lin.z]);
        let cf = a.cross_force(&f);
        assert!(
            (Vector6::from_column_slice(&[
                cf.ang.x, cf.ang.y, cf.ang.z, cf.lin.x, cf.lin.y, cf.lin.z
            ]) - fx)
                .norm()
                < 1e-15
        );
    }

    #[test]
    fn power_is_invariant_under_the_cross_products() {
        // (a × m) · f + m · (a ×* f) = 0 for all a, m, f.
        let a = m([0.3, -1.2, 0.7, 2.0, 0.1, -0.4]);
        let b = m([-0.5, 0.2, 1.1, 0.3, -0.8, 0.9]);
        let f = Force::new(Vector3::new(1.0, 2.0, -3.0), Vector3::new(0.5, -0.1, 0.2));
        assert!((a.cross(&b).dot(&f) + b.dot(&a.cross_force(&f))).abs() < 1e-14);
    }
}
