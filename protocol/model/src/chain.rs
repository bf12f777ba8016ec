//! The serial chain `Chain<N>`: N one-degree-of-freedom joints from a base frame to a
//! tip frame, the rigid bodies they move, and their zero-configuration screws.
//!
//! Frames: the base frame B is fixed; body i's frame is joint i's frame, which moves
//! with the body (at qᵢ = 0 it sits at `Joint::origin` in the previous body's frame);
//! the tip frame E is fixed in body N. Body i's *axis frame* is its frame turned so that
//! joint i's axis is the z axis (the same frame when the URDF axis is z, as on Baxter
//! and the Panda); [`Chain::kinematics`] composes those. Every derived quantity is in B.

use crate::inertia::RigidBody;
use crate::screw::Motion;
use crate::udq::Pose;
use nalgebra::{Isometry3, IsometryMatrix3, Quaternion, UnitQuaternion, Vector3};

/// What a joint does along or about its axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis; q in rad (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along the axis; q in m.
    Prismatic,
}

/// Joint limits: position [rad or m] (infinite for continuous joints), velocity
/// [rad/s or m/s] and effort [N·m or N]. A zero velocity or effort limit means none given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lowest position.
    pub lower: f64,
    /// Highest position.
    pub upper: f64,
    /// Largest speed.
    pub velocity: f64,
    /// Largest torque or force.
    pub effort: f64,
}

/// One joint of the chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Pose of the joint frame in the previous body's frame (the base for joint 1) at q = 0.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position, velocity and effort limits.
    pub limits: Limits,
    /// Viscous damping [N·m·s/rad or N·s/m] (URDF `dynamics/@damping`).
    pub damping: f64,
    /// Coulomb friction [N·m or N] (URDF `dynamics/@friction`).
    pub friction: f64,
}

/// A chain that cannot be built, with the index (base → tip, from 0) of the culprit.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The joint's axis is zero or not finite.
    #[error("joint {joint}: axis must be a finite non-zero vector")]
    BadAxis {
        /// Index of the joint.
        joint: usize,
    },
    /// A transform of the joint is not finite.
    #[error("joint {joint}: origin must be finite")]
    BadOrigin {
        /// Index of the joint.
        joint: usize,
    },
    /// The body's mass is negative or a value is not finite.
    #[error("body {body}: mass must be finite and ≥ 0, centre of mass and inertia finite")]
    BadBody {
        /// Index of the body.
        body: usize,
    },
    /// The tip frame is not finite.
    #[error("tip frame must be finite")]
    BadTip,
}

/// A serial chain of `N` joints with everything the kinematics and dynamics need.
#[derive(Clone, Debug)]
pub struct Chain<const N: usize> {
    joints: [Joint; N],
    bodies: [RigidBody; N],
    tip: Isometry3<f64>,
    gravity: Vector3<f64>,
    screws0: [Motion; N],
    tip0: Pose,
    axis_frames0: [IsometryMatrix3<f64>; N],
    axis_bodies: [RigidBody; N],
    axis_tip: IsometryMatrix3<f64>,
}

/// Standard gravity along −z of the base frame [m/s²].
pub const STANDARD_GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

