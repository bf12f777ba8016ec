//! Contact seen by the controller, the recordings and the start-up check: the real
//! `rac-mujoco-plant` and `rac-controller` in lockstep on the paper's scenario with contact
//! on and a block on the hand's path (the block of `configs/scenarios/paper_mujoco.toml`,
//! stops off: the arm whips round it to 96 × a joint's velocity limit when nothing stops
//! it), and a box around the arm at t = 0.
//!
//! Needs the workspace's binaries built in the same profile, with `--features mujoco`.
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
    eprintln!("skipped: MuJoCo contact tests need --features mujoco (tools/setup installs MuJoCo)");
}

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use std::path::{Path, PathBuf};
    use std::time::Duration;
    use test_support::{Proc, STALL_TOLERANT, bin, paper, prefix, repo, scratch};

    /// The block of `paper_mujoco.toml`, where the paper's hand is at t = 10 s.
    const BLOCK: &str = "[mujoco]\ncontact = true\n[[mujoco.box]]\nname = \"block\"\npos = [0.5038, -0.6866, 0.15]\nhalf_size = [0.04, 0.04, 0.04]\n";

    /// The paper scenario with `extra` appended, as `dir/<name>.toml`.
    fn paper_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
        let text = std::fs::read_to_string(paper()).unwrap();
        let urdf = repo("configs/robots/baxter/baxter.urdf");
        let text = text.replace("../robots/baxter/baxter.urdf", urdf.to_str().unwrap());
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, format!("{text}\n{extra}\n")).unwrap();
        file
    }

    /// What a lockstep run left: the controller's exit code, log, `--summary-json` and
    /// MCAP, the plant's MCAP and log.
    struct Run {
        code: Option<i32>,
        log: String,
        summary: serde_json::Value,
        controller: record::mcap::Recorded,
        plant: record::mcap::Recorded,
        plant_log: String,
    }

    fn run(scenario: &Path, name: &str, dir: &Path) -> Run {
        let p = prefix(&format!("contact-{name}"));
        let (ctl, pl) = (
            dir.join(format!("{name}-controller.mcap")),
            dir.join(format!("{name}-plant.mcap")),
        );
        let s = scenario.to_str().unwrap();
        let mut plant = Proc::start(
            &bin("rac-mujoco-plant"),
            &[
                "--scenario",
                s,
                "--prefix",
                &p,
                "--lockstep",
                "--duration",
                "14",
                "--command-timeout-periods",
                STALL_TOLERANT,
                "--record",
                pl.to_str().unwrap(),
            ],
            dir,
            &[],
        );
        let mut c = Proc::start(
            &bin("rac-controller"),
            &[
                "--scenario",
                s,
                "--prefix",
                &p,
                "--timing",
                "lockstep",
                "--duration",
                "14",
                "--max-state-age-periods",
                STALL_TOLERANT,
                "--record",
                ctl.to_str().unwrap(),
                "--summary-json",
            ],
            dir,
            &[],
        );
        let code = c.wait(Duration::from_secs(600)).code();
        let stdout = c.stdout();
        // After a fault the plant holds in its safe state until its --duration of plant
        // time, which in lockstep never comes: stop it.
        plant.signal(15);
        plant.wait(Duration::from_secs(60));
        Run {
            code,
            log: c.log(),
            summary: serde_json::from_str(stdout.lines().last().unwrap_or("null"))
                .unwrap_or(serde_json::Value::Null),
            controller: record::mcap::read(&ctl).unwrap(),
            plant: record::mcap::read(&pl).unwrap(),
            plant_log: plant.log(),
        }
    }

    /// Largest |q̇| of a recording [rad/s].
    fn fastest(r: &record::mcap::Recorded) -> f64 {
        r.rows
            .iter()
            .flat_map(|row| row.qd[..7].iter().map(|v| v.abs()))
            .fold(0.0, f64::max)
    }

    /// With the defaults of `[control.contact]`, the whip round the block is stopped at
    /// 5 × the elbow's 1.5 rad/s (ContactSpeed, exit status 5); the controller's and the
    /// plant's recordings hold the contact per row, the plant's names the parts.
    #[test]
    fn the_whip_round_a_block_is_stopped_by_the_contact_speed_reflex_and_recorded() {
        let dir = scratch("contact_whip");
        let run = run(&paper_with(&dir, "whip", BLOCK), "whip", &dir);
        assert_eq!(run.code, Some(5), "{}", run.log);
        assert!(
            run.log
                .contains("beyond ±7.5 rad/s or m/s after the arm touched something"),
            "{}",
            run.log
        );
        let rows = &run.controller.rows;
        let touching = rows.iter().filter(|r| r.contact).count();
        let strongest = rows.iter().map(|r| r.contact_force).fold(0.0, f64::max);
        eprintln!(
            "{} rows, {touching} in contact, strongest {strongest:.1} N, fastest {:.2} rad/s",
            rows.len(),
            fastest(&run.controller)
        );
        assert!(touching > 10, "{touching}");
        assert!(strongest > 1.0, "{strongest}");
        assert!(rows.iter().all(|r| r.contact || r.contact_force == 0.0));
        // The first contact after 7 s (the hand reaches the block), the stop before the
        // speed gets far past the reflex's 7.5 rad/s (without it: 385 rad/s by 13.4 s).
        let first = rows.iter().find(|r| r.contact).unwrap().t;
        assert!(first > 7.0 && first < 10.0, "{first}");
        assert!(
            fastest(&run.controller) < 8.0,
            "{}",
            fastest(&run.controller)
        );
        // The summary counts the faulting tick too, whose step made no row.
        let ticks = run.summary["contact"]["ticks"].as_u64().unwrap();
        assert!(
            ticks == touching as u64 || ticks == touching as u64 + 1,
            "{ticks}"
        );
        // So does the telemetry (the monitor's and the recording's, last published as the
        // controller stops): the ticks in contact and the largest force, at least the
        // strongest recorded row's.
        let telemetry = run.controller.last_telemetry.unwrap();
        eprintln!(
            "telemetry: {} ticks in contact, largest {:.1} N",
            telemetry.contact_ticks, telemetry.max_contact_force_n
        );
        assert_eq!(telemetry.contact_ticks, ticks, "{telemetry:?}");
        assert!(
            telemetry.max_contact_force_n >= strongest && strongest > 1.0,
            "{telemetry:?} vs {strongest}"
        );
        // The plant's rows agree with the controller's, and its events name the parts.
        let plant_touching = run.plant.rows.iter().filter(|r| r.contact).count();
        assert!(plant_touching >= touching, "{plant_touching} < {touching}");
        let began: Vec<_> = run
            .plant
            .events
            .iter()
            .filter(|(_, kind, text)| kind == "contact" && text.starts_with("contact began"))
            .collect();
        assert!(!began.is_empty(), "{:?}", run.plant.events);
        assert!(
            began.iter().all(|(_, _, t)| t.contains("– block")),
            "{began:?}"
        );
        assert!(run.plant_log.contains("the arm touched something"));
    }

    /// `max_force` with the default action faults at the first force above it; with
    /// `action = "warn"` the run goes on, and the recording and the summary say so.
    #[test]
    fn a_contact_force_above_max_force_faults_or_warns_as_configured() {
        let dir = scratch("contact_force");
        // The speed reflex off, so that the force decides.
        let force = paper_with(
            &dir,
            "force",
            &format!(
                "[control.contact]\nmax_force = 100.0\nmax_speed_scale = 100.0\nmax_saturated_s = 60.0\n{BLOCK}"
            ),
        );
        let run_fault = run(&force, "force", &dir);
        assert_eq!(run_fault.code, Some(5), "{}", run_fault.log);
        assert!(
            run_fault
                .log
                .contains("on the arm, above control.contact.max_force = 100 N"),
            "{}",
            run_fault.log
        );
        // The fault at the first state above the limit: its step made no row.
        assert!(
            run_fault
                .controller
                .rows
                .iter()
                .all(|r| r.contact_force <= 100.0),
            "the fault comes at the first force above the limit"
        );
        assert!(run_fault.controller.rows.iter().any(|r| r.contact));

        let warn = paper_with(
            &dir,
            "warn",
            &format!(
                "[control.contact]\nmax_force = 100.0\naction = \"warn\"\nmax_speed_scale = 100.0\nmax_saturated_s = 60.0\n{BLOCK}"
            ),
        );
        let run_warn = run(&warn, "warn", &dir);
        assert_eq!(run_warn.code, Some(0), "{}", run_warn.log);
        let over = run_warn.summary["contact"]["over_max_force_ticks"]
            .as_u64()
            .unwrap();
        let above = run_warn
            .controller
            .rows
            .iter()
            .filter(|r| r.contact_force > 100.0)
            .count() as u64;
        assert!(over > 0 && over == above, "{over} vs {above}");
        assert!(
            run_warn
                .log
                .contains("above control.contact.max_force = 100 N on")
        );
        let warned = run_warn
            .controller
            .events
            .iter()
            .filter(|(_, kind, _)| kind == "contact")
            .count();
        assert!(warned >= 1 && warned as u64 <= over, "{warned}");
    }

    /// A box around the arm at t = 0 is refused at start (exit status 2), naming the
    /// scenario, the box and an arm body.
    #[test]
    fn a_box_overlapping_the_arm_at_the_start_is_refused_naming_both() {
        let dir = scratch("contact_overlap");
        let cage = paper_with(
            &dir,
            "cage",
            "[mujoco]\ncontact = true\n[[mujoco.box]]\nname = \"cage\"\npos = [0.0, 0.0, 0.0]\nhalf_size = [1.0, 1.0, 1.0]\n",
        );
        let mut plant = Proc::start(
            &bin("rac-mujoco-plant"),
            &[
                "--scenario",
                cage.to_str().unwrap(),
                "--prefix",
                &prefix("contact-overlap"),
                "--duration",
                "1",
            ],
            &dir,
            &[],
        );
        assert_eq!(plant.wait(Duration::from_secs(60)).code(), Some(2));
        let log = plant.log();
        assert!(
            log.contains(&format!(
                "{}: mujoco.box 'cage' overlaps the arm's body '",
                cage.display()
            )) && log.contains("at the initial state (initial.q)"),
            "{log}"
        );
    }
}
