//! The daemon's loop allocates nothing of its own: a counting allocator watches the
//! control thread through a lockstep run against the real `rac-plant` (needs the
//! workspace's binaries: `cargo test --workspace`), and through a real-time run whose
//! states go stale. iceoryx2 0.10 itself allocates one small reference count per sample it
//! sends (`ChunkMutSharedState`, upstream issue eclipse-iceoryx/iceoryx2#101), so the
//! count must equal the samples sent, no more. (Connection set-up allocates too; the daemon
//! does it before the loop, `Ports::connect`.) With an MCAP recording on, the loop's count
//! is the same: it only pushes fixed-size entries into the preallocated queue; the writer
//! thread (not counted) encodes them.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::daemon::config::{DaemonArgs, DaemonConfig, Timing};
use controller::daemon::control_loop::{Loop, Stop};
use controller::daemon::handshake;
use controller::daemon::stale::Staleness;
use controller::fault::Fault;
use controller::step::Controller;
use protocol::ipc::{ControllerPorts, Namespace};
use protocol::plant_to_controller::RobotDescription;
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

/// What a loop needs besides its ports: the real plant (started with `plant_args`), the
/// checked settings, the controller and the plant's description.
struct Setup {
    plant: Proc,
    cfg: DaemonConfig,
    loaded: Scenario,
    controller: Controller<7>,
}

fn setup(test: &str, plant_args: &[&str], args: DaemonArgs) -> Setup {
    let scenario = repo("configs/scenarios/paper.toml");
    let mut all = vec![
        "--scenario",
        scenario.to_str().unwrap(),
        "--prefix",
        args.prefix.as_deref().unwrap(),
    ];
    all.extend_from_slice(plant_args);
    let plant = Proc::start(&bin("rac-plant"), &all, &scratch(test), &[]);
    let cfg = DaemonConfig::resolve(&DaemonArgs { scenario, ..args }).unwrap();
    let loaded = Scenario::load(&cfg.scenario).unwrap();
    let chain = loaded.chain::<7>().unwrap();
    let controller = Controller::new(
        chain.clone(),
        controller::scenario::settings(&loaded, &chain).unwrap(),
    );
    Setup {
        plant,
        cfg,
        loaded,
        controller,
    }
}

/// The plant's description, then the ports connected, as the daemon does before its loop.
fn shake_hands(ports: &ControllerPorts) -> RobotDescription {
    let stop = AtomicBool::new(false);
    let description = handshake::wait_for_plant(ports, Duration::from_secs(10), &stop)
        .expect("the plant's description");
    ports.connect().unwrap();
    description
}

/// A 5 s lockstep run of the loop under the counting allocator, recording MCAP if
/// `record`; checks the count and, recording, that every tick reached the file.
fn allocations_of_a_run(test: &str, record: bool) {
    let args = DaemonArgs {
        prefix: Some(prefix(test)),
        timing: Some(Timing::Lockstep),
        duration: Some(5.0),
        ..DaemonArgs::default()
    };
    let mut s = setup(test, &["--lockstep", "--duration", "5"], args);
    let ports = ControllerPorts::open(&s.cfg.names, &Namespace::open(None).unwrap()).unwrap();
    let description = shake_hands(&ports);
    let file = scratch(test).join("run.mcap");
    let header = Header::new(s.loaded.chain.joint_names.clone(), Columns::Tracking);
    let (recording, writer) = match record {
        true => {
            let (r, w) = record::start(&file, header, 4096).unwrap();
            (Some(r), Some(w))
        }
        false => (None, None),
    };
    let mut control = Loop::new(
        &s.cfg,
        &ports,
        s.controller,
        s.loaded.control_period(),
        &description,
        recording,
    );

    let stop = AtomicBool::new(false);
    let (stop, allocations) = test_support::alloc::count(|| control.run(&stop));
    s.plant.wait(Duration::from_secs(30));

    assert_eq!(stop, Stop::Duration);
    let counters = control.counters();
    assert_eq!(
        (counters.ticks, counters.faults, counters.host_stalls),
        (1001, 0, 0),
        "5 s of lockstep at 200 Hz (no host stall is counted in lockstep)"
    );
    assert_eq!(
        allocations,
        control.samples_sent(),
        "allocations in {} ticks beyond one per sample sent (a plant silent for 50 ms \
         makes the loop clean up dead nodes, which allocates: did the machine stall?)",
        counters.ticks
    );
    if let Some(writer) = writer {
        drop(control.recording.take());
        let summary = writer.finish().unwrap();
        assert_eq!((summary.rows, summary.dropped), (counters.ticks, 0));
        let recorded = record::mcap::read(&file).unwrap();
        assert_eq!(recorded.rows.len() as u64, counters.ticks);
        assert!(recorded.telemetry > 0, "telemetry recorded too");
    }
}