impl<const N: usize> Chain<N> {
    /// A chain from its joints, the body each joint moves (inertia in that joint's
    /// frame) and the tip frame's pose in body N's frame. Gravity defaults to
    /// [`STANDARD_GRAVITY`].
    ///
    /// A pendulum: one revolute joint about y at the base origin, a 1 kg rod whose centre
    /// of mass is 0.5 m along x, the tip at its end (1 m). A zero axis is refused, naming
    /// the joint:
    ///
    /// ```
    /// # use model::chain::{Chain, Joint, JointKind, Limits, ModelError};
    /// # use model::inertia::RigidBody;
    /// # use nalgebra::{Isometry3, Matrix3, Vector3};
    /// let joint = Joint {
    ///     kind: JointKind::Revolute,
    ///     origin: Isometry3::identity(),
    ///     axis: Vector3::y(),
    ///     limits: Limits { lower: -3.0, upper: 3.0, velocity: 2.0, effort: 50.0 },
    ///     damping: 0.0,
    ///     friction: 0.0,
    /// };
    /// let rod = RigidBody {
    ///     mass: 1.0,
    ///     com: Vector3::new(0.5, 0.0, 0.0),
    ///     inertia: Matrix3::from_diagonal_element(0.01),
    /// };
    /// let tip = Isometry3::translation(1.0, 0.0, 0.0);
    /// let pendulum = Chain::new([joint], [rod], tip).unwrap();
    /// assert_eq!(pendulum.limits()[0].effort, 50.0);
    /// // The zero-configuration screw of the joint: the y axis through the origin.
    /// assert_eq!(pendulum.screws0()[0].ang, Vector3::y());
    ///
    /// let bad = Joint { axis: Vector3::zeros(), ..joint };
    /// assert_eq!(
    ///     Chain::new([bad], [rod], tip).unwrap_err(),
    ///     ModelError::BadAxis { joint: 0 }
    /// );
    /// ```
    pub fn new(
        joints: [Joint; N],
        bodies: [RigidBody; N],
        tip: Isometry3<f64>,
    ) -> Result<Self, ModelError> {
        let mut joints = joints;
        for (i, j) in joints.iter_mut().enumerate() {
            let n = j.axis.norm();
            if !(n.is_finite() && n > 1e-12) {
                return Err(ModelError::BadAxis { joint: i });
            }
            j.axis /= n;
            if !iso_is_finite(&j.origin) {
                return Err(ModelError::BadOrigin { joint: i });
            }
        }
        for (i, b) in bodies.iter().enumerate() {
            let finite = b.mass.is_finite()
                && b.com.iter().all(|x| x.is_finite())
                && b.inertia.iter().all(|x| x.is_finite());
            if !finite || b.mass < 0.0 {
                return Err(ModelError::BadBody { body: i });
            }
        }
        if !iso_is_finite(&tip) {
            return Err(ModelError::BadTip);
        }
        let mut chain = Self {
            joints,
            bodies,
            tip,
            gravity: STANDARD_GRAVITY,
            screws0: [Motion::ZERO; N],
            tip0: Pose::identity(),
            axis_frames0: [IsometryMatrix3::identity(); N],
            axis_bodies: [RigidBody::ZERO; N],
            axis_tip: IsometryMatrix3::identity(),
        };
        chain.derive_zero_configuration();
        Ok(chain)
    }

    /// The zero-configuration screws ŝᵢ₀ and tip pose x_c0 in B; the axis frames at
    /// q = 0, each in the one before, and the bodies and the tip in them.
    fn derive_zero_configuration(&mut self) {
        let mut frame = Isometry3::identity();
        // The turn of the previous body's axis frame in its frame.
        let mut turn = UnitQuaternion::identity();
        for i in 0..N {
            let j = &self.joints[i];
            frame *= j.origin;
            let axis = frame.rotation * j.axis;
            self.screws0[i] = match j.kind {
                JointKind::Revolute => Motion::new(axis, frame.translation.vector.cross(&axis)),
                JointKind::Prismatic => Motion::new(Vector3::zeros(), axis),
            };
            let axis_turn = z_to(&j.axis);
            let local = Isometry3::from_parts(Default::default(), turn.inverse())
                * j.origin
                * Isometry3::from_parts(Default::default(), axis_turn);
            self.axis_frames0[i] = as_matrices(&local);
            self.axis_bodies[i] = self.bodies[i].transformed(&Isometry3::from_parts(
                Default::default(),
                axis_turn.inverse(),
            ));
            turn = axis_turn;
        }
        self.tip0 = Pose::from_isometry(&(frame * self.tip));
        self.axis_tip =
            as_matrices(&(Isometry3::from_parts(Default::default(), turn.inverse()) * self.tip));
    }

    /// The same chain under another gravity vector (base frame, m/s²).
    #[must_use]
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Self {
        self.gravity = gravity;
        self
    }

    /// The same chain with other bodies (each in its joint's frame), e.g. a model
    /// with mass errors or a payload.
    pub fn with_bodies(&self, bodies: [RigidBody; N]) -> Result<Self, ModelError> {
        Ok(Self::new(self.joints, bodies, self.tip)?.with_gravity(self.gravity))
    }

    /// The joints, base → tip.
    #[must_use]
    pub fn joints(&self) -> &[Joint; N] {
        &self.joints
    }

    /// The joints' limits, base → tip.
    #[must_use]
    pub fn limits(&self) -> [Limits; N] {
        core::array::from_fn(|i| self.joints[i].limits)
    }

    /// The bodies, each in its joint's frame.
    #[must_use]
    pub fn bodies(&self) -> &[RigidBody; N] {
        &self.bodies
    }

    /// Pose of the tip frame in body N's frame.
    #[must_use]
    pub fn tip(&self) -> &Isometry3<f64> {
        &self.tip
    }

    /// Gravity acceleration in the base frame [m/s²].
    #[must_use]
    pub fn gravity(&self) -> &Vector3<f64> {
        &self.gravity
    }

