//! The scenario's `[control]` and `[trajectory]` sections (std): the control law, gains,
//! damped least-squares μ, posture task and reflexes, and the desired tip motion
//! (`model::scenario` reads the shared sections, `control.rate_hz` among them; this crate
//! owns these). Unknown keys are refused, and every error names the file and the key.

use crate::law::{Gains, Law};
use crate::step::{SafetyLimits, Settings};
use crate::torque::NullSpaceTask;
use crate::trajectory::{ScrewMotion, Trajectory};
use model::Chain;
use model::check::Range;
use model::scenario::{ConfigError, Scenario};
use model::udq;
use nalgebra::{SVector, UnitQuaternion, Vector3, Vector6};
use serde::Deserialize;
use serde::de::IgnoredAny;

/// The controller's sections of a scenario.
#[derive(Clone, Debug, Deserialize)]
pub struct ControlSections {
    /// `[trajectory]`: what the tip should do.
    pub trajectory: TrajectoryConfig,
    /// `[control]`: the law, gains and reflexes.
    pub control: ControlConfig,
}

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

/// Which control law.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LawKind {
    /// Eq 35.
    Coupled,
    /// Eq 39.
    Decoupled,
}

/// A gain: one number for all six axes, or six [rotation x y z, translation x y z].
#[derive(Clone, Copy, Debug, Deserialize, serde::Serialize, PartialEq)]
#[serde(
    untagged,
    expecting = "a number, or a list of 6 numbers [rot x, y, z, trans x, y, z]"
)]
pub enum Gain {
    /// The same on every axis.
    Uniform(f64),
    /// Per axis.
    Diagonal([f64; 6]),
}

impl Gain {
    fn vector(&self) -> Vector6<f64> {
        match self {
            Self::Uniform(k) => Vector6::repeat(*k),
            Self::Diagonal(k) => Vector6::from_column_slice(k),
        }
    }
}

/// `[control]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Coupled or decoupled.
    pub law: LawKind,
    /// K_p [1/s²].
    pub kp: Gain,
    /// K_v [1/s].
    pub kv: Gain,
    /// Control rate [Hz]: read with the shared sections (`Scenario::control_rate_hz`).
    #[serde(default)]
    pub rate_hz: Option<IgnoredAny>,
    /// μ of the damped least-squares inverse.
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// Posture task for redundant arms; off when absent.
    #[serde(default)]
    pub null_space: Option<NullSpaceConfig>,
    /// Reflexes on the measured state.
    #[serde(default)]
    pub limits: LimitsConfig,
}

fn default_damping() -> f64 {
    1e-3
}

/// `[control.null_space]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NullSpaceConfig {
    /// Rest posture; the initial q when absent.
    #[serde(default)]
    pub rest: Option<Vec<f64>>,
    /// Stiffness [1/s²].
    pub kp: f64,
    /// Damping [1/s].
    pub kd: f64,
}

/// `[control.limits]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    /// Fault above this multiple of the URDF velocity limit; off when absent.
    #[serde(default)]
    pub velocity_scale: Option<f64>,
    /// Fault this far [rad or m] outside the URDF position limits; off when absent.
    #[serde(default)]
    pub position_margin: Option<f64>,
    /// End of run: fail (exit status 5) when more than this fraction of the ticks had a
    /// torque saturated; absent: warn above [`WARN_SATURATED_FRACTION`].
    #[serde(default)]
    pub max_saturated_fraction: Option<f64>,
    /// End of run: fail when the final tip position error exceeds this [m]; absent: warn
    /// above [`WARN_FINAL_POSITION_ERROR`].
    #[serde(default)]
    pub max_final_position_error: Option<f64>,
    /// End of run: fail when the final tip orientation error exceeds this [rad]; absent:
    /// warn above [`WARN_FINAL_ORIENTATION_ERROR`].
    #[serde(default)]
    pub max_final_orientation_error: Option<f64>,
}

/// Saturated on most of its ticks: warned without `max_saturated_fraction`.
pub const WARN_SATURATED_FRACTION: f64 = 0.5;
/// Far from its goal [m]: warned without `max_final_position_error`.
pub const WARN_FINAL_POSITION_ERROR: f64 = 0.01;
/// Far from its goal [rad]: warned without `max_final_orientation_error`.
pub const WARN_FINAL_ORIENTATION_ERROR: f64 = 0.1;

