//! End to end: the real `rac-plant` and `rac-controller` binaries over real iceoryx2
//! services, a unique service prefix per test. Needs the workspace's binaries built in the
//! same profile (`cargo test --workspace` builds them). The tests run one at a time: each
//! starts real-time processes, and on two cores they would only disturb each other.
//! Timing thresholds belong in benchmarks (`rac-bench`); the bounds here are generous.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use protocol::plant_to_controller::{FaultFlags, StatusFlags};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use test_support::fake::StateWatch;
use test_support::{Proc, bin, paper, paper_controller, paper_plant, prefix, repo, scratch};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// A binary of the workspace, its log in `dir`.
fn start(name: &str, args: &[&str], dir: &Path) -> Proc {
    Proc::start(&bin(name), args, dir, &[])
}

#[test]
fn a_lockstep_run_reproduces_the_in_process_simulation_exactly() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("lockstep"), scratch("lockstep"));
    let record = dir.join("plant.csv");
    let mut pl = paper_plant(
        &p,
        &dir,
        &[
            "--lockstep",
            "--duration",
            "20",
            "--record",
            record.to_str().unwrap(),
        ],
    );
    let mut c = paper_controller(&p, &dir, &["--timing", "lockstep", "--duration", "20"]);
    assert!(
        c.wait(Duration::from_secs(120)).success(),
        "controller:\n{}",
        c.log()
    );
    assert!(
        pl.wait(Duration::from_secs(30)).success(),
        "plant:\n{}",
        pl.log()
    );

    let reference = tools::closed_loop::run(&scenario::Scenario::load(&paper()).unwrap()).unwrap();
    let (header, rows) = record::read_csv(&record).unwrap();
    assert_eq!(rows.len(), reference.rows.len(), "one row per control tick");
    assert_eq!(header.joints, reference.joints);
    for (k, (row, s)) in rows.iter().zip(&reference.rows).enumerate() {
        assert_eq!(row.t, s.t, "tick {k}: t");
        assert_eq!(row.state_sequence, k as u64 + 1, "tick {k}: sequence");
        assert_eq!(row.q, s.q, "tick {k}: q");
        assert_eq!(row.qd, s.qd, "tick {k}: q̇");
        assert_eq!(row.tau, s.tau, "tick {k}: τ");
    }
}

#[test]
fn a_real_time_run_gives_consistent_telemetry_the_monitor_reads() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("realtime"), scratch("realtime"));
    let hlog = dir.join("latency.hlog");
    let _pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &["--duration", "3", "--summary-json"]);
    let monitor = Command::new(bin("rac"))
        .args([
            "monitor",
            "--prefix",
            &p,
            "--json",
            "--duration",
            "1.5",
            "--wait",
            "10",
            "--hlog",
        ])
        .arg(&hlog)
        .output()
        .unwrap();
    assert!(
        monitor.status.success(),
        "monitor: {}",
        String::from_utf8_lossy(&monitor.stderr)
    );
    let m: serde_json::Value = serde_json::from_slice(&monitor.stdout).unwrap();
    assert!(
        c.wait(Duration::from_secs(30)).success(),
        "controller:\n{}",
        c.log()
    );
    let summary: serde_json::Value =
        serde_json::from_str(c.stdout().lines().last().unwrap()).unwrap();

    // Every deadline of the 3 s is either a tick or a counted overrun.
    let (ticks, overruns) = (
        summary["ticks"].as_u64().unwrap(),
        summary["overruns"].as_u64().unwrap(),
    );
    assert!(
        (ticks + overruns).abs_diff(601) <= 2,
        "ticks {ticks} + overruns {overruns} for 3 s at 200 Hz"
    );
    assert_eq!(summary["faults"], 0);
    // The monitor saw the controller's loop and its histograms.
    let rate = m["rate_hz"].as_f64().unwrap();
    assert!((150.0..250.0).contains(&rate), "rate {rate}");
    assert!(m["ticks"].as_u64().unwrap() <= ticks);
    for metric in ["wake_latency_us", "compute_us", "state_to_torque_us"] {
        let (p50, max) = (
            m[metric]["p50"].as_f64().unwrap(),
            m[metric]["max"].as_f64().unwrap(),
        );
        assert!(p50 > 0.0 && p50 <= max, "{metric}: {}", m[metric]);
    }
    assert_converged(m["pos_err_m"].as_f64(), m["orient_err_rad"].as_f64());
    assert!(
        std::fs::metadata(&hlog).unwrap().len() > 0,
        "interval log written"
    );
}

