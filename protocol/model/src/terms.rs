//! Everything the torque law (eq 2) needs at one state, in one pass.

use crate::chain::Chain;
use crate::kinematics::Kinematics;
use crate::screw::Motion;
use nalgebra::{SMatrix, SVector};

/// The model evaluated at (q, q̇): kinematics in the base frame B, dynamics in joint space.
#[derive(Clone, Copy, Debug)]
pub struct ModelTerms<const N: usize> {
    /// Screws, body axis frames and tip pose at q.
    pub kinematics: Kinematics<N>,
    /// Screw Jacobian J (eq 19), rows [ω; v₀].
    pub jacobian: SMatrix<f64, 6, N>,
    /// Tip screw velocity J·q̇ [rad/s; m/s].
    pub twist: Motion,
    /// J̇·q̇ (eq 38) [rad/s²; m/s²].
    pub jdot_qd: Motion,
    /// Joint-space inertia matrix H(q).
    pub mass_matrix: SMatrix<f64, N, N>,
    /// Coriolis and centrifugal torques C(q,q̇)·q̇ [N·m or N].
    pub coriolis: SVector<f64, N>,
    /// Gravity torques G(q) [N·m or N].
    pub gravity: SVector<f64, N>,
}

impl<const N: usize> Chain<N> {
    /// FK, J, J·q̇, J̇·q̇, H, C·q̇ and G at (q, q̇).
    ///
    /// The same figures as the kinematics and dynamics give one by one; for the
    /// one-joint pendulum of [`Chain::new`] there is no Coriolis torque at any speed:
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
    /// let (q, qd) = (SVector::from([0.3]), SVector::from([1.5]));
    /// let t = pendulum.terms(&q, &qd);
    /// let kin = pendulum.kinematics(&q);
    /// assert_eq!(t.mass_matrix, pendulum.dynamics(&kin).mass_matrix());
    /// assert_eq!(t.gravity, pendulum.dynamics(&kin).gravity_torques());
    /// assert_eq!(t.twist, kin.twist(&qd));
    /// assert!(t.coriolis[0].abs() < 1e-15);
    /// ```
    #[must_use]
    pub fn terms(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> ModelTerms<N> {
        let kinematics = self.kinematics(q);
        let dynamics = self.dynamics(&kinematics);
        let bias = dynamics.bias_forces(qd);
        let mass_matrix = dynamics.mass_matrix();
        ModelTerms {
            jacobian: kinematics.jacobian(),
            twist: kinematics.twist(qd),
            jdot_qd: kinematics.jdot_qd(qd),
            mass_matrix,
            coriolis: bias.coriolis,
            gravity: bias.gravity,
            kinematics,
        }
    }
}
