//! `rac-bench goals`: goals one after the other from an idle hold (issue 24's goal bench),
//! in two halves: Baxter on the project's simulator (the real `rac-plant` and
//! `rac-controller` on an idle scenario, default `configs/scenarios/paper_idle.toml`; the
//! controller at `--fifo` (80, the simulator at 70), unpinned), then
//! the FR3 on franky-sim (`plant/franka/tests/franky_sim_harness.py` with the Python of
//! `target/ext/venv`, the real `rac-franka-bridge` moved to q₀, the controller on the
//! robot's clock at 1 kHz, `configs/scenarios/fr3_screw.toml` started idle), skipped with a
//! message when franky-sim is not installed (`tools/setup` installs it) or with `--no-fr3`.
//! Both record MCAP; this process sends seeded random reachable goals with the goal client
//! `rac goto` uses ([`GoalClient`]), each after the one before is reached and held 0.6 s
//! of the controller's run clock (the robot's: franky-sim runs slower than real time, so
//! the wall-clock wait is scaled by the rate that clock kept over the goal's motion),
//! and every `--preempt-every`-th one mid-motion of the one before (at 40 % of its planned
//! time on the run clock, at the pace that clock kept over the last goal that ended), each after a further random delay uniform in one control period (so that it is
//! sent at a random phase of the control loop's ticks, not just after the tick that
//! reported the goal before reached). It runs from the workspace's root (the paths above
//! are relative to it).
//!
//! Reachable: each goal is the forward kinematics of joint positions drawn uniformly within
//! ±`--spread` rad of the last goal's (within the joint limits, the tip inside the
//! scenario's workspace box); one the planner refuses (its path leaves the joint limits or
//! the arm cannot follow it) is drawn again, and counted. The goals ask for the scenario's
//! default limits (`[goals.default]`).
//!
//! Measured from the recording, per goal: reached or not (tip within 1 mm and 0.01 rad of
//! the goal at its `Reached` status + 0.5 s); the reference's largest |v|, |a|, |j| over
//! its motion against the limits (ṗ_d and ω_d as recorded, base frame; a and j by finite
//! differences over the control period, so they average over one or two ticks); at a
//! preemption, the per-tick change of the reference's position, velocity and acceleration
//! at the switch beside what one tick at the limits allows; and the latency from the
//! request's stamp to the wake-up of the first tick that applied it (the controller's
//! own measurement), in µs and control periods; and from the controller's
//! `--summary-json`, that latency in its parts over every goal it applied (the bench's and
//! its start-up holds): stamp → read by the tick's goal desk → checked and handed over → the
//! applying tick's wake-up, and how many the first tick after their stamp applied.
//! Nothing is asserted.

use super::{
    BenchError, Machine, RtSettings, check, load_scenario, tolerance_periods, unique_prefix,
};
use crate::goal_client::{GoalClient, GoalError, Target};
use model::udq;
use nalgebra::{SVector, UnitQuaternion, Vector3};
use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest};
use protocol::controller_to_client::{GoalState, GoalStatus, ReasonCode};
use rand_distr::{Distribution, Uniform};
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::SeedableRng;
use record::Row;
use rt::child::{Proc, sibling};
use scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::Stdio;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Joints of the arms this bench drives (Baxter's, the FR3's).
const N: usize = 7;
/// Draws of a reachable goal before the half ends early.
const DRAWS: u32 = 50;
/// How long a goal is held after it is reached before the next is sent [s of the
/// controller's run clock].
const SETTLE: f64 = 0.6;
/// When a goal's error is measured: this long after its `Reached` status [s of the run
/// clock].
const AFTER: f64 = 0.5;

/// What `rac-bench goals` runs.
#[derive(Clone, Debug, Serialize)]
pub struct GoalsConfig {
    /// The idle scenario (absolute).
    pub scenario: PathBuf,
    /// Goals sent.
    pub goals: u32,
    /// Seed of the draws.
    pub seed: u64,
    /// Every this-many-th goal is sent mid-motion of the one before (0: none).
    pub preempt_every: u32,
    /// Half-width of the joint-space draw about the last goal [rad].
    pub spread: f64,
    /// Stall tolerance of both processes [ms] (0: their defaults).
    pub stall_tolerance_ms: f64,
    /// Logs and the recording.
    pub out: PathBuf,
    /// The FR3 half, if franky-sim is there and not switched off.
    pub fr3: Option<Fr3>,
    /// Why the FR3 half does not run, if it does not.
    pub fr3_skipped: Option<String>,
    /// The controller's real-time settings, and the simulator's ten below.
    pub rt: RtSettings,
}

/// The FR3 half's set-up.
#[derive(Clone, Debug, Serialize)]
pub struct Fr3 {
    /// The venv's Python (imports `franky_sim`).
    pub python: PathBuf,
    /// The franky-sim harness.
    pub harness: PathBuf,
    /// `fr3_screw.toml` (franky-sim's arm model, its gains) started idle, written under
    /// `out`.
    pub scenario: PathBuf,
    /// The bridge's settings for the simulator's address, written under `out`.
    pub settings: PathBuf,
}

/// The simulator's address (loopback; the franky-sim tests use 127.0.0.2-31).
const FR3_ADDR: &str = "127.0.0.41";

/// The reference's peak over a goal's motion, [translation, rotation].
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Peaks {
    /// Largest |ṗ_d| [m/s], |ω_d| [rad/s].
    pub velocity: [f64; 2],
    /// Largest |p̈_d| [m/s²], |ω̇_d| [rad/s²] (differences of the recorded twist).
    pub acceleration: [f64; 2],
    /// Largest |p⃛_d| [m/s³], |ω̈_d| [rad/s³] (second differences).
    pub jerk: [f64; 2],
}

