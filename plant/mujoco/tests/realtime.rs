//! The MuJoCo plant in real time (1 kHz physics on the shared protocol side) with the
//! real `rac-controller`, as `tools/tests/e2e.rs` runs the simulator: the paper's run
//! converges without faults; killing the plant (kill -9) is detected by the controller
//! and a restart on the same prefix works; killing the controller sends the plant to its
//! safe state and a new controller takes over. Needs the workspace's binaries built in the
//! same profile. The tests run one at a time: each starts real-time processes.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

#[cfg(not(feature = "mujoco"))]
#[test]
fn skipped_without_the_mujoco_feature() {
    assert!(
        !test_support::on_ci(),
        "the MuJoCo tests must run on CI: cargo test --all-features"
    );
    eprintln!(
        "skipped: MuJoCo real-time tests need --features mujoco (tools/setup installs MuJoCo)"
    );
}

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use protocol::plant_to_controller::{FaultFlags, StatusFlags};
    use std::path::Path;
    use std::sync::Mutex;
    use std::time::Duration;
    use test_support::fake::StateWatch;
    use test_support::{Proc, STALL_TOLERANT, bin, paper, paper_controller, prefix, scratch};

    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

    /// `rac-mujoco-plant` on the paper scenario, real time, stall-tolerant watchdog.
    fn mujoco_plant(p: &str, dir: &Path) -> Proc {
        let scenario = paper();
        Proc::start(
            &bin("rac-mujoco-plant"),
            &[
                "--scenario",
                scenario.to_str().unwrap(),
                "--prefix",
                p,
                "--command-timeout-periods",
                STALL_TOLERANT,
            ],
            dir,
            &[],
        )
    }

    #[test]
    fn a_real_time_run_converges_without_faults() {
        let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let (p, dir) = (prefix("mj_realtime"), scratch("mj_realtime"));
        let mut pl = mujoco_plant(&p, &dir);
        let mut c = paper_controller(&p, &dir, &["--duration", "3", "--summary-json"]);
        assert!(
            c.wait(Duration::from_secs(30)).success(),
            "controller:\n{}",
            c.log()
        );
        let summary: serde_json::Value =
            serde_json::from_str(c.stdout().lines().last().unwrap()).unwrap();
        assert_eq!(summary["faults"], 0, "{summary}");
        let ticks = summary["ticks"].as_u64().unwrap() + summary["overruns"].as_u64().unwrap();
        assert!(ticks.abs_diff(601) <= 2, "{summary}");
        let pos = summary["tracking"]["final_pos_err_m"].as_f64().unwrap();
        let orient = summary["tracking"]["final_orient_err_rad"]
            .as_f64()
            .unwrap();
        assert!(pos < 5e-3 && orient < 2e-2, "error {pos} m, {orient} rad");
        let status = pl.terminate();
        assert!(status.success(), "plant: {status}\n{}", pl.log());
        assert!(pl.log().contains("plant stopped"), "{}", pl.log());
    }

    #[test]
    fn killing_the_plant_is_detected_and_a_restart_works() {
        let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let (p, dir) = (prefix("mj_kill_plant"), scratch("mj_kill_plant"));
        let mut pl = mujoco_plant(&p, &dir);
        let mut c = paper_controller(&p, &dir, &[]);
        let watch = StateWatch::new(&p);
        watch
            .until(Duration::from_secs(10), |s| {
                !s.status.contains(StatusFlags::SAFE_STATE)
            })
            .expect("the controller takes over");
        pl.kill9();
        let status = c.wait(Duration::from_secs(10));
        assert_eq!(status.code(), Some(4), "plant lost; log:\n{}", c.log());
        assert!(c.log().contains("plant lost"), "{}", c.log());
        let _pl = mujoco_plant(&p, &dir);
        let mut c = paper_controller(&p, &dir, &["--duration", "1"]);
        assert!(
            c.wait(Duration::from_secs(30)).success(),
            "restart:\n{}",
            c.log()
        );
    }

    #[test]
    fn killing_the_controller_sends_the_plant_to_its_safe_state_and_a_restart_resumes() {
        let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let (p, dir) = (prefix("mj_kill_ctl"), scratch("mj_kill_ctl"));
        let _pl = mujoco_plant(&p, &dir);
        let mut c = paper_controller(&p, &dir, &[]);
        let watch = StateWatch::new(&p);
        watch
            .until(Duration::from_secs(10), |s| {
                !s.status.contains(StatusFlags::SAFE_STATE)
            })
            .expect("the controller takes over");
        c.kill9();
        let safe = watch
            .until(Duration::from_secs(2), |s| {
                s.status.contains(StatusFlags::SAFE_STATE)
            })
            .expect("safe state after the controller died");
        assert!(safe.status.contains(StatusFlags::SAFE_HOLD));
        assert!(safe.faults.contains(FaultFlags::COMMAND_TIMEOUT));
        // The hold keeps the arm where it was: a second later it has barely moved.
        let later = watch
            .until(Duration::from_secs(3), |s| s.sequence > safe.sequence + 200)
            .expect("states keep coming in the safe state");
        let moved = (0..7)
            .map(|j| (later.q[j] - safe.q[j]).abs())
            .fold(0.0, f64::max);
        assert!(moved < 0.05, "held within {moved} rad");
        let mut c = paper_controller(&p, &dir, &["--duration", "2"]);
        watch
            .until(Duration::from_secs(10), |s| {
                !s.status.contains(StatusFlags::SAFE_STATE)
            })
            .expect("the new controller takes over");
        assert!(
            c.wait(Duration::from_secs(30)).success(),
            "restart:\n{}",
            c.log()
        );
    }
}
