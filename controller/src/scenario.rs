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
use scenario::{ConfigError, LawKind, Scenario, TrajectoryConfig};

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
