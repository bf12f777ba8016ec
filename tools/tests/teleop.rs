//! `rac teleop` end to end (`protocol/RUNTIME.md`, section 11, `Stream`): the real
//! `rac-plant` and `rac-controller` on the paper's arm started idle
//! (`configs/scenarios/paper_idle.toml`, stream timeout 0.25 s), setpoints streamed by the
//! real `rac teleop`, the controller's MCAP recording read back: the setpoints the loop
//! applied (with their senders' stamps), the statuses, and per tick the reference and the
//! measured tip. Needs the workspace's binaries built in the same profile
//! (`cargo build --release -p controller -p plant -p tools`). The tests run one at a
//! time, in real time: a sender's jitter only means something against a real clock.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use nalgebra::Vector3;
use protocol::client_to_controller::GoalKind;
use protocol::controller_to_client::{GoalState, GoalStatus, ReasonCode};
use record::{Applied, Row};
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;
use std::time::Duration;
use test_support::{Proc, STALL_TOLERANT, bin, prefix, repo, scratch};
use tools::bench::{stream_lag, stream_setpoints};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The control period of the scenario [s].
const DT: f64 = 0.005;
/// `goals.stream_timeout` of the scenario [s].
const TIMEOUT: f64 = 0.25;

/// A plant and an idle controller recording MCAP, on a prefix of the test's own.
struct Run {
    prefix: String,
    record: PathBuf,
    plant: Proc,
    controller: Proc,
}

impl Run {
    /// Both processes on the idle scenario for `duration` seconds of control, real time,
    /// started 3 s ago.
    fn start(test: &str, duration: f64) -> Self {
        let (prefix, dir) = (prefix(test), scratch(test));
        let record = dir.join("run.mcap");
        let scenario = repo("configs/scenarios/paper_idle.toml");
        let s = scenario.to_str().unwrap();
        let plant = Proc::start(
            &bin("rac-plant"),
            &[
                "--scenario",
                s,
                "--prefix",
                &prefix,
                "--command-timeout-periods",
                STALL_TOLERANT,
            ],
            &dir,
            &[],
        );
        let duration = duration.to_string();
        let controller = Proc::start(
            &bin("rac-controller"),
            &[
                "--scenario",
                s,
                "--prefix",
                &prefix,
                "--max-state-age-periods",
                STALL_TOLERANT,
                "--duration",
                &duration,
                "--record",
                record.to_str().unwrap(),
            ],
            &dir,
            &[],
        );
        // Until the loop runs a goal is refused (`NotRunning`): as in tests/goals.rs.
        std::thread::sleep(Duration::from_secs(3));
        Self {
            prefix,
            record,
            plant,
            controller,
        }
    }

