//! Every controller-clocked tick answers its own period's state (`protocol/RUNTIME.md`,
//! "Timing modes"): a fake plant publishes at 200 Hz on its own absolute schedule, some
//! states late within the period, some periods without a state, and the real
//! `rac-controller` counts what it stepped on.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use protocol::plant_to_controller::StatusFlags;
use std::time::Duration;
use test_support::fake::{FakePlant, paper_description};
use test_support::{paper, paper_controller, prefix, scratch};

/// Period of the fake plant's states [ns] (the paper's 200 Hz).
const PERIOD_NS: u64 = 5_000_000;

/// The tests of this file one at a time: each puts a fake plant and a controller under
/// SCHED_FIFO on a machine of two CPUs.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A state late by 1.5 ms (past the 0.3 ms phase of the old wake-up) is the state of its
/// period, stepped on as soon as it comes (not counted late, nor reused); a period without
/// a state is stepped once, late, on the state before (late and reused), and nothing is
/// skipped.
#[test]
fn each_tick_steps_on_its_periods_state_as_soon_as_it_comes() {
    steps_on_each_periods_state("fresh", None, &[]);
}

/// The same with the wait spinning around each expected sensor instant (`--spin-us`), the
/// fake plant on another CPU: the late states fall outside the spin window and are still
/// their periods' (the loop blocks on their events), a missing one is still a late tick.
/// It needs two CPUs: on one it skips, saying so, except on CI, where it fails.
#[test]
fn a_spinning_controller_clocked_tick_counts_the_same() {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cpus < 2 {
        assert!(
            !test_support::on_ci(),
            "a_spinning_controller_clocked_tick_counts_the_same needs two CPUs, CI has {cpus}"
        );
        eprintln!(
            "skipped a_spinning_controller_clocked_tick_counts_the_same: one CPU, and a spin beside its plant is not a placement"
        );
        return;
    }
    steps_on_each_periods_state("fresh_spin", Some(0), &["--spin-us", "300", "--core", "1"]);
}

/// The fake plant (on `fake_core` if given) against `rac-controller` with `extra` flags.
fn steps_on_each_periods_state(test: &str, fake_core: Option<usize>, extra: &[&str]) {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = scratch(test);
    let s = scenario::Scenario::load(&paper()).unwrap();
    let mut fake = FakePlant::new(test, &paper_description());
    fake.state.q[..7].copy_from_slice(&s.initial.q);
    fake.state.status = StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD | StatusFlags::SIMULATED;
    // Both under SCHED_FIFO where allowed (root, as on CI), so that a busy machine's other
    // work does not decide what this test sees.
    let (_rt, _) = rt::thread::apply(&rt::thread::RtOptions {
        core: fake_core,
        priority: Some(70),
        lock_memory: false,
        cpu_latency_zero: false,
    });
    let mut args = vec!["--duration", "10", "--summary-json", "--priority", "80"];
    args.extend_from_slice(extra);
    let mut c = paper_controller(&prefix(test), &dir, &args);
    let (mut delayed, mut dropped, mut stalled) = (0u64, 0u64, 0u64);
    let mut k = 0u64;
    let start = rt::monotonic_ns();
    while c.try_wait().is_none() && k < 2200 {
        k += 1;
        fake.follow_claims();
        let instant = start + k * PERIOD_NS;
        // From tick 200 on (the controller has locked on): every 20th state 1.5 ms late,
        // every 150th period without a state.
        let late = k > 200 && k.is_multiple_of(20);
        let missing = k > 200 && k.is_multiple_of(150);
        let due = instant + if late { 1_500_000 } else { 0 };
        rt::clock::sleep_until_ns(due);
        // This fake's own wake-up, a millisecond late: the host stalled it.
        stalled += u64::from(rt::monotonic_ns() > due + 1_000_000);
        if missing {
            dropped += 1;
            continue;
        }
        delayed += u64::from(late);
        fake.send(|_| {});
    }
    assert!(
        c.wait(Duration::from_secs(10)).success(),
        "the controller ran its 10 s:\n{}",
        c.log()
    );
    let summary: serde_json::Value =
        serde_json::from_str(c.stdout().lines().last().unwrap()).unwrap();
    let count = |f: &str| summary[f].as_u64().unwrap();
    let (late, reused, skipped) = (
        count("late_states"),
        count("reused_states"),
        count("skipped_states"),
    );
    // How young the states are when stepped on is a figure, not a behaviour: measured by
    // `rac-bench freshness` (state age p50/p99 per timing mode), printed here for the log.
    println!(
        "{delayed} states 1.5 ms late, {dropped} missing, {stalled} stalled by the host: {late} late, {reused} reused, {skipped} skipped ticks; state age {}, state→torque {}",
        summary["state_age_us"], summary["state_to_torque_us"]
    );
    // Each missing state is a late tick on the previous state. A state late within its
    // period is not late for the tick: the old wake-up made every delayed state a reused
    // one (here 80 or more), the new one none. The slack is for a shared host's stalls:
    // a quarter of the delayed states, and one tick for each stall of this fake seen (a
    // state sent after its deadline is rightly late, reused, and then skipped).
    assert!(
        dropped >= 5 && delayed >= 50,
        "{dropped} dropped, {delayed} delayed"
    );
    let slack = delayed / 4 + stalled;
    assert!(
        (dropped..=dropped + slack).contains(&late),
        "{late} late ticks for {dropped} missing states (slack {slack})"
    );
    assert!(
        (dropped..=dropped + slack).contains(&reused),
        "{reused} reused states for {dropped} missing (slack {slack})"
    );
    assert!(skipped <= slack, "{skipped} states skipped (slack {slack})");
}
