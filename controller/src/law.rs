//! The two task-space control laws: the paper's coupled dual-quaternion law (eq 25-35)
//! and the decoupled position/quaternion law it is compared with (eq 39, Caccavale et
//! al. 1998). Both turn the desired motion and the measured tip motion into a task-space
//! acceleration command; [`crate::torque`] turns that into joint torques (eq 2).

use crate::trajectory::Reference;
use model::screw::Motion;
use model::udq::{self, Pose};
use nalgebra::{UnitQuaternion, Vector3, Vector6};

/// Diagonal gains, each a 6-vector [rotation (3); translation (3)].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Proportional gains K_p [1/s²].
    pub kp: Vector6<f64>,
    /// Derivative gains K_v [1/s].
    pub kv: Vector6<f64>,
}

impl Gains {
    /// The same proportional gain `kp` and derivative gain `kv` on all six axes.
    #[must_use]
    pub fn uniform(kp: f64, kv: f64) -> Self {
        Self {
            kp: Vector6::repeat(kp),
            kv: Vector6::repeat(kv),
        }
    }
}

/// Which law, with its gains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law {
    /// The coupled unit-dual-quaternion law of eq 35, on the screw Jacobian.
    Coupled(Gains),
    /// The decoupled law of eq 39, on the tip-point Jacobian.
    Decoupled(Gains),
}

/// In which form a task acceleration is given, i.e. which Jacobian resolves it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskForm {
    /// Spatial acceleration [ω̇; v̇₀] at B's origin (screw Jacobian).
    Spatial,
    /// Tip-point acceleration [ω̇; p̈] (tip-point Jacobian).
    Point,
}

/// The task-space acceleration a law asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskCommand {
    /// The commanded acceleration, in `form`.
    pub accel: Motion,
    /// How to read it.
    pub form: TaskForm,
}

/// The measured motion of the tip in B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipMotion {
    /// Current pose x_c.
    pub pose: Pose,
    /// Current screw velocity ω_c = J·q̇ [rad/s; m/s at B's origin].
    pub twist: Motion,
}

/// Coupled law (eq 35, as printed): with x_e = x_d·x_c* (sign fixed), A = Ad(x_e*)·ω_d and
/// ω_e = A − ω_c (eq 32),
/// a_cmd = K_p·2ln x_e + K_v·ω_e + ω_c ×ₘ A + Ad(x_e*)·ω̇_d, a spatial acceleration.
///
/// With the tip at rest 1 cm short of the goal along x and no rotation error, the
/// coupled law asks for K_p times the error, as the decoupled law does (2 ln x_e of a
/// pure translation is [0; t]; at rest the tip-point and spatial forms agree):
///
/// ```
/// # use controller::law::{coupled, decoupled, Gains, TipMotion};
/// # use controller::trajectory::Reference;
/// # use model::screw::Motion;
/// # use model::udq::{self, Pose};
/// # use nalgebra::{UnitQuaternion, Vector3};
/// let gains = Gains::uniform(100.0, 20.0);
/// let goal = udq::from_position_rotation(Vector3::new(0.01, 0.0, 0.0), UnitQuaternion::identity());
/// let desired = Reference { pose: goal, twist: Motion::ZERO, accel: Motion::ZERO };
/// let tip = TipMotion { pose: Pose::identity(), twist: Motion::ZERO };
/// let a = coupled(&gains, &desired, &tip);
/// assert!(a.ang.norm() < 1e-15);
/// assert!((a.lin - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "{a:?}");
/// let b = decoupled(&gains, &desired, &tip);
/// assert!((a.lin - b.lin).norm() < 1e-12 && b.ang.norm() < 1e-15);
/// ```
#[must_use]
pub fn coupled(gains: &Gains, desired: &Reference, tip: &TipMotion) -> Motion {
    let xe = udq::canonical(&(desired.pose * tip.pose.conjugate()));
    let xe_conj = xe.conjugate();
    let a = udq::adjoint(&xe_conj, &desired.twist);
    let we = a - tip.twist;
    udq::log(&xe).scaled(&gains.kp)
        + we.scaled(&gains.kv)
        + tip.twist.cross(&a)
        + udq::adjoint(&xe_conj, &desired.accel)
}

/// Decoupled law (eq 39): a_c = p̈_d + K_Vp·ṗ_e + K_Pp·p_e and
/// ω̇_c = ω̇_d + K_Vo·ω_e + K_Po·v_e, with v_e the vector part of q_d·q_c* taken in the
/// hemisphere w ≥ 0; a tip-point acceleration [ω̇_c; a_c].
#[must_use]
pub fn decoupled(gains: &Gains, desired: &Reference, tip: &TipMotion) -> Motion {
    let d = desired.point();
    let p = udq::position(&tip.pose);
    let pdot = tip.twist.at_point(&p);
    let ve = quaternion_error(&d.rotation, &tip.pose.rotation());
    let error = Motion::new(ve, d.position - p).scaled(&gains.kp);
    let rate = Motion::new(d.angular_velocity - tip.twist.ang, d.velocity - pdot).scaled(&gains.kv);
    Motion::new(d.angular_acceleration, d.acceleration) + rate + error
}