    /// Zero-configuration joint screws ŝᵢ₀ in B, reference point at B's origin: (l, p × l)
    /// for a revolute joint through p, (0, l) for a prismatic one.
    #[must_use]
    pub fn screws0(&self) -> &[Motion; N] {
        &self.screws0
    }

    /// Zero-configuration tip pose x_c0 in B.
    #[must_use]
    pub fn tip0(&self) -> &Pose {
        &self.tip0
    }

    /// Each body's axis frame at q = 0 in the previous body's axis frame (in B for body 1):
    /// what [`Chain::kinematics`] composes, turning each about its z axis by qᵢ (or
    /// shifting it along z).
    #[must_use]
    pub fn axis_frames0(&self) -> &[IsometryMatrix3<f64>; N] {
        &self.axis_frames0
    }

    /// The bodies, each in its axis frame.
    #[must_use]
    pub fn axis_bodies(&self) -> &[RigidBody; N] {
        &self.axis_bodies
    }

    /// Pose of the tip frame in body N's axis frame.
    #[must_use]
    pub fn axis_tip(&self) -> &IsometryMatrix3<f64> {
        &self.axis_tip
    }
}

/// The rotation that turns z onto the unit vector `axis`: the half-way quaternion
/// (1 + z·a, z × a), normalised, which is exact near z (none for z itself); an axis below
/// the xy plane is first turned up by half a turn about x.
fn z_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    let half_way = |a: &Vector3<f64>| {
        UnitQuaternion::new_normalize(Quaternion::new(1.0 + a.z, -a.y, a.x, 0.0))
    };
    if axis.z >= 0.0 {
        half_way(axis)
    } else {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI)
            * half_way(&Vector3::new(axis.x, -axis.y, -axis.z))
    }
}

/// The same pose with its rotation as a matrix.
fn as_matrices(iso: &Isometry3<f64>) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(iso.translation, iso.rotation.to_rotation_matrix())
}

fn iso_is_finite(iso: &Isometry3<f64>) -> bool {
    iso.translation.vector.iter().all(|x| x.is_finite())
        && iso.rotation.coords.iter().all(|x| x.is_finite())
}

/// The most joints a chain may have: what a wire sample carries (`protocol::MAX_JOINTS`,
/// held equal by this crate's tests) and [`with_dof!`](crate::with_dof) dispatches.
pub const MAX_DOF: usize = 12;

/// Calls `$f::<N>($args…)` with the const `N` equal to the run-time joint count `$n`
/// (1 to [`MAX_DOF`]), or evaluates
/// `$otherwise` for any other count.
///
/// ```
/// fn dof<const N: usize>() -> usize { N }
/// let n = 7;
/// assert_eq!(model::with_dof!(n, dof(), otherwise 0), 7);
/// ```
#[macro_export]
macro_rules! with_dof {
    ($n:expr, $f:ident ( $($arg:expr),* $(,)? ), otherwise $otherwise:expr) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            9 => $f::<9>($($arg),*),
            10 => $f::<10>($($arg),*),
            11 => $f::<11>($($arg),*),
            12 => $f::<12>($($arg),*),
            _ => $otherwise,
        }
    };
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    fn dof<const N: usize>() -> usize {
        N
    }

    #[test]
    fn an_axis_frame_turns_z_onto_the_joint_axis() {
        for axis in [
            Vector3::z(),
            -Vector3::z(),
            Vector3::x(),
            -Vector3::y(),
            Vector3::new(0.6, 0.0, 0.8),
            Vector3::new(-0.36, 0.48, -0.8),
            Vector3::new(1e-7, 0.0, 1.0).normalize(),
            Vector3::new(0.0, -1e-7, -1.0).normalize(),
        ] {
            let turned = super::z_to(&axis) * Vector3::z();
            assert!((turned - axis).amax() < 1e-15, "{axis:?} → {turned:?}");
        }
        assert_eq!(
            super::z_to(&Vector3::z()),
            nalgebra::UnitQuaternion::identity()
        );
    }

    #[test]
    fn with_dof_dispatches_every_count_the_wire_carries_and_no_other() {
        assert_eq!(super::MAX_DOF, protocol::MAX_JOINTS);
        for n in 1..=super::MAX_DOF {
            assert_eq!(crate::with_dof!(n, dof(), otherwise 0), n);
        }
        assert_eq!(crate::with_dof!(0, dof(), otherwise 0), 0);
        assert_eq!(crate::with_dof!(super::MAX_DOF + 1, dof(), otherwise 0), 0);
    }
}
