//! Goals end to end (`protocol/RUNTIME.md`, section 11): the real `rac-plant` and
//! `rac-controller` on the paper's arm started idle (`configs/scenarios/paper_idle.toml`),
//! goals sent with the real `rac goto` / `rac stop` (and, for the refusals a command line
//! cannot make, by this test through the protocol's own client ports), the controller's
//! MCAP recording read back to see what the arm did. Needs the workspace's binaries built
//! in the same profile (`cargo build --release -p controller -p plant -p tools`).
//! The tests run one at a time: each starts real-time processes.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use nalgebra::Vector3;
use protocol::client_to_controller::{GoalKind, GoalRequest};
use protocol::controller_to_client::GoalState;
use record::Row;
use std::process::{Command, Output};
use std::sync::Mutex;
use std::time::Duration;
use test_support::goals::{
    Raw, Run, assert_no_step, final_of, idle_scenario, move_to, position, reached, row_at, said,
    variant,
};
use test_support::{bin, prefix, scratch};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[test]
fn an_idle_arm_holds_then_reaches_a_goto_within_a_millimetre() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("goals_reach", &idle_scenario(), 8.0);
    std::thread::sleep(Duration::from_secs(2));
    reach(run, 200);
}

/// The same goto under the decoupled law (eq 39; `paper_idle.toml` runs the coupled law,
/// eq 35): reached within 1 mm and 0.01 rad by its planned end + 0.5 s, no step.
#[test]
fn with_the_decoupled_law_an_idle_arm_reaches_a_goto_within_a_millimetre() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "goals_reach_decoupled";
    let scenario = variant(
        test,
        &idle_scenario(),
        &[("law = \"coupled\"", "law = \"decoupled\"")],
    );
    let run = Run::start(test, &scenario, 8.0);
    std::thread::sleep(Duration::from_secs(2));
    reach(run, 200);
}

#[test]
fn in_lockstep_an_idle_arm_reaches_a_goto_and_the_replay_is_bit_identical() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // 60 s of control: the goto arrives whenever its process is up (the loop runs as
    // fast as the CPU allows); what it checks does not depend on when.
    let run = Run::start_as("goals_lockstep", &idle_scenario(), 60.0, true);
    let file = run.record.clone();
    let rows = reach(run, 1);
    let replayed = tools::replay::replay(&file, None, false).unwrap();
    assert!(
        replayed.first_difference.is_none(),
        "replay differs: {:?}",
        replayed.first_difference
    );
    assert_eq!(replayed.ticks, rows);
}

