//! The Franka bridge against franky-sim (PyPI, Apache-2.0: an FR3 simulator nobody here
//! wrote, speaking libfranka's network protocol, MuJoCo physics, gravity added by the robot
//! itself) and the real `rac-controller`: handshake and start, the FR3 scenarios, gravity
//! compensated exactly once, a killed controller, a killed robot, a robot error.
//!
//! The simulator is started by `tests/franky_sim_harness.py` with the Python of
//! `target/ext/venv` (`tools/setup`): franky-sim patched so that franka-rs can connect (its
//! `Connect` reply is 8 bytes where libfranka's is 3; `FRANKA.md`, "The simulator"), with a
//! JSON control port on the simulator's address (UDP 13370) through which the tests read
//! the simulated robot's state and inject the robot's error flags, since franky-sim raises
//! none. Each test uses its own loopback address (the FCI port 1337 is fixed), so the
//! tests could run side by side; they run one at a time all the same, because a 1 kHz
//! simulator, bridge and controller per test on two cores would only disturb each other.
//! Without the venv the tests say so and pass, except under `CI=true`.
//!
//! franky-sim paces by robot time and runs slower than real time here (0.6–0.9×), so
//! durations are in robot time where it matters; the watchdog and the controller's
//! state-age limit are stall tolerant (100 ms) as in the other system tests. Figures are
//! printed (`--nocapture`), not asserted; `measure_a_minute_of_the_screw_scenario` (ignored)
//! measures the latency over 60 s.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use nalgebra::SVector;
use protocol::controller_to_plant::Mode;
use protocol::plant_to_controller::{FaultFlags, StatusFlags};
use scenario::Scenario;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};
use test_support::fake::FakeController;
use test_support::{Proc, bin, number, prefix, repo, scratch, summary};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner)
}

fn scenario(name: &str) -> String {
    repo("configs/scenarios").join(name).display().to_string()
}

/// franky-sim on `addr`, patched, with its control port.
struct Sim {
    proc: Proc,
    addr: &'static str,
    socket: UdpSocket,
}

impl Sim {
    /// Starts the simulator, or `None` (skipping `test`) without the venv.
    fn start(test: &str, addr: &'static str) -> Option<Self> {
        let python = test_support::ext::python("franky_sim", test)?;
        let harness = repo("plant/franka/tests/franky_sim_harness.py");
        let harness = harness.to_str().expect("a UTF-8 path");
        let mut proc = Proc::start(
            &python,
            &["-u", harness, "-s", "mujoco", "--hostname", addr],
            &scratch(test),
            &[],
        );
        proc.wait_log("Connect to the server using", Duration::from_secs(120));
        let socket = UdpSocket::bind((addr, 0)).expect("a control socket");
        socket
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        Some(Self { proc, addr, socket })
    }

    /// Sends a control message and returns its reply.
    fn control(&self, message: &serde_json::Value) -> serde_json::Value {
        self.socket
            .send_to(message.to_string().as_bytes(), (self.addr, 13370))
            .unwrap();
        let mut buf = [0u8; 65536];
        let (n, _) = self
            .socket
            .recv_from(&mut buf)
            .unwrap_or_else(|e| panic!("no reply to {message}: {e}; log:\n{}", self.proc.log()));
        serde_json::from_slice(&buf[..n]).unwrap()
    }

    /// The simulated robot's joint positions and its mode (libfranka's `RobotMode`).
    fn status(&self) -> ([f64; 7], i64) {
        let s = self.control(&serde_json::json!({"cmd": "status"}));
        let q: Vec<f64> = serde_json::from_value(s["q"].clone()).unwrap();
        (q.try_into().unwrap(), s["robot_mode"].as_i64().unwrap())
    }
}

const IDLE: i64 = 1;
const MOVE: i64 = 2;
const REFLEX: i64 = 4;

/// A bridge settings file for the simulator at `addr`: stall-tolerant watchdog (100 ms),
/// a quick move to the start pose.
fn settings(test: &str, addr: &str) -> PathBuf {
    let file = scratch(test).join("franka.toml");
    let text = std::fs::read_to_string(repo("configs/bridges/franka.toml"))
        .unwrap()
        .replace("robot = \"172.16.0.2\"", &format!("robot = \"{addr}\""))
        .replace(
            "command_timeout_periods = 20",
            "command_timeout_periods = 100",
        );
    std::fs::write(&file, text).unwrap();
    file
}

fn bridge(test: &str, scenario: &str, settings: &Path, extra: &[&str]) -> Proc {
    let (prefix, settings) = (prefix(test), settings.display().to_string());
    let mut args = vec![
        "--scenario",
        scenario,
        "--config",
        &settings,
        "--prefix",
        &prefix,
        "--realtime-ignore",
        "--summary-json",
    ];
    args.extend_from_slice(extra);
    Proc::start(&bin("rac-franka-bridge"), &args, &scratch(test), &[])
}

