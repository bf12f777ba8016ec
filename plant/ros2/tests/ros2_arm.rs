//! `rac-ros2-bridge` against an independent DDS: the fake ros2_control arm
//! (`tests/fake_arm.py`: MuJoCo physics on the scenario's URDF behind Cyclone DDS, joint
//! states at 500 Hz, efforts as a `forward_command_controller` takes them) and the real,
//! unchanged `rac-controller --timing plant`: the paper scenario to the end, the joint
//! names mapped by name (shuffled, extra joints) and a missing one refused, a controller
//! slower than the robot (held efforts flagged), silent joint states (fault, then exit
//! status 4), a killed controller (the configured safe effort: damping to rest, or zero on
//! a robot that compensates its own gravity), and the driver's loop side allocation-free.
//!
//! Each test makes its own network namespace (`ip netns`, root) with only a loopback
//! interface, multicast routed to it, so DDS discovery never leaves the machine, and runs
//! the three processes inside it with a unique iceoryx2 prefix; the tests run one at a
//! time (500 Hz Python and two real-time processes on two cores would only disturb each
//! other). Needs root, `ip`, and `tools/setup`'s Python with `cyclonedds` and `mujoco`;
//! without them the tests say so and pass, except under `CI=true`. Bounds are generous:
//! this checks behaviour, the figures are printed (`--nocapture`) and measured by
//! `plant/ros2/bench/latency.sh`.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};
use test_support::netns::Netns;
use test_support::{Proc, bin, number, repo, scratch, summary};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

fn serial() -> MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner)
}

const RIGHT: [&str; 7] = [
    "right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2",
];

/// The paper scenario's q₀ (configs/scenarios/paper.toml).
const Q0: &str = "-0.3321068405771921,-0.7317088358213424,-0.5357427901689807,1.1297768502776073,0.29107285450125725,1.0684176187621908,-1.6455778902040776";

/// The settings of these tests: the shipped file's keys, made tolerant of this loaded
/// machine's stalls (a 100 ms state timeout, a 40 ms watchdog, ± 50 % rate: the fake
/// arm, Python at 500 Hz, published at 346 Hz on a 2-core host under a load of 9).
fn settings(dir: &Path, name: &str, gravity: &str, safe: &str, extra: &str) -> PathBuf {
    let text = format!(
        "sensor_rate_hz = 500.0\nrate_tolerance = 0.5\ngravity = \"{gravity}\"\n\
         command_timeout_periods = 20\nstate_timeout_s = 0.1\nlost_timeout_s = 1.0\n\
         robot_timeout_s = 10.0\n{extra}\n[safe]\n{safe}\n"
    );
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).expect("settings file");
    file
}

/// A test's namespace, files and processes.
struct Rig {
    ns: Netns,
    python: PathBuf,
    dir: PathBuf,
    prefix: String,
    test: String,
}

impl Rig {
    fn start(test: &str) -> Option<Self> {
        let python = test_support::ext::python("cyclonedds, mujoco", test)?;
        let ns = Netns::make(test)?;
        Some(Self {
            ns,
            python,
            dir: scratch(test),
            prefix: test_support::prefix(test),
            test: test.into(),
        })
    }

    fn fake(&self, extra: &[&str]) -> Proc {
        let script = repo("plant/ros2/tests/fake_arm.py").display().to_string();
        let urdf = repo("configs/robots/baxter/baxter.urdf")
            .display()
            .to_string();
        let joints = RIGHT.join(",");
        // `=`: the value starts with a minus sign.
        let q0 = format!("--q0={Q0}");
        let mut args = vec![
            "-u",
            script.as_str(),
            "--urdf",
            &urdf,
            "--joints",
            &joints,
            &q0,
        ];
        args.extend_from_slice(extra);
        Proc::spawn(self.ns.command(&self.python, &args), &self.dir)
    }

    fn bridge(&self, settings: &Path, extra: &[&str]) -> Proc {
        let scenario = repo("configs/scenarios/paper.toml").display().to_string();
        let settings = settings.display().to_string();
        let mut args = vec![
            "--scenario",
            &scenario,
            "--config",
            &settings,
            "--prefix",
            &self.prefix,
            "--summary-json",
        ];
        args.extend_from_slice(extra);
        Proc::spawn(self.ns.command(&bin("rac-ros2-bridge"), &args), &self.dir)
    }

