//! Forward dynamics by the articulated-body algorithm (Featherstone, RBDA Table 7.1).
//!
//! Written on purpose in link-local frames with Plücker transforms, independent of the
//! controller's base-frame CRBA/RNEA, so the two implementations check each other.
//! Spatial vectors are `Vector6` [angular; linear] in the frame of the body named
//! by the variable; articulated inertias are 6×6 in the same frames.

use model::{Chain, JointKind};
use nalgebra::{Matrix3, Matrix6, SVector, UnitQuaternion, Vector3, Vector6};

/// A Plücker transform from frame λ (parent) to frame i (child): `e` rotates λ
/// coordinates into i coordinates, `p` is i's origin in λ coordinates [m].
#[derive(Clone, Copy, Debug)]
struct Xform {
    e: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Xform {
    /// Motion vector from λ to i coordinates: [E ω ; E (v − p × ω)].
    #[inline]
    fn motion(&self, m: &Vector6<f64>) -> Vector6<f64> {
        let (w, v) = split(m);
        join(&(self.e * w), &(self.e * (v - self.p.cross(&w))))
    }

    /// Force vector from i to λ coordinates (the dual transpose): [Eᵀn + p × Eᵀf ; Eᵀf].
    #[inline]
    fn force_to_parent(&self, f: &Vector6<f64>) -> Vector6<f64> {
        let (n, f) = split(f);
        let (n, f) = (self.e.tr_mul(&n), self.e.tr_mul(&f));
        join(&(n + self.p.cross(&f)), &f)
    }

    /// Articulated inertia from i to λ coordinates: Xᵀ·I·X. With I = [A B; Bᵀ C] (A and C
    /// symmetric) and its blocks rotated to λ axes (A', B', C'), the result is
    /// [A' + p×B'ᵀ − B''p×, B''; B''ᵀ, C'] with B'' = B' + p×C'; the skew products are cross
    /// products and the symmetric blocks are rotated by their upper triangles.
    fn inertia_to_parent(&self, i: &Matrix6<f64>) -> Matrix6<f64> {
        let e = &self.e;
        let a = rotate_symmetric(e, &i.fixed_view::<3, 3>(0, 0).into_owned());
        let b = e.tr_mul(&(i.fixed_view::<3, 3>(0, 3) * e));
        let c = rotate_symmetric(e, &i.fixed_view::<3, 3>(3, 3).into_owned());
        let p = &self.p;
        // B'' = B' + p×C' (column by column), then A'' = A' + p×B'ᵀ − B''p× (symmetric).
        let b2 = Matrix3::from_fn(|r, k| b[(r, k)] + cross_row(p, &c.column(k).into_owned(), r));
        let mut out = Matrix6::zeros();
        for k in 0..3 {
            let bt = b.row(k).transpose();
            for r in 0..=k {
                // (p×B'ᵀ)[r][k] = (p × B'ᵀ column k)[r]; (B''p×)[r][k] = (B'' row r × p)[k].
                let b2r = b2.row(r).transpose();
                let v = a[(r, k)] + cross_row(p, &bt, r) - cross_row(&b2r, p, k);
                out[(r, k)] = v;
                out[(k, r)] = v;
            }
        }
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&b2);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&b2.transpose());
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&c);
        out
    }
}

/// Component `r` of `a × b`.
#[inline]
fn cross_row(a: &Vector3<f64>, b: &Vector3<f64>, r: usize) -> f64 {
    let (j, k) = ((r + 1) % 3, (r + 2) % 3);
    a[j] * b[k] - a[k] * b[j]
}

/// Eᵀ·S·E of a symmetric S, by its upper triangle.
#[inline]
fn rotate_symmetric(e: &Matrix3<f64>, s: &Matrix3<f64>) -> Matrix3<f64> {
    let se = s * e;
    let mut out = Matrix3::zeros();
    for k in 0..3 {
        for r in 0..=k {
            let v = e.column(r).dot(&se.column(k));
            out[(r, k)] = v;
            out[(k, r)] = v;
        }
    }
    out
}

#[inline]
fn split(v: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (v.fixed_rows::<3>(0).into(), v.fixed_rows::<3>(3).into())
}

