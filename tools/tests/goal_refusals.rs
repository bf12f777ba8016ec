//! Every goal refusal and abort `tools/tests/goals.rs` does not make, against the real
//! binaries (`protocol/RUNTIME.md`, section 11, "Reason codes"): the real `rac-plant` and
//! `rac-controller` on the paper's arm started idle (`configs/scenarios/paper_idle.toml`),
//! goals sent with the real `rac goto` or, for what a command line cannot send (bursts,
//! holds, waypoint lists, stream setpoints), through the protocol's own client ports; the
//! controller's MCAP recording read back to see what the arm did.
//!
//! Each refused goal leaves the arm where it was (the recorded reference still and the
//! measured tip and joints unchanged) and its status carries the code and a message naming
//! the value. Codes 12 (`ProfileFailed`) and 13 (`TimeBackwards`) cannot be made through
//! the binaries: the goal desk plans at the later of the tick and the plan's last
//! change, so a request's time is never before it, and rsruckig fails only on limits the
//! checks refuse first (codes 1, 3, 4). They are tested at the unit level
//! (`controller/src/plan/profile.rs`, `controller/src/plan/queue/tests.rs`); their mapping
//! to the wire in `controller/src/daemon/goals/status.rs`.
//!
//! Needs the workspace's binaries built in the same profile
//! (`cargo build --release -p controller -p plant -p tools`). The tests run one at a time:
//! each starts real-time processes.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest, RequestFlags};
use protocol::controller_to_client::{GoalState, GoalStatus, ReasonCode};
use record::Row;
use std::sync::Mutex;
use std::time::Duration;
use test_support::goals::{
    Raw, Run, assert_still, final_of, idle_scenario, move_to, position, said, variant,
};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Asserts `rac goto ARGS` on `run` exits 8 (rejected) with reason `code` and a message
/// holding every one of `naming`.
fn refused_goto(run: &Run, args: &[&str], code: ReasonCode, naming: &[&str]) {
    let out = run.rac("goto", args);
    assert_eq!(out.status.code(), Some(8), "goto {args:?}: {}", said(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    let expected = format!("rejected: reason {} {}, value ", code as u32, code.name());
    assert!(
        err.contains(&expected),
        "goto {args:?}: expected '{expected}': {err}"
    );
    for word in naming {
        assert!(err.contains(word), "goto {args:?}: no '{word}' in: {err}");
    }
}

/// Asserts `s` is final state `state` with reason `code` and a message.
fn has_reason(s: &GoalStatus, state: GoalState, code: ReasonCode) {
    assert_eq!(
        (s.state(), s.reason()),
        (Ok(state), Ok(Some(code))),
        "expected {state:?} {code:?}: {} {}",
        s.reason,
        s.message()
    );
    assert!(!s.message().is_empty(), "{code:?} has a message");
}

/// A relative `Waypoints` request through `offsets` [m] from the reference pose.
fn waypoints(offsets: &[[f64; 3]], flags: RequestFlags) -> GoalRequest {
    let mut r = GoalRequest::zeroed();
    r.kind = GoalKind::Waypoints.into();
    r.frame = Frame::Relative.into();
    r.flags = flags;
    r.pose_count = offsets.len() as u32;
    for (pose, p) in r.poses.iter_mut().zip(offsets) {
        *pose = GoalPose {
            position: *p,
            orientation: [1.0, 0.0, 0.0, 0.0],
        };
    }
    r
}

fn of_kind(kind: GoalKind) -> GoalRequest {
    let mut r = GoalRequest::zeroed();
    r.kind = kind.into();
    r
}

/// The rows before `t` [s].
fn before(rows: &[Row], t: f64) -> &[Row] {
    &rows[..rows.iter().position(|r| r.t >= t).unwrap_or(rows.len())]
}

/// NotRunning (19) before the loop's first tick; then, the loop running, JointPositionLimit
/// (8), JointVelocityLimit (9), Superseded (15), Busy (14), StreamTimeout (23), and last
/// QueueFull (11) of a list appended to one that moves: none of them moves the arm.
#[test]
fn refusals_of_the_planner_and_the_goal_thread_leave_the_arm_where_it_was() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let scenario = idle_scenario();
    // Alone, the controller waits for its plant (up to 5 s): a goal is not taken.
    let mut run = Run::controller_only("refusals_planner", &scenario, 14.0, &[]);
    let mut raw = Raw::open(&run.prefix);
    let s = raw.ask(move_to(0.01), 1, 0, 1);
    has_reason(&s, GoalState::Rejected, ReasonCode::NotRunning);
    assert!(s.message().contains("not started"), "{}", s.message());
    run.start_plant(&scenario, false);
    std::thread::sleep(Duration::from_secs(2));

    // Through `rac goto`. A half turn about the tip's z axis takes the last wrist joint
    // (at -1.65 rad) past its lower limit (-3.059 rad).
    refused_goto(
        &run,
        &["--tool", "0", "0", "0", "--rpy", "0", "0", "-2.5"],
        ReasonCode::JointPositionLimit,
        &["joint 7", "right_w2", "[-3.059, 3.059]"],
    );
    // 0.2 m sideways at the scenario's maximum limits needs the elbow (right_e1) above
    // its 1.5 rad/s.
    refused_goto(
        &run,
        &[
            "--relative",
            "0",
            "0.2",
            "0",
            "--max-vel",
            "0.5,1",
            "--max-acc",
            "2,4",
            "--max-jerk",
            "20,40",
        ],
        ReasonCode::JointVelocityLimit,
        &["joint 4", "right_e1", "above its velocity limit 1.5"],
    );

    // Superseded: of moves read in one batch only the last is checked (each goal here is
    // outside the workspace, so whichever is checked is refused with code 5, and nothing
    // moves); bursts until one batch held two.
    let mut goal = 10;
    let mut superseded = None;
    for _ in 0..50 {
        let first = goal;
        for _ in 0..8 {
            raw.send(move_to(5.0), goal, 0);
            goal += 1;
        }
        for g in first..goal {
            let s = raw.wait_for(g, Duration::from_secs(3), |s| {
                s.state().is_ok_and(GoalState::is_final)
            });
            match s.reason() {
                Ok(Some(ReasonCode::Superseded)) => superseded = Some(s),
                _ => has_reason(&s, GoalState::Rejected, ReasonCode::OutsideWorkspace),
            }
        }
        if superseded.is_some() {
            break;
        }
    }
    let s = superseded.expect("a burst of 8 goals read in one batch at least once in 50");
    has_reason(&s, GoalState::Rejected, ReasonCode::Superseded);
    assert!(s.value > 0.0 && s.message().contains(&format!("request {}", s.value)));

    // Busy: 60 holds at once (a hold of the holding arm keeps its pose); a tick takes 4 at
    // most, so the ones beyond in the same tick are refused, never blocking it. Their
    // answers are read from the recording (more come at once than a client buffers).
    let holds = goal..goal + 60;
    for g in holds.clone() {
        raw.send(of_kind(GoalKind::Hold), g, 0);
    }
    goal += 60;
    std::thread::sleep(Duration::from_millis(200));

    // StreamTimeout: one setpoint at the reference pose, then none; aborted after 0.25 s.
    let mut setpoint = move_to(0.0);
    setpoint.kind = GoalKind::Stream.into();
    raw.send(setpoint, goal, 0);
    let s = raw.wait_for(goal, Duration::from_secs(3), |s| {
        s.state().is_ok_and(GoalState::is_final)
    });
    has_reason(&s, GoalState::Aborted, ReasonCode::StreamTimeout);
    assert!(
        s.value >= 0.25 && s.upper == 0.25 && s.message().contains("timeout 0.25 s"),
        "{} s: {}",
        s.value,
        s.message()
    );
    goal += 1;

    // QueueFull: a list of 16 (the plan's capacity) 2 mm apart upwards, then one more
    // appended while they move: refused, and the arm goes through the 16 only.
    let up: Vec<[f64; 3]> = (1..=16).map(|k| [0.0, 0.0, 0.002 * f64::from(k)]).collect();
    let list = raw.ask(
        waypoints(&up, RequestFlags::from_bits_retain(0)),
        goal,
        0,
        goal,
    );
    assert_eq!(list.state(), Ok(GoalState::Accepted), "{}", list.message());
    let listed = goal;
    goal += 1;
    let s = raw.ask(
        waypoints(&[[0.0, 0.0, -0.05]], RequestFlags::APPEND),
        goal,
        0,
        goal,
    );
    has_reason(&s, GoalState::Rejected, ReasonCode::QueueFull);
    assert_eq!(s.value, 16.0, "{}", s.message());
    let reached = raw.wait_for(listed, Duration::from_secs(10), |s| {
        s.state().is_ok_and(GoalState::is_final)
    });
    assert_eq!(
        reached.state(),
        Ok(GoalState::Reached),
        "{}",
        reached.message()
    );
    drop(raw);
    let rec = run.finish();

    // Until the list was applied the arm stayed where it was (the holds and the stream
    // were applied, at the same pose); no refused goal reached the loop.
    let applied = |id: u64| {
        rec.goals
            .iter()
            .find(|g| g.request.goal_id == id)
            .map(|g| g.t)
    };
    let list_t = applied(listed).expect("the list was applied");
    assert!(
        applied(goal).is_none(),
        "the refused append reached the loop"
    );
    assert!(
        rec.goals.iter().all(|g| g.request.goal_id >= holds.start),
        "only holds, the stream and the list reached the loop"
    );
    assert_still(before(&rec.rows, list_t));
    let answers: Vec<&GoalStatus> = rec
        .statuses
        .iter()
        .filter(|s| {
            holds.contains(&s.goal_id)
                && matches!(s.state(), Ok(GoalState::Accepted | GoalState::Rejected))
        })
        .collect();
    assert_eq!(answers.len(), 60, "one answer per hold");
    let busy: Vec<&&GoalStatus> = answers
        .iter()
        .filter(|s| s.state() == Ok(GoalState::Rejected))
        .collect();
    for s in &busy {
        has_reason(s, GoalState::Rejected, ReasonCode::Busy);
        assert!(
            s.value == 4.0 && s.message().contains("4 goals were taken in this tick"),
            "{}",
            s.message()
        );
    }
    assert!(
        !busy.is_empty() && busy.len() <= 60 - 4,
        "{} of 60 holds at once refused Busy",
        busy.len()
    );
    let start = position(&rec.rows[0].desired);
    let last = position(&rec.rows.last().unwrap().desired);
    assert!(((last - start) - nalgebra::Vector3::new(0.0, 0.0, 0.032)).norm() < 1e-9);
    assert!(
        rec.rows
            .iter()
            .all(|r| position(&r.desired).z >= start.z - 1e-9),
        "the refused append moved the reference down"
    );
    let refused = GoalRequest {
        client_instance: 0x7e57,
        goal_id: goal,
        ..GoalRequest::zeroed()
    };
    assert_eq!(final_of(&rec.statuses, &refused).len(), 1);
}

/// GoalsDisabled (17): a scenario with `goals.accept = false` refuses every goal, the arm
/// holds.
#[test]
fn a_scenario_that_accepts_no_goals_refuses_them_and_the_arm_holds() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "refusals_disabled";
    let scenario = variant(
        test,
        &idle_scenario(),
        &[(
            "stream_timeout = 0.25",
            "stream_timeout = 0.25\naccept = false",
        )],
    );
    let run = Run::start(test, &scenario, 5.0);
    std::thread::sleep(Duration::from_secs(2));
    refused_goto(
        &run,
        &["--relative", "0", "0", "0.05"],
        ReasonCode::GoalsDisabled,
        &["goals.accept = false"],
    );
    let rec = run.finish();
    assert!(rec.goals.is_empty(), "no goal reached the loop");
    assert_still(&rec.rows);
}

