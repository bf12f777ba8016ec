//! Goals through the MuJoCo plant (issue 24, item 6): the real `rac-mujoco-plant` (the
//! paper's Baxter arm in MuJoCo, 1 kHz, real time) and the real `rac-controller` started
//! idle (`configs/scenarios/paper_idle.toml`), a `rac goto` sent with the real `rac`: the
//! goal is reached, the tip within 1 mm and 0.01 rad of it by its planned end + 0.5 s, with
//! both laws (eq 35 and eq 39). Needs the workspace's binaries built in the same profile
//! (`cargo build --release -p controller -p tools -p mujoco-plant --features mujoco`).
//! The tests run one at a time: each starts real-time processes.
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
        "skipped: the MuJoCo goal tests need --features mujoco (tools/setup installs MuJoCo)"
    );
}

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use std::sync::Mutex;
    use test_support::goals::{Run, assert_no_step, idle_scenario, reached, said, variant};
    use test_support::{Proc, STALL_TOLERANT, bin};

    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

    /// A relative goto from the idle pose through MuJoCo under `law`, reached.
    fn reach(test: &str, law: &str) {
        let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let scenario = variant(
            test,
            &idle_scenario(),
            &[("law = \"coupled\"", &format!("law = \"{law}\""))],
        );
        let mut run = Run::controller_only(test, &scenario, 10.0, &[]);
        run.with_plant(|prefix, dir| {
            Proc::start(
                &bin("rac-mujoco-plant"),
                &[
                    "--scenario",
                    scenario.to_str().unwrap(),
                    "--prefix",
                    prefix,
                    "--command-timeout-periods",
                    STALL_TOLERANT,
                ],
                dir,
                &[],
            )
        });
        let out = run.goto_when_running(&[
            "--relative",
            "0.05",
            "-0.03",
            "0.04",
            "--wait",
            "--timeout",
            "10",
        ]);
        assert_eq!(out.status.code(), Some(0), "rac goto: {}", said(&out));
        let rec = run.finish();

        assert_eq!(rec.goals.len(), 1, "one goal applied");
        let (end, dp, dr) = reached(&rec, nalgebra::Vector3::new(0.05, -0.03, 0.04));
        assert!(
            dp < 1e-3 && dr < 0.01,
            "{law}: at t = {} s the tip is {dp} m, {dr} rad off",
            end.t
        );
        assert_no_step(&rec.rows, 0.1, 0.5);
    }

    #[test]
    fn a_goto_is_reached_through_mujoco_with_the_coupled_law() {
        reach("mj_goals_coupled", "coupled");
    }

    #[test]
    fn a_goto_is_reached_through_mujoco_with_the_decoupled_law() {
        reach("mj_goals_decoupled", "decoupled");
    }
}
