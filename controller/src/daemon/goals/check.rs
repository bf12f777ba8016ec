//! A request resolved and checked before the arm moves (`protocol/RUNTIME.md`, "A goal's
//! life"): its limits (0: the scenario's default; at most its maxima), its poses (finite,
//! unit quaternions, resolved from their frame against the reference pose, inside the
//! workspace), its durations, the plan it makes from the loop's trajectory
//! ([`Executor::predict`], the loop's own code) and, for a `MoveTo` or `Waypoints`, that
//! the arm can follow that plan from its joint state (differential IK with the law's damped
//! least squares). A stream setpoint's twist and acceleration are checked against its
//! stream's limits as the loop's filter would refuse them.

#![expect(
    clippy::result_large_err,
    reason = "a Rejection holds its message in place, without allocating: 200 bytes, moved only when a request is refused"
)]

use super::status::Rejection;
use crate::goal::{self, Executor, GoalSettings, Op};
use crate::plan::Plan;
use crate::plan::check::{self, Bounds};
use crate::plan::feasible::{Follow, follow};
use crate::plan::limits::MotionLimits;
use crate::plan::refusal::{Field, Limit, Refusal};
use crate::trajectory::Trajectory;
use model::Chain;
use model::screw::Motion;
use model::udq::{self, Pose};
use nalgebra::{SVector, Vector3};
use protocol::client_to_controller::{Frame, GoalKind, GoalRequest, RequestFlags};

/// What goals are checked with.
pub struct Checker<const N: usize> {
    chain: Chain<N>,
    names: Vec<String>,
    bounds: Bounds,
    defaults: MotionLimits,
    follow: Follow,
    predictor: Executor,
}

impl<const N: usize> Checker<N> {
    /// A checker for `chain` (its joints named `names`), goals bounded by `bounds`, a
    /// goal's 0 limits taking `defaults`, paths followed as `follow` says, plans predicted
    /// as the loop's executor makes them with `settings`.
    #[must_use]
    pub fn new(
        chain: Chain<N>,
        names: Vec<String>,
        bounds: Bounds,
        defaults: MotionLimits,
        follow: Follow,
        settings: GoalSettings,
    ) -> Self {
        Self {
            chain,
            names,
            bounds,
            defaults,
            follow,
            predictor: Executor::new(settings, false),
        }
    }

    fn refused(&self, refusal: &Refusal) -> Rejection {
        Rejection::of(refusal, &self.names)
    }

    /// The request's limits: each 0 the default, every one finite, > 0, at most the maximum.
    ///
    /// # Errors
    /// `NotFinite`, `LimitNotPositive`, `LimitAboveMaximum`.
    pub fn limits(&self, request: &GoalRequest) -> Result<MotionLimits, Rejection> {
        let pick = |asked: f64, default: f64| if asked == 0.0 { default } else { asked };
        let d = &self.defaults;
        let mut l = goal::limits(request);
        for (v, dv) in [
            (&mut l.velocity.translation, d.velocity.translation),
            (&mut l.velocity.rotation, d.velocity.rotation),
            (&mut l.acceleration.translation, d.acceleration.translation),
            (&mut l.acceleration.rotation, d.acceleration.rotation),
            (&mut l.jerk.translation, d.jerk.translation),
            (&mut l.jerk.rotation, d.jerk.rotation),
        ] {
            *v = pick(*v, dv);
        }
        check::limits(&l, &self.bounds.maxima).map_err(|r| self.refused(&r))?;
        Ok(l)
    }

