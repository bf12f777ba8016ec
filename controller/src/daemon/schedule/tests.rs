use super::*;

const T: u64 = 5_000_000;

fn at(ns: u64) -> Instant {
    Instant::from_ns(ns)
}

const fn ns(ns: u64) -> Nanos {
    Nanos::from_ns(ns)
}

/// A controller-clocked schedule of 200 Hz whose first slot is the state stamped 10·T,
/// received at once.
fn clocked() -> Schedule {
    let mut s = Schedule::new(
        Timing::Controller,
        T as f64 * 1e-9,
        Some(1.0),
        Duration::ZERO,
        ns(5_000_000_000),
    );
    assert!(s.start_slots(at(10 * T), at(10 * T)));
    s
}

#[test]
fn the_first_slot_is_the_first_states_unless_it_is_old() {
    let (s, fresh) = Slot::first(at(1_000 * T), at(1_000 * T + T / 3), ns(T));
    assert!(fresh);
    assert_eq!(s.expected, at(1_000 * T));
    // 1.6 periods old: the slot is the one nearest to now, and the state is not its.
    let (s, fresh) = Slot::first(at(1_000 * T), at(1_000 * T + 8 * T / 5), ns(T));
    assert!(!fresh);
    assert_eq!(s.expected, at(1_002 * T));
    assert!(!s.owns(at(1_000 * T)));
}

#[test]
fn a_slot_owns_states_from_an_eighth_period_before_it() {
    let (s, _) = Slot::first(at(10 * T), at(10 * T), ns(T));
    assert!(s.owns(at(10 * T - T / 8)));
    assert!(!s.owns(at(10 * T - T / 8 - 1)));
    assert!(
        s.owns(at(10 * T + 3 * T / 2)),
        "a later state is newer still"
    );
    assert_eq!(s.deadline(), at(10 * T + T / 2));
}

#[test]
fn the_schedule_follows_the_plants_phase_slowly() {
    let (mut s, _) = Slot::first(at(10 * T), at(10 * T), ns(T));
    // A state 0.8 ms late moves the next slot by 0.1 ms.
    assert_eq!(s.advance(at(10 * T + 800_000), at(10 * T + 900_000)), 0);
    assert_eq!(s.expected, at(11 * T + 100_000));
    // 2 ms late: by T/20 at most.
    assert_eq!(s.advance(at(11 * T + 2_100_000), at(11 * T + 2_200_000)), 0);
    assert_eq!(s.expected, at(12 * T + 100_000 + T / 20));
    // A stale state (a period old) moves nothing.
    let before = s.expected;
    assert_eq!(s.advance(before - ns(T), before + ns(T / 2)), 0);
    assert_eq!(s.expected, before + ns(T));
}

#[test]
fn the_spin_window_surrounds_the_expected_instant_within_the_deadline() {
    let (s, _) = Slot::first(at(10 * T), at(10 * T), ns(T));
    assert_eq!(s.spin_window(Nanos::ZERO), None, "no spin, no window");
    assert_eq!(
        s.spin_window(ns(200_000)),
        Some((at(10 * T - 200_000), at(10 * T + 200_000)))
    );
    // A spin longer than the grace ends at the deadline.
    assert_eq!(
        s.spin_window(ns(4_000_000)).map(|w| w.1),
        Some(s.deadline())
    );
}

#[test]
fn a_tick_past_the_next_deadline_skips_the_slots_it_ran_past() {
    let (mut s, _) = Slot::first(at(10 * T), at(10 * T), ns(T));
    // Ends just before slot 11's deadline: no overrun, the next tick starts late.
    assert_eq!(s.advance(at(10 * T), at(11 * T + T / 2)), 0);
    assert_eq!(s.expected, at(11 * T));
    // Ends 1 ns past slot 12's deadline: slot 12 is skipped.
    assert_eq!(s.advance(at(11 * T), at(12 * T + T / 2 + 1)), 1);
    assert_eq!(s.expected, at(13 * T));
    // Ends 2.5 periods past slot 14's deadline: three slots.
    assert_eq!(s.advance(at(13 * T), at(14 * T + 3 * T)), 3);
    assert_eq!(s.expected, at(17 * T));
}

#[test]
fn the_tick_index_counts_ticks_and_skipped_slots_to_the_end_of_the_run() {
    let mut s = clocked();
    assert_eq!(s.time_s(), 0.0);
    let w = s.wake_clocked(at(10 * T + 50_000), at(10 * T), true);
    s.count_tick();
    // The tick ran 2.6 periods: slots 11 and 12 are skipped.
    s.ticked_clocked(w.at, at(10 * T), at(12 * T + 3 * T / 5 + 50_000));
    assert_eq!((s.overruns(), s.time_s()), (2, 3.0 * s.period_s()));
    assert_eq!(s.host_stalls(), 1, "a tick of 2.6 periods was stalled");
    // 1 s at 200 Hz: k = 0..=200.
    while s.time_s() < 1.0 - 1e-9 {
        assert!(!s.ended());
        s.count_tick();
    }
    assert!(!s.ended(), "k = 200 is the run's last tick");
    s.count_tick();
    assert!(s.ended());
}

