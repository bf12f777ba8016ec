//! A planned motion: a fixed-capacity queue of screw segments, each timed by a
//! jerk-limited profile, with stop, preemption, append, replace and cancel. `Copy`,
//! evaluated without allocation at any time from its last change on.
//!
//! The segments are layers composed on the right: x_d(t) = base ⊗ D₁(t) ⊗ D₂(t) ⊗ …, with
//! Dᵢ(t) = exp(σᵢ(t)·ηᵢ/2), ηᵢ = 2·ln(Eᵢ₋₁* ⊗ goalᵢ) the screw from the pose Eᵢ₋₁ the earlier
//! segments end at to segment i's goal, and σᵢ(t) its profile from 0 to 1
//! ([`super::compose`] gives the twist and acceleration of the product). While a segment
//! moves alone its tip-frame twist is σ̇ᵢ·ηᵢ, so [`MotionLimits`] bound it as they define.
//!
//! - **Sequential** (the default): a segment starts when every earlier one has come to
//!   rest; at each waypoint the tip stops. Every limit holds throughout.
//! - **Blended** waypoints: each blended segment is planned at half of its limits, and the
//!   next blended segment starts when the one before it begins its final deceleration;
//!   during the overlap the tip-frame twist is Ad(Dᵢ₊₁*)·σ̇ᵢ·ηᵢ + σ̇ᵢ₊₁·ηᵢ₊₁. The two halves
//!   bound the rotational velocity always, and every limit when the segments do not
//!   rotate; when they do, the lever arm (Dᵢ₊₁'s displacement times σ̇ᵢ·|ηᵢ,ang|) adds to
//!   the translational velocity, and the bracket −σ̇ᵢσ̇ᵢ₊₁·ηᵢ₊₁ ×ₘ Ad(Dᵢ₊₁*)·ηᵢ to the
//!   acceleration, which the split does not cover (no proof; the rotating blend of the
//!   tests stays at 0.99 of its limits). Blend pure translations for a guarantee.
//! - **Stop** (and hold, cancel): every moving segment continues along its own screw with
//!   a time-optimal stop profile from its current σ, σ̇, σ̈ to rest (rsruckig's velocity
//!   interface, within the limits it was planned with); segments not yet started are
//!   dropped. Pose, twist and acceleration are continuous at the switch, and the limits
//!   hold, since a stop starts from within them.
//! - **Preemption** (a new goal mid-motion): a stop, then a sequential segment from the
//!   stop's end pose to the new goal, starting when the stop ends (so the limits hold:
//!   starting the new segment during the stop would need the budget split above, with its
//!   uncovered lever term). The switch happens at the request's time, on the next tick.

use super::check;
use super::compose::compose;
use super::limits::{Bound, MotionLimits, PathLimits};
use super::profile::Profiler;
use super::refusal::{Field, Refusal};
use super::scaling::{PathState, Scaling};
use super::screw::ScrewPath;
use crate::trajectory::Reference;
use model::screw::Motion;
use model::udq::{self, Pose};

/// Most segments a plan holds (running, stopping and queued).
pub const CAPACITY: usize = 16;

/// A goal closer than this to where the plan ends, in translation [m] and rotation [rad]
/// (the lengths of the screw's parts), adds no segment.
pub const ALREADY_THERE: f64 = 1e-9;

/// Limits with no maximum, for the validity check of a goal's own limits.
const UNBOUNDED: MotionLimits = MotionLimits {
    velocity: Bound::new(f64::INFINITY, f64::INFINITY),
    acceleration: Bound::new(f64::INFINITY, f64::INFINITY),
    jerk: Bound::new(f64::INFINITY, f64::INFINITY),
};

/// Where to go and how fast.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// The tip pose to reach, in B.
    pub pose: Pose,
    /// The limits of the motion (tip frame, see [`MotionLimits`]).
    pub limits: MotionLimits,
    /// Take exactly this long [s] (the profile stretched, still within the limits), or
    /// `None` for the shortest time the limits allow.
    pub duration: Option<f64>,
}

