//! Forward dynamics by the articulated-body algorithm (Featherstone, RBDA Table 7.1) in
//! absolute coordinates (RBDA §7.3; pinocchio's world convention): every spatial vector
//! and articulated inertia in the base frame B about B's origin, on the model's joint
//! screws and body inertias at q, so no articulated inertia is ever transformed from one
//! frame to another. Motion vectors are `Vector6` [ω; v₀], force vectors [n; f].
//!
//! Its recursions are its own (articulated inertias and bias forces, not the CRBA or
//! Newton-Euler of `model::dynamics`); it inverts the model's RNEA (`plant/tests/aba.rs`)
//! and its q̈ agrees with pinocchio's ABA (`tools/tests/pinocchio.rs`).

use model::Chain;
use model::screw::Motion;
use nalgebra::{Matrix6, SVector, Vector6};

/// A joint whose articulated inertia along its axis vanishes: the bodies beyond it
/// are massless, so its acceleration is undefined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("joint {joint}: articulated inertia along the axis is zero (massless bodies beyond it)")]
pub struct Singular {
    /// Index of the joint, base → tip from 0.
    pub joint: usize,
}

/// The chain the articulated-body algorithm runs on (its joints, bodies and gravity).
#[derive(Clone, Debug)]
pub struct ArticulatedBodies<const N: usize> {
    chain: Chain<N>,
}

impl<const N: usize> ArticulatedBodies<N> {
    /// The articulated-body form of a chain.
    #[must_use]
    pub fn new(chain: &Chain<N>) -> Self {
        Self {
            chain: chain.clone(),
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
        let kin = self.chain.kinematics(q);
        let dynamics = self.chain.dynamics(&kin);
        let bodies = dynamics.inertias();
        let mut s = [Vector6::zeros(); N];
        let mut c = [Vector6::zeros(); N];
        let mut pa = [Vector6::zeros(); N];
        let mut ia = [Matrix6::zeros(); N];

        // Pass 1, base → tip: body velocities v, velocity-product accelerations c = v × ŝq̇
        // and each body's own bias force v ×* I·v and inertia.
        let mut v = Motion::ZERO;
        for i in 0..N {
            let sq = kin.screws[i] * qd[i];
            c[i] = v.cross(&sq).to_vector();
            v += sq;
            pa[i] = v.cross_force(&bodies[i].mul(&v)).to_vector();
            ia[i] = bodies[i].to_matrix();
            s[i] = kin.screws[i].to_vector();
        }

        // Pass 2, tip → base: articulated inertias and bias forces, each body's own plus
        // what its child hands on; all in B, so handing on is adding.
        // One division per joint: its 1/D serves the downdate and both passes.
        let mut u = [Vector6::zeros(); N];
        let mut d_inv = [0.0; N];
        let mut uu = [0.0; N];
        for i in (0..N).rev() {
            u[i] = ia[i] * s[i];
            let d = s[i].dot(&u[i]) + armature[i];
            // Also refuses NaN, and a subnormal D, whose 1/D would overflow.
            if d.is_nan() || d < f64::MIN_POSITIVE {
                return Err(Singular { joint: i });
            }
            d_inv[i] = 1.0 / d;
            uu[i] = tau[i] - s[i].dot(&pa[i]);
            if i > 0 {
                let i_a = downdate(&ia[i], &u[i], d_inv[i]);
                let p_a = pa[i] + i_a * c[i] + u[i] * (uu[i] * d_inv[i]);
                ia[i - 1] += i_a;
                pa[i - 1] += p_a;
            }
        }

        // Pass 3, base → tip: accelerations. The base accelerates upward at −g.
        let g = self.chain.gravity();
        let mut a = Vector6::new(0.0, 0.0, 0.0, -g.x, -g.y, -g.z);
        let mut qdd = SVector::<f64, N>::zeros();
        for i in 0..N {
            a += c[i];
            qdd[i] = (uu[i] - u[i].dot(&a)) * d_inv[i];
            a += s[i] * qdd[i];
        }
        Ok(qdd)
    }
}

/// I − U·Uᵀ/D of a symmetric I, by its upper triangle, from 1/D.
#[inline]
fn downdate(i: &Matrix6<f64>, u: &Vector6<f64>, d_inv: f64) -> Matrix6<f64> {
    let w = u * d_inv;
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
