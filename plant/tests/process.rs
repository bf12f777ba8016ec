//! The real `rac-plant` binary on the paper scenario, driven over iceoryx2 by a fake
//! controller in the test: the handshake, the sensor rate, the safe-state rules and the
//! watchdog in real time; lockstep stepping and its timeout; CLI refusals; a restart after
//! `kill -9`. (Lockstep against the controller's own step, bit for bit, is
//! `tools/tests/lockstep.rs`: it needs the controller crate.)
//!
//! Every test uses its own prefix `rac/test/<pid>/<name>`, so tests run in parallel. Timing
//! bounds are generous (the machines stall for tens of ms now and then).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

mod common;

use common::{BAXTER, FakeController, N, REAL_TIME, drive, gravity, prefix, q_of, scenario_path};
use core::time::Duration;
use protocol::PROTOCOL_VERSION;
use protocol::controller_to_plant::Mode;
use protocol::plant_to_controller::{FaultFlags, PlantKind, StatusFlags};
use std::process::{Command, ExitStatus};
use std::time::Instant;
use test_support::Proc;

/// A running `rac-plant` on the paper scenario and `test`'s prefix.
struct Plant(Proc);

impl Plant {
    fn start(test: &str, args: &[&str]) -> Self {
        let scenario = scenario_path();
        let prefix = prefix(test);
        let mut all = vec![
            "--scenario",
            scenario.to_str().unwrap(),
            "--prefix",
            &prefix,
        ];
        all.extend_from_slice(args);
        Self(Proc::start(
            &test_support::bin("rac-plant"),
            &all,
            &test_support::scratch(test),
            &[],
        ))
    }

    fn signal(&self, signal: i32) {
        self.0.signal(signal);
    }

    /// Waits for the process to exit by itself.
    fn wait(mut self, timeout: Duration) -> (ExitStatus, String) {
        let status = self.0.wait(timeout);
        (status, self.0.log())
    }

    /// SIGTERM, then waits: a clean stop.
    fn stop(mut self) -> (ExitStatus, String) {
        let status = self.0.terminate();
        (status, self.0.log())
    }
}

fn assert_clean_exit((status, log): (ExitStatus, String)) -> String {
    assert_eq!(status.code(), Some(0), "plant exit status; its log:\n{log}");
    log
}

#[test]
fn handshake_and_states_at_the_sensor_rate() {
    let plant = Plant::start("handshake", &[]);
    let mut ctl = FakeController::new("handshake");
    let d = ctl.description(Duration::from_secs(10));
    d.validate().unwrap();
    assert_eq!(d.protocol_version, PROTOCOL_VERSION);
    assert_eq!(d.joint_count, N as u32);
    let names: Vec<&str> = (0..N).map(|i| d.joint_name(i).unwrap()).collect();
    assert_eq!(names, BAXTER);
    assert_eq!(
        d.joint_names_hash,
        protocol::hash::joint_names_hash(&BAXTER)
    );
    assert_eq!(d.plant_kind(), Ok(PlantKind::Simulator));
    assert_eq!((d.physics_rate_hz, d.sensor_rate_hz), (1000.0, 200.0));
    assert_ne!(d.instance_id, 0);
    assert_eq!(d.effort_max[1], 100.0);

    // One second of states: about 200, each 5 ms of plant time after the last.
    let first = ctl.state();
    let start = Instant::now();
    let mut states = vec![first];
    while start.elapsed() < Duration::from_secs(1) {
        if let Some(s) = ctl.next_state(Duration::from_millis(100)) {
            states.push(s);
        }
    }
    let last = states.last().unwrap();
    let published = last.sequence - first.sequence;
    let expected = if REAL_TIME { 100..=300 } else { 5..=300 };
    assert!(
        expected.contains(&published),
        "{published} states published in 1 s at 200 Hz"
    );
    let received = states.len() as u64 - 1;
    assert!(
        received >= published / 2,
        "received {received} of {published}"
    );
    for pair in states.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        assert!(b.sequence > a.sequence && b.timestamp_ns > a.timestamp_ns);
        assert_eq!(
            b.plant_time_ns - a.plant_time_ns,
            5_000_000 * (b.sequence - a.sequence)
        );
    }
    for s in &states {
        assert_eq!(s.plant_instance, d.instance_id);
        assert_eq!(s.joint_count, N as u32);
        assert_eq!(
            s.status,
            StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD | StatusFlags::SIMULATED
        );
        assert_eq!(s.faults, FaultFlags::EMPTY);
        assert!(s.is_finite(N));
    }
    // Holding at the scenario's initial state.
    let q0 = common::scenario().initial.q.clone();
    for (q, q0) in q_of(last).iter().zip(&q0) {
        assert!((q - q0).abs() < 1e-3, "{q} vs {q0}");
    }
    let log = assert_clean_exit(plant.stop());
    assert!(log.contains("plant stopped"), "{log}");
}

