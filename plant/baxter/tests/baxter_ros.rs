//! The Baxter bridge against a real ROS 1 master (Debian's `rosmaster`), the fake Baxter
//! (`rac-fake-baxter`: the paper scenario's simulated arm behind Baxter's topics, joint
//! states at 100 Hz with all of Baxter's joints) and the real `rac-controller --timing
//! plant`: the paper scenario through controller → bridge → ROS → fake Baxter, both ways of
//! handling gravity, the fall-back to a position hold when the controller is killed, the
//! refusal of a robot that lacks the configured joints, and interoperation with rospy.
//!
//! Each test starts its own master on a free port, with a unique iceoryx2 prefix; they run
//! one at a time (real-time processes on two cores would only disturb each other). Needs
//! `rosmaster` (`.ci/run` installs it; elsewhere the tests say so and pass) and the
//! workspace's binaries (`cargo test --workspace`). Bounds are generous: this checks
//! behaviour; the figures are printed (`--nocapture`) and measured by the ignored
//! `measure_*` test.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use baxter::BaxterDriver;
use baxter::config::BridgeFile;
use baxter::msg::{JointCommand, mode};
use plant::driver::{Driver, SafeMode};
use ros1::msg::JointState;
use ros1::{NodeOptions, RosNode};
use scenario::Scenario;
use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};
use test_support::ros::{Master, have_ros};
use test_support::{Proc, bin, number, prefix, repo, scratch, summary};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

fn serial() -> MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner)
}

const RIGHT: [&str; 7] = [
    "right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2",
];

fn paper() -> String {
    repo("configs/scenarios/paper.toml").display().to_string()
}

fn bridge_config(name: &str) -> String {
    repo("configs/bridges").join(name).display().to_string()
}