    /// The request resolved against `anchor` (the reference pose for `Relative` and
    /// `Tool`): frame `Base`, poses in B and checked, limits filled in, durations checked,
    /// a stream's twist and acceleration in B's axes; nothing else of the request but its
    /// ids, kind, flags and counts.
    ///
    /// # Errors
    /// The first failing check's [`Rejection`].
    pub fn resolve(&self, request: &GoalRequest, anchor: &Pose) -> Result<GoalRequest, Rejection> {
        let mut out = GoalRequest::zeroed();
        out.sequence = request.sequence;
        out.timestamp_ns = request.timestamp_ns;
        out.client_instance = request.client_instance;
        out.goal_id = request.goal_id;
        out.controller_instance = request.controller_instance;
        out.target_client = request.target_client;
        out.target_goal = request.target_goal;
        out.kind = request.kind;
        out.flags = request.flags;
        out.pose_count = request.pose_count;
        let l = self.limits(request)?;
        out.max_velocity = [l.velocity.translation, l.velocity.rotation];
        out.max_acceleration = [l.acceleration.translation, l.acceleration.rotation];
        out.max_jerk = [l.jerk.translation, l.jerk.rotation];
        let n = request.used_poses().len();
        if n == 0 {
            return Ok(out);
        }
        out.frame = Frame::Base.into();
        let frame = request.frame().unwrap_or(Frame::Base);
        for (i, p) in request.used_poses().iter().enumerate() {
            let at = |r: Refusal| self.refused(&r).at_waypoint(i, n);
            let local = check::pose(&p.position, &p.orientation).map_err(at)?;
            let pose = match frame {
                Frame::Base => local,
                Frame::Relative => udq::from_position_rotation(
                    udq::position(anchor) + udq::position(&local),
                    local.rotation() * anchor.rotation(),
                ),
                Frame::Tool => *anchor * local,
            };
            check::workspace(&pose, &self.bounds.workspace).map_err(at)?;
            out.poses[i] = goal::wire_pose(&pose);
            let d = request.durations[i];
            if !d.is_finite() {
                return Err(at(Refusal::NotFinite {
                    field: Field::Duration,
                }));
            }
            if d < 0.0 {
                return Err(at(Refusal::DurationNotPositive { value: d }));
            }
            out.durations[i] = d;
        }
        if request.kind == GoalKind::Stream as u32 {
            let axes = if frame == Frame::Tool {
                anchor.rotation()
            } else {
                nalgebra::UnitQuaternion::identity()
            };
            let rotate = |v: &[f64; 6], flag: RequestFlags, field: Field| {
                if !request.flags.contains(flag) {
                    return Ok([0.0; 6]);
                }
                if !v.iter().all(|x| x.is_finite()) {
                    return Err(self.refused(&Refusal::NotFinite { field }));
                }
                let (a, b) = (
                    axes * Vector3::new(v[0], v[1], v[2]),
                    axes * Vector3::new(v[3], v[4], v[5]),
                );
                Ok([a.x, a.y, a.z, b.x, b.y, b.z])
            };
            out.twist = rotate(&request.twist, RequestFlags::HAS_TWIST, Field::Twist)?;
            out.accel = rotate(&request.accel, RequestFlags::HAS_ACCEL, Field::Acceleration)?;
        }
        Ok(out)
    }

    /// The plan a resolved `MoveTo`, `Waypoints`, `Stop`, `Hold` or `Cancel` makes of
    /// `base` when the loop applies it at `t` [s], and for `MoveTo` and `Waypoints` that
    /// the arm follows it from `q` (the last tick's joint state).
    ///
    /// # Errors
    /// The planner's refusal, or the first joint or tip error of following it.
    pub fn plan(
        &mut self,
        op: &Op,
        base: &Trajectory,
        t: f64,
        q: &[f64],
    ) -> Result<Plan, Rejection> {
        let plan = self
            .predictor
            .predict(base, t, op)
            .map_err(|r| self.refused(&r))?;
        if matches!(
            op.request.kind(),
            Ok(GoalKind::MoveTo | GoalKind::Waypoints)
        ) {
            let q = SVector::<f64, N>::from_column_slice(&q[..N]);
            if let Err(refusal) = follow(&self.chain, &q, &plan, t, &self.follow) {
                let when = match refusal {
                    Refusal::JointPositionLimit { time, .. }
                    | Refusal::JointVelocityLimit { time, .. }
                    | Refusal::Unreachable { time, .. } => time,
                    _ => t,
                };
                let n = op.request.used_poses().len();
                let first_new = plan.segments().count().saturating_sub(n);
                let i = plan
                    .segments()
                    .skip(first_new)
                    .position(|s| s.end >= when)
                    .unwrap_or(n.saturating_sub(1));
                return Err(self.refused(&refusal).at_waypoint(i, n));
            }
        }
        Ok(plan)
    }

    /// A resolved stream setpoint's twist and acceleration (tip frame) within `limits`,
    /// as the loop's filter takes it.
    ///
    /// # Errors
    /// `NotFinite`, `NotUnitQuaternion`, `LimitAboveMaximum`.
    pub fn setpoint(&self, request: &GoalRequest, limits: &MotionLimits) -> Result<(), Rejection> {
        let sp = goal::setpoint(request).map_err(|r| self.refused(&r))?;
        let over = |m: Option<Motion>, b: &crate::plan::Bound, names: [Limit; 2]| {
            let m = udq::adjoint_inv(&sp.pose, &m.unwrap_or_default());
            let (lin, ang) = (m.lin.norm(), m.ang.norm());
            if lin > b.translation {
                Err(Refusal::LimitAboveMaximum {
                    limit: names[0],
                    value: lin,
                    max: b.translation,
                })
            } else if ang > b.rotation {
                Err(Refusal::LimitAboveMaximum {
                    limit: names[1],
                    value: ang,
                    max: b.rotation,
                })
            } else {
                Ok(())
            }
        };
        over(
            sp.twist,
            &limits.velocity,
            [Limit::VelocityTranslation, Limit::VelocityRotation],
        )
        .and_then(|()| {
            over(
                sp.accel,
                &limits.acceleration,
                [Limit::AccelerationTranslation, Limit::AccelerationRotation],
            )
        })
        .map_err(|r| self.refused(&r))
    }

    /// The joint names, base → tip.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }
}