/// The reference at a preemption: the largest per-tick change over the switching tick and
/// the two after it, [translation, rotation], and what one period at the limits allows.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Switch {
    /// Change of the position [m] and orientation [rad] over the switching tick.
    pub pose: [f64; 2],
    /// Change of ṗ_d [m/s] and ω_d [rad/s].
    pub velocity: [f64; 2],
    /// Change of p̈_d [m/s²] and ω̇_d [rad/s²] (differences).
    pub acceleration: [f64; 2],
    /// v_max·T, a_max·T, j_max·T of the translation: a step larger than these is a step.
    pub allowed: [f64; 3],
    /// The reference's speed when the switch came [m/s] (it was moving).
    pub speed: f64,
}

/// One goal's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct GoalRow {
    /// 1, 2, …
    pub index: u32,
    /// Sent mid-motion of the goal before.
    pub preempting: bool,
    /// Draws the planner refused before this one.
    pub refused_draws: u32,
    /// Its final state (`Reached`, `Preempted`, …).
    pub state: String,
    /// Straight-line distance from where the reference was to the goal [m].
    pub distance_m: f64,
    /// Planned duration [s] (its `Accepted` status).
    pub planned_s: f64,
    /// Tip's distance from the goal at its `Reached` status + 0.5 s [m] (NaN if not reached).
    pub position_error_m: f64,
    /// Tip's orientation error then [rad].
    pub orientation_error_rad: f64,
    /// Within 1 mm and 0.01 rad then.
    pub reached: bool,
    /// How long the goal was held from its `Reached` status until the next goal moved the
    /// reference, or the recording ended [s of the run clock] (NaN if not reached). Under
    /// 0.5 s the error was not measured (NaN): the row then would be on the next goal's path.
    pub held_s: f64,
    /// The reference's peaks over its motion.
    pub peaks: Peaks,
    /// Request stamp → first tick that applied it [µs].
    pub latency_us: f64,
    /// The same in control periods.
    pub latency_ticks: f64,
    /// The step at its switch, if it preempted.
    pub switch: Option<Switch>,
}

/// Percentiles of one part of the latency as the controller's summary prints them [µs].
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
pub struct Part {
    /// Goals measured.
    pub count: u64,
    /// Median [µs].
    pub p50: f64,
    /// 99th percentile [µs].
    pub p99: f64,
    /// Largest [µs].
    pub max: f64,
}

/// The goal latency in its parts (the controller's `goals.parts`), over every goal it
/// applied.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
pub struct LatencyParts {
    /// Request stamp → read by the tick's goal desk.
    pub to_read_us: Part,
    /// Read → checked and handed over to the loop.
    pub check_us: Part,
    /// Handed over → the wake-up of the tick that applied it.
    pub to_tick_us: Part,
    /// Applied by the first tick to start after the stamp.
    pub first_tick: u64,
    /// Applied by a later tick.
    pub later_tick: u64,
}

/// The controller's summary's goal latency: the whole and its parts.
fn latency_parts(stdout: &str) -> Option<(Part, LatencyParts)> {
    stdout.lines().find_map(|l| {
        let v: serde_json::Value = serde_json::from_str(l).ok()?;
        let g = v.get("goals")?;
        Some((
            Part::deserialize(g.get("latency_us")?).ok()?,
            LatencyParts::deserialize(g.get("parts")?).ok()?,
        ))
    })
}

/// One half of `rac-bench goals`: one arm on one plant.
#[derive(Clone, Debug, Serialize)]
pub struct GoalsHalf {
    /// The arm and its plant.
    pub arm: String,
    /// Its scenario.
    pub scenario: PathBuf,
    /// The limits every goal asked for: velocity, acceleration, jerk, each [translation,
    /// rotation] [m/s, rad/s; m/s², rad/s²; m/s³, rad/s³].
    pub limits: [[f64; 2]; 3],
    /// The control period [s].
    pub period_s: f64,
    /// Per goal.
    pub rows: Vec<GoalRow>,
    /// Latency percentiles [µs]: p50, p99, max (nearest rank).
    pub latency_us: [f64; 3],
    /// The same in control periods.
    pub latency_ticks: [f64; 3],
    /// The controller's own latency percentiles over every goal it applied, and their
    /// parts (`None`: no summary).
    pub parts: Option<(Part, LatencyParts)>,
    /// Why fewer goals than asked were sent (every draw refused), if so.
    pub ended_early: Option<String>,
    /// How the controller ended (it fails a run whose tip ends far from its reference).
    pub controller_exit: String,
}

/// `rac-bench goals`' report.
#[derive(Clone, Debug, Serialize)]
pub struct GoalsReport {
    /// Where it ran.
    pub machine: Machine,
    /// What it ran.
    pub config: GoalsConfig,
    /// Baxter on the simulator, then the FR3 on franky-sim if it ran.
    pub halves: Vec<GoalsHalf>,
}