/// The stale-state path allocates nothing either. A controller-clocked run against the
/// real-time `rac-plant`: after 1.5 s a shell stops the plant and this test process (the
/// loop's) together for 150 ms, a host stall the loop rides through (the limit is 20
/// periods, 100 ms, and the stall excuses up to 100 ms more), then, 1 s later, the plant
/// alone until the loop faults on its stale state, the plant's. The dead-node clean-up
/// that tells a dead plant from a stalled one comes after the loop
/// ([`Loop::check_plant_lost`]), not in it.
#[test]
fn the_stale_state_path_allocates_nothing() {
    let test = "daemon_alloc_stale";
    let args = DaemonArgs {
        prefix: Some(prefix(test)),
        timing: Some(Timing::Controller),
        duration: Some(20.0),
        max_state_age_periods: Some(20.0),
        ..DaemonArgs::default()
    };
    let s = setup(test, &["--command-timeout-periods", "100"], args);
    let ports = ControllerPorts::open(&s.cfg.names, &Namespace::open(None).unwrap()).unwrap();
    let description = shake_hands(&ports);
    let mut control = Loop::new(
        &s.cfg,
        &ports,
        s.controller,
        s.loaded.control_period(),
        &description,
        None,
    );
    let (plant, me) = (s.plant.id(), std::process::id());
    let script = format!(
        "sleep 1.5; kill -STOP {plant} {me}; sleep 0.15; kill -CONT {plant} {me}; \
         sleep 1; kill -STOP {plant}; sleep 2; kill -CONT {plant}"
    );
    let mut stopper = Proc::start(
        std::path::Path::new("/bin/sh"),
        &["-c", &script],
        &scratch(test),
        &[],
    );

    let stop = AtomicBool::new(false);
    let (stop, allocations) = test_support::alloc::count(|| control.run(&stop));
    let status = stopper.wait(Duration::from_secs(10));
    assert!(status.success(), "the stopper: {}", stopper.log());

    assert!(
        matches!(stop, Stop::Fault(Fault::StaleState { .. })),
        "{stop:?}"
    );
    assert!(
        matches!(control.staleness(), Some(Staleness::Plant { .. })),
        "{:?}",
        control.staleness()
    );
    let counters = control.counters();
    assert!(
        counters.host_stalls >= 1,
        "the 150 ms stop of both was counted: {counters:?}"
    );
    assert!(
        counters.ticks > 400,
        "the loop ran on after that stop: {counters:?}"
    );
    assert_eq!(
        allocations,
        control.samples_sent(),
        "allocations in {} ticks beyond one per sample sent",
        counters.ticks
    );
    // The plant was stopped, not gone: the stale state stays its fault.
    assert_eq!(control.check_plant_lost(stop.clone()), stop);
}

