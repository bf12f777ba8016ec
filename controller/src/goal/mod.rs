//! Goals given at run time, on the control loop's side: what the loop applies
//! ([`Op`]: a request as the goal desk resolved and checked it), how a request becomes
//! the planner's goals or a stream setpoint, and the [`Executor`] that applies ops to the
//! controller's trajectory at a tick and tells what happened to each goal ([`Report`]).
//! Pure and allocation-free after [`Executor::new`], so the daemon's loop runs it in its
//! tick and `rac replay` runs the same code on the recorded ops.
//!
//! Frames and units: everything in the base frame B; poses as unit dual quaternions,
//! twists and accelerations as motion vectors [ω; v₀] about B's origin (as
//! [`crate::trajectory::Reference`]); times on the controller's run clock [s]. On the wire
//! (`protocol::client_to_controller`) twists are the tip point's: v₀ = ṗ − ω × p.

mod executor;

pub use executor::{Executor, GoalSettings, LIVE_CAPACITY};

use crate::plan::check;
use crate::plan::limits::{Bound, MotionLimits};
use crate::plan::queue::Goal;
use crate::plan::refusal::{Field, Refusal};
use crate::plan::stream::Setpoint;
use model::screw::Motion;
use model::udq;
use nalgebra::Vector3;
use protocol::client_to_controller::{
    GoalKind, GoalPose, GoalRequest, MAX_WAYPOINTS, RequestFlags,
};

/// A goal's name: its client instance and its id (`protocol/RUNTIME.md`, "Goals").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct GoalKey {
    /// The client's instance id.
    pub client: u64,
    /// The goal's id within it.
    pub goal: u64,
}

impl GoalKey {
    /// The goal a request names.
    ///
    /// ```
    /// # use controller::goal::GoalKey;
    /// # use protocol::client_to_controller::GoalRequest;
    /// let mut request = GoalRequest::zeroed();
    /// (request.client_instance, request.goal_id) = (7, 3);
    /// assert_eq!(GoalKey::of(&request), GoalKey { client: 7, goal: 3 });
    /// ```
    #[must_use]
    pub fn of(request: &GoalRequest) -> Self {
        Self {
            client: request.client_instance,
            goal: request.goal_id,
        }
    }
}

/// What the loop applies: a request resolved by the goal desk (poses in B, `frame`
/// `Base`, every limit and duration filled in), numbered in the order the goal desk
/// handed it over (`order`, 1, 2, …: a stream setpoint and the ops around it are applied
/// in that order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Op {
    /// Position in the goal desk's hand-over order.
    pub order: u64,
    /// The resolved request.
    pub request: GoalRequest,
}

impl Op {
    /// The goal it is about.
    #[must_use]
    pub fn key(&self) -> GoalKey {
        GoalKey::of(&self.request)
    }
}

/// Why a goal did not go on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Why {
    /// The planner refused it (codes 1-13).
    Refusal(Refusal),
    /// A stream had no setpoint for `since` [s], more than `timeout` [s].
    StreamTimeout {
        /// Time since its last setpoint [s].
        since: f64,
        /// The stream timeout [s].
        timeout: f64,
    },
    /// The controller faulted (`FaultCode` as `u32`).
    Fault(u32),
    /// The controller stopped.
    Stopped,
    /// A cancel named a goal that is not moving or queued.
    UnknownGoal(GoalKey),
    /// The executor's table of live goals is full.
    TooManyGoals,
    /// When its motion ended the tip was `error` [m, rad] from the goal, more than
    /// `tolerance` [m, rad] (`goals.tolerance`).
    GoalTolerance {
        /// Position and orientation error of the tip [m, rad].
        error: [f64; 2],
        /// The goal tolerance [m, rad].
        tolerance: [f64; 2],
    },
}

/// What happened to a goal at a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum What {
    /// It started to move (for a stop: it was applied): from `start` to `end` [s] as
    /// planned (`end` infinite for a stream, or a stop of a stream), through `segments`
    /// segments ending at `ends[..segments]` [s].
    Started {
        /// Start [s].
        start: f64,
        /// Planned end [s].
        end: f64,
        /// Its segments (waypoints).
        segments: usize,
        /// When each segment ends [s].
        ends: [f64; MAX_WAYPOINTS],
    },
    /// Its planned motion ended at the goal, at rest, the tip within the goal tolerance
    /// (if the executor has one).
    Reached,
    /// A newer goal replaced it.
    Preempted,
    /// A stop, hold or cancel ended it.
    Canceled,
    /// It could not go on (or be applied).
    Aborted(Why),
    /// One setpoint of a stream was refused; the stream goes on.
    SetpointRefused(Refusal),
}

