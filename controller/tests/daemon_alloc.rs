//! The daemon's loop allocates nothing of its own: a counting allocator watches the
//! control thread through a lockstep run against the real `rac-plant` (needs the
//! workspace's binaries: `cargo test --workspace`). iceoryx2 0.10 itself allocates one
//! small reference count per sample it sends (`ChunkMutSharedState`, upstream issue
//! eclipse-iceoryx/iceoryx2#101), so the count must equal the samples sent, no more.
//! (Connection set-up allocates too; the daemon does it before the loop, `Ports::connect`.)
//! With an MCAP recording on, the loop's count is the same: it only pushes fixed-size
//! entries into the preallocated queue; the writer thread (not counted) encodes them.

use controller::daemon::config::{DaemonArgs, DaemonConfig, Timing};
use controller::daemon::control_loop::{Loop, Stop};
use controller::daemon::handshake;
use controller::step::Controller;
use protocol::ipc::{ControllerPorts, Namespace};
use record::{Columns, Header};
use scenario::Scenario;
use std::sync::atomic::AtomicBool;
use std::time::Duration;
use test_support::{Proc, bin, prefix, repo, scratch};

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

#[test]
fn the_loop_allocates_only_what_iceoryx2_allocates_per_sample() {
    allocations_of_a_run("daemon_alloc", false);
}

#[test]
fn recording_mcap_adds_no_allocation_to_the_loop() {
    allocations_of_a_run("daemon_alloc_mcap", true);
}

/// A 5 s lockstep run of the loop under the counting allocator, recording MCAP if
/// `record`; checks the count and, recording, that every tick reached the file.
fn allocations_of_a_run(test: &str, record: bool) {
    let scenario = repo("configs/scenarios/paper.toml");
    let prefix = prefix(test);
    let mut plant = Proc::start(
        &bin("rac-plant"),
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "--prefix",
            &prefix,
            "--lockstep",
            "--duration",
            "5",
        ],
        &scratch(test),
        &[],
    );
    let args = DaemonArgs {
        scenario: scenario.clone(),
        prefix: Some(prefix.clone()),
        timing: Some(Timing::Lockstep),
        duration: Some(5.0),
        ..DaemonArgs::default()
    };
    let cfg = DaemonConfig::resolve(&args).unwrap();
    let loaded = Scenario::load(&scenario).unwrap();
    let chain = loaded.chain::<7>().unwrap();
    let controller = Controller::new(
        chain.clone(),
        controller::scenario::settings(&loaded, &chain).unwrap(),
    );
    let ports = ControllerPorts::open(&cfg.names, &Namespace::open(None).unwrap()).unwrap();
    let stop = AtomicBool::new(false);
    let description = handshake::wait_for_plant(&ports, Duration::from_secs(10), &stop)
        .expect("the plant's description");
    // As the daemon does: connect to the plant's ports before the loop starts.
    ports.connect().unwrap();
    let file = scratch(test).join("run.mcap");
    let header = Header::new(loaded.chain.joint_names.clone(), Columns::Tracking);
    let (recording, writer) = match record {
        true => {
            let (r, w) = record::start(&file, header, 4096).unwrap();
            (Some(r), Some(w))
        }
        false => (None, None),
    };
    let mut control = Loop::new(
        &cfg,
        &ports,
        controller,
        loaded.control_period(),
        &description,
        recording,
    );

    let (stop, allocations) = test_support::alloc::count(|| control.run(&stop));
    plant.wait(Duration::from_secs(30));

    assert_eq!(stop, Stop::Duration);
    let (ticks, _, faults) = control.counters();
    assert_eq!((ticks, faults), (1001, 0), "5 s of lockstep at 200 Hz");
    assert_eq!(
        allocations,
        control.samples_sent(),
        "allocations in {ticks} ticks beyond one per sample sent (a plant silent for 50 ms \
         makes the loop clean up dead nodes, which allocates: did the machine stall?)"
    );
    if let Some(writer) = writer {
        drop(control.recording.take());
        let summary = writer.finish().unwrap();
        assert_eq!((summary.rows, summary.dropped), (ticks, 0));
        let recorded = record::mcap::read(&file).unwrap();
        assert_eq!(recorded.rows.len() as u64, ticks);
        assert!(recorded.telemetry > 0, "telemetry recorded too");
    }
}