/// `rac-bench goals`' settings from its flags.
///
/// # Errors
/// [`BenchError::Setup`] for a scenario that cannot be loaded, or not a 7-joint arm.
#[expect(
    clippy::too_many_arguments,
    reason = "one per flag of `rac-bench goals`"
)]
pub fn goals_config(
    scenario: &std::path::Path,
    goals: u32,
    seed: u64,
    preempt_every: u32,
    spread: f64,
    stall_tolerance_ms: f64,
    out: &std::path::Path,
    fr3: bool,
    rt: RtSettings,
) -> Result<(GoalsConfig, Scenario), BenchError> {
    let (abs, s) = load_scenario(scenario)?;
    s.chain::<N>().map_err(|e| {
        BenchError::Setup(format!(
            "{}: the goal bench drives {N}-joint arms: {e}",
            abs.display()
        ))
    })?;
    std::fs::create_dir_all(out)
        .map_err(|e| BenchError::Setup(format!("{}: {e}", out.display())))?;
    let (fr3, fr3_skipped) = if fr3 {
        match fr3_setup(out)? {
            Ok(f) => (Some(f), None),
            Err(why) => (None, Some(why)),
        }
    } else {
        (None, Some("--no-fr3".into()))
    };
    Ok((
        GoalsConfig {
            scenario: abs,
            goals,
            seed,
            preempt_every,
            spread,
            stall_tolerance_ms,
            out: out.to_owned(),
            fr3,
            fr3_skipped,
            rt,
        },
        s,
    ))
}

/// The FR3 half's files, or why it cannot run (franky-sim missing).
fn fr3_setup(out: &std::path::Path) -> Result<Result<Fr3, String>, BenchError> {
    let python = PathBuf::from("target/ext/venv/bin/python");
    let imports = python.is_file()
        && std::process::Command::new(&python)
            .args(["-c", "import franky_sim"])
            .output()
            .is_ok_and(|o| o.status.success());
    if !imports {
        return Ok(Err(format!(
            "franky-sim is not installed ({} cannot import franky_sim; run tools/setup)",
            python.display()
        )));
    }
    let bad = |p: &std::path::Path, e: &dyn std::fmt::Display| {
        BenchError::Setup(format!("{}: {e}", p.display()))
    };
    let abs = |p: &str| std::fs::canonicalize(p).map_err(|e| bad(std::path::Path::new(p), &e));
    let harness = abs("plant/franka/tests/franky_sim_harness.py")?;
    let src = abs("configs/scenarios/fr3_screw.toml")?;
    let text = std::fs::read_to_string(&src).map_err(|e| bad(&src, &e))?;
    let mut doc: toml::Table = text.parse().map_err(|e| bad(&src, &e))?;
    let dir = src.parent().unwrap_or(std::path::Path::new("."));
    let urdf = doc
        .get("robot")
        .and_then(|r| r.get("urdf"))
        .and_then(toml::Value::as_str)
        .map(|u| dir.join(u).display().to_string())
        .ok_or_else(|| bad(&src, &"no robot.urdf"))?;
    doc.get_mut("robot")
        .and_then(toml::Value::as_table_mut)
        .map(|t| t.insert("urdf".into(), toml::Value::String(urdf)))
        .ok_or_else(|| bad(&src, &"no [robot]"))?;
    let mut idle = toml::Table::new();
    idle.insert("kind".into(), toml::Value::String("idle".into()));
    doc.insert("trajectory".into(), toml::Value::Table(idle));
    let scenario = out.join("fr3_idle.toml");
    let body = toml::to_string(&doc).map_err(|e| bad(&scenario, &e))?;
    std::fs::write(
        &scenario,
        format!(
            "# Written by rac-bench goals: {} started idle.\n{body}",
            src.display()
        ),
    )
    .map_err(|e| bad(&scenario, &e))?;
    let bridge = abs("configs/bridges/franka.toml")?;
    let text = std::fs::read_to_string(&bridge).map_err(|e| bad(&bridge, &e))?;
    let mut doc: toml::Table = text.parse().map_err(|e| bad(&bridge, &e))?;
    doc.insert("robot".into(), toml::Value::String(FR3_ADDR.into()));
    // franky-sim runs slower than real time: a stall-tolerant watchdog (100 ms), as its
    // tests.
    doc.insert("command_timeout_periods".into(), toml::Value::Integer(100));
    let settings = out.join("franka-sim.toml");
    let body = toml::to_string(&doc).map_err(|e| bad(&settings, &e))?;
    std::fs::write(&settings, body).map_err(|e| bad(&settings, &e))?;
    Ok(Ok(Fr3 {
        python,
        harness,
        scenario,
        settings,
    }))
}

/// Draws goals around the last one: joint positions within the limits and ±spread, their
/// tip inside the workspace.
struct Draw {
    chain: model::Chain<N>,
    rng: Pcg64Mcg,
    q: SVector<f64, N>,
    spread: f64,
    workspace: [[f64; 3]; 2],
}

impl Draw {
    /// Joint positions and their tip pose.
    fn next(&mut self) -> Option<(SVector<f64, N>, udq::Pose)> {
        for _ in 0..DRAWS {
            let mut q = self.q;
            for (i, j) in self.chain.joints().iter().enumerate() {
                let (lo, hi) = (
                    (q[i] - self.spread).max(j.limits.lower + 0.05),
                    (q[i] + self.spread).min(j.limits.upper - 0.05),
                );
                if lo < hi {
                    q[i] = Uniform::new(lo, hi).ok()?.sample(&mut self.rng);
                }
            }
            let pose = self.chain.forward_kinematics(&q);
            let p = udq::position(&pose);
            let [lo, hi] = self.workspace;
            if (0..3).all(|k| p[k] > lo[k] + 0.02 && p[k] < hi[k] - 0.02) {
                return Some((q, pose));
            }
        }
        None
    }
}

fn move_to(pose: &udq::Pose, limits: &scenario::goals::Limits) -> GoalRequest {
    let p = udq::position(pose);
    let r = pose.rotation();
    let mut g = GoalRequest::zeroed();
    g.kind = GoalKind::MoveTo.into();
    g.frame = Frame::Base.into();
    g.pose_count = 1;
    g.poses[0] = GoalPose {
        position: [p.x, p.y, p.z],
        orientation: [r.w, r.i, r.j, r.k],
    };
    g.max_velocity = limits.velocity;
    g.max_acceleration = limits.acceleration;
    g.max_jerk = limits.jerk;
    g
}

