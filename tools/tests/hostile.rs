//! Hostile input against the real binaries: a rogue publisher on the controller's topic, a
//! plant that lies about its clock or its state, files that are not what they claim, a
//! namespace another user prepared. Each attack must end in a refusal or a fault with the
//! documented exit status (`protocol/RUNTIME.md`, "Exit statuses"), the arm in its safe
//! state and nothing applied from the intruder. One test at a time, as in `e2e.rs`.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use protocol::controller_to_plant::Mode;
use protocol::ipc::{MonitorPorts, Namespace};
use protocol::plant_to_controller::{FaultFlags, JointState, StatusFlags};
use protocol::service::ServiceNames;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use test_support::fake::{FakePlant, paper_description};
use test_support::{Proc, bin, paper, paper_controller, paper_plant, prefix, repo, scratch};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn summary(c: &mut Proc) -> serde_json::Value {
    let out = c.stdout();
    let line = out.lines().rev().find(|l| l.starts_with('{'));
    serde_json::from_str(line.unwrap_or_else(|| panic!("no summary in {out:?}"))).unwrap()
}

/// Waits for the plant's services and then for a state satisfying `pred`.
fn watch_until(p: &str, timeout: Duration, pred: impl Fn(&JointState) -> bool) -> JointState {
    let ns = Namespace::open(None).unwrap();
    let mut ports = MonitorPorts::new(&ServiceNames::new(p).unwrap(), &ns).unwrap();
    let end = Instant::now() + timeout;
    while ports.watch_states().is_err() {
        assert!(Instant::now() < end, "the plant's services never appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    loop {
        while let Some(s) = ports.state().unwrap() {
            if pred(&s) {
                return s;
            }
        }
        assert!(Instant::now() < end, "no such state within {timeout:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A rogue on its own publisher (a bare iceoryx2 one: no other port of the controller's
/// role), answering every state with torque `shoulder` on joint 0 (0 elsewhere), `REQUEST_LEAVE_SAFE_STATE`,
/// fresh sequences and the session token it reads from the states (or `forged`), until
/// `done`. Starts sending once `armed` holds for a state. The number of commands sent.
fn rogue(
    test: &'static str,
    shoulder: f64,
    forged: Option<u64>,
    armed: fn(&JointState) -> bool,
    done: &'static AtomicBool,
) -> std::thread::JoinHandle<u64> {
    use iceoryx2::prelude::*;
    use protocol::controller_to_plant::{CommandFlags, TorqueCommand};
    use protocol::service::Topic;
    std::thread::spawn(move || {
        let p = prefix(test);
        let ns = Namespace::open(None).unwrap();
        let mut states = MonitorPorts::new(&ServiceNames::new(&p).unwrap(), &ns).unwrap();
        while states.watch_states().is_err() {
            std::thread::sleep(Duration::from_millis(20));
        }
        let node = NodeBuilder::new()
            .config(ns.config())
            .create::<ipc::Service>()
            .unwrap();
        let qos = Topic::TorqueCommand.qos();
        let service = node
            .service_builder(&ServiceName::new(&format!("{p}/torque_command")).unwrap())
            .publish_subscribe::<TorqueCommand>()
            .history_size(qos.history_size)
            .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
            .enable_safe_overflow(qos.enable_safe_overflow)
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .open_or_create()
            .unwrap();
        let publisher = service.publisher_builder().create().unwrap();
        let (mut sequence, mut go) = (0, false);
        while !done.load(Ordering::Relaxed) {
            let Some(s) = states.state().unwrap() else {
                std::thread::sleep(Duration::from_millis(1));
                continue;
            };
            go |= armed(&s);
            if !go {
                continue;
            }
            sequence += 1;
            let mut c = TorqueCommand::zeroed();
            (c.sequence, c.state_sequence) = (sequence, s.sequence);
            c.timestamp_ns = rt::monotonic_ns();
            c.controller_instance = 0xbad;
            c.session = forged.unwrap_or(if s.session != 0 {
                s.session
            } else {
                s.session_offer
            });
            c.joint_count = 7;
            c.tau[0] = shoulder;
            c.set_mode(Mode::Torque);
            c.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
            publisher.send_copy(c).unwrap();
            std::thread::sleep(Duration::from_millis(2));
        }
        sequence
    })
}

/// Finding 1 (a stray publisher drove the arm while the controller reported success): the
/// plant obeys only the session's publisher, so the rogue's torques — even with the
/// session token copied from the states — are ignored and counted, and the run tracks.
#[test]
fn a_stray_publisher_moves_nothing_and_is_counted() {
    let _one = one_at_a_time();
    static DONE: AtomicBool = AtomicBool::new(false);
    let (p, dir) = (prefix("stray"), scratch("stray"));
    let pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &["--duration", "3", "--summary-json"]);
    let intruder = rogue("stray", 80.0, None, |s| s.session != 0, &DONE);
    let status = c.wait(Duration::from_secs(30));
    DONE.store(true, Ordering::Relaxed);
    let sent = intruder.join().unwrap();
    assert!(status.success(), "controller:\n{}", c.log());
    let s = summary(&mut c);
    assert_eq!(s["faults"], 0, "{s}");
    let t = &s["tracking"];
    assert!(t["final_pos_err_m"].as_f64().unwrap() < 5e-3, "{s}");
    assert!(sent > 100, "the rogue sent {sent} commands");
    let last = watch_until(&p, Duration::from_secs(5), |_| true);
    assert!(
        last.foreign_commands >= sent / 2,
        "{} of {sent} counted",
        last.foreign_commands
    );
    assert!(
        pl.log()
            .contains("ignoring commands that are not the session's")
    );
}

/// Finding 1, the other order: a rogue that claims the plant first is not the run's
/// controller, and the real controller says so (exit 5) instead of reporting success.
#[test]
fn a_rogue_that_claims_the_plant_first_makes_the_controller_fault() {
    let _one = one_at_a_time();
    static DONE: AtomicBool = AtomicBool::new(false);
    let (p, dir) = (prefix("claimed"), scratch("claimed"));
    let _pl = paper_plant(&p, &dir, &[]);
    // No torque: the arm sags under gravity, but stays a plausible arm for the 1 s the
    // controller gives the plant to take it over.
    let intruder = rogue("claimed", 0.0, None, |_| true, &DONE);
    watch_until(&p, Duration::from_secs(10), |s| s.session != 0);
    let mut c = paper_controller(&p, &dir, &["--duration", "3"]);
    let status = c.wait(Duration::from_secs(30));
    DONE.store(true, Ordering::Relaxed);
    intruder.join().unwrap();
    assert_eq!(status.code(), Some(5), "controller:\n{}", c.log());
    assert!(c.log().contains("obeys another controller"), "{}", c.log());
}

/// Issue 22, the claim race: a rogue holds the idle plant while the controller starts,
/// then hands the plant back (Hold, so the plant offers a new token) and claims that offer
/// at once from a second publisher, racing the controller's claim of the same offer. The
/// plant admits exactly one claim, and echoes its publisher as the session's holder: a
/// controller that lost never goes active and faults (exit 5, `ClaimLost`); one that won
/// drives the arm and tracks. It never exits 0 while the rogue drives the arm (before the
/// fix: 10 of 11 tries).
#[test]
fn of_two_claims_of_one_offer_the_loser_knows_it_lost() {
    use iceoryx2::prelude::*;
    use protocol::controller_to_plant::{CommandFlags, TorqueCommand};
    use protocol::service::Topic;
    let _one = one_at_a_time();
    let (mut won, mut lost) = (0, 0);
    for attempt in 0..4 {
        let test = format!("race{attempt}");
        let (p, dir) = (prefix(&test), scratch(&test));
        let _pl = paper_plant(&p, &dir, &[]);
        let ns = Namespace::open(None).unwrap();
        let mut states = MonitorPorts::new(&ServiceNames::new(&p).unwrap(), &ns).unwrap();
        while states.watch_states().is_err() {
            std::thread::sleep(Duration::from_millis(20));
        }
        let node = NodeBuilder::new()
            .config(ns.config())
            .create::<ipc::Service>()
            .unwrap();
        let qos = Topic::TorqueCommand.qos();
        let service = node
            .service_builder(&ServiceName::new(&format!("{p}/torque_command")).unwrap())
            .publish_subscribe::<TorqueCommand>()
            .history_size(qos.history_size)
            .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
            .enable_safe_overflow(qos.enable_safe_overflow)
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .open_or_create()
            .unwrap();
        let (first, second) = (
            service.publisher_builder().create().unwrap(),
            service.publisher_builder().create().unwrap(),
        );
        let mut sequence = 0;
        let mut command = |s: &JointState, mode: Mode| {
            sequence += 1;
            let mut c = TorqueCommand::zeroed();
            (c.sequence, c.state_sequence) = (sequence, s.sequence);
            c.timestamp_ns = rt::monotonic_ns();
            c.controller_instance = 0xbad;
            c.session = if s.session != 0 {
                s.session
            } else {
                s.session_offer
            };
            c.joint_count = 7;
            c.set_mode(mode);
            c.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
            c
        };
        // The rogue holds the idle plant (gravity torques are not needed for the 0.3 s).
        let held = loop {
            let Some(s) = states.state().unwrap() else {
                std::thread::sleep(Duration::from_millis(1));
                continue;
            };
            if s.session != 0 {
                break s;
            }
            first.send_copy(command(&s, Mode::Torque)).unwrap();
        };
        let mut c = paper_controller(&p, &dir, &["--duration", "2", "--summary-json"]);
        let end = Instant::now() + Duration::from_millis(300);
        while Instant::now() < end {
            if let Some(s) = states.state().unwrap() {
                first.send_copy(command(&s, Mode::Torque)).unwrap();
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        // Hand it back, and claim the next offer from the second publisher at once.
        first.send_copy(command(&held, Mode::Hold)).unwrap();
        let rogues = [first.id().value(), second.id().value()];
        let (mut sessions, mut rogue_held) = (0u64, 0u64);
        let run_end = Instant::now() + Duration::from_secs(4);
        while Instant::now() < run_end {
            match states.state().unwrap() {
                Some(s) if s.session_offer != 0 || s.session != 0 => {
                    // A session after the handed-back one (its states may still come).
                    if s.session != 0 && s.session != held.session {
                        sessions += 1;
                        rogue_held += u64::from(rogues.contains(&s.session_holder()));
                    }
                    second.send_copy(command(&s, Mode::Torque)).unwrap();
                }
                _ => std::thread::sleep(Duration::from_micros(200)),
            }
        }
        let status = c.wait(Duration::from_secs(30));
        let log = c.log();
        if status.success() {
            // The plant obeyed the controller: no state of a session named a rogue's
            // publisher as its holder. (Not the tracking error: the rogue's 0.3 s of zero
            // torque let the arm fall, and 2 s may not recover that under load.)
            let s = summary(&mut c);
            assert!(sessions > 0, "attempt {attempt}: no session seen\n{log}");
            assert_eq!(
                rogue_held, 0,
                "attempt {attempt}: exit 0 but {rogue_held} of {sessions} session states named a rogue as the holder: {s}\n{log}"
            );
            won += 1;
        } else {
            assert_eq!(status.code(), Some(5), "attempt {attempt}:\n{log}");
            assert!(
                log.contains("claimed the plant's offer at the same time")
                    || log.contains("obeys another controller"),
                "attempt {attempt}:\n{log}"
            );
            lost += 1;
        }
    }
    eprintln!("the controller won {won} and lost {lost} of 4 races");
}

/// Finding 1, orphan take-over: after a kill -9 of the controller the watchdog ends the
/// session; a rogue repeating the dead session's token from another publisher cannot
/// leave the safe state, and a new controller then claims the plant and runs.
#[test]
fn after_the_controller_dies_stale_commands_never_leave_the_safe_state() {
    let _one = one_at_a_time();
    static DONE: AtomicBool = AtomicBool::new(false);
    let (p, dir) = (prefix("orphan"), scratch("orphan"));
    let _pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &[]);
    let active = watch_until(&p, Duration::from_secs(10), |s| s.session != 0);
    c.kill9();
    let safe = watch_until(&p, Duration::from_secs(5), |s| {
        s.status.contains(StatusFlags::SAFE_STATE)
    });
    assert!(safe.faults.contains(FaultFlags::COMMAND_TIMEOUT));
    assert_eq!(safe.session, 0);
    let intruder = rogue("orphan", 80.0, Some(active.session), |_| true, &DONE);
    std::thread::sleep(Duration::from_secs(1));
    let after = watch_until(&p, Duration::from_secs(5), |s| s.foreign_commands > 50);
    assert!(after.status.contains(StatusFlags::SAFE_STATE), "{after:?}");
    assert_eq!(after.session, 0);
    DONE.store(true, Ordering::Relaxed);
    intruder.join().unwrap();

    let mut c = paper_controller(&p, &dir, &["--duration", "2"]);
    assert!(
        c.wait(Duration::from_secs(30)).success(),
        "restart:\n{}",
        c.log()
    );
}

/// Finding 1, squatting: a service made beforehand with settings other than the
/// protocol's is refused by the plant, naming it.
#[test]
fn a_service_made_beforehand_with_other_settings_is_refused() {
    use iceoryx2::prelude::*;
    let _one = one_at_a_time();
    let (p, dir) = (prefix("squat"), scratch("squat"));
    let ns = Namespace::open(None).unwrap();
    let node = NodeBuilder::new()
        .config(ns.config())
        .create::<ipc::Service>()
        .unwrap();
    let name = format!("{p}/torque_command");
    let _squat = node
        .service_builder(&ServiceName::new(&name).unwrap())
        .publish_subscribe::<protocol::controller_to_plant::TorqueCommand>()
        // More slots than the protocol's: iceoryx2 lets the plant open it (it asks for
        // fewer), the plant's own check refuses it.
        .max_publishers(16)
        .max_subscribers(16)
        .history_size(0)
        .subscriber_max_buffer_size(1)
        .enable_safe_overflow(true)
        .create()
        .unwrap();
    let mut pl = paper_plant(&p, &dir, &[]);
    assert_eq!(
        pl.wait(Duration::from_secs(20)).code(),
        Some(1),
        "{}",
        pl.log()
    );
    let log = pl.log();
    assert!(
        log.contains(&name) && log.contains("other settings"),
        "{log}"
    );
}

/// A fake plant that behaves until tick `from`, then sends what `lie` makes of each state,
/// at 200 Hz, until the controller exits; the controller's exit status, log and the
/// commands it sent.
fn lying_plant(
    test: &str,
    from: u64,
    lie: impl Fn(&mut JointState),
) -> (Option<i32>, String, Vec<Mode>) {
    lying_plant_reading_every(test, from, lie, 1)
}

/// [`lying_plant`], reading the commands only every `every`-th state (and once more after
/// the controller exited); above 1, its command subscriber connects to the controller's
/// publisher only when it reads.
fn lying_plant_reading_every(
    test: &str,
    from: u64,
    lie: impl Fn(&mut JointState),
    every: u64,
) -> (Option<i32>, String, Vec<Mode>) {
    let dir = scratch(test);
    let s = scenario::Scenario::load(&paper()).unwrap();
    let mut fake = FakePlant::new(test, &paper_description());
    fake.state.q[..7].copy_from_slice(&s.initial.q);
    fake.state.status = StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD | StatusFlags::SIMULATED;
    fake.connect_on_send = every == 1;
    let mut c = paper_controller(&prefix(test), &dir, &["--duration", "5"]);
    let (mut modes, mut k) = (Vec::new(), 0);
    let end = Instant::now() + Duration::from_secs(20);
    while c.try_wait().is_none() && Instant::now() < end {
        if k % every == 0 {
            modes.extend(fake.follow_claims().iter().filter_map(|c| c.mode().ok()));
        }
        k += 1;
        if k >= from {
            fake.send(&lie);
        } else {
            fake.send(|_| {});
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = c.wait(Duration::from_secs(10));
    modes.extend(fake.commands().iter().filter_map(|c| c.mode().ok()));
    (status.code(), c.log(), modes)
}

fn assert_fault(test: &str, from: u64, lie: impl Fn(&mut JointState), message: &str) {
    assert_stop(test, from, lie, message, 5);
}

/// The controller, given states `lie` makes from tick `from` on, exits with `status`
/// saying `message`, its last command a safe stop, well before its `--duration`.
fn assert_stop(test: &str, from: u64, lie: impl Fn(&mut JointState), message: &str, status: i32) {
    let _one = one_at_a_time();
    let started = Instant::now();
    let (code, log, modes) = lying_plant(test, from, lie);
    assert_eq!(code, Some(status), "{log}");
    assert!(log.contains(message), "expected {message:?} in:\n{log}");
    assert_eq!(
        modes.last(),
        Some(&Mode::SafeStop),
        "the last command is a safe stop"
    );
    assert!(
        started.elapsed() < Duration::from_secs(15),
        "took {:?}",
        started.elapsed()
    );
}

/// RUNTIME.md, section 5, take-over rule: a plant that never opens the controller's
/// session (it keeps offering, stays in its safe state, ignores every claim) fails the run,
/// even one whose `--duration` ends before the take-over time: exit status 5, never 0.
#[test]
fn a_plant_that_never_obeys_fails_even_a_short_run() {
    let _one = one_at_a_time();
    let test = "never_obeys";
    let dir = scratch(test);
    let s = scenario::Scenario::load(&paper()).unwrap();
    let mut fake = FakePlant::new(test, &paper_description());
    fake.state.q[..7].copy_from_slice(&s.initial.q);
    fake.state.status = StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD | StatusFlags::SIMULATED;
    let mut c = paper_controller(&prefix(test), &dir, &["--duration", "0.5"]);
    let mut claims = 0;
    let end = Instant::now() + Duration::from_secs(20);
    while c.try_wait().is_none() && Instant::now() < end {
        // Read the claims and grant none of them.
        claims += fake
            .commands()
            .iter()
            .filter(|c| c.requests_leave_safe_state())
            .count();
        fake.send(|_| {});
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = c.wait(Duration::from_secs(10));
    let log = c.log();
    assert!(claims > 0, "the controller claimed the plant: {log}");
    assert_eq!(status.code(), Some(5), "{log}");
    assert!(log.contains("the plant refuses our commands"), "{log}");
}

/// RUNTIME.md, section 7: states of another plant instance mean the plant restarted
/// (exit status 4); states with another joint count break the handshake (3).
#[test]
fn another_instance_or_joint_count_ends_the_run_with_its_status() {
    assert_stop(
        "instance",
        100,
        |s| s.plant_instance = 0x0dd,
        "plant restarted",
        4,
    );
    assert_stop(
        "joint_count",
        100,
        |s| s.joint_count = 6,
        "plant mismatch",
        3,
    );
}

/// RUNTIME.md, section 7: the final command reaches a plant that reads commands (and so
/// connects to a new controller's publisher) only every 40 ms, even from a controller that
/// faults on its first state: iceoryx2 drops the samples of a publisher gone before the
/// subscriber connected, so the controller waits (up to 100 ms) for a sign of receipt.
/// Without that wait this plant saw no command in 8 runs of 8.
#[test]
fn a_plant_reading_seldom_still_gets_the_safe_stop_of_a_controller_faulting_at_once() {
    let _one = one_at_a_time();
    let (code, log, modes) =
        lying_plant_reading_every("slow_reader", 1, |s| s.timestamp_ns += 3_600_000_000_000, 8);
    assert_eq!(code, Some(5), "{log}");
    assert_eq!(modes.last(), Some(&Mode::SafeStop), "{log}");
}

/// Finding 3: a state stamped an hour ahead used to block the controller (no command,
/// no reaction to SIGINT); now it is a fault at once.
#[test]
fn a_state_from_the_future_is_a_fault() {
    assert_fault(
        "future_first",
        1,
        |s| s.timestamp_ns += 3_600_000_000_000,
        "in the future",
    );
    assert_fault(
        "future_later",
        100,
        |s| s.timestamp_ns += 3_600_000_000_000,
        "in the future",
    );
}

/// Finding 3: `u64::MAX` used to wrap the deadline arithmetic (358 222 "overruns", exit 0).
#[test]
fn a_timestamp_of_u64_max_is_a_fault_not_a_wrap() {
    assert_fault(
        "u64_max",
        50,
        |s| s.timestamp_ns = u64::MAX,
        "in the future",
    );
}

/// Finding 3: a plant that freezes (same sample over and over, newest sequence repeated)
/// or whose sequence goes back is a fault, not a run controlled blind.
#[test]
fn a_frozen_or_rewound_sequence_is_a_fault() {
    assert_fault("frozen", 100, |s| s.sequence = 100, "joint state sequence");
    assert_fault("rewound", 100, |s| s.sequence -= 50, "joint state sequence");
}

/// Finding 3: q = 1e300 is no reading of an arm. Issue 23: the fault names the joint as a
/// person counts and the URDF names it, with the value (index 2 is the third joint,
/// `right_e0`; the message used to say "joint 2").
#[test]
fn an_implausible_state_is_a_fault() {
    assert_fault(
        "implausible",
        100,
        |s| s.q[2] = 1e300,
        "control fault: joint 3 (right_e0): measured state implausible (q = 1e300",
    );
    assert_fault(
        "non_finite",
        100,
        |s| s.qd[4] = f64::NAN,
        "control fault: joint 5 (right_w0): measured position or velocity is not finite (q = ",
    );
}

/// A plant that goes silent after honest states: the controller faults on stale states
/// (or finds the plant lost), never controls blind.
#[test]
fn a_silent_plant_is_noticed() {
    let _one = one_at_a_time();
    let test = "silent";
    let dir = scratch(test);
    let s = scenario::Scenario::load(&paper()).unwrap();
    let mut fake = FakePlant::new(test, &paper_description());
    fake.state.q[..7].copy_from_slice(&s.initial.q);
    let mut c = paper_controller(&prefix(test), &dir, &["--duration", "10"]);
    for _ in 0..200 {
        fake.follow_claims();
        fake.send(|_| {});
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = c.wait(Duration::from_secs(10));
    let code = status.code();
    assert!(matches!(code, Some(4 | 5)), "exit {code:?}:\n{}", c.log());
    let modes: Vec<Mode> = fake
        .commands()
        .iter()
        .filter_map(|c| c.mode().ok())
        .collect();
    assert_eq!(modes.last(), Some(&Mode::SafeStop));
}

/// A copy of the paper scenario with the URDF path made absolute and `edit` applied.
fn scenario(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(paper()).unwrap();
    let urdf = repo("configs/robots/baxter/baxter.urdf");
    let text = text.replace("../robots/baxter/baxter.urdf", urdf.to_str().unwrap());
    let path = dir.join(name);
    std::fs::write(&path, edit(text)).unwrap();
    path
}

/// Finding 4: a URDF with a kinematic loop hung every loader (memory growing by about
/// 30 MB/s); now each binary refuses it at once with exit status 2, naming the joint.
#[test]
fn a_cyclic_urdf_is_refused_by_every_binary() {
    let dir = scratch("cyclic");
    let urdf = dir.join("cyclic.urdf");
    let baxter = std::fs::read_to_string(repo("configs/robots/baxter/baxter.urdf")).unwrap();
    // A second root, `loop_a`/`loop_b`, whose two joints close a loop.
    let inertial = r#"<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;
    let cycle = format!(
        r#"<link name="loop_a">{inertial}</link><link name="loop_b">{inertial}</link>
        <joint name="loop_ab" type="fixed"><parent link="loop_a"/><child link="loop_b"/></joint>
        <joint name="loop_ba" type="fixed"><parent link="loop_b"/><child link="loop_a"/></joint>
        </robot>"#
    );
    std::fs::write(&urdf, baxter.replacen("</robot>", &cycle, 1)).unwrap();
    let path = scenario(&dir, "cyclic.toml", |t| {
        t.replace(
            repo("configs/robots/baxter/baxter.urdf").to_str().unwrap(),
            urdf.to_str().unwrap(),
        )
    });
    let path = path.to_str().unwrap();
    let states = repo("configs/examples/baxter_q0_states.json");
    for (program, args) in [
        ("rac-controller", vec!["--scenario", path, "--check-config"]),
        ("rac-plant", vec!["--scenario", path, "--check-config"]),
        (
            "rac",
            vec![
                "model",
                "--urdf",
                urdf.to_str().unwrap(),
                "--base",
                "base",
                "--tip",
                "right_hand",
                "--states",
                states.to_str().unwrap(),
            ],
        ),
    ] {
        let mut proc = Proc::start(&bin(program), &args, &dir, &[]);
        let status = proc.wait(Duration::from_secs(20));
        assert_eq!(status.code(), Some(2), "{program}: {}", proc.log());
        assert!(
            proc.log().contains("closes a kinematic loop"),
            "{program}: {}",
            proc.log()
        );
    }
}

/// Finding 5: values that passed `--check-config` but no process could run are refused by
/// both daemons alike, naming the key (since issue 22 the plant too refuses the keys only
/// the controller reads).
#[test]
fn nonsense_values_are_refused_by_both_daemons() {
    let dir = scratch("nonsense");
    for (name, from, to, key) in [
        (
            "rate_tiny",
            "rate_hz = 200.0",
            "rate_hz = 0.001",
            "control.rate_hz",
        ),
        (
            "rate_huge",
            "rate_hz = 200.0",
            "rate_hz = 100000.0",
            "control.rate_hz",
        ),
        ("q0", "q = [", "q = [100.0, ", "initial.q"),
        (
            "duration",
            "duration = 20.0",
            "duration = 1e-300",
            "trajectory.duration",
        ),
        ("gain", "kp = 190.0", "kp = 1e7", "control.kp"),
    ] {
        let path = scenario(&dir, &format!("{name}.toml"), |t| {
            let edited = t.replacen(from, to, 1);
            assert_ne!(edited, t, "{name}: the edit applies");
            if name == "q0" {
                // One value too many now: drop the first joint's own.
                let dropped = edited.replacen("[100.0, -0.3321068405771921, ", "[100.0, ", 1);
                assert_ne!(
                    dropped, edited,
                    "{name}: the paper's q0 as this test knows it"
                );
                dropped
            } else {
                edited
            }
        });
        for program in ["rac-controller", "rac-plant"] {
            let out = std::process::Command::new(bin(program))
                .args(["--scenario", path.to_str().unwrap(), "--check-config"])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            // Every binary checks the whole file (issue 22), the controller's sections too.
            assert_eq!(out.status.code(), Some(2), "{name}, {program}: {err}");
            assert!(err.contains(key), "{name}, {program}: {err}");
        }
    }
}

/// Finding 6: a record file that cannot be written fails the run — at once when it cannot
/// be opened (nothing was sent: the plant never left its safe state), and with a non-zero
/// exit after a hold when the disk fills mid-run (here `/dev/full`), reported when it
/// happens.
#[test]
fn an_unwritable_record_fails_the_run() {
    let _one = one_at_a_time();
    let (p, dir) = (prefix("record"), scratch("record"));
    let _pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &["--record", "/nonexistent/folder/run.csv"]);
    assert_eq!(
        c.wait(Duration::from_secs(20)).code(),
        Some(1),
        "{}",
        c.log()
    );
    assert!(
        c.log().contains("/nonexistent/folder/run.csv"),
        "{}",
        c.log()
    );
    let s = watch_until(&p, Duration::from_secs(5), |_| true);
    assert!(
        s.status.contains(StatusFlags::SAFE_STATE) && s.session == 0,
        "{s:?}"
    );

    let mut c = paper_controller(&p, &dir, &["--duration", "2", "--record", "/dev/full"]);
    let status = c.wait(Duration::from_secs(30));
    let log = c.log();
    assert_eq!(status.code(), Some(1), "{log}");
    let failed_at = log.find("recording failed").expect("reported");
    let ended_at = log
        .find("duration reached")
        .expect("the run went on and held");
    assert!(failed_at < ended_at, "reported during the run:\n{log}");
    watch_until(&p, Duration::from_secs(5), |s| {
        s.status.contains(StatusFlags::HOLDING)
    });
}

/// Finding 2: the working directory's `config/iceoryx2.toml` is not read: a plant and a
/// controller started in different folders, one with such a file, still meet.
#[test]
fn a_config_file_in_the_working_directory_is_ignored() {
    let _one = one_at_a_time();
    let (p, dir) = (prefix("cwd"), scratch("cwd"));
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(elsewhere.join("config")).unwrap();
    std::fs::write(
        elsewhere.join("config/iceoryx2.toml"),
        "[global]\nroot-path = \"/tmp/rac-cwd-trap/\"\nprefix = \"trap_\"\n",
    )
    .unwrap();
    let scenario = paper();
    let mut command = std::process::Command::new(bin("rac-plant"));
    command
        .args(["--scenario", scenario.to_str().unwrap(), "--prefix", &p])
        .current_dir(&elsewhere);
    let _pl = Proc::spawn(command, &dir);
    let mut c = paper_controller(&p, &dir, &["--duration", "1"]);
    assert!(c.wait(Duration::from_secs(30)).success(), "{}", c.log());
    assert!(!Path::new("/tmp/rac-cwd-trap").exists());
}

/// Finding 2: another user. A user made by the test creates the root's namespace folder
/// first (as one could in a shared temporary folder after a reboot): the plant refuses it
/// (exit 2, naming the owner). And that user cannot point a controller at root's
/// namespace: refused, since it is not theirs.
/// Another local user, made for a test (`useradd`) and removed after it; commands run as
/// that user with `runuser`.
struct Intruder {
    name: String,
}

impl Intruder {
    /// A new user for `test`, or `None` (with a note) when the tests do not run as root
    /// with `useradd` (CI does).
    fn new(test: &str) -> Option<Self> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 || !Path::new("/usr/sbin/useradd").exists() {
            assert!(
                !test_support::on_ci(),
                "CI runs {test} as root with useradd"
            );
            eprintln!("{test}: skipped, needs root and useradd");
            return None;
        }
        let mut next = USERS
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        *next += 1;
        let name = format!("racx{}n{}", std::process::id() % 100_000, *next);
        let made = std::process::Command::new("useradd")
            .args(["--no-create-home", "--shell", "/usr/sbin/nologin", &name])
            .status()
            .unwrap();
        assert!(made.success(), "useradd {name} ({test})");
        Some(Self { name })
    }

    /// Runs `args` as this user.
    fn run(&self, args: &[&str]) -> std::process::Output {
        std::process::Command::new("runuser")
            .args(["-u", &self.name, "--"])
            .args(args)
            .output()
            .unwrap()
    }

    /// This user's uid.
    fn uid(&self) -> u32 {
        let out = self.run(&["id", "-u"]);
        String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
    }
}

/// The users made so far by this run (one name each); held around `useradd` and `userdel`,
/// which lock `/etc/passwd` and fail rather than wait when another holds the lock.
static USERS: std::sync::Mutex<u32> = std::sync::Mutex::new(0);

impl Drop for Intruder {
    fn drop(&mut self) {
        let _users = USERS
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let _ = std::process::Command::new("userdel")
            .arg(&self.name)
            .status();
    }
}

#[test]
fn another_users_namespace_is_refused_both_ways() {
    let Some(intruder) = Intruder::new("another_users_namespace_is_refused_both_ways") else {
        return;
    };
    let _one = one_at_a_time();
    let user = intruder.name.clone();
    let (p, dir) = (prefix("other_user"), scratch("other_user"));
    let runtime = dir.join("runtime");
    std::fs::create_dir_all(&runtime).unwrap();
    let as_user = |args: &[&str]| intruder.run(args);
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o1777)).unwrap();
    let squatted = runtime.join("rac");
    assert!(
        as_user(&["mkdir", "-m", "0755", squatted.to_str().unwrap()])
            .status
            .success()
    );

    let scenario = paper();
    let mut pl = Proc::start(
        &bin("rac-plant"),
        &["--scenario", scenario.to_str().unwrap(), "--prefix", &p],
        &dir,
        &[("XDG_RUNTIME_DIR", runtime.to_str().unwrap())],
    );
    assert_eq!(
        pl.wait(Duration::from_secs(20)).code(),
        Some(2),
        "{}",
        pl.log()
    );
    assert!(pl.log().contains("owned by"), "{}", pl.log());

    // Root's own namespace, and the other user's controller pointed at it.
    let ours = dir.join("ns");
    let _pl = paper_plant(&p, &dir, &["--ipc-root", ours.to_str().unwrap()]);
    watch_until_root(&p, &ours);
    let binary = std::env::temp_dir().join(format!("rac-controller-{user}"));
    std::fs::copy(bin("rac-controller"), &binary).unwrap();
    let scenario_copy = readable_scenario(&dir);
    for f in [&binary, &scenario_copy] {
        std::fs::set_permissions(f, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let out = as_user(&[
        binary.to_str().unwrap(),
        "--scenario",
        scenario_copy.to_str().unwrap(),
        "--prefix",
        &p,
        "--ipc-root",
        ours.to_str().unwrap(),
    ]);
    let _ = std::fs::remove_file(&binary);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("owned by") || err.contains("Permission denied"),
        "{err}"
    );
}

/// The paper scenario and its URDF copied where another user can read them.
fn readable_scenario(dir: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let urdf = dir.join("baxter.urdf");
    std::fs::copy(repo("configs/robots/baxter/baxter.urdf"), &urdf).unwrap();
    std::fs::set_permissions(&urdf, std::fs::Permissions::from_mode(0o644)).unwrap();
    scenario(dir, "readable.toml", |t| {
        t.replace(
            repo("configs/robots/baxter/baxter.urdf").to_str().unwrap(),
            urdf.to_str().unwrap(),
        )
    })
}

/// Waits for the plant's states in the namespace at `root`.
fn watch_until_root(p: &str, root: &Path) {
    let ns = Namespace::open(Some(root)).unwrap();
    let mut ports = MonitorPorts::new(&ServiceNames::new(p).unwrap(), &ns).unwrap();
    let end = Instant::now() + Duration::from_secs(10);
    while ports.watch_states().is_err() {
        assert!(
            Instant::now() < end,
            "the plant never came up in {}",
            root.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Finding 7: the subscriber limits are the documented ones — the controller and seven
/// observers on `joint_state` — and the one too many is told what to do.
#[test]
fn the_joint_state_subscriber_limit_is_the_documented_one() {
    let _one = one_at_a_time();
    let (p, dir) = (prefix("subscribers"), scratch("subscribers"));
    let _pl = paper_plant(&p, &dir, &[]);
    watch_until(&p, Duration::from_secs(10), |_| true);
    let ns = Namespace::open(None).unwrap();
    let names = ServiceNames::new(&p).unwrap();
    let limit = protocol::service::Topic::JointState.qos().max_subscribers;
    let mut watchers: Vec<MonitorPorts> = (1..limit)
        .map(|_| {
            let mut m = MonitorPorts::new(&names, &ns).unwrap();
            m.watch_states().unwrap();
            m
        })
        .collect();
    let mut c = paper_controller(&p, &dir, &["--duration", "1"]);
    c.wait_log("plant accepted", Duration::from_secs(20));
    let mut one_more = MonitorPorts::new(&names, &ns).unwrap();
    let err = one_more.watch_states().unwrap_err().to_string();
    assert!(err.contains("every subscriber slot is taken"), "{err}");
    assert!(c.wait(Duration::from_secs(30)).success(), "{}", c.log());
    watchers.clear();
}

/// Finding 6: `--duration 1e6 --record F` used to allocate the whole run's rows up front
/// (49.6 GB, abort before any command); the record is streamed now, so the daemon starts,
/// controls and stops with a few MB.
#[test]
fn a_long_recorded_run_starts_with_bounded_memory() {
    let _one = one_at_a_time();
    let (p, dir) = (prefix("long_record"), scratch("long_record"));
    let record = dir.join("long.csv");
    let _pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(
        &p,
        &dir,
        &[
            "--duration",
            "1000000",
            "--record",
            record.to_str().unwrap(),
        ],
    );
    c.wait_log("plant accepted", Duration::from_secs(20));
    std::thread::sleep(Duration::from_secs(1));
    let status = std::fs::read_to_string(format!("/proc/{}/status", c.id())).unwrap();
    let rss_kb: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .expect("VmRSS");
    assert!(rss_kb < 200_000, "resident {rss_kb} kB");
    assert!(c.terminate().success(), "{}", c.log());
    let rows = std::fs::read_to_string(&record).unwrap().lines().count();
    assert!(rows > 100, "{rows} lines recorded");
}

/// Finding 5: at a slow control rate (1 Hz, the slowest accepted) a stop request still
/// ends the daemon at once, not after the period.
#[test]
fn a_slow_control_rate_still_stops_at_once() {
    let _one = one_at_a_time();
    let (p, dir) = (prefix("slow_rate"), scratch("slow_rate"));
    let slow = scenario(&dir, "slow.toml", |t| {
        t.replacen("rate_hz = 200.0", "rate_hz = 1.0", 1)
    });
    let slow = slow.to_str().unwrap();
    let _pl = Proc::start(
        &bin("rac-plant"),
        &["--scenario", slow, "--prefix", &p],
        &dir,
        &[],
    );
    let mut c = Proc::start(
        &bin("rac-controller"),
        &[
            "--scenario",
            slow,
            "--prefix",
            &p,
            "--max-state-age-periods",
            "2",
        ],
        &dir,
        &[],
    );
    c.wait_log("plant accepted", Duration::from_secs(20));
    // Just after the second tick: a sleep to the next deadline would take 0.9 s more.
    std::thread::sleep(Duration::from_millis(1100));
    let asked = Instant::now();
    c.signal(libc::SIGTERM);
    let status = c.wait(Duration::from_secs(10));
    let took = asked.elapsed();
    assert!(status.success(), "{}", c.log());
    assert!(took < Duration::from_millis(600), "stopped after {took:?}");
}

/// The namespace root's canonical path's FNV-1a: the iceoryx2 prefix before issue 22, which
/// anyone could compute (`rac` + these 16 hex digits + `_`).
fn old_prefix(root: &Path) -> String {
    let canonical = std::fs::canonicalize(root).unwrap();
    format!(
        "rac{:016x}_",
        protocol::hash::fnv1a_64(canonical.to_str().unwrap().as_bytes())
    )
}

/// iceoryx2 0.10's node-id counter in /dev/shm under `prefix`.
fn node_counter(prefix: &str) -> PathBuf {
    PathBuf::from(format!(
        "/dev/shm/{prefix}9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt"
    ))
}

/// The files of /dev/shm under `prefix`.
fn shm_files(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

/// A 1 s run of the paper scenario on `root`: the controller's exit status and log.
fn short_run(test: &str, root: &Path, dir: &Path) -> (Option<i32>, String) {
    let p = prefix(test);
    let root = root.to_str().unwrap();
    let _pl = paper_plant(&p, dir, &["--ipc-root", root]);
    let mut c = paper_controller(&p, dir, &["--ipc-root", root, "--duration", "1"]);
    let status = c.wait(Duration::from_secs(30));
    (status.code(), c.log())
}

/// Issue 22, finding "another local user can stop any run from starting": iceoryx2's
/// node-id counter lived in /dev/shm under a name anyone could compute from the namespace
/// root, readable and writable by everyone. Another user who made that file first (empty,
/// 0666) made every start fail (exit 1, `UnableToGenerateUniqueNodeId`), one who truncated
/// it stalled them. Now the names carry the namespace's secret, the counter is made
/// owner-only before iceoryx2 would make it for everyone, and a counter another user made
/// under a name they read off /dev/shm (after /dev/shm was emptied) makes the deployment
/// draw a new secret.
#[test]
fn another_user_cannot_block_the_namespace() {
    let Some(intruder) = Intruder::new("another_user_cannot_block_the_namespace") else {
        return;
    };
    let _one = one_at_a_time();
    let dir = scratch("block");
    let root = dir.join("ns");
    std::fs::create_dir(&root).unwrap();
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700)).unwrap();

    // The old attack: the counter under the computable name, made first by the intruder.
    let old = node_counter(&old_prefix(&root));
    let made = intruder.run(&["sh", "-c", &format!("umask 0; : > {}", old.display())]);
    assert!(made.status.success(), "{made:?}");
    let (code, log) = short_run("block_old", &root, &dir);
    assert_eq!(
        code,
        Some(0),
        "a start blocked by {}:\n{log}",
        old.display()
    );
    let _ = std::fs::remove_file(&old);

    // What the run left in /dev/shm: nothing the intruder may write, truncate or read.
    let secret = std::fs::read_to_string(root.join("namespace.secret")).unwrap();
    let prefix_now = format!("rac{}_", secret.trim());
    let files = shm_files(&prefix_now);
    let counter = node_counter(&prefix_now);
    assert!(files.contains(&counter), "{files:?}");
    for f in &files {
        let out = intruder.run(&["truncate", "-s", "0", f.to_str().unwrap()]);
        assert!(
            !out.status.success(),
            "{} truncated by another user",
            f.display()
        );
        assert_eq!(
            std::fs::metadata(f).unwrap().mode() & 0o077,
            0,
            "{}",
            f.display()
        );
    }
    let (code, log) = short_run("block_again", &root, &dir);
    assert_eq!(code, Some(0), "{log}");

    // /dev/shm emptied (a reboot; the root kept its secret), and the intruder, who read
    // the names, makes the counter first: a new secret is drawn and the run starts.
    for f in shm_files(&prefix_now) {
        std::fs::remove_file(f).unwrap();
    }
    let made = intruder.run(&["sh", "-c", &format!("umask 0; : > {}", counter.display())]);
    assert!(made.status.success(), "{made:?}");
    let (code, log) = short_run("block_rotated", &root, &dir);
    assert_eq!(code, Some(0), "{log}");
    let secret_now = std::fs::read_to_string(root.join("namespace.secret")).unwrap();
    assert_ne!(secret_now, secret, "a new secret");
    assert_eq!(std::fs::metadata(&counter).unwrap().uid(), intruder.uid());
    let _ = std::fs::remove_file(&counter);
    let _ = std::fs::remove_file(node_counter(&format!("rac{}_", secret_now.trim())));
}

/// Issue 22: an `--ipc-root` under a directory another user owns and may write (0777): that
/// user could move the root away and put their own in its place. Refused with exit status
/// 2, naming the directory and its owner; so is a world-writable directory of root's that
/// is not sticky.
#[test]
fn an_ipc_root_another_user_could_replace_is_refused() {
    let Some(intruder) = Intruder::new("an_ipc_root_another_user_could_replace_is_refused") else {
        return;
    };
    let _one = one_at_a_time();
    let dir = scratch("unsafe_parent");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    // A directory of the intruder's, open to all (made here, then given to them).
    let theirs = dir.join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    std::os::unix::fs::chown(&theirs, Some(intruder.uid()), None).unwrap();
    std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o777)).unwrap();
    let open = dir.join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    for (parent, owner) in [
        (
            &theirs,
            format!("owner uid {} ({})", intruder.uid(), intruder.name),
        ),
        (&open, "owner uid 0".to_string()),
    ] {
        let root = parent.join("ns");
        let mut pl = Proc::start(
            &bin("rac-plant"),
            &[
                "--scenario",
                paper().to_str().unwrap(),
                "--ipc-root",
                root.to_str().unwrap(),
            ],
            &dir,
            &[],
        );
        assert_eq!(
            pl.wait(Duration::from_secs(20)).code(),
            Some(2),
            "{}",
            pl.log()
        );
        let log = pl.log();
        assert!(
            log.contains(&format!("its parent {} ({owner}", parent.display()))
                && log.contains("mode 777"),
            "{log}"
        );
        assert!(!root.exists(), "nothing made in {}", parent.display());
    }
}

/// Issue 23: a second plant on a prefix got iceoryx2's bare `ExceedsMaxSupportedPublishers`;
/// now it is told which process serves the prefix and what to do (exit status 1).
#[test]
fn a_second_plant_is_told_who_serves_the_prefix() {
    let _one = one_at_a_time();
    let (p, dir) = (prefix("second_plant"), scratch("second_plant"));
    let first = paper_plant(&p, &dir, &[]);
    watch_until(&p, Duration::from_secs(10), |_| true);
    let mut second = paper_plant(&p, &dir, &[]);
    assert_eq!(
        second.wait(Duration::from_secs(20)).code(),
        Some(1),
        "{}",
        second.log()
    );
    let log = second.log();
    assert!(
        log.contains(&format!(
            "another plant already serves prefix {p} (pid {} (rac-plant);",
            first.id()
        )) && log.contains("stop it, or start this one with another --prefix"),
        "{log}"
    );
}

/// Issue 23: "no plant answered on prefix X within 5 s" said neither where the controller
/// looked nor what to do.
#[test]
fn no_plant_says_where_it_looked_and_what_to_do() {
    let _one = one_at_a_time();
    let (p, dir) = (prefix("no_plant"), scratch("no_plant"));
    let root = dir.join("ns");
    let mut c = paper_controller(
        &p,
        &dir,
        &[
            "--plant-timeout",
            "0.3",
            "--ipc-root",
            root.to_str().unwrap(),
        ],
    );
    assert_eq!(
        c.wait(Duration::from_secs(20)).code(),
        Some(4),
        "{}",
        c.log()
    );
    let log = c.log();
    assert!(
        log.contains(&format!(
            "no plant answered on prefix {p} within 0.3 s in the iceoryx2 namespace {}: start one there (`rac-plant --scenario … --prefix {p}`",
            root.display()
        )) && log.contains("another --ipc-root"),
        "{log}"
    );
}
