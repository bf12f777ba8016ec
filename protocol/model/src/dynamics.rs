//! Rigid-body dynamics of the chain (eq 1): the joint-space inertia matrix H(q) by the
//! composite-rigid-body algorithm, and C(q,q̇)·q̇, G(q) and τ(q,q̇,q̈) by recursive
//! Newton-Euler. Both run in the base frame B (reference point B's origin), on the
//! joint screws of [`Kinematics`]: each body's inertia is brought into B once, by its
//! axis frame, and nothing else is transformed between frames.

use crate::chain::Chain;
use crate::inertia::SpatialInertia;
use crate::kinematics::Kinematics;
use crate::screw::{Force, Motion};
use nalgebra::{SMatrix, SVector, Vector3};

/// The dynamics of a chain at one configuration: body inertias in B.
#[derive(Clone, Copy, Debug)]
pub struct Dynamics<'a, const N: usize> {
    kin: &'a Kinematics<N>,
    /// Spatial inertia of each body at q, in B about B's origin.
    inertias: [SpatialInertia; N],
    gravity: Vector3<f64>,
}

/// The velocity-dependent and gravity joint torques [N·m or N].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasForces<const N: usize> {
    /// Coriolis and centrifugal torques C(q,q̇)·q̇.
    pub coriolis: SVector<f64, N>,
    /// Gravity torques G(q): the torques that hold the arm still.
    pub gravity: SVector<f64, N>,
}

impl<const N: usize> Chain<N> {
    /// The dynamics at the configuration of `kin`.
    ///
    /// The pendulum of [`Chain::new`](crate::Chain::new), horizontal at q = 0: H = I_c +
    /// m·l² = 0.01 + 1 · 0.5² kg·m², and holding it against gravity (pulling it towards +q)
    /// takes G = −m·g·l = −1 · 9.81 · 0.5 N·m; inverse dynamics at rest adds H·q̈:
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
    /// let kin = pendulum.kinematics(&SVector::zeros());
    /// let dynamics = pendulum.dynamics(&kin);
    /// assert!((dynamics.mass_matrix()[(0, 0)] - 0.26).abs() < 1e-15);
    /// let g = dynamics.gravity_torques()[0];
    /// assert!((g - -4.905).abs() < 1e-12, "{g}");
    /// let tau = dynamics.inverse_dynamics(&SVector::zeros(), &SVector::from([2.0]));
    /// assert!((tau[0] - (0.26 * 2.0 + g)).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn dynamics<'a>(&self, kin: &'a Kinematics<N>) -> Dynamics<'a, N> {
        let mut inertias = [SpatialInertia::ZERO; N];
        for (i, inertia) in inertias.iter_mut().enumerate() {
            let f = &kin.frames[i];
            *inertia = self.axis_bodies()[i].displaced(f.rotation.matrix(), &f.translation.vector);
        }
        Dynamics {
            kin,
            inertias,
            gravity: *self.gravity(),
        }
    }

    /// G(q) at the configuration of `kin`, alone: [`Dynamics::gravity_torques`] from each
    /// body's mass and first moment in B, without bringing its rotational inertia into B
    /// (which [`Chain::dynamics`] does for every body); the same bits.
    #[must_use]
    pub fn gravity_torques(&self, kin: &Kinematics<N>) -> SVector<f64, N> {
        let bodies = self.axis_bodies();
        gravity_of(&kin.screws, *self.gravity(), |i| {
            let f = &kin.frames[i];
            // As `RigidBody::displaced` computes h = m·c.
            let c = f.rotation.matrix() * bodies[i].com + f.translation.vector;
            (bodies[i].mass, c * bodies[i].mass)
        })
    }
}

