//! The loop's timing modes (`protocol/RUNTIME.md`, "Timing modes"): controller-clocked
//! (one tick per control period, woken by the period's state or by its deadline), and one
//! tick per new state (plant-clocked, lockstep). Each calls [`Loop::tick`] until a
//! [`Stop`].

use super::config::Timing;
use super::control_loop::{Loop, PlantLoss, Stop};
use core::convert::Infallible;
use core::sync::atomic::AtomicBool;
use core::time::Duration;
use protocol::plant_to_controller as wire;
use rt::clock::STOP_POLL_NS;
use rt::monotonic_ns;

/// A state stamped up to this fraction of a period before a slot's sensor instant still
/// belongs to the slot (the plant stamps when it publishes, so its stamps are late, not
/// early; this is room for a plant publishing faster than the control rate).
pub const SLOT_OPENS: u64 = 8;

/// The controller-clocked tick waits for its slot's state until half a period after the
/// slot's sensor instant (its deadline), then steps on the newest state it has.
pub const SLOT_GRACE: u64 = 2;

/// The controller-clocked schedule: the sensor instant the next tick expects its state at
/// [ns, `CLOCK_MONOTONIC`], following the plant's phase.
#[derive(Clone, Copy, Debug)]
struct Slot {
    expected_ns: u64,
    period_ns: u64,
}

impl Slot {
    /// The slot of a first state stamped `stamp_ns`, received at `now_ns`, and whether that
    /// state belongs to it (it is less than half a period old).
    fn first(stamp_ns: u64, now_ns: u64, period_ns: u64) -> (Self, bool) {
        let behind = (now_ns.saturating_sub(stamp_ns) + period_ns / 2) / period_ns;
        let expected_ns = stamp_ns.saturating_add(behind.saturating_mul(period_ns));
        (
            Self {
                expected_ns,
                period_ns,
            },
            behind == 0,
        )
    }

    /// After this the tick steps on whatever it has.
    fn deadline_ns(&self) -> u64 {
        self.expected_ns.saturating_add(self.period_ns / SLOT_GRACE)
    }

    /// The busy-wait window of `spin` (zero: none) [ns, `CLOCK_MONOTONIC`]: from `spin`
    /// before the expected sensor instant to `spin` after it, never past the deadline.
    fn spin_window(&self, spin: Duration) -> (u64, u64) {
        let spin = spin.as_nanos() as u64;
        if spin == 0 {
            return (0, 0);
        }
        let closes = self
            .expected_ns
            .saturating_add(spin)
            .min(self.deadline_ns());
        (self.expected_ns.saturating_sub(spin), closes)
    }

    /// Whether a state stamped `stamp_ns` is this slot's (or a later one's).
    fn owns(&self, stamp_ns: u64) -> bool {
        stamp_ns.saturating_add(self.period_ns / SLOT_OPENS) >= self.expected_ns
    }

    /// Moves to the next slot after a tick on a state stamped `stamp_ns` that ended at
    /// `done_ns`; the slots whose deadlines that tick ran past are skipped and returned.
    /// The schedule follows the plant's phase by an eighth of the state's offset from its
    /// slot, at most a twentieth of a period per tick (a stamp further than half a period
    /// off, a stale state, moves nothing).
    fn advance(&mut self, stamp_ns: u64, done_ns: u64) -> u64 {
        let (t, half) = (self.period_ns as i64, (self.period_ns / 2) as i64);
        let offset = (stamp_ns as i64).saturating_sub(self.expected_ns as i64);
        if offset.abs() < half {
            let limit = t / 20;
            self.expected_ns = self
                .expected_ns
                .saturating_add_signed((offset / 8).clamp(-limit, limit));
        }
        self.expected_ns = self.expected_ns.saturating_add(self.period_ns);
        if done_ns <= self.deadline_ns() {
            return 0;
        }
        let missed = (done_ns - self.deadline_ns()) / self.period_ns + 1;
        self.expected_ns = self
            .expected_ns
            .saturating_add(missed.saturating_mul(self.period_ns));
        missed
    }
}

