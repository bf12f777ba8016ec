//! Desired tip motions: the paper's screw motion about a fixed line, and holding a pose.
//!
//! Everything is in the base frame B: poses as unit dual quaternions, screw velocity
//! ω_d and spatial acceleration ω̇_d as motion vectors [ω; v₀] about B's origin.

use crate::plan::Plan;
use model::screw::Motion;
use model::udq::{self, Pose};
use nalgebra::{UnitQuaternion, Vector3};

/// The desired tip motion at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    /// Desired pose x_d.
    pub pose: Pose,
    /// Desired screw velocity ω_d [rad/s; m/s], ẋ_d = ½·ω_d·x_d.
    pub twist: Motion,
    /// Desired spatial acceleration ω̇_d [rad/s²; m/s²].
    pub accel: Motion,
}

/// The same desired motion in the decoupled (tip-point) form of eq 39.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointReference {
    /// Desired tip position p_d [m].
    pub position: Vector3<f64>,
    /// Desired tip velocity ṗ_d [m/s].
    pub velocity: Vector3<f64>,
    /// Desired tip acceleration p̈_d [m/s²].
    pub acceleration: Vector3<f64>,
    /// Desired orientation q_d.
    pub rotation: UnitQuaternion<f64>,
    /// Desired angular velocity ω_d [rad/s].
    pub angular_velocity: Vector3<f64>,
    /// Desired angular acceleration ω̇_d [rad/s²].
    pub angular_acceleration: Vector3<f64>,
}

impl Reference {
    /// The tip-point form (eq 23-24): ṗ = v₀ + ω × p, p̈ = v̇₀ + ω̇ × p + ω × ṗ.
    #[must_use]
    pub fn point(&self) -> PointReference {
        let p = udq::position(&self.pose);
        let velocity = self.twist.at_point(&p);
        PointReference {
            position: p,
            velocity,
            acceleration: self.accel.at_point(&p) + self.twist.ang.cross(&velocity),
            rotation: self.pose.rotation(),
            angular_velocity: self.twist.ang,
            angular_acceleration: self.accel.ang,
        }
    }
}

/// A rotation θ(t) about, and translation h·θ(t) along, a fixed line ŝ of B, applied to a
/// start pose S: x_d(t) = exp(θ(t)/2 · ŝ)·S, which is the paper's S·exp(θ/2 · ŝ_S) with ŝ_S
/// the line seen from S. θ(t) is the cubic from θ_i to θ_f over T with zero end
/// velocities; before 0 and after T the pose holds still.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScrewMotion {
    /// The screw as a motion per radian of θ: (l, p × l + h·l) for unit direction l through p.
    screw: Motion,
    start: Pose,
    theta_start: f64,
    theta_end: f64,
    duration: f64,
}

/// A screw motion that cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// The line direction is zero or not finite.
    #[error("line direction must be a finite non-zero vector")]
    Direction,
    /// The duration is not a positive finite number.
    #[error("duration must be > 0 s and finite")]
    Duration,
    /// A point, angle, pitch or pose is not finite.
    #[error("line point, angles, pitch and start pose must be finite")]
    NotFinite,
}

impl ScrewMotion {
    /// A screw motion about the line through `point` [m] along `direction` (normalised),
    /// with `pitch` [m/rad], from `start`, with θ going from `theta_start` to `theta_end`
    /// [rad] in `duration` [s].
    pub fn new(
        point: Vector3<f64>,
        direction: Vector3<f64>,
        pitch: f64,
        start: Pose,
        (theta_start, theta_end): (f64, f64),
        duration: f64,
    ) -> Result<Self, TrajectoryError> {
        let n = direction.norm();
        if !(n.is_finite() && n > 1e-12) {
            return Err(TrajectoryError::Direction);
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(TrajectoryError::Duration);
        }
        let finite = point.iter().all(|x| x.is_finite())
            && [pitch, theta_start, theta_end]
                .iter()
                .all(|x| x.is_finite())
            && udq::is_finite(&start);
        if !finite {
            return Err(TrajectoryError::NotFinite);
        }
        let l = direction / n;
        Ok(Self {
            screw: Motion::new(l, point.cross(&l) + l * pitch),
            start,
            theta_start,
            theta_end,
            duration,
        })
    }

    /// The screw as a motion per radian of θ [rad; m], in B about B's origin.
    #[must_use]
    pub fn screw(&self) -> &Motion {
        &self.screw
    }

    /// θ, θ̇, θ̈ of the cubic at time t [s].
    #[must_use]
    pub fn angle(&self, t: f64) -> (f64, f64, f64) {
        let span = self.theta_end - self.theta_start;
        let tau = (t / self.duration).clamp(0.0, 1.0);
        let moving = t > 0.0 && t < self.duration;
        let (d1, d2) = if moving {
            let d = self.duration;
            (
                span * 6.0 * tau * (1.0 - tau) / d,
                span * 6.0 * (1.0 - 2.0 * tau) / (d * d),
            )
        } else {
            (0.0, 0.0)
        };
        (
            self.theta_start + span * tau * tau * (3.0 - 2.0 * tau),
            d1,
            d2,
        )
    }