/// Sends a relative goto to `run`'s idle arm, waits for it, and checks the recording:
/// at least `idle_ticks` ticks idle at the first tick's pose, the goal reached within
/// 1 mm and 0.01 rad by its planned end + 0.5 s, no step. Returns the rows recorded.
fn reach(run: Run, idle_ticks: usize) -> usize {
    let goto = || {
        run.rac(
            "goto",
            &[
                "--relative",
                "0.05",
                "-0.03",
                "0.04",
                "--wait",
                "--timeout",
                "10",
            ],
        )
    };
    let mut out = goto();
    // Before the loop's first tick (the controller waits for its plant) a goal is refused
    // with `NotRunning`: a client tries again.
    let not_running = |o: &Output| String::from_utf8_lossy(&o.stderr).contains("reason 19 ");
    for _ in 0..100 {
        if !not_running(&out) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
        out = goto();
    }
    assert_eq!(out.status.code(), Some(0), "rac goto: {}", said(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("reached"));
    let rec = run.finish();

    let first = rec.goals.first().expect("the loop applied the goal");
    let applied: Vec<(f64, u64, u64, u32)> = rec
        .goals
        .iter()
        .map(|g| {
            (
                g.t,
                g.request.client_instance,
                g.request.goal_id,
                g.request.kind,
            )
        })
        .collect();
    assert_eq!(
        applied.len(),
        1,
        "applied (t, client, goal, kind): {applied:?}"
    );
    // Idle: before the goal the reference is the first tick's tip pose, still; the arm
    // holds it.
    let start = rec.rows[0].desired;
    let before: Vec<&Row> = rec.rows.iter().filter(|r| r.t < first.t).collect();
    assert!(before.len() >= idle_ticks, "{} ticks idle", before.len());
    for r in &before {
        assert_eq!(r.desired, start, "t = {} s: the idle reference moved", r.t);
        assert!(
            (position(&r.actual) - position(&start)).norm() < 1e-3,
            "t = {} s: the idle arm drifted",
            r.t
        );
    }
    // Reached: within 1 mm and 0.01 rad of the goal by the planned end + 0.5 s.
    let by = Vector3::new(0.05, -0.03, 0.04);
    let (end, dp, dr) = reached(&rec, by);
    let goal = position(&start) + by;
    assert!(
        dp < 1e-3 && dr < 0.01,
        "at t = {} s: {dp} m, {dr} rad off",
        end.t
    );
    assert!((position(&end.desired) - goal).norm() < 1e-9);
    assert_no_step(&rec.rows, 0.1, 0.5);
    rec.rows.len()
}

#[test]
fn a_goal_preempted_mid_motion_leaves_no_step_in_the_reference() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("goals_preempt", &idle_scenario(), 12.0);
    std::thread::sleep(Duration::from_secs(2));
    let first = run.spawn(
        "goto",
        &["--relative", "0.15", "0", "0", "--duration", "4", "--wait"],
    );
    std::thread::sleep(Duration::from_millis(1500));
    let second = run.rac("goto", &["--relative", "0", "0.1", "0", "--wait"]);
    let first = first.wait_with_output().unwrap();
    assert_eq!(
        first.status.code(),
        Some(7),
        "the preempted goto: {}",
        said(&first)
    );
    assert_eq!(
        second.status.code(),
        Some(0),
        "the second goto: {}",
        said(&second)
    );
    let file = run.record.clone();
    let rec = run.finish();

    // The replay applies the recorded goals at their ticks: every torque bit for bit.
    let replayed = tools::replay::replay(&file, None, false).unwrap();
    assert!(
        replayed.first_difference.is_none(),
        "replay differs: {:?}",
        replayed.first_difference
    );
    assert_eq!(replayed.ticks, rec.rows.len());

    assert_eq!(rec.goals.len(), 2);
    let preempted = final_of(&rec.statuses, &rec.goals[0].request);
    assert_eq!(preempted[0].state(), Ok(GoalState::Preempted));
    // The reference was moving when the second goal came.
    let at = row_at(&rec.rows, rec.goals[1].t);
    assert!(
        Vector3::from_column_slice(&at.desired_twist[3..]).norm() > 0.01,
        "the first goal was moving at the preemption"
    );
    // Default limits: 0.1 m/s, 0.5 m/s².
    assert_no_step(&rec.rows, 0.1, 0.5);
}