/// The run: the plant published the slot's state on time, then the guest stalled
/// and the controller woke 17.6 ms after it. Its own lateness is the whole age.
#[test]
fn a_stall_after_the_state_came_is_the_controllers_own_lateness() {
    let mut s = clocked();
    let w = s.wake_clocked(at(10 * T + 30_000), at(10 * T), true);
    assert_eq!(
        (w.stalled, w.late, w.lateness()),
        (ns(30_000), false, ns(30_000))
    );
    s.count_tick();
    s.ticked_clocked(w.at, at(10 * T), at(10 * T + 80_000));
    let stamp = at(11 * T + 20_000);
    let w = s.wake_clocked(stamp + ns(17_630_000), stamp, true);
    assert_eq!(w.stalled, ns(17_630_000));
    assert_eq!((w.due, w.late), (stamp, false));
    assert_eq!(s.host_stalls(), 1);
}

/// The plant stopped, the controller on time: it steps late at the deadline, gives the
/// plant one more period, and steps again late; none of it is the controller's stall.
#[test]
fn a_silent_plant_is_no_host_stall() {
    let mut s = clocked();
    let w = s.wake_clocked(at(10 * T + 30_000), at(10 * T), true);
    s.count_tick();
    s.ticked_clocked(w.at, at(10 * T), at(10 * T + 80_000));
    // Slot 11: nothing by its deadline; 60 µs late to notice.
    let deadline = s.deadline();
    assert_eq!(deadline, at(11 * T + T / 2));
    assert!(s.can_extend());
    s.extend(deadline + ns(60_000));
    assert!(!s.can_extend());
    assert_eq!(s.deadline(), deadline + ns(60_000 + T));
    let w = s.wake_clocked(s.deadline() + ns(40_000), at(10 * T), false);
    assert_eq!((w.stalled, w.late), (ns(60_000), true));
    assert_eq!(
        w.due,
        at(11 * T),
        "a late tick is due at its slot's instant"
    );
    assert_eq!(s.host_stalls(), 0);
}

/// The guest stalled while the controller waited for slot 11's state: it finds itself
/// 15 ms past the deadline, extends, and the plant's state (it resumed too) comes at once.
/// The stall found at the deadline stays the tick's.
#[test]
fn a_stall_found_at_the_deadline_outlasts_the_extension() {
    let mut s = clocked();
    let w = s.wake_clocked(at(10 * T + 30_000), at(10 * T), true);
    s.count_tick();
    s.ticked_clocked(w.at, at(10 * T), at(10 * T + 80_000));
    let noticed = s.deadline() + ns(15_000_000);
    s.extend(noticed);
    let stamp = noticed + ns(100_000);
    assert!(s.owns(stamp));
    let w = s.wake_clocked(stamp + ns(50_000), stamp, true);
    assert_eq!(w.stalled, ns(15_000_000));
    assert!(w.late, "its slot's deadline had passed");
    assert_eq!(s.host_stalls(), 1);
    // The next tick's wait is bounded by this tick's end, not the stall.
    s.count_tick();
    s.ticked_clocked(w.at, stamp, w.at + ns(60_000));
    assert!(s.can_extend());
}

/// A stall that begins right after a tick, before the loop looked for the next state: the
/// plant stalled too, so the state it publishes on resuming is stamped after the deadline.
/// The tick could have stepped at its deadline: the rest is the stall.
#[test]
fn a_stall_before_the_wait_is_measured_from_the_deadline() {
    let mut s = clocked();
    let w = s.wake_clocked(at(10 * T + 30_000), at(10 * T), true);
    s.count_tick();
    s.ticked_clocked(w.at, at(10 * T), at(10 * T + 80_000));
    let resumed = at(10 * T + 80_000 + 20_000_000);
    let w = s.wake_clocked(resumed + ns(30_000), resumed, true);
    assert_eq!(w.stalled, (resumed + ns(30_000)).since(at(11 * T + T / 2)));
    assert_eq!(s.host_stalls(), 1);
}

#[test]
fn on_states_the_stall_is_counted_from_the_stamp_or_the_last_tick_but_not_in_lockstep() {
    let new = |timing| {
        let mut s = Schedule::new(timing, 0.01, None, Duration::ZERO, ns(1));
        s.ready_at(at(100 * T));
        s
    };
    let mut s = new(Timing::Plant);
    let w = s.wake_on_state(at(101 * T), at(101 * T - 40_000));
    assert_eq!(
        (w.stalled, w.due, w.late),
        (ns(40_000), at(101 * T - 40_000), false)
    );
    s.ticked_on_state(w.at, w.at + ns(60_000));
    // A state stamped before the previous tick ended: that end bounds the stall.
    let w = s.wake_on_state(at(101 * T + 30_000_000), at(100 * T));
    assert_eq!(
        w.stalled,
        at(101 * T + 30_000_000).since(at(101 * T + 60_000))
    );
    assert_eq!(s.host_stalls(), 1);
    // A tick longer than the period: an overrun and a stall.
    s.ticked_on_state(w.at, w.at + ns(20_000_000));
    assert_eq!((s.overruns(), s.host_stalls()), (1, 2));

    let mut s = new(Timing::Lockstep);
    let w = s.wake_on_state(at(200 * T), at(100 * T));
    assert_eq!(w.stalled, Nanos::ZERO, "lockstep runs on simulated time");
    s.ticked_on_state(w.at, w.at + ns(20_000_000));
    assert_eq!((s.overruns(), s.host_stalls()), (1, 0));
}