fn controller(test: &str, scenario: &str, extra: &[&str]) -> Proc {
    let prefix = prefix(test);
    let mut args = vec![
        "--scenario",
        scenario,
        "--prefix",
        &prefix,
        "--timing",
        "plant",
        "--plant-timeout",
        "20",
        "--max-state-age-periods",
        "100",
    ];
    args.extend_from_slice(extra);
    Proc::start(&bin("rac-controller"), &args, &scratch(test), &[])
}

/// Sim, bridge (moved to the start pose), controller on `scenario` for `duration` s of
/// control; returns the controller's and the bridge's summaries.
fn run(
    test: &str,
    addr: &'static str,
    scenario_file: &str,
    duration: &str,
) -> Option<(serde_json::Value, serde_json::Value)> {
    let _one = serial();
    let sim = Sim::start(test, addr)?;
    let scenario = scenario(scenario_file);
    let mut bridge = bridge(test, &scenario, &settings(test, addr), &["--move-to-start"]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let started = Instant::now();
    let mut ctl = controller(test, &scenario, &["--duration", duration, "--summary-json"]);
    let status = ctl.wait(Duration::from_secs(600));
    let wall = started.elapsed();
    assert_eq!(status.code(), Some(0), "controller log:\n{}", ctl.log());
    let c = summary(&ctl.stdout(), "the controller");
    // The controller's safe stop, then the bridge's safe state: the robot idles.
    bridge.wait_log("torque control finished", Duration::from_secs(10));
    let (_, mode) = sim.status();
    assert_eq!(mode, IDLE, "the robot is not idle after the run");
    let status = bridge.terminate();
    assert_eq!(status.code(), Some(0), "bridge log:\n{}", bridge.log());
    let b = summary(&bridge.stdout(), "the bridge");
    println!(
        "{test}: {duration} s of control in {wall:?} (load {})",
        load()
    );
    println!("{test}: controller {c}");
    println!("{test}: bridge {b}");
    Some((c, b))
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// Final error under 1 mm / 0.01 rad, at 1 kHz, no fault; the bridge answered with fresh
/// torques.
fn assert_converges(c: &serde_json::Value, b: &serde_json::Value, ticks_at_least: f64) {
    assert_eq!(c["stop"], "Duration", "{c}");
    assert_eq!(c["faults"], 0, "{c}");
    assert_eq!(number(c, &["rate_hz"]), 1000.0, "the FCI's rate: {c}");
    assert!(number(c, &["ticks"]) >= ticks_at_least, "{c}");
    assert!(number(c, &["tracking", "final_pos_err_m"]) < 1e-3, "{c}");
    assert!(
        number(c, &["tracking", "final_orient_err_rad"]) < 0.01,
        "{c}"
    );
    assert!(
        number(b, &["fci", "fresh_cycles"]) >= 0.5 * ticks_at_least,
        "{b}"
    );
    assert_eq!(number(b, &["last_faults"]), 0.0, "{b}");
}

/// The handshake (robot description at 1 kHz, a hardware bridge), the move to q₀ with the
/// robot's motion generator, torque mode, and the hold scenario holding the flange.
#[test]
fn the_hold_scenario_starts_after_a_move_to_start_and_holds() {
    let test = "fr3_hold";
    let Some((c, b)) = run(test, "127.0.0.11", "fr3_hold.toml", "3") else {
        return;
    };
    assert_converges(&c, &b, 2500.0);
}

/// The paper's screw motion on the FR3 with the coupled law (eq 35).
#[test]
fn the_screw_scenario_converges_with_the_coupled_law() {
    let test = "fr3_screw_coupled";
    let Some((c, b)) = run(test, "127.0.0.12", "fr3_screw.toml", "12") else {
        return;
    };
    assert_converges(&c, &b, 11_000.0);
}

/// The same with the decoupled law (eq 39).
#[test]
fn the_screw_scenario_converges_with_the_decoupled_law() {
    let test = "fr3_screw_decoupled";
    let Some((c, b)) = run(test, "127.0.0.13", "fr3_screw_decoupled.toml", "12") else {
        return;
    };
    assert_converges(&c, &b, 11_000.0);
}

/// The controller on its own clock at 200 Hz, a fifth of the FCI's rate: the bridge holds
/// each command for the cycles between (`control_period_s = 0.005`), and the hold
/// scenario still holds.
#[test]
fn the_hold_scenario_holds_with_the_controller_at_200_hz() {
    let test = "fr3_hold_200hz";
    let _one = serial();
    let addr = "127.0.0.20";
    let Some(sim) = Sim::start(test, addr) else {
        return;
    };
    let dir = scratch(test);
    let urdf = repo("configs/robots/fr3/fr3.urdf").display().to_string();
    let scenario = dir.join("fr3_hold_200hz.toml");
    let text = std::fs::read_to_string(repo("configs/scenarios/fr3_hold.toml"))
        .unwrap()
        .replace("\"../robots/fr3/fr3.urdf\"", &format!("{urdf:?}"))
        .replace("rate_hz = 1000.0", "rate_hz = 200.0");
    std::fs::write(&scenario, text).unwrap();
    let scenario = scenario.display().to_string();
    let settings = settings(test, sim.addr);
    let text = std::fs::read_to_string(&settings)
        .unwrap()
        .replace("control_period_s = 0.001", "control_period_s = 0.005")
        .replace(
            "command_timeout_periods = 100",
            "command_timeout_periods = 20",
        );
    std::fs::write(&settings, text).unwrap();
    let mut bridge = bridge(test, &scenario, &settings, &["--move-to-start"]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let prefix = prefix(test);
    let args = [
        "--scenario",
        &scenario,
        "--prefix",
        &prefix,
        "--timing",
        "controller",
        "--plant-timeout",
        "20",
        "--max-state-age-periods",
        "20",
        "--duration",
        "3",
        "--summary-json",
    ];
    let mut ctl = Proc::start(&bin("rac-controller"), &args, &dir, &[]);
    let status = ctl.wait(Duration::from_secs(120));
    assert_eq!(status.code(), Some(0), "controller log:\n{}", ctl.log());
    let c = summary(&ctl.stdout(), "the controller");
    bridge.wait_log("torque control finished", Duration::from_secs(10));
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
    let b = summary(&bridge.stdout(), "the bridge");
    println!("{test}: controller {c}");
    println!("{test}: bridge {b} (load {})", load());
    assert_eq!(c["faults"], 0, "{c}");
    assert_eq!(number(&c, &["rate_hz"]), 200.0, "{c}");
    assert!(number(&c, &["tracking", "final_pos_err_m"]) < 1e-3, "{c}");
    assert!(
        number(&c, &["tracking", "final_orient_err_rad"]) < 0.01,
        "{c}"
    );
    // Each command answers one cycle at most; every other torque-mode cycle is held (about
    // four in five at real time; franky-sim's slower pace makes it fewer).
    let (fresh, held) = (
        number(&b, &["fci", "fresh_cycles"]),
        number(&b, &["fci", "held_cycles"]),
    );
    assert!(fresh <= number(&b, &["commands"]), "{b}");
    assert!(held > 0.0, "{b}");
    // The states say so: `COMMAND_HELD` on the state after each held cycle (the first
    // and the last cycle of torque control aside), and the controller stepped on some.
    let held_states = number(&b, &["held_states"]);
    assert!((held_states - held).abs() <= 2.0, "{b}");
    assert!(number(&c, &["held_states"]) > 0.0, "{c}");
}

/// Away from q₀ (franky-sim starts 0.785 rad from it) torque mode is refused with a
/// named fault, and the robot never leaves its idle hold; the controller's commands of
/// the refused sessions are not warned about as another controller's.
#[test]
fn torque_mode_is_refused_away_from_the_start_pose() {
    let test = "fr3_refused";
    let _one = serial();
    let Some(sim) = Sim::start(test, "127.0.0.14") else {
        return;
    };
    let scenario = scenario("fr3_hold.toml");
    let mut bridge = bridge(test, &scenario, &settings(test, sim.addr), &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = controller(test, &scenario, &["--duration", "2"]);
    let status = ctl.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(5), "a fault: {}", ctl.log());
    assert!(
        bridge.log().contains("torque mode refused"),
        "{}",
        bridge.log()
    );
    assert!(!bridge.log().contains("torque control started"));
    // Each refusal ends the claimed session at once; the controller's commands already
    // under way carry it still: its own, expected, not warned about as another's.
    assert!(
        !bridge.log().contains("not the session's"),
        "{}",
        bridge.log()
    );
    let (_, mode) = sim.status();
    assert_eq!(mode, IDLE);
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
}

/// Robot time [s] of a state.
fn t(s: &protocol::plant_to_controller::JointState) -> f64 {
    s.plant_time_ns as f64 * 1e-9
}

fn q_of(s: &protocol::plant_to_controller::JointState) -> SVector<f64, 7> {
    SVector::from_fn(|i, _| s.q[i])
}

/// The sim's sag floor: how fast the arm drifts at q₀ under zero torque (the simulator's
/// own gravity compensation only) [rad/s, max over joints], measured with franka-rs
/// directly, without the bridge: move to q₀, then `secs` of zero torque.
fn sag_floor(addr: &str, q0: [f64; 7], secs: f64) -> f64 {
    let robot = franka::Robot::new(addr, franka::RealtimeConfig::Ignore).unwrap();
    let start = robot.read_once().unwrap().q;
    let mut t = 0.0;
    robot
        .control_joint_positions(
            |_, dt| {
                t += dt.as_secs_f64();
                let s = (t / 1.5).min(1.0);
                let w = 0.5 * (1.0 - (core::f64::consts::PI * s).cos());
                let q = core::array::from_fn(|i| start[i] + (q0[i] - start[i]) * w);
                let mut out = franka::JointPositions::new(q);
                out.motion_finished = s >= 1.0;
                out
            },
            franka::ControllerMode::JointImpedance,
            false,
            franka::DEFAULT_CUTOFF_FREQUENCY,
        )
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut control = robot.start_torque_control().unwrap();
    let (first, _) = control.read_once().unwrap();
    let mut last = first;
    while (last.time.as_millis() - first.time.as_millis()) as f64 * 1e-3 < secs {
        control.write_once(&franka::Torques::new([0.0; 7])).unwrap();
        last = control.read_once().unwrap().0;
    }
    control
        .write_once(&franka::motion_finished(franka::Torques::new([0.0; 7])))
        .unwrap();
    let dt = (last.time.as_millis() - first.time.as_millis()) as f64 * 1e-3;
    let drift = (SVector::<f64, 7>::from(last.q) - SVector::<f64, 7>::from(first.q)).amax();
    drift / dt
}

/// Gravity exactly once: a controller that commands τ = G_model(q) (the scenario's chain)
/// leaves the arm floating — drifting no faster than the simulator's own sag floor under
/// zero torque (measured first, with franka-rs directly) — while τ = 0 lets it fall, i.e.
/// the bridge takes the controller's G(q) out and the robot puts its own in.
#[test]
fn commanding_the_models_gravity_leaves_the_arm_floating() {
    let test = "fr3_gravity";
    let _one = serial();
    let Some(sim) = Sim::start(test, "127.0.0.15") else {
        return;
    };
    let file = scenario("fr3_hold.toml");
    let sc = Scenario::load(Path::new(&file)).unwrap();
    let chain = sc.chain::<7>().unwrap();
    let q0 = sc.initial_state::<7>().q;
    let floor = sag_floor(sim.addr, q0.into(), 3.0);
    let mut bridge = bridge(test, &file, &settings(test, sim.addr), &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = FakeController::new(test);
    let g = |q: &SVector<f64, 7>| chain.dynamics(&chain.kinematics(q)).gravity_torques();
    ctl.description(Duration::from_secs(10));
    // Float for 3 s of robot time, answering every state (claiming the plant until it
    // leaves its safe state).
    let mut start = None;
    let began = Instant::now();
    let end = loop {
        let s = ctl.state();
        let safe = s.status.contains(StatusFlags::SAFE_STATE);
        ctl.send(Mode::Torque, g(&q_of(&s)).as_slice(), s.sequence, safe);
        assert!(s.faults.is_empty(), "{:?}\n{}", s.faults, bridge.log());
        assert!(
            began.elapsed() < Duration::from_secs(60),
            "no 3 s of torque mode within 60 s; bridge log:\n{}",
            bridge.log()
        );
        if safe {
            continue;
        }
        let first = *start.get_or_insert(s);
        if t(&s) - t(&first) >= 3.0 {
            break s;
        }
    };
    let first = start.unwrap();
    let dt = t(&end) - t(&first);
    let drift = (q_of(&end) - q_of(&first)).amax();
    // Now τ = 0 for 0.1 s: the arm must fall (sent −G(q)).
    let mut fall_start = None;
    let fallen = loop {
        let s = ctl.state();
        ctl.send(Mode::Torque, &[0.0; 7], s.sequence, false);
        let first = *fall_start.get_or_insert(s);
        if t(&s) - t(&first) >= 0.1 {
            break s;
        }
    };
    let fall = (q_of(&fallen) - q_of(&fall_start.unwrap())).amax();
    ctl.send(Mode::SafeStop, &[0.0; 7], fallen.sequence, false);
    println!(
        "{test}: sag floor {:.3} mrad/s (franka-rs, zero torque); τ = G_model(q) through the bridge: {:.3} mrad over {dt:.2} s = {:.3} mrad/s; τ = 0: {:.1} mrad in 0.1 s (load {})",
        floor * 1e3,
        drift * 1e3,
        drift / dt * 1e3,
        fall * 1e3,
        load()
    );
    assert!(
        drift / dt <= 2.0 * floor + 2e-4,
        "drift {} rad/s against a floor of {floor} rad/s",
        drift / dt
    );
    assert!(fall > 0.01, "the arm did not fall under τ = 0: {fall} rad");
    drop(sim);
    let _ = bridge.terminate();
}

/// `kill -9` of the controller: the bridge holds the last torque for its watchdog's
/// 100 ms (of robot time: the safe state is asserted within 150 ms of it), then finishes
/// torque control; the robot idles, holding its pose.
#[test]
fn a_killed_controller_leaves_the_robot_idle_and_holding() {
    let test = "fr3_kill_controller";
    let _one = serial();
    let Some(sim) = Sim::start(test, "127.0.0.16") else {
        return;
    };
    let scenario = scenario("fr3_hold.toml");
    let mut bridge = bridge(
        test,
        &scenario,
        &settings(test, sim.addr),
        &["--move-to-start"],
    );
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = controller(test, &scenario, &[]);
    bridge.wait_log("torque control started", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(sim.status().1, MOVE, "torque control runs");
    ctl.kill9();
    let killed = Instant::now();
    // A subscriber to the bridge's states that never commands (its node creation cleans up
    // the dead controller's, whose ports it takes).
    let mut watch = FakeController::new(test);
    let at_kill = watch.state();
    let safe = watch.wait_for(Duration::from_secs(10), |s| {
        s.faults.contains(FaultFlags::COMMAND_TIMEOUT)
    });
    // In robot time (franky-sim runs slower than wall time): the last command came before
    // the state seen after the kill; the safe state follows within the watchdog (100 ms)
    // and a few cycles.
    let bound = t(&safe) - t(&at_kill);
    assert!(
        bound <= 0.1 + 0.05,
        "safe state {bound} s of robot time after the first state seen after the kill"
    );
    assert!(safe.status.contains(StatusFlags::SAFE_STATE));
    let idle_after = loop {
        let (_, mode) = sim.status();
        if mode == IDLE {
            break killed.elapsed();
        }
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "still in torque mode 5 s after the kill; bridge log:\n{}",
            bridge.log()
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    let (q_hold, _) = sim.status();
    std::thread::sleep(Duration::from_secs(1));
    let (q_later, mode) = sim.status();
    let moved = (SVector::<f64, 7>::from(q_later) - SVector::<f64, 7>::from(q_hold)).amax();
    println!(
        "{test}: safe state {:.1} ms of robot time after the first state seen after kill -9 (watchdog 100 ms); robot idle {idle_after:?} of wall time after the kill; moved {:.3} mrad in the next second (load {})",
        bound * 1e3,
        moved * 1e3,
        load()
    );
    assert_eq!(mode, IDLE);
    assert!(moved < 0.005, "the hold moved {moved} rad");
    let log = bridge.log();
    assert!(log.contains("COMMAND_TIMEOUT"), "{log}");
    assert!(log.contains("torque control finished"), "{log}");
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
}

/// `kill -9` of franky-sim mid-run: the bridge reports the robot lost (after franka-rs'
/// 1 s UDP timeout) and exits 4, saying so in its last words and its summary (`stop`:
/// `RobotLost`, not `Signal`); the controller stops on the fault.
#[test]
fn a_killed_robot_is_reported_lost_and_the_controller_stops() {
    let test = "fr3_kill_robot";
    let _one = serial();
    let Some(mut sim) = Sim::start(test, "127.0.0.17") else {
        return;
    };
    let scenario = scenario("fr3_hold.toml");
    let mut bridge = bridge(
        test,
        &scenario,
        &settings(test, sim.addr),
        &["--move-to-start"],
    );
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = controller(test, &scenario, &[]);
    bridge.wait_log("torque control started", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    sim.proc.kill9();
    let killed = Instant::now();
    let status = bridge.wait(Duration::from_secs(10));
    let bridge_exit = killed.elapsed();
    let log = bridge.log();
    assert_eq!(status.code(), Some(4), "{log}");
    assert!(log.contains("robot_lost"), "{log}");
    // It says what happened, not that the robot holds its pose; so does its summary.
    let stopped = log
        .lines()
        .find(|l| l.contains("bridge stopped"))
        .unwrap_or_else(|| panic!("no end-of-run line: {log}"));
    assert!(
        stopped.contains("the bridge no longer reaches the robot: its state is unknown"),
        "{stopped}"
    );
    assert!(!stopped.contains("holding its pose"), "{stopped}");
    let b = summary(&bridge.stdout(), "the bridge");
    assert_eq!(b["stop"], "RobotLost", "{b}");
    assert!(
        b["lost"]
            .as_str()
            .is_some_and(|l| l.contains("UDP receive: Timeout")),
        "{b}"
    );
    let status = ctl.wait(Duration::from_secs(30));
    println!(
        "{test}: bridge exited {bridge_exit:?} after the kill, controller {status} after {:?}",
        killed.elapsed()
    );
    assert_ne!(status.code(), Some(0), "{}", ctl.log());
}

/// A robot error (a reflex with `joint_reflex` and `tau_J_range_violation`, injected into
/// franky-sim's state and its `Move` reply by the harness): a named fault, the controller
/// stops, no torque after it, and torque mode is refused to a new controller while the
/// robot is in Reflex (no recovery unless asked).
#[test]
fn a_robot_reflex_is_a_named_fault_and_no_torque_follows() {
    let test = "fr3_reflex";
    let _one = serial();
    let Some(sim) = Sim::start(test, "127.0.0.18") else {
        return;
    };
    let scenario = scenario("fr3_hold.toml");
    let mut bridge = bridge(
        test,
        &scenario,
        &settings(test, sim.addr),
        &["--move-to-start"],
    );
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = controller(test, &scenario, &[]);
    bridge.wait_log("torque control started", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    let reply = sim.control(&serde_json::json!({
        "cmd": "reflex", "errors": ["joint_reflex", "tau_J_range_violation"]
    }));
    assert_eq!(reply["ok"], true, "{reply}");
    let status = ctl.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(5), "a fault: {}", ctl.log());
    let log = bridge.log();
    assert!(
        log.contains("joint_reflex") && log.contains("tau_J_range_violation"),
        "{log}"
    );
    assert_eq!(sim.status().1, REFLEX);
    // The fault is on the wire and the safe state holds; a new controller is refused.
    let mut fake = FakeController::new(test);
    let s = fake.wait_for(Duration::from_secs(5), |s| {
        s.faults.contains(FaultFlags::DRIVER_ERROR)
    });
    assert!(s.status.contains(StatusFlags::SAFE_STATE));
    drop(fake);
    // A new controller's claims are refused every tick; its run fails (RUNTIME.md, take-over
    // rule), even though its duration ends before the take-over time.
    let mut again = controller(test, &scenario, &["--duration", "1"]);
    let status = again.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(5), "refused, a fault: {}", again.log());
    let log = bridge.log();
    assert!(log.contains("torque mode refused"), "{log}");
    assert!(
        log.matches("torque mode refused").count() <= 3,
        "refusals are logged once per 1000: {log}"
    );
    assert_eq!(
        log.matches("torque control started").count(),
        1,
        "torque control restarted after the reflex:\n{log}"
    );
    assert_eq!(sim.status().1, REFLEX);
    let _ = bridge.terminate();
}

/// A robot that stops answering commands (the harness mutes `Move` after the move to the
/// start pose; the connection and the states stay up): the controller's claim starts
/// torque control, franka-rs waits for the robot's answer without a bound, the bridge's
/// guard cuts the wait at `response_timeout_s` (2 s here) and the bridge ends, robot lost
/// (exit status 4), saying which answer did not come.
#[test]
fn a_robot_that_stops_answering_commands_is_lost_within_the_bound() {
    let test = "fr3_mute";
    let _one = serial();
    let Some(sim) = Sim::start(test, "127.0.0.21") else {
        return;
    };
    let scenario = scenario("fr3_hold.toml");
    let settings = settings(test, sim.addr);
    let text = std::fs::read_to_string(&settings)
        .unwrap()
        .replace("response_timeout_s = 5.0", "response_timeout_s = 2.0");
    std::fs::write(&settings, text).unwrap();
    let mut bridge = bridge(test, &scenario, &settings, &["--move-to-start"]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let reply = sim.control(&serde_json::json!({"cmd": "mute_move"}));
    assert_eq!(reply["ok"], true, "{reply}");
    let mut ctl = controller(test, &scenario, &["--duration", "5"]);
    bridge.wait_log("a controller claimed the plant", Duration::from_secs(30));
    let claimed = Instant::now();
    let status = bridge.wait(Duration::from_secs(20));
    let took = claimed.elapsed();
    let log = bridge.log();
    println!("{test}: bridge {status} {took:?} after the claim");
    assert_eq!(status.code(), Some(4), "{log}");
    assert!(took < Duration::from_secs(5), "{took:?}: {log}");
    assert!(
        log.contains("still waiting for the robot's answer: starting torque control"),
        "{log}"
    );
    assert!(
        log.contains("no answer to starting torque control within 2 s"),
        "{log}"
    );
    let b = summary(&bridge.stdout(), "the bridge");
    assert_eq!(b["stop"], "RobotLost", "{b}");
    let status = ctl.wait(Duration::from_secs(30));
    assert_ne!(status.code(), Some(0), "{}", ctl.log());
}

/// A target past the robot's stops (issue 23.5): the screw scenario's flange lifted 0.5 m
/// along its vertical line, out of reach; on the way up joint 6 runs into its stop at
/// 0.5445 rad, the FR3 datasheet's limit (franka_description's URDF allowed 0.4398, so
/// its run counted no tick at the limit). The URDF's limits are the robot's: the ticks
/// at the stop are counted, the controller warns at the end that the tip ended far from
/// its goal with a joint at its limit, and fails (exit status 5) since the scenario sets
/// `control.limits.max_final_position_error` (and `max_final_orientation_error`).
#[test]
fn a_target_past_the_stops_is_reported_and_fails_where_the_scenario_asks() {
    let test = "fr3_past_stops";
    let _one = serial();
    let Some(sim) = Sim::start(test, "127.0.0.22") else {
        return;
    };
    let dir = scratch(test);
    let urdf = repo("configs/robots/fr3/fr3_franky_sim.urdf");
    let file = dir.join("fr3_past_stops.toml");
    let text = std::fs::read_to_string(repo("configs/scenarios/fr3_screw.toml"))
        .unwrap()
        .replace(
            "\"../robots/fr3/fr3_franky_sim.urdf\"",
            &format!("{:?}", urdf.display().to_string()),
        )
        .replace("theta_end = 1.5707963267948966", "theta_end = 1.0")
        .replace(
            "line_point = [0.45, 0.0, 0.5902820520]",
            "line_point = [0.3068905670, 0.0, 0.5902820520]",
        )
        .replace("pitch = 0.0", "pitch = 0.5");
    // The shipped scenario asks for the end-of-run checks (5 mm, 50 mrad, half the ticks).
    assert!(text.contains("max_final_position_error = 0.005") && text.contains("pitch = 0.5"));
    std::fs::write(&file, text).unwrap();
    let file = file.display().to_string();
    let mut bridge = bridge(test, &file, &settings(test, sim.addr), &["--move-to-start"]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = controller(test, &file, &["--duration", "12", "--summary-json"]);
    let status = ctl.wait(Duration::from_secs(300));
    let log = ctl.log();
    let c = summary(&ctl.stdout(), "the controller");
    let (q, _) = sim.status();
    println!(
        "{test}: controller {status}; tracking {}; findings {}; joint 6 at {:.4} rad",
        c["tracking"], c["findings"], q[5]
    );
    assert_eq!(status.code(), Some(5), "{log}");
    assert_eq!(c["stop"], "Duration", "ran to its end: {c}");
    let at_limit = number(&c, &["tracking", "position_limit_ticks"]);
    assert!(at_limit > 1000.0, "{c}");
    assert!(number(&c, &["tracking", "final_pos_err_m"]) > 0.05, "{c}");
    // The stop held joint 6 at the datasheet's limit (MuJoCo's stops give a little).
    assert!((q[5] - 0.5445).abs() < 0.01, "joint 6 at {} rad", q[5]);
    assert!(
        log.contains("WARN") && log.contains("ticks had a joint at or beyond its position limit"),
        "{log}"
    );
    let last = log.lines().last().unwrap_or_default();
    for words in [
        file.as_str(),
        "the run exceeded its [control.limits]: the tip ended",
        "the goal may lie past the joints' stops",
        "(over control.limits.max_final_position_error = 5 mm)",
    ] {
        assert!(
            last.contains(words),
            "{words:?} not in the last line: {last}"
        );
    }
    assert_eq!(c["findings"][0]["fails"], true, "{c}");
    bridge.wait_log("torque control finished", Duration::from_secs(10));
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
}

/// The README's three Franka commands (section "Swapping the plant", item "Franka FR3"), as written,
/// started at once (as pasted): franky-sim starting, the bridge waiting for it and moving
/// to the start pose, the controller waiting for the bridge; the run succeeds. Only the
/// address (another loopback one) and the prefix (the test's) differ.
#[test]
fn the_readmes_franka_commands_work_as_written() {
    let test = "fr3_readme";
    let _one = serial();
    if test_support::ext::python("franky_sim", test).is_none() {
        return;
    }
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    let section = readme
        .split("- **Franka FR3**")
        .nth(1)
        .and_then(|s| s.split("\n- **").next())
        .expect("the README's Franka item");
    let commands: Vec<Vec<String>> = section
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix("target/"))
        .map(|l| {
            format!("target/{l}")
                .replace("127.0.0.2", "127.0.0.23")
                .trim_end_matches('&')
                .split_whitespace()
                .map(str::to_owned)
                .collect()
        })
        .collect();
    assert_eq!(commands.len(), 3, "{section}");
    let (dir, prefix) = (scratch(test), prefix(test));
    let start = |words: &[String], extra: &[&str]| {
        let program = match words[0].strip_prefix("target/release/") {
            Some(binary) => bin(binary),
            None => repo(&words[0]),
        };
        let mut command = std::process::Command::new(program);
        command.args(&words[1..]).args(extra).current_dir(repo(""));
        Proc::spawn(command, &dir)
    };
    let mut sim = start(&commands[0], &[]);
    let mut bridge = start(&commands[1], &["--prefix", &prefix]);
    let began = Instant::now();
    let mut ctl = start(&commands[2], &["--prefix", &prefix]);
    let status = ctl.wait(Duration::from_secs(300));
    println!(
        "{test}: controller {status} after {:?}; bridge log:\n{}",
        began.elapsed(),
        bridge.log()
    );
    assert_eq!(
        status.code(),
        Some(0),
        "controller:\n{}\nbridge:\n{}\nsim:\n{}",
        ctl.log(),
        bridge.log(),
        sim.log()
    );
    bridge.wait_log("torque control finished", Duration::from_secs(10));
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
    sim.signal(libc::SIGINT);
    let _ = sim.wait(Duration::from_secs(15));
}

/// Latency and missed FCI cycles over 60 s of the screw scenario (twice, back to back):
/// printed, not asserted. `cargo test --release -p franka-bridge --test franky_sim --
/// --ignored --nocapture measure`.
#[test]
#[ignore = "a minute long; run by hand for the figures in FRANKA.md"]
fn measure_a_minute_of_the_screw_scenario() {
    let test = "fr3_measure";
    let Some((c, b)) = run(test, "127.0.0.19", "fr3_screw.toml", "60") else {
        return;
    };
    println!(
        "| run | controller ticks | fresh / held / missed FCI cycles | state→fresh torque p50 / p99 / p99.9 / max (µs) | state→held torque p50 / p99 (µs) | final pos (mm) / orient (mrad) | load |\n| 60 s screw (coupled) | {} | {} / {} / {} | {:.0} / {:.0} / {:.0} / {:.0} | {:.0} / {:.0} | {:.3} / {:.3} | {} |",
        c["ticks"],
        b["fci"]["fresh_cycles"],
        b["fci"]["held_cycles"],
        b["fci"]["missed_cycles"],
        number(&b, &["latency", "state_to_fresh_torque", "p50_us"]),
        number(&b, &["latency", "state_to_fresh_torque", "p99_us"]),
        number(&b, &["latency", "state_to_fresh_torque", "p999_us"]),
        number(&b, &["latency", "state_to_fresh_torque", "max_us"]),
        number(&b, &["latency", "state_to_held_torque", "p50_us"]),
        number(&b, &["latency", "state_to_held_torque", "p99_us"]),
        number(&c, &["tracking", "final_pos_err_m"]) * 1e3,
        number(&c, &["tracking", "final_orient_err_rad"]) * 1e3,
        load()
    );
}

/// Goals through the Franka bridge (issue 24, item 6): the FR3's screw scenario started
/// idle (`kind = "idle"`), the controller following the robot's clock at 1 kHz, a `rac goto`
/// of the real `rac` 5 cm up and sideways from the flange's pose at q₀: reached, the
/// flange within 1 mm and 0.01 rad of the goal 0.5 s after its `Reached` status (robot
/// time), the reference without a step.
#[test]
fn a_goto_is_reached_through_the_bridge() {
    use test_support::goals::{Run, assert_no_step, reached, said};
    let test = "fr3_goto";
    let addr = "127.0.0.31";
    let _one = serial();
    let Some(sim) = Sim::start(test, addr) else {
        return;
    };
    // The screw scenario's model of franky-sim's arm (its rotor inertia) and gains, started
    // idle: the hold scenario's soft gains on the plain URDF leave the flange 13 mm off.
    let base = repo("configs/scenarios/fr3_screw.toml");
    let text = std::fs::read_to_string(&base).unwrap();
    let screw = &text[text.find("[trajectory]").unwrap()..text.find("[control]").unwrap()];
    let scenario =
        test_support::goals::variant(test, &base, &[(screw, "[trajectory]\nkind = \"idle\"\n\n")]);
    let file = scenario.display().to_string();
    let mut bridge = bridge(test, &file, &settings(test, addr), &["--move-to-start"]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let run = Run::controller_with(
        test,
        &scenario,
        6.0,
        "100",
        &["--timing", "plant", "--plant-timeout", "20"],
    );
    let out = run.goto_when_running(&[
        "--relative",
        "0.05",
        "-0.03",
        "0.04",
        "--wait",
        "--timeout",
        "30",
    ]);
    assert_eq!(out.status.code(), Some(0), "rac goto: {}", said(&out));
    let rec = run.finish();
    bridge.wait_log("torque control finished", Duration::from_secs(10));
    assert_eq!(sim.status().1, IDLE, "the robot is not idle after the run");
    bridge.terminate();

    assert_eq!(rec.goals.len(), 1, "one goal applied");
    let (end, dp, dr) = reached(&rec, nalgebra::Vector3::new(0.05, -0.03, 0.04));
    println!("{test}: {dp} m, {dr} rad off at t = {} s", end.t);
    assert!(
        dp < 1e-3 && dr < 0.01,
        "at t = {} s: {dp} m, {dr} rad off",
        end.t
    );
    assert_no_step(&rec.rows, 0.1, 0.5);
}