#[test]
fn every_refusal_has_its_code_and_the_arm_does_not_move() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("goals_refusals", &idle_scenario(), 12.0);
    std::thread::sleep(Duration::from_secs(2));
    let far = ["0.8", "-1.2", "0.8", "--quat", "1", "0", "0", "0"];
    // Through `rac goto`: exit status 8 and the reason code in the message.
    let by_command: [(u32, Vec<&str>); 8] = [
        (1, vec!["--relative", "0", "0", "nan"]),
        (
            2,
            vec!["--relative", "0", "0", "0.01", "--quat", "1", "1", "0", "0"],
        ),
        (3, vec!["--relative", "0", "0", "0.01", "--max-vel=-1"]),
        (4, vec!["--relative", "0", "0", "0.01", "--max-vel", "5"]),
        (5, vec!["--relative", "0", "0", "5"]),
        (7, vec!["--relative", "0", "0", "0.1", "--duration", "0.01"]),
        (10, far.to_vec()),
        (
            20,
            vec!["--relative", "0", "0", "0.01", "--controller", "0x5"],
        ),
    ];
    for (code, args) in &by_command {
        let out = run.rac("goto", args);
        assert_eq!(out.status.code(), Some(8), "goto {args:?}: {}", said(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("rejected: reason {code} ")),
            "goto {args:?}: expected reason {code}: {err}"
        );
    }
    // Through the protocol's ports: what the command line does not send.
    let mut raw = Raw::open(&run.prefix);
    let mut negative = move_to(0.01);
    negative.durations[0] = -1.0;
    let mut unknown_kind = move_to(0.01);
    unknown_kind.kind = 99;
    let mut cancel = GoalRequest::zeroed();
    cancel.kind = GoalKind::Cancel.into();
    cancel.target_goal = 12_345;
    let cases: [(u32, GoalRequest, u64, u64, u64); 6] = [
        (6, negative, 1, 0, 1),
        (18, unknown_kind, 2, 0, 2),
        (21, cancel, 3, 0, 3),
        // Rejected (outside the workspace), then the same id again: a duplicate.
        (5, move_to(5.0), 4, 0, 4),
        (22, move_to(0.01), 4, 0, 4),
        // Two requests lost before this one: one status names the gap (goal 0).
        (16, move_to(5.0), 5, 2, 0),
    ];
    for (code, request, goal, skip, answer) in cases {
        let s = raw.ask(request, goal, skip, answer);
        assert_eq!(
            (s.state(), s.reason),
            (Ok(GoalState::Rejected), code),
            "expected reason {code}: {}",
            s.message()
        );
        assert!(!s.message().is_empty(), "reason {code} has a message");
    }
    drop(raw);
    let rec = run.finish();

    assert!(rec.goals.is_empty(), "no goal reached the loop");
    assert!(
        !rec.statuses
            .iter()
            .any(|s| s.state() == Ok(GoalState::Accepted)),
        "nothing was accepted"
    );
    let start = rec.rows[0].desired;
    for r in &rec.rows {
        assert_eq!(r.desired, start, "t = {} s: the reference moved", r.t);
        assert!((position(&r.actual) - position(&start)).norm() < 1e-3);
    }
}

#[test]
fn stop_brings_a_moving_goal_to_rest_and_the_goto_says_it_was_canceled() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("goals_stop", &idle_scenario(), 10.0);
    std::thread::sleep(Duration::from_secs(2));
    let moving = run.spawn(
        "goto",
        &["--relative", "0.15", "0", "0", "--duration", "4", "--wait"],
    );
    std::thread::sleep(Duration::from_millis(1500));
    let stop = run.rac("stop", &["--wait"]);
    assert_eq!(stop.status.code(), Some(0), "rac stop: {}", said(&stop));
    let moving = moving.wait_with_output().unwrap();
    assert_eq!(
        moving.status.code(),
        Some(7),
        "the stopped goto: {}",
        said(&moving)
    );
    let rec = run.finish();
    let last = rec.rows.last().unwrap();
    assert!(
        Vector3::from_column_slice(&last.desired_twist[3..]).norm() < 1e-9,
        "at rest at the end"
    );
    let start = position(&rec.rows[0].desired);
    let stopped = (position(&last.desired) - start).norm();
    assert!(
        stopped > 0.01 && stopped < 0.15 - 0.01,
        "stopped on the way, {stopped} m from the start"
    );
    assert_no_step(&rec.rows, 0.1, 0.5);
}

#[test]
fn no_controller_is_exit_status_4() {
    let out = Command::new(bin("rac"))
        .args(["goto", "--relative", "0", "0", "0.01", "--connect", "0.2"])
        .args(["--prefix", &prefix("goals_none")])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4), "{}", said(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no controller"));
}