/// A goal sent: its id, pose, the draws refused before it, its `Accepted` status.
struct Sent {
    id: u64,
    pose: udq::Pose,
    refused: u32,
    accepted: GoalStatus,
    preempting: bool,
}

/// Runs `rac-bench goals`: the Baxter half, then the FR3 half if it is set up.
///
/// # Errors
/// [`BenchError`]: the binaries, the children, the goal client, the recording.
pub fn goals(
    machine: Machine,
    config: GoalsConfig,
    scenario: &Scenario,
    stop: &AtomicBool,
) -> Result<GoalsReport, BenchError> {
    let mut halves = vec![baxter_half(&config, scenario, stop)?];
    if let Some(fr3) = &config.fr3 {
        check(stop)?;
        halves.push(fr3_half(&config, fr3, stop)?);
    }
    Ok(GoalsReport {
        machine,
        config,
        halves,
    })
}

fn baxter_half(
    config: &GoalsConfig,
    scenario: &Scenario,
    stop: &AtomicBool,
) -> Result<GoalsHalf, BenchError> {
    let period = scenario.control_period();
    let prefix = unique_prefix();
    let file = config.scenario.display().to_string();
    let mut plant_args = vec!["--scenario".into(), file, "--prefix".into(), prefix.clone()];
    plant_args.extend(config.rt.unpinned_flags(10, false));
    let mut ctl_args = Vec::new();
    if let Some(p) = tolerance_periods(config.stall_tolerance_ms, period) {
        plant_args.extend(["--command-timeout-periods".into(), p.to_string()]);
        ctl_args.extend(["--max-state-age-periods".into(), p.to_string()]);
    }
    let log = |who: &str| config.out.join(format!("goals-baxter-{who}.log"));
    eprintln!("rac-bench goals: Baxter on rac-plant");
    let plant = Proc::spawn(
        "rac-plant",
        &sibling("rac-plant")?,
        &plant_args,
        &log("plant"),
        Stdio::null(),
    )?;
    half(
        config,
        "Baxter on rac-plant",
        (&config.scenario, scenario),
        &prefix,
        ctl_args,
        vec![plant],
        stop,
    )
}