/// The paper's run starts 0.206 m and 0.33 rad off; by t = 1.5 s the coupled law has
/// brought that below 1 mm and 2 mrad (a real-time demo run: 0.64 mm, 1.6 mrad). The
/// bounds leave a factor of about ten; a controller that does not track stays near the
/// start.
fn assert_converged(pos_m: Option<f64>, orient_rad: Option<f64>) {
    let (pos, orient) = (pos_m.unwrap(), orient_rad.unwrap());
    assert!(pos < 5e-3 && orient < 2e-2, "error {pos} m, {orient} rad");
}

#[test]
fn the_daemon_runs_at_1_khz() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("1khz"), scratch("1khz"));
    let fast = scenario_with(&dir, "fast.toml", "rate_hz = 200.0", "rate_hz = 1000.0");
    let f = fast.to_str().unwrap();
    // Generous watchdog and state age: this checks the 1 kHz path, not the machine's
    // scheduling jitter (3 ms is within it without SCHED_FIFO; see the README).
    let plant_args = [
        "--scenario",
        f,
        "--prefix",
        &p,
        "--command-timeout-periods",
        "50",
    ];
    let _pl = start("rac-plant", &plant_args, &dir);
    let args = [
        "--scenario",
        f,
        "--prefix",
        &p,
        "--duration",
        "2",
        "--summary-json",
        "--max-state-age-periods",
        "50",
    ];
    let mut c = start("rac-controller", &args, &dir);
    assert!(c.wait(Duration::from_secs(30)).success(), "{}", c.log());
    let summary: serde_json::Value =
        serde_json::from_str(c.stdout().lines().last().unwrap()).unwrap();
    let (ticks, overruns) = (
        summary["ticks"].as_u64().unwrap(),
        summary["overruns"].as_u64().unwrap(),
    );
    assert!(
        (ticks + overruns).abs_diff(2001) <= 2,
        "ticks {ticks} + overruns {overruns} for 2 s at 1 kHz"
    );
    assert_eq!(summary["rate_hz"], 1000.0);
    assert_converged(
        summary["tracking"]["final_pos_err_m"].as_f64(),
        summary["tracking"]["final_orient_err_rad"].as_f64(),
    );
}

#[test]
fn killing_the_plant_is_detected_and_a_restart_works() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("kill_plant"), scratch("kill_plant"));
    let mut pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &[]);
    let watch = StateWatch::new(&p);
    watch
        .until(Duration::from_secs(10), |s| {
            !s.status.contains(StatusFlags::SAFE_STATE)
        })
        .expect("the controller takes over");
    pl.kill9();
    let killed = Instant::now();
    let status = c.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(4), "plant lost; log:\n{}", c.log());
    assert!(c.log().contains("plant lost"), "{}", c.log());
    eprintln!("plant loss detected in {:?}", killed.elapsed());

    // The next start on the same prefix is not disturbed by the dead plant's resources.
    let _pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &["--duration", "1"]);
    assert!(
        c.wait(Duration::from_secs(30)).success(),
        "restart:\n{}",
        c.log()
    );
}

#[test]
fn killing_the_controller_sends_the_plant_to_its_safe_state_and_a_restart_resumes() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("kill_controller"), scratch("kill_controller"));
    let _pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &[]);
    let watch = StateWatch::new(&p);
    watch
        .until(Duration::from_secs(10), |s| {
            !s.status.contains(StatusFlags::SAFE_STATE)
        })
        .expect("the controller takes over");
    c.kill9();
    let safe = watch
        .until(Duration::from_secs(2), |s| {
            s.status.contains(StatusFlags::SAFE_STATE)
        })
        .expect("safe state after the controller died");
    assert!(safe.status.contains(StatusFlags::SAFE_HOLD));
    assert!(safe.faults.contains(FaultFlags::COMMAND_TIMEOUT));

    // A new controller asks the plant to leave its safe state and runs.
    let mut c = paper_controller(&p, &dir, &["--duration", "2"]);
    watch
        .until(Duration::from_secs(10), |s| {
            !s.status.contains(StatusFlags::SAFE_STATE)
        })
        .expect("the new controller takes over");
    assert!(
        c.wait(Duration::from_secs(30)).success(),
        "restart:\n{}",
        c.log()
    );
}

