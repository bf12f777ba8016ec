//! Goals against the real binaries (`protocol/RUNTIME.md`, section 11), shared by the goal
//! tests of every plant: a plant and a controller on a prefix of the test's own, recording
//! MCAP ([`Run`]); `rac VERB … --prefix P` ([`Run::rac`]); a raw client of the goal
//! services for the requests a command line cannot make ([`Raw`]); scenario variants
//! written to a scratch directory ([`variant`]); and what the tests read back of the
//! recording (the tip's position and rotation, final statuses, no step, the arm still).
//!
//! Frames and units: poses as the recording's rows hold them, `[x, y, z, w, i, j, k]` of
//! the tip in the base frame [m]; times on the controller's run clock [s].

use crate::{Proc, STALL_TOLERANT, bin, prefix, repo, scratch};
use nalgebra::{UnitQuaternion, Vector3};
use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest};
use protocol::controller_to_client::{GoalState, GoalStatus};
use protocol::ipc::{ClientPorts, Namespace};
use protocol::service::ServiceNames;
use record::Row;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// The control period of the project's scenarios (200 Hz) [s].
pub const DT: f64 = 0.005;

/// `configs/scenarios/paper_idle.toml`: the paper's arm started idle.
#[must_use]
pub fn idle_scenario() -> PathBuf {
    repo("configs/scenarios/paper_idle.toml")
}

/// A copy of the scenario `base` in `test`'s scratch directory with every `(from, to)`
/// replaced in its text (each `from` must be there) and its `../robots/` paths made
/// absolute, so that it loads from there; returns its path.
///
/// # Panics
/// If `base` cannot be read, a `from` is not in it, or the copy cannot be written.
#[must_use]
pub fn variant(test: &str, base: &Path, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(base).expect("the base scenario");
    for (from, to) in edits {
        assert!(
            text.contains(from),
            "{}: no '{from}' to replace",
            base.display()
        );
        text = text.replace(from, to);
    }
    let robots = repo("configs/robots");
    let text = text.replace("\"../robots/", &format!("\"{}/", robots.display()));
    let file = scratch(test).join(base.file_name().expect("a scenario file"));
    std::fs::write(&file, text).expect("the scenario variant");
    file
}

/// A plant and a controller recording MCAP, on a prefix of the test's own.
pub struct Run {
    /// The service-name prefix.
    pub prefix: String,
    /// The scratch directory (logs, the recording).
    pub dir: PathBuf,
    /// The controller's MCAP recording.
    pub record: PathBuf,
    /// The plant process, once started.
    pub plant: Option<Proc>,
    /// The controller process.
    pub controller: Proc,
}

impl Run {
    /// `rac-plant` and `rac-controller` on `scenario` for `duration` seconds of control, in
    /// real time.
    #[must_use]
    pub fn start(test: &str, scenario: &Path, duration: f64) -> Self {
        Self::start_as(test, scenario, duration, false)
    }

    /// As [`start`](Self::start), in lockstep if `lockstep` (the plant steps once per
    /// command, the controller as fast as the CPU allows).
    #[must_use]
    pub fn start_as(test: &str, scenario: &Path, duration: f64, lockstep: bool) -> Self {
        let extra: &[&str] = if lockstep {
            &["--timing", "lockstep"]
        } else {
            &[]
        };
        let mut run = Self::controller_only(test, scenario, duration, extra);
        run.start_plant(scenario, lockstep);
        run
    }

    /// The controller alone (it waits for its plant up to `--plant-timeout`), with `extra`
    /// arguments; start a plant with [`start_plant`](Self::start_plant) or
    /// [`with_plant`](Self::with_plant).
    #[must_use]
    pub fn controller_only(test: &str, scenario: &Path, duration: f64, extra: &[&str]) -> Self {
        Self::controller_with(test, scenario, duration, STALL_TOLERANT, extra)
    }

