//! Rigid-body inertia: the body form (mass, centre of mass, inertia about it) that
//! URDF files give, and the spatial form the dynamics algorithms multiply with.

use crate::screw::{Force, Motion};
use core::ops::{Add, AddAssign};
use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3};

/// Inertia of a rigid body in some frame F: mass [kg], centre of mass [m] in F, and
/// rotational inertia [kg·m²] about the centre of mass, in F's axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    /// Mass [kg].
    pub mass: f64,
    /// Centre of mass in F [m].
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, F's axes [kg·m²].
    pub inertia: Matrix3<f64>,
}

/// Spatial inertia about the origin of frame F (Featherstone): mass m [kg], first
/// moment h = m·c [kg·m] and rotational inertia about F's origin I_O [kg·m²].
/// Inertias about the same point add.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialInertia {
    /// Mass [kg].
    pub mass: f64,
    /// First mass moment m·c [kg·m].
    pub h: Vector3<f64>,
    /// Rotational inertia about the origin [kg·m²].
    pub i_o: Matrix3<f64>,
}

impl RigidBody {
    /// A massless body.
    pub const ZERO: Self = Self {
        mass: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        inertia: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// The same body described in frame G, where `g_from_f` is the pose of F in G.
    #[must_use]
    pub fn transformed(&self, g_from_f: &Isometry3<f64>) -> Self {
        let r = g_from_f.rotation.to_rotation_matrix().into_inner();
        Self {
            mass: self.mass,
            com: g_from_f.transform_point(&self.com.into()).coords,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// The body made of `self` and `other`, both given in the same frame.
    #[must_use]
    pub fn merged(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self {
                mass: 0.0,
                com: Vector3::zeros(),
                inertia: self.inertia + other.inertia,
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Self| {
            let d = b.com - com;
            b.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass
        };
        Self {
            mass,
            com,
            inertia: shift(self) + shift(other),
        }
    }

    /// The spatial inertia about the origin of the body's frame.
    ///
    /// The parallel-axis theorem: a 2 kg body with its centre of mass 0.5 m along x
    /// has, about the origin, 2 · 0.5² kg·m² more inertia about y and z, none more
    /// about x:
    ///
    /// ```
    /// # use model::inertia::RigidBody;
    /// # use nalgebra::{Matrix3, Vector3};
    /// let body = RigidBody {
    ///     mass: 2.0,
    ///     com: Vector3::new(0.5, 0.0, 0.0),
    ///     inertia: Matrix3::from_diagonal_element(0.1),
    /// };
    /// let s = body.spatial();
    /// assert_eq!(s.i_o, Matrix3::from_diagonal(&Vector3::new(0.1, 0.6, 0.6)));
    /// assert_eq!(s.h, Vector3::new(1.0, 0.0, 0.0));
    /// ```
    #[must_use]
    pub fn spatial(&self) -> SpatialInertia {
        let c = self.com;
        SpatialInertia {
            mass: self.mass,
            h: c * self.mass,
            i_o: self.inertia
                + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * self.mass,
        }
    }

    /// The spatial inertia about F's origin of this body after it has been displaced
    /// rigidly by rotation `r` and translation `t` (both in F).
    #[must_use]
    #[inline]
    pub fn displaced(&self, r: &Matrix3<f64>, t: &Vector3<f64>) -> SpatialInertia {
        let c = r * self.com + t;
        let m = self.mass;
        let i_c = r * self.inertia * r.transpose();
        SpatialInertia {
            mass: m,
            h: c * m,
            i_o: i_c + (Matrix3::from_diagonal_element(c.norm_squared()) - c * c.transpose()) * m,
        }
    }
}

impl SpatialInertia {
    /// The inertia of nothing.
    pub const ZERO: Self = Self {
        mass: 0.0,
        h: Vector3::new(0.0, 0.0, 0.0),
        i_o: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Momentum I·v [N·m·s ; N·s] of a body moving with `v` (same frame and point).
    #[must_use]
    #[inline]
    pub fn mul(&self, v: &Motion) -> Force {
        Force::new(
            self.i_o * v.ang + self.h.cross(&v.lin),
            v.lin * self.mass - self.h.cross(&v.ang),
        )
    }

    /// The 6×6 form [I_O, h×; (h×)ᵀ, m·1], mapping [ω; v₀] to [n; f] as [`Self::mul`] does.
    #[must_use]
    #[inline]
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let hx = self.h.cross_matrix();
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.i_o);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx.transpose());
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&Matrix3::from_diagonal_element(self.mass));
        m
    }
}

impl Add for SpatialInertia {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            i_o: self.i_o + o.i_o,
        }
    }
}

impl AddAssign for SpatialInertia {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn body() -> RigidBody {
        RigidBody {
            mass: 2.5,
            com: Vector3::new(0.1, -0.2, 0.05),
            inertia: Matrix3::new(
                0.03, 0.001, -0.002, 0.001, 0.02, 0.0005, -0.002, 0.0005, 0.01,
            ),
        }
    }

    #[test]
    fn kinetic_energy_does_not_depend_on_the_frame() {
        // ½ vᵀ I v is the same whether computed in F or in G.
        let b = body();
        let g_from_f = nalgebra::Isometry3::from_parts(
            Translation3::new(0.3, 1.0, -0.4),
            UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1),
        );
        let v_f = Motion::new(Vector3::new(0.2, -1.0, 0.5), Vector3::new(0.7, 0.1, -0.3));
        let v_g = crate::udq::adjoint(&crate::udq::Pose::from_isometry(&g_from_f), &v_f);
        let e_f = v_f.dot(&b.spatial().mul(&v_f));
        let e_g = v_g.dot(&b.transformed(&g_from_f).spatial().mul(&v_g));
        assert!((e_f - e_g).abs() < 1e-13, "{e_f} vs {e_g}");
        // displaced() is transformed() with the displacement expressed in F.
        let r = g_from_f.rotation.to_rotation_matrix().into_inner();
        let d = b.displaced(&r, &g_from_f.translation.vector);
        let t = b.transformed(&g_from_f).spatial();
        assert!((d.i_o - t.i_o).norm() < 1e-14 && (d.h - t.h).norm() < 1e-14);
    }

    #[test]
    fn the_matrix_form_maps_motion_to_momentum_as_mul_does() {
        let i = body().displaced(
            &UnitQuaternion::from_euler_angles(0.4, -0.2, 0.9)
                .to_rotation_matrix()
                .into_inner(),
            &Vector3::new(0.3, -0.1, 0.7),
        );
        let v = Motion::new(Vector3::new(0.2, -1.0, 0.5), Vector3::new(0.7, 0.1, -0.3));
        let by_matrix = i.to_matrix() * v.to_vector();
        assert!((by_matrix - i.mul(&v).to_vector()).amax() < 1e-15);
        assert_eq!(i.to_matrix(), i.to_matrix().transpose(), "symmetric");
    }

    #[test]
    fn merging_adds_spatial_inertias() {
        let a = body();
        let b = RigidBody {
            mass: 0.7,
            com: Vector3::new(-0.3, 0.4, 0.2),
            inertia: Matrix3::from_diagonal(&Vector3::new(0.004, 0.005, 0.006)),
        };
        let m = a.merged(&b).spatial();
        let s = a.spatial() + b.spatial();
        assert!((m.mass - s.mass).abs() < 1e-15);
        assert!((m.h - s.h).norm() < 1e-15);
        assert!((m.i_o - s.i_o).norm() < 1e-15);
    }
}
