//! `[trajectory]`: the desired tip motion, in the chain's base frame.

use crate::check::Range;
use crate::{ConfigError, Scenario};
use model::number::Number;
use nalgebra::Vector3;
use serde::Deserialize;

/// `[trajectory]`: the desired tip motion, in the base frame.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectoryConfig {
    /// The paper's screw motion: x_d = exp(θ(t)/2·ŝ)·S, θ a cubic from θ_i to θ_f over T.
    Screw {
        /// T [s].
        duration: f64,
        /// θ_i [rad].
        theta_start: f64,
        /// θ_f [rad].
        theta_end: f64,
        /// A point of the line [m].
        line_point: [f64; 3],
        /// The line's direction.
        line_direction: [f64; 3],
        /// Translation along the line per radian [m/rad].
        #[serde(default)]
        pitch: f64,
        /// Position of the start pose S [m].
        start_position: [f64; 3],
        /// Orientation of S as URDF roll, pitch, yaw [rad].
        start_rpy: [f64; 3],
    },
    /// Hold a pose: the given one, or the initial tip pose when absent.
    Hold {
        /// Position [m].
        #[serde(default)]
        position: Option<[f64; 3]>,
        /// Orientation as roll, pitch, yaw [rad].
        #[serde(default)]
        rpy: Option<[f64; 3]>,
    },
}

/// `trajectory.duration` [s].
pub const TRAJECTORY_DURATION: Range = Range::closed(0.1, 3600.0, "s");
/// Every coordinate of `trajectory.line_point`, `start_position`, `position` [m].
pub const POSITION: Range = Range::closed(-100.0, 100.0, "m");
/// `trajectory.theta_start`, `theta_end` [rad]: the screw's angle, which may turn many
/// times over a long motion.
pub const ANGLE: Range = Range::closed(-1000.0, 1000.0, "rad");
/// Each of `trajectory.start_rpy`, `rpy` [rad]: the angles of one orientation, as URDF
/// `<origin rpy>` (`model::urdf::bounds::ANGLE_RAD`: every rotation has angles within ±π,
/// and ten radians leaves every spelling of one within a turn).
pub const RPY: Range = Range::closed(
    -model::urdf::bounds::ANGLE_RAD,
    model::urdf::bounds::ANGLE_RAD,
    "rad",
);
/// The length `trajectory.line_direction` must have at least. It is normalised, so its
/// length does not matter, except that a vector this short is zero written with rounding
/// noise (2e-9 is a typo of 0), whose direction is the noise's; the same rule as URDF
/// `<axis>` (`model::urdf::bounds::AXIS_LENGTH`).
pub const DIRECTION_LENGTH: f64 = model::urdf::bounds::AXIS_LENGTH;
/// `trajectory.pitch` [m/rad].
pub const PITCH: Range = Range::closed(-100.0, 100.0, "m/rad");

impl TrajectoryConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self, s: &Scenario) -> Result<(), ConfigError> {
        match self {
            TrajectoryConfig::Screw {
                duration,
                theta_start,
                theta_end,
                line_point,
                line_direction,
                pitch,
                start_position,
                start_rpy,
            } => {
                s.range("trajectory.duration", *duration, TRAJECTORY_DURATION)?;
                s.range("trajectory.theta_start", *theta_start, ANGLE)?;
                s.range("trajectory.theta_end", *theta_end, ANGLE)?;
                s.each("trajectory.line_point", line_point, POSITION)?;
                s.each("trajectory.line_direction", line_direction, POSITION)?;
                let length = Vector3::from(*line_direction).norm();
                if length < DIRECTION_LENGTH {
                    return Err(s.key("trajectory.line_direction").invalid(format!(
                        "expected a direction of length ≥ {DIRECTION_LENGTH} (it is normalised; a shorter one is zero up to rounding), got length {}",
                        Number(length)
                    )))?;
                }
                s.range("trajectory.pitch", *pitch, PITCH)?;
                s.each("trajectory.start_position", start_position, POSITION)?;
                s.each("trajectory.start_rpy", start_rpy, RPY)
            }
            TrajectoryConfig::Hold { position, rpy } => {
                if let Some(p) = position {
                    s.each("trajectory.position", p, POSITION)?;
                }
                if let Some(r) = rpy {
                    s.each("trajectory.rpy", r, RPY)?;
                }
                Ok(())
            }
        }
    }

    /// The motion's own duration [s] (a hold: 10 s), when `run.duration` gives none.
    #[must_use]
    pub fn duration(&self) -> f64 {
        match self {
            Self::Screw { duration, .. } => *duration,
            Self::Hold { .. } => 10.0,
        }
    }
}
