//! The plant loop allocates nothing of its own: [`PlantNode::run`] in this process, on the
//! paper scenario, under a counting global allocator armed on the plant's thread only, while
//! a fake controller on another thread drives it through every transition (leave the safe
//! state, SafeStop, a non-finite command, Hold, the watchdog). Set-up (`PlantNode::open`,
//! which also connects to the controller's ports) may allocate. In the loop the only
//! allocations are iceoryx2 0.10's own: one `Rc` per loaned sample, i.e. per state sent.

use controller::scenario::Scenario;
use core::cell::Cell;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use iceoryx2::prelude::*;
use plant::driver::SafeMode;
use plant::node::{NodeConfig, PlantNode, Timing};
use plant::sim_driver::SimDriver;
use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::plant_to_controller::JointState;
use protocol::service::{ServiceNames, Topic, event_id};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::time::Instant;

struct Counting;

thread_local! {
    /// Counting on this thread.
    static ARMED: Cell<bool> = const { Cell::new(false) };
    /// Allocations counted on this thread (tests run in parallel threads).
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    if ARMED.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: forwards to the system allocator; counting has no effect on the memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const N: usize = 7;

fn names(test: &str) -> ServiceNames {
    ServiceNames::new(&format!("rac/test/{}/{test}", std::process::id())).unwrap()
}

/// A controller on its own thread: answers every new state with `script(k, state)` until
/// `done` is set.
fn controller(
    test: &'static str,
    done: &'static AtomicBool,
    script: fn(u64) -> Option<(Mode, f64, bool)>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        set_log_level_from_env_or(LogLevel::Error);
        let names = names(test);
        let node = NodeBuilder::new()
            .name(&NodeName::new("rac-test-controller").unwrap())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .unwrap();
        let open = |topic: Topic| {
            let q = topic.qos();
            (ServiceName::new(&names.data(topic).to_string()).unwrap(), q)
        };
        let (name, q) = open(Topic::JointState);
        let states = node
            .service_builder(&name)
            .publish_subscribe::<JointState>()
            .history_size(q.history_size)
            .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
            .enable_safe_overflow(q.enable_safe_overflow)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .open_or_create()
            .unwrap()
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .unwrap();
        let (name, q) = open(Topic::TorqueCommand);
        let commands = node
            .service_builder(&name)
            .publish_subscribe::<TorqueCommand>()
            .history_size(q.history_size)
            .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
            .enable_safe_overflow(q.enable_safe_overflow)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .open_or_create()
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
        let event = |topic: Topic| protocol::ipc::event(&node, &names, topic).unwrap();
        let listener = event(Topic::JointState)
            .listener_builder()
            .create()
            .unwrap();
        let notifier = event(Topic::TorqueCommand)
            .notifier_builder()
            .default_event_id(EventId::new(event_id::NEW_SAMPLE))
            .create()
            .unwrap();
        // k counts the samples of unanswered states (new ones, and re-sends of one that
        // went unanswered), so the script can stay silent and still go on in lockstep.
        let (mut answered, mut k, mut sent) = (0, 0, 0);
        while !done.load(Ordering::Relaxed) {
            let _ = listener.timed_wait(|_| {}, Duration::from_millis(20));
            let Some(state) = states.receive().unwrap().map(|s| *s) else {
                continue;
            };
            if state.sequence == answered {
                continue;
            }
            if let Some((mode, tau, leave)) = script(k) {
                answered = state.sequence;
                sent += 1;
                let mut c = TorqueCommand::zeroed();
                c.sequence = sent;
                c.state_sequence = state.sequence;
                c.controller_instance = 0xabc;
                c.joint_count = N as u32;
                // Roughly Baxter's gravity load at q0 on the shoulder, the rest small.
                c.tau[..N].copy_from_slice(&[tau, -42.0, -7.0, -12.0, 0.0, -0.2, 0.0]);
                c.set_mode(mode);
                if leave {
                    c.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
                }
                commands.send_copy(c).unwrap();
                notifier.notify().unwrap();
            }
            k += 1;
        }
        sent
    })
}

/// Every transition, by state index k.
fn script(k: u64) -> Option<(Mode, f64, bool)> {
    Some(match k {
        30 => (Mode::SafeStop, 0.0, false),
        50 => (Mode::Torque, f64::NAN, true),
        60..=69 => (Mode::Hold, 0.0, false),
        80..=84 => return None, // the watchdog fires
        _ => (Mode::Torque, 0.0, true),
    })
}

fn config(test: &str, timing: Timing, duration: f64) -> NodeConfig {
    NodeConfig {
        names: names(test),
        timing,
        safe_mode: SafeMode::Hold,
        command_timeout_periods: 3,
        control_period: 0.005,
        sensor_rate_hz: 200.0,
        duration: Some(duration),
        record_rows: 1000,
        instance_id: 42,
    }
}

fn driver() -> SimDriver<N> {
    let s = Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/scenarios/paper.toml"),
    )
    .unwrap();
    SimDriver::from_scenario(&s, 1.0, 1.0).unwrap()
}

/// Runs the loop with the allocator armed on this thread; returns allocations counted.
fn counted_run(
    test: &'static str,
    timing: Timing,
    duration: f64,
) -> (u64, plant::node::RunReport<N>) {
    static DONE: [AtomicBool; 2] = [AtomicBool::new(false), AtomicBool::new(false)];
    let done = &DONE[usize::from(matches!(timing, Timing::RealTime))];
    let mut driver = driver();
    let config = config(test, timing, duration);
    let stop = AtomicBool::new(false);
    // The controller's ports first, so that the plant connects to them in its set-up.
    let ctl = controller(test, done, script);
    std::thread::sleep(Duration::from_millis(200));
    let mut node = PlantNode::open(&mut driver, &config).unwrap();
    let before = ALLOCATIONS.with(Cell::get);
    ARMED.with(|a| a.set(true));
    let started = Instant::now();
    let report = node.run(&stop);
    ARMED.with(|a| a.set(false));
    let allocations = ALLOCATIONS.with(Cell::get) - before;
    done.store(true, Ordering::Relaxed);
    let sent = ctl.join().unwrap();
    let report = report.unwrap();
    assert!(sent > 50, "the controller sent {sent} commands");
    assert!(started.elapsed() < Duration::from_secs(60));
    (allocations, report)
}

#[test]
fn the_lockstep_loop_allocates_nothing_of_its_own() {
    let (allocations, report) = counted_run(
        "no_alloc_lockstep",
        Timing::Lockstep {
            timeout: Duration::from_millis(200),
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
    assert_eq!(
        report.recorder.as_ref().map(|r| r.len()),
        Some(report.states_published as usize)
    );
}

#[test]
fn the_real_time_loop_allocates_nothing_of_its_own() {
    let (allocations, report) = counted_run("no_alloc_real_time", Timing::RealTime, 0.8);
    assert_eq!(
        allocations,
        report.states_published + report.resends,
        "allocations in the loop besides iceoryx2's one per sample sent"
    );
    assert!(report.safe_entries >= 2, "{report:?}");
    assert!(report.steps >= 800, "{report:?}");
}