#[inline]
fn join(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Spatial motion cross product [ω × m_ω ; ω × m_v + v × m_ω].
#[inline]
fn crm(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let ((w, u), (mw, mv)) = (split(v), split(m));
    join(&w.cross(&mw), &(w.cross(&mv) + u.cross(&mw)))
}

/// Spatial force cross product [ω × n + v × f ; ω × f].
#[inline]
fn crf(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let ((w, u), (n, f)) = (split(v), split(f));
    join(&(w.cross(&n) + u.cross(&f)), &w.cross(&f))
}

/// A joint whose articulated inertia along its axis vanishes: the bodies beyond it
/// are massless, so its acceleration is undefined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("joint {joint}: articulated inertia along the axis is zero (massless bodies beyond it)")]
pub struct Singular {
    /// Index of the joint, base → tip from 0.
    pub joint: usize,
}

/// The chain in the form the articulated-body algorithm wants: per body its joint
/// origin, joint axis and 6×6 spatial inertia, all in the body's own frame.
#[derive(Clone, Debug)]
pub struct ArticulatedBodies<const N: usize> {
    origins: [(UnitQuaternion<f64>, Vector3<f64>); N],
    kinds: [JointKind; N],
    axes: [Vector3<f64>; N],
    inertias: [Matrix6<f64>; N],
    gravity: Vector3<f64>,
}

impl<const N: usize> ArticulatedBodies<N> {
    /// The articulated-body form of a chain (its joints, bodies and gravity).
    #[must_use]
    pub fn new(chain: &Chain<N>) -> Self {
        let joints = chain.joints();
        Self {
            origins: core::array::from_fn(|i| {
                (
                    joints[i].origin.rotation,
                    joints[i].origin.translation.vector,
                )
            }),
            kinds: core::array::from_fn(|i| joints[i].kind),
            axes: core::array::from_fn(|i| joints[i].axis),
            inertias: core::array::from_fn(|i| {
                let b = &chain.bodies()[i];
                let h = b.com * b.mass;
                let hx = h.cross_matrix();
                let mut m = Matrix6::zeros();
                m.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(b.inertia + hx * b.com.cross_matrix().transpose()));
                m.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
                m.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx.transpose());
                m.fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&Matrix3::from_diagonal_element(b.mass));
                m
            }),
            gravity: *chain.gravity(),
        }
    }

    /// Joint accelerations q̈ [rad/s² or m/s²] under joint torques τ [N·m or N] at
    /// positions q and velocities q̇ (no friction: the caller adds it to τ).
    pub fn forward_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Singular> {
        self.forward_dynamics_with_armature(q, qd, tau, &SVector::zeros())
    }

    /// The accelerations q̈ of (H(q) + diag(armature))·q̈ = τ − C(q,q̇)·q̇ − G(q), with
    /// `armature` ≥ 0 [kg·m² or kg]: an inertia each joint feels along its own axis only (a
    /// rotor's, or an implicit integrator's h·∂τ/∂q̇), which ABA adds to the joint's D exactly.
    pub fn forward_dynamics_with_armature(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
        armature: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Singular> {
        let mut xf = [Xform {
            e: Matrix3::identity(),
            p: Vector3::zeros(),
        }; N];
        let mut v = [Vector6::zeros(); N];
        let mut c = [Vector6::zeros(); N];
        let mut pa = [Vector6::zeros(); N];

        // Pass 1, base → tip: transforms, velocities, velocity-product accelerations.
        for i in 0..N {
            let (r0, t0) = &self.origins[i];
            let axis = self.axes[i];
            let (r, t) = match self.kinds[i] {
                JointKind::Revolute => (r0 * UnitQuaternion::from_scaled_axis(axis * q[i]), *t0),
                JointKind::Prismatic => (*r0, t0 + r0 * (axis * q[i])),
            };
            xf[i] = Xform {
                e: r.to_rotation_matrix().into_inner().transpose(),
                p: t,
            };
            let vj = self.motion_subspace(i) * qd[i];
            v[i] = vj;
            if i > 0 {
                v[i] += xf[i].motion(&v[i - 1]);
            }
            c[i] = crm(&v[i], &vj);
            pa[i] = crf(&v[i], &(self.inertias[i] * v[i]));
        }

        // Pass 2, tip → base: articulated inertias and bias forces, each body's own plus
        // what its child hands on.
        let mut u = [Vector6::zeros(); N];
        let mut d = [0.0; N];
        let mut uu = [0.0; N];
        let mut child = Matrix6::zeros();
        for i in (0..N).rev() {
            let ia = self.inertias[i] + child;
            let axis = &self.axes[i];
            // U = I·S and D = Sᵀ·U for S = [axis; 0] (revolute) or [0; axis] (prismatic).
            let (first, s_dot) = match self.kinds[i] {
                JointKind::Revolute => (0, pa[i].fixed_rows::<3>(0).dot(axis)),
                JointKind::Prismatic => (3, pa[i].fixed_rows::<3>(3).dot(axis)),
            };
            u[i] = ia.fixed_columns::<3>(first) * axis;
            d[i] = u[i].fixed_rows::<3>(first).dot(axis) + armature[i];
            // Also refuses NaN.
            if d[i].is_nan() || d[i] <= 0.0 {
                return Err(Singular { joint: i });
            }
            uu[i] = tau[i] - s_dot;
            if i > 0 {
                let i_a = downdate(&ia, &u[i], d[i]);
                let p_a = pa[i] + i_a * c[i] + u[i] * (uu[i] / d[i]);
                child = xf[i].inertia_to_parent(&i_a);
                pa[i - 1] += xf[i].force_to_parent(&p_a);
            }
        }

        // Pass 3, base → tip: accelerations. The base accelerates upward at −g.
        let mut qdd = SVector::<f64, N>::zeros();
        let mut a = join(&Vector3::zeros(), &-self.gravity);
        for i in 0..N {
            let a_prime = xf[i].motion(&a) + c[i];
            qdd[i] = (uu[i] - u[i].dot(&a_prime)) / d[i];
            a = a_prime + self.motion_subspace(i) * qdd[i];
        }
        Ok(qdd)
    }

    /// The motion subspace S of joint `i` in its body's frame: [axis; 0] or [0; axis].
    #[inline]
    fn motion_subspace(&self, i: usize) -> Vector6<f64> {
        let axis = &self.axes[i];
        match self.kinds[i] {
            JointKind::Revolute => join(axis, &Vector3::zeros()),
            JointKind::Prismatic => join(&Vector3::zeros(), axis),
        }
    }
}

/// I − U·Uᵀ/D of a symmetric I, by its upper triangle.
#[inline]
fn downdate(i: &Matrix6<f64>, u: &Vector6<f64>, d: f64) -> Matrix6<f64> {
    let w = u / d;
    let mut out = *i;
    for k in 0..6 {
        for r in 0..=k {
            let v = i[(r, k)] - u[r] * w[k];
            out[(r, k)] = v;
            out[(k, r)] = v;
        }
    }
    out
}
