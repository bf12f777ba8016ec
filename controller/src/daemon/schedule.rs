//! The loop's schedule (`protocol/RUNTIME.md`, "Timing modes"): the tick index k (the
//! controller's time is t = k·T), the end of the run, the overruns, the slots of the
//! controller-clocked mode, and the watch for host stalls. Pure: every instant comes in as
//! an argument, nothing here reads the clock or waits; [`super::timing`] does that.
//!
//! A *host stall* is the controller itself running late: a tick that began more than
//! [`HOST_STALL_PERIODS`] control periods after it could have (its [`Wake::stalled`]), or
//! one that took that long. On a 2-CPU guest both processes stall together (the host did
//! not run the guest), so the plant's states are old for the same reason the controller is
//! late: [`super::stale`] lets such a stall add to the state-age limit, up to a bound.

use super::config::Timing;
use super::time::{Instant, Nanos};
use core::time::Duration;

/// A state stamped up to this fraction of a period before a slot's sensor instant still
/// belongs to the slot (the plant stamps when it publishes, so its stamps are late, not
/// early; this is room for a plant publishing faster than the control rate).
pub const SLOT_OPENS: u64 = 8;

/// The controller-clocked tick waits for its slot's state until half a period after the
/// slot's sensor instant (its deadline), then steps on the newest state it has.
pub const SLOT_GRACE: u64 = 2;

/// A tick that began more than this many control periods after it could have, or that
/// took longer, was stalled by the host: counted in `host_stalls`. A control step takes
/// microseconds and a real-time thread wakes within a millisecond of its event or deadline
/// (`/work/shared/notes`: p99.9 0.8-1.4 ms under SCHED_FIFO), so a whole period lost is the
/// machine, not the loop.
pub const HOST_STALL_PERIODS: u64 = 1;

/// How a tick woke: what [`Schedule`] hands to the tick. All on `CLOCK_MONOTONIC`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// When the tick began (the clock read its state age and lateness count from).
    pub at: Instant,
    /// When it was due: the `timestamp_ns` of the state it steps on, or, for a late
    /// controller-clocked tick, its slot's expected sensor instant.
    pub due: Instant,
    /// How much later the controller itself woke than it could have: [`Wake::at`] minus
    /// the later of the previous tick's end and the moment it should have stepped (its
    /// slot's deadline, or the arrival of the slot's state, no earlier than its stamp);
    /// the largest such oversleep of the tick's wait. Zero in lockstep.
    pub stalled: Nanos,
    /// A controller-clocked tick that stepped after its slot's deadline, the slot's state
    /// not in (a late state).
    pub late: bool,
}

impl Wake {
    /// Wake-up lateness: [`Wake::at`] − [`Wake::due`].
    #[must_use]
    pub fn lateness(&self) -> Nanos {
        self.at.since(self.due)
    }
}

/// The controller-clocked schedule: the sensor instant the next tick expects its state at,
/// following the plant's phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Slot {
    expected: Instant,
    period: Nanos,
}

impl Slot {
    /// The slot of a first state stamped `stamp`, received at `now`, and whether that state
    /// belongs to it (it is less than half a period old).
    fn first(stamp: Instant, now: Instant, period: Nanos) -> (Self, bool) {
        let behind = (now.since(stamp) + period / 2).div_floor(period);
        let expected = stamp + period * behind;
        (Self { expected, period }, behind == 0)
    }

    /// After this the tick steps on whatever it has.
    fn deadline(&self) -> Instant {
        self.expected + self.period / SLOT_GRACE
    }

    /// The busy-wait window of `spin` (zero: none): from `spin` before the expected sensor
    /// instant to `spin` after it, never past the deadline.
    fn spin_window(&self, spin: Nanos) -> Option<(Instant, Instant)> {
        if spin == Nanos::ZERO {
            return None;
        }
        let closes = (self.expected + spin).min(self.deadline());
        Some((self.expected - spin, closes))
    }

    /// Whether a state stamped `stamp` is this slot's (or a later one's).
    fn owns(&self, stamp: Instant) -> bool {
        stamp + self.period / SLOT_OPENS >= self.expected
    }