/// Waits up to `timeout` for `text` in the log of `p`.
fn wait_log(p: &mut Proc, text: &str, timeout: Duration) -> Result<(), BenchError> {
    let end = std::time::Instant::now() + timeout;
    loop {
        if std::fs::read_to_string(p.log()).is_ok_and(|l| l.contains(text)) {
            return Ok(());
        }
        if let Some(e) = p.poll() {
            return Err(BenchError::Child(format!(
                "{} exited ({}) before logging '{text}'\n{}",
                p.log().display(),
                e.describe(),
                p.log_tail(6)
            )));
        }
        if std::time::Instant::now() > end {
            return Err(BenchError::Child(format!(
                "no '{text}' in {} within {timeout:?}\n{}",
                p.log().display(),
                p.log_tail(6)
            )));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn fr3_half(config: &GoalsConfig, fr3: &Fr3, stop: &AtomicBool) -> Result<GoalsHalf, BenchError> {
    let scenario = Scenario::load(&fr3.scenario).map_err(|e| BenchError::Setup(e.to_string()))?;
    let prefix = unique_prefix();
    let log = |who: &str| config.out.join(format!("goals-fr3-{who}.log"));
    eprintln!("rac-bench goals: FR3 on franky-sim at {FR3_ADDR}");
    let sim_args: Vec<String> = vec![
        "-u".into(),
        fr3.harness.display().to_string(),
        "-s".into(),
        "mujoco".into(),
        "--hostname".into(),
        FR3_ADDR.into(),
    ];
    let sim_out = std::fs::File::create(log("franky-sim-stdout"))
        .map_err(|e| BenchError::Setup(format!("{}: {e}", log("franky-sim-stdout").display())))?;
    let mut sim = Proc::spawn(
        "franky-sim",
        &fr3.python,
        &sim_args,
        &log("franky-sim"),
        Stdio::from(sim_out),
    )?;
    let ready = std::time::Instant::now() + Duration::from_secs(120);
    let said = |file: PathBuf| {
        std::fs::read_to_string(file).is_ok_and(|l| l.contains("Connect to the server using"))
    };
    while !said(log("franky-sim")) && !said(log("franky-sim-stdout")) {
        if sim.poll().is_some() || std::time::Instant::now() > ready {
            return Err(BenchError::Child(format!(
                "franky-sim did not start\n{}",
                sim.log_tail(6)
            )));
        }
        check(stop)?;
        std::thread::sleep(Duration::from_millis(100));
    }
    let bridge_args: Vec<String> = [
        "--scenario",
        &fr3.scenario.display().to_string(),
        "--config",
        &fr3.settings.display().to_string(),
        "--prefix",
        &prefix,
        "--realtime-ignore",
        "--move-to-start",
    ]
    .map(String::from)
    .to_vec();
    let mut bridge = Proc::spawn(
        "rac-franka-bridge",
        &sibling("rac-franka-bridge")?,
        &bridge_args,
        &log("bridge"),
        Stdio::null(),
    )?;
    wait_log(&mut bridge, "plant started", Duration::from_secs(60))?;
    let ctl_args = ["--timing", "plant", "--plant-timeout", "20"]
        .into_iter()
        .chain(["--max-state-age-periods", "100"])
        .map(String::from)
        .collect();
    half(
        config,
        "FR3 on franky-sim",
        (&fr3.scenario, &scenario),
        &prefix,
        ctl_args,
        vec![bridge, sim],
        stop,
    )
}

/// One half: the controller on `prefix` with `ctl_args`, beside `plant` (stopped after it,
/// in order), the goals sent, the recording measured.
fn half(
    config: &GoalsConfig,
    arm: &str,
    (file, scenario): (&PathBuf, &Scenario),
    prefix: &str,
    mut ctl_args: Vec<String>,
    mut plant: Vec<Proc>,
    stop: &AtomicBool,
) -> Result<GoalsHalf, BenchError> {
    let period = scenario.control_period();
    let tag = if arm.starts_with("FR3") {
        "fr3"
    } else {
        "baxter"
    };
    let record = config.out.join(format!("goals-{tag}.mcap"));
    ctl_args.extend(
        [
            "--scenario",
            &file.display().to_string(),
            "--prefix",
            prefix,
            "--record",
            &record.display().to_string(),
            "--summary-json",
        ]
        .map(String::from),
    );
    ctl_args.extend(config.rt.unpinned_flags(0, true));
    let mut controller = Proc::spawn(
        "rac-controller",
        &sibling("rac-controller")?,
        &ctl_args,
        &config.out.join(format!("goals-{tag}-controller.log")),
        Stdio::piped(),
    )?;
    let target = Target {
        prefix: prefix.to_owned(),
        ipc_root: None,
        connect: 10.0,
        controller: 0,
        json: false,
    };
    let sent = send_all(config, scenario, &target, stop);
    let ended = controller.terminate();
    let parts = latency_parts(&controller.stdout());
    for p in &mut plant {
        p.terminate();
    }
    let (sent, ended_early) = sent?;
    let rec = record::mcap::read(&record).map_err(|e| {
        BenchError::Child(format!(
            "{}: {e}; the controller exited with {}\n{}",
            record.display(),
            ended.describe(),
            controller.log_tail(6)
        ))
    })?;
    let l = scenario.goals.resolve().default;
    let limits = [l.velocity, l.acceleration, l.jerk];
    let rows = measure(&sent, &rec, &limits, period);
    let pick = |f: fn(&GoalRow) -> f64| {
        let mut v: Vec<f64> = rows.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        if v.is_empty() {
            [f64::NAN; 3]
        } else {
            [rank(0.5), rank(0.99), v[v.len() - 1]]
        }
    };
    Ok(GoalsHalf {
        arm: arm.to_owned(),
        scenario: file.clone(),
        latency_us: pick(|r| r.latency_us),
        latency_ticks: pick(|r| r.latency_ticks),
        parts,
        limits,
        period_s: period,
        rows,
        ended_early,
        controller_exit: ended.describe(),
    })
}

/// Sends the goals one after the other, as the module says; with why it ended early if
/// every draw of a goal was refused.
fn send_all(
    config: &GoalsConfig,
    scenario: &Scenario,
    target: &Target,
    stop: &AtomicBool,
) -> Result<(Vec<Sent>, Option<String>), BenchError> {
    let client_err = |e: GoalError| BenchError::Child(format!("goal client: {e}"));
    let mut client = GoalClient::open(target).map_err(client_err)?;
    let g = scenario.goals.resolve();
    let chain = scenario
        .chain::<N>()
        .map_err(|e| BenchError::Setup(e.to_string()))?;
    let mut draw = Draw {
        chain,
        rng: Pcg64Mcg::seed_from_u64(config.seed),
        q: SVector::from_column_slice(&scenario.initial.q),
        spread: config.spread,
        workspace: [g.workspace_min, g.workspace_max],
    };
    wait_running(&mut client, stop).map_err(client_err)?;
    // The send phase against the loop's ticks: uniform over one period.
    let mut phase = Pcg64Mcg::seed_from_u64(config.seed ^ 0x9e37_79b9_7f4a_7c15);
    let period = scenario.control_period();
    let mut random_phase = || {
        Uniform::new(0.0, period).map_or(Duration::ZERO, |u| {
            Duration::from_secs_f64(u.sample(&mut phase))
        })
    };
    let mut sent: Vec<Sent> = Vec::new();
    let mut pace = 1.0;
    for index in 1..=config.goals {
        check(stop)?;
        let preempting = config.preempt_every > 0 && index > 1 && index % config.preempt_every == 0;
        if preempting && let Some(last) = sent.last() {
            // Mid-motion of the one before: at 40 % of its planned time on the run clock,
            // at the pace that clock kept over the last goal that ended.
            std::thread::sleep(Duration::from_secs_f64(
                0.4 * last.accepted.duration_s / pace,
            ));
        }
        let mut refused = 0;
        let (id, accepted, q, pose) = loop {
            let (q, pose) = draw.next().ok_or_else(|| {
                BenchError::Setup(format!(
                    "goal {index}: no pose within the workspace in {DRAWS} draws"
                ))
            })?;
            std::thread::sleep(random_phase());
            let id = client
                .send(move_to(&pose, &g.default))
                .map_err(client_err)?;
            let first = client
                .wait(id, Duration::from_secs(2), "first", |_| true)
                .map_err(client_err)?;
            match first.state() {
                Ok(GoalState::Rejected) if refused + 1 < DRAWS => refused += 1,
                Ok(GoalState::Rejected) => {
                    let why = format!(
                        "goal {index}: {DRAWS} draws refused, the last: {}",
                        crate::goal_client::reason(&first)
                    );
                    eprintln!("rac-bench goals: {why}");
                    return Ok((sent, Some(why)));
                }
                _ => break (id, first, q, pose),
            }
        };
        draw.q = q;
        sent.push(Sent {
            id,
            pose,
            refused,
            accepted,
            preempting,
        });
        // The next goal preempts this one: do not wait for it.
        let next_preempts = config.preempt_every > 0 && (index + 1) % config.preempt_every == 0;
        if !next_preempts || index == config.goals {
            let timeout = Duration::from_secs_f64(accepted.duration_s + 10.0);
            let last = client
                .wait(id, timeout, "final", GoalState::is_final)
                .map_err(client_err)?;
            eprintln!(
                "rac-bench goals: goal {index}/{} {}",
                config.goals,
                crate::goal_client::describe(&last)
            );
            pace = clock_rate(&accepted, &last);
            std::thread::sleep(settle_wall(pace));
        }
    }
    Ok((sent, None))
}

/// The wall time that holds a goal for [`SETTLE`] of the controller's run clock: that
/// clock is the plant's (franky-sim's robot time runs at about half real time here), so the
/// wait is scaled by the `rate` the clock kept from the goal's `Accepted` to its final
/// status ([`clock_rate`]), and the wait beyond
/// `SETTLE` doubled for the clock's changes of pace (measured: a final hold at 0.29 of real
/// time after a motion at 0.46): `SETTLE · (2/rate − 1)`, `SETTLE` itself in real time,
/// the rate taken as at least 0.05.
fn settle_wall(rate: f64) -> Duration {
    Duration::from_secs_f64(SETTLE * (2.0 / rate - 1.0))
}

/// The pace of the controller's run clock against real time from a goal's `Accepted` to
/// its final status (both carry the run clock and the controller's monotonic clock),
/// within 0.05..=1 (1 with nothing to measure).
fn clock_rate(accepted: &GoalStatus, last: &GoalStatus) -> f64 {
    let run = last.time_s - accepted.time_s;
    let wall = last.timestamp_ns.saturating_sub(accepted.timestamp_ns) as f64 * 1e-9;
    let rate = if run > 0.0 && wall > 0.0 {
        run / wall
    } else {
        1.0
    };
    rate.clamp(0.05, 1.0)
}

/// The row [`AFTER`] s of the run clock after a goal's `Reached` status at `reached_t`, if
/// it comes before row `end` (where the next goal moved the reference, or the recording's
/// end): a row after `end` is on the next goal's path, not the held goal.
fn settled_row(rows: &[Row], reached_t: f64, end: usize) -> Option<&Row> {
    let i = rows.iter().position(|r| r.t >= reached_t + AFTER - 1e-9)?;
    rows.get(i).filter(|_| i < end)
}

/// Holds until the controller's loop runs (a hold of the idle arm keeps its pose; before
/// the loop's first tick it is refused `NotRunning`).
fn wait_running(client: &mut GoalClient, stop: &AtomicBool) -> Result<(), GoalError> {
    let mut hold = GoalRequest::zeroed();
    hold.kind = GoalKind::Hold.into();
    for _ in 0..500 {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
        let id = client.send(hold)?;
        let s = client.wait(id, Duration::from_secs(2), "first", |_| true)?;
        if s.reason != ReasonCode::NotRunning as u32 {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

fn lin(v: &[f64; 6]) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

fn ang(v: &[f64; 6]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn pos(p: &[f64; 7]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

fn rot(p: &[f64; 7]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(p[3], p[4], p[5], p[6]))
}

/// The reference's velocity peaks over `rows`, and its acceleration and jerk peaks by
/// first and second differences of the twist over the rows' times.
fn peaks(rows: &[Row], period: f64) -> Peaks {
    let mut p = Peaks::default();
    let twist = |r: &Row| [lin(&r.desired_twist), ang(&r.desired_twist)];
    for r in rows {
        let [v, w] = twist(r);
        p.velocity = [p.velocity[0].max(v.norm()), p.velocity[1].max(w.norm())];
    }
    // Over the rows' own times: a tick the host delayed steps the run clock by more than
    // one period (the rows then are further apart).
    for w in rows.windows(3) {
        let [a, b, c] = [twist(&w[0]), twist(&w[1]), twist(&w[2])];
        let (h0, h1) = ((w[1].t - w[0].t).max(period), (w[2].t - w[1].t).max(period));
        for k in 0..2 {
            let (acc0, acc1) = ((b[k] - a[k]) / h0, (c[k] - b[k]) / h1);
            let jerk = (acc1 - acc0).norm() / (0.5 * (h0 + h1));
            p.acceleration[k] = p.acceleration[k].max(acc1.norm());
            p.jerk[k] = p.jerk[k].max(jerk);
        }
    }
    p
}

fn measure(
    sent: &[Sent],
    rec: &record::mcap::Recorded,
    limits: &[[f64; 2]; 3],
    period: f64,
) -> Vec<GoalRow> {
    let applied = |id: u64| rec.goals.iter().find(|g| g.request.goal_id == id);
    let row_index = |t: f64| {
        rec.rows
            .iter()
            .position(|r| r.t >= t - 1e-9)
            .unwrap_or(rec.rows.len())
    };
    let mut out = Vec::new();
    for (k, s) in sent.iter().enumerate() {
        let last = rec
            .statuses
            .iter()
            .filter(|st| st.goal_id == s.id && st.client_instance == s.accepted.client_instance)
            .find(|st| st.state().is_ok_and(GoalState::is_final));
        let state = last
            .and_then(|st| st.state().ok())
            .map_or_else(|| "no final status".to_owned(), |st| st.name().to_owned());
        let a = applied(s.id);
        let start = a.map_or(rec.rows.len(), |a| row_index(a.t));
        let end = match sent.get(k + 1).and_then(|n| applied(n.id)) {
            Some(n) => row_index(n.t),
            None => rec.rows.len(),
        };
        let goal_p = udq::position(&s.pose);
        let goal_r = s.pose.rotation();
        let (mut dp, mut dr, mut held) = (f64::NAN, f64::NAN, f64::NAN);
        if let Some(st) = last.filter(|st| st.state() == Ok(GoalState::Reached)) {
            let until = match sent.get(k + 1).and_then(|n| applied(n.id)) {
                Some(n) => n.t,
                None => rec.rows.last().map_or(st.time_s, |r| r.t),
            };
            held = until - st.time_s;
            if let Some(r) = settled_row(&rec.rows, st.time_s, end) {
                dp = (pos(&r.actual) - goal_p).norm();
                dr = rot(&r.actual).angle_to(&goal_r);
            }
        }
        let from = rec
            .rows
            .get(start.saturating_sub(1))
            .map_or(goal_p, |r| pos(&r.desired));
        let switch = (s.preempting && start >= 3 && start + 1 < rec.rows.len()).then(|| {
            let r = &rec.rows;
            // Per period: a tick the host delayed is further from the one before.
            let d = |i: usize| {
                let (a, b) = (&r[i - 1], &r[i]);
                let n = ((b.t - a.t) / period).round().max(1.0);
                let (va, vb) = (lin(&a.desired_twist), lin(&b.desired_twist));
                let (wa, wb) = (ang(&a.desired_twist), ang(&b.desired_twist));
                (
                    [
                        (pos(&b.desired) - pos(&a.desired)).norm() / n,
                        rot(&b.desired).angle_to(&rot(&a.desired)) / n,
                    ],
                    [(vb - va) / n, (wb - wa) / n],
                )
            };
            // The switching tick and the two after it: the new profile starts from the
            // reference's state at the switch, so a step would show in any of them.
            let (mut pose, mut velocity, mut acceleration) =
                ([0.0_f64; 2], [0.0_f64; 2], [0.0_f64; 2]);
            for i in start..(start + 3).min(r.len()) {
                let (p, [dv, dw]) = d(i);
                let (_, [dv0, dw0]) = d(i - 1);
                for (k, (x, x0)) in [(dv, dv0), (dw, dw0)].into_iter().enumerate() {
                    pose[k] = f64::max(pose[k], p[k]);
                    velocity[k] = velocity[k].max(x.norm());
                    acceleration[k] = acceleration[k].max((x - x0).norm() / period);
                }
            }
            Switch {
                pose,
                velocity,
                acceleration,
                allowed: [
                    limits[0][0] * period,
                    limits[1][0] * period,
                    limits[2][0] * period,
                ],
                speed: lin(&r[start - 1].desired_twist).norm(),
            }
        });
        let latency_ns = a.map_or(0, |a| a.latency_ns) as f64;
        out.push(GoalRow {
            index: (k + 1) as u32,
            preempting: s.preempting,
            refused_draws: s.refused,
            state,
            distance_m: (goal_p - from).norm(),
            planned_s: s.accepted.duration_s,
            position_error_m: dp,
            orientation_error_rad: dr,
            reached: dp < 1e-3 && dr < 0.01,
            held_s: held,
            peaks: peaks(&rec.rows[start.min(end)..end], period),
            latency_us: latency_ns / 1e3,
            latency_ticks: latency_ns * 1e-9 / period,
            switch,
        });
    }
    out
}

impl GoalsReport {
    /// The report as tables.
    #[must_use]
    pub fn human(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "{}\ngoals: {} per arm from an idle hold (seed {}; goals k·{} sent mid-motion)\n",
            self.machine.header(),
            c.goals,
            c.seed,
            c.preempt_every,
        );
        for h in &self.halves {
            s += &h.human();
        }
        if let Some(why) = &c.fr3_skipped {
            let _ = writeln!(s, "\nFR3 on franky-sim: skipped: {why}");
        }
        s
    }
}

impl GoalsHalf {
    fn human(&self) -> String {
        let [v, a, j] = self.limits;
        let mut s = format!(
            "\n{} ({})\n\
             limits: v {} m/s, {} rad/s; a {} m/s², {} rad/s²; j {} m/s³, {} rad/s³\n\
             errors at Reached + 0.5 s; peaks of the reference over each goal's motion \
             (a, j by differences over T = {} ms)\n\n",
            self.arm,
            self.scenario.display(),
            v[0],
            v[1],
            a[0],
            a[1],
            j[0],
            j[1],
            self.period_s * 1e3
        );
        let _ = writeln!(
            s,
            "{:>3} {:>9} {:>7} {:>6} {:>9} {:>9} {:>3} {:>13} {:>13} {:>13} {:>9} {:>6}",
            "#",
            "state",
            "dist m",
            "plan s",
            "err mm",
            "err mrad",
            "ok",
            "|v| m/s,rad/s",
            "|a|",
            "|j|",
            "lat µs",
            "ticks"
        );
        for r in &self.rows {
            let pair = |x: [f64; 2]| format!("{:.3},{:.3}", x[0], x[1]);
            let _ = writeln!(
                s,
                "{:>3} {:>9} {:>7.3} {:>6.2} {:>9.3} {:>9.3} {:>3} {:>13} {:>13} {:>13} {:>9.0} {:>6.2}{}{}",
                r.index,
                r.state,
                r.distance_m,
                r.planned_s,
                r.position_error_m * 1e3,
                r.orientation_error_rad * 1e3,
                if r.reached { "yes" } else { "no" },
                pair(r.peaks.velocity),
                pair(r.peaks.acceleration),
                pair(r.peaks.jerk),
                r.latency_us,
                r.latency_ticks,
                if r.preempting { "  (preempting)" } else { "" },
                if r.refused_draws > 0 {
                    format!("  ({} draws refused)", r.refused_draws)
                } else {
                    String::new()
                }
            );
        }
        for r in &self.rows {
            if let Some(w) = &r.switch {
                let _ = writeln!(
                    s,
                    "\npreemption by goal {} at {:.3} m/s: per tick Δx {:.2e} m (v·T {:.2e}), \
                     Δv {:.2e} m/s (a·T {:.2e}), Δa {:.2e} m/s² (j·T {:.2e}); \
                     rotation Δ {:.2e} rad, {:.2e} rad/s, {:.2e} rad/s²",
                    r.index,
                    w.speed,
                    w.pose[0],
                    w.allowed[0],
                    w.velocity[0],
                    w.allowed[1],
                    w.acceleration[0],
                    w.allowed[2],
                    w.pose[1],
                    w.velocity[1],
                    w.acceleration[1]
                );
            }
        }
        if let Some(why) = &self.ended_early {
            let _ = writeln!(s, "\nended early: {why}");
        }
        let _ = writeln!(s, "the controller: {}", self.controller_exit);
        let reached = self.rows.iter().filter(|r| r.reached).count();
        let to_reach = self.rows.iter().filter(|r| r.state != "Preempted").count();
        let brief = self.rows.iter().filter(|r| r.held_s < AFTER).count();
        if brief > 0 {
            let _ = writeln!(
                s,
                "\n{brief} reached goals were held under {AFTER} s (run clock) before the next \
                 moved the reference: their errors were not measured"
            );
        }
        let [p50, p99, max] = self.latency_us;
        let [t50, t99, tmax] = self.latency_ticks;
        let _ = writeln!(
            s,
            "\nreached within 1 mm and 0.01 rad: {reached} of {to_reach} not preempted\n\
             goal sent → first tick using it: p50 {p50:.0} µs ({t50:.2} ticks), \
             p99 {p99:.0} µs ({t99:.2}), max {max:.0} µs ({tmax:.2}) over {} goals",
            self.rows.len()
        );
        match &self.parts {
            Some((whole, p)) => {
                let _ = writeln!(
                    s,
                    "\nthe controller's goal latency over the {} goals it applied (with its \
                     start-up holds) [µs]:\n{:<34}{:>9}{:>9}{:>9}",
                    whole.count, "", "p50", "p99", "max"
                );
                for (label, x) in [
                    ("request stamp → read", &p.to_read_us),
                    ("read → checked, handed over", &p.check_us),
                    ("handed over → the tick's wake-up", &p.to_tick_us),
                    ("stamp → the tick's wake-up", whole),
                ] {
                    let _ = writeln!(s, "{label:<34}{:>9.1}{:>9.1}{:>9.1}", x.p50, x.p99, x.max);
                }
                let _ = writeln!(
                    s,
                    "applied by the first tick after the stamp: {} of {} ({} by a later one)",
                    p.first_tick,
                    p.first_tick + p.later_tick,
                    p.later_tick
                );
            }
            None => {
                let _ = writeln!(s, "the controller printed no goal summary");
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows at 1 kHz of the run clock from 0 to 3 s.
    fn rows() -> Vec<Row> {
        (0..=3000)
            .map(|i| Row {
                t: f64::from(i) * 1e-3,
                ..Row::ZERO
            })
            .collect()
    }

    fn status(time_s: f64, wall_s: f64) -> GoalStatus {
        GoalStatus {
            time_s,
            timestamp_ns: (wall_s * 1e9) as u64,
            ..GoalStatus::zeroed()
        }
    }

    /// Reached at 1.0 s: measured at 1.5 s while the goal is held to 2.0 s; not at all
    /// when the next goal moved the reference at 1.3 s (franky-sim at half speed held a
    /// goal for 0.28 s of robot time after a 0.6 s wall-clock wait, and the row at 1.5 s
    /// was 10-16 mm along the next goal's path), nor past the recording's end.
    #[test]
    fn the_error_is_measured_only_while_the_goal_is_held() {
        let r = rows();
        let at = |t: f64| r.iter().position(|x| x.t >= t - 1e-9).unwrap();
        let row = settled_row(&r, 1.0, at(2.0)).unwrap();
        assert!((row.t - 1.5).abs() < 1e-9, "{}", row.t);
        assert!(settled_row(&r, 1.0, at(1.3)).is_none());
        assert!(settled_row(&r, 2.8, r.len()).is_none(), "past the end");
    }

    /// The wait after `Reached` holds the goal for SETTLE of the run clock and as much
    /// again beyond: at the run clock's measured 0.45 of real time, SETTLE·(2/0.45 − 1) s of
    /// wall time (0.6 s of run time even if the clock slows to 0.29); in real time (or
    /// faster, or with nothing to measure) SETTLE itself.
    #[test]
    fn the_wait_after_reached_is_scaled_to_the_run_clock() {
        let wait = |run: f64, wall: f64| {
            settle_wall(clock_rate(
                &status(1.0, 10.0),
                &status(1.0 + run, 10.0 + wall),
            ))
            .as_secs_f64()
        };
        assert!((wait(0.9, 2.0) - SETTLE * (2.0 / 0.45 - 1.0)).abs() < 1e-6);
        assert!(wait(0.9, 2.0) * 0.29 > SETTLE * 0.99);
        for (run, wall) in [(2.0, 2.0), (3.0, 2.0), (0.0, 0.0)] {
            assert!((wait(run, wall) - SETTLE).abs() < 1e-6, "{run} in {wall}");
        }
        assert!((wait(1e-6, 100.0) - SETTLE * 39.0).abs() < 1e-6);
    }
}
