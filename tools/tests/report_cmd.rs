//! `rac report`: the paper's three runs through the command a user types, its JSON, and
//! the files it writes; Table 1 pinned to what it prints, and `docs/results.md` to it.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::process::Command;

#[test]
fn the_report_prints_table_1_as_json_and_writes_series_and_figures() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out_dir = std::env::temp_dir().join(format!("rac-report-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_rac"))
        .current_dir(&root)
        .args(["report", "--json", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let runs = json["runs"].as_array().unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["coupled 190/6", "decoupled 190/6", "decoupled 270/8"]
    );
    for r in runs {
        for field in [
            "rmse_pos_m",
            "std_pos_m",
            "rmse_orient_rad",
            "std_orient_rad",
            "final_pos_err_m",
            "final_orient_err_rad",
            "max_torque_nm",
        ] {
            assert!(
                r[field].as_f64().is_some_and(f64::is_finite),
                "{field} in {r}"
            );
        }
        assert!(r["mismatch"].is_null());
        assert!(r["kp"].is_number() && r["kv"].is_number());
    }
    assert_eq!(runs[0]["law"], "coupled");
    assert_eq!(runs[2]["kp"], 270.0);
    // The paper's ordering in orientation: the coupled law tracks better at equal gains.
    assert!(runs[0]["rmse_orient_rad"].as_f64() < runs[1]["rmse_orient_rad"].as_f64());
    for file in [
        "coupled-190-6.csv",
        "decoupled-270-8.csv",
        "fig2_pose_error.png",
        "fig3_velocity_error.png",
        "fig4_error_norms.png",
        "fig5_joint_torques.png",
    ] {
        let meta = std::fs::metadata(out_dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(meta.len() > 10_000, "{file} is {} bytes", meta.len());
    }
    let csv = std::fs::read_to_string(out_dir.join("coupled-190-6.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4001, "header and one row per tick");
    std::fs::remove_dir_all(&out_dir).ok();
}

#[test]
fn a_bad_report_file_is_refused_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("rac-report-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, "scenario = \"x.toml\"\nwindow = [5.0, 2.0]\n[[run]]\nname = \"a\"\nlaw = \"coupled\"\nkp = 1\nkv = 1\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_rac"))
        .args(["report", "--config"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("window"), "{err}");
}

/// `rac report --json` (`--mismatch` too) as a list of (run name, mismatch set or "",
/// [pos RMSE, pos StD, orient RMSE, orient StD]).
fn table_1(mismatch: bool) -> Vec<(String, String, [f64; 4])> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut args = vec!["report", "--json", "--no-files"];
    if mismatch {
        args.push("--mismatch");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_rac"))
        .current_dir(&root)
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    json["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let f = |k: &str| r[k].as_f64().unwrap();
            (
                r["name"].as_str().unwrap().to_owned(),
                r["mismatch"].as_str().unwrap_or("").to_owned(),
                [
                    f("rmse_pos_m"),
                    f("std_pos_m"),
                    f("rmse_orient_rad"),
                    f("std_orient_rad"),
                ],
            )
        })
        .collect()
}

/// Table 1 is deterministic (in-process, fixed seeds: the same bits on every run), so it
/// is pinned to what `rac report` printed on 2026-12-25: to 1e-12 relative (observed run
/// to run: 0; the margin is for another platform's `libm` rounding only). The tables of
/// `docs/results.md` are held to the same figures, to the digits they show.
#[test]
fn table_1_is_pinned_to_what_it_prints_and_to_docs_results() {
    let exact = [
        (
            "coupled 190/6",
            [
                7.48028068979952e-05,
                5.937112155203262e-05,
                0.0006632579079648582,
                0.00038002165411663084,
            ],
        ),
        (
            "decoupled 190/6",
            [
                0.0001066653999995091,
                7.50915306857038e-05,
                0.002307753716174607,
                0.0013117381740740037,
            ],
        ),
        (
            "decoupled 270/8",
            [
                4.170820096818155e-05,
                2.457742058675541e-05,
                0.0012050061893230316,
                0.0007227920587074784,
            ],
        ),
    ];
    // Every declared mismatch at once: RMSE of position and orientation.
    let all = [
        ("coupled 190/6", [0.010677146232600044, 0.03322847059441759]),
        (
            "decoupled 190/6",
            [0.010619560502410363, 0.06062556482119901],
        ),
        (
            "decoupled 270/8",
            [0.007529256011630001, 0.044653899809361644],
        ),
    ];
    let close = |what: &str, got: f64, want: f64| {
        assert!(
            (got - want).abs() <= 1e-12 * want.abs(),
            "{what}: {got:e}, pinned {want:e}"
        );
    };
    let runs = table_1(true);
    for (name, want) in exact {
        let (_, _, got) = runs
            .iter()
            .find(|(n, m, _)| n == name && m.is_empty())
            .unwrap_or_else(|| panic!("no run {name}"));
        for (k, (g, w)) in got.iter().zip(want).enumerate() {
            close(&format!("{name} figure {k}"), *g, w);
        }
    }
    for (name, want) in all {
        let (_, _, got) = runs
            .iter()
            .find(|(n, m, _)| n == name && m == "all of the above")
            .unwrap_or_else(|| panic!("no run {name} under every mismatch"));
        close(&format!("{name}, all mismatches, pos"), got[0], want[0]);
        close(&format!("{name}, all mismatches, orient"), got[2], want[1]);
    }

    // docs/results.md: its first table (exact model) and the one under every mismatch.
    let doc = std::fs::read_to_string(test_support::repo("docs/results.md")).unwrap();
    let shown = |s: &str| -> (f64, f64) {
        // The value and half a unit of its last digit shown ("7.5e-5": ±0.05e-5).
        let (mantissa, exponent) = s.split_once('e').unwrap_or((s, "0"));
        let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len());
        let exponent: i32 = exponent.parse().unwrap();
        (
            s.parse().unwrap(),
            0.5 * 10f64.powi(exponent - decimals as i32),
        )
    };
    let rows: Vec<(&str, Vec<&str>)> = doc
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l
                .trim()
                .trim_matches('|')
                .split('|')
                .map(str::trim)
                .collect();
            let name = *cells.first()?;
            runs.iter()
                .any(|(n, ..)| n == name)
                .then(|| (name, cells[1..].to_vec()))
        })
        .collect();
    assert!(
        rows.len() >= 6,
        "docs/results.md: the two tables' rows: {rows:?}"
    );
    for (table, (name, cells)) in rows.iter().enumerate().take(6) {
        let mismatch = if table < 3 { "" } else { "all of the above" };
        let (_, _, got) = runs
            .iter()
            .find(|(n, m, _)| n == name && m == mismatch)
            .unwrap();
        let figures: Vec<&str> = cells[..2].iter().flat_map(|c| c.split(" / ")).collect();
        for (k, text) in figures.iter().enumerate() {
            let (value, half) = shown(text);
            assert!(
                (got[k] - value).abs() <= half * (1.0 + 1e-9),
                "docs/results.md, {name} {mismatch}: shows {text}, `rac report` prints {:e}",
                got[k]
            );
        }
    }
}
