//! `rac-bench` keeps working: each benchmark, run tiny, completes against the real
//! binaries and reports what it says it measures (counts, not times: times belong to the
//! benchmarks themselves). A benchmark that no longer speaks the protocol (as `roundtrip`
//! once did, after the session rules came in) fails here instead of on a user's machine.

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
}

#[test]
fn freshness_reports_the_controllers_counts_for_both_modes() {
    let r = bench(
        "bench_freshness",
        &["freshness", "--ticks", "300", "--runs", "1"],
    );
    let rows = r["rows"].as_array().unwrap();
    let timings: Vec<&str> = rows.iter().map(|r| r["timing"].as_str().unwrap()).collect();
    assert_eq!(timings, ["controller", "plant"]);
    for row in rows {
        let s = &row["summary"];
        assert_eq!(s["faults"], 0, "{row}");
        let ticks = s["ticks"].as_u64().unwrap() + s["overruns"].as_u64().unwrap();
        assert!(ticks.abs_diff(300) <= 2, "{row}");
        assert!(s["late_states"].is_u64() && s["skipped_states"].is_u64());
    }
}
