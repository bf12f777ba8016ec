//! Every controller-clocked tick answers its own period's state (`protocol/RUNTIME.md`,
//! "Timing modes"): a fake plant publishes at 200 Hz on its own absolute schedule, some
//! states late within the period, some periods without a state, and the real
//! `rac-controller` counts what it stepped on.

use protocol::plant_to_controller::StatusFlags;
use std::time::Duration;
use test_support::fake::{FakePlant, paper_description};
use test_support::{paper, paper_controller, prefix, scratch};

/// Period of the fake plant's states [ns] (the paper's 200 Hz).
const PERIOD_NS: u64 = 5_000_000;

/// A state late by 1.5 ms (past the 0.3 ms phase of the old wake-up) is the state of its
/// period, stepped on as soon as it comes; a period without a state is stepped once, late,
/// on the state before (late and reused), and nothing is skipped.
#[test]
fn each_tick_steps_on_its_periods_state_as_soon_as_it_comes() {
    let test = "fresh";
    let dir = scratch(test);
    let s = model::scenario::Scenario::load(&paper()).unwrap();
    let mut fake = FakePlant::new(test, &paper_description());
    fake.state.q[..7].copy_from_slice(&s.initial.q);
    fake.state.status = StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD | StatusFlags::SIMULATED;
    // Both under SCHED_FIFO where allowed (root, as on CI), so that a busy machine's other
    // work does not decide what this test sees.
    let (_rt, _) = rt::thread::apply(&rt::thread::RtOptions {
        core: None,
        priority: Some(70),
        lock_memory: false,
        cpu_latency_zero: false,
    });
    let args = ["--duration", "10", "--summary-json", "--priority", "80"];
    let mut c = paper_controller(&prefix(test), &dir, &args);
    let (mut delayed, mut dropped) = (0u64, 0u64);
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
        rt::clock::sleep_until_ns(instant + if late { 1_500_000 } else { 0 });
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
    println!(
        "{delayed} states 1.5 ms late, {dropped} missing: {late} late, {reused} reused, {skipped} skipped ticks; state→torque {}",
        summary["state_to_torque_us"]
    );
    // Each missing state is a late tick on the previous state. A late state within the
    // period is not late for the tick: the slack (a tenth of the delayed states) is for
    // this fake's own wake-up on a busy machine, where the old wake-up made every one of
    // them a reused state.
    assert!(
        dropped >= 5 && delayed >= 50,
        "{dropped} dropped, {delayed} delayed"
    );
    let slack = delayed / 10;
    assert!(
        (dropped..=dropped + slack).contains(&late),
        "{late} late ticks for {dropped} missing states"
    );
    assert!(
        (dropped..=dropped + slack).contains(&reused),
        "{reused} reused states for {dropped} missing"
    );
    assert!(skipped <= slack, "{skipped} states skipped");
    // A tick steps as soon as its state comes: the state is young when it is stepped on.
    let p50 = summary["state_age_us"]["p50"].as_f64().unwrap();
    assert!(p50 < 1000.0, "state age p50 {p50} µs");
}