/// A stall of the plant process (SIGSTOP for 60 ms, as a stall of the host would do) is
/// caught up: plant time keeps wall-clock time, the arm having moved under the held torque.
#[test]
fn a_stalled_plant_catches_up_with_wall_clock_time() {
    if !REAL_TIME {
        return; // a debug build does not keep up with real time even without a stall
    }
    let plant = Plant::start("catch_up", &[]);
    let mut ctl = FakeController::new("catch_up");
    ctl.description(Duration::from_secs(10));
    let first = ctl.state();
    plant.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(60));
    plant.signal(libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(200));
    while ctl.next_state(Duration::ZERO).is_some() {}
    let last = ctl.state();
    let wall_ms = (last.timestamp_ns - first.timestamp_ns) as f64 * 1e-6;
    let plant_ms = (last.plant_time_ns - first.plant_time_ns) as f64 * 1e-6;
    assert!(
        (wall_ms - plant_ms).abs() < 20.0,
        "plant time {plant_ms:.1} ms over {wall_ms:.1} ms of wall-clock time"
    );
    let log = assert_clean_exit(plant.stop());
    assert!(log.contains("skipped_steps=0"), "{log}");
}

#[test]
fn leaves_the_safe_state_on_request_and_holds_when_commands_stop() {
    let plant = Plant::start("timeout", &[]);
    let mut ctl = FakeController::new("timeout");
    ctl.description(Duration::from_secs(10));
    assert!(ctl.state().status.contains(StatusFlags::SAFE_STATE));

    // Without the request, torque commands leave the plant in its safe state.
    let seen = drive(&mut ctl, 20, |s| (Mode::Torque, gravity(s), false));
    assert!(
        seen.iter()
            .all(|s| s.status.contains(StatusFlags::SAFE_STATE))
    );

    // With it, the plant leaves, applies the torques and says which command it applied.
    let seen = drive(&mut ctl, 60, |s| (Mode::Torque, gravity(s), true));
    let running: Vec<_> = seen
        .iter()
        .filter(|s| !s.status.contains(StatusFlags::SAFE_STATE))
        .collect();
    assert!(
        running.len() > 10,
        "{} states outside the safe state",
        running.len()
    );
    let last = running.last().unwrap();
    // (`COMMAND_HELD` too if the answer to the state before came a period late.)
    assert_eq!(
        last.status.difference(StatusFlags::COMMAND_HELD),
        StatusFlags::SIMULATED
    );
    assert_eq!(last.faults, FaultFlags::EMPTY);
    assert!(last.last_command_sequence > 0 && last.last_command_sequence <= ctl.sequence);

    // Zero torque for 4 periods (20 ms): the arm starts to fall; then silence.
    let falling = drive(&mut ctl, 4, |_| (Mode::Torque, [0.0; N], false));
    let silent_from = falling.last().unwrap().plant_time_ns;
    let entered = ctl.wait_for(Duration::from_secs(5), |s| {
        s.status.contains(StatusFlags::SAFE_STATE)
    });
    // Watchdog: 3 control periods of plant loop iterations (+ the last command's period
    // and the state that shows it).
    assert!(
        entered.plant_time_ns - silent_from <= 50_000_000,
        "safe state {} ms after the last command",
        (entered.plant_time_ns - silent_from) / 1_000_000
    );
    assert_eq!(
        entered.status,
        StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD | StatusFlags::SIMULATED
    );
    assert_eq!(entered.faults, FaultFlags::COMMAND_TIMEOUT);

    // It holds: after settling (the default hold is soft, K_p = effort limit per rad,
    // critically damped per joint), q barely moves over a second (gravity compensated).
    let t = entered.plant_time_ns;
    let a = ctl.wait_for(Duration::from_secs(20), |s| {
        s.plant_time_ns >= t + 1_500_000_000
    });
    let b = ctl.wait_for(Duration::from_secs(20), |s| {
        s.plant_time_ns >= a.plant_time_ns + 1_000_000_000
    });
    for j in 0..N {
        assert!(
            (b.q[j] - a.q[j]).abs() < 1e-3,
            "joint {j} moved {} rad while holding",
            b.q[j] - a.q[j]
        );
        assert!(
            (b.q[j] - entered.q[j]).abs() < 0.05,
            "joint {j} far from the hold"
        );
    }
    assert_eq!(b.faults, FaultFlags::COMMAND_TIMEOUT);
    let log = assert_clean_exit(plant.stop());
    assert!(log.contains("entered the safe state"), "{log}");
    assert!(log.contains("a controller claimed the plant"), "{log}");
}