#[test]
fn a_mismatched_plant_is_refused() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("mismatch"), scratch("mismatch"));
    let panda = repo("configs/scenarios/panda.toml");
    let _pl = start(
        "rac-plant",
        &["--scenario", panda.to_str().unwrap(), "--prefix", &p],
        &dir,
    );
    let mut c = paper_controller(&p, &dir, &[]);
    assert_eq!(
        c.wait(Duration::from_secs(30)).code(),
        Some(3),
        "{}",
        c.log()
    );
    let log = c.log();
    assert!(
        log.contains("plant refused") && log.contains("joint 1 is 'panda_joint1'"),
        "{log}"
    );
}

/// A copy of the paper scenario with one line replaced, the URDF path made absolute.
fn scenario_with(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(paper()).unwrap();
    assert!(text.contains(from), "{from}");
    let urdf = repo("configs/robots/baxter/baxter.urdf");
    let text = text.replace(from, to).replace(
        "\"../robots/baxter/baxter.urdf\"",
        &format!("{:?}", urdf.to_str().unwrap()),
    );
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn bad_configuration_is_refused_naming_the_field() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("config");
    let p = prefix("config");
    let run = |name: &str, args: &[&str]| {
        let out = Command::new(bin(name)).args(args).output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let bad_rate = scenario_with(&dir, "rate.toml", "rate_hz = 200.0", "rate_hz = -5.0");
    let unknown = scenario_with(
        &dir,
        "unknown.toml",
        "damping = 1e-3",
        "damping = 1e-3\nkpp = 3",
    );
    let short_q = scenario_with(&dir, "q.toml", "q = [-0.3321068405771921,", "q = [");
    let plant_typo = scenario_with(
        &dir,
        "plant_typo.toml",
        "physics_rate_hz = 1000.0",
        "physics_rate_hz = 1000.0\nintegrater = \"rk4\"",
    );
    // The shared sections are checked by every process; a process's own section by it
    // (the plant does not run the control law, nor the controller the physics).
    let (both, controller, plant) = (
        ["rac-controller", "rac-plant"].as_slice(),
        ["rac-controller"].as_slice(),
        ["rac-plant"].as_slice(),
    );
    for (file, field, bins) in [
        (&bad_rate, "control.rate_hz", both),
        (&unknown, "unknown field `kpp`", controller),
        (&plant_typo, "unknown field `integrater`", plant),
        (&short_q, "initial.q", both),
    ] {
        for &bin_name in bins {
            let (code, err) = run(
                bin_name,
                &[
                    "--scenario",
                    file.to_str().unwrap(),
                    "--prefix",
                    &p,
                    "--check-config",
                ],
            );
            assert_eq!(code, Some(2), "{bin_name} {}: {err}", file.display());
            assert!(
                err.contains(field) && err.contains(file.file_name().unwrap().to_str().unwrap()),
                "{bin_name}: {err}"
            );
        }
    }
    let scenario = paper();
    let s = scenario.to_str().unwrap();
    for (bin_name, flag, value) in [
        ("rac-controller", "--telemetry-hz", "0"),
        ("rac-controller", "--telemetry-hz", "1e-12"),
        ("rac-controller", "--priority", "120"),
        ("rac-controller", "--prefix", "bad prefix!"),
        ("rac-controller", "--plant-timeout", "1e300"),
        ("rac-controller", "--max-state-age-periods", "0.5"),
        ("rac-plant", "--command-timeout-periods", "0"),
        ("rac-plant", "--lockstep-timeout", "1e300"),
        ("rac-plant", "--hold-stiffness", "0"),
        ("rac-plant", "--damping-ratio", "-1"),
    ] {
        let (code, err) = run(bin_name, &["--scenario", s, flag, value, "--check-config"]);
        assert_eq!(code, Some(2), "{bin_name} {flag} {value}: {err}");
        // Ours ("command line: --flag: …"), or clap's for a flag it checks itself.
        assert!(
            err.contains(&format!("command line: {flag}")) || err.contains(&format!("for '{flag}")),
            "{bin_name} {flag}: {err}"
        );
    }
    // A value from the config file is named as a key of that file.
    let daemon = dir.join("daemon.toml");
    std::fs::write(&daemon, "telemetry_hz = 1e-12\n").unwrap();
    let (code, err) = run(
        "rac-controller",
        &[
            "--scenario",
            s,
            "--config",
            daemon.to_str().unwrap(),
            "--check-config",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("daemon.toml: telemetry_hz: expected a finite number ≥ 0.1 and ≤ 1000 Hz"),
        "{err}"
    );
    std::fs::write(&daemon, "prefix = \"rac\"\ntelemetry = 5\n").unwrap();
    let (code, err) = run(
        "rac-controller",
        &[
            "--scenario",
            s,
            "--config",
            daemon.to_str().unwrap(),
            "--check-config",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("daemon.toml") && err.contains("unknown field `telemetry`"),
        "{err}"
    );
}

fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

#[test]
fn sigterm_sends_a_safe_stop_and_exits_cleanly() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("sigterm"), scratch("sigterm"));
    let _pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &[]);
    let watch = StateWatch::new(&p);
    watch
        .until(Duration::from_secs(10), |s| {
            !s.status.contains(StatusFlags::SAFE_STATE)
        })
        .expect("the controller takes over");
    c.signal(libc::SIGTERM);
    assert!(c.wait(Duration::from_secs(10)).success(), "{}", c.log());
    let safe = watch
        .until(Duration::from_secs(2), |s| {
            s.status.contains(StatusFlags::SAFE_STATE)
        })
        .expect("the plant holds after the safe stop");
    assert!(
        safe.faults.contains(FaultFlags::SAFE_STOP_REQUESTED),
        "{:?}",
        safe.faults
    );
    assert!(c.log().contains("safe stop sent"));
}

