//! MuJoCo against the project's model, on the shipped robots: the welded MuJoCo model of
//! the scenario's chain has the chain's joints only, and its mass matrix, bias forces and
//! tip pose agree with `model`'s CRBA, RNEA and FK at random states to round-off. The
//! two are independent: MuJoCo's URDF import and its own recursive algorithms in world
//! coordinates against the project's dual-quaternion screws in the base frame.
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
        "skipped: MuJoCo agreement tests need --features mujoco (tools/setup installs MuJoCo)"
    );
}

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use mujoco_plant::check::{Agreement, compare};
    use mujoco_plant::robot::Robot;
    use scenario::Scenario;
    use scenario::mujoco::MujocoConfig;
    use test_support::repo;

    fn agreement(scenario: &str) -> (Robot, Agreement) {
        let s = Scenario::load(&repo(scenario)).unwrap();
        let config = MujocoConfig::resolve(&s).unwrap();
        let robot = Robot::build(&s, &config).unwrap();
        let chain = s.chain::<7>().unwrap();
        let a = compare(&robot, &chain, 500, 2.0, 7);
        eprintln!("{scenario}: {a:?}");
        (robot, a)
    }

    /// Within 10x of what is observed (2026-12-25, Baxter / Panda): M 1.9e-15 / 2.1e-15
    /// relative to its largest entry, bias 1.0e-15 / 8.6e-16 relative, tip 2.7e-15 /
    /// 9.8e-16 m and 2.1e-15 / 1.0e-15 rad (were 1e-12, 1e-11, 1e-12 m, 1e-10 rad).
    fn assert_tight(a: &Agreement) {
        assert_eq!(a.states, 500);
        assert!(
            a.mass_matrix <= 2e-14 * a.mass_matrix_scale.max(1.0),
            "M: {a:?}"
        );
        assert!(a.bias <= 1e-14 * a.bias_scale.max(1.0), "bias: {a:?}");
        assert!(a.tip_position <= 2e-14, "tip position: {a:?}");
        assert!(a.tip_rotation <= 2e-14, "tip rotation: {a:?}");
        // Not vacuous: the states moved the arm and the dynamics are not tiny.
        assert!(a.mass_matrix_scale > 0.1 && a.bias_scale > 1.0, "{a:?}");
    }

    #[test]
    fn baxter_right_arm_agrees_with_the_model() {
        let (robot, a) = agreement("configs/scenarios/paper.toml");
        assert_tight(&a);
        // Baxter's head pan and the whole left arm (8 joints) are welded.
        assert_eq!(robot.joint_names()[0], "right_s0");
        assert_eq!(robot.welded.len(), 8, "{:?}", robot.welded);
        assert!(robot.welded.iter().any(|j| j == "head_pan"));
        assert!(robot.welded.iter().any(|j| j == "left_w2"));
        assert!(robot.meshes_removed > 0 && robot.arm_geoms > 0);
    }

    #[test]
    fn franka_panda_agrees_with_the_model() {
        let (robot, a) = agreement("configs/scenarios/panda.toml");
        assert_tight(&a);
        // The fingers beyond the tip are welded (and their mimic equality dropped); the
        // hand they are on still counts, as in the model.
        assert_eq!(robot.welded.len(), 2, "{:?}", robot.welded);
        assert_eq!(robot.model.ffi().neq, 0);
    }

    /// The check is sensitive: a 1 % heavier link in MuJoCo shows as a difference far
    /// above the tolerance.
    #[test]
    fn a_changed_mass_is_seen() {
        let s = Scenario::load(&repo("configs/scenarios/paper.toml")).unwrap();
        let config = MujocoConfig::resolve(&s).unwrap();
        let mut robot = Robot::build(&s, &config).unwrap();
        let b = robot.model.body("right_lower_elbow").unwrap().id;
        robot.model.body_mass_mut()[b] *= 1.01;
        let a = compare(&robot, &s.chain::<7>().unwrap(), 50, 2.0, 7);
        assert!(a.mass_matrix > 1e-4 && a.bias > 1e-3, "{a:?}");
    }

    /// `mujoco.mjcf`: the Baxter URDF converted to MJCF by MuJoCo itself (meshes dropped,
    /// every joint kept), loaded instead of the URDF: the off-chain joints are welded in
    /// the MJCF as well, and it agrees with the model to the precision MuJoCo writes
    /// MJCF numbers with (about 7 significant digits: 1e-7 relative, measured).
    #[test]
    fn an_mjcf_is_welded_and_agrees_likewise() {
        use mujoco_rs::prelude::*;
        let dir = test_support::scratch("mujoco_mjcf");
        let mut spec = MjSpec::from_xml(repo("configs/robots/baxter/baxter.urdf")).unwrap();
        spec.compiler_mut().set_fusestatic(false);
        while let Some(g) = spec
            .geom_iter_mut()
            .find(|g| g.type_() == MjtGeomBase::mjGEOM_MESH)
        {
            // SAFETY: live, deleted once, handle dropped.
            unsafe { g.delete() }.unwrap();
        }
        while let Some(m) = spec.mesh_iter_mut().next() {
            // SAFETY: as above.
            unsafe { m.delete() }.unwrap();
        }
        let full = spec.compile().unwrap();
        assert_eq!(full.ffi().nv, 15, "the MJCF keeps all of Baxter's joints");
        let mjcf = dir.join("baxter.xml");
        spec.save_xml(&mjcf).unwrap();
        let text = std::fs::read_to_string(repo("configs/scenarios/paper.toml")).unwrap();
        let urdf = repo("configs/robots/baxter/baxter.urdf");
        let text = text.replace("../robots/baxter/baxter.urdf", urdf.to_str().unwrap());
        let file = dir.join("mjcf.toml");
        std::fs::write(&file, format!("{text}\n[mujoco]\nmjcf = \"baxter.xml\"\n")).unwrap();
        let s = Scenario::load(&file).unwrap();
        let config = MujocoConfig::resolve(&s).unwrap();
        assert_eq!(config.mjcf.as_deref(), Some(mjcf.as_path()));
        let robot = Robot::build(&s, &config).unwrap();
        assert_eq!(robot.file, mjcf);
        assert_eq!(robot.welded.len(), 8);
        let a = compare(&robot, &s.chain::<7>().unwrap(), 500, 2.0, 7);
        eprintln!("MJCF: {a:?}");
        // Observed 1.8e-8 (M) and 8.0e-9 (bias) relative, 4.1e-7 m and 3.8e-7 rad (tip),
        // 2026-12-25 (M and bias were bound by 1e-6).
        assert!(a.mass_matrix <= 1.5e-7 * a.mass_matrix_scale, "M: {a:?}");
        assert!(a.bias <= 5e-8 * a.bias_scale, "bias: {a:?}");
        assert!(
            a.tip_position <= 1e-6 && a.tip_rotation <= 1e-6,
            "tip: {a:?}"
        );
        assert!(a.mass_matrix_scale > 0.1 && a.bias_scale > 1.0, "{a:?}");
    }
}