    fn controller(&self, extra: &[&str]) -> Proc {
        let scenario = repo("configs/scenarios/paper.toml").display().to_string();
        let mut args = vec![
            "--scenario",
            &scenario,
            "--timing",
            "plant",
            "--prefix",
            &self.prefix,
            "--max-state-age-periods",
            "50",
            "--summary-json",
        ];
        args.extend_from_slice(extra);
        Proc::spawn(self.ns.command(&bin("rac-controller"), &args), &self.dir)
    }

    /// The fake arm's CSV of the efforts it received: (time [s], q, q̇, effort) per row.
    fn efforts(&self, file: &Path) -> Vec<Row> {
        self.efforts_or_states(file, true)
    }

    /// The fake arm's CSV of efforts (time, latency, q, q̇, effort) or of the states it
    /// published (time, q, q̇; the effort then 0).
    fn efforts_or_states(&self, file: &Path, efforts: bool) -> Vec<Row> {
        let text = std::fs::read_to_string(file).expect("the fake arm's log");
        let skip = if efforts { 2 } else { 1 };
        text.lines()
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
                let arr = |k: usize| -> [f64; 7] {
                    core::array::from_fn(|i| v.get(skip + 7 * k + i).copied().unwrap_or(0.0))
                };
                (v[0], arr(0), arr(1), arr(2))
            })
            .collect()
    }

    fn log_file(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{}-{name}", self.test))
    }
}

/// (time [s], q, q̇, effort) of one row of the fake arm's logs.
type Row = (f64, [f64; 7], [f64; 7], [f64; 7]);

/// The bridge's damp law on the paper's chain with a settings file's gains, computed here
/// from the same model: clamp(G(q) − (a/T)·H(q)·q̇) [N·m].
struct DampLaw {
    chain: model::Chain<7>,
    gains: ros2_bridge::gains::Gains,
    effort: plant::safe::EffortLimits<7>,
}

impl DampLaw {
    fn new(settings: &Path) -> Self {
        let scenario = scenario::Scenario::load(&repo("configs/scenarios/paper.toml"))
            .expect("the paper scenario");
        let chain = scenario.chain::<7>().expect("its chain");
        let cfg = ros2_bridge::config::BridgeFile::load(settings).expect("the settings");
        let effort = plant::safe::EffortLimits::from_limits(&chain.limits());
        Self {
            chain,
            gains: ros2_bridge::gains::Gains::of(&cfg),
            effort,
        }
    }

    fn effort(&self, q: &[f64; 7], qd: &[f64; 7]) -> [f64; 7] {
        let (q, qd) = (nalgebra::SVector::from(*q), nalgebra::SVector::from(*qd));
        let kin = self.chain.kinematics(&q);
        let d = self.chain.dynamics(&kin);
        let tau = self.gains.damp(&qd, &d.gravity_torques(), &d.mass_matrix());
        self.effort.clamp(&tau).into()
    }
}

fn vec7(v: &serde_json::Value) -> [f64; 7] {
    core::array::from_fn(|i| v[i].as_f64().unwrap_or_else(|| panic!("{v}")))
}

