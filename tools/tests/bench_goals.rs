//! `rac-bench goals` keeps working: run with 3 goals (the third sent mid-motion of the
//! second) against the real `rac-plant` and `rac-controller`, and, where `tools/setup`
//! installed franky-sim, the real `rac-franka-bridge` against it, it completes and reports
//! the goals of each arm. For Baxter: the two not preempted reached within 1 mm and
//! 0.01 rad, the preempted one so named, the reference's peaks within the limits it states
//! (with the margin of its finite differences), a latency measured for each, and the
//! controller's latency in its parts counted for every goal it applied. For the FR3: each
//! reached goal held at least 0.5 s of robot time before the next moved the reference,
//! and measured within franky-sim's friction dead band (2 mm). Counts and outcomes, not
//! times: the times belong to the benchmark itself.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::process::Command;
use test_support::{bin, repo, scratch};

#[test]
fn the_goal_bench_reports_three_goals_reached_preempted_and_reached() {
    let out = scratch("bench_goals");
    let run = Command::new(bin("rac-bench"))
        .args(["--json", "goals", "--goals", "3", "--preempt-every", "3"])
        .args(["--out", out.to_str().unwrap()])
        .current_dir(repo(""))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "rac-bench goals: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).expect("one JSON object");
    let halves = r["halves"].as_array().unwrap();
    let fr3 = test_support::ext::python("franky_sim", "bench_goals").is_some();
    assert_eq!(halves.len(), 1 + usize::from(fr3), "{r}");
    three_goals(&halves[0]);
    // The FR3 half ran and measured what it sent, each reached goal while it was held:
    // franky-sim's robot time runs at about half real time, and a wait of 0.6 s of wall
    // time held a goal for 0.28 s of it, so its error "at Reached + 0.5 s" was read 3-16 mm
    // along the next goal's path. Held, the flange rests within franky-sim's joint
    // friction's dead band (plant/franka/FRANKA.md, "Accuracy at rest": at most 1.6 mm
    // against the screw scenario's kp = 900; measured 0.3-0.8 mm).
    if let Some(h) = halves.get(1) {
        assert_eq!(h["arm"], "FR3 on franky-sim");
        let rows = h["rows"].as_array().unwrap();
        assert!(!rows.is_empty(), "{h}");
        assert!(
            rows.iter().all(|g| g["latency_us"].as_f64().unwrap() > 0.0),
            "{h}"
        );
        for g in rows.iter().filter(|g| g["state"] == "Reached") {
            let held = g["held_s"].as_f64().unwrap();
            assert!(held >= 0.5, "goal {} held {held} s: {g}", g["index"]);
            let err = g["position_error_m"].as_f64().unwrap();
            assert!(err < 2e-3, "goal {} ended {err} m off: {g}", g["index"]);
        }
    }
}

fn three_goals(r: &serde_json::Value) {
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3, "{r}");
    let states: Vec<&str> = rows.iter().map(|g| g["state"].as_str().unwrap()).collect();
    assert_eq!(states, ["Reached", "Preempted", "Reached"], "{r}");
    assert_eq!(rows[2]["preempting"], true);
    let switch = &rows[2]["switch"];
    assert!(
        switch["speed"].as_f64().unwrap() > 0.0,
        "moving at the switch: {switch}"
    );
    let limits = r["limits"].as_array().unwrap();
    for g in rows {
        if g["state"] == "Reached" {
            assert_eq!(g["reached"], true, "{g}");
        }
        assert!(g["latency_us"].as_f64().unwrap() > 0.0, "{g}");
        for (k, what) in ["velocity", "acceleration"].iter().enumerate() {
            let peak = g["peaks"][what][0].as_f64().unwrap();
            let limit = limits[k][0].as_f64().unwrap();
            assert!(
                peak <= limit * 1.05,
                "goal {}: |{what}| {peak} above {limit}",
                g["index"]
            );
        }
    }
    let latency = r["latency_ticks"].as_array().unwrap();
    assert!(latency.iter().all(|x| x.as_f64().unwrap() > 0.0), "{r}");
    latency_parts(r);
}

/// The controller's latency in its parts: one entry per goal it applied in each part (the
/// three goals and the start-up hold at least), each counted as applied by the first tick
/// after its stamp or a later one, and the parts' medians within the whole's largest.
fn latency_parts(r: &serde_json::Value) {
    let [whole, parts] = [&r["parts"][0], &r["parts"][1]];
    let count = whole["count"].as_u64().unwrap();
    assert!(count >= 4, "{r}");
    let ticks = parts["first_tick"].as_u64().unwrap() + parts["later_tick"].as_u64().unwrap();
    assert_eq!(ticks, count, "{parts}");
    let max = whole["max"].as_f64().unwrap();
    for part in ["to_read_us", "check_us", "to_tick_us"] {
        let p = &parts[part];
        assert_eq!(p["count"].as_u64().unwrap(), count, "{part}: {p}");
        let p50 = p["p50"].as_f64().unwrap();
        assert!(
            p50 > 0.0 && p50 <= max,
            "{part}: {p} against the whole's max {max}"
        );
    }
}