/// When a segment starts, begins its final deceleration and comes to rest [s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentTimes {
    /// Start [s].
    pub start: f64,
    /// Start of the final deceleration [s].
    pub deceleration: f64,
    /// At rest [s].
    pub end: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Layer {
    /// ηᵢ as a path from the identity.
    path: ScrewPath,
    scaling: Scaling,
    /// The limits on σ it was planned with (its stop keeps to them).
    limits: PathLimits,
    /// Planned at half its limits, so that the next blended segment may overlap it.
    blended: bool,
}

impl Layer {
    fn idle() -> Self {
        Self {
            path: ScrewPath::between(&Pose::identity(), &Pose::identity()),
            scaling: Scaling::rest(0.0, 0.0),
            limits: PathLimits {
                velocity: 0.0,
                acceleration: 0.0,
                jerk: 0.0,
            },
            blended: false,
        }
    }

    fn local(&self, t: f64) -> Reference {
        let st = self.scaling.at(t);
        self.path.reference(st.s, st.rate, st.accel)
    }
}

/// A planned motion (see the module's documentation). Times are on the controller's run
/// clock [s], poses and motions in B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    base: Pose,
    layers: [Layer; CAPACITY],
    len: usize,
    /// ends[i]: base ⊗ D₁(end) ⊗ … ⊗ Dᵢ₊₁(end).
    ends: [Pose; CAPACITY],
    changed: f64,
}

impl Plan {
    /// Holding `pose` from time `t` [s] on.
    ///
    /// ```
    /// # use controller::plan::Plan;
    /// # use model::screw::Motion;
    /// # use model::udq;
    /// # use nalgebra::{UnitQuaternion, Vector3};
    /// let pose = udq::from_position_rotation(Vector3::new(0.5, 0.0, 0.3), UnitQuaternion::identity());
    /// let reference = Plan::hold(pose, 1.0).sample(7.5);
    /// assert_eq!(reference.pose, pose);
    /// assert_eq!((reference.twist, reference.accel), (Motion::ZERO, Motion::ZERO));
    /// ```
    #[must_use]
    pub fn hold(pose: Pose, t: f64) -> Self {
        Self {
            base: pose,
            layers: [Layer::idle(); CAPACITY],
            len: 0,
            ends: [pose; CAPACITY],
            changed: t,
        }
    }

    /// A motion given otherwise (the scenario's screw motion) handed over at time `t` [s]:
    /// at `base` now, moving along the constant body screw `body` (per unit of σ, in
    /// `base`'s tip frame: x(σ) = base ⊗ exp(σ·body/2)) at σ = 0 with `state`'s rate σ̇
    /// [1/s] and acceleration σ̈ [1/s²], and stopping along it time-optimally within
    /// `limits` (rsruckig brakes first where the state is beyond them). Pose, twist and
    /// acceleration continue those of the motion handed over.
    ///
    /// # Errors
    /// [`Refusal::NotFinite`] for a non-finite input, [`Refusal::LimitNotPositive`],
    /// [`Refusal::ProfileFailed`].
    pub fn stopping(
        t: f64,
        base: Pose,
        body: &Motion,
        state: &PathState,
        limits: &MotionLimits,
        profiler: &mut Profiler,
    ) -> Result<Self, Refusal> {
        if !(t.is_finite()
            && udq::is_finite(&base)
            && body.is_finite()
            && state.rate.is_finite()
            && state.accel.is_finite())
        {
            return Err(Refusal::NotFinite { field: Field::Time });
        }
        check::limits(limits, &UNBOUNDED)?;
        let mut plan = Self::hold(base, t);
        let Some(on_path) = limits.on_path(body.lin.norm(), body.ang.norm()) else {
            return Ok(plan);
        };
        let from = PathState {
            s: 0.0,
            rate: state.rate,
            accel: state.accel,
            jerk: 0.0,
        };
        let scaling = profiler.to_rest(t, &from, &on_path)?;
        let path = ScrewPath::between(&Pose::identity(), &udq::exp(body));
        plan.layers[0] = Layer {
            path,
            scaling,
            limits: on_path,
            blended: false,
        };
        plan.ends[0] = base * path.pose(scaling.final_value());
        plan.len = 1;
        Ok(plan)
    }

