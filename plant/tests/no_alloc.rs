//! The plant loop allocates nothing of its own: [`Endpoint::run`] in this process, on the
//! paper scenario and recording, under a counting global allocator armed on the plant's
//! thread only, while a fake controller on another thread drives it through every
//! transition (leave the safe state, SafeStop, a non-finite command, Hold, the watchdog).
//! Set-up (`Endpoint::open`, which also connects to the controller's ports) may allocate.
//! In the loop the only allocations are iceoryx2 0.10's own: one `Rc` per loaned sample,
//! i.e. per state sent.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use plant::driver::SafeMode;
use plant::endpoint::{Endpoint, EndpointConfig, Pacing, RunReport};
use plant::sim::SimDriver;
use protocol::controller_to_plant::Mode;
use protocol::service::ServiceNames;
use record::{self, Columns, Header};
use scenario::Scenario;
use std::time::Instant;
use test_support::fake::FakeController;

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

const N: usize = 7;

/// A controller on its own thread: answers every new state with `script(k)` until `done`
/// is set; the commands it sent.
fn controller(
    test: &'static str,
    done: &'static AtomicBool,
    script: fn(u64) -> Option<(Mode, f64, bool)>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let mut ctl = FakeController::new(test);
        // k counts the samples of unanswered states (new ones, and re-sends of one that
        // went unanswered), so the script can stay silent and still go on in lockstep.
        let (mut answered, mut k) = (0, 0);
        while !done.load(Ordering::Relaxed) {
            let Some(state) = ctl.next_state(Duration::from_millis(20)) else {
                continue;
            };
            if state.sequence == answered {
                continue;
            }
            if let Some((mode, tau, leave)) = script(k) {
                answered = state.sequence;
                // Roughly Baxter's gravity load at q0 on the shoulder, the rest small.
                ctl.send(
                    mode,
                    &[tau, -42.0, -7.0, -12.0, 0.0, -0.2, 0.0],
                    state.sequence,
                    leave,
                );
            }
            k += 1;
        }
        ctl.sequence
    })
}

/// Every transition, by state index k.
fn script(k: u64) -> Option<(Mode, f64, bool)> {
    Some(match k {
        30 => (Mode::SafeStop, 0.0, false),
        50 => (Mode::Torque, f64::NAN, true),
        // A Hold ends the session; the next Torque claims a new one.
        60 => (Mode::Hold, 0.0, false),
        80..=84 => return None, // the watchdog fires
        _ => (Mode::Torque, 0.0, true),
    })
}

/// Runs the loop with the allocator armed on this thread: the allocations counted, the
/// report, and the rows recorded.
fn counted_run(test: &'static str, pacing: Pacing, duration: f64) -> (u64, RunReport, u64) {
    static DONE: [AtomicBool; 2] = [AtomicBool::new(false), AtomicBool::new(false)];
    let done = &DONE[usize::from(matches!(pacing, Pacing::RealTime))];
    let s = Scenario::load(&test_support::repo("configs/scenarios/paper.toml")).unwrap();
    let mut driver = SimDriver::<N>::from_scenario(&s, 1.0, 1.0).unwrap();
    let config = EndpointConfig {
        names: ServiceNames::new(&test_support::prefix(test)).unwrap(),
        namespace: protocol::ipc::Namespace::open(None).unwrap(),
        pacing,
        safe_mode: SafeMode::Hold,
        command_timeout_periods: 3,
        control_period: 0.005,
        sensor_rate_hz: 200.0,
        duration: Some(duration),
        instance_id: 42,
    };
    let file = test_support::scratch(test).join("record.csv");
    let header = Header::new(s.chain.joint_names.clone(), Columns::Joints);
    let (recording, writer) = record::start(&file, header, 4096).unwrap();
    // The controller's ports first, so that the plant connects to them in its set-up.
    let ctl = controller(test, done, script);
    std::thread::sleep(Duration::from_millis(200));
    let mut endpoint = Endpoint::open(&mut driver, &config, Some(recording)).unwrap();
    let started = Instant::now();
    let stop = AtomicBool::new(false);
    let (report, allocations) = test_support::alloc::count(|| endpoint.run(&stop));
    done.store(true, Ordering::Relaxed);
    let sent = ctl.join().unwrap();
    let report = report.unwrap();
    let recorded = writer.finish().unwrap();
    assert!(sent > 50, "the controller sent {sent} commands");
    assert!(started.elapsed() < Duration::from_secs(60));
    assert_eq!(recorded.dropped, 0);
    (allocations, report, recorded.rows)
}

#[test]
fn the_lockstep_loop_allocates_nothing_of_its_own() {
    let (allocations, report, rows) = counted_run(
        "no_alloc_lockstep",
        Pacing::Lockstep {
            timeout: Duration::from_millis(200),
            spin: Duration::from_micros(50),
        },
        0.6,
    );
    assert_eq!(
        allocations,
        report.states_published + report.resends,
        "allocations in the loop besides iceoryx2's one per sample sent"
    );
    // SafeStop, the NaN command and the watchdog: three entries into the safe state.
    assert!(report.safe_entries >= 3, "{report:?}");
    assert!(report.steps >= 100, "{report:?}");
    assert_eq!(rows, report.states_published, "one row per state published");
}

#[test]
fn the_real_time_loop_allocates_nothing_of_its_own() {
    let (allocations, report, rows) = counted_run("no_alloc_real_time", Pacing::RealTime, 0.8);
    assert_eq!(
        allocations,
        report.states_published + report.resends,
        "allocations in the loop besides iceoryx2's one per sample sent"
    );
    assert!(report.safe_entries >= 2, "{report:?}");
    assert!(report.steps >= 800, "{report:?}");
    assert_eq!(rows, report.states_published, "one row per state published");
}
