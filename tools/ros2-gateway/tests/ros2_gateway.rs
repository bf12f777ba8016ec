//! `rac-ros2-gateway` against an independent DDS: a ROS 2 goal client and observer on
//! Cyclone DDS (`tests/ros2_goal_client.py`, ROS 2's naming and XCDR1) drives the real,
//! unchanged `rac-controller` on the project's simulator (`rac-plant`,
//! `configs/scenarios/paper_idle.toml`) through the gateway: a goal in a frame the
//! gateway refuses, a `PoseStamped` `MoveTo` in the base frame, a `PoseArray` of two
//! waypoints out and back, a `stop`, then a stream of `PoseStamped` setpoints at about
//! 50 Hz along 2 cm; each goal's statuses come back on the status topic,
//! and `/tf`, `/tf_static`, the tip's poses, the tracking error and `/diagnostics` are
//! decoded by Python under their ROS 2 type names.
//!
//! The four processes run in a network namespace of the test's own (`ip netns`, root: a
//! loopback interface only, multicast routed to it), so DDS discovery never leaves the
//! machine, with a unique iceoryx2 prefix. Needs root, `ip` and `tools/setup`'s Python with
//! `cyclonedds`; without them the test says so and passes, except under `CI=true`.
//! (The namespace helper is the one of `plant/ros2/tests/ros2_arm.rs`; test-support could
//! hold it for both.) The stream once ran away in every run (setpoints slower than the
//! controller's prediction horizon; fixed in `controller/src/plan/stream.rs`): this test
//! holds it to its 2 cm.

use std::path::PathBuf;
use std::time::Duration;
use test_support::netns::Netns;
use test_support::{Proc, bin, number, repo, scratch, summary};

fn idle() -> PathBuf {
    repo("configs/scenarios/paper_idle.toml")
}

/// The links `/tf` must carry (the chain joints' children) and `/tf_static` (every
/// other joint's), from the URDF itself.
fn expected_frames() -> (Vec<String>, usize) {
    let s = scenario::Scenario::load(&idle()).expect("the idle scenario");
    let robot = urdf_rs::read_file(&s.chain.file).expect("the URDF");
    let moving: Vec<String> = s
        .chain
        .joint_names
        .iter()
        .map(|n| {
            robot
                .joints
                .iter()
                .find(|j| j.name == *n)
                .expect("a chain joint")
                .child
                .link
                .clone()
        })
        .collect();
    let fixed = robot.joints.len() - moving.len();
    (moving, fixed)
}

fn states(v: &serde_json::Value) -> Vec<&str> {
    v["states"]
        .as_array()
        .unwrap_or_else(|| panic!("no states in {v}"))
        .iter()
        .map(|s| s.as_str().unwrap_or("?"))
        .collect()
}

