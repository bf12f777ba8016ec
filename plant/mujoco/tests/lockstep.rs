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
        "skipped: MuJoCo lockstep tests need --features mujoco (tools/setup installs MuJoCo)"
    );
}

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use record::Row;
    use scenario::Scenario;
    use std::path::{Path, PathBuf};
    use std::time::{Duration, Instant};
    use test_support::{Proc, STALL_TOLERANT, bin, paper, prefix, repo, scratch};

    const N: usize = 7;

    /// What a lockstep run left: the controller's record, the plant's, the wall time [s]
    /// and the plant's log.
    struct Run {
        controller: Vec<Row>,
        plant: Vec<Row>,
        wall: f64,
        log: String,
    }

    /// One lockstep run of `plant` on `scenario` for `duration` s, files in `dir`.
    fn run(plant: &str, scenario: &Path, test: &str, duration: &str, dir: &Path) -> Run {
        // Unique per test and run: the tests run in parallel.
        let scratch_name = dir.file_name().unwrap().to_string_lossy();
        let p = prefix(&format!("{scratch_name}-{test}"));
        let scenario = scenario.to_str().unwrap();
        let ctl_csv = dir.join(format!("{test}-controller.csv"));
        let plant_csv = dir.join(format!("{test}-plant.csv"));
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
        Run {
            controller: record::read_csv(&ctl_csv).unwrap().1,
            plant: record::read_csv(&plant_csv).unwrap().1,
            wall,
            log: pl.log(),
        }
    }

    /// The paper scenario with `extra` appended, as `dir/<name>.toml`.
    fn paper_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
        let text = std::fs::read_to_string(paper()).unwrap();
        let urdf = repo("configs/robots/baxter/baxter.urdf");
        let text = text.replace("../robots/baxter/baxter.urdf", urdf.to_str().unwrap());
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, format!("{text}\n{extra}\n")).unwrap();
        file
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
    fn the_paper_run_on_mujoco_tracks_the_simulators_trajectory_within_1e_11_rad() {
        let dir = scratch("mujoco_lockstep");
        let sim = run("rac-plant", &paper(), "sim", "20", &dir);
        let mj = run("rac-mujoco-plant", &paper(), "mujoco", "20", &dir);
        assert_eq!(sim.controller.len(), 4001, "20 s at 200 Hz, both ends");
        let (d_ctl, k, j) = max_dq(&sim.controller, &mj.controller);
        let (d_plant, ..) = max_dq(&sim.plant, &mj.plant);
        let rate = |log: &str| {
            let start = log.find("steps_per_s=")? + "steps_per_s=".len();
            log[start..].split_whitespace().next()?.parse::<f64>().ok()
        };
        eprintln!(
            "max |Δq| over 20 s: controller records {d_ctl:.3e} rad (row {k}, joint {j}), plant records {d_plant:.3e} rad; lockstep throughput (control periods per wall-clock second) rac-plant {:.0?}, rac-mujoco-plant {:.0?}; wall time with start-up {:.2} s and {:.2} s",
            rate(&sim.log),
            rate(&mj.log),
            sim.wall,
            mj.wall
        );
        // Observed 1.389e-12 rad in both records (2026-12-25; was bound by 1e-6).
        assert!(
            d_ctl <= 1e-11,
            "controller records differ by {d_ctl} rad at row {k}, joint {j}"
        );
        assert!(d_plant <= 1e-11, "plant records differ by {d_plant} rad");
        // Not vacuous: the arm moved (a quarter turn of the tool about the line).
        let travel = (0..N)
            .map(|j| (sim.controller[4000].q[j] - sim.controller[0].q[j]).abs())
            .fold(0.0, f64::max);
        assert!(travel > 0.1, "the arm moved {travel} rad");
    }

    /// The Franka Panda's scenario (a null-space posture task, velocity limits in the law)
    /// likewise: the MuJoCo plant and the simulator agree over its 10 s.
    #[test]
    fn the_panda_run_on_mujoco_tracks_the_simulators_trajectory_within_5e_15_rad() {
        let dir = scratch("mujoco_panda");
        let panda = repo("configs/scenarios/panda.toml");
        let sim = run("rac-plant", &panda, "sim", "10", &dir);
        let mj = run("rac-mujoco-plant", &panda, "mujoco", "10", &dir);
        assert_eq!(sim.controller.len(), 2001);
        let (d, k, j) = max_dq(&sim.controller, &mj.controller);
        eprintln!("Panda: max |Δq| over 10 s {d:.3e} rad (row {k}, joint {j})");
        // Observed 8.9e-16 rad (2026-12-25; was bound by 1e-6).
        assert!(d <= 5e-15, "differ by {d} rad at row {k}, joint {j}");
        let travel = (0..N)
            .map(|j| (sim.controller[2000].q[j] - sim.controller[0].q[j]).abs())
            .fold(0.0, f64::max);
        assert!(travel > 0.1, "the arm moved {travel} rad");
    }

    /// `(joint name, first_at_s)` of every "joint stop reached" line of a plant log.
    fn stop_lines(log: &str) -> Vec<(String, f64)> {
        let field = |line: &str, key: &str| {
            let start = line.find(key)? + key.len();
            line[start..].split_whitespace().next().map(str::to_owned)
        };
        log.lines()
            .filter(|l| l.contains("joint stop reached"))
            .filter_map(|l| Some((field(l, "joint=")?, field(l, "first_at_s=")?.parse().ok()?)))
            .collect()
    }

    /// With the stops on, the paper's law (no null-space task) drives a joint into its
    /// stop; the plant names it and the time. The reference is the simulator's run,
    /// which has no stops: up to the first crossing of a URDF limit the two runs are the
    /// same, so MuJoCo's first stop is that joint, within the control period of that tick.
    /// After it MuJoCo holds every joint at its range, where the simulator's run winds
    /// joints radians past theirs.
    #[test]
    fn with_stops_on_the_plant_says_which_joint_reached_its_stop_and_when() {
        let dir = scratch("mujoco_stops");
        let stops = paper_with(&dir, "stops", "[mujoco]\nlimits = true");
        let sim = run("rac-plant", &paper(), "sim", "10", &dir);
        let mj = run("rac-mujoco-plant", &stops, "stops", "10", &dir);
        let s = Scenario::load(&paper()).unwrap();
        let limits: Vec<_> = s.chain.joints.iter().map(|j| j.limits).collect();
        let beyond = |r: &Row, j: usize| (limits[j].lower - r.q[j]).max(r.q[j] - limits[j].upper);
        let (k, j) = sim
            .plant
            .iter()
            .enumerate()
            .find_map(|(k, r)| (0..N).find(|&j| beyond(r, j) > 0.0).map(|j| (k, j)))
            .expect("the simulator's run crosses a limit");
        let t_ref = sim.plant[k].t;
        let lines = stop_lines(&mj.log);
        eprintln!(
            "simulator: {} first beyond its limit at {t_ref} s; MuJoCo: {lines:?}",
            s.chain.joint_names[j]
        );
        let first = lines
            .iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or_else(|| panic!("no stop reported:\n{}", mj.log));
        assert_eq!(first.0, s.chain.joint_names[j], "{lines:?}");
        assert!(
            first.1 > t_ref - 0.005 - 1e-9 && first.1 <= t_ref + 1e-9,
            "{first:?} against {t_ref}"
        );
        let sim_worst = sim
            .plant
            .iter()
            .flat_map(|r| (0..N).map(move |j| beyond(r, j)))
            .fold(0.0, f64::max);
        let mj_worst = mj
            .plant
            .iter()
            .flat_map(|r| (0..N).map(move |j| beyond(r, j)))
            .fold(0.0, f64::max);
        eprintln!(
            "largest excursion past a limit: simulator {sim_worst:.3} rad, MuJoCo with stops {mj_worst:.4} rad"
        );
        assert!(sim_worst > 1.0, "{sim_worst}");
        assert!(mj_worst < 0.05, "{mj_worst}");
    }

    /// `first_at_s` and `first_pair` of the plant log's "contact with the scene" line.
    fn contact_line(log: &str) -> Option<(f64, String)> {
        let line = log.lines().find(|l| l.contains("contact with the scene"))?;
        let start = line.find("first_at_s=")? + "first_at_s=".len();
        let t = line[start..].split_whitespace().next()?.parse().ok()?;
        let start = line.find("first_pair=")? + "first_pair=".len();
        Some((t, line[start..].to_owned()))
    }

    /// With contact on and a block on the paper's path (centred where the simulator's
    /// run has the hand at t = 10 s), the arm runs into it: the plant reports the contact
    /// and its time, up to it the run is the simulator's, and after it the hand cannot
    /// follow the trajectory through the block: the tracking error grows and the
    /// controller saturates its torques.
    #[test]
    fn a_block_on_the_path_stops_the_hand_and_the_plant_reports_the_contact() {
        let dir = scratch("mujoco_contact");
        // 10.5 s: after about 9 s the arm, pushed off its path with no stops to hold it,
        // whips round the block ever faster (tens of rad/s), and by 12 s, depending on the
        // last bits of the torques, fast enough for the controller's implausible-state
        // check to stop the run: chaos, not something a rounding change should decide.
        let sim = run("rac-plant", &paper(), "sim", "10.5", &dir);
        let at = &sim.controller[2000];
        assert_eq!(at.t, 10.0);
        let (x, y, z) = (at.actual[0], at.actual[1], at.actual[2]);
        let block = paper_with(
            &dir,
            "block",
            &format!(
                // The contact reflexes off: this test watches the arm after the contact
                // (`tests/contact.rs` has them on).
                "[control.contact]\nmax_speed_scale = 100.0\nmax_saturated_s = 60.0\n[mujoco]\ncontact = true\n[[mujoco.box]]\nname = \"block\"\npos = [{x}, {y}, {z}]\nhalf_size = [0.04, 0.04, 0.04]"
            ),
        );
        let mj = run("rac-mujoco-plant", &block, "block", "10.5", &dir);
        let (t_contact, pair) =
            contact_line(&mj.log).unwrap_or_else(|| panic!("no contact reported:\n{}", mj.log));
        eprintln!("contact at {t_contact} s: {pair}");
        assert!(pair.contains("block"), "{pair}");
        assert!(t_contact > 2.0 && t_contact < 10.0, "{t_contact}");
        let k_contact = (t_contact / 0.005).floor() as usize;
        let (before, ..) = max_dq(&sim.controller[..k_contact], &mj.controller[..k_contact]);
        assert!(
            before < 1e-9,
            "the runs differ by {before} rad before the contact"
        );
        let pos_err = |r: &Row| {
            (r.pose_error[0].powi(2) + r.pose_error[1].powi(2) + r.pose_error[2].powi(2)).sqrt()
        };
        let sim_worst = sim.controller[k_contact..]
            .iter()
            .map(pos_err)
            .fold(0.0, f64::max);
        let mj_worst = mj.controller[k_contact..]
            .iter()
            .map(pos_err)
            .fold(0.0, f64::max);
        let saturated = mj.controller[k_contact..]
            .iter()
            .filter(|r| r.saturated != 0)
            .count();
        eprintln!(
            "after the contact: largest position error simulator {sim_worst:.2e} m, MuJoCo {mj_worst:.3} m; {saturated} saturated ticks"
        );
        assert!(sim_worst < 1e-3, "{sim_worst}");
        assert!(mj_worst > 0.02, "{mj_worst}");
        assert!(saturated > 0, "the controller pushes against the block");
    }
}
