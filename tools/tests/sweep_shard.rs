//! `rac sweep --shard K/N` and `--merge` through the command a user types: the small sweep
//! split three ways (one run per thread) and two ways, merged, gives the same `runs.csv`,
//! `summary.json` and `pareto.png` as one local run, byte for byte; a missing shard is
//! refused naming what is missing (exit status 2).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rac(args: &[&str], config: &Path, more: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rac"))
        .args(["sweep", "--quiet", "--config"])
        .arg(config)
        .args(args)
        .args(more)
        .output()
        .unwrap()
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn merged_shards_are_the_local_run_byte_for_byte() {
    let config = test_support::repo("tools/tests/fixtures/sweep/small.toml");
    let dir = test_support::scratch("sweep-shards");
    let local = dir.join("local");
    ok(&rac(&["--out", local.to_str().unwrap()], &config, &[]));
    for count in [3, 2] {
        let shards = dir.join(format!("shards-{count}"));
        let files: Vec<PathBuf> = (0..count)
            .map(|k| {
                let spec = format!("{k}/{count}");
                let out = rac(
                    &[
                        "--threads",
                        "1",
                        "--shard",
                        &spec,
                        "--out",
                        shards.to_str().unwrap(),
                    ],
                    &config,
                    &[],
                );
                ok(&out);
                shards.join(format!("shard-{k}-of-{count}.csv"))
            })
            .collect();
        let merged = dir.join(format!("merged-{count}"));
        let refs: Vec<&Path> = files.iter().rev().map(PathBuf::as_path).collect();
        let out = rac(
            &["--out", merged.to_str().unwrap(), "--merge"],
            &config,
            &refs,
        );
        ok(&out);
        assert!(
            String::from_utf8_lossy(&out.stdout)
                .contains(&format!("36 runs merged from {count} shards"))
        );
        for file in ["runs.csv", "summary.json", "pareto.png"] {
            let [a, b] = [&local, &merged].map(|d| std::fs::read(d.join(file)).unwrap());
            assert!(
                a == b,
                "{file} differs between the local run and {count} merged shards"
            );
        }
        if count == 3 {
            let out = rac(
                &["--out", merged.to_str().unwrap(), "--merge"],
                &config,
                &refs[..2],
            );
            assert_eq!(out.status.code(), Some(2));
            let e = String::from_utf8_lossy(&out.stderr);
            assert!(
                e.contains("12 of the sweep's 36 runs are in no shard (the first: run 0)"),
                "{e}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