fn unique() -> u64 {
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// A test's ROS master and the processes that use it.
struct Rig {
    master: Master,
    uri: String,
    dir: PathBuf,
}

impl Rig {
    fn start(test: &str) -> Self {
        let master = Master::start(&scratch(test));
        Self {
            uri: master.uri.clone(),
            dir: master.dir.clone(),
            master,
        }
    }

    fn env(&self) -> Vec<(&str, &str)> {
        self.master.env()
    }

    fn fake(&self, extra: &[&str]) -> Proc {
        let scenario = paper();
        let mut args = vec!["--scenario", &scenario];
        args.extend_from_slice(extra);
        let mut p = Proc::start(&bin("rac-fake-baxter"), &args, &self.dir, &self.env());
        p.wait_log("fake Baxter up", Duration::from_secs(30));
        p
    }

    fn bridge(&self, test: &str, config: &str, extra: &[&str]) -> Proc {
        let (scenario, prefix) = (paper(), prefix(test));
        let mut args = vec![
            "--scenario",
            &scenario,
            "--config",
            config,
            "--prefix",
            &prefix,
            "--summary-json",
        ];
        args.extend_from_slice(extra);
        Proc::start(&bin("rac-baxter-bridge"), &args, &self.dir, &self.env())
    }

    fn controller(&self, test: &str, extra: &[&str]) -> Proc {
        let (scenario, prefix) = (paper(), prefix(test));
        let mut args = vec![
            "--scenario",
            &scenario,
            "--prefix",
            &prefix,
            "--timing",
            "plant",
            "--plant-timeout",
            "10",
        ];
        args.extend_from_slice(extra);
        Proc::start(&bin("rac-controller"), &args, &self.dir, &[])
    }

    /// A ROS node in the test, watching the joint commands and the joint states.
    fn watch(&self) -> Watch {
        let node = RosNode::new(NodeOptions {
            name: format!("/test_watch_{}", unique()),
            master_uri: self.uri.clone(),
            host: "127.0.0.1".into(),
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
        })
        .unwrap();
        let commands = Arc::new(Mutex::new(Vec::new()));
        let states = Arc::new(Mutex::new(None));
        let subs = {
            let (commands, states) = (Arc::clone(&commands), Arc::clone(&states));
            let mut c = JointCommand::default();
            let mut s = JointState::default();
            vec![
                node.subscribe::<JointCommand>("/robot/limb/right/joint_command", move |b| {
                    c.decode_into(b).unwrap();
                    commands.lock().unwrap().push((Instant::now(), c.clone()));
                })
                .unwrap(),
                node.subscribe::<JointState>("/robot/joint_states", move |b| {
                    s.decode_into(b).unwrap();
                    // Only states with the whole arm: the last of them stays after the
                    // robot drops a joint.
                    if RIGHT.iter().all(|r| s.name.iter().any(|n| n == r)) {
                        *states.lock().unwrap() = Some(s.clone());
                    }
                })
                .unwrap(),
            ]
        };
        Watch {
            _node: node,
            _subs: subs,
            commands,
            states,
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        // Keep the logs of a failed test.
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

struct Watch {
    _node: RosNode,
    _subs: Vec<ros1::Subscriber>,
    commands: Arc<Mutex<Vec<(Instant, JointCommand)>>>,
    states: Arc<Mutex<Option<JointState>>>,
}

impl Watch {
    /// The right arm's (q, q̇) from the newest joint state, in chain order.
    fn right_arm(&self) -> ([f64; 7], [f64; 7]) {
        let s = self.states.lock().unwrap().clone().expect("a joint state");
        let at = |name: &str| s.name.iter().position(|n| n == name).unwrap();
        (
            RIGHT.map(|n| s.position[at(n)]),
            RIGHT.map(|n| s.velocity[at(n)]),
        )
    }

    /// The first joint command in `mode` seen after `since`, waiting until `since + within`.
    fn first_command_after(
        &self,
        since: Instant,
        mode: i32,
        within: Duration,
    ) -> Option<(Instant, JointCommand)> {
        loop {
            let found = self
                .commands
                .lock()
                .unwrap()
                .iter()
                .find(|(t, c)| *t > since && c.mode == mode)
                .cloned();
            if found.is_some() || Instant::now() > since + within {
                return found;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// A full run: fake, bridge, controller for `duration` s; returns the controller's and the
/// bridge's summaries and the fake's log.
fn paper_run(
    test: &str,
    config: &str,
    duration: &str,
    fake_args: &[&str],
    bridge_args: &[&str],
) -> (serde_json::Value, serde_json::Value, String) {
    let master = Rig::start(test);
    let mut fake = master.fake(fake_args);
    let mut bridge = master.bridge(test, &bridge_config(config), bridge_args);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let started = Instant::now();
    let mut ctl = master.controller(test, &["--duration", duration, "--summary-json"]);
    let status = ctl.wait(Duration::from_secs(120));
    let wall = started.elapsed();
    assert_eq!(status.code(), Some(0), "controller log:\n{}", ctl.log());
    let controller = summary(&ctl.stdout(), "the controller");
    fake.wait_log("mode=1", Duration::from_secs(10));
    // Past the fake's own timeouts (0.2 s), so that their effects are in its log.
    std::thread::sleep(Duration::from_millis(500));
    let status = bridge.terminate();
    assert_eq!(status.code(), Some(0), "bridge log:\n{}", bridge.log());
    let bridge_summary = summary(&bridge.stdout(), "the bridge");
    println!("{test}: {duration} s of control in {wall:?}");
    println!("{test}: controller {controller}");
    println!("{test}: bridge {bridge_summary}");
    (controller, bridge_summary, fake.log())
}

fn assert_tracks(c: &serde_json::Value, ticks_at_least: f64) {
    assert_eq!(c["stop"], "Duration", "{c}");
    assert_eq!(c["faults"], 0, "{c}");
    assert_eq!(number(c, &["rate_hz"]), 100.0, "Baxter's rate: {c}");
    assert!(number(c, &["ticks"]) >= ticks_at_least, "{c}");
    // Generous: the simulator path gives ~0.1 mm and ~1 mrad, the real Baxter ~9 mm.
    assert!(number(c, &["tracking", "rmse_pos_m"]) < 0.01, "{c}");
    assert!(number(c, &["tracking", "rmse_orient_rad"]) < 0.05, "{c}");
    assert!(number(c, &["tracking", "final_pos_err_m"]) < 0.01, "{c}");
    assert!(
        number(c, &["tracking", "final_orient_err_rad"]) < 0.05,
        "{c}"
    );
}

/// (a) The paper scenario, all 20 s, through ROS with Baxter's firmware gravity
/// compensation kept (the bridge takes the controller's G(q) back out).
#[test]
fn the_paper_scenario_tracks_through_ros_with_firmware_gravity() {
    let _one = serial();
    if !have_ros() {
        return;
    }
    let (c, b, fake) = paper_run("paper_firmware", "baxter.toml", "20", &[], &[]);
    assert_tracks(&c, 1500.0);
    assert!(
        number(&b, &["latency", "ros_in_to_ros_out", "count"]) >= 1500.0,
        "{b}"
    );
    assert!(
        number(&b, &["latency", "ros_in_to_ros_out", "p50_us"]) > 0.0,
        "{b}"
    );
    assert!(
        fake.contains("mode=3"),
        "torque mode never entered:\n{fake}"
    );
    assert!(
        !fake.contains("suppressed=true"),
        "firmware gravity: never suppressed:\n{fake}"
    );
    assert!(!fake.contains("command timeout"), "{fake}");
}

/// (a') The same with the firmware's gravity compensation suppressed (the controller's
/// G(q) goes through), starting 0.1 rad away and moved to q₀ by `--move-to-start`;
/// 8 s of the scenario (the window from 2 s on still covers the tracking).
#[test]
fn the_paper_scenario_tracks_with_gravity_suppressed_after_a_move_to_start() {
    let _one = serial();
    if !have_ros() {
        return;
    }
    let (c, _, fake) = paper_run(
        "paper_suppress",
        "baxter_suppress.toml",
        "8",
        &["--start-offset", "0.1"],
        &["--move-to-start"],
    );
    assert_tracks(&c, 600.0);
    assert!(
        fake.contains("suppressed=true"),
        "gravity compensation never suppressed:\n{fake}"
    );
    // Suppression ends with torque mode: the firmware's compensation comes back.
    assert!(fake.contains("suppressed=false"), "{fake}");
}

/// (b) `kill -9` of the controller: the bridge's watchdog switches the arm to position mode
/// (JointCommand mode 1) holding its pose, re-published at the control rate.
#[test]
fn a_killed_controller_leaves_the_arm_holding_in_position_mode() {
    let _one = serial();
    if !have_ros() {
        return;
    }
    let test = "kill_controller";
    let master = Rig::start(test);
    let mut fake = master.fake(&[]);
    let mut bridge = master.bridge(test, &bridge_config("baxter.toml"), &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let watch = master.watch();
    let mut ctl = master.controller(test, &[]);
    fake.wait_log("mode=3", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(2));
    let torque_before = watch
        .commands
        .lock()
        .unwrap()
        .iter()
        .filter(|(_, c)| c.mode == mode::TORQUE_MODE)
        .count();
    assert!(
        torque_before > 50,
        "{torque_before} torque commands seen on ROS"
    );

    ctl.signal(libc::SIGKILL);
    let killed = Instant::now();
    ctl.kill9();
    let (hold_at, _) = watch
        .first_command_after(killed, mode::POSITION_MODE, Duration::from_secs(5))
        .unwrap_or_else(|| {
            panic!(
                "no position-mode command within 5 s of the kill; bridge log:\n{}",
                bridge.log()
            )
        });
    println!(
        "{test}: position hold commanded {:?} after kill -9",
        hold_at - killed
    );
    // Held for a second: re-published at about the control rate, at the pose it was in.
    std::thread::sleep(Duration::from_secs(1));
    let (q, qd) = watch.right_arm();
    let commands = watch.commands.lock().unwrap();
    let holds: Vec<_> = commands
        .iter()
        .filter(|(t, c)| *t > hold_at && c.mode == mode::POSITION_MODE)
        .collect();
    assert!(holds.len() >= 30, "{} holds in 1 s", holds.len());
    assert!(
        !commands
            .iter()
            .any(|(t, c)| *t > hold_at && c.mode == mode::TORQUE_MODE),
        "a torque command after the hold"
    );
    let (_, last) = holds.last().unwrap();
    assert_eq!(last.names, RIGHT);
    for i in 0..7 {
        assert!(
            (last.command[i] - holds[0].1.command[i]).abs() < 1e-12,
            "the hold target moved"
        );
        assert!(
            (last.command[i] - q[i]).abs() < 0.05,
            "joint {i}: holding {} at {}",
            last.command[i],
            q[i]
        );
        assert!(
            qd[i].abs() < 0.1,
            "joint {i} still moving at {} rad/s",
            qd[i]
        );
    }
    drop(commands);
    let log = fake.log();
    assert!(
        log.contains("mode=1 why=\"command\""),
        "the fake did not get the hold:\n{log}"
    );
    assert!(
        !log.contains("command timeout"),
        "the fake fell back by its own timeout, not on the bridge's hold:\n{log}"
    );
    assert!(bridge.log().contains("COMMAND_TIMEOUT"), "{}", bridge.log());
    assert_eq!(bridge.terminate().code(), Some(0), "{}", bridge.log());
}

/// A robot that drops a joint from its joint states mid-run (as on a lost encoder board):
/// the bridge refuses the sample and holds the arm in position mode at the last good pose,
/// never at a pose made up from the incomplete sample.
#[test]
fn a_robot_that_loses_a_joint_mid_run_is_held_at_its_last_good_pose() {
    let _one = serial();
    if !have_ros() {
        return;
    }
    let test = "lose_joint";
    let master = Rig::start(test);
    let mut fake = master.fake(&["--omit", "right_w2", "--omit-after", "6"]);
    let mut bridge = master.bridge(test, &bridge_config("baxter.toml"), &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let watch = master.watch();
    let mut ctl = master.controller(test, &[]);
    fake.wait_log("mode=3", Duration::from_secs(30));
    let (hold_at, held) = watch
        .first_command_after(Instant::now(), mode::POSITION_MODE, Duration::from_secs(20))
        .unwrap_or_else(|| {
            panic!(
                "no position hold after the joint was lost; bridge log:\n{}",
                bridge.log()
            )
        });
    let (q, _) = watch.right_arm(); // the last joint state with the whole arm
    assert_eq!(held.names, RIGHT);
    for (i, (target, seen)) in held.command.iter().zip(q).enumerate() {
        assert!(
            target.is_finite() && (target - seen).abs() < 0.05,
            "joint {i}: hold at {target} while the arm was last seen at {seen}"
        );
    }
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        !watch
            .commands
            .lock()
            .unwrap()
            .iter()
            .any(|(t, c)| *t > hold_at && c.mode == mode::TORQUE_MODE),
        "a torque command after the hold"
    );
    let log = bridge.log();
    assert!(log.contains("hardware error 1"), "{log}");
    // The controller stops on the plant's fault (control fault, exit 5).
    assert_eq!(
        ctl.wait(Duration::from_secs(10)).code(),
        Some(5),
        "{}",
        ctl.log()
    );
    assert_eq!(bridge.terminate().code(), Some(0), "{log}");
}

/// The driver on its own, in this process, as the protocol side calls it: with either
/// gravity setting, commanding τ = G_model(q) (the controller's gravity term alone) makes
/// the fake arm float, so gravity is compensated exactly once (twice would push it up,
/// never would let it fall); and `wait_sample`, `read`, `write`, `enter_safe_mode`,
/// `leave_safe_mode` allocate nothing (counted on this thread).
#[test]
fn the_driver_compensates_gravity_once_and_its_loop_side_does_not_allocate() {
    const N: usize = 7;
    let _one = serial();
    if !have_ros() {
        return;
    }
    let master = Rig::start("driver");
    // The fake's 0.2 s timeouts (Baxter's) are not what this test is about, and on a busy
    // machine this thread can miss them (seen: a 3.4e-2 rad drift when a late suppression
    // let the fake's own gravity compensation back in): here they are 5 s.
    let _fake = master.fake(&["--command-timeout", "5", "--suppress-timeout", "5"]);
    let scenario = Scenario::load(Path::new(&paper())).unwrap();
    let chain = scenario.chain::<N>().unwrap();
    let q0 = scenario.initial_state::<N>().q;
    for config in ["baxter.toml", "baxter_suppress.toml"] {
        let cfg = BridgeFile::load(Path::new(&bridge_config(config))).unwrap();
        let ros = NodeOptions {
            name: format!("/test_driver_{}", unique()),
            master_uri: master.uri.clone(),
            host: "127.0.0.1".into(),
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
        };
        let mut d = BaxterDriver::<N>::connect(
            &cfg,
            ros,
            chain.clone(),
            &scenario.chain.joint_names,
            q0,
            Arc::default(),
        )
        .unwrap();
        d.enter_safe_mode(SafeMode::Hold).unwrap();
        assert!(d.wait_sample(Duration::from_secs(1)).unwrap());
        let _ = d.read();
        let (q, allocations) = test_support::alloc::count(|| {
            let mut q = q0;
            for k in 0..150 {
                assert!(d.wait_sample(Duration::from_secs(1)).unwrap(), "sample {k}");
                let r = d.read();
                q = r.measured.q;
                if k == 0 {
                    d.leave_safe_mode().unwrap();
                }
                let g = chain.dynamics(&chain.kinematics(&q)).gravity_torques();
                d.write(&g).unwrap();
            }
            d.enter_safe_mode(SafeMode::Hold).unwrap();
            for _ in 0..20 {
                assert!(d.wait_sample(Duration::from_secs(1)).unwrap());
                let _ = d.read();
            }
            q
        });
        let drift = (q - q0).amax();
        println!(
            "driver, {config}: drift {drift:.2e} rad after 1.5 s of τ = G(q), {allocations} allocations"
        );
        assert_eq!(allocations, 0, "{config}: the loop side allocated");
        assert!(
            drift < 0.02,
            "{config}: the arm drifted {drift} rad under τ = G(q)"
        );
        // Newest value wins: the last torque can be overtaken by the hold before it is sent.
        let l = d.latency();
        assert!((140..=150).contains(&l.ros_in_to_ros_out.count), "{l:?}");
    }
}

/// (c) A robot whose joint states lack configured joints is refused, naming them, with
/// exit status 3; no robot at all is exit status 4.
#[test]
fn a_robot_without_the_configured_joints_is_refused() {
    let _one = serial();
    if !have_ros() {
        return;
    }
    let test = "refusals";
    let master = Rig::start(test);
    for (omit, named) in [
        (vec!["right_w2"], vec!["right_w2"]),
        (RIGHT.to_vec(), RIGHT.to_vec()), // a left-only robot
    ] {
        let mut args = Vec::new();
        for o in &omit {
            args.extend(["--omit", o]);
        }
        let _fake = master.fake(&args);
        let started = Instant::now();
        let mut bridge = master.bridge(test, &bridge_config("baxter.toml"), &[]);
        let status = bridge.wait(Duration::from_secs(30));
        let log = bridge.log();
        println!(
            "{test}: {omit:?} omitted: refused in {:?}",
            started.elapsed()
        );
        assert_eq!(status.code(), Some(3), "{log}");
        let refusal = log
            .lines()
            .find(|l| l.contains("lacks the configured joints"))
            .unwrap_or_else(|| panic!("{log}"));
        // "… lacks the configured joints [names]: its joint states … name [all seen]".
        let lacks = refusal
            .split("configured joints ")
            .nth(1)
            .and_then(|r| r.split(": its joint states").next())
            .unwrap_or_else(|| panic!("{refusal}"));
        assert_eq!(lacks, format!("{named:?}"), "{refusal}");
        assert!(!log.contains("plant started"), "{log}");
    }
    // Nobody publishes joint states (no fake): status 4 after robot_timeout_s.
    let config = master.dir.join("short_wait.toml");
    std::fs::write(
        &config,
        "side = \"right\"\ngravity = \"firmware\"\nrobot_timeout_s = 1.0\n",
    )
    .unwrap();
    let mut bridge = master.bridge(test, &config.display().to_string(), &[]);
    let status = bridge.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(4), "{}", bridge.log());
    assert!(
        bridge
            .log()
            .contains("no joint states on /robot/joint_states")
    );
}

/// Debian's rospy reads what the fake and the bridge publish (so the md5 sums and the
/// wire format are ROS's): `rostopic echo` of the JointState, and a rospy subscriber
/// with a JointCommand class genpy builds from `plant/msg`.
#[test]
fn rospy_reads_the_joint_states_and_the_joint_commands() {
    let _one = serial();
    if !have_ros() {
        return;
    }
    let test = "rospy";
    let master = Rig::start(test);
    let _fake = master.fake(&[]);
    let mut bridge = master.bridge(test, &bridge_config("baxter.toml"), &[]);
    bridge.wait_log("plant started", Duration::from_secs(60));
    let run = |args: &[&str]| {
        let out = Command::new(args[0])
            .args(&args[1..])
            .envs(master.env())
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            out.status.success(),
            "{args:?}: {text}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        text
    };
    let echo = run(&[
        "timeout",
        "60",
        "rostopic",
        "echo",
        "-n",
        "1",
        "/robot/joint_states",
    ]);
    assert!(
        echo.contains("right_w2") && echo.contains("head_pan"),
        "{echo}"
    );

    let definition = repo("plant/baxter/msg/baxter_core_msgs/msg/JointCommand.msg");
    let script = master.dir.join("joint_command.py");
    std::fs::write(&script, ROSPY_JOINT_COMMAND).unwrap();
    let out = run(&[
        "timeout",
        "60",
        "/usr/bin/python3",
        &script.display().to_string(),
        &definition.display().to_string(),
    ]);
    assert!(
        out.contains("md5 19bfec8434dd568ab3c633d187c36f2e"),
        "{out}"
    );
    // The bridge holds the pose it found: position mode, the right arm's joints.
    assert!(
        out.contains(&format!("mode 1 names {}", RIGHT.join(","))),
        "{out}"
    );
}

/// A rospy subscriber to the joint commands, its message class built by genpy from the
/// vendored definition (genpy computes the md5 sum itself; rospy compares it with the
/// bridge's in the handshake).
const ROSPY_JOINT_COMMAND: &str = r#"
import sys, time
import genpy.dynamic, rospy
definition = open(sys.argv[1]).read()
JointCommand = genpy.dynamic.generate_dynamic("baxter_core_msgs/JointCommand", definition)["baxter_core_msgs/JointCommand"]
print("md5", JointCommand._md5sum, flush=True)
got = []
rospy.init_node("rospy_check", anonymous=True, disable_signals=True)
rospy.Subscriber("/robot/limb/right/joint_command", JointCommand, got.append)
end = time.time() + 30
while len(got) < 3 and time.time() < end:
    time.sleep(0.05)
m = got[0]
print("mode", m.mode, "names", ",".join(m.names), "command", ",".join(repr(x) for x in m.command), flush=True)
rospy.signal_shutdown("done")
"#;

/// The measurements of the README ("Running on a real Baxter"): the paper scenario (20 s) through ROS with
/// each gravity setting, and through the simulator process (`rac-plant`) at the same
/// 100 Hz, plant-clocked; prints the tracking figures and the bridge's latency.
/// `cargo test --release -p plant --test baxter_ros -- --ignored --nocapture`
#[test]
#[ignore = "a measurement (about a minute): run it by name"]
fn measure_paper_scenario_through_ros_and_the_simulator() {
    let _one = serial();
    if !have_ros() {
        return;
    }
    let mut rows = Vec::new();
    for (name, config) in [
        ("ROS, firmware gravity", "baxter.toml"),
        ("ROS, gravity suppressed", "baxter_suppress.toml"),
    ] {
        let (c, b, _) = paper_run("measure", config, "20", &[], &[]);
        rows.push((name, c, Some(b)));
    }
    // The simulator process at Baxter's rate, plant-clocked, like the ROS path.
    let dir = scratch("measure_sim");
    let (scenario, prefix) = (paper(), prefix("measure_sim"));
    let mut sim = Proc::start(
        &bin("rac-plant"),
        &[
            "--scenario",
            &scenario,
            "--prefix",
            &prefix,
            "--sensor-rate-hz",
            "100",
        ],
        &dir,
        &[],
    );
    sim.wait_log("plant started", Duration::from_secs(30));
    let mut ctl = Proc::start(
        &bin("rac-controller"),
        &[
            "--scenario",
            &scenario,
            "--prefix",
            &prefix,
            "--timing",
            "plant",
            "--duration",
            "20",
            "--summary-json",
        ],
        &dir,
        &[],
    );
    assert_eq!(ctl.wait(Duration::from_secs(120)).code(), Some(0));
    rows.push((
        "simulator process (rac-plant)",
        summary(&ctl.stdout(), "the controller"),
        None,
    ));
    sim.terminate();
    println!(
        "\n| path (100 Hz, --timing plant) | pos RMSE / std (mm) | orient RMSE / std (mrad) | final pos (mm) / orient (mrad) | state→torque p50 / p99 (µs) | ROS in→out p50 / p99 (µs) |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, c, b) in rows {
        let t = |k: &str| number(&c, &["tracking", k]) * 1e3;
        let ros = b.map_or("—".into(), |b| {
            format!(
                "{:.0} / {:.0}",
                number(&b, &["latency", "ros_in_to_ros_out", "p50_us"]),
                number(&b, &["latency", "ros_in_to_ros_out", "p99_us"])
            )
        });
        println!(
            "| {name} | {:.3} / {:.3} | {:.3} / {:.3} | {:.4} / {:.4} | {:.0} / {:.0} | {ros} |",
            t("rmse_pos_m"),
            t("std_pos_m"),
            t("rmse_orient_rad"),
            t("std_orient_rad"),
            t("final_pos_err_m"),
            t("final_orient_err_rad"),
            number(&c, &["state_to_torque_us", "p50"]),
            number(&c, &["state_to_torque_us", "p99"]),
        );
    }
}