    /// `rac teleop ARGS --prefix P`, with `input` written to its standard input one line
    /// every `pace`, to its end.
    fn teleop(&self, args: &[&str], input: &[&str], pace: Duration) -> Output {
        let mut child = Command::new(bin("rac"))
            .arg("teleop")
            .args(args)
            .args(["--prefix", &self.prefix, "--connect", "10"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdin = child.stdin.take().unwrap();
        for line in input {
            std::thread::sleep(pace);
            if writeln!(stdin, "{line}").is_err() {
                break; // it ended: its status says why
            }
        }
        drop(stdin);
        child.wait_with_output().unwrap()
    }

    /// Waits for the controller's end (clean) and reads its recording.
    fn finish(mut self) -> record::mcap::Recorded {
        let status = self.controller.wait(Duration::from_secs(60));
        assert!(
            status.success(),
            "controller: {status}\n{}",
            self.controller.log()
        );
        self.plant.terminate();
        record::mcap::read(&self.record).unwrap()
    }
}

/// The exit status and the output of a command, for messages.
fn said(o: &Output) -> String {
    format!(
        "status {:?}\nstdout: {}\nstderr: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn position(pose: &[f64; 7]) -> Vector3<f64> {
    Vector3::new(pose[0], pose[1], pose[2])
}

/// p50, p99 and max of `v`.
fn percentiles(v: &mut [f64]) -> [f64; 3] {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    [at(0.5), at(0.99), v[v.len() - 1]]
}

/// The statuses of the recording in state `state`.
fn in_state(statuses: &[GoalStatus], state: GoalState) -> Vec<GoalStatus> {
    statuses
        .iter()
        .filter(|s| s.state() == Ok(state))
        .copied()
        .collect()
}

/// The circle of `rac teleop --circle 0.05 --period 2 --twist`, 200 Hz, each send delayed
/// by up to 1 ms at random, at the scenario's largest acceleration and jerk: after its
/// first second (the start from rest is a step in velocity the filter smooths) the
/// reference is never more than 2 ticks behind where the stream was sampled (lag measured
/// on the recorded setpoints' own path and stamps, not on the script's formula), and the
/// measured tip is not in 99 % of the ticks.
#[test]
fn a_streamed_circle_with_sender_jitter_is_tracked_within_two_ticks() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("teleop_circle", 10.0);
    let out = run.teleop(
        &[
            "--circle",
            "0.05",
            "--period",
            "2",
            "--twist",
            "--rate",
            "200",
            "--jitter",
            "0.001",
            "--duration",
            "4",
            "--max-vel",
            "0.3",
            "--max-acc",
            "2",
            "--max-jerk",
            "20",
        ],
        &[],
        Duration::ZERO,
    );
    assert!(out.status.success(), "{}", said(&out));
    let rec = run.finish();
    let path = stream_setpoints(&rec.goals);
    // Of ~800 sent, a tick that two setpoints reach applies the newer (newest wins): when
    // the sends fall near the ticks' boundaries the jitter puts 0 or 2 in a period.
    assert!(path.len() > 500, "{} setpoints applied of ~800", path.len());
    let (first, last) = (path[0].0, path[path.len() - 1].0);
    let rows: Vec<&Row> = rec
        .rows
        .iter()
        .filter(|r| r.t >= first + 1.0 && r.t <= last)
        .collect();
    let mut reference: Vec<f64> = rows
        .iter()
        .map(|r| stream_lag(&path, r.t, &position(&r.desired)))
        .collect();
    let mut tip: Vec<f64> = rows
        .iter()
        .map(|r| stream_lag(&path, r.t, &position(&r.actual)))
        .collect();
    let (reference, tip) = (percentiles(&mut reference), percentiles(&mut tip));
    eprintln!("lag [s] p50, p99, max: reference {reference:?}, tip {tip:?}");
    assert!(
        reference[2] <= 2.0 * DT,
        "reference lag p50, p99, max {reference:?} s"
    );
    // The measured tip: the plant's and the controller's own scheduling under the host's
    // load adds to it (a tick late now and then), hence the 99th percentile.
    assert!(tip[1] <= 2.0 * DT, "tip lag p50, p99, max {tip:?} s");
    // It went round: the tip's path spans the circle's diameter.
    let xs: Vec<f64> = rows.iter().map(|r| r.actual[0]).collect();
    let span =
        xs.iter().copied().fold(f64::MIN, f64::max) - xs.iter().copied().fold(f64::MAX, f64::min);
    assert!((span - 0.1).abs() < 0.005, "x span {span} m");
}

/// A stream that stops (the end of `rac teleop --duration`): the stream's final status
/// is `Aborted` with `StreamTimeout` one timeout after its last setpoint, and from then on
/// the reference is at rest (its pose constant, its twist zero) and the tip still.
#[test]
fn a_stream_that_stops_holds_the_arm_within_the_timeout() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("teleop_stop", 8.0);
    // Slow enough (31 mm/s) to come to rest within the timeout at these limits.
    let out = run.teleop(
        &[
            "--circle",
            "0.02",
            "--period",
            "4",
            "--duration",
            "1.5",
            "--max-acc",
            "2",
            "--max-jerk",
            "20",
        ],
        &[],
        Duration::ZERO,
    );
    assert!(out.status.success(), "{}", said(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("StreamTimeout"), "{}", said(&out));
    let rec = run.finish();
    let applied: Vec<&Applied> = rec
        .goals
        .iter()
        .filter(|a| a.request.kind == GoalKind::Stream as u32)
        .collect();
    let last = applied.last().expect("setpoints applied").t;
    let aborted = in_state(&rec.statuses, GoalState::Aborted);
    assert_eq!(aborted.len(), 1, "{aborted:?}");
    let a = aborted[0];
    assert_eq!(a.reason(), Ok(Some(ReasonCode::StreamTimeout)));
    assert!(
        a.time_s >= last + TIMEOUT - 1e-9 && a.time_s <= last + TIMEOUT + 2.0 * DT + 1e-9,
        "StreamTimeout at {} s, last setpoint at {last} s",
        a.time_s
    );
    assert!(
        (a.value - (a.time_s - last)).abs() < 1e-9 && a.upper == TIMEOUT,
        "{a:?}"
    );
    let held: Vec<&Row> = rec.rows.iter().filter(|r| r.t >= last + TIMEOUT).collect();
    assert!(held.len() > 300, "{} ticks after the timeout", held.len());
    let pose = held[0].desired;
    for r in &held {
        let moved = (position(&r.desired) - position(&pose)).norm();
        assert!(
            moved < 1e-12,
            "t = {} s: the reference moved {moved} m",
            r.t
        );
        assert!(
            r.desired_twist.iter().all(|&v| v.abs() < 1e-12),
            "t = {} s: {:?}",
            r.t,
            r.desired_twist
        );
    }
    // It was moving when the stream stopped, and holds near where the stream was then.
    let moving = rec.rows.iter().rfind(|r| r.t <= last).unwrap();
    let speed = Vector3::from_column_slice(&moving.desired_twist[3..]).norm();
    assert!(
        speed > 0.02,
        "the reference moved at {speed} m/s before the stop"
    );
    let drift = (position(&pose) - position(&moving.desired)).norm();
    assert!(
        drift < 0.005,
        "came to rest {drift} m from the last reference"
    );
    // The tip settles: still within 0.1 mm/s over the last second.
    let end = rec.rows.last().unwrap().t;
    for r in held.iter().filter(|r| r.t >= end - 1.0) {
        let v = Vector3::from_column_slice(&r.actual_twist[3..]).norm();
        assert!(v < 1e-4, "t = {} s: the tip moves at {v} m/s", r.t);
    }
}

/// Setpoints beyond the stream's limits (a twist of 2 m/s with a pose 0.2 m away; a pose
/// outside the workspace box) are each refused with `SetpointRefused` and their reason,
/// the stream goes on, and the arm does not follow them: the reference never leaves the
/// anchor the other setpoints (zero offsets) name.
#[test]
fn a_setpoint_that_jumps_beyond_the_stream_limits_is_refused_and_not_followed() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("teleop_refuse", 7.0);
    let still = "0 0 0 1 0 0 0";
    let mut lines = vec![still; 20];
    lines.push("0.2 0 0 1 0 0 0  0 0 0 2.0 0 0");
    lines.extend([still; 10]);
    lines.push(r#"{"position":[0,0,3],"orientation":[1,0,0,0]}"#);
    lines.extend([still; 20]);
    let out = run.teleop(&["--frame", "relative"], &lines, Duration::from_millis(20));
    assert!(out.status.success(), "{}", said(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("LimitAboveMaximum") && stderr.contains("OutsideWorkspace"),
        "{}",
        said(&out)
    );
    let rec = run.finish();
    let refused = in_state(&rec.statuses, GoalState::SetpointRefused);
    let reasons: Vec<_> = refused.iter().map(|s| s.reason()).collect();
    assert_eq!(
        reasons,
        [
            Ok(Some(ReasonCode::LimitAboveMaximum)),
            Ok(Some(ReasonCode::OutsideWorkspace))
        ],
        "{refused:?}"
    );
    assert!((refused[0].value - 2.0).abs() < 1e-9 && refused[0].upper == 0.1);
    assert_eq!((refused[1].index, refused[1].upper), (3, 0.8));
    // The refused setpoints never reached the loop; the others all did, or were merged
    // into a newer one of their batch.
    let applied = stream_setpoints(&rec.goals);
    assert!(applied.len() >= 40, "{} applied", applied.len());
    let anchor = applied[0].1;
    assert!(applied.iter().all(|(_, p)| (p - anchor).norm() < 1e-12));
    let start = rec.rows[0].desired;
    for r in &rec.rows {
        let moved = (position(&r.desired) - position(&start)).norm();
        assert!(
            moved < 1e-12,
            "t = {} s: the reference moved {moved} m",
            r.t
        );
    }
}

/// `rac monitor` with a pipe as its standard output, beside a `rac goto` and then a
/// stream: one plain line a refresh (no cursor-control codes), each with the loop's
/// figures and the active goal (id, client, kind, state, progress and time left), read
/// from the controller's goal statuses.
#[test]
fn the_monitor_shows_the_active_goal_in_plain_lines_on_a_pipe() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = Run::start("teleop_monitor", 9.0);
    let monitor = Command::new(bin("rac"))
        .args(["monitor", "--prefix", &run.prefix, "--duration", "4.5"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let goto = Command::new(bin("rac"))
        .args([
            "goto",
            "--relative",
            "0",
            "0",
            "0.02",
            "--duration",
            "2",
            "--wait",
        ])
        .args(["--prefix", &run.prefix, "--connect", "10"])
        .output()
        .unwrap();
    assert!(goto.status.success(), "{}", said(&goto));
    let out = run.teleop(
        &["--circle", "0.01", "--period", "2", "--duration", "1"],
        &[],
        Duration::ZERO,
    );
    assert!(out.status.success(), "{}", said(&out));
    let monitor = monitor.wait_with_output().unwrap();
    assert!(monitor.status.success(), "{}", said(&monitor));
    let _ = run.finish();
    let text = String::from_utf8_lossy(&monitor.stdout);
    assert!(!text.contains('\x1b'), "{text:?}");
    // Waiting (a loaded host may start the controller late), then about one a refresh
    // (0.5 s) over the 4.5 s after the first telemetry.
    let lines: Vec<&str> = text
        .lines()
        .skip_while(|l| l.starts_with("rac monitor: waiting for a controller"))
        .collect();
    assert!((8..=12).contains(&lines.len()), "{lines:#?}");
    for l in &lines {
        assert!(l.starts_with("up ") && l.contains(" ticks "), "{l}");
    }
    let moving: Vec<&&str> = lines
        .iter()
        .filter(|l| l.contains("goal #1 (client 0x") && l.contains("MoveTo Active"))
        .collect();
    assert!(!moving.is_empty(), "{lines:#?}");
    assert!(
        moving
            .iter()
            .all(|l| l.contains("%, ") && l.contains(" s left of 2.00 s")),
        "{moving:#?}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains("goal #1 (client 0x") && l.contains("Stream Active")),
        "{lines:#?}"
    );
}

/// `rac-bench stream` keeps working: run short, it completes against the real binaries
/// and reports what it measures (counts, not times: times are the benchmark's).
#[test]
fn rac_bench_stream_reports_latency_and_lag_of_every_applied_setpoint() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let out = scratch("teleop_bench");
    let run = Command::new(bin("rac-bench"))
        .args(["--json", "stream", "--seconds", "2", "--out"])
        .arg(&out)
        .current_dir(repo(""))
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", said(&run));
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).expect("one JSON object");
    let applied = r["applied"].as_u64().unwrap();
    let sent = r["sent"].as_u64().unwrap();
    assert!(applied > 200 && applied <= sent && sent <= 401, "{r}");
    assert_eq!(r["latency"]["count"].as_u64(), Some(applied), "{r}");
    // The ticks after the first second, up to the last setpoint: about 200.
    let rows = r["reference_lag"]["count"].as_u64().unwrap();
    assert!((150..=210).contains(&rows), "{r}");
    assert_eq!(r["tip_lag"]["count"].as_u64(), Some(rows), "{r}");
}