/// ControllerFault (24): the plant stopped (SIGSTOP) for 1 s while a goal moves: the
/// controller faults on its stale state (the arm in its safe state) and the goal is
/// aborted, `rac goto` exits 9 saying why.
#[test]
fn a_fault_mid_motion_aborts_the_goal_with_its_reason() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("aborts_fault", &idle_scenario(), 20.0);
    std::thread::sleep(Duration::from_secs(2));
    let moving = run.spawn(
        "goto",
        &["--relative", "0.1", "0", "0", "--duration", "4", "--wait"],
    );
    std::thread::sleep(Duration::from_millis(1500));
    let plant = run.plant.as_ref().expect("a plant").id();
    let signal = |sig| {
        // SAFETY: kill has no memory preconditions; the pid is the test's own child.
        assert_eq!(unsafe { libc::kill(plant as i32, sig) }, 0);
    };
    signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(1));
    signal(libc::SIGCONT);
    let moving = moving.wait_with_output().unwrap();
    assert_eq!(moving.status.code(), Some(9), "the goto: {}", said(&moving));
    let err = String::from_utf8_lossy(&moving.stderr);
    assert!(
        err.contains("aborted: reason 24 ControllerFault") && err.contains("StaleState"),
        "{err}"
    );
    let (status, rec, log) = run.end();
    assert!(!status.success(), "the controller faulted: {status}\n{log}");
    let ended = final_of(&rec.statuses, &rec.goals[0].request);
    assert_eq!(ended.len(), 1);
    has_reason(&ended[0], GoalState::Aborted, ReasonCode::ControllerFault);
}