    /// The desired motion at time `t` [s] (meaningful from the last change on).
    #[must_use]
    pub fn sample(&self, t: f64) -> Reference {
        let layers = &self.layers[..self.len];
        let first = layers
            .iter()
            .take_while(|l| l.scaling.end_time() <= t)
            .count();
        let mut r = Reference {
            pose: if first == 0 {
                self.base
            } else {
                self.ends[first - 1]
            },
            twist: Motion::ZERO,
            accel: Motion::ZERO,
        };
        for layer in &layers[first..] {
            if t < layer.scaling.start_time() {
                break;
            }
            r = compose(&r, &layer.local(t));
        }
        r
    }

    /// When the last segment comes to rest [s] (the last change for a plan at rest).
    #[must_use]
    pub fn end_time(&self) -> f64 {
        self.layers[..self.len]
            .iter()
            .fold(self.changed, |m, l| m.max(l.scaling.end_time()))
    }

    /// The pose the plan ends at.
    #[must_use]
    pub fn end_pose(&self) -> Pose {
        self.len.checked_sub(1).map_or(self.base, |i| self.ends[i])
    }

    /// Segments not yet at rest at time `t` [s] (running, stopping or queued).
    #[must_use]
    pub fn pending(&self, t: f64) -> usize {
        self.layers[..self.len]
            .iter()
            .filter(|l| l.scaling.end_time() > t)
            .count()
    }

