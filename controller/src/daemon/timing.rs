//! The loop's timing modes (`protocol/RUNTIME.md`, "Timing modes"): controller-clocked
//! (one tick per control period, woken by the period's state or by its deadline), and one
//! tick per new state (plant-clocked, lockstep). Each waits as its [`Schedule`] says and
//! calls [`Loop::tick`] until a [`Stop`]. The waits read the clock; the tick gets what
//! they found as a [`Wake`](super::schedule::Wake). One thing here allocates, never in a
//! tick: a plant-clocked or lockstep wait that has had no state for `SILENT_PERIODS` (10)
//! periods ends with iceoryx2's dead-node clean-up (about 85 µs), at most once per
//! empty wait, so that a killed plant is found within `--plant-timeout`.
//!
//! [`Schedule`]: super::schedule::Schedule

use super::config::Timing;
use super::control_loop::{Loop, PlantLoss, Stop};
use super::time::{Instant, Nanos};
use core::convert::Infallible;
use core::sync::atomic::AtomicBool;
use core::time::Duration;
use protocol::plant_to_controller as wire;
use rt::clock::STOP_POLL_NS;

pub use super::schedule::{SLOT_GRACE, SLOT_OPENS};

/// Plant-clocked and lockstep: how long one wait for a state's event lasts at most.
const STATE_WAIT: Duration = Duration::from_millis(50);

/// Plant-clocked and lockstep: after this many periods without a state, each empty wait
/// ends with iceoryx2's dead-node clean-up (it allocates, about 85 µs, at most once per
/// [`STATE_WAIT`]), so that a killed plant's notifier reports dead.
const SILENT_PERIODS: u64 = 10;

impl<const N: usize> Loop<'_, N> {
    /// Runs until a stop: deadlines (controller-clocked) or one tick per new state. A
    /// stale-state fault is returned as such; [`Loop::check_plant_lost`] tells whether the
    /// plant was gone.
    pub fn run(&mut self, stop: &AtomicBool) -> Stop {
        let result = match self.schedule.timing() {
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
    /// it steps on the newest state it has, counted as a late state, after one more period
    /// for the plant if that state is already too old (a stall of the whole machine makes
    /// every state old at once). With a spin (for a plant on another core) the wait is a
    /// busy look at shared memory from `spin` before the expected instant to `spin` after
    /// it, so a state published in that window costs no wake-up; outside it the loop
    /// blocks on the state's event.
    fn run_clocked(&mut self, stop: &AtomicBool) -> Result<Infallible, Stop> {
        let mut state = self.first_state(stop)?;
        let mut fresh = self
            .schedule
            .start_slots(Instant::from_ns(state.timestamp_ns), Instant::now());
        loop {
            self.check_stop(stop)?;
            while !fresh {
                if let Some(s) = self.ports.newest_state()?
                    && self.accept(&s, Instant::now())?
                {
                    state = s;
                    fresh = self.schedule.owns(Instant::from_ns(s.timestamp_ns));
                    continue;
                }
                let now = Instant::now();
                if now >= self.schedule.deadline() {
                    let age = now.since(Instant::from_ns(state.timestamp_ns));
                    if age > self.age.max_age() && self.schedule.can_extend() {
                        self.schedule.extend(now);
                        continue;
                    }
                    break;
                }
                let window = self.schedule.spin_window();
                if let Some((opens, closes)) = window
                    && now >= opens
                    && now < closes
                {
                    // Inside the window: the state is due; look at shared memory only.
                    self.ports.spin_for_state(closes.since(now).into());
                    continue;
                }
                // Block until the state's wake-up, the window, the deadline or a stop poll.
                let until = match window {
                    Some((opens, _)) if now < opens => opens,
                    _ => self.schedule.deadline(),
                };
                let wait = until.since(now).min(Nanos::from_ns(STOP_POLL_NS));
                if self.ports.wait_state_events(wait.into())?.peer_gone {
                    return Err(Stop::PlantLost(PlantLoss::NotifierGone));
                }
                self.check_stop(stop)?;
            }
            let stamp = Instant::from_ns(state.timestamp_ns);
            let wake = self.schedule.wake_clocked(Instant::now(), stamp, fresh);
            self.tick(&state, wake)?;
            self.schedule.ticked_clocked(wake.at, stamp, Instant::now());
            fresh = false;
        }
    }

    fn run_on_states(&mut self, stop: &AtomicBool) -> Result<Infallible, Stop> {
        let mut silent_since = Instant::now();
        self.schedule.ready_at(silent_since);
        if self.schedule.timing() == Timing::Plant {
            // States that came in during the handshake are old by now: wait for the next.
            let _ = self.ports.newest_state()?;
        }
        let spin = self.schedule.spin().into();
        loop {
            self.check_stop(stop)?;
            let events = self.ports.spin_then_wait_state_events(STATE_WAIT, spin)?;
            if events.is_some_and(|e| e.peer_gone) {
                return Err(Stop::PlantLost(PlantLoss::NotifierGone));
            }
            let Some(state) = self.ports.newest_state()? else {
                // A wake-up without a new state is common (a late notification of a state
                // already taken). Only a plant that answered and then fell silent for
                // SILENT_PERIODS is worth the dead-node clean-up; before the first state
                // (lockstep re-sends one published before we connected) the timeout alone
                // counts.
                let silent = Instant::now().since(silent_since);
                if silent > self.schedule.period() * SILENT_PERIODS && self.command_sequence > 0 {
                    self.ports.clean_up_dead_nodes();
                }
                if silent > self.schedule.plant_timeout() {
                    return Err(Stop::PlantLost(PlantLoss::Silent {
                        silent_ms: silent.as_ms(),
                    }));
                }
                continue;
            };
            let at = Instant::now();
            if !self.accept(&state, at)? {
                continue; // the same state re-sent (lockstep): it has its answer
            }
            silent_since = at;
            let wake = self
                .schedule
                .wake_on_state(at, Instant::from_ns(state.timestamp_ns));
            self.tick(&state, wake)?;
            self.schedule.ticked_on_state(at, Instant::now());
        }
    }

    /// Waits for the plant's first state after the handshake.
    fn first_state(&mut self, stop: &AtomicBool) -> Result<wire::JointState, Stop> {
        let start = Instant::now();
        loop {
            self.check_stop(stop)?;
            if let Some(s) = self.ports.newest_state()?
                && self.accept(&s, Instant::now())?
            {
                return Ok(s);
            }
            if Instant::now().since(start) > self.schedule.plant_timeout() {
                return Err(Stop::PlantLost(PlantLoss::NoFirstState));
            }
            let _ = self.ports.wait_state_events(Duration::from_millis(10))?;
        }
    }
}