impl<const N: usize> Loop<'_, N> {
    /// Runs until a stop: deadlines (controller-clocked) or one tick per new state.
    pub fn run(&mut self, stop: &AtomicBool) -> Stop {
        let result = match self.timing {
            Timing::Controller => self.run_clocked(stop),
            Timing::Plant | Timing::Lockstep => self.run_on_states(stop),
        };
        match result {
            Ok(never) => match never {},
            Err(stop) => stop,
        }
    }

    /// One tick per control period. Both processes share `CLOCK_MONOTONIC`, so each period
    /// has a slot: the plant's expected sensor instant. The tick steps as soon as the
    /// slot's state is in; if none has come by the slot's deadline (half a period later)
    /// it steps on the newest state it has, counted as a late state. With a spin (for a
    /// plant on another core) the wait is a busy look at shared memory from `spin` before
    /// the expected instant to `spin` after it, so a state published in that window costs
    /// no wake-up; outside it the loop blocks on the state's event.
    fn run_clocked(&mut self, stop: &AtomicBool) -> Result<Infallible, Stop> {
        let mut state = self.first_state(stop)?;
        let (mut slot, mut fresh) = Slot::first(state.timestamp_ns, monotonic_ns(), self.period_ns);
        loop {
            self.check_stop(stop)?;
            while !fresh {
                if let Some(s) = self.ports.newest_state()?
                    && self.accept(&s, monotonic_ns())?
                {
                    state = s;
                    fresh = slot.owns(s.timestamp_ns);
                    continue;
                }
                let now = monotonic_ns();
                if now >= slot.deadline_ns() {
                    break;
                }
                let (opens, closes) = slot.spin_window(self.spin);
                if now >= opens && now < closes {
                    // Inside the window: the state is due; look at shared memory only.
                    let until = Duration::from_nanos(closes - now);
                    self.ports.spin_for_state(until);
                    continue;
                }
                // Block until the state's wake-up, the window, the deadline or a stop poll.
                let until = if now < opens {
                    opens
                } else {
                    slot.deadline_ns()
                };
                let wait = (until - now).min(STOP_POLL_NS);
                if self
                    .ports
                    .wait_state_events(Duration::from_nanos(wait))?
                    .peer_gone
                {
                    return Err(Stop::PlantLost(PlantLoss::NotifierGone));
                }
                self.check_stop(stop)?;
            }
            let mut wake = monotonic_ns();
            if !fresh {
                self.freshness.late += 1;
                if wake.saturating_sub(state.timestamp_ns) > self.max_age_ns {
                    // A stall of the whole machine makes every state old at once: give the
                    // plant one period to publish a fresh one before calling it stale.
                    if self
                        .ports
                        .wait_state_events(Duration::from_nanos(self.period_ns))?
                        .peer_gone
                    {
                        return Err(Stop::PlantLost(PlantLoss::NotifierGone));
                    }
                    wake = monotonic_ns();
                    if let Some(s) = self.ports.newest_state()?
                        && self.accept(&s, wake)?
                    {
                        state = s;
                    }
                }
            }
            let due = if fresh {
                state.timestamp_ns
            } else {
                slot.expected_ns
            };
            self.tick(&state, wake, wake.saturating_sub(due))?;
            let missed = slot.advance(state.timestamp_ns, monotonic_ns());
            // Count the slots this tick ran past and skip them; t keeps real time.
            self.overruns = self.overruns.saturating_add(missed);
            self.k = self.k.saturating_add(missed);
            fresh = false;
        }
    }

    fn run_on_states(&mut self, stop: &AtomicBool) -> Result<Infallible, Stop> {
        let mut silent_since = monotonic_ns();
        if self.timing == Timing::Plant {
            // States that came in during the handshake are old by now: wait for the next.
            let _ = self.ports.newest_state()?;
        }
        loop {
            self.check_stop(stop)?;
            let events = self
                .ports
                .spin_then_wait_state_events(Duration::from_millis(50), self.spin)?;
            if events.is_some_and(|e| e.peer_gone) {
                return Err(Stop::PlantLost(PlantLoss::NotifierGone));
            }
            let Some(state) = self.ports.newest_state()? else {
                // A wake-up without a new state is common (a late notification of a state
                // already taken). Only a plant that answered and then fell silent for ten
                // periods is worth the dead-node clean-up (which allocates, and lets a
                // killed plant's notifier report dead); before the first state (lockstep
                // re-sends one published before we connected) the timeout alone counts.
                let silent = monotonic_ns() - silent_since;
                if silent > 10 * self.period_ns && self.command_sequence > 0 {
                    self.ports.clean_up_dead_nodes();
                }
                if silent > self.plant_timeout_ns {
                    return Err(Stop::PlantLost(PlantLoss::Silent {
                        silent_ms: silent / 1_000_000,
                    }));
                }
                continue;
            };
            let wake = monotonic_ns();
            if !self.accept(&state, wake)? {
                continue; // the same state re-sent (lockstep): it has its answer
            }
            silent_since = wake;
            self.tick(&state, wake, wake.saturating_sub(state.timestamp_ns))?;
            if monotonic_ns() - wake > self.period_ns {
                self.overruns += 1;
            }
        }
    }

    /// Waits for the plant's first state after the handshake.
    fn first_state(&mut self, stop: &AtomicBool) -> Result<wire::JointState, Stop> {
        let start = monotonic_ns();
        loop {
            self.check_stop(stop)?;
            if let Some(s) = self.ports.newest_state()?
                && self.accept(&s, monotonic_ns())?
            {
                return Ok(s);
            }
            if monotonic_ns() - start > self.plant_timeout_ns {
                return Err(Stop::PlantLost(PlantLoss::NoFirstState));
            }
            let _ = self.ports.wait_state_events(Duration::from_millis(10))?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Slot;

    const T: u64 = 5_000_000;

    #[test]
    fn the_first_slot_is_the_first_states_unless_it_is_old() {
        let (s, fresh) = Slot::first(1_000 * T, 1_000 * T + T / 3, T);
        assert!(fresh);
        assert_eq!(s.expected_ns, 1_000 * T);
        // 1.6 periods old: the slot is the one nearest to now, and the state is not its.
        let (s, fresh) = Slot::first(1_000 * T, 1_000 * T + 8 * T / 5, T);
        assert!(!fresh);
        assert_eq!(s.expected_ns, 1_002 * T);
        assert!(!s.owns(1_000 * T));
    }

    #[test]
    fn a_slot_owns_states_from_an_eighth_period_before_it() {
        let (s, _) = Slot::first(10 * T, 10 * T, T);
        assert!(s.owns(10 * T - T / 8));
        assert!(!s.owns(10 * T - T / 8 - 1));
        assert!(s.owns(10 * T + 3 * T / 2), "a later state is newer still");
        assert_eq!(s.deadline_ns(), 10 * T + T / 2);
    }

    #[test]
    fn the_schedule_follows_the_plants_phase_slowly() {
        let (mut s, _) = Slot::first(10 * T, 10 * T, T);
        // A state 0.8 ms late moves the next slot by 0.1 ms.
        assert_eq!(s.advance(10 * T + 800_000, 10 * T + 900_000), 0);
        assert_eq!(s.expected_ns, 11 * T + 100_000);
        // 2 ms late: by T/20 at most.
        assert_eq!(s.advance(11 * T + 2_100_000, 11 * T + 2_200_000), 0);
        assert_eq!(s.expected_ns, 12 * T + 100_000 + T / 20);
        // A stale state (a period old) moves nothing.
        let before = s.expected_ns;
        assert_eq!(s.advance(before - T, before + T / 2), 0);
        assert_eq!(s.expected_ns, before + T);
    }

    #[test]
    fn the_spin_window_surrounds_the_expected_instant_within_the_deadline() {
        use core::time::Duration;
        let (s, _) = Slot::first(10 * T, 10 * T, T);
        assert_eq!(s.spin_window(Duration::ZERO), (0, 0), "no spin, no window");
        let us = |n| Duration::from_micros(n);
        assert_eq!(s.spin_window(us(200)), (10 * T - 200_000, 10 * T + 200_000));
        // A spin longer than the grace ends at the deadline.
        assert_eq!(s.spin_window(us(4_000)).1, s.deadline_ns());
    }

    #[test]
    fn a_tick_past_the_next_deadline_skips_the_slots_it_ran_past() {
        let (mut s, _) = Slot::first(10 * T, 10 * T, T);
        // Ends just before slot 11's deadline: no overrun, the next tick starts late.
        assert_eq!(s.advance(10 * T, 11 * T + T / 2), 0);
        assert_eq!(s.expected_ns, 11 * T);
        // Ends 1 ns past slot 12's deadline: slot 12 is skipped.
        assert_eq!(s.advance(11 * T, 12 * T + T / 2 + 1), 1);
        assert_eq!(s.expected_ns, 13 * T);
        // Ends 2.5 periods past slot 14's deadline: three slots.
        assert_eq!(s.advance(13 * T, 14 * T + 3 * T), 3);
        assert_eq!(s.expected_ns, 17 * T);
    }
}