/// A ROS 2 client moves the arm through the gateway and sees every status; `/tf` and the
/// other outputs arrive under ROS 2's type names and agree with each other.
#[test]
fn a_ros2_client_moves_the_arm_and_sees_the_run() {
    const TEST: &str = "gateway";
    let Some(python) = test_support::ext::python("cyclonedds", TEST) else {
        return;
    };
    let Some(ns) = Netns::make(TEST) else {
        return;
    };
    let dir = scratch(TEST);
    let prefix = test_support::prefix(TEST);
    let scenario = idle().display().to_string();
    let p = prefix.as_str();
    let run = |name: &str, args: &[&str]| Proc::spawn(ns.command(&bin(name), args), &dir);
    let _plant = run(
        "rac-plant",
        &[
            "--scenario",
            &scenario,
            "--prefix",
            p,
            "--command-timeout-periods",
            "20",
        ],
    );
    let mut ctl = run(
        "rac-controller",
        &[
            "--scenario",
            &scenario,
            "--prefix",
            p,
            "--max-state-age-periods",
            "20",
            "--duration",
            "120",
        ],
    );
    ctl.wait_log("control running", Duration::from_secs(60));
    let mut gw = run(
        "rac-ros2-gateway",
        &["--scenario", &scenario, "--prefix", p, "--summary-json"],
    );
    gw.wait_log("gateway up", Duration::from_secs(30));
    let script = repo("tools/ros2-gateway/tests/ros2_goal_client.py");
    let mut client = Proc::spawn(
        ns.command(
            &python,
            &[
                "-u",
                &script.display().to_string(),
                "--timeout",
                "60",
                "--stream",
            ],
        ),
        &dir,
    );
    let status = client.wait(Duration::from_secs(300));
    assert_eq!(status.code(), Some(0), "client log:\n{}", client.log());
    let c = summary(&client.stdout(), "the ROS 2 client");
    assert_eq!(gw.terminate().code(), Some(0), "gateway log:\n{}", gw.log());
    let g = summary(&gw.stdout(), "the gateway");
    println!("client {c}\ngateway {g}");
    assert_eq!(c["ok"], true, "{c}\nclient log:\n{}", client.log());
    assert_eq!(c["start"]["frame"], "base", "{c}");

    // The frame the gateway refuses: the reason names it and the two it accepts.
    let refusal = c["refusal"]["message"]
        .as_str()
        .unwrap_or_else(|| panic!("no refusal: {c}"));
    assert!(
        refusal.contains("'world'")
            && refusal.contains("'base'")
            && refusal.contains("'right_hand'"),
        "{refusal}"
    );

    // The MoveTo: accepted, active, reached; the arm at the goal (the controller tracks
    // to about 1e-4 m in the simulator: 2 mm is generous).
    let m = &c["move_to"];
    let s = states(m);
    assert_eq!(s.first(), Some(&"Accepted"), "{m}");
    assert!(s.contains(&"Active"), "{m}");
    assert_eq!(s.last(), Some(&"Reached"), "{m}");
    assert!(number(m, &["position_error_m"]) < 2e-3, "{m}");
    assert!(number(m, &["orientation_error_rad"]) < 1e-2, "{m}");

    // The waypoints, out and back: reached, through both, the arm back at the start.
    let w = &c["waypoints"];
    assert_eq!(states(w).last(), Some(&"Reached"), "{w}");
    let through: Vec<u64> = w["waypoints_seen"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(serde_json::Value::as_u64)
        .collect();
    assert!(through.contains(&1) && through.contains(&2), "{w}");
    assert!(number(w, &["position_error_m"]) < 2e-3, "{w}");
    assert!(number(w, &["orientation_error_rad"]) < 1e-2, "{w}");

    // `stop`: a goal of its own, reached at rest.
    assert_eq!(states(&c["stop"]).last(), Some(&"Reached"), "{c}");
    assert_eq!(c["stop"]["kind_final"]["goal_id"], 3, "{c}");

    // The stream: 50 setpoints 0.4 mm apart, then none: the controller ends it on its
    // timeout and holds the last setpoint; the reference never strays beyond the 2 cm the
    // setpoints span (it went 0.16-0.28 m, and the wrist to 400 rad/s, before the fix).
    let st = &c["stream"];
    assert_eq!(states(st).last(), Some(&"Aborted"), "{st}");
    assert!(st["final"].to_string().contains("StreamTimeout"), "{st}");
    assert!(
        number(st, &["desired_farthest_from_start_m"]) < 0.025,
        "{st}"
    );
    assert!(number(st, &["position_error_m"]) < 2e-3, "{st}");
    assert!(number(st, &["orientation_error_rad"]) < 1e-2, "{st}");

    // /tf carries every chain link, /tf_static every other joint's; composed from the
    // tip link up to the base link they are the tip pose the gateway publishes.
    let (moving, fixed) = expected_frames();
    let children: Vec<&str> = c["tf_children"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    for link in &moving {
        assert!(
            children.contains(&link.as_str()),
            "{link} not on /tf: {children:?}"
        );
    }
    assert_eq!(
        c["tf_static_children"].as_array().map(Vec::len),
        Some(fixed),
        "{c}"
    );
    assert!(number(&c, &["tf_messages"]) >= 50.0, "{c}");
    let tf = &c["tf_vs_actual"];
    assert!(number(tf, &["position_m"]) < 1e-9, "{tf}");
    assert!(number(tf, &["orientation_rad"]) < 1e-6, "{tf}");
    assert!(number(&c, &["actual_messages"]) >= 50.0, "{c}");
    assert!(number(&c, &["desired_messages"]) >= 5.0, "{c}");
    // tip/desired (telemetry's pose): a unit quaternion in the base frame; at rest at the
    // end it is the orientation every goal kept (the start's), and tip/actual (the
    // gateway's own forward kinematics) is within the orientation error the controller
    // reports of it (the two come from different instants: 1 mrad of slack).
    let o = &c["tip_orientations"];
    assert_eq!(o["desired_frame"], "base", "{c}");
    assert!((number(o, &["desired_norm"]) - 1.0).abs() < 1e-9, "{o}");
    assert!(number(o, &["desired_vs_commanded_rad"]) < 1e-6, "{o}");
    let reported = number(o, &["reported_error_rad"]);
    assert!(reported < 1e-2, "{o}");
    assert!(
        (number(o, &["desired_vs_actual_rad"]) - reported).abs() < 1e-3,
        "{o}"
    );
    assert!(number(&c, &["tracking_error_messages"]) >= 5.0, "{c}");

    // /diagnostics: the controller's status with its figures, and the gateway's.
    let d = &c["diagnostics"][0];
    assert_eq!(d[0]["name"], format!("rac_controller {prefix}"), "{d}");
    assert!(
        d[0]["level"].as_u64().is_some_and(|l| l <= 1),
        "OK or WARN under load: {d}"
    );
    let keys: Vec<&str> = d[0]["keys"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    for k in [
        "control_rate_hz",
        "overruns",
        "fault_code",
        "state_to_torque_p99_us",
        "position_error_m",
    ] {
        assert!(keys.contains(&k), "{k} not in {keys:?}");
    }
    assert_eq!(d[1]["name"], format!("rac_ros2_gateway {prefix}"), "{d}");

    // The gateway's own count: three goals sent (MoveTo, Waypoints, Stop) and the stream's
    // setpoints (50, fewer if two came within one of its 2 ms polls: the newest wins), one
    // refused.
    let sent = number(&g, &["goals_sent"]);
    assert!((4.0..=53.0).contains(&sent), "{g}");
    assert_eq!(number(&g, &["goals_refused"]), 1.0, "{g}");
    assert_eq!(number(&g, &["states_refused"]), 0.0, "{g}");
    ctl.terminate();
}