impl<const N: usize> Dynamics<'_, N> {
    /// Spatial inertias of the bodies at q, in B.
    #[must_use]
    pub fn inertias(&self) -> &[SpatialInertia; N] {
        &self.inertias
    }

    /// Joint-space inertia matrix H(q) (symmetric positive definite), by the
    /// composite-rigid-body algorithm: Hᵢⱼ = ŝᵢ · (Iᶜⱼ ŝⱼ) for i ≤ j, with Iᶜⱼ the
    /// inertia of bodies j…N together.
    #[must_use]
    pub fn mass_matrix(&self) -> SMatrix<f64, N, N> {
        let s = &self.kin.screws;
        let mut h = SMatrix::<f64, N, N>::zeros();
        let mut composite = SpatialInertia::ZERO;
        for j in (0..N).rev() {
            composite += self.inertias[j];
            let f = composite.mul(&s[j]);
            // Column j down to the diagonal; the lower triangle is its mirror.
            for (hij, si) in h.column_mut(j).iter_mut().zip(&s[..=j]) {
                *hij = si.dot(&f);
            }
        }
        h.fill_lower_triangle_with_upper_triangle();
        h
    }

    /// Inverse dynamics τ = H(q)·q̈ + C(q,q̇)·q̇ + G(q) by recursive Newton-Euler
    /// (no friction or damping).
    #[must_use]
    pub fn inverse_dynamics(&self, qd: &SVector<f64, N>, qdd: &SVector<f64, N>) -> SVector<f64, N> {
        let s = &self.kin.screws;
        // Gravity enters as an upward acceleration −g of the base.
        let mut a = Motion::new(Vector3::zeros(), -self.gravity);
        let mut v = Motion::ZERO;
        let mut f = [Force::ZERO; N];
        for i in 0..N {
            let sq = s[i] * qd[i];
            a += s[i] * qdd[i] + v.cross(&sq);
            v += sq;
            let inertia = &self.inertias[i];
            f[i] = inertia.mul(&a) + v.cross_force(&inertia.mul(&v));
        }
        back_project(s, &f)
    }

    /// C(q,q̇)·q̇ by a Newton-Euler pass without gravity, and G(q) apart
    /// ([`Self::gravity_torques`]).
    #[must_use]
    pub fn bias_forces(&self, qd: &SVector<f64, N>) -> BiasForces<N> {
        let s = &self.kin.screws;
        let mut a = Motion::ZERO;
        let mut v = Motion::ZERO;
        let mut fc = [Force::ZERO; N];
        for i in 0..N {
            let sq = s[i] * qd[i];
            a += v.cross(&sq);
            v += sq;
            let inertia = &self.inertias[i];
            fc[i] = inertia.mul(&a) + v.cross_force(&inertia.mul(&v));
        }
        BiasForces {
            coriolis: back_project(s, &fc),
            gravity: self.gravity_torques(),
        }
    }

    /// Gravity torques G(q) alone: τᵢ = ŝᵢ · (h × (−g), −m·g) with m and h = m·c the
    /// total mass and first moment of bodies i…N (their gravity wrench about B's origin,
    /// what holding them still takes), so no inertia products.
    #[must_use]
    pub fn gravity_torques(&self) -> SVector<f64, N> {
        gravity_of(&self.kin.screws, self.gravity, |i| {
            (self.inertias[i].mass, self.inertias[i].h)
        })
    }
}

/// τᵢ = ŝᵢ · (h × (−g), −m·g) with m and h the sums over bodies i…N of `body(j)`'s mass
/// and first moment m·c in B [kg, kg·m].
#[inline]
fn gravity_of<const N: usize>(
    s: &[Motion; N],
    gravity: Vector3<f64>,
    body: impl Fn(usize) -> (f64, Vector3<f64>),
) -> SVector<f64, N> {
    let up = -gravity;
    let mut tau = SVector::<f64, N>::zeros();
    let (mut m, mut h) = (0.0, Vector3::zeros());
    for i in (0..N).rev() {
        let (mi, hi) = body(i);
        m += mi;
        h += hi;
        tau[i] = s[i].dot(&Force::new(h.cross(&up), up * m));
    }
    tau
}

/// τᵢ = ŝᵢ · Σⱼ≥ᵢ fⱼ: the torque each joint transmits to carry the bodies beyond it.
#[inline]
fn back_project<const N: usize>(s: &[Motion; N], f: &[Force; N]) -> SVector<f64, N> {
    let mut tau = SVector::<f64, N>::zeros();
    let mut total = Force::ZERO;
    for i in (0..N).rev() {
        total += f[i];
        tau[i] = s[i].dot(&total);
    }
    tau
}