/// One thing that happened to a goal at the tick at `t` [s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// The tick's time [s].
    pub t: f64,
    /// The goal.
    pub key: GoalKey,
    /// Its kind.
    pub kind: GoalKind,
    /// What happened.
    pub what: What,
}

/// The limits a resolved request asks for (tip frame, see [`MotionLimits`]).
#[must_use]
pub fn limits(request: &GoalRequest) -> MotionLimits {
    let b = |v: [f64; 2]| Bound::new(v[0], v[1]);
    MotionLimits {
        velocity: b(request.max_velocity),
        acceleration: b(request.max_acceleration),
        jerk: b(request.max_jerk),
    }
}

/// The planner's goals of a resolved `MoveTo` or `Waypoints` request, in order.
///
/// # Errors
/// The first pose's [`Refusal`] ([`check::pose`]), or
/// [`Refusal::DurationNotPositive`] for a negative duration.
pub fn goals(request: &GoalRequest) -> Result<([Goal; MAX_WAYPOINTS], usize), Refusal> {
    let limits = limits(request);
    let mut out = [Goal {
        pose: udq::Pose::identity(),
        limits,
        duration: None,
    }; MAX_WAYPOINTS];
    let poses = request.used_poses();
    for (i, (p, g)) in poses.iter().zip(out.iter_mut()).enumerate() {
        g.pose = check::pose(&p.position, &p.orientation)?;
        g.duration = match request.durations[i] {
            0.0 => None,
            d if d > 0.0 => Some(d),
            value => return Err(Refusal::DurationNotPositive { value }),
        };
    }
    Ok((out, poses.len()))
}

/// `x` as the wire's pose (position [m] and unit quaternion (w, x, y, z), in x's frame),
/// what [`check::pose`] reads back.
#[must_use]
pub fn wire_pose(x: &udq::Pose) -> GoalPose {
    let p = udq::position(x);
    GoalPose {
        position: [p.x, p.y, p.z],
        orientation: udq::wxyz(&x.rotation()),
    }
}

/// The setpoint of a resolved `Stream` request: its pose, with its twist and acceleration
/// if flagged (the tip point's on the wire, motion vectors about B's origin here), stamped
/// with its `timestamp_ns` [s].
///
/// # Errors
/// [`Refusal::NotFinite`], [`Refusal::NotUnitQuaternion`].
pub fn setpoint(request: &GoalRequest) -> Result<Setpoint, Refusal> {
    let p = &request.poses[0];
    let pose = check::pose(&p.position, &p.orientation)?;
    let at = Vector3::from(p.position);
    let vec = |v: &[f64; 6], from: usize| Vector3::new(v[from], v[from + 1], v[from + 2]);
    let (w, pd) = (vec(&request.twist, 0), vec(&request.twist, 3));
    let (wd, pdd) = (vec(&request.accel, 0), vec(&request.accel, 3));
    let flags = request.flags;
    let twist = flags
        .contains(RequestFlags::HAS_TWIST)
        .then(|| Motion::new(w, pd - w.cross(&at)));
    let accel = flags
        .contains(RequestFlags::HAS_ACCEL)
        .then(|| Motion::new(wd, pdd - wd.cross(&at) - w.cross(&pd)));
    if twist.is_some_and(|m| !m.is_finite()) {
        return Err(Refusal::NotFinite {
            field: Field::Twist,
        });
    }
    if accel.is_some_and(|m| !m.is_finite()) {
        return Err(Refusal::NotFinite {
            field: Field::Acceleration,
        });
    }
    Ok(Setpoint {
        pose,
        twist,
        accel,
        stamp: Some(request.timestamp_ns as f64 * 1e-9),
    })
}

/// True for the kinds that replace what moves and is queued.
#[must_use]
pub fn replaces(request: &GoalRequest) -> bool {
    match request.kind() {
        Ok(GoalKind::Waypoints) => !request.flags.contains(RequestFlags::APPEND),
        Ok(_) => true,
        Err(_) => false,
    }
}

#[cfg(all(test, feature = "std"))]
mod tests;
