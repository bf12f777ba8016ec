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
use scenario::{ConfigError, LawKind, Scenario, TrajectoryConfig, WaypointConfig};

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
