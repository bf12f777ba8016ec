//! The controller's settings from a scenario's `[control]`, `[trajectory]` and `[goals]`
//! (whose keys and ranges are the `scenario` crate's): the law and its gains, the desired
//! motion, the damped least-squares μ, the posture task and the reflexes; what goals may
//! ask and how they are executed.

use crate::goal::GoalSettings;
use crate::law::{Gains, Law};
use crate::plan::check::{Bounds, Workspace};
use crate::plan::feasible::{Follow, follow};
use crate::plan::limits::{Bound, MotionLimits};
use crate::plan::refusal::describe;
use crate::plan::{Goal, Plan, Profiler};
use crate::step::{SafetyLimits, Settings};
use crate::torque::NullSpaceTask;
use crate::trajectory::{ScrewMotion, Trajectory};
use model::Chain;
use model::udq::{self, Pose};
use nalgebra::{Quaternion, SVector, UnitQuaternion, Vector3};
use scenario::goals::Limits;
use scenario::{ConfigError, LawKind, LimitsConfig, Scenario, TrajectoryConfig, WaypointConfig};

/// The controller settings of scenario `s` on `chain` (for the initial tip pose of a hold).
///
/// The paper scenario: the coupled law at K_p = 190, K_v = 6, damped least squares with
/// μ = 1e-3 and no posture task:
///
/// ```
/// # use controller::law::Law;
/// # use scenario::Scenario;
/// let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/scenarios/paper.toml");
/// let s = Scenario::load(&file).unwrap();
/// let settings = controller::scenario::settings(&s, &s.chain::<7>().unwrap()).unwrap();
/// let Law::Coupled(gains) = settings.law else { panic!("{:?}", settings.law) };
/// assert_eq!((gains.kp[0], gains.kv[5]), (190.0, 6.0));
/// assert_eq!(settings.damping, 1e-3);
/// assert!(settings.null_space.is_none() && !controller::scenario::idle(&s));
/// ```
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
        // Until the first tick puts it at the plant's first state (`goal::Executor::start`).
        TrajectoryConfig::Idle {} => Trajectory::Hold(chain.forward_kinematics(&initial.q)),
        TrajectoryConfig::Waypoints {
            blend, waypoints, ..
        } => Trajectory::Planned(waypoint_plan(s, chain, waypoints, *blend)?),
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

/// True for the scenario's `idle` trajectory: hold at the plant's first state.
#[must_use]
pub fn idle(s: &Scenario) -> bool {
    matches!(s.trajectory, TrajectoryConfig::Idle {})
}

fn motion_limits(l: &Limits) -> MotionLimits {
    let b = |v: [f64; 2]| Bound::new(v[0], v[1]);
    MotionLimits {
        velocity: b(l.velocity),
        acceleration: b(l.acceleration),
        jerk: b(l.jerk),
    }
}

/// What goals are checked against: `[goals]`'s maxima and workspace box.
#[must_use]
pub fn bounds(s: &Scenario) -> Bounds {
    let g = s.goals.resolve();
    Bounds {
        maxima: motion_limits(&g.max),
        workspace: Workspace {
            min: Vector3::from(g.workspace_min),
            max: Vector3::from(g.workspace_max),
        },
    }
}

/// The limits a goal that gives none gets: `[goals.default]`.
#[must_use]
pub fn default_limits(s: &Scenario) -> MotionLimits {
    motion_limits(&s.goals.resolve().default)
}

/// How goals are executed: a motion handed over stops within `[goals.max]`, a stream
/// times out after `goals.stream_timeout` and is predicted two control periods ahead.
#[must_use]
pub fn goal_settings(s: &Scenario) -> GoalSettings {
    let g = s.goals.resolve();
    GoalSettings {
        stop_limits: motion_limits(&g.max),
        stream_timeout: g.stream_timeout,
        stream_horizon: 2.0 * s.control_period(),
        tolerance: Some(g.tolerance),
    }
}

/// How a goal's path is followed to check it: the law's μ, one control period a step.
#[must_use]
pub fn follow_settings(s: &Scenario) -> Follow {
    Follow {
        damping: s.control.damping,
        step: s.control_period(),
        ..Follow::default()
    }
}

/// The pose of a waypoint of the file (its ranges checked by the scenario crate).
#[must_use]
pub fn waypoint_pose(w: &WaypointConfig) -> Pose {
    let rotation = match (&w.rpy, &w.quaternion) {
        (Some(r), _) => rpy(r),
        (None, Some(q)) => UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3])),
        (None, None) => UnitQuaternion::identity(),
    };
    udq::from_position_rotation(Vector3::from(w.position), rotation)
}

/// The goals of a waypoint list: a timed waypoint within `[goals.max]`'s limits, an
/// untimed one within `[goals.default]`'s.
#[must_use]
pub fn waypoint_goals(s: &Scenario, waypoints: &[WaypointConfig]) -> Vec<Goal> {
    let (max, default) = (motion_limits(&s.goals.resolve().max), default_limits(s));
    waypoints
        .iter()
        .map(|w| Goal {
            pose: waypoint_pose(w),
            limits: if w.duration.is_some() { max } else { default },
            duration: w.duration,
        })
        .collect()
}

/// `trajectory.waypoints` as a plan from the tip pose of `[initial]` at t = 0, checked as
/// a goal is: each pose inside the workspace, the plan followed by differential IK from
/// `[initial]`'s q.
fn waypoint_plan<const N: usize>(
    s: &Scenario,
    chain: &Chain<N>,
    waypoints: &[WaypointConfig],
    blend: bool,
) -> Result<Plan, ConfigError> {
    let q0 = s.initial_state::<N>().q;
    let mut plan = Plan::hold(chain.forward_kinematics(&q0), 0.0);
    let mut profiler = Profiler::new();
    let b = bounds(s);
    let at = |i: usize| s.key(&format!("trajectory.waypoints[{i}]"));
    for (i, g) in waypoint_goals(s, waypoints).iter().enumerate() {
        crate::plan::check::workspace(&g.pose, &b.workspace)
            .and_then(|()| plan.append(0.0, g, blend, &mut profiler))
            .map_err(|r| at(i).invalid(r.to_string()))?;
    }
    if let Err(refusal) = follow(chain, &q0, &plan, 0.0, &follow_settings(s)) {
        let when = match refusal {
            crate::plan::Refusal::JointPositionLimit { time, .. }
            | crate::plan::Refusal::JointVelocityLimit { time, .. }
            | crate::plan::Refusal::Unreachable { time, .. } => time,
            _ => 0.0,
        };
        let i = plan
            .segments()
            .position(|seg| seg.end >= when)
            .unwrap_or(waypoints.len() - 1);
        return Err(at(i)
            .invalid(format!(
                "the arm cannot follow the path from [initial] to it: {}",
                describe(&refusal, &s.chain.joint_names)
            ))
            .into());
    }
    Ok(plan)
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