/// A run's end measured against `[control.limits]`' end-of-run keys: a warning always, a
/// failure where the scenario set the key.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// The key (`control.limits.…`).
    pub key: &'static str,
    /// The run's value (a fraction, m or rad).
    pub value: f64,
    /// The limit it exceeded: the key's value, or the warning's default.
    pub limit: f64,
    /// The scenario set the key: the run fails.
    pub fails: bool,
    /// What the value is, in words.
    pub what: String,
    /// The limit, in words (with its unit).
    pub limit_text: String,
}

impl core::fmt::Display for Finding {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.fails {
            write!(f, "{} (over {} = {})", self.what, self.key, self.limit_text)
        } else {
            write!(
                f,
                "{} (over {}; set {} in the scenario to fail such a run)",
                self.what, self.limit_text, self.key
            )
        }
    }
}

impl LimitsConfig {
    /// What the run's `summary` exceeds: saturation on more than `max_saturated_fraction`
    /// of its ticks, a final position or orientation error over its key, each warned at the
    /// defaults when the key is absent.
    #[must_use]
    pub fn judge(&self, summary: &crate::metrics::TrackingSummary) -> Vec<Finding> {
        let mut out = Vec::new();
        // The limit in words: a fraction in %, metres in mm, radians in mrad.
        let mut check = |key, value: f64, set: Option<f64>, default, what: String, unit| {
            let limit = set.unwrap_or(default);
            if value > limit || value.is_nan() {
                let scaled = limit * if unit == "%" { 100.0 } else { 1e3 };
                // Rounded to 1e-6 of the unit: 0.007 m is "7 mm", not "7.000000000000001 mm".
                let limit_text = format!("{} {unit}", (scaled * 1e6).round() / 1e6);
                out.push(Finding {
                    key,
                    value,
                    limit,
                    fails: set.is_some(),
                    what,
                    limit_text,
                });
            }
        };
        // Why, often: a joint held at its stop (the URDF's limits are the robot's).
        let stops = match summary.position_limit_ticks {
            0 => String::new(),
            n => format!(
                "; {n} of {} ticks had a joint at or beyond its position limit: the goal may lie past the joints' stops",
                summary.ticks
            ),
        };
        if summary.ticks > 0 {
            let fraction = summary.saturated_ticks as f64 / summary.ticks as f64;
            check(
                "control.limits.max_saturated_fraction",
                fraction,
                self.max_saturated_fraction,
                WARN_SATURATED_FRACTION,
                format!(
                    "a torque saturated on {:.1} % of the ticks ({} of {}{stops})",
                    100.0 * fraction,
                    summary.saturated_ticks,
                    summary.ticks,
                ),
                "%",
            );
        }
        check(
            "control.limits.max_final_position_error",
            summary.final_pos_err_m,
            self.max_final_position_error,
            WARN_FINAL_POSITION_ERROR,
            format!(
                "the tip ended {:.1} mm from its goal{stops}",
                summary.final_pos_err_m * 1e3
            ),
            "mm",
        );
        check(
            "control.limits.max_final_orientation_error",
            summary.final_orient_err_rad,
            self.max_final_orientation_error,
            WARN_FINAL_ORIENTATION_ERROR,
            format!(
                "the tip ended {:.1} mrad from its goal orientation{stops}",
                summary.final_orient_err_rad * 1e3
            ),
            "mrad",
        );
        out
    }
}