    /// As [`controller_only`](Self::controller_only) with `--max-state-age-periods
    /// state_age` (a plant slower than real time needs more).
    #[must_use]
    pub fn controller_with(
        test: &str,
        scenario: &Path,
        duration: f64,
        state_age: &str,
        extra: &[&str],
    ) -> Self {
        let (prefix, dir) = (prefix(test), scratch(test));
        let record = dir.join("run.mcap");
        let duration = duration.to_string();
        let mut args = vec![
            "--scenario",
            scenario.to_str().expect("a UTF-8 path"),
            "--prefix",
            &prefix,
            "--max-state-age-periods",
            state_age,
            "--duration",
            &duration,
            "--record",
            record.to_str().expect("a UTF-8 path"),
        ];
        args.extend_from_slice(extra);
        let controller = Proc::start(&bin("rac-controller"), &args, &dir, &[]);
        Self {
            prefix,
            dir,
            record,
            plant: None,
            controller,
        }
    }

    /// Starts `rac-plant` on `scenario` (in lockstep if `lockstep`).
    pub fn start_plant(&mut self, scenario: &Path, lockstep: bool) {
        let mut args = vec![
            "--scenario",
            scenario.to_str().expect("a UTF-8 path"),
            "--prefix",
            &self.prefix,
            "--command-timeout-periods",
            STALL_TOLERANT,
        ];
        if lockstep {
            args.push("--lockstep");
        }
        self.plant = Some(Proc::start(&bin("rac-plant"), &args, &self.dir, &[]));
    }

    /// Starts the plant `start` makes from the prefix and the scratch directory (MuJoCo,
    /// a bridge).
    pub fn with_plant(&mut self, start: impl FnOnce(&str, &Path) -> Proc) {
        self.plant = Some(start(&self.prefix, &self.dir));
    }

    /// `rac VERB ARGS --prefix P --connect 10`, to its end.
    ///
    /// # Panics
    /// If `rac` cannot be run.
    #[must_use]
    pub fn rac(&self, verb: &str, args: &[&str]) -> Output {
        self.command(verb, args).output().expect("rac runs")
    }