#[test]
fn safe_stop_and_invalid_commands_enter_the_safe_state() {
    let plant = Plant::start("safe_stop", &["--safe-mode", "damp"]);
    let mut ctl = FakeController::new("safe_stop");
    ctl.description(Duration::from_secs(10));
    let damp = StatusFlags::SAFE_STATE | StatusFlags::SAFE_DAMP | StatusFlags::SIMULATED;
    assert_eq!(ctl.state().status, damp);

    let leave = |ctl: &mut FakeController| {
        let seen = drive(ctl, 30, |s| (Mode::Torque, gravity(s), true));
        assert!(
            seen.iter()
                .any(|s| !s.status.contains(StatusFlags::SAFE_STATE)),
            "the plant did not leave its safe state"
        );
    };
    let faulted = |ctl: &mut FakeController, fault: FaultFlags| {
        let s = ctl.wait_for(Duration::from_secs(2), |s| !s.faults.is_empty());
        assert_eq!(s.status, damp);
        assert_eq!(s.faults, fault);
    };

    leave(&mut ctl);
    let s = ctl.state();
    ctl.send(Mode::SafeStop, &[0.0; N], s.sequence, false);
    faulted(&mut ctl, FaultFlags::SAFE_STOP_REQUESTED);

    leave(&mut ctl);
    let s = ctl.state();
    let mut tau = gravity(&s);
    tau[3] = f64::NAN;
    ctl.send(Mode::Torque, &tau, s.sequence, true);
    faulted(&mut ctl, FaultFlags::NON_FINITE_COMMAND);

    // Hold on request: no safe state, HOLDING; and no watchdog once the commands stop (the
    // controller ends its runs so, and exits).
    leave(&mut ctl);
    let seen = drive(&mut ctl, 20, |_| (Mode::Hold, [0.0; N], false));
    assert_eq!(
        seen.last().unwrap().status,
        StatusFlags::HOLDING | StatusFlags::SIMULATED
    );
    std::thread::sleep(Duration::from_millis(100)); // > 15 iterations of command timeout
    while ctl.next_state(Duration::ZERO).is_some() {}
    let held = ctl.state();
    assert_eq!(held.status, StatusFlags::HOLDING | StatusFlags::SIMULATED);
    assert_eq!(held.faults, FaultFlags::EMPTY);
    let log = assert_clean_exit(plant.stop());
    assert!(log.contains("NON_FINITE_COMMAND"), "{log}");
}

#[test]
fn lockstep_steps_once_per_answer_and_times_out_into_the_safe_state() {
    let plant = Plant::start(
        "lockstep_wait",
        &["--lockstep", "--lockstep-timeout", "0.3"],
    );
    let mut ctl = FakeController::new("lockstep_wait");
    ctl.description(Duration::from_secs(10));
    // State 0 is re-sent until answered: same sequence, same plant time.
    let s0 = ctl.state();
    let again = ctl.state();
    assert_eq!((s0.sequence, s0.plant_time_ns), (1, 0));
    assert_eq!((again.sequence, again.q), (s0.sequence, s0.q));
    assert!(again.timestamp_ns > s0.timestamp_ns);

    ctl.send(Mode::Torque, &gravity(&s0), 1, true);
    let s1 = ctl.wait_for(Duration::from_secs(5), |s| s.sequence == 2);
    assert_eq!(s1.plant_time_ns, 5_000_000);
    assert_eq!(s1.status, StatusFlags::LOCKSTEP | StatusFlags::SIMULATED);
    assert_eq!(s1.last_command_sequence, ctl.sequence);

    // A command that does not answer the current state does not advance it.
    ctl.send(Mode::Torque, &gravity(&s1), 1, false);
    ctl.send(Mode::Torque, &gravity(&s1), 2, false);
    let s2 = ctl.wait_for(Duration::from_secs(5), |s| s.sequence == 3);
    assert_eq!(s2.plant_time_ns, 10_000_000);

    // No answer within 0.3 s: the safe state, and the plant waits on without advancing.
    let timed_out = ctl.wait_for(Duration::from_secs(5), |s| {
        s.status.contains(StatusFlags::SAFE_STATE)
    });
    assert_eq!((timed_out.sequence, timed_out.q), (3, s2.q));
    assert_eq!(timed_out.faults, FaultFlags::COMMAND_TIMEOUT);
    // The timeout ended the session: an answer that does not claim the new one (a
    // SafeStop) is ignored and counted, and the plant does not advance.
    assert_eq!(timed_out.session, 0);
    assert_ne!(timed_out.session_offer, 0);
    let foreign = timed_out.foreign_commands;
    ctl.send(Mode::SafeStop, &[0.0; N], 3, false);
    let ignored = ctl.wait_for(Duration::from_secs(5), |s| s.foreign_commands > foreign);
    assert_eq!((ignored.sequence, ignored.q), (3, s2.q));
    assert_eq!(ignored.faults, FaultFlags::COMMAND_TIMEOUT);
    // A claim of the offered session answers the state: applied, one step, safe state left.
    ctl.send(Mode::Torque, &gravity(&ignored), 3, true);
    let s3 = ctl.wait_for(Duration::from_secs(5), |s| s.sequence == 4);
    assert_eq!(s3.status, StatusFlags::LOCKSTEP | StatusFlags::SIMULATED);
    assert_eq!(s3.plant_time_ns, 15_000_000);
    assert_eq!(s3.session, timed_out.session_offer);
    assert_eq!(s3.last_command_sequence, ctl.sequence);
    assert_clean_exit(plant.stop());
}

