//! A monitor of a lockstep run sees every tick in its histograms. Telemetry and the
//! histogram snapshots go out by the wall clock (10 Hz) and a lockstep run at its duration
//! sends no final command, so before the fix the ticks since the last publish never
//! reached a monitor: 2086 of 3001 ticks of a 15 s Panda run here. The real binaries
//! over real iceoryx2.

use serde_json::Value;
use std::time::Duration;
use test_support::{Proc, bin, prefix, repo, scratch};

#[test]
fn a_monitor_of_a_lockstep_run_holds_every_tick_in_its_histograms() {
    let test = "monitor_lockstep";
    let (p, dir) = (prefix(test), scratch(test));
    let scenario = repo("configs/scenarios/panda.toml");
    let scenario = scenario.to_str().unwrap();
    let common = ["--scenario", scenario, "--prefix", &p, "--duration", "5"];
    let mut monitor = Proc::start(
        &bin("rac"),
        &[
            "monitor",
            "--prefix",
            &p,
            "--json",
            "--duration",
            "120",
            "--wait",
            "60",
        ],
        &dir,
        &[],
    );
    let mut ctl_args = common.to_vec();
    ctl_args.extend(["--timing", "lockstep", "--summary-json"]);
    let mut controller = Proc::start(&bin("rac-controller"), &ctl_args, &dir, &[]);
    // The plant 2 s later: the monitor has opened the histogram service by the loop's
    // first snapshot (published at the first tick, holding that tick alone). A monitor
    // that attaches later shows the snapshots since it attached (`snapshots.received`),
    // against the controller's cumulative `ticks`: the 1 of 3000 issue 23 saw missing.
    std::thread::sleep(Duration::from_secs(2));
    let mut plant_args = common.to_vec();
    plant_args.push("--lockstep");
    let mut plant = Proc::start(&bin("rac-plant"), &plant_args, &dir, &[]);

    assert!(
        controller.wait(Duration::from_secs(120)).success(),
        "{}",
        controller.log()
    );
    assert!(
        plant.wait(Duration::from_secs(30)).success(),
        "{}",
        plant.log()
    );
    // The monitor polls every few ms; then SIGTERM: a clean stop, its summary printed.
    std::thread::sleep(Duration::from_millis(500));
    assert!(monitor.terminate().success(), "{}", monitor.log());
    let out = controller.stdout();
    let ctl: Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    let out = monitor.stdout();
    let mon: Value = serde_json::from_str(out.trim())
        .unwrap_or_else(|e| panic!("{e}: {out}\n{}", monitor.log()));
    let ticks = ctl["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 1001, "5 s at 200 Hz: {ctl}");
    assert_eq!(mon["ticks"].as_u64(), Some(ticks), "{mon}");
    for metric in [
        "wake_lateness",
        "compute_time",
        "state_age",
        "state_to_torque",
    ] {
        assert_eq!(
            mon["counts"][metric].as_u64(),
            Some(ticks),
            "{metric}: every tick in the monitor's histograms: {mon}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
