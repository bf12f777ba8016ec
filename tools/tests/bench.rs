//! `rac-bench` keeps working: each benchmark, run tiny, completes against the real
//! binaries and reports what it says it measures (counts, not times: times belong to the
//! benchmarks themselves). A benchmark that no longer speaks the protocol (as `roundtrip`
//! once did, after the session rules came in) fails here instead of on a user's machine.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::process::Command;
use test_support::{bin, scratch};

fn bench(test: &str, args: &[&str]) -> serde_json::Value {
    let out = scratch(test);
    let run = Command::new(bin("rac-bench"))
        .arg("--json")
        .args(args)
        .args(["--out", out.to_str().unwrap(), "--fifo", "0"])
        .current_dir(test_support::repo(""))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "rac-bench {args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).expect("one JSON object")
}

#[test]
fn roundtrip_measures_every_round_trip_against_the_real_controller() {
    let r = bench(
        "bench_roundtrip",
        &[
            "roundtrip",
            "--iterations",
            "300",
            "--warmup",
            "20",
            "--same-core",
        ],
    );
    let runs = r["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0]["round_trip"]["count"], 300);
    assert_eq!(runs[0]["controller"]["faults"], 0);
    // The bare iceoryx2 anchor of the same placement (busy-polling only across cores).
    let bare = r["bare"].as_array().unwrap();
    assert_eq!(bare.len(), 1, "{bare:?}");
    assert_eq!(bare[0]["wait"], "events");
    assert_eq!(bare[0]["placement"], runs[0]["placement"]);
    assert_eq!(bare[0]["round_trip"]["count"], 300);
}

#[test]
fn freshness_reports_the_controllers_counts_for_every_mode() {
    let r = bench(
        "bench_freshness",
        &[
            "freshness",
            "--ticks",
            "300",
            "--runs",
            "1",
            "--spin-us",
            "100",
        ],
    );
    let rows = r["rows"].as_array().unwrap();
    let modes: Vec<&str> = rows.iter().map(|r| r["mode"].as_str().unwrap()).collect();
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cpus > 1 {
        assert_eq!(
            modes,
            ["controller-clocked", "plant-clocked", "controller-spin"]
        );
        let spin = &rows[2];
        assert_eq!(
            (spin["timing"].as_str(), spin["spin_us"].as_u64()),
            (Some("controller"), Some(100))
        );
        assert_ne!(
            spin["plant_core"], r["config"]["core"],
            "the plant on another CPU"
        );
    } else {
        assert_eq!(modes, ["controller-clocked", "plant-clocked"]);
    }
    for row in rows {
        let s = &row["summary"];
        assert_eq!(s["faults"], 0, "{row}");
        let ticks = s["ticks"].as_u64().unwrap() + s["overruns"].as_u64().unwrap();
        assert!(ticks.abs_diff(300) <= 2, "{row}");
        assert!(s["late_states"].is_u64() && s["skipped_states"].is_u64());
        assert!(s["host_stalls"].is_u64() && s["state_age_us"]["p99"].is_f64());
    }
}

#[test]
fn model_reports_every_quantity_with_a_positive_time() {
    // No child processes: the model is timed in rac-bench itself. Pinocchio's side needs a
    // virtual environment and a C++ build: tools/reference/pinocchio/run.sh.
    let run = Command::new(bin("rac-bench"))
        .args(["--json", "model", "--states", "4", "--batch", "10"])
        .args(["--samples", "5", "--seed", "7"])
        .current_dir(test_support::repo(""))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "rac-bench model: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).expect("one JSON object");
    assert_eq!(r["dof"], 7);
    let quantities = r["quantities"].as_array().unwrap();
    let names: Vec<&str> = quantities
        .iter()
        .map(|q| q["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "fk",
            "jacobian",
            "jdot_qd",
            "mass_matrix",
            "coriolis_gravity",
            "rnea",
            "aba",
            "per_tick"
        ]
    );
    for q in quantities {
        let (p50, p90) = (
            q["median_ns"].as_f64().unwrap(),
            q["p90_ns"].as_f64().unwrap(),
        );
        assert!(p50 > 0.0 && p90 >= p50, "{q}");
    }
    assert_eq!(r["check"]["rnea_tau0"].as_array().unwrap().len(), 7);
}