    /// The segments' timing, in order: when each starts, begins its final deceleration and
    /// comes to rest [s].
    pub fn segments(&self) -> impl Iterator<Item = SegmentTimes> + '_ {
        self.layers[..self.len].iter().map(|l| SegmentTimes {
            start: l.scaling.start_time(),
            deceleration: l.scaling.deceleration_time(),
            end: l.scaling.end_time(),
        })
    }

    /// The time of the last change [s].
    #[must_use]
    pub fn changed(&self) -> f64 {
        self.changed
    }

    /// Queues a segment to `goal` at time `t` [s]: sequential, or `blend`ed (see the
    /// module). A goal within [`ALREADY_THERE`] of the end pose adds nothing. The goal's
    /// workspace, maxima and feasibility are the caller's checks ([`super::check`],
    /// [`super::feasible`]); its values' validity is checked here.
    ///
    /// # Errors
    /// [`Refusal::NotFinite`], [`Refusal::LimitNotPositive`],
    /// [`Refusal::DurationNotPositive`], [`Refusal::QueueFull`],
    /// [`Refusal::DurationTooShort`], [`Refusal::TimeBackwards`],
    /// [`Refusal::ProfileFailed`]; the plan is unchanged then.
    pub fn append(
        &mut self,
        t: f64,
        goal: &Goal,
        blend: bool,
        profiler: &mut Profiler,
    ) -> Result<(), Refusal> {
        self.check_time(t)?;
        let mut next = *self;
        next.fold(t);
        next.push(t, goal, blend, profiler)?;
        *self = next;
        Ok(())
    }

    /// Stops smoothly at time `t` [s]: every moving segment comes to rest along its own
    /// screw, queued segments are dropped. `hold` and `cancel` are this.
    ///
    /// # Errors
    /// [`Refusal::TimeBackwards`], [`Refusal::ProfileFailed`]; the plan is unchanged then.
    pub fn stop(&mut self, t: f64, profiler: &mut Profiler) -> Result<(), Refusal> {
        self.check_time(t)?;
        let mut next = *self;
        next.halt(t, profiler)?;
        *self = next;
        Ok(())
    }

    /// A new goal at time `t` [s]: the current motion stops along its screw, then moves to
    /// `goal` (see the module).
    ///
    /// # Errors
    /// As [`Plan::append`]; the plan is unchanged then.
    pub fn preempt(&mut self, t: f64, goal: &Goal, profiler: &mut Profiler) -> Result<(), Refusal> {
        self.replace(t, core::slice::from_ref(goal), false, profiler)
    }

    /// Replaces whatever remains with `goals` at time `t` [s]: a stop, then the goals in
    /// order, sequential or `blend`ed.
    ///
    /// # Errors
    /// As [`Plan::append`]; the plan is unchanged then.
    pub fn replace(
        &mut self,
        t: f64,
        goals: &[Goal],
        blend: bool,
        profiler: &mut Profiler,
    ) -> Result<(), Refusal> {
        self.check_time(t)?;
        let mut next = *self;
        next.halt(t, profiler)?;
        for goal in goals {
            next.push(t, goal, blend, profiler)?;
        }
        *self = next;
        Ok(())
    }

    fn check_time(&self, t: f64) -> Result<(), Refusal> {
        if !t.is_finite() {
            return Err(Refusal::NotFinite { field: Field::Time });
        }
        if t < self.changed {
            return Err(Refusal::TimeBackwards {
                time: t,
                since: self.changed,
            });
        }
        Ok(())
    }

    /// Folds the leading segments at rest by `t` into the base pose.
    fn fold(&mut self, t: f64) {
        let done = self.layers[..self.len]
            .iter()
            .take_while(|l| l.scaling.end_time() <= t)
            .count();
        if done == 0 {
            return;
        }
        self.base = self.ends[done - 1];
        self.layers.copy_within(done..self.len, 0);
        self.ends.copy_within(done..self.len, 0);
        self.len -= done;
    }

    fn halt(&mut self, t: f64, profiler: &mut Profiler) -> Result<(), Refusal> {
        self.fold(t);
        self.len = self.layers[..self.len]
            .iter()
            .take_while(|l| l.scaling.start_time() <= t)
            .count();
        for l in &mut self.layers[..self.len] {
            if l.scaling.end_time() > t {
                l.scaling = profiler.to_rest(t, &l.scaling.at(t), &l.limits)?;
            }
        }
        let mut end = self.base;
        for (l, e) in self.layers[..self.len].iter().zip(&mut self.ends) {
            end *= l.path.pose(l.scaling.final_value());
            *e = end;
        }
        self.changed = t;
        Ok(())
    }

    fn push(
        &mut self,
        t: f64,
        goal: &Goal,
        blend: bool,
        profiler: &mut Profiler,
    ) -> Result<(), Refusal> {
        // What rsruckig would fail on (and format a message for): refused here instead.
        if !udq::is_finite(&goal.pose) {
            return Err(Refusal::NotFinite {
                field: Field::Position,
            });
        }
        check::limits(&goal.limits, &UNBOUNDED)?;
        if let Some(value) = goal.duration
            && !(value > 0.0 && value.is_finite())
        {
            return Err(Refusal::DurationNotPositive { value });
        }
        let from = self.end_pose();
        let path = ScrewPath::between(&Pose::identity(), &(from.conjugate() * goal.pose));
        let eta = path.body();
        let limits = if blend {
            goal.limits.scaled(0.5)
        } else {
            goal.limits
        };
        self.changed = t;
        let (lin, ang) = (eta.lin.norm(), eta.ang.norm());
        if lin < ALREADY_THERE && ang < ALREADY_THERE {
            return Ok(());
        }
        let Some(limits) = limits.on_path(lin, ang) else {
            return Ok(());
        };
        if self.len == CAPACITY {
            return Err(Refusal::QueueFull {
                capacity: CAPACITY as u8,
            });
        }
        let start = match self.len.checked_sub(1).map(|i| &self.layers[i]) {
            Some(prev) if blend && prev.blended => prev.scaling.deceleration_time(),
            _ => self.end_time(),
        }
        .max(t);
        let scaling =
            profiler.to_position(start, &PathState::default(), 1.0, &limits, goal.duration)?;
        self.layers[self.len] = Layer {
            path,
            scaling,
            limits,
            blended: blend,
        };
        self.ends[self.len] = from * path.pose(scaling.final_value());
        self.len += 1;
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests;
