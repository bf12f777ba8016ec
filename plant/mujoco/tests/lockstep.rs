//! The key test: the paper's scenario in lockstep, the real `rac-controller` against the
//! MuJoCo plant (RK4 at 1 ms, five sub-steps of a held torque per 200 Hz tick, stops and
//! contact off: what `configs/scenarios/paper.toml` gives without a `[mujoco]` section)
//! and against the project's simulator `rac-plant`, follows the same joint trajectory to
//! within 1e-6 rad in every joint over the whole 20 s. The engines share nothing but the
//! URDF: a 1 ppm change of every mass moves the trajectory by about 1e-3 rad, so this
//! tests the dynamics, not the step.
//!
//! Needs the workspace's binaries built in the same profile (`cargo test --workspace
//! --all-features` builds them).

#[cfg(not(feature = "mujoco"))]
#[test]
fn skipped_without_the_mujoco_feature() {
    assert!(
        !test_support::on_ci(),
        "the MuJoCo tests must run on CI: cargo test --all-features"
    );
    eprintln!(
        "skipped: MuJoCo lockstep tests need --features mujoco (tools/setup installs MuJoCo)"
    );
}

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use model::record::Row;
    use std::path::Path;
    use std::time::{Duration, Instant};
    use test_support::{Proc, STALL_TOLERANT, bin, paper, prefix, scratch};

    const N: usize = 7;

    /// One lockstep run of `plant` on the paper scenario for `duration` s: the
    /// controller's record and the plant's, and the run's wall time [s].
    fn run(plant: &str, test: &str, duration: &str, dir: &Path) -> (Vec<Row>, Vec<Row>, f64) {
        let p = prefix(test);
        let scenario = paper();
        let scenario = scenario.to_str().unwrap();
        let (ctl_csv, plant_csv) = (
            dir.join(format!("{test}-controller.csv")),
            dir.join(format!("{test}-plant.csv")),
        );
        let start = Instant::now();
        let mut pl = Proc::start(
            &bin(plant),
            &[
                "--scenario",
                scenario,
                "--prefix",
                &p,
                "--lockstep",
                "--duration",
                duration,
                "--command-timeout-periods",
                STALL_TOLERANT,
                "--record",
                plant_csv.to_str().unwrap(),
            ],
            dir,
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
                duration,
                "--max-state-age-periods",
                STALL_TOLERANT,
                "--record",
                ctl_csv.to_str().unwrap(),
            ],
            dir,
            &[],
        );
        assert!(
            c.wait(Duration::from_secs(300)).success(),
            "controller:\n{}",
            c.log()
        );
        assert!(
            pl.wait(Duration::from_secs(30)).success(),
            "{plant}:\n{}",
            pl.log()
        );
        let wall = start.elapsed().as_secs_f64();
        let (_, ctl) = model::record::read_csv(&ctl_csv).unwrap();
        let (_, rows) = model::record::read_csv(&plant_csv).unwrap();
        (ctl, rows, wall)
    }

    /// Largest |Δq| over rows and joints, and where.
    fn max_dq(a: &[Row], b: &[Row]) -> (f64, usize, usize) {
        assert_eq!(a.len(), b.len(), "one row per tick in both runs");
        let mut worst = (0.0, 0, 0);
        for (k, (ra, rb)) in a.iter().zip(b).enumerate() {
            assert_eq!(ra.t, rb.t, "row {k}");
            for j in 0..N {
                let d = (ra.q[j] - rb.q[j]).abs();
                assert!(d.is_finite(), "row {k} joint {j}");
                if d > worst.0 {
                    worst = (d, k, j);
                }
            }
        }
        worst
    }

    #[test]
    fn the_paper_run_on_mujoco_tracks_the_simulators_trajectory_within_1e_6_rad() {
        let dir = scratch("mujoco_lockstep");
        let (sim_ctl, sim_plant, sim_wall) = run("rac-plant", "sim", "20", &dir);
        let (mj_ctl, mj_plant, mj_wall) = run("rac-mujoco-plant", "mujoco", "20", &dir);
        assert_eq!(sim_ctl.len(), 4001, "20 s at 200 Hz, both ends");
        let (d_ctl, k, j) = max_dq(&sim_ctl, &mj_ctl);
        let (d_plant, ..) = max_dq(&sim_plant, &mj_plant);
        eprintln!(
            "max |Δq| over 20 s: controller records {d_ctl:.3e} rad (row {k}, joint {j}), plant records {d_plant:.3e} rad; lockstep wall time rac-plant {sim_wall:.2} s, rac-mujoco-plant {mj_wall:.2} s"
        );
        assert!(
            d_ctl <= 1e-6,
            "controller records differ by {d_ctl} rad at row {k}, joint {j}"
        );
        assert!(d_plant <= 1e-6, "plant records differ by {d_plant} rad");
        // Not vacuous: the arm moved (a quarter turn of the tool about the line).
        let travel = (0..N)
            .map(|j| (sim_ctl[4000].q[j] - sim_ctl[0].q[j]).abs())
            .fold(0.0, f64::max);
        assert!(travel > 0.1, "the arm moved {travel} rad");
    }
}
