//! `rac sweep` through the command a user types: a small sweep (3 × 3 gains per law, 2
//! draws, 2 s) gives byte-identical files on 1 and 2 threads, reports both laws with their
//! best gains and an edge flag, and a bad sweep file is refused naming the file and key.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sweep(config: &Path, out: &Path, threads: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rac"))
        .args(["sweep", "--quiet", "--threads", threads, "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn small() -> PathBuf {
    test_support::repo("tools/tests/fixtures/sweep/small.toml")
}

#[test]
fn a_small_sweep_is_the_same_on_any_thread_count_and_reports_both_laws() {
    let dir = test_support::scratch("sweep-determinism");
    let outputs: Vec<PathBuf> = ["1", "2"]
        .iter()
        .map(|threads| {
            let out = dir.join(format!("threads-{threads}"));
            let run = sweep(&small(), &out, threads);
            assert!(
                run.status.success(),
                "{}",
                String::from_utf8_lossy(&run.stderr)
            );
            out
        })
        .collect();
    for file in ["runs.csv", "summary.json"] {
        let [a, b] = [0, 1].map(|i| std::fs::read(outputs[i].join(file)).unwrap());
        assert!(a == b, "{file} differs between 1 and 2 threads");
    }
    for figure in ["pareto.png", "gains.png"] {
        assert!(outputs[0].join(figure).metadata().unwrap().len() > 10_000);
    }

    let csv = std::fs::read_to_string(outputs[0].join("runs.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2 * 9 * 2, "laws × gains × draws");
    for law in ["coupled", "decoupled"] {
        assert_eq!(
            rows.iter()
                .filter(|r| r.starts_with(&format!("{law},")))
                .count(),
            18
        );
    }

    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(outputs[0].join("summary.json")).unwrap()).unwrap();
    let best = json["best"].as_array().unwrap();
    let laws: Vec<&str> = best.iter().map(|b| b["law"].as_str().unwrap()).collect();
    assert_eq!(laws, ["coupled", "decoupled"]);
    for b in best {
        let point = &b["point"];
        let (i, j) = (
            point["kp_index"].as_u64().unwrap(),
            point["kv_index"].as_u64().unwrap(),
        );
        let edge = i == 0 || i == 2 || j == 0 || j == 2;
        assert_eq!(b["on_edge"].as_bool(), Some(edge), "{b}");
        assert!(point["rmse_orient_rad"]["mean"].as_f64().unwrap() > 0.0);
    }
    // Both laws face the identical draws: the mismatch columns agree row for row.
    let mismatch = |r: &str| r.split(',').skip(3).take(8).collect::<Vec<_>>().join(",");
    assert_eq!(
        rows[..18].iter().map(|r| mismatch(r)).collect::<Vec<_>>(),
        rows[18..].iter().map(|r| mismatch(r)).collect::<Vec<_>>()
    );
    let text =
        String::from_utf8_lossy(&sweep(&small(), &dir.join("again"), "2").stdout).into_owned();
    assert!(
        text.contains("coupled: K_p =") && text.contains("decoupled: K_p ="),
        "{text}"
    );
}

#[test]
fn a_bad_sweep_file_is_refused_naming_the_file_and_the_key() {
    let dir = test_support::scratch("sweep-bad");
    let good = std::fs::read_to_string(small()).unwrap().replace(
        "../../../../configs/scenarios/paper.toml",
        test_support::repo("configs/scenarios/paper.toml")
            .to_str()
            .unwrap(),
    );
    for (from, to, key) in [
        ("draws = 2", "draws = 0", "draws"),
        (
            "mass_scale = [0.9, 1.1]",
            "mass_scale = [1.1, 0.9]",
            "mismatch.mass_scale",
        ),
        (
            "delay_ticks = [0, 1]",
            "delay_ticks = [0, 99]",
            "mismatch.delay_ticks",
        ),
        ("points = 3 }\nkv", "points = 3, step = 2 }\nkv", "step"),
        ("seed = 11", "seed = 11\nthreads = 4", "threads"),
    ] {
        let file = dir.join("bad.toml");
        assert!(good.contains(from), "{from}");
        std::fs::write(&file, good.replacen(from, to, 1)).unwrap();
        let run = sweep(&file, &dir.join("out"), "1");
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains("bad.toml") && err.contains(key), "{to}: {err}");
    }
}

/// The fair sweep of `docs/results.md` (`configs/sweeps/paper.toml`: 10 × 10 gains per
/// law, 20 seeded draws, 4000 runs; about 100 s on 2 busy cores) is deterministic
/// (byte-identical on any thread count, above), so its result is pinned to what it
/// printed on 2026-12-25: both laws' best gains the same inside grid point, K_p = 2154.43,
/// K_v = 88.108 (indices 6 and 7), 38 and 37 feasible points, and the mean RMSE there to
/// 1e-12 relative (observed run to run: 0; the margin is for another platform's `libm`).
#[test]
fn the_paper_sweep_is_pinned_to_the_best_gains_it_prints() {
    let dir = test_support::scratch("sweep-paper");
    let run = sweep(&test_support::repo("configs/sweeps/paper.toml"), &dir, "2");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let close = |what: &str, got: &serde_json::Value, want: f64| {
        let got = got.as_f64().unwrap_or_else(|| panic!("{what}: {got}"));
        assert!(
            (got - want).abs() <= 1e-12 * want.abs(),
            "{what}: {got:e}, pinned {want:e}"
        );
    };
    // (law, feasible points, mean orientation RMSE [rad], mean position RMSE [m]) at the best.
    let pinned = [
        ("coupled", 38, 0.003164911448205657, 0.0005866058670049179),
        ("decoupled", 37, 0.006714373649602212, 0.0005858560737989192),
    ];
    let best = json["best"].as_array().unwrap();
    assert_eq!(best.len(), 2, "{best:?}");
    for ((law, feasible, orient, pos), b) in pinned.into_iter().zip(best) {
        assert_eq!(b["law"], law);
        assert_eq!(b["on_edge"], false, "{b}");
        let p = &b["point"];
        assert_eq!(
            (p["kp_index"].as_u64(), p["kv_index"].as_u64()),
            (Some(6), Some(7)),
            "{law}: {p}"
        );
        close(&format!("{law} K_p"), &p["kp"], 2154.4346900318833);
        close(&format!("{law} K_v"), &p["kv"], 88.10826802697267);
        close(
            &format!("{law} orientation RMSE"),
            &p["rmse_orient_rad"]["mean"],
            orient,
        );
        close(
            &format!("{law} position RMSE"),
            &p["rmse_pos_m"]["mean"],
            pos,
        );
        let points = json["points"].as_array().unwrap();
        let n = points
            .iter()
            .filter(|q| q["law"] == law && q["feasible"] == true)
            .count();
        assert_eq!(n, feasible, "{law}: feasible points");
    }
}