#[test]
fn bad_flags_and_files_are_refused_naming_them() {
    let run = |args: &[&str]| {
        let out = Command::new(test_support::bin("rac-plant"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let paper = scenario_path();
    let paper = paper.to_str().unwrap();
    for (args, named) in [
        (vec!["--sensor-rate-hz", "0"], "--sensor-rate-hz"),
        (vec!["--sensor-rate-hz", "5000"], "--sensor-rate-hz"),
        (
            vec!["--lockstep", "--sensor-rate-hz", "100"],
            "--sensor-rate-hz",
        ),
        (
            vec!["--command-timeout-periods", "0"],
            "--command-timeout-periods",
        ),
        (
            vec!["--command-timeout-periods", "-2"],
            "--command-timeout-periods",
        ),
        (vec!["--duration", "-1"], "--duration"),
        (vec!["--lockstep-timeout", "0"], "--lockstep-timeout"),
        (vec!["--prefix", "bad prefix"], "--prefix"),
        (vec!["--priority", "0"], "--priority"),
        (vec!["--safe-mode", "brake"], "--safe-mode"),
    ] {
        let mut all = vec!["--scenario", paper, "--check-config"];
        all.extend(args.iter());
        let (code, stderr) = run(&all);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(named),
            "{args:?} must name {named}: {stderr}"
        );
    }
    let (code, stderr) = run(&["--scenario", "no/such/scenario.toml"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("no/such/scenario.toml"), "{stderr}");
    let (code, stderr) = run(&["--scenario", paper, "--check-config"]);
    assert_eq!(code, Some(0), "{stderr}");
    // The summary labels the safe state's gains as the plant's, not the controller's:
    // hold K_p = 1/rad × the URDF's effort limits (Baxter's right arm: 50, 100, 50, 50, 15…).
    let out = Command::new(test_support::bin("rac-plant"))
        .args(["--scenario", paper, "--check-config"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("the plant's safe-state joint gains (not the controller's kp, kv)")
            && stdout.contains(
                "hold K_p = 1/rad × effort limit = [50, 100, 50, 50, 15, 15, 15] N·m/rad"
            ),
        "{stdout}"
    );
}

#[test]
fn a_plant_killed_with_sigkill_can_be_restarted_on_the_same_prefix() {
    let first = Plant::start("restart", &[]);
    let mut ctl = FakeController::new("restart");
    let d1 = ctl.description(Duration::from_secs(10));
    assert_eq!(ctl.state().plant_instance, d1.instance_id);
    first.signal(libc::SIGKILL);
    let (status, _) = first.wait(Duration::from_secs(10));
    assert_eq!(status.code(), None, "killed by a signal");

    let second = Plant::start("restart", &["--sensor-rate-hz", "100"]);
    let d2 = ctl.description(Duration::from_secs(10));
    assert_ne!(d2.instance_id, d1.instance_id);
    assert_eq!(d2.sensor_rate_hz, 100.0);
    let a = ctl.wait_for(Duration::from_secs(10), |s| {
        s.plant_instance == d2.instance_id
    });
    let b = ctl.wait_for(Duration::from_secs(10), |s| s.sequence > a.sequence);
    assert_eq!(
        b.plant_time_ns - a.plant_time_ns,
        10_000_000 * (b.sequence - a.sequence)
    );
    assert_clean_exit(second.stop());
}