/// `control.kp`, `control.kv` and the null-space gains [1/s², 1/s].
pub const GAIN: Range = Range::closed(0.0, 1e5, "");
/// `control.damping`: μ of the damped least-squares inverse.
pub const DAMPING: Range = Range::closed(0.0, 1.0, "");
/// `trajectory.duration` [s].
pub const TRAJECTORY_DURATION: Range = Range::closed(0.1, 3600.0, "s");
/// Every coordinate of `trajectory.line_point`, `start_position`, `position` [m].
pub const POSITION: Range = Range::closed(-100.0, 100.0, "m");
/// `trajectory.theta_start`, `theta_end`, and each of `start_rpy`, `rpy` [rad].
pub const ANGLE: Range = Range::closed(-1000.0, 1000.0, "rad");
/// `trajectory.pitch` [m/rad].
pub const PITCH: Range = Range::closed(-100.0, 100.0, "m/rad");
/// `control.limits.velocity_scale`.
pub const VELOCITY_SCALE: Range = Range::above(0.0, 1e3, "");
/// `control.limits.position_margin` [rad or m].
pub const POSITION_MARGIN: Range = Range::closed(0.0, 1e3, "rad or m");
/// `control.limits.max_saturated_fraction`.
pub const SATURATED_FRACTION: Range = Range::closed(0.0, 1.0, "");
/// `control.limits.max_final_position_error` [m].
pub const FINAL_POSITION_ERROR: Range = Range::closed(0.0, 10.0, "m");
/// `control.limits.max_final_orientation_error` [rad] (π is the largest orientation error).
pub const FINAL_ORIENTATION_ERROR: Range = Range::closed(0.0, 3.2, "rad");

impl ControlSections {
    /// Reads and checks `[control]` and `[trajectory]` of `scenario`.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn load(scenario: &Scenario) -> Result<Self, ConfigError> {
        let sections: Self = scenario.view()?;
        sections.check(scenario)?;
        Ok(sections)
    }

    /// Checks every value's range (after a change, too).
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self, s: &Scenario) -> Result<(), ConfigError> {
        self.check_trajectory(s)?;
        let c = &self.control;
        for (key, gain) in [("control.kp", &c.kp), ("control.kv", &c.kv)] {
            for k in gain.vector().iter() {
                s.range(key, *k, GAIN)?;
            }
        }
        s.range("control.damping", c.damping, DAMPING)?;
        if let Some(ns) = &c.null_space {
            if let Some(rest) = &ns.rest {
                s.joints("control.null_space.rest", rest)?;
            }
            s.range("control.null_space.kp", ns.kp, GAIN)?;
            s.range("control.null_space.kd", ns.kd, GAIN)?;
        }
        if let Some(v) = c.limits.velocity_scale {
            s.range("control.limits.velocity_scale", v, VELOCITY_SCALE)?;
        }
        if let Some(m) = c.limits.position_margin {
            s.range("control.limits.position_margin", m, POSITION_MARGIN)?;
        }
        for (key, value, range) in [
            (
                "control.limits.max_saturated_fraction",
                c.limits.max_saturated_fraction,
                SATURATED_FRACTION,
            ),
            (
                "control.limits.max_final_position_error",
                c.limits.max_final_position_error,
                FINAL_POSITION_ERROR,
            ),
            (
                "control.limits.max_final_orientation_error",
                c.limits.max_final_orientation_error,
                FINAL_ORIENTATION_ERROR,
            ),
        ] {
            if let Some(v) = value {
                s.range(key, v, range)?;
            }
        }
        Ok(())
    }

    fn check_trajectory(&self, s: &Scenario) -> Result<(), ConfigError> {
        match &self.trajectory {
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
                if Vector3::from(*line_direction).norm() < 1e-9 {
                    return Err(s
                        .key("trajectory.line_direction")
                        .invalid("expected a non-zero vector"))?;
                }
                s.range("trajectory.pitch", *pitch, PITCH)?;
                s.each("trajectory.start_position", start_position, POSITION)?;
                s.each("trajectory.start_rpy", start_rpy, ANGLE)
            }
            TrajectoryConfig::Hold { position, rpy } => {
                if let Some(p) = position {
                    s.each("trajectory.position", p, POSITION)?;
                }
                if let Some(r) = rpy {
                    s.each("trajectory.rpy", r, ANGLE)?;
                }
                Ok(())
            }
        }
    }

    /// Simulated duration of a run [s]: `run.duration`, else the trajectory's (a hold: 10 s).
    #[must_use]
    pub fn duration(&self, s: &Scenario) -> f64 {
        s.run.duration.unwrap_or(match &self.trajectory {
            TrajectoryConfig::Screw { duration, .. } => *duration,
            TrajectoryConfig::Hold { .. } => 10.0,
        })
    }

    /// The controller settings on `chain` (for the initial tip pose of a hold).
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] if the screw motion cannot be built.
    pub fn settings<const N: usize>(
        &self,
        s: &Scenario,
        chain: &Chain<N>,
    ) -> Result<Settings<N>, ConfigError> {
        let c = &self.control;
        let gains = Gains {
            kp: c.kp.vector(),
            kv: c.kv.vector(),
        };
        let law = match c.law {
            LawKind::Coupled => Law::Coupled(gains),
            LawKind::Decoupled => Law::Decoupled(gains),
        };
        let initial = s.initial_state::<N>();
        let trajectory = match &self.trajectory {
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
                let start =
                    udq::from_position_rotation(Vector3::from(*start_position), rpy(start_rpy));
                let screw = ScrewMotion::new(
                    Vector3::from(*line_point),
                    Vector3::from(*line_direction),
                    *pitch,
                    start,
                    (*theta_start, *theta_end),
                    *duration,
                )
                .map_err(|e| s.key("trajectory").invalid(e.to_string()))?;
                Trajectory::Screw(screw)
            }
            TrajectoryConfig::Hold { position, rpy: r } => {
                let here = chain.forward_kinematics(&initial.q);
                let p = position.map_or_else(|| udq::position(&here), Vector3::from);
                let rot = r.as_ref().map_or_else(|| here.rotation(), rpy);
                Trajectory::Hold(udq::from_position_rotation(p, rot))
            }
        };
        let null_space = c.null_space.as_ref().map(|ns| NullSpaceTask {
            rest: ns
                .rest
                .as_deref()
                .map_or(initial.q, SVector::from_column_slice),
            kp: ns.kp,
            kd: ns.kd,
        });
        Ok(Settings {
            law,
            trajectory,
            damping: c.damping,
            null_space,
            limits: SafetyLimits {
                velocity_scale: c.limits.velocity_scale,
                position_margin: c.limits.position_margin,
            },
        })
    }
}