/// Vector part of q_d·q_c* in the hemisphere w ≥ 0: sin(θ/2) times the error axis, in B.
#[must_use]
pub fn quaternion_error(qd: &UnitQuaternion<f64>, qc: &UnitQuaternion<f64>) -> Vector3<f64> {
    let qe = qd * qc.inverse();
    let v = qe.imag();
    if qe.w < 0.0 { -v } else { v }
}

impl Law {
    /// The task acceleration this law commands.
    #[must_use]
    pub fn command(&self, desired: &Reference, tip: &TipMotion) -> TaskCommand {
        match self {
            Self::Coupled(g) => TaskCommand {
                accel: coupled(g, desired, tip),
                form: TaskForm::Spatial,
            },
            Self::Decoupled(g) => TaskCommand {
                accel: decoupled(g, desired, tip),
                form: TaskForm::Point,
            },
        }
    }

    /// The gains.
    #[must_use]
    pub fn gains(&self) -> &Gains {
        match self {
            Self::Coupled(g) | Self::Decoupled(g) => g,
        }
    }

    /// "coupled" or "decoupled".
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Coupled(_) => "coupled",
            Self::Decoupled(_) => "decoupled",
        }
    }
}

/// How far the tip is from where it should be, the same for both laws.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tracking {
    /// p_d − p_c [m], B.
    pub position: Vector3<f64>,
    /// Rotation vector (axis·angle) of q_d·q_c* [rad], B.
    pub orientation: Vector3<f64>,
    /// [ω_d − ω_c ; ṗ_d − ṗ_c] [rad/s; m/s], tip point, B.
    pub velocity: Motion,
}

impl Tracking {
    /// The error of `tip` against `desired`.
    #[must_use]
    pub fn new(desired: &Reference, tip: &TipMotion) -> Self {
        let d = desired.point();
        let p = udq::position(&tip.pose);
        let qe = d.rotation * tip.pose.rotation().inverse();
        Self {
            position: d.position - p,
            orientation: qe.scaled_axis(),
            velocity: Motion::new(
                d.angular_velocity - tip.twist.ang,
                d.velocity - tip.twist.at_point(&p),
            ),
        }
    }

    /// ‖p_d − p_c‖ [m].
    #[must_use]
    pub fn position_norm(&self) -> f64 {
        self.position.norm()
    }

    /// Orientation error angle 2·acos|⟨q_d, q_c⟩| ∈ [0, π] [rad].
    #[must_use]
    pub fn orientation_angle(&self) -> f64 {
        self.orientation.norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{ScrewMotion, Trajectory};

    fn reference() -> Reference {
        let start = udq::from_position_rotation(
            Vector3::new(0.15, -0.9, 0.15),
            UnitQuaternion::from_euler_angles(0.0, core::f64::consts::PI, 0.0),
        );
        ScrewMotion::new(
            Vector3::new(0.15, -0.5, 0.15),
            Vector3::z(),
            0.0,
            start,
            (0.3, 1.87),
            20.0,
        )
        .map(Trajectory::Screw)
        .unwrap()
        .sample(7.0)
    }

    #[test]
    fn on_the_trajectory_both_laws_command_the_feedforward() {
        let r = reference();
        let tip = TipMotion {
            pose: r.pose,
            twist: r.twist,
        };
        let g = Gains::uniform(190.0, 6.0);
        // Zero error: eq 35 reduces to Ad(1)·ω̇_d + ω_d × ω_d = ω̇_d.
        assert!((coupled(&g, &r, &tip).to_vector() - r.accel.to_vector()).norm() < 1e-12);
        let pt = r.point();
        let d = decoupled(&g, &r, &tip);
        assert!((d.ang - pt.angular_acceleration).norm() < 1e-12);
        assert!((d.lin - pt.acceleration).norm() < 1e-12);
        // And the double cover changes nothing.
        let flipped = TipMotion {
            pose: Pose::new_unchecked(-tip.pose.into_inner()),
            twist: tip.twist,
        };
        assert!((coupled(&g, &r, &flipped).to_vector() - r.accel.to_vector()).norm() < 1e-12);
        assert!((decoupled(&g, &r, &flipped).to_vector() - d.to_vector()).norm() < 1e-12);
        let t = Tracking::new(&r, &flipped);
        assert!(t.position_norm() < 1e-12 && t.orientation_angle() < 1e-7);
    }

    #[test]
    fn a_pure_position_error_is_pulled_back_by_kp() {
        // Hold pose, tip displaced by e with no rotation and at rest:
        // both laws command K_p·e along the error, at the tip.
        let target =
            udq::from_position_rotation(Vector3::new(0.5, 0.1, 0.3), UnitQuaternion::identity());
        let r = Trajectory::Hold(target).sample(0.0);
        let e = Vector3::new(0.01, -0.02, 0.005);
        let tip = TipMotion {
            pose: udq::from_position_rotation(
                Vector3::new(0.5, 0.1, 0.3) - e,
                UnitQuaternion::identity(),
            ),
            twist: Motion::ZERO,
        };
        let g = Gains::uniform(100.0, 10.0);
        let c = coupled(&g, &r, &tip);
        assert!(c.ang.norm() < 1e-15 && (c.lin - e * 100.0).norm() < 1e-12);
        let d = decoupled(&g, &r, &tip);
        assert!(d.ang.norm() < 1e-15 && (d.lin - e * 100.0).norm() < 1e-12);
    }
}
