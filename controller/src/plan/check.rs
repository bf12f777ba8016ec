//! Checks of a goal's inputs before anything is planned: finite values, a unit quaternion,
//! positive limits within the configured maxima, a positive duration, a position inside
//! the workspace box. Each failure is a [`Refusal`] naming the value.

use super::limits::{Bound, MotionLimits};
use super::queue::Goal;
use super::refusal::{Field, Limit, Refusal};
use model::udq::{self, Pose};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// How far from 1 a goal quaternion's norm may be: |‖q‖ − 1| ≤ 1e-6 (a single-precision
/// client's rounding, ~6e-8 per component, passes; a hand-typed unnormalised one does not).
/// An accepted quaternion is normalised.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// An axis-aligned box in B the tip's goal must lie in [m].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Workspace {
    /// Lower corner [m].
    pub min: Vector3<f64>,
    /// Upper corner [m].
    pub max: Vector3<f64>,
}

/// What a goal is checked against: the limits' maxima and the workspace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// The largest limits a goal may ask for.
    pub maxima: MotionLimits,
    /// Where a goal may lie.
    pub workspace: Workspace,
}

/// The pose of `position` [m] and unit quaternion `quaternion` = (w, x, y, z), in B.
///
/// # Errors
/// [`Refusal::NotFinite`] (position or orientation), [`Refusal::NotUnitQuaternion`].
pub fn pose(position: &[f64; 3], quaternion: &[f64; 4]) -> Result<Pose, Refusal> {
    if !position.iter().all(|x| x.is_finite()) {
        return Err(Refusal::NotFinite {
            field: Field::Position,
        });
    }
    if !quaternion.iter().all(|x| x.is_finite()) {
        return Err(Refusal::NotFinite {
            field: Field::Orientation,
        });
    }
    let [w, x, y, z] = *quaternion;
    let q = Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(Refusal::NotUnitQuaternion { norm });
    }
    Ok(udq::from_position_rotation(
        Vector3::from(*position),
        UnitQuaternion::new_normalize(q),
    ))
}

/// Every bound of `limits` finite, > 0 and at most the same bound of `max`.
///
/// # Errors
/// [`Refusal::NotFinite`], [`Refusal::LimitNotPositive`], [`Refusal::LimitAboveMaximum`].
pub fn limits(limits: &MotionLimits, max: &MotionLimits) -> Result<(), Refusal> {
    let pairs = |b: &Bound, m: &Bound, names: [Limit; 2]| {
        [
            (b.translation, m.translation, names[0]),
            (b.rotation, m.rotation, names[1]),
        ]
    };
    let all = [
        pairs(
            &limits.velocity,
            &max.velocity,
            [Limit::VelocityTranslation, Limit::VelocityRotation],
        ),
        pairs(
            &limits.acceleration,
            &max.acceleration,
            [Limit::AccelerationTranslation, Limit::AccelerationRotation],
        ),
        pairs(
            &limits.jerk,
            &max.jerk,
            [Limit::JerkTranslation, Limit::JerkRotation],
        ),
    ];
    for (value, max, limit) in all.into_iter().flatten() {
        if !value.is_finite() {
            return Err(Refusal::NotFinite {
                field: Field::Limit,
            });
        }
        if value <= 0.0 {
            return Err(Refusal::LimitNotPositive { limit, value });
        }
        if value > max {
            return Err(Refusal::LimitAboveMaximum { limit, value, max });
        }
    }
    Ok(())
}

/// The pose's position inside `workspace`.
///
/// # Errors
/// [`Refusal::OutsideWorkspace`] for the first coordinate outside.
pub fn workspace(pose: &Pose, workspace: &Workspace) -> Result<(), Refusal> {
    let p = udq::position(pose);
    for axis in 0..3 {
        let (value, min, max) = (p[axis], workspace.min[axis], workspace.max[axis]);
        if !(value >= min && value <= max) {
            return Err(Refusal::OutsideWorkspace {
                axis: axis as u8,
                value,
                min,
                max,
            });
        }
    }
    Ok(())
}