fn rpy(r: &[f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(r[0], r[1], r[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::TrackingSummary;

    fn run(
        saturated_ticks: u64,
        final_pos_err_m: f64,
        final_orient_err_rad: f64,
    ) -> TrackingSummary {
        TrackingSummary {
            ticks: 1000,
            saturated_ticks,
            final_pos_err_m,
            final_orient_err_rad,
            ..TrackingSummary::default()
        }
    }

    #[test]
    fn a_run_that_saturates_or_ends_far_off_is_warned_and_fails_where_asked() {
        let none = LimitsConfig::default();
        assert!(none.judge(&run(400, 0.005, 0.05)).is_empty());
        let warned = none.judge(&run(920, 0.0279, 0.05));
        assert_eq!(warned.len(), 2, "{warned:?}");
        assert!(warned.iter().all(|f| !f.fails));
        assert_eq!(warned[0].key, "control.limits.max_saturated_fraction");
        assert_eq!(warned[0].value, 0.92);
        assert_eq!(
            warned[1].to_string(),
            "the tip ended 27.9 mm from its goal (over 10 mm; set control.limits.max_final_position_error in the scenario to fail such a run)"
        );
        let odd = LimitsConfig {
            max_final_position_error: Some(0.007),
            ..LimitsConfig::default()
        };
        assert!(
            odd.judge(&run(0, 0.0279, 0.0))[0]
                .to_string()
                .ends_with("= 7 mm)")
        );
        let asked = LimitsConfig {
            max_saturated_fraction: Some(0.1),
            max_final_orientation_error: Some(0.01),
            ..LimitsConfig::default()
        };
        let failed = asked.judge(&run(200, 0.001, 0.02));
        assert_eq!(failed.len(), 2, "{failed:?}");
        assert!(failed.iter().all(|f| f.fails));
        assert_eq!(
            failed[0].to_string(),
            "a torque saturated on 20.0 % of the ticks (200 of 1000) (over control.limits.max_saturated_fraction = 10 %)"
        );
        assert!(
            asked.judge(&run(100, 0.001, 0.01)).is_empty(),
            "at the limit passes"
        );
        let pressed = TrackingSummary {
            position_limit_ticks: 700,
            ..run(0, 0.05, 0.0)
        };
        assert_eq!(
            none.judge(&pressed)[0].what,
            "the tip ended 50.0 mm from its goal; 700 of 1000 ticks had a joint at or beyond its position limit: the goal may lie past the joints' stops"
        );
        assert_eq!(none.judge(&run(0, f64::NAN, 0.0)).len(), 1, "NaN is far");
    }
}