fn max_abs_diff(a: &[f64; 7], b: &[f64; 7]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The paper scenario, all 20 s of control time, controller → iceoryx2 → bridge → DDS →
/// the fake arm and back, tracking (RMSE over t ∈ (2, 20] s) within 5 mm and 0.05 rad:
/// measured 1.1 mm and 0.012 rad under load, the fake arm's URDF joint damping being
/// outside the controller's model (the project's simulator: 7.5e-5 m and 6.6e-4 rad; the
/// paper's real Baxter: 8.9 mm and 0.185 rad).
#[test]
fn the_paper_scenario_runs_to_the_end_through_ros2() {
    let _one = serial();
    let Some(rig) = Rig::start("paper") else {
        return;
    };
    let settings = settings(&rig.dir, "paper", "controller", "behaviour = \"damp\"", "");
    let mut fake = rig.fake(&[]);
    let mut bridge = rig.bridge(&settings, &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let started = Instant::now();
    let mut ctl = rig.controller(&["--duration", "20"]);
    let status = ctl.wait(Duration::from_secs(180));
    let wall = started.elapsed();
    assert_eq!(status.code(), Some(0), "controller log:\n{}", ctl.log());
    let c = summary(&ctl.stdout(), "the controller");
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
    let b = summary(&bridge.stdout(), "the bridge");
    assert_eq!(fake.terminate().code(), Some(0), "{}", fake.log());
    let f = summary(&fake.stdout(), "the fake arm");
    println!("paper: 20 s of control in {wall:?}\ncontroller {c}\nbridge {b}\nfake arm {f}");
    assert_eq!(c["stop"], "Duration", "{c}");
    assert_eq!(c["faults"], 0, "{c}");
    assert_eq!(number(&c, &["rate_hz"]), 500.0, "the robot's rate: {c}");
    assert!(number(&c, &["ticks"]) >= 10_000.0, "{c}");
    assert!(number(&c, &["tracking", "rmse_pos_m"]) < 5e-3, "{c}");
    assert!(number(&c, &["tracking", "rmse_orient_rad"]) < 0.05, "{c}");
    assert!(number(&c, &["tracking", "final_pos_err_m"]) < 5e-3, "{c}");
    assert!(
        number(&c, &["tracking", "final_orient_err_rad"]) < 0.05,
        "{c}"
    );
    // Every controller torque went out on DDS, and the fake arm took every effort.
    assert!(
        number(&b, &["latency", "ros_in_to_ros_out", "count"]) >= 9_000.0,
        "{b}"
    );
    assert_eq!(number(&b, &["ros", "write_errors"]), 0.0, "{b}");
    assert_eq!(number(&b, &["ros", "faulty"]), 0.0, "{b}");
    assert_eq!(number(&f, &["rejected"]), 0.0, "{f}");
    assert!(
        number(&f, &["efforts"]) >= 0.9 * number(&c, &["ticks"]),
        "{f}"
    );
}

/// The joint states in a shuffled order with eight extra (welded) joints: the bridge picks
/// the chain's joints by name and the arm tracks; without `right_e1` the bridge refuses the
/// robot at start, naming the joint (exit status 3); with no robot at all, 4.
#[test]
fn joint_names_are_mapped_by_name_and_a_missing_joint_is_refused() {
    let _one = serial();
    let Some(rig) = Rig::start("names") else {
        return;
    };
    let settings = settings(&rig.dir, "names", "controller", "behaviour = \"damp\"", "");
    let mut fake = rig.fake(&["--shuffle", "--extra-joints"]);
    let mut bridge = rig.bridge(&settings, &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = rig.controller(&["--duration", "4"]);
    assert_eq!(
        ctl.wait(Duration::from_secs(60)).code(),
        Some(0),
        "{}",
        ctl.log()
    );
    let c = summary(&ctl.stdout(), "the controller");
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
    let b = summary(&bridge.stdout(), "the bridge");
    let _ = fake.terminate();
    println!("names: controller {c}\nbridge {b}");
    assert!(number(&c, &["tracking", "final_pos_err_m"]) < 5e-3, "{c}");
    assert!(
        number(&c, &["tracking", "final_orient_err_rad"]) < 0.05,
        "{c}"
    );
    assert_eq!(number(&b, &["ros", "faulty"]), 0.0, "{b}");
    assert!(fake.log().contains("15 names"), "{}", fake.log());

    let mut fake = rig.fake(&["--shuffle", "--extra-joints", "--omit", "right_e1"]);
    let mut bridge = rig.bridge(&settings, &[]);
    let status = bridge.wait(Duration::from_secs(30));
    let log = bridge.log();
    assert_eq!(status.code(), Some(3), "{log}");
    assert!(
        log.contains("the robot lacks the scenario's joints [\"right_e1\"]"),
        "{log}"
    );
    assert!(log.contains("\"left_w2\""), "the names seen: {log}");
    let _ = fake.terminate();

    let short = settings.with_file_name("short.toml");
    let text = std::fs::read_to_string(&settings)
        .unwrap()
        .replace("robot_timeout_s = 10.0", "robot_timeout_s = 1.0");
    std::fs::write(&short, text).unwrap();
    let mut alone = rig.bridge(&short, &[]);
    let status = alone.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(4), "{}", alone.log());
    assert!(alone.log().contains("no joint states on /joint_states"));
}

/// A robot faster than the controller: the controller on its own 200 Hz clock, the arm's
/// joint states at 500 Hz. Each state is still one state; those after a period that ran on
/// the previous effort are flagged `COMMAND_HELD` (about three in five), and the arm tracks.
#[test]
fn a_robot_faster_than_the_controller_gets_held_efforts_flagged() {
    let _one = serial();
    let Some(rig) = Rig::start("held") else {
        return;
    };
    let settings = settings(
        &rig.dir,
        "held",
        "controller",
        "behaviour = \"damp\"",
        "control_period_s = 0.005",
    );
    let mut fake = rig.fake(&[]);
    let mut bridge = rig.bridge(&settings, &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let scenario = repo("configs/scenarios/paper.toml").display().to_string();
    let args = [
        "--scenario",
        scenario.as_str(),
        "--prefix",
        &rig.prefix,
        "--max-state-age-periods",
        "50",
        "--duration",
        "4",
        "--summary-json",
    ];
    let mut ctl = Proc::spawn(rig.ns.command(&bin("rac-controller"), &args), &rig.dir);
    assert_eq!(
        ctl.wait(Duration::from_secs(60)).code(),
        Some(0),
        "{}",
        ctl.log()
    );
    let c = summary(&ctl.stdout(), "the controller");
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
    let b = summary(&bridge.stdout(), "the bridge");
    let _ = fake.terminate();
    println!("held: controller {c}\nbridge {b}");
    assert_eq!(number(&c, &["rate_hz"]), 200.0, "{c}");
    assert!(number(&c, &["tracking", "final_pos_err_m"]) < 5e-3, "{c}");
    assert!(
        number(&c, &["tracking", "final_orient_err_rad"]) < 0.05,
        "{c}"
    );
    let held = number(&b, &["held_states"]) / number(&b, &["states"]);
    assert!((0.3..0.9).contains(&held), "held {held}: {b}");
    assert!(number(&c, &["held_states"]) > 0.0, "{c}");
}

/// Joint states that stop mid-run: the bridge's safe state within the state timeout, the
/// controller faults (exit 5, the plant's `DRIVER_ERROR`), the bridge leaves the
/// stateless effort (G at the last pose, the arm's gravity being the controller's) and
/// exits with status 4 after `lost_timeout_s`.
#[test]
fn silent_joint_states_fault_the_run_and_the_bridge_exits_robot_lost() {
    let _one = serial();
    let Some(rig) = Rig::start("silent") else {
        return;
    };
    let settings = settings(&rig.dir, "silent", "controller", "behaviour = \"damp\"", "");
    let csv = rig.log_file("efforts.csv");
    let csv_arg = csv.display().to_string();
    let mut fake = rig.fake(&["--log", &csv_arg]);
    let mut bridge = rig.bridge(&settings, &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = rig.controller(&["--duration", "20"]);
    bridge.wait_log("a controller claimed the plant", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(2));
    fake.signal(libc::SIGUSR1);
    let silent_at = Instant::now();
    let ctl_status = ctl.wait(Duration::from_secs(10));
    assert_eq!(ctl_status.code(), Some(5), "{}", ctl.log());
    let c = summary(&ctl.stdout(), "the controller");
    assert!(
        c["stop"].as_str().unwrap_or("").contains("PlantFault"),
        "{c}"
    );
    let status = bridge.wait(Duration::from_secs(10));
    let lost_after = silent_at.elapsed();
    assert_eq!(status.code(), Some(4), "{}", bridge.log());
    assert!(
        bridge.log().contains("the robot was lost"),
        "{}",
        bridge.log()
    );
    assert!(
        lost_after >= Duration::from_millis(900),
        "lost after {lost_after:?}"
    );
    assert_eq!(fake.terminate().code(), Some(0), "{}", fake.log());
    let f = summary(&fake.stdout(), "the fake arm");
    println!("silent: bridge exited {lost_after:?} after the joint states stopped\nfake arm {f}");
    // The last effort is G_model at the last pose the bridge saw, which is the last one
    // published: MuJoCo's G there, to the models' agreement.
    let last = vec7(&f["final"]["effort"]);
    let g = vec7(&f["last_published"]["gravity"]);
    assert!(max_abs_diff(&last, &g) < 1e-6, "effort {last:?}, G {g:?}");
    let rows = rig.efforts(&csv);
    assert!(rows.len() > 200, "{} efforts", rows.len());
}

/// A controller killed mid-run: after the watchdog (20 periods), the bridge's damping,
/// τ = G(q) − (a/T)·H(q)·q̇ (the default a = 0.25), brings the arm to rest and holds it against gravity (MuJoCo's
/// G, to the models' agreement); on a robot that compensates its own gravity, `zero`
/// publishes exactly zero effort. A run before the kill shows τ − G_model(q) going out
/// with gravity = "robot" (the arm tracks).
#[test]
fn a_killed_controller_leaves_the_configured_safe_effort() {
    let _one = serial();
    let Some(rig) = Rig::start("killed") else {
        return;
    };
    // Damping to rest (the default D), gravity from the controller's model.
    let damp = settings(&rig.dir, "damp", "controller", "behaviour = \"damp\"", "");
    let (csv, states_csv) = (rig.log_file("damp.csv"), rig.log_file("states.csv"));
    let (csv_arg, states_arg) = (csv.display().to_string(), states_csv.display().to_string());
    let mut fake = rig.fake(&["--log", &csv_arg, "--states-log", &states_arg]);
    let mut bridge = rig.bridge(&damp, &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = rig.controller(&["--duration", "20"]);
    bridge.wait_log("a controller claimed the plant", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(2));
    ctl.kill9();
    let killed_at = Instant::now();
    bridge.wait_log("entered the safe state", Duration::from_secs(5));
    std::thread::sleep(Duration::from_secs(3));
    let since_kill = killed_at.elapsed().as_secs_f64();
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
    let b = summary(&bridge.stdout(), "the bridge");
    let f = fake.stdout_after_terminate();
    println!("killed, damp: bridge {b}\nfake arm {f}");
    // SAFE_STATE | SAFE_DAMP, COMMAND_TIMEOUT.
    assert_eq!(number(&b, &["last_status"]) as u32 & 0b101, 0b101, "{b}");
    assert_eq!(number(&b, &["last_faults"]), 1.0, "{b}");
    let qd = vec7(&f["final"]["qd"]);
    assert!(qd.iter().all(|v| v.abs() < 1e-3), "not at rest: {qd:?}");
    // The bridge exited last with the stateless effort, G_model at the last pose: MuJoCo's
    // G there, to the models' agreement.
    let last = vec7(&f["final"]["effort"]);
    let g = vec7(&f["last_published"]["gravity"]);
    assert!(max_abs_diff(&last, &g) < 1e-6, "effort {last:?}, G {g:?}");
    // Every safe effort is exactly clamp(G(q) − (a/T)·H(q)·q̇) of a joint state the arm
    // published just before (which one depends on the delays).
    let law = DampLaw::new(&damp);
    let states = rig.efforts_or_states(&states_csv, false);
    let efforts = rig.efforts(&csv);
    let end = efforts.last().expect("efforts").0;
    let safe: Vec<_> = efforts[..efforts.len() - 1]
        .iter()
        .filter(|r| r.0 > end - since_kill + 0.2)
        .collect();
    assert!(safe.len() > 200, "{} safe efforts", safe.len());
    for (t, _, _, effort) in &safe {
        let recent = states.iter().filter(|s| s.0 <= *t && s.0 > t - 0.2);
        let best = recent
            .map(|s| max_abs_diff(effort, &law.effort(&s.1, &s.2)))
            .fold(f64::INFINITY, f64::min);
        assert!(
            best < 1e-9,
            "effort at {t} s: {effort:?} is no state's damp law ({best})"
        );
    }

    // Zero effort on a robot that compensates its own gravity; the bridge sends τ − G.
    let zero = settings(
        &rig.dir,
        "zero",
        "robot",
        "behaviour = \"zero\"",
        "start_tolerance_rad = 0.0",
    );
    let csv = rig.log_file("zero.csv");
    let csv_arg = csv.display().to_string();
    let mut fake = rig.fake(&["--gravity-compensation", "--log", &csv_arg]);
    let mut bridge = rig.bridge(&zero, &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let mut ctl = rig.controller(&["--duration", "3"]);
    assert_eq!(
        ctl.wait(Duration::from_secs(60)).code(),
        Some(0),
        "{}",
        ctl.log()
    );
    let c = summary(&ctl.stdout(), "the controller");
    println!("killed, zero: the run before, controller {c}");
    assert!(number(&c, &["tracking", "final_pos_err_m"]) < 5e-3, "{c}");
    assert!(
        number(&c, &["tracking", "final_orient_err_rad"]) < 0.05,
        "{c}"
    );
    let mut ctl = rig.controller(&["--duration", "20"]);
    std::thread::sleep(Duration::from_secs(2));
    ctl.kill9();
    let killed_at = Instant::now();
    bridge.wait_log("COMMAND_TIMEOUT", Duration::from_secs(5));
    std::thread::sleep(Duration::from_secs(2));
    // The bridge's last effort (at its exit) is about this long after the kill.
    let since_kill = killed_at.elapsed().as_secs_f64();
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
    let f = fake.stdout_after_terminate();
    println!("killed, zero: fake arm {f}");
    let rows = rig.efforts(&csv);
    let end = rows.last().expect("efforts").0;
    let after: Vec<_> = rows
        .iter()
        .filter(|r| r.0 > end - since_kill + 0.5)
        .collect();
    assert!(
        after.len() > 100,
        "{} efforts from 0.5 s after the kill",
        after.len()
    );
    assert!(
        after.iter().all(|r| r.3 == [0.0; 7]),
        "nonzero safe effort: {:?}",
        after.iter().find(|r| r.3 != [0.0; 7])
    );
}

trait TerminateSummary {
    /// SIGTERM, the exit status checked, and the JSON summary on stdout.
    fn stdout_after_terminate(&mut self) -> serde_json::Value;
}

impl TerminateSummary for Proc {
    fn stdout_after_terminate(&mut self) -> serde_json::Value {
        assert_eq!(self.terminate().code(), Some(0), "{}", self.log());
        summary(&self.stdout(), "the fake arm")
    }
}

/// The driver in this process, as the protocol side calls it, against the fake arm:
/// commanding τ = G_model(q) (the controller's gravity term alone) makes the arm float, so
/// gravity is compensated once; and `wait_sample`, `read`, `write`, `enter_safe_mode`,
/// `leave_safe_mode` allocate nothing (counted on this thread; decoding and publishing
/// run on the driver's own threads).
#[test]
fn the_drivers_loop_side_does_not_allocate_and_gravity_is_compensated_once() {
    use plant::driver::{Driver, SafeMode};
    let _one = serial();
    let Some(rig) = Rig::start("driver") else {
        return;
    };
    let settings = settings(&rig.dir, "driver", "controller", "behaviour = \"damp\"", "");
    let mut fake = rig.fake(&[]);
    rig.ns.enter_this_thread();
    let scenario = scenario::Scenario::load(&repo("configs/scenarios/paper.toml"))
        .expect("the paper scenario");
    let chain = scenario.chain::<7>().expect("its chain");
    let q0 = scenario.initial_state::<7>().q;
    let cfg = ros2_bridge::config::BridgeFile::load(&settings).expect("the settings");
    let mut d = ros2_bridge::Ros2Driver::<7>::connect(
        &cfg,
        chain.clone(),
        &scenario.chain.joint_names,
        q0,
        ros2_bridge::gains::Gains::of(&cfg),
    )
    .expect("the driver");
    let second = Duration::from_secs(1);
    d.enter_safe_mode(SafeMode::Damp).unwrap();
    assert!(d.wait_sample(second).unwrap());
    let _ = d.read();
    let (q, allocations) = test_support::alloc::count(|| {
        let mut q = q0;
        for k in 0..300 {
            assert!(d.wait_sample(second).unwrap(), "sample {k}");
            q = d.read().measured.q;
            if k == 0 {
                d.leave_safe_mode().unwrap();
            }
            let g = chain.dynamics(&chain.kinematics(&q)).gravity_torques();
            d.write(&g).unwrap();
        }
        d.enter_safe_mode(SafeMode::Hold).unwrap();
        for _ in 0..50 {
            assert!(d.wait_sample(second).unwrap());
            let _ = d.read();
        }
        q
    });
    let drift = (q - q0).amax();
    let l = d.link().latency();
    println!(
        "driver: drift {drift:.2e} rad after 300 states of τ = G(q), {allocations} allocations, {l:?}"
    );
    assert_eq!(allocations, 0, "the loop side allocated");
    assert!(drift < 0.02, "the arm drifted {drift} rad under τ = G(q)");
    // Newest wins: a torque can be overtaken by the next before the writer sends it.
    assert!((200..=300).contains(&l.ros_in_to_ros_out.count), "{l:?}");
    drop(d);
    let f = fake.stdout_after_terminate();
    println!("driver: fake arm {f}");
    // The arm was released (its brakes let go at the first effort) and took them all.
    assert!(number(&f, &["efforts"]) >= 250.0, "{f}");
}
