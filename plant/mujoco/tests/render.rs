//! `rac-mujoco-plant render` (feature `render`) on a recorded run: a one-second lockstep
//! run of the paper scenario against the MuJoCo plant, the controller recording MCAP and
//! the plant CSV, then pictures at 0 and 1 s. They are PNGs of MuJoCo's offscreen size,
//! the arm moved between them, drawing the same time twice gives the same picture, the
//! plant's CSV of the same run gives the same picture as the controller's MCAP, and a
//! time outside the record is refused (exit status 2). Headless: MuJoCo renders through EGL (Mesa's software device here).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::process::Command;
use std::time::Duration;
use test_support::{Proc, STALL_TOLERANT, bin, paper, prefix, scratch};

fn render(
    dir: &std::path::Path,
    record: &std::path::Path,
    at: &str,
    out: &str,
) -> std::process::Output {
    Command::new(bin("rac-mujoco-plant"))
        .args(["render", "--scenario", paper().to_str().unwrap(), "--from"])
        .arg(record)
        .args(["--at", at, "--out"])
        .arg(dir.join(out))
        .output()
        .unwrap()
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn pictures_of_a_recorded_run() {
    let (p, dir) = (prefix("mj_render"), scratch("mj_render"));
    let record = dir.join("run.mcap");
    let plant_record = dir.join("plant.csv");
    let scenario = paper();
    let scenario = scenario.to_str().unwrap();
    let mut pl = Proc::start(
        &bin("rac-mujoco-plant"),
        &[
            "--scenario",
            scenario,
            "--prefix",
            &p,
            "--lockstep",
            "--duration",
            "1",
            "--command-timeout-periods",
            STALL_TOLERANT,
            "--record",
            plant_record.to_str().unwrap(),
        ],
        &dir,
        &[],
    );
    let mut c = Proc::start(
        &bin("rac-controller"),
        &[
            "--scenario",
            scenario,
            "--prefix",
            &p,
            "--timing",
            "lockstep",
            "--duration",
            "1",
            "--record",
            record.to_str().unwrap(),
        ],
        &dir,
        &[],
    );
    assert!(
        c.wait(Duration::from_secs(60)).success(),
        "controller:\n{}",
        c.log()
    );
    assert!(
        pl.wait(Duration::from_secs(30)).success(),
        "plant:\n{}",
        pl.log()
    );

    let out = render(&dir, &record, "0,1,1", "frames");
    assert!(
        out.status.success(),
        "render: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let files: Vec<_> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(files.len(), 3, "{files:?}");
    assert!(
        files[0].ends_with("frame_0.000s.png") && files[1].ends_with("frame_1.000s.png"),
        "{files:?}"
    );
    let bytes: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    for b in &bytes {
        assert_eq!(png_size(b), (640, 480));
        assert!(b.len() > 2_000, "not a blank picture: {} bytes", b.len());
    }
    assert_ne!(bytes[0], bytes[1], "the arm moved between 0 and 1 s");
    let again = render(&dir, &record, "1", "again");
    assert!(again.status.success());
    assert_eq!(
        std::fs::read(dir.join("again/frame_1.000s.png")).unwrap(),
        bytes[1],
        "same time, same picture"
    );
    let csv = render(&dir, &plant_record, "1", "csv");
    assert!(
        csv.status.success(),
        "render from CSV: {}",
        String::from_utf8_lossy(&csv.stderr)
    );
    assert_eq!(
        std::fs::read(dir.join("csv/frame_1.000s.png")).unwrap(),
        bytes[1],
        "the plant's CSV and the controller's MCAP of one run: the same picture"
    );

    let outside = render(&dir, &record, "5", "outside");
    assert_eq!(outside.status.code(), Some(2));
    let err = String::from_utf8_lossy(&outside.stderr);
    assert!(
        err.contains("--at") && err.contains("outside the record"),
        "{err}"
    );
}