    /// Moves to the next slot after a tick on a state stamped `stamp` that ended at `done`;
    /// the slots whose deadlines that tick ran past are skipped and returned. The schedule
    /// follows the plant's phase by an eighth of the state's offset from its slot, at most
    /// a twentieth of a period per tick (a stamp further than half a period off, a stale
    /// state, moves nothing).
    fn advance(&mut self, stamp: Instant, done: Instant) -> u64 {
        let period = self.period.as_ns() as i64;
        let offset = (stamp.as_ns() as i64).saturating_sub(self.expected.as_ns() as i64);
        if offset.abs() < period / 2 {
            let limit = period / 20;
            self.expected = self.expected.shifted((offset / 8).clamp(-limit, limit));
        }
        self.expected = self.expected + self.period;
        if done <= self.deadline() {
            return 0;
        }
        let missed = done.since(self.deadline()).div_floor(self.period) + 1;
        self.expected = self.expected + self.period * missed;
        missed
    }
}

/// The tick index, the end of the run, the overruns and host stalls, and (controller-
/// clocked) the slot the next tick steps in.
#[derive(Clone, Debug)]
pub struct Schedule {
    timing: Timing,
    /// The control period [s], as t = k·T is computed (bit for bit the in-process run's).
    period_s: f64,
    /// The control period.
    period: Nanos,
    /// Busy wait for a state before blocking (see `--spin-us`).
    spin: Nanos,
    /// Silence after which the plant is lost.
    plant_timeout: Nanos,
    /// Deadline index: t = k·T.
    k: u64,
    /// The last k of the run (`--duration`).
    last_k: Option<u64>,
    overruns: u64,
    host_stalls: u64,
    /// Controller-clocked: the next tick's slot (set by [`Schedule::start_slots`]).
    slot: Slot,
    /// The slot's deadline moved on by [`Schedule::extend`], if it was.
    extended: Option<Instant>,
    /// When the loop was last ready for the next tick: the previous tick's end.
    ready: Instant,
    /// The oversleep found at an extension of this tick's deadline.
    overslept: Nanos,
}

impl Schedule {
    /// A schedule of `period_s` [s] in mode `timing`, ending after `duration` [s] of
    /// control if given; `spin` and `plant_timeout` are the waits' settings.
    #[must_use]
    pub fn new(
        timing: Timing,
        period_s: f64,
        duration: Option<f64>,
        spin: Duration,
        plant_timeout: Nanos,
    ) -> Self {
        let period = Nanos::from_secs_f64(period_s);
        Self {
            timing,
            period_s,
            period,
            spin: spin.into(),
            plant_timeout,
            k: 0,
            last_k: duration.map(|d| (d / period_s).round() as u64),
            overruns: 0,
            host_stalls: 0,
            slot: Slot {
                expected: Instant::ZERO,
                period,
            },
            extended: None,
            ready: Instant::ZERO,
            overslept: Nanos::ZERO,
        }
    }

    /// The timing mode.
    #[must_use]
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// The control period.
    #[must_use]
    pub fn period(&self) -> Nanos {
        self.period
    }

    /// The control period [s].
    #[must_use]
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The busy wait for a state (`--spin-us`).
    #[must_use]
    pub fn spin(&self) -> Nanos {
        self.spin
    }

    /// Silence after which the plant is lost (`--plant-timeout`).
    #[must_use]
    pub fn plant_timeout(&self) -> Nanos {
        self.plant_timeout
    }

