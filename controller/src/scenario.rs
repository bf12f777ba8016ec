//! The controller's settings from a scenario's `[control]` and `[trajectory]` (whose keys
//! and ranges are the `scenario` crate's): the law and its gains, the desired motion, the
//! damped least-squares μ, the posture task and the reflexes.

use crate::law::{Gains, Law};
use crate::step::{SafetyLimits, Settings};
use crate::torque::NullSpaceTask;
use crate::trajectory::{ScrewMotion, Trajectory};
use model::Chain;
use model::udq;
use nalgebra::{SVector, UnitQuaternion, Vector3};
use scenario::{ConfigError, LawKind, LimitsConfig, Scenario, TrajectoryConfig};

/// The controller settings of scenario `s` on `chain` (for the initial tip pose of a hold).
///
/// # Errors
/// [`ConfigError::Invalid`] if the screw motion cannot be built.
pub fn settings<const N: usize>(
    s: &Scenario,
    chain: &Chain<N>,
) -> Result<Settings<N>, ConfigError> {
    let c = &s.control;
    let gains = Gains {
        kp: c.kp.vector(),
        kv: c.kv.vector(),
    };
    let law = match c.law {
        LawKind::Coupled => Law::Coupled(gains),
        LawKind::Decoupled => Law::Decoupled(gains),
    };
    let initial = s.initial_state::<N>();
    let trajectory = match &s.trajectory {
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
            let start = udq::from_position_rotation(Vector3::from(*start_position), rpy(start_rpy));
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

fn rpy(r: &[f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(r[0], r[1], r[2])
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

/// What the run's `summary` exceeds of `limits` (`[control.limits]`): saturation on more
/// than `max_saturated_fraction` of its ticks, a final position or orientation error over
/// its key, each warned at the defaults when the key is absent.
#[must_use]
pub fn judge(limits: &LimitsConfig, summary: &crate::metrics::TrackingSummary) -> Vec<Finding> {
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
            limits.max_saturated_fraction,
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
        limits.max_final_position_error,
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
        limits.max_final_orientation_error,
        WARN_FINAL_ORIENTATION_ERROR,
        format!(
            "the tip ended {:.1} mrad from its goal orientation{stops}",
            summary.final_orient_err_rad * 1e3
        ),
        "mrad",
    );
    out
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
        assert!(judge(&none, &run(400, 0.005, 0.05)).is_empty());
        let warned = judge(&none, &run(920, 0.0279, 0.05));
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
            judge(&odd, &run(0, 0.0279, 0.0))[0]
                .to_string()
                .ends_with("= 7 mm)")
        );
        let asked = LimitsConfig {
            max_saturated_fraction: Some(0.1),
            max_final_orientation_error: Some(0.01),
            ..LimitsConfig::default()
        };
        let failed = judge(&asked, &run(200, 0.001, 0.02));
        assert_eq!(failed.len(), 2, "{failed:?}");
        assert!(failed.iter().all(|f| f.fails));
        assert_eq!(
            failed[0].to_string(),
            "a torque saturated on 20.0 % of the ticks (200 of 1000) (over control.limits.max_saturated_fraction = 10 %)"
        );
        assert!(
            judge(&asked, &run(100, 0.001, 0.01)).is_empty(),
            "at the limit passes"
        );
        let pressed = TrackingSummary {
            position_limit_ticks: 700,
            ..run(0, 0.05, 0.0)
        };
        assert_eq!(
            judge(&none, &pressed)[0].what,
            "the tip ended 50.0 mm from its goal; 700 of 1000 ticks had a joint at or beyond its position limit: the goal may lie past the joints' stops"
        );
        assert_eq!(judge(&none, &run(0, f64::NAN, 0.0)).len(), 1, "NaN is far");
    }
}