    /// `rac VERB ARGS --prefix P --connect 10`, started, its output piped.
    ///
    /// # Panics
    /// If `rac` cannot be started.
    #[must_use]
    pub fn spawn(&self, verb: &str, args: &[&str]) -> Child {
        self.command(verb, args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("rac starts")
    }

    /// `rac VERB ARGS --prefix P --connect 10`, to be run.
    #[must_use]
    pub fn command(&self, verb: &str, args: &[&str]) -> Command {
        let mut c = Command::new(bin("rac"));
        c.arg(verb)
            .args(args)
            .args(["--prefix", &self.prefix, "--connect", "10"]);
        c
    }

    /// `rac goto ARGS`, tried again while the controller answers `NotRunning` (reason
    /// 19: its loop waits for the plant), for up to 10 s.
    #[must_use]
    pub fn goto_when_running(&self, args: &[&str]) -> Output {
        let not_running = |o: &Output| String::from_utf8_lossy(&o.stderr).contains("reason 19 ");
        let end = Instant::now() + Duration::from_secs(10);
        loop {
            let out = self.rac("goto", args);
            if !not_running(&out) || Instant::now() > end {
                return out;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for the controller's end (clean) and reads its recording.
    ///
    /// # Panics
    /// If the controller does not end cleanly within 300 s, or its recording is unreadable.
    #[must_use]
    pub fn finish(self) -> record::mcap::Recorded {
        let (status, rec, log) = self.end();
        assert!(status.success(), "controller: {status}\n{log}");
        rec
    }

    /// Waits up to 300 s (a plant slower than real time) for the controller's end, however it ends; its exit status, its
    /// recording and its log. The plant is stopped.
    ///
    /// # Panics
    /// If the recording is unreadable.
    #[must_use]
    pub fn end(mut self) -> (ExitStatus, record::mcap::Recorded, String) {
        let status = self.controller.wait(Duration::from_secs(300));
        if let Some(p) = &mut self.plant {
            p.terminate();
        }
        let rec = record::mcap::read(&self.record)
            .unwrap_or_else(|e| panic!("{}: {e}", self.record.display()));
        (status, rec, self.controller.log())
    }
}

/// The exit status and the output of a `rac` command, for messages.
#[must_use]
pub fn said(o: &Output) -> String {
    format!(
        "status {:?}\nstdout: {}\nstderr: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The position of a recorded pose [m].
#[must_use]
pub fn position(pose: &[f64; 7]) -> Vector3<f64> {
    Vector3::new(pose[0], pose[1], pose[2])
}

/// The rotation of a recorded pose.
#[must_use]
pub fn rotation(pose: &[f64; 7]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        pose[3], pose[4], pose[5], pose[6],
    ))
}

/// The final statuses in `statuses` of the goal `request` names.
#[must_use]
pub fn final_of(statuses: &[GoalStatus], request: &GoalRequest) -> Vec<GoalStatus> {
    statuses
        .iter()
        .filter(|s| {
            (s.client_instance, s.goal_id) == (request.client_instance, request.goal_id)
                && s.state().is_ok_and(GoalState::is_final)
        })
        .copied()
        .collect()
}

/// Where the recording's first applied goal, a move of the tip by `by` [m] in the base
/// frame from the first row's reference (orientation kept), left the arm: the row 0.5 s
/// after its one final status, which must be `Reached`, and that row's measured tip off
/// the goal [m] and off the start's rotation [rad].
///
/// # Panics
/// If no goal was applied, it did not end once as reached, or the run ended too soon.
#[must_use]
pub fn reached(rec: &record::mcap::Recorded, by: Vector3<f64>) -> (&Row, f64, f64) {
    let start = rec.rows[0].desired;
    let goal = position(&start) + by;
    let first = rec.goals.first().expect("the loop applied a goal");
    let ended = final_of(&rec.statuses, &first.request);
    assert_eq!(ended.len(), 1, "one final status: {ended:?}");
    assert_eq!(ended[0].state(), Ok(GoalState::Reached), "{ended:?}");
    let end = row_at(&rec.rows, ended[0].time_s + 0.5);
    let dp = (position(&end.actual) - goal).norm();
    let dr = rotation(&end.actual).angle_to(&rotation(&start));
    (end, dp, dr)
}

/// The row at or after `t` [s].
///
/// # Panics
/// If the run ended before.
#[must_use]
pub fn row_at(rows: &[Row], t: f64) -> &Row {
    rows.iter().find(|r| r.t >= t - 1e-9).unwrap_or_else(|| {
        panic!(
            "no row at t = {t} s (the run ended at {})",
            rows.last().map_or(0.0, |r| r.t)
        )
    })
}

/// Asserts the desired motion has no step: its position moves at most `v` [m/s] and its
/// velocity at most `a` [m/s²] per control period (with a margin for the blend of a
/// preemption), tick to tick; over the rows' own times, since a tick the host delayed
/// comes more than a period after the one before.
///
/// # Panics
/// At the first step.
pub fn assert_no_step(rows: &[Row], v: f64, a: f64) {
    for (k, w) in rows.windows(2).enumerate() {
        let dt = (w[1].t - w[0].t).max(DT);
        let dp = (position(&w[1].desired) - position(&w[0].desired)).norm();
        let dv = (Vector3::from_column_slice(&w[1].desired_twist[3..])
            - Vector3::from_column_slice(&w[0].desired_twist[3..]))
        .norm();
        assert!(
            dp <= 2.0 * v * dt,
            "tick {k} (t = {} s): the reference jumped {dp} m",
            w[1].t
        );
        assert!(
            dv <= 2.0 * a * dt,
            "tick {k} (t = {} s): the reference's velocity jumped {dv} m/s",
            w[1].t
        );
    }
}

/// Asserts that the arm did not move over `rows`: the reference within 1e-9 m and 1e-9 rad
/// of the first row's and its velocity below 1e-9, the measured tip within 1 mm and
/// 0.01 rad of it, the joints within 0.01 rad of the first row's.
///
/// # Panics
/// At the first row that moved, naming it.
pub fn assert_still(rows: &[Row]) {
    let first = &rows[0];
    let (p0, r0) = (position(&first.desired), rotation(&first.desired));
    for r in rows {
        let (dp, dr) = (
            (position(&r.desired) - p0).norm(),
            rotation(&r.desired).angle_to(&r0),
        );
        assert!(
            dp < 1e-9 && dr < 1e-9,
            "t = {} s: the reference moved {dp} m, {dr} rad",
            r.t
        );
        assert!(
            r.desired_twist.iter().all(|x| x.abs() < 1e-9),
            "t = {} s: the reference has a velocity {:?}",
            r.t,
            r.desired_twist
        );
        let (dp, dr) = (
            (position(&r.actual) - p0).norm(),
            rotation(&r.actual).angle_to(&r0),
        );
        assert!(
            dp < 1e-3 && dr < 0.01,
            "t = {} s: the tip moved {dp} m, {dr} rad",
            r.t
        );
        for (j, (q, q0)) in r.q.iter().zip(&first.q).enumerate() {
            assert!(
                (q - q0).abs() < 0.01,
                "t = {} s: joint {} moved from {q0} to {q} rad",
                r.t,
                j + 1
            );
        }
    }
}

/// A raw client of the goal services, for the requests `rac goto` cannot make.
pub struct Raw {
    /// Its ports.
    pub ports: ClientPorts,
    /// Its client instance id.
    pub instance: u64,
    /// The last sequence number it sent.
    pub sequence: u64,
}

impl Raw {
    /// Opens the goal services of `prefix` (in the default namespace), waiting up to 10 s
    /// for a controller to make them.
    ///
    /// # Panics
    /// If they cannot be opened by then.
    #[must_use]
    pub fn open(prefix: &str) -> Self {
        let names = ServiceNames::new(prefix).expect("a valid prefix");
        let namespace = Namespace::open(None).expect("the namespace");
        let end = Instant::now() + Duration::from_secs(10);
        let ports = loop {
            match ClientPorts::open(&names, &namespace) {
                Ok(p) => break p,
                Err(e) if Instant::now() > end => panic!("the goal services of {prefix}: {e}"),
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        };
        Self {
            ports,
            instance: 0x7e57,
            sequence: 0,
        }
    }

    /// Sends `r` as goal `goal`, its sequence `skip` further than the next, without waiting.
    ///
    /// # Panics
    /// If it cannot be sent.
    pub fn send(&mut self, mut r: GoalRequest, goal: u64, skip: u64) {
        self.sequence += 1 + skip;
        r.sequence = self.sequence;
        r.client_instance = self.instance;
        r.goal_id = goal;
        r.timestamp_ns = rt::monotonic_ns();
        self.ports.send(&r).expect("the request is sent");
    }

    /// The first status naming goal `goal` that `done` takes, within `timeout`.
    ///
    /// # Panics
    /// If none came.
    pub fn wait_for(
        &mut self,
        goal: u64,
        timeout: Duration,
        done: impl Fn(&GoalStatus) -> bool,
    ) -> GoalStatus {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            while let Some(s) = self.ports.next_status().expect("the statuses") {
                if s.client_instance == self.instance && s.goal_id == goal && done(&s) {
                    return s;
                }
            }
            self.ports
                .wait_for_status(Duration::from_millis(10))
                .expect("the statuses");
        }
        panic!("no status for goal {goal} within {timeout:?}");
    }

    /// Sends `r` as goal `goal` (sequence `skip` further than the next) and returns the
    /// first status naming `answer_goal`.
    ///
    /// # Panics
    /// If none came within 3 s.
    pub fn ask(&mut self, r: GoalRequest, goal: u64, skip: u64, answer_goal: u64) -> GoalStatus {
        self.send(r, goal, skip);
        self.wait_for(answer_goal, Duration::from_secs(3), |_| true)
    }
}

/// A `MoveTo` by `dz` [m] along the base z axis, relative to the reference pose.
#[must_use]
pub fn move_to(dz: f64) -> GoalRequest {
    let mut r = GoalRequest::zeroed();
    r.kind = GoalKind::MoveTo.into();
    r.frame = Frame::Relative.into();
    r.pose_count = 1;
    r.poses[0] = GoalPose {
        position: [0.0, 0.0, dz],
        orientation: [1.0, 0.0, 0.0, 0.0],
    };
    r
}
