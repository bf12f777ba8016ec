//! The [`Executor`]: applies [`Op`]s to the controller's trajectory at a tick, keeps the
//! goals that are live (moving, queued, streaming, stopping) and reports what happens to
//! them. `protocol/RUNTIME.md`, "Goals", states the behaviour; in short:
//!
//! - `MoveTo` and `Waypoints` replace the plan ([`Plan::replace`]: what moves comes to rest
//!   along its screw, then the new segments), or with `APPEND` queue behind it. A file
//!   trajectory that is not a plan yet becomes one first: a hold holds, the scenario's screw
//!   motion is handed over moving ([`Plan::stopping`]), so the reference stays continuous.
//! - A `Stream` starts the stream filter ([`Follower::restart`]) from the current
//!   reference with its twist and acceleration; its setpoints are taken at the next
//!   [`Executor::advance`].
//! - `Stop`, `Hold` and a `Cancel` of a live goal stop the plan ([`Plan::stop`]) or halt the
//!   stream ([`Follower::halt`]); a plan goal that comes while a stream moves waits until
//!   the stream's filter is at rest, then the plan starts there.
//!
//! Nothing here allocates after [`Executor::new`] (`tests/plan_alloc.rs`), logs, locks or
//! reads a clock: the tick's time comes in.

use super::{GoalKey, Op, Report, What, Why, goals, limits, setpoint};
use crate::plan::Profiler;
use crate::plan::limits::MotionLimits;
use crate::plan::queue::Plan;
use crate::plan::refusal::Refusal;
use crate::plan::scaling::PathState;
use crate::plan::stream::{Follower, Setpoint, StreamSettings};
use crate::trajectory::{Reference, ScrewMotion, Trajectory};
use model::udq::{self, Pose};
use protocol::client_to_controller::{GoalKind, GoalRequest, MAX_WAYPOINTS, RequestFlags};

/// Most goals live at once: the plan's 16 segments, a stop, and room for goals that add
/// no segment (already there) until their report.
pub const LIVE_CAPACITY: usize = 24;

/// A stream's reference slower than this [rad/s, m/s and their rates, as a 6-vector norm]
/// is at rest: a halted stream hands over to a plan then.
const AT_REST: f64 = 1e-9;

/// How goals are executed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalSettings {
    /// The limits a motion handed over to the planner stops within (the scenario's screw
    /// motion preempted by a goal): `[goals.max]`.
    pub stop_limits: MotionLimits,
    /// A stream with no setpoint for this long is over [s] (the arm holds already).
    pub stream_timeout: f64,
    /// Longest prediction of a stream setpoint past its arrival [s].
    pub stream_horizon: f64,
    /// The goal tolerance [m, rad]: a goal whose motion ends with the tip further from it
    /// (by the last error [`Executor::observe`] was given) is `Aborted`
    /// ([`Why::GoalTolerance`]), not `Reached`. `None`: every end is `Reached`.
    pub tolerance: Option<[f64; 2]>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Live {
    key: GoalKey,
    kind: GoalKind,
    start: f64,
    /// Infinite while a stream lives or a stop waits for a stream to come to rest.
    end: f64,
    started: bool,
    segments: usize,
    ends: [f64; MAX_WAYPOINTS],
}

impl Live {
    const NONE: Self = Self {
        key: GoalKey { client: 0, goal: 0 },
        kind: GoalKind::Hold,
        start: 0.0,
        end: 0.0,
        started: false,
        segments: 0,
        ends: [0.0; MAX_WAYPOINTS],
    };