/// ControllerStopped (25): the controller's `--duration` ends while a goal moves.
#[test]
fn the_controllers_end_mid_motion_aborts_the_goal_with_its_reason() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("aborts_stopped", &idle_scenario(), 5.0);
    std::thread::sleep(Duration::from_secs(2));
    let moving = run.rac(
        "goto",
        &["--relative", "0.1", "0", "0", "--duration", "8", "--wait"],
    );
    assert_eq!(moving.status.code(), Some(9), "the goto: {}", said(&moving));
    let err = String::from_utf8_lossy(&moving.stderr);
    assert!(
        err.contains("aborted: reason 25 ControllerStopped") && err.contains("stopped"),
        "{err}"
    );
    let rec = run.finish();
    let ended = final_of(&rec.statuses, &rec.goals[0].request);
    assert_eq!(ended.len(), 1);
    has_reason(&ended[0], GoalState::Aborted, ReasonCode::ControllerStopped);
    assert!(
        ended[0].time_s > 4.9,
        "at the end, t = {} s",
        ended[0].time_s
    );
}

/// GoalTolerance (26): a scenario whose `goals.tolerance` (1 µm, 1 µrad) is tighter than
/// the arm tracks (its error at a goal's end is about 0.1 mm): the goal's motion ends,
/// `rac goto --wait` says aborted with the reason, the status's `value` and `lower` are
/// the recorded tip error of the tick before, and the reference holds the goal's pose.
#[test]
fn a_tip_outside_the_goal_tolerance_aborts_the_goal_and_holds() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let scenario = variant(
        "aborts_tolerance",
        &idle_scenario(),
        &[(
            "stream_timeout = 0.25",
            "stream_timeout = 0.25\ntolerance = [1e-6, 1e-6]",
        )],
    );
    let run = Run::start("aborts_tolerance", &scenario, 5.0);
    let out = run.rac("goto", &["--relative", "0.03", "0", "0", "--wait"]);
    assert_eq!(out.status.code(), Some(9), "the goto: {}", said(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("aborted: reason 26 GoalTolerance") && err.contains("goals.tolerance"),
        "{err}"
    );
    let rec = run.finish();
    let ended = final_of(&rec.statuses, &rec.goals[0].request);
    assert_eq!(ended.len(), 1);
    let s = &ended[0];
    has_reason(s, GoalState::Aborted, ReasonCode::GoalTolerance);
    assert_eq!(s.upper, 1e-6, "the position tolerance");
    // The error it was judged on: the step of the tick before its end tick.
    let end = rec
        .rows
        .iter()
        .position(|r| r.t >= s.time_s - 1e-9)
        .unwrap();
    let before = &rec.rows[end - 1];
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (dp, dr) = (norm(&before.pose_error[..3]), norm(&before.pose_error[3..]));
    println!(
        "aborted at t = {} s with {} m, {} rad (recorded {dp}, {dr})",
        s.time_s, s.value, s.lower
    );
    assert!((s.value - dp).abs() <= 1e-12 && (s.lower - dr).abs() <= 1e-12);
    assert!(
        s.value > 1e-6 && s.value < 1e-3,
        "an arm that tracks: {} m",
        s.value
    );
    // The reference holds the goal's pose from there on.
    let goal = rec.rows[end].desired;
    assert!(rec.rows[end..].iter().all(|r| r.desired == goal));
    let start = position(&rec.rows[0].desired);
    let at = position(&goal);
    assert!(((at - start) - nalgebra::Vector3::new(0.03, 0.0, 0.0)).norm() < 1e-9);
}