    /// The controller's time of the next tick [s]: k·T.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.period_s
    }

    /// Whether the run's duration is over (the next tick would be past it).
    #[must_use]
    pub fn ended(&self) -> bool {
        self.last_k.is_some_and(|last| self.k > last)
    }

    /// Control periods a tick ran past (controller-clocked), or ticks longer than a
    /// period (otherwise).
    #[must_use]
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Host stalls seen (see the module doc).
    #[must_use]
    pub fn host_stalls(&self) -> u64 {
        self.host_stalls
    }

    /// The loop is ready for the next tick at `now` (before the first tick).
    pub fn ready_at(&mut self, now: Instant) {
        self.ready = now;
    }

    /// A tick stepped successfully: the next one is one period on.
    pub fn count_tick(&mut self) {
        self.k += 1;
    }

    /// Controller-clocked: the slots start from the first state, stamped `stamp` and
    /// received at `now`; true if that state is the first slot's.
    pub fn start_slots(&mut self, stamp: Instant, now: Instant) -> bool {
        let (slot, fresh) = Slot::first(stamp, now, self.period);
        self.slot = slot;
        self.ready = now;
        fresh
    }

    /// Whether a state stamped `stamp` is the slot's (or a later one's).
    #[must_use]
    pub fn owns(&self, stamp: Instant) -> bool {
        self.slot.owns(stamp)
    }

    /// When the tick steps on whatever it has: the slot's deadline, or its extension.
    #[must_use]
    pub fn deadline(&self) -> Instant {
        self.extended.unwrap_or_else(|| self.slot.deadline())
    }

    /// The slot's busy-wait window (none without a spin).
    #[must_use]
    pub fn spin_window(&self) -> Option<(Instant, Instant)> {
        self.slot.spin_window(self.spin)
    }

    /// Whether the deadline may still be moved on (once per tick).
    #[must_use]
    pub fn can_extend(&self) -> bool {
        self.extended.is_none()
    }

    /// The deadline passed at `now` with only an old state: gives the plant one more
    /// period to publish (a stall of the whole machine makes every state old at once), and
    /// keeps how late past the deadline the controller found itself.
    pub fn extend(&mut self, now: Instant) {
        let should = self.slot.deadline().max(self.ready);
        self.overslept = self.overslept.max(now.since(should));
        self.extended = Some(now + self.period);
    }

    /// Controller-clocked: the tick begins at `at` on a state stamped `stamp`, the slot's
    /// own if `fresh`. Counts a host stall.
    pub fn wake_clocked(&mut self, at: Instant, stamp: Instant, fresh: bool) -> Wake {
        let should = match fresh {
            true => stamp.min(self.deadline()),
            false => self.deadline(),
        }
        .max(self.ready);
        let stalled = at.since(should).max(self.overslept);
        let late = !fresh || self.extended.is_some();
        self.count_stall(stalled);
        Wake {
            at,
            due: if late { self.slot.expected } else { stamp },
            stalled,
            late,
        }
    }

    /// Controller-clocked: the tick that began at `at` on a state stamped `stamp` ended at
    /// `done`. Moves to the next slot; the slots the tick ran past are overruns and are
    /// skipped (k keeps real time).
    pub fn ticked_clocked(&mut self, at: Instant, stamp: Instant, done: Instant) {
        self.count_stall(done.since(at));
        let missed = self.slot.advance(stamp, done);
        self.overruns = self.overruns.saturating_add(missed);
        self.k = self.k.saturating_add(missed);
        self.ready = done;
        self.extended = None;
        self.overslept = Nanos::ZERO;
    }

    /// Plant-clocked and lockstep: the tick begins at `at` on a new state stamped `stamp`.
    /// Counts a host stall (not in lockstep, which runs on simulated time).
    pub fn wake_on_state(&mut self, at: Instant, stamp: Instant) -> Wake {
        let stalled = match self.timing {
            Timing::Lockstep => Nanos::ZERO,
            _ => at.since(stamp.max(self.ready)),
        };
        self.count_stall(stalled);
        Wake {
            at,
            due: stamp,
            stalled,
            late: false,
        }
    }

    /// Plant-clocked and lockstep: the tick that began at `at` ended at `done`; longer
    /// than a period is an overrun.
    pub fn ticked_on_state(&mut self, at: Instant, done: Instant) {
        if done.since(at) > self.period {
            self.overruns += 1;
        }
        if self.timing != Timing::Lockstep {
            self.count_stall(done.since(at));
        }
        self.ready = done;
    }

    fn count_stall(&mut self, lost: Nanos) {
        if lost > self.period * HOST_STALL_PERIODS {
            self.host_stalls += 1;
        }
    }
}

#[cfg(test)]
mod tests;