/// Who may send goals: only the robot's user. As root, the test runs `rac goto` as
/// `nobody` (`setpriv`): pointed at root's namespace it is refused (exit 2: the root is
/// not its own, and it cannot open it); in its own namespace it finds no controller
/// (exit 4); the arm does not move. Skipped when not root (failed on CI).
#[test]
fn a_goal_from_another_user_is_refused_and_the_arm_does_not_move() {
    // SAFETY: geteuid has no preconditions and cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        assert!(
            !test_support::on_ci(),
            "on CI this test must run as root (it runs a client as another user)"
        );
        eprintln!("skipped: not root, cannot run a client as another user");
        return;
    }
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("goals_other_user", &idle_scenario(), 6.0);
    std::thread::sleep(Duration::from_secs(2));
    let root = protocol::ipc::default_root();
    let as_nobody = |extra: &[&str]| {
        Command::new("setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
            .arg(bin("rac"))
            .args([
                "goto",
                "--relative",
                "0",
                "0",
                "0.05",
                "--wait",
                "--connect",
                "1",
            ])
            .args(["--prefix", &run.prefix])
            .args(extra)
            .env_remove("XDG_RUNTIME_DIR")
            .output()
            .unwrap()
    };
    let theirs = as_nobody(&["--ipc-root", root.to_str().unwrap()]);
    assert_eq!(
        theirs.status.code(),
        Some(2),
        "into root's namespace: {}",
        said(&theirs)
    );
    let own = as_nobody(&[]);
    assert_eq!(
        own.status.code(),
        Some(4),
        "in its own namespace: {}",
        said(&own)
    );
    let rec = run.finish();
    assert!(rec.goals.is_empty() && rec.statuses.is_empty());
    let start = rec.rows[0].desired;
    assert!(rec.rows.iter().all(|r| r.desired == start));
}

#[test]
fn rac_waypoints_goes_through_a_files_poses() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // The idle pose: the tip at [initial] q.
    let s = scenario::Scenario::load(&idle_scenario()).unwrap();
    let chain = s.chain::<7>().unwrap();
    let q0 = nalgebra::SVector::<f64, 7>::from_column_slice(&s.initial.q);
    let tip = chain.forward_kinematics(&q0);
    let p0 = model::udq::position(&tip);
    let r0 = tip.rotation();
    let dir = scratch("goals_waypoints_file");
    let file = dir.join("poses.toml");
    let line = |dx: f64, dy: f64| {
        format!(
            "[[waypoints]]\nposition = [{}, {}, {}]\nquaternion = [{}, {}, {}, {}]\n",
            p0.x + dx,
            p0.y + dy,
            p0.z,
            r0.w,
            r0.i,
            r0.j,
            r0.k
        )
    };
    std::fs::write(&file, line(0.03, 0.0) + &line(0.03, 0.03)).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[[waypoints]]\nposition = [0, 0]\n").unwrap();

    let run = Run::start("goals_waypoints", &idle_scenario(), 10.0);
    std::thread::sleep(Duration::from_secs(2));
    let refused = run.rac("waypoints", &[bad.to_str().unwrap()]);
    assert_eq!(
        refused.status.code(),
        Some(2),
        "a bad file: {}",
        said(&refused)
    );
    assert!(String::from_utf8_lossy(&refused.stderr).contains("bad.toml"));
    let out = run.rac("waypoints", &[file.to_str().unwrap(), "--wait"]);
    assert_eq!(out.status.code(), Some(0), "rac waypoints: {}", said(&out));
    let rec = run.finish();

    assert_eq!(rec.goals.len(), 1);
    let reached = final_of(&rec.statuses, &rec.goals[0].request);
    assert_eq!(reached[0].state(), Ok(GoalState::Reached));
    let goal = p0 + Vector3::new(0.03, 0.03, 0.0);
    let end = row_at(&rec.rows, reached[0].time_s + 0.5);
    assert!((position(&end.desired) - goal).norm() < 1e-9);
    assert!((position(&end.actual) - goal).norm() < 1e-3);
    // It went through the first waypoint: some tick's reference is there.
    let first = p0 + Vector3::new(0.03, 0.0, 0.0);
    assert!(
        rec.rows
            .iter()
            .any(|r| (position(&r.desired) - first).norm() < 1e-6)
    );
    assert_no_step(&rec.rows, 0.1, 0.5);
}