/// With goals arriving: a client floods the controller with `MoveTo` goals (about 10 kHz,
/// back and forth by 2 cm) through the real iceoryx2 services. The goal desk reads and
/// checks them in the loop's ticks, which apply them, and queues their statuses for the
/// status thread (not counted: it publishes them); the loop still allocates only what
/// iceoryx2 allocates per sample it sends. The flood is bounded per tick (read at most
/// `BATCH`, a burst's replaced goals refused `Superseded`), never by blocking the loop.
/// The client connects before the counted run (a new client's first request makes
/// iceoryx2 map its memory, once, in the tick that reads it).
#[test]
fn goals_arriving_add_no_allocation_to_the_loop() {
    use controller::daemon::goals::{desk, hook::GoalLoop, statuses};
    use controller::scenario as sc;
    use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest};
    use protocol::ipc::ClientPorts;
    use std::sync::Arc;
    use std::sync::atomic::Ordering;

    let test = "daemon_alloc_goals";
    let scenario = repo("configs/scenarios/paper_idle.toml");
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
    let s = Scenario::load(&scenario).unwrap();
    let chain = s.chain::<7>().unwrap();
    let controller = Controller::new(chain.clone(), sc::settings(&s, &chain).unwrap());
    let namespace = Namespace::open(None).unwrap();
    let done = Arc::new(AtomicBool::new(false));
    let status_done = Arc::new(AtomicBool::new(false));
    let (status_sender, status_thread) =
        statuses::spawn(cfg.names, namespace.clone(), None, Arc::clone(&status_done)).unwrap();
    let mut goals = GoalLoop::open(
        controller::goal::Executor::new(sc::goal_settings(&s), sc::idle(&s)),
        &controller.settings().trajectory,
        desk::Context::of_scenario(&s, &chain, cfg.names, namespace.clone(), status_sender),
        None,
    )
    .unwrap();
    // The client: its own thread (not counted), until the loop ends.
    let client_done = Arc::clone(&done);
    let names = cfg.names;
    let client_ns = namespace.clone();
    let (ready, connected) = std::sync::mpsc::channel();
    let client = std::thread::spawn(move || {
        let ports = ClientPorts::open(&names, &client_ns).unwrap();
        ready.send(()).unwrap();
        let mut sent = 0u64;
        while !client_done.load(Ordering::Acquire) {
            sent += 1;
            let mut r = GoalRequest::zeroed();
            r.sequence = sent;
            r.client_instance = 0x600d;
            r.goal_id = sent;
            r.timestamp_ns = rt::monotonic_ns();
            r.kind = GoalKind::MoveTo.into();
            r.frame = Frame::Relative.into();
            r.pose_count = 1;
            let dz = if sent.is_multiple_of(2) { 0.02 } else { -0.02 };
            r.poses[0] = GoalPose {
                position: [0.0, 0.0, dz],
                orientation: [1.0, 0.0, 0.0, 0.0],
            };
            ports.send(&r).unwrap();
            std::thread::sleep(Duration::from_micros(100));
        }
        sent
    });

    let ports = ControllerPorts::open(&cfg.names, &namespace).unwrap();
    let stop = AtomicBool::new(false);
    let description = handshake::wait_for_plant(&ports, Duration::from_secs(10), &stop)
        .expect("the plant's description");
    ports.connect().unwrap();
    // The desk connects to the client's publisher (uncounted), as it does while the
    // daemon waits for its plant.
    connected.recv().unwrap();
    goals.idle();
    let mut control = Loop::new(
        &cfg,
        &ports,
        controller,
        s.control_period(),
        &description,
        None,
    )
    .with_goals(goals);
    let (stop, allocations) = test_support::alloc::count(|| control.run(&stop));
    let samples = control.samples_sent();
    control.finish_goals(&stop);
    done.store(true, Ordering::Release);
    plant.wait(Duration::from_secs(30));
    let sent = client.join().unwrap();
    let (summary, error) = control.goal_summary().unwrap();
    assert!(error.is_none(), "{error:?}");
    status_done.store(true, Ordering::Release);
    let published = status_thread.join().unwrap().unwrap();
    assert_eq!(
        published, summary.statuses,
        "every status queued was published"
    );
    assert_eq!((summary.statuses_dropped, summary.reports_dropped), (0, 0));

    assert_eq!(stop, Stop::Duration);
    let counters = control.counters();
    let ticks = counters.ticks;
    assert_eq!(
        (ticks, counters.faults),
        (1001, 0),
        "5 s of lockstep at 200 Hz"
    );
    assert!(sent > 100, "the client sent {sent} goals");
    assert!(
        summary.accepted > 10 && summary.latency_us.count > 10,
        "goals reached the loop: {summary:?}"
    );
    assert!(
        summary.statuses > 100,
        "statuses were published: {summary:?}"
    );
    assert_eq!(
        allocations, samples,
        "allocations in {ticks} ticks with goals arriving ({summary:?}) beyond one per \
         sample sent"
    );
}