    /// The desired motion at time t [s].
    ///
    /// A quarter turn about the vertical line through (1, 0, 0) m in 2 s, from the origin:
    /// at rest at both ends, at 3π/8 rad/s halfway (the cubic's peak, 1.5 × the mean):
    ///
    /// ```
    /// # use controller::trajectory::{ScrewMotion, TrajectoryError};
    /// # use model::udq::{self, Pose};
    /// # use nalgebra::Vector3;
    /// # use core::f64::consts::{FRAC_PI_2, PI};
    /// let point = Vector3::new(1.0, 0.0, 0.0);
    /// let turn = ScrewMotion::new(point, Vector3::z(), 0.0, Pose::identity(), (0.0, FRAC_PI_2), 2.0)
    ///     .unwrap();
    /// let end = turn.sample(2.0);
    /// assert!((udq::position(&end.pose) - Vector3::new(1.0, -1.0, 0.0)).norm() < 1e-15);
    /// assert_eq!(end.twist.ang, Vector3::zeros());
    /// let half = turn.sample(1.0);
    /// assert!((half.twist.ang.z - 3.0 * PI / 8.0).abs() < 1e-15);
    ///
    /// let never = ScrewMotion::new(point, Vector3::z(), 0.0, Pose::identity(), (0.0, 1.0), 0.0);
    /// assert_eq!(never.unwrap_err(), TrajectoryError::Duration);
    /// ```
    #[must_use]
    pub fn sample(&self, t: f64) -> Reference {
        let (theta, rate, accel) = self.angle(t);
        Reference {
            pose: udq::exp(&(self.screw * theta)) * self.start,
            twist: self.screw * rate,
            accel: self.screw * accel,
        }
    }
}

/// What the tip should do.
// The plan is inline (about 11 kB) so that the step reads it without indirection and
// without `alloc`; settings are built once, not copied per tick.
#[expect(
    clippy::large_enum_variant,
    reason = "the plan is inline: no indirection, no alloc in the step"
)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Trajectory {
    /// Move along a screw motion.
    Screw(ScrewMotion),
    /// Hold a pose.
    Hold(Pose),
    /// Follow a planned motion: goals as screw segments ([`crate::plan::Plan`]).
    Planned(Plan),
    /// A reference set before each step (by [`crate::plan::stream::Follower`], for
    /// streamed setpoints): the same at every t.
    Stream(Reference),
}

impl Trajectory {
    /// The desired motion at time t [s] since the start of the run.
    #[must_use]
    pub fn sample(&self, t: f64) -> Reference {
        match self {
            Self::Screw(s) => s.sample(t),
            Self::Hold(pose) => Reference {
                pose: *pose,
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            },
            Self::Planned(plan) => plan.sample(t),
            Self::Stream(reference) => *reference,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> ScrewMotion {
        let start = udq::from_position_rotation(
            Vector3::new(0.15, -0.9, 0.15),
            UnitQuaternion::from_euler_angles(0.0, core::f64::consts::PI, 0.0),
        );
        let thetas = (0.3, 0.3 + core::f64::consts::FRAC_PI_2);
        ScrewMotion::new(
            Vector3::new(0.15, -0.5, 0.15),
            Vector3::z(),
            0.0,
            start,
            thetas,
            20.0,
        )
        .unwrap()
    }

    /// ξ with ẋ = ½ξx from central differences of the pose.
    fn fd_twist(traj: &ScrewMotion, t: f64, h: f64) -> Motion {
        let (a, b) = (
            traj.sample(t - h).pose.into_inner(),
            traj.sample(t + h).pose.into_inner(),
        );
        let b = if a.real.coords.dot(&b.real.coords) < 0.0 {
            -b
        } else {
            b
        };
        let xdot = (b - a) * (0.5 / h);
        udq::vector_parts(&(xdot * traj.sample(t).pose.conjugate().into_inner() * 2.0))
    }

    #[test]
    fn velocity_and_acceleration_are_derivatives_of_the_pose() {
        let traj = paper();
        for &t in &[0.5, 3.0, 7.7, 10.0, 15.2, 19.5] {
            let r = traj.sample(t);
            let fd = fd_twist(&traj, t, 1e-5);
            assert!(
                (fd.to_vector() - r.twist.to_vector()).norm() < 1e-9,
                "t={t}: {fd:?} vs {:?}",
                r.twist
            );
            let h = 1e-4;
            let fd_acc = (traj.sample(t + h).twist.to_vector()
                - traj.sample(t - h).twist.to_vector())
                / (2.0 * h);
            assert!((fd_acc - r.accel.to_vector()).norm() < 1e-9);
            // The tip-point form: ṗ and p̈ are derivatives of p.
            let (pm, pp) = (traj.sample(t - h).point(), traj.sample(t + h).point());
            let pt = r.point();
            assert!(((pp.position - pm.position) / (2.0 * h) - pt.velocity).norm() < 1e-8);
            assert!(((pp.velocity - pm.velocity) / (2.0 * h) - pt.acceleration).norm() < 1e-8);
        }
    }

    #[test]
    fn the_paper_trajectory_keeps_the_tool_pointing_at_the_line() {
        let traj = paper();
        for &t in &[0.0, 5.0, 10.0, 20.0, 25.0] {
            let x = traj.sample(t).pose;
            let p = udq::position(&x);
            // Radius 0.4 m about the vertical line through (0.15, -0.5), height 0.15 m.
            let r = ((p.x - 0.15).powi(2) + (p.y + 0.5).powi(2)).sqrt();
            assert!((r - 0.4).abs() < 1e-12 && (p.z - 0.15).abs() < 1e-12);
            // Tool y points at the line; tool z points down.
            let to_line = (Vector3::new(0.15, -0.5, p.z) - p).normalize();
            assert!((x.rotation() * Vector3::y() - to_line).norm() < 1e-12);
            assert!((x.rotation() * Vector3::z() + Vector3::z()).norm() < 1e-12);
        }
        let (t0, t1) = (traj.angle(0.0), traj.angle(20.0));
        assert_eq!((t0.0, t0.1, t1.1), (0.3, 0.0, 0.0));
        assert!((t1.0 - 0.3 - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
}
