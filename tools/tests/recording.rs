//! MCAP recordings of the real daemon against the real `rac-plant` (needs the workspace's
//! binaries: `cargo test --workspace`), read back by an independent reader (PyPI's `mcap`,
//! `fixtures/read_mcap.py`, in `target/ext/venv`: without it these tests skip, except on
//! CI), every message validated by PyPI's `jsonschema` against its schema and, for
//! Foxglove's, against Foxglove's official schema (npm's `@foxglove/schemas`, exported by
//! `tools/setup`), turned into Table 1 by `rac report --from`, and replayed bit for bit by
//! `rac replay`, for each law, in lockstep and in real time; two lockstep recordings agree
//! on every topic but the wall-clock ones; a recording cut off by SIGKILL stays readable up
//! to its last whole chunk; a damaged or cut recording makes both verbs exit 2 naming the
//! byte (`--allow-truncated`: the whole ticks before it). The arm's per-link TF is checked
//! against pinocchio (`fixtures/check_tf.py`), the PlotJuggler layout
//! (`docs/plotjuggler/paper.xml`) against the series of a real recording.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use test_support::{Proc, bin, paper, paper_controller, paper_plant, prefix, repo, scratch};

/// One real-time run at a time: they measure nothing, but a loaded machine makes their
/// plants' watchdogs trip.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// A copy of the paper scenario with one line replaced, the URDF path made absolute.
fn scenario_with(dir: &Path, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(paper()).unwrap();
    assert!(text.contains(from), "{from}");
    let urdf = repo("configs/robots/baxter/baxter.urdf");
    let text = text.replace(from, to).replace(
        "\"../robots/baxter/baxter.urdf\"",
        &format!("{:?}", urdf.to_str().unwrap()),
    );
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// What a run left: the recording, the plant's CSV, the controller's summary.
struct Run {
    dir: PathBuf,
    mcap: PathBuf,
    plant_csv: PathBuf,
    summary: Value,
}

/// The plant and the controller on `scenario` for `seconds`, lockstep or real time, the
/// controller recording MCAP and the plant CSV.
fn run(test: &str, scenario: &Path, lockstep: bool, seconds: &str) -> Run {
    let (p, dir) = (prefix(test), scratch(test));
    let (mcap, plant_csv) = (dir.join("run.mcap"), dir.join("plant.csv"));
    let scenario = scenario.to_str().unwrap();
    let tolerant = test_support::STALL_TOLERANT;
    // In real time the plant runs until stopped: its own clock would end it first.
    let mut plant_args = vec!["--scenario", scenario, "--prefix", &p];
    plant_args.extend(["--command-timeout-periods", tolerant]);
    plant_args.extend(["--record", plant_csv.to_str().unwrap()]);
    let mut ctl_args = vec![
        "--scenario",
        scenario,
        "--prefix",
        &p,
        "--duration",
        seconds,
    ];
    ctl_args.extend(["--max-state-age-periods", tolerant, "--summary-json"]);
    ctl_args.extend(["--record", mcap.to_str().unwrap()]);
    if lockstep {
        plant_args.extend(["--lockstep", "--duration", seconds]);
        ctl_args.extend(["--timing", "lockstep"]);
    }
    let mut pl = Proc::start(&bin("rac-plant"), &plant_args, &dir, &[]);
    let mut c = Proc::start(&bin("rac-controller"), &ctl_args, &dir, &[]);
    assert!(
        c.wait(Duration::from_secs(120)).success(),
        "controller:\n{}",
        c.log()
    );
    let summary: Value = serde_json::from_str(c.stdout().lines().last().unwrap()).unwrap();
    if lockstep {
        assert!(
            pl.wait(Duration::from_secs(30)).success(),
            "plant:\n{}",
            pl.log()
        );
    } else {
        pl.terminate();
    }
    Run {
        dir,
        mcap,
        plant_csv,
        summary,
    }
}

/// `read_mcap.py` on `file` in `mode` (`complete` and `truncated` with Foxglove's
/// official schemas, when `tools/setup` exported them); `None` (skipped) without the
/// venv's `mcap` and `jsonschema`.
fn python_read(file: &Path, mode: &str, test: &str) -> Option<Value> {
    let python = test_support::ext::python("mcap", test)?;
    test_support::ext::python("jsonschema", test)?;
    let mut cmd = Command::new(python);
    cmd.arg(repo("tools/tests/fixtures/read_mcap.py"))
        .arg(file)
        .arg(mode);
    if matches!(mode, "complete" | "truncated") {
        cmd.args(foxglove_schemas(test));
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "read_mcap.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).unwrap())
}

/// Foxglove's official JSON schemas as `tools/setup` exports them from npm's
/// `@foxglove/schemas`; without them a note (a failure on CI) and `None`.
fn foxglove_schemas(test: &str) -> Option<PathBuf> {
    let file = repo("target/ext/npm/foxglove-schemas.json");
    if file.is_file() {
        return Some(file);
    }
    assert!(
        !test_support::on_ci(),
        "{test}: {} missing on CI: run tools/setup",
        file.display()
    );
    eprintln!("{test}: Foxglove's official schemas missing (run tools/setup): their check skipped");
    None
}

fn rac(args: &[&str], dir: &Path) -> (bool, Value) {
    let out = Command::new(bin("rac"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let json = text
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| {
            panic!(
                "rac {args:?}: {text}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    (out.status.success(), json)
}

/// The independent reader's view of a complete recording of `ticks` ticks: every schema
/// a valid JSON Schema, every message valid against it (PyPI's `jsonschema`) and, on the
/// Foxglove topics, against Foxglove's official schema, every per-row topic with every row in order,
/// the attachments and the metadata; the torques equal to what the plant applied (its
/// own CSV, the same state sequence), Table 1's figures recomputed from the messages
/// equal to the run's own summary.
fn check_with_python(r: &Run, test: &str) {
    let Some(py) = python_read(&r.mcap, "complete", test) else {
        return;
    };
    let ticks = r.summary["tracking"]["ticks"].as_u64().unwrap();
    assert_eq!(py["error_count"], 0, "{}", py["errors"]);
    // Foxglove's own schemas, where the recording uses Foxglove's names: every message.
    if foxglove_schemas(test).is_some() {
        let official = &py["official"];
        assert_eq!(py["official_missing"], serde_json::json!([]), "{py}");
        assert_eq!(
            official["foxglove.FrameTransforms"].as_u64(),
            Some(ticks + 1),
            "/tf and /tf_static"
        );
        assert_eq!(
            official["foxglove.PoseInFrame"].as_u64(),
            Some(2 * ticks),
            "/tip/*"
        );
        assert_eq!(official["foxglove.Log"], py["counts"]["/events"], "/events");
    }
    let schemas: Vec<String> = py["schemas"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| format!("{}/{}", s[0].as_str().unwrap(), s[1].as_str().unwrap()))
        .collect();
    for s in [
        "sensor_msgs/msg/JointState/jsonschema",
        "foxglove.FrameTransforms/jsonschema",
        "foxglove.PoseInFrame/jsonschema",
        "foxglove.Log/jsonschema",
        "rac.TickTiming/jsonschema",
    ] {
        assert!(schemas.iter().any(|x| x == s), "{s} in {schemas:?}");
    }
    for topic in [
        "/joint_states",
        "/command",
        "/tf",
        "/tip/desired",
        "/tip/actual",
        "/tip/twist",
        "/tracking",
        "/timing",
    ] {
        assert_eq!(
            py["counts"][topic].as_u64(),
            Some(ticks),
            "{topic}: every tick"
        );
        assert_eq!(py["in_order"][topic], true, "{topic}: sequences 0, 1, 2, …");
    }
    assert!(py["counts"]["/telemetry"].as_u64().unwrap() >= 1);
    assert!(
        py["counts"]["/events"].as_u64().unwrap() >= 2,
        "taking over, stop"
    );
    assert_eq!(py["times_increasing"], true);
    let names: Vec<&str> = py["attachments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["robot.urdf", "scenario.toml"]);
    let joints: Vec<String> =
        serde_json::from_str(py["metadata"]["rac"]["joints"].as_str().unwrap()).unwrap();
    assert_eq!(joints.len(), 7);

    // Torques: what the controller recorded is what the plant applied, bit for bit.
    let (_, plant_rows) = record::read_csv(&r.plant_csv).unwrap();
    let py_ticks = py["ticks"].as_array().unwrap();
    let mut compared = 0;
    for (k, tick) in py_ticks.iter().enumerate() {
        let Some(applied) = plant_rows.get(k) else {
            break;
        };
        let tau: Vec<f64> = tick["tau"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(tau, applied.tau[..7], "tick {k}: recorded τ vs applied τ");
        compared += 1;
    }
    assert!(
        compared as u64 + 1 >= ticks,
        "{compared} of {ticks} ticks compared"
    );

    // Table 1 from the independent reader's numbers vs the daemon's own.
    let tracking = &r.summary["tracking"];
    let window: Vec<f64> = py_ticks
        .iter()
        .filter(|t| t["t"].as_f64().unwrap() > 2.0 + 1e-9)
        .map(|t| t["position_norm"].as_f64().unwrap())
        .collect();
    let rmse = (window.iter().map(|e| e * e).sum::<f64>() / window.len() as f64).sqrt();
    let live = tracking["rmse_pos_m"].as_f64().unwrap();
    assert!(
        (rmse - live).abs() <= 1e-12 * live,
        "RMSE pos: python {rmse}, live {live}"
    );
    let max_tau = py_ticks
        .iter()
        .flat_map(|t| {
            t["tau"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap().abs())
        })
        .fold(0.0, f64::max);
    assert_eq!(max_tau, tracking["max_torque_nm"].as_f64().unwrap());
    let last = py_ticks.last().unwrap()["position_norm"].as_f64().unwrap();
    assert_eq!(last, tracking["final_pos_err_m"].as_f64().unwrap());
}

/// The arm's links, from the recording alone (`/tf_static` once, `/tf` per tick, parent
/// link → child link), composed along the URDF's tree at four ticks, equal pinocchio's
/// frame placements at the recorded q for every link (`fixtures/check_tf.py`); one
/// transform per URDF joint; the tip link composed in the base link equal to the recorded
/// tip pose.
fn check_links_with_pinocchio(r: &Run, test: &str) {
    let Some(python) = test_support::ext::python("pinocchio", test) else {
        return;
    };
    let ticks = r.summary["tracking"]["ticks"].as_u64().unwrap();
    let at: Vec<String> = [0, ticks / 3, 2 * ticks / 3, ticks - 1]
        .iter()
        .map(u64::to_string)
        .collect();
    let out = Command::new(python)
        .arg(repo("tools/tests/fixtures/check_tf.py"))
        .arg(&r.mcap)
        .arg(repo("configs/robots/baxter/baxter.urdf"))
        .args(&at)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "check_tf.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{test}: links vs pinocchio: {v}");
    assert_eq!(v["counts"]["/tf_static"], 1, "the constant transforms once");
    assert_eq!(v["counts"]["/tf"].as_u64(), Some(ticks));
    assert_eq!(v["moving"], 7, "the chain's 7 joints every tick");
    assert_eq!(
        v["static"].as_u64().unwrap() + 7,
        v["urdf_joints"].as_u64().unwrap(),
        "one transform per URDF joint"
    );
    assert_eq!(v["children_unique"], true);
    assert_eq!(
        v["missing_links"],
        serde_json::json!([]),
        "every link placed"
    );
    assert_eq!(
        v["links"], v["urdf_links"],
        "pinocchio has a frame per link"
    );
    for (key, tol) in [
        ("max_position_m", 1e-9),
        ("max_rotation_rad", 1e-9),
        ("tip_max_position_m", 1e-9),
        ("tip_max_rotation_rad", 1e-9),
    ] {
        assert!(v[key].as_f64().unwrap() <= tol, "{key}: {v}");
    }
    assert_eq!(v["tip_frame"], "base", "the tip poses are in the base link");
}

/// The PlotJuggler layout parses and every curve it names is a series PlotJuggler's MCAP
/// loader makes of this recording (`read_mcap.py plotjuggler`).
fn check_plotjuggler_layout(r: &Run, test: &str) {
    let Some(python) = test_support::ext::python("mcap", test) else {
        return;
    };
    let out = Command::new(python)
        .arg(repo("tools/tests/fixtures/read_mcap.py"))
        .arg(&r.mcap)
        .arg("plotjuggler")
        .arg(repo("docs/plotjuggler/paper.xml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "read_mcap.py plotjuggler: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["root"], "root");
    assert_eq!(v["missing"], serde_json::json!([]), "{v}");
    let curves: Vec<&str> = v["curves"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    for c in [
        "/tracking/position_norm",
        "/tracking/orientation_angle",
        "/joint_states/position[6]",
        "/command/tau[0]",
        "/command/saturated",
        "/timing/compute_ns",
        "/timing/wake_lateness_ns",
    ] {
        assert!(curves.contains(&c), "{c} in {curves:?}");
    }
}

/// `rac report --from` gives the live run's Table 1 figures and limit counts; `rac replay`
/// reproduces every torque.
fn check_report_and_replay(r: &Run) {
    let file = r.mcap.to_str().unwrap();
    let out = r.dir.join("report");
    let (ok, report) = rac(
        &[
            "report",
            "--from",
            file,
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
        &r.dir,
    );
    assert!(ok, "{report}");
    for key in [
        "rmse_pos_m",
        "std_pos_m",
        "rmse_orient_rad",
        "std_orient_rad",
        "final_pos_err_m",
        "max_torque_nm",
        "ticks",
        "saturated_ticks",
        "position_limit_ticks",
        "velocity_limit_ticks",
    ] {
        assert_eq!(report["summary"][key], r.summary["tracking"][key], "{key}");
    }
    // The paper's run exceeds a URDF velocity limit from the start and leaves a position
    // limit after about 3 s (the simulator has no joint stops): the counts compared are
    // not all zeros (the 5 s run checks the position count too).
    let count = |key: &str| r.summary["tracking"][key].as_u64().unwrap();
    assert!(count("velocity_limit_ticks") > 0, "{}", r.summary);

    assert!(out.join("run.csv").is_file(), "the time series as CSV");
    let (ok, replay) = rac(&["replay", file, "--json"], &r.dir);
    assert!(ok, "{replay}");
    assert_eq!(replay["first_difference"], Value::Null, "{replay}");
    assert_eq!(replay["ticks"], r.summary["tracking"]["ticks"]);
    // A real-time run on a busy host may skip periods after overruns; every missing row
    // must be one of those or one the recorder counted as dropped (none, here).
    assert_eq!(r.summary["record"]["dropped"], 0, "{}", r.summary);
    assert_eq!(replay["dropped_rows"], 0, "{replay}");
    assert_eq!(replay["unexplained_rows"], 0, "{replay}");
    assert_eq!(
        replay["missing_rows"], replay["skipped_periods"],
        "{replay}"
    );
}

#[test]
fn a_lockstep_recording_of_the_coupled_law_reads_reports_and_replays_exactly() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "mcap_lockstep_coupled";
    let r = run(test, &paper(), true, "5");
    assert_eq!(r.summary["tracking"]["ticks"], 1001, "5 s at 200 Hz");
    let beyond = r.summary["tracking"]["position_limit_ticks"]
        .as_u64()
        .unwrap();
    assert!(
        beyond > 0,
        "a position limit left within 5 s: {}",
        r.summary
    );
    check_with_python(&r, test);
    check_links_with_pinocchio(&r, test);
    check_plotjuggler_layout(&r, test);
    check_report_and_replay(&r);

    // Other gains: the replay says where and what differs, and fails.
    let other = scenario_with(&r.dir, "kp = 190", "kp = 191");
    let (ok, replay) = rac(
        &[
            "replay",
            r.mcap.to_str().unwrap(),
            "--scenario",
            other.to_str().unwrap(),
            "--json",
        ],
        &r.dir,
    );
    assert!(!ok);
    let d = &replay["first_difference"];
    assert!(d["what"].as_str().unwrap().starts_with("tau["), "{d}");
    assert_ne!(d["recorded"], d["replayed"]);
}

#[test]
fn a_lockstep_recording_of_the_decoupled_law_replays_exactly() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "mcap_lockstep_decoupled";
    let dir = scratch(test);
    let scenario = scenario_with(&dir, "law = \"coupled\"", "law = \"decoupled\"");
    let r = run(test, &scenario, true, "3");
    check_with_python(&r, test);
    check_report_and_replay(&r);
    let (_, replay) = rac(&["replay", r.mcap.to_str().unwrap(), "--json"], &r.dir);
    assert_eq!(replay["law"], "decoupled");
}

#[test]
fn a_real_time_recording_replays_exactly() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "mcap_real_time";
    let r = run(test, &paper(), false, "3");
    check_report_and_replay(&r);
    let rec = record::mcap::read(&r.mcap).unwrap();
    assert!(
        rec.rows.iter().all(|row| row.times_ns[1] > 0),
        "every tick's compute time"
    );
    assert_eq!(rec.truncated, None);
    // The simulator reports no contact: the telemetry's contact figures stay 0.
    let t = rec.last_telemetry.unwrap();
    assert!(t.ticks > 0, "{t:?}");
    assert_eq!((t.contact_ticks, t.max_contact_force_n), (0, 0.0), "{t:?}");
}

#[test]
fn a_recording_cut_off_by_sigkill_reads_up_to_its_last_whole_chunk() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "mcap_sigkill";
    let (p, dir) = (prefix(test), scratch(test));
    let mcap = dir.join("killed.mcap");
    let mut pl = paper_plant(&p, &dir, &[]);
    let mut c = paper_controller(&p, &dir, &["--record", mcap.to_str().unwrap()]);
    c.wait_log("control running", Duration::from_secs(20));
    let started = Instant::now();
    std::thread::sleep(Duration::from_secs(3));
    c.kill9();
    let ran = started.elapsed().as_secs_f64();
    pl.terminate();
    let rec = record::mcap::read_prefix(&mcap).unwrap();
    let cut = rec
        .truncated
        .clone()
        .expect("no summary: the file was cut off");
    assert!(cut.cut, "{cut}");
    let strict = record::mcap::read(&mcap).unwrap_err().to_string();
    assert!(
        strict.contains("killed.mcap") && strict.contains(&format!("byte {}", cut.offset)),
        "{strict}"
    );
    let kept = rec.rows.len();
    let expected = ran * 200.0;
    // At most a chunk period (0.5 s) and a writer period behind, on a loaded machine a
    // little more.
    assert!(
        kept as f64 > expected - 200.0,
        "kept {kept} ticks of ~{expected:.0}"
    );
    assert!(rec.rows.windows(2).all(|w| w[1].t > w[0].t));
    eprintln!(
        "{test}: SIGKILL after {ran:.2} s (~{expected:.0} ticks): {kept} ticks readable, ~{:.0} lost",
        (expected - kept as f64).max(0.0)
    );
    let Some(py) = python_read(&mcap, "truncated", test) else {
        return;
    };
    assert_eq!(py["error_count"], 0, "{}", py["errors"]);
    assert_eq!(
        py["counts"]["/command"].as_u64(),
        Some(kept as u64),
        "both readers see the same ticks"
    );
    eprintln!(
        "{test}: the Python reader stops at the cut ({}), {} bytes after the last whole record lost",
        py["metadata"]["_stopped"]["reason"], py["lost_bytes"]
    );
}

#[test]
fn a_missing_folder_and_a_plant_recording_are_refused_clearly() {
    let test = "mcap_refusals";
    let dir = scratch(test);
    let out = Command::new(bin("rac-controller"))
        .args([
            "--scenario",
            paper().to_str().unwrap(),
            "--prefix",
            &prefix(test),
            "--record",
        ])
        .arg(dir.join("no/such/run.mcap"))
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{log}");
    assert!(log.contains("no/such/run.mcap"), "{log}");
    let plant = dir.join("plant.mcap");
    let mut pl = Proc::start(
        &bin("rac-plant"),
        &[
            "--scenario",
            paper().to_str().unwrap(),
            "--prefix",
            &prefix(test),
            "--duration",
            "0.2",
            "--record",
            plant.to_str().unwrap(),
        ],
        &dir,
        &[],
    );
    assert!(pl.wait(Duration::from_secs(20)).success(), "{}", pl.log());
    let rec = record::mcap::read(&plant).unwrap();
    assert_eq!(rec.header.columns, record::Columns::Joints);
    assert!(
        rec.rows.len() >= 30,
        "0.2 s of states at the sensor rate (200 Hz): {}",
        rec.rows.len()
    );
    let out = Command::new(bin("rac"))
        .args(["replay"])
        .arg(&plant)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("plant.mcap") && err.contains("a plant's recording"),
        "{err}"
    );
}

/// The main job's own file: `rac demo` (plant, controller, monitor, real time) leaves
/// `controller.mcap`; the independent reader finds it complete and valid, `rac report
/// --from` gives the demo's own Table 1 (every "this run" cell, as the demo prints it) and
/// `rac replay` its torques bit for bit.
#[test]
fn the_demo_leaves_a_recording_that_reads_reports_and_replays_as_the_run() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "mcap_demo";
    let dir = scratch(test);
    let out = Command::new(bin("rac"))
        .current_dir(repo(""))
        .args(["demo", "--no-rt", "--duration", "3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file = dir.join("controller.mcap");
    // The table's last line, "ticks N, overruns …" (the monitor's view has "ticks    N").
    let ticks: u64 = text
        .lines()
        .find_map(|l| {
            l.strip_prefix("ticks ")?
                .split_once(", overruns")?
                .0
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no tick count in the demo's table:\n{text}"));

    if let Some(py) = python_read(&file, "complete", test) {
        assert_eq!(py["error_count"], 0, "{}", py["errors"]);
        for topic in ["/joint_states", "/command", "/tf", "/tracking", "/timing"] {
            assert_eq!(py["counts"][topic].as_u64(), Some(ticks), "{topic}");
            assert_eq!(py["in_order"][topic], true, "{topic}");
        }
    }

    let (ok, report) = rac(
        &[
            "report",
            "--from",
            file.to_str().unwrap(),
            "--json",
            "--out",
            dir.join("report").to_str().unwrap(),
        ],
        &dir,
    );
    assert!(ok, "{report}");
    for (label, key) in [
        ("RMSE pos (m)", "rmse_pos_m"),
        ("StD pos (m)", "std_pos_m"),
        ("RMSE orient (rad)", "rmse_orient_rad"),
        ("StD orient (rad)", "std_orient_rad"),
        ("final pos (m)", "final_pos_err_m"),
        ("final orient (rad)", "final_orient_err_rad"),
        ("max |τ| (N·m)", "max_torque_nm"),
    ] {
        let printed = text
            .lines()
            .find_map(|l| l.strip_prefix(label))
            .and_then(|cells| cells.split_whitespace().next())
            .unwrap_or_else(|| panic!("no {label:?} row in the demo's table:\n{text}"));
        let from_file = report["summary"][key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} in {report}"));
        assert_eq!(printed, format!("{from_file:.4e}"), "{label}");
    }
    assert_eq!(report["summary"]["ticks"].as_u64(), Some(ticks));
    // The recording names its run as the scenario does (configs/scenarios/paper.toml).
    assert_eq!(report["run"], "coupled (eq 35), K_p = 190, K_v = 6");
    // The demo makes the run's figures and says where; its tables say what they hold.
    for figure in ["fig2_pose_error.png", "fig5_joint_torques.png"] {
        assert!(
            dir.join("figures").join(figure).is_file(),
            "{figure}:\n{text}"
        );
    }
    for words in [
        "figures of this run",
        "rac report --from",
        "in-process: ",
        "state age: ",
        "reused: ",
    ] {
        assert!(text.contains(words), "no {words:?} in:\n{text}");
    }

    let (ok, replay) = rac(&["replay", file.to_str().unwrap(), "--json"], &dir);
    assert!(ok, "{replay}");
    assert_eq!(replay["first_difference"], Value::Null, "{replay}");
    assert_eq!(replay["ticks"].as_u64(), Some(ticks));
}

/// The top-level records of a finished MCAP file as the format frames them (an opcode, a
/// u64 length, the content): offset, opcode, whole length. The test's own walk, to place
/// the damages it makes.
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((at, bytes[at], 9 + len));
        at += 9 + len;
    }
    out
}

/// `rac report --from FILE --no-files` and `rac replay FILE`, each with `extra`: exit
/// status, stdout, stderr.
fn both_verbs(file: &Path, dir: &Path, extra: &[&str]) -> [(Option<i32>, String, String); 2] {
    let run = |args: Vec<&str>| {
        let out = Command::new(bin("rac"))
            .args(&args)
            .args(extra)
            .current_dir(dir)
            .output()
            .unwrap();
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        (out.status.code(), text(&out.stdout), text(&out.stderr))
    };
    let file = file.to_str().unwrap();
    [
        run(vec!["report", "--from", file, "--no-files"]),
        run(vec!["replay", file]),
    ]
}

/// Issue 22's damaged recordings, made from a real lockstep recording: a digit flipped
/// inside a chunk (was: a changed RMSE, exit 0), the file cut in half (was: exit 0 and a
/// half-built last row reporting final errors of 0), a chunk whose length says 4 GiB (was:
/// taken as the end of the file, exit 0), a record length of u64::MAX (was: a panic in
/// `mcap`, exit 101), a string length of u32::MAX (was: 4 GiB allocated). Each makes `rac
/// report --from` and `rac replay` exit 2 naming the file and the byte (placed by the
/// test's own walk of the file); PyPI's reader, with its CRC checks on, refuses the
/// flipped digit too. With `--allow-truncated`, the cut file gives the whole ticks before
/// the cut, as many as the independent reader finds whole (its `/timing` messages: the
/// last of each tick's), and says where and why it stopped; the replay of them is exact.
#[test]
fn a_damaged_or_cut_recording_makes_both_verbs_exit_2_naming_the_byte() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "mcap_damaged";
    let r = run(test, &paper(), true, "2");
    let bytes = std::fs::read(&r.mcap).unwrap();
    let recs = records(&bytes);
    // The chunks of rows (the first chunk holds the schemas and channels only).
    let chunks: Vec<(usize, u8, usize)> = recs
        .iter()
        .copied()
        .filter(|r| r.1 == 0x06)
        .skip(1)
        .collect();
    assert!(chunks.len() >= 2, "{recs:?}");
    let metadata = recs.iter().find(|r| r.1 == 0x0c).unwrap().0;
    let half = bytes.len() / 2;
    let cut_record = recs
        .iter()
        .find(|r| r.0 <= half && half < r.0 + r.2)
        .unwrap()
        .0;
    let (chunk, _, chunk_len) = chunks[1];
    let set = |at: usize, v: &[u8]| {
        let mut b = bytes.clone();
        b[at..at + v.len()].copy_from_slice(v);
        b
    };
    let digit = (chunk + chunk_len / 2..)
        .find(|&i| bytes[i].is_ascii_digit())
        .unwrap();
    let flipped = set(
        digit,
        &[if bytes[digit] == b'9' {
            b'8'
        } else {
            bytes[digit] + 1
        }],
    );
    let cases: [(&str, Vec<u8>, usize, &str); 5] = [
        ("digit.mcap", flipped, chunk + 9 + 24, "CRC"),
        ("half.mcap", bytes[..half].to_vec(), cut_record, "cut off"),
        (
            "chunk4gib.mcap",
            set(chunk + 1, &(1u64 << 32).to_le_bytes()),
            chunk,
            "4294967296 bytes",
        ),
        (
            "recordmax.mcap",
            set(metadata + 1, &u64::MAX.to_le_bytes()),
            metadata,
            "18446744073709551615 bytes",
        ),
        (
            "stringmax.mcap",
            set(metadata + 9, &u32::MAX.to_le_bytes()),
            metadata + 9,
            "4294967295 bytes",
        ),
    ];
    for (name, damaged, at, says) in &cases {
        let file = r.dir.join(name);
        std::fs::write(&file, damaged).unwrap();
        for (code, out, err) in both_verbs(&file, &r.dir, &[]) {
            let byte = format!("byte {at}");
            assert_eq!(code, Some(2), "{name}: {out}{err}");
            assert!(
                err.contains(name) && err.contains(&byte) && err.contains(says),
                "{name}: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
    }
    if let Some(py) = python_read(&r.dir.join("digit.mcap"), "strict", test) {
        assert_eq!(py["ok"], false, "{py}");
        assert!(
            py["error"].as_str().unwrap().to_lowercase().contains("crc"),
            "{py}"
        );
    }

    // The cut file, told to use what it holds. The report's window (t > 2 s by default)
    // lies beyond the cut: nothing to measure, said so (was: NaN RMSE, exit 0).
    let cut = r.dir.join("half.mcap");
    let [(report_code, report, err), (replay_code, replay, err2)] =
        both_verbs(&cut, &r.dir, &["--allow-truncated"]);
    assert_eq!(
        (report_code, replay_code),
        (Some(2), Some(0)),
        "{report}{err}{replay}{err2}"
    );
    assert!(
        err.contains("half.mcap")
            && err.contains("no ticks in the window t > 2 s (--window-from)")
            && err.contains(&format!("where the file is cut (byte {cut_record}"))
            && !report.contains("NaN"),
        "{report}{err}"
    );
    // From t > 0.5 s, it measures the whole ticks before the cut.
    let [(report_code, report, err), _] =
        both_verbs(&cut, &r.dir, &["--allow-truncated", "--window-from", "0.5"]);
    assert_eq!(report_code, Some(0), "{report}{err}");
    let used: usize = report
        .lines()
        .find_map(|l| {
            l.strip_prefix("used the ")?
                .split_once(" whole ticks")?
                .0
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no tick count:\n{report}"));
    assert!(
        report.contains(&format!(
            "before byte {cut_record}, where the file is cut off"
        )),
        "{report}"
    );
    assert!(
        replay.contains(&format!(
            "replayed the {used} whole ticks before byte {cut_record}"
        )),
        "{replay}"
    );
    assert!(
        replay.contains(&format!(
            "{used} ticks of the coupled law replayed, every torque equal"
        )),
        "{replay}"
    );
    assert!(used > 0 && used < 401, "{used}");
    if let Some(py) = python_read(&cut, "strict", test) {
        assert_eq!(py["counts"]["/timing"].as_u64(), Some(used as u64), "{py}");
    }
    let (ok, json) = rac(
        &[
            "report",
            "--from",
            cut.to_str().unwrap(),
            "--no-files",
            "--json",
            "--allow-truncated",
            "--window-from",
            "0.5",
        ],
        &r.dir,
    );
    assert!(ok, "{json}");
    assert_eq!(json["summary"]["ticks"].as_u64(), Some(used as u64));
    assert_eq!(
        json["truncated"]["offset"].as_u64(),
        Some(cut_record as u64)
    );
    assert_eq!(json["truncated"]["cut"], true);
    eprintln!("{test}: cut in half: {used} of 401 ticks whole; {report}");
}

/// Determinism, said exactly: two lockstep recordings of one scenario hold the same
/// messages, byte for byte with the same log times and sequences, on every topic but
/// `/timing` and `/telemetry`, whose figures are wall-clock times (how long a tick took,
/// latency percentiles); `/timing` still has one message per tick at the same times.
/// The same metadata and attachments (PyPI's reader); the same rows from this crate's
/// reader, but for their loop timings.
#[test]
fn two_lockstep_recordings_agree_on_every_topic_but_the_wall_clock_ones() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "mcap_determinism";
    let (a, b) = (
        run(&format!("{test}_a"), &paper(), true, "1"),
        run(&format!("{test}_b"), &paper(), true, "1"),
    );
    let (ra, rb) = (
        record::mcap::read(&a.mcap).unwrap(),
        record::mcap::read(&b.mcap).unwrap(),
    );
    assert_eq!(ra.rows.len(), 201);
    assert_eq!(ra.header, rb.header);
    assert_eq!(ra.events, rb.events);
    for (k, (x, y)) in ra.rows.iter().zip(&rb.rows).enumerate() {
        let untimed = |r: &record::Row| record::Row {
            times_ns: [0; 4],
            ..*r
        };
        assert_eq!(untimed(x), untimed(y), "row {k}");
    }
    let (Some(da), Some(db)) = (
        python_read(&a.mcap, "digest", test),
        python_read(&b.mcap, "digest", test),
    ) else {
        return;
    };
    assert_eq!(da["metadata"], db["metadata"]);
    assert_eq!(da["attachments"], db["attachments"]);
    let topics = da["topics"].as_object().unwrap();
    assert_eq!(topics.len(), 13, "{da}");
    let mut differ = Vec::new();
    for (topic, x) in topics {
        let y = &db["topics"][topic];
        match topic.as_str() {
            "/telemetry" => {}
            "/timing" => {
                assert_eq!(
                    (&x["count"], &x["times"]),
                    (&y["count"], &y["times"]),
                    "{topic}"
                );
            }
            _ => assert_eq!(x, y, "{topic}: the same messages in both runs"),
        }
        if x["data"] != y["data"] {
            differ.push(topic.clone());
        }
    }
    eprintln!("{test}: the runs' messages differ on {differ:?} only");
}