    fn new(key: GoalKey, kind: GoalKind, start: f64, end: f64) -> Self {
        Self {
            key,
            kind,
            start,
            end,
            ..Self::NONE
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Streaming {
    key: GoalKey,
    halted: bool,
}

/// Applies goals to the controller's trajectory (see the module).
#[derive(Debug, Clone)]
pub struct Executor {
    profiler: Profiler,
    follower: Follower,
    settings: GoalSettings,
    /// Start at the tip pose of the first tick (the scenario's `idle`).
    idle: bool,
    streaming: Option<Streaming>,
    /// The setpoint taken at the next advance.
    setpoint: Option<Setpoint>,
    /// A plan goal waiting for a halted stream to come to rest.
    pending: Option<Op>,
    live: [Live; LIVE_CAPACITY],
    len: usize,
    changed: bool,
    /// The tip's tracking error at the last step [m, rad] ([`Executor::observe`]).
    error: Option<[f64; 2]>,
}

impl Executor {
    /// An executor with its planner's buffers allocated (the only allocation). `idle`: the
    /// trajectory is the scenario's `idle`, held at the tip pose of the first tick
    /// ([`Executor::start`]).
    #[must_use]
    pub fn new(settings: GoalSettings, idle: bool) -> Self {
        let stream = StreamSettings {
            limits: settings.stop_limits,
            horizon: settings.stream_horizon,
            timeout: settings.stream_timeout,
        };
        Self {
            profiler: Profiler::new(),
            follower: Follower::new(Pose::identity(), 0.0, stream),
            settings,
            idle,
            streaming: None,
            setpoint: None,
            pending: None,
            live: [Live::NONE; LIVE_CAPACITY],
            len: 0,
            changed: false,
            error: None,
        }
    }

    /// The tip's error from the reference at the step just made: position [m] and
    /// orientation [rad] (`Tracking::position_norm`, `orientation_angle`), what the goal
    /// tolerance is checked on when a goal's motion ends at a later [`Executor::advance`].
    pub fn observe(&mut self, position: f64, orientation: f64) {
        self.error = Some([position, orientation]);
    }

    /// The first tick, at `t` [s] with the measured tip pose `tip`: an idle start holds it.
    pub fn start(&mut self, trajectory: &mut Trajectory, t: f64, tip: &Pose) {
        if self.idle {
            *trajectory = Trajectory::Planned(Plan::hold(*tip, t));
            self.idle = false;
            self.changed = true;
        }
    }

    /// True once since the last call if the trajectory's plan or kind changed (not a
    /// stream's per-tick reference).
    pub fn take_changed(&mut self) -> bool {
        core::mem::take(&mut self.changed)
    }

    /// True while a stream drives the reference.
    #[must_use]
    pub fn streaming(&self) -> bool {
        self.streaming.is_some()
    }

    /// Goals live now (moving, queued, streaming, stopping).
    #[must_use]
    pub fn live(&self) -> usize {
        self.len
    }

    /// Applies `op` to `trajectory` at the tick at `t` [s]; what it does to goals goes to
    /// `out`.
    pub fn apply(
        &mut self,
        trajectory: &mut Trajectory,
        t: f64,
        op: &Op,
        out: &mut impl FnMut(Report),
    ) {
        let r = &op.request;
        let key = op.key();
        let Ok(kind) = r.kind() else {
            return;
        };
        match kind {
            GoalKind::Stream => self.stream(trajectory, t, op, out),
            GoalKind::Cancel => {
                let target = GoalKey {
                    client: match r.target_client {
                        0 => r.client_instance,
                        c => c,
                    },
                    goal: r.target_goal,
                };
                let queued = self.pending.is_some_and(|p| p.key() == target);
                if queued || self.find(target).is_some() {
                    self.stop(trajectory, t, key, kind, out);
                } else {
                    out(report(
                        t,
                        key,
                        kind,
                        What::Aborted(Why::UnknownGoal(target)),
                    ));
                }
            }
            GoalKind::Hold | GoalKind::Stop => self.stop(trajectory, t, key, kind, out),
            GoalKind::MoveTo | GoalKind::Waypoints if self.streaming.is_some() => {
                // The stream comes to rest first; the plan starts there.
                self.follower.halt(t);
                if let Some(s) = &mut self.streaming {
                    s.halted = true;
                }
                self.end_all(t, What::Preempted, out);
                self.pending = Some(*op);
            }
            GoalKind::MoveTo | GoalKind::Waypoints => self.plan_goal(trajectory, t, op, kind, out),
        }
    }

    /// After the tick's ops, at `t` [s]: the stream steps (with the setpoint taken, if
    /// any), a halted stream at rest hands over to a plan (and a pending goal starts), a
    /// stream without setpoints times out, and plan goals start and are reached.
    pub fn advance(&mut self, trajectory: &mut Trajectory, t: f64, out: &mut impl FnMut(Report)) {
        if let Some(s) = self.streaming {
            let reference = self.step_stream(t, out);
            *trajectory = Trajectory::Stream(reference);
            if s.halted {
                if reference.twist.to_vector().norm() < AT_REST
                    && reference.accel.to_vector().norm() < AT_REST
                {
                    *trajectory = Trajectory::Planned(Plan::hold(reference.pose, t));
                    self.streaming = None;
                    self.changed = true;
                    for l in &mut self.live[..self.len] {
                        if l.end.is_infinite() {
                            l.end = t;
                        }
                    }
                    if let Some(op) = self.pending.take() {
                        self.apply(trajectory, t, &op, out);
                    }
                }
            } else if self.follower.timed_out(t)
                && let Some(i) = self.find(s.key)
            {
                let since = t - self.follower.last_arrival().unwrap_or(f64::NEG_INFINITY);
                let why = Why::StreamTimeout {
                    since,
                    timeout: self.settings.stream_timeout,
                };
                out(report(t, s.key, GoalKind::Stream, What::Aborted(why)));
                self.remove(i);
            }
        }
        let mut i = 0;
        while i < self.len {
            let l = self.live[i];
            if !l.started && t >= l.start {
                self.live[i].started = true;
                let what = What::Started {
                    start: l.start,
                    end: l.end,
                    segments: l.segments,
                    ends: l.ends,
                };
                out(report(t, l.key, l.kind, what));
            }
            if t >= l.end {
                out(report(t, l.key, l.kind, self.ended()));
                self.remove(i);
            } else {
                i += 1;
            }
        }
    }

    /// What a goal whose motion ended is: `Reached`, or `Aborted` with the tip outside the
    /// goal tolerance (a NaN error is outside).
    fn ended(&self) -> What {
        match (self.settings.tolerance, self.error) {
            (Some(tolerance), Some(error))
                if !(error[0] <= tolerance[0] && error[1] <= tolerance[1]) =>
            {
                What::Aborted(Why::GoalTolerance { error, tolerance })
            }
            _ => What::Reached,
        }
    }

    /// Ends every live goal (and a pending one) as aborted for `why`: the controller
    /// faulted or stopped.
    pub fn abort_all(&mut self, t: f64, why: Why, out: &mut impl FnMut(Report)) {
        self.end_all(t, What::Aborted(why), out);
    }

    /// Steps the stream filter to `t` with the setpoint taken, reporting a refused one.
    fn step_stream(&mut self, t: f64, out: &mut impl FnMut(Report)) -> Reference {
        let setpoint = self.setpoint.take();
        match self.follower.update(t, setpoint.as_ref()) {
            Ok(r) => r,
            Err(refusal) => {
                if let (Some(_), Some(s)) = (setpoint, self.streaming) {
                    out(report(
                        t,
                        s.key,
                        GoalKind::Stream,
                        What::SetpointRefused(refusal),
                    ));
                }
                *self.follower.reference()
            }
        }
    }

    fn stream(
        &mut self,
        trajectory: &mut Trajectory,
        t: f64,
        op: &Op,
        out: &mut impl FnMut(Report),
    ) {
        let key = op.key();
        let sp = match setpoint(&op.request) {
            Ok(sp) => sp,
            Err(refusal) => {
                out(report(
                    t,
                    key,
                    GoalKind::Stream,
                    What::SetpointRefused(refusal),
                ));
                return;
            }
        };
        match self.streaming {
            Some(s) if s.key == key => {
                if !s.halted {
                    self.setpoint = Some(sp);
                }
            }
            current => {
                if !self.has_room(1) {
                    out(report(
                        t,
                        key,
                        GoalKind::Stream,
                        What::Aborted(Why::TooManyGoals),
                    ));
                    return;
                }
                // Take over from the reference as it is at this tick (an old stream's
                // stepped to it first).
                let reference = match current {
                    Some(_) => self.step_stream(t, out),
                    None => trajectory.sample(t),
                };
                self.end_all(t, What::Preempted, out);
                let settings = StreamSettings {
                    limits: limits(&op.request),
                    horizon: self.settings.stream_horizon,
                    timeout: self.settings.stream_timeout,
                };
                self.follower.restart(&reference, t, settings);
                self.streaming = Some(Streaming { key, halted: false });
                self.setpoint = Some(sp);
                *trajectory = Trajectory::Stream(reference);
                self.changed = true;
                self.push(Live::new(key, GoalKind::Stream, t, f64::INFINITY));
            }
        }
    }

    fn stop(
        &mut self,
        trajectory: &mut Trajectory,
        t: f64,
        key: GoalKey,
        kind: GoalKind,
        out: &mut impl FnMut(Report),
    ) {
        if self.streaming.is_some() {
            self.follower.halt(t);
            if let Some(s) = &mut self.streaming {
                s.halted = true;
            }
            self.end_all(t, What::Canceled, out);
            self.push(Live::new(key, kind, t, f64::INFINITY));
            return;
        }
        let mut next = match self.plan(trajectory, t) {
            Ok(p) => *p,
            Err(refusal) => {
                out(report(t, key, kind, What::Aborted(Why::Refusal(refusal))));
                return;
            }
        };
        if let Err(refusal) = next.stop(t, &mut self.profiler) {
            out(report(t, key, kind, What::Aborted(Why::Refusal(refusal))));
            return;
        }
        self.end_all(t, What::Canceled, out);
        self.push(Live::new(key, kind, t, next.end_time()));
        *trajectory = Trajectory::Planned(next);
        self.changed = true;
    }

    fn plan_goal(
        &mut self,
        trajectory: &mut Trajectory,
        t: f64,
        op: &Op,
        kind: GoalKind,
        out: &mut impl FnMut(Report),
    ) {
        let key = op.key();
        let abort = |refusal| report(t, key, kind, What::Aborted(Why::Refusal(refusal)));
        let append = op.request.flags.contains(RequestFlags::APPEND);
        if !self.has_room(usize::from(append) + 1) {
            return out(report(t, key, kind, What::Aborted(Why::TooManyGoals)));
        }
        let (next, kept) = match self.plan(trajectory, t) {
            Ok(p) => {
                let plan = *p;
                match self.next_plan(&plan, t, &op.request) {
                    Ok(n) => n,
                    Err(refusal) => return out(abort(refusal)),
                }
            }
            Err(refusal) => return out(abort(refusal)),
        };
        if !append {
            self.end_all(t, What::Preempted, out);
        }
        let mut live = Live::new(key, kind, t, next.end_time());
        for (i, s) in next.segments().skip(kept).take(MAX_WAYPOINTS).enumerate() {
            if i == 0 && append {
                live.start = s.start.max(t);
            }
            live.ends[i] = s.end;
            live.segments = i + 1;
        }
        self.push(live);
        *trajectory = Trajectory::Planned(next);
        self.changed = true;
    }

    /// `plan` with a `MoveTo` or `Waypoints` request applied at `t` (replacing what moves
    /// and is queued, or appended), and how many of its segments come before the new ones.
    fn next_plan(
        &mut self,
        plan: &Plan,
        t: f64,
        request: &GoalRequest,
    ) -> Result<(Plan, usize), Refusal> {
        let (goals, n) = goals(request)?;
        let append = request.flags.contains(RequestFlags::APPEND);
        let blend = request.flags.contains(RequestFlags::BLEND);
        let mut next = *plan;
        // The segments that stay before the new ones: after the fold (those at rest by t
        // leave), all of them when appending, the moving ones (which stop) when replacing.
        let folded = next.segments().skip_while(|s| s.end <= t);
        let kept = if append {
            folded.count()
        } else {
            folded.take_while(|s| s.start <= t).count()
        };
        if append {
            for g in &goals[..n] {
                next.append(t, g, blend, &mut self.profiler)?;
            }
        } else {
            next.replace(t, &goals[..n], blend, &mut self.profiler)?;
        }
        Ok((next, kept))
    }

    /// The plan applying `op` (a `MoveTo`, `Waypoints`, `Stop`, `Hold` or `Cancel`) to
    /// `trajectory` at `t` [s] would give, changing nothing live: the goal desk's view of
    /// what the loop will make of a goal, to check it. A stream is taken as at rest at its
    /// reference's pose (the loop brings it to rest first).
    ///
    /// # Errors
    /// The planner's [`Refusal`].
    pub fn predict(&mut self, trajectory: &Trajectory, t: f64, op: &Op) -> Result<Plan, Refusal> {
        let mut base = match trajectory {
            Trajectory::Stream(r) => Trajectory::Hold(r.pose),
            other => *other,
        };
        let plan = *self.plan(&mut base, t)?;
        match op.request.kind() {
            Ok(GoalKind::MoveTo | GoalKind::Waypoints) => {
                self.next_plan(&plan, t, &op.request).map(|(p, _)| p)
            }
            _ => {
                let mut next = plan;
                next.stop(t, &mut self.profiler)?;
                Ok(next)
            }
        }
    }

    /// The trajectory as a plan, made one at `t` if it is not: a hold holds, the screw
    /// motion is handed over moving, a stream (not moving) holds its pose.
    fn plan<'a>(
        &mut self,
        trajectory: &'a mut Trajectory,
        t: f64,
    ) -> Result<&'a mut Plan, Refusal> {
        let made = match *trajectory {
            Trajectory::Planned(_) => None,
            Trajectory::Screw(s) => Some(self.hand_over(&s, t)?),
            Trajectory::Hold(pose) => Some(Plan::hold(pose, t)),
            Trajectory::Stream(r) => Some(Plan::hold(r.pose, t)),
        };
        if let Some(plan) = made {
            *trajectory = Trajectory::Planned(plan);
        }
        match trajectory {
            Trajectory::Planned(p) => Ok(p),
            _ => Err(Refusal::ProfileFailed),
        }
    }

    /// The scenario's screw motion at `t` as a plan that continues along its screw and
    /// stops within the stop limits (x(θ) = exp((θ − θ_t)·ŝ/2)·x(θ_t) = x(θ_t) ⊗
    /// exp((θ − θ_t)·Ad(x(θ_t)*)·ŝ/2), so σ = θ − θ_t along the body screw Ad(x(θ_t)*)·ŝ).
    fn hand_over(&mut self, screw: &ScrewMotion, t: f64) -> Result<Plan, Refusal> {
        let now = screw.sample(t);
        let (_, rate, accel) = screw.angle(t);
        let body = udq::adjoint_inv(&now.pose, screw.screw());
        let state = PathState {
            s: 0.0,
            rate,
            accel,
            jerk: 0.0,
        };
        Plan::stopping(
            t,
            now.pose,
            &body,
            &state,
            &self.settings.stop_limits,
            &mut self.profiler,
        )
    }

    fn has_room(&self, n: usize) -> bool {
        self.len + n <= LIVE_CAPACITY
    }

    fn push(&mut self, live: Live) {
        if self.len < LIVE_CAPACITY {
            self.live[self.len] = live;
            self.len += 1;
        }
    }

    fn find(&self, key: GoalKey) -> Option<usize> {
        self.live[..self.len].iter().position(|l| l.key == key)
    }

    fn remove(&mut self, i: usize) {
        self.live.copy_within(i + 1..self.len, i);
        self.len -= 1;
    }

    /// Ends every live goal and the pending one with `what`.
    fn end_all(&mut self, t: f64, what: What, out: &mut impl FnMut(Report)) {
        for l in &self.live[..self.len] {
            out(report(t, l.key, l.kind, what));
        }
        self.len = 0;
        if let Some(op) = self.pending.take()
            && let Ok(kind) = op.request.kind()
        {
            out(report(t, op.key(), kind, what));
        }
    }
}

fn report(t: f64, key: GoalKey, kind: GoalKind, what: What) -> Report {
    Report { t, key, kind, what }
}
