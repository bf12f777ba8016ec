//! `rac report`: the paper's three runs through the command a user types, its JSON, and
//! the files it writes.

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