/// A goal from its raw inputs, every one checked against `bounds`.
///
/// # Errors
/// The first failing check's [`Refusal`].
pub fn goal(
    position: &[f64; 3],
    quaternion: &[f64; 4],
    motion: &MotionLimits,
    duration: Option<f64>,
    bounds: &Bounds,
) -> Result<Goal, Refusal> {
    let pose = pose(position, quaternion)?;
    workspace(&pose, &bounds.workspace)?;
    limits(motion, &bounds.maxima)?;
    if let Some(value) = duration {
        if !value.is_finite() {
            return Err(Refusal::NotFinite {
                field: Field::Duration,
            });
        }
        if value <= 0.0 {
            return Err(Refusal::DurationNotPositive { value });
        }
    }
    Ok(Goal {
        pose,
        limits: *motion,
        duration,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> Bounds {
        Bounds {
            maxima: MotionLimits {
                velocity: Bound::new(1.0, 2.0),
                acceleration: Bound::new(5.0, 10.0),
                jerk: Bound::new(50.0, 100.0),
            },
            workspace: Workspace {
                min: Vector3::new(-1.0, -1.5, -0.5),
                max: Vector3::new(1.0, 0.5, 1.0),
            },
        }
    }

    fn ok_limits() -> MotionLimits {
        bounds().maxima.scaled(0.5)
    }

    const Q: [f64; 4] = [0.0, 1.0, 0.0, 0.0];

    #[test]
    fn a_good_goal_passes_and_is_normalised() {
        let q = [0.0, 1.0 + 5e-7, 0.0, 0.0];
        let g = goal(&[0.5, -0.5, 0.2], &q, &ok_limits(), Some(2.0), &bounds()).unwrap();
        assert!((udq::position(&g.pose) - Vector3::new(0.5, -0.5, 0.2)).norm() < 1e-15);
        assert!((g.pose.rotation().into_inner().norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn each_bad_input_is_refused_with_its_reason() {
        let b = bounds();
        let l = ok_limits();
        let refuse = |p: [f64; 3], q: [f64; 4], l: MotionLimits, d: Option<f64>| {
            goal(&p, &q, &l, d, &b).unwrap_err()
        };
        let p = [0.5, -0.5, 0.2];
        assert_eq!(
            refuse([f64::NAN, 0.0, 0.0], Q, l, None),
            Refusal::NotFinite {
                field: Field::Position
            }
        );
        assert_eq!(
            refuse(p, [f64::INFINITY, 0.0, 0.0, 0.0], l, None),
            Refusal::NotFinite {
                field: Field::Orientation
            }
        );
        assert_eq!(refuse(p, [0.0, 1.01, 0.0, 0.0], l, None).code(), 2);
        assert_eq!(
            refuse(p, [0.0; 4], l, None),
            Refusal::NotUnitQuaternion { norm: 0.0 }
        );
        assert_eq!(
            refuse([0.5, -0.5, 1.2], Q, l, None),
            Refusal::OutsideWorkspace {
                axis: 2,
                value: 1.2,
                min: -0.5,
                max: 1.0
            }
        );
        let mut fast = l;
        fast.acceleration.rotation = 11.0;
        assert_eq!(
            refuse(p, Q, fast, None),
            Refusal::LimitAboveMaximum {
                limit: Limit::AccelerationRotation,
                value: 11.0,
                max: 10.0
            }
        );
        let mut zero = l;
        zero.jerk.translation = 0.0;
        assert_eq!(
            refuse(p, Q, zero, None),
            Refusal::LimitNotPositive {
                limit: Limit::JerkTranslation,
                value: 0.0
            }
        );
        let mut nan = l;
        nan.velocity.translation = f64::NAN;
        assert_eq!(
            refuse(p, Q, nan, None),
            Refusal::NotFinite {
                field: Field::Limit
            }
        );
        assert_eq!(
            refuse(p, Q, l, Some(0.0)),
            Refusal::DurationNotPositive { value: 0.0 }
        );
        assert_eq!(
            refuse(p, Q, l, Some(f64::NAN)),
            Refusal::NotFinite {
                field: Field::Duration
            }
        );
    }
}