#[test]
fn the_plant_clocked_mode_steps_once_per_state() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("plant_clocked"), scratch("plant_clocked"));
    // A plant that publishes at 100 Hz, like Baxter; the controller follows its rate.
    let _pl = paper_plant(&p, &dir, &["--sensor-rate-hz", "100"]);
    let mut c = paper_controller(
        &p,
        &dir,
        &["--timing", "plant", "--duration", "2", "--summary-json"],
    );
    assert!(c.wait(Duration::from_secs(30)).success(), "{}", c.log());
    let summary: serde_json::Value =
        serde_json::from_str(c.stdout().lines().last().unwrap()).unwrap();
    assert_eq!(summary["rate_hz"], 100.0);
    let ticks = summary["ticks"].as_u64().unwrap();
    assert!(
        (190..=202).contains(&ticks),
        "{ticks} ticks in 2 s of 100 Hz states"
    );
    assert_converged(
        summary["tracking"]["final_pos_err_m"].as_f64(),
        summary["tracking"]["final_orient_err_rad"].as_f64(),
    );
}

#[test]
fn the_demo_survives_ctrl_c_and_runs_again() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("demo");
    let demo = |seconds: &str| {
        Command::new(bin("rac"))
            .current_dir(repo(""))
            .args(["demo", "--no-rt", "--duration", seconds, "--out"])
            .arg(&dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut first = demo("20");
    std::thread::sleep(Duration::from_secs(2));
    signal(&first, libc::SIGINT);
    let end = Instant::now() + Duration::from_secs(20);
    while first.try_wait().unwrap().is_none() {
        assert!(Instant::now() < end, "the demo did not stop on SIGINT");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Its children are gone too.
    let orphans = Command::new("pgrep")
        .args(["-f", &format!("--out {}", dir.display())])
        .output()
        .unwrap();
    assert!(
        orphans.stdout.is_empty(),
        "left behind: {}",
        String::from_utf8_lossy(&orphans.stdout)
    );
    let second = demo("1").wait_with_output().unwrap();
    let out = String::from_utf8_lossy(&second.stdout);
    assert!(
        second.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&second.stderr)
    );
    assert!(
        out.contains("Tracking over") && out.contains("Loop timing"),
        "{out}"
    );
}

#[test]
fn the_demo_puts_the_plant_on_another_cpu_and_spins_for_its_states() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("demo_placement");
    let run = Command::new(bin("rac"))
        .current_dir(repo(""))
        .args(["demo", "--duration", "3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let line = |who: &str| {
        out.lines()
            .find(|l| l.trim_start().starts_with(who))
            .unwrap_or_else(|| panic!("no {who} line in {out}"))
            .to_owned()
    };
    if std::thread::available_parallelism().map_or(1, usize::from) >= 2 {
        assert!(line("plant").ends_with("core 0)"), "{out}");
        assert!(
            line("controller").ends_with("core 1, spinning 200 µs)"),
            "{out}"
        );
        let log = std::fs::read_to_string(dir.join("controller.log")).unwrap();
        assert!(
            log.contains("spin_us=200"),
            "the controller did not spin:\n{log}"
        );
    } else {
        assert!(!line("controller").contains("spinning"), "{out}");
    }
    assert!(out.contains("faults 0"), "{out}");
}

/// Without `--duration` or `--keep-serving`, `rac-plant` serves until a controller ends its
/// run cleanly: a controller killed with SIGKILL (lost: the watchdog's safe state) or
/// stopped with SIGTERM (a `SafeStop`) leaves it serving, in its safe state, for the next
/// one; a controller that reaches its `--duration` (its final `Hold`) ends it, with exit
/// status 0 and a message saying so.
#[test]
fn the_plant_ends_when_its_controller_ends_its_run_cleanly() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (p, dir) = (prefix("session_end"), scratch("session_end"));
    let scenario = paper();
    let scenario = scenario.to_str().expect("a UTF-8 path");
    let tolerant = test_support::STALL_TOLERANT;
    let plant_args = [
        "--scenario",
        scenario,
        "--prefix",
        &p,
        "--command-timeout-periods",
        tolerant,
    ];
    let mut pl = start("rac-plant", &plant_args, &dir);
    let watch = StateWatch::new(&p);
    let active = |watch: &StateWatch| {
        watch
            .until(Duration::from_secs(10), |s| {
                !s.status.contains(StatusFlags::SAFE_STATE)
            })
            .expect("the controller takes over");
    };
    let safe = |watch: &StateWatch, fault: FaultFlags| {
        let s = watch
            .until(Duration::from_secs(5), |s| {
                s.status.contains(StatusFlags::SAFE_STATE)
            })
            .expect("the plant enters its safe state");
        assert!(s.faults.contains(fault), "{:?}", s.faults);
    };

    let mut c = paper_controller(&p, &dir, &[]);
    active(&watch);
    c.kill9();
    safe(&watch, FaultFlags::COMMAND_TIMEOUT);
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        pl.try_wait().is_none(),
        "a lost controller ended the plant:\n{}",
        pl.log()
    );

    let mut c = paper_controller(&p, &dir, &[]);
    active(&watch);
    c.signal(libc::SIGTERM);
    assert!(c.wait(Duration::from_secs(10)).success(), "{}", c.log());
    safe(&watch, FaultFlags::SAFE_STOP_REQUESTED);
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        pl.try_wait().is_none(),
        "a safe stop ended the plant:\n{}",
        pl.log()
    );

    let mut c = paper_controller(&p, &dir, &["--duration", "1"]);
    assert!(c.wait(Duration::from_secs(30)).success(), "{}", c.log());
    let status = pl.wait(Duration::from_secs(5));
    let log = pl.log();
    assert_eq!(status.code(), Some(0), "{log}");
    assert!(
        log.contains("the controller ended its session cleanly"),
        "{log}"
    );
}
