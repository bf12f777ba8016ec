//! The scenario's `[mujoco]` section: its defaults follow `[plant]`, and every bad value is
//! refused with the file, the key and what was expected.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use scenario::Scenario;
use scenario::mujoco::{Integrator, MujocoConfig};
use test_support::{repo, scratch};

/// The paper scenario with `extra` appended, written to a scratch file.
fn scenario(test: &str, extra: &str) -> Result<MujocoConfig, String> {
    let text = std::fs::read_to_string(repo("configs/scenarios/paper.toml")).unwrap();
    let urdf = repo("configs/robots/baxter/baxter.urdf");
    let text = text.replace("../robots/baxter/baxter.urdf", urdf.to_str().unwrap());
    let file = scratch("mujoco_config").join(format!("{test}.toml"));
    std::fs::write(&file, format!("{text}\n{extra}\n")).unwrap();
    let s = Scenario::load(&file).map_err(|e| e.to_string())?;
    MujocoConfig::refuse_mismatch(&s).map_err(|e| e.to_string())?;
    MujocoConfig::resolve(&s).map_err(|e| e.to_string())
}

fn refused(test: &str, extra: &str, expect: &[&str]) {
    let e = scenario(test, extra).expect_err("refused");
    assert!(e.contains(&format!("{test}.toml")), "names the file: {e}");
    for part in expect {
        assert!(e.contains(part), "{e:?} lacks {part:?}");
    }
}

#[test]
fn without_a_section_the_plant_section_sets_the_physics() {
    let c = scenario("defaults", "").unwrap();
    assert_eq!(c.integrator, Integrator::Rk4);
    assert_eq!(c.timestep, 1e-3);
    assert!(!(c.limits || c.contact || c.damping || c.frictionloss || c.armature));
    assert!(c.mjcf.is_none() && c.boxes.is_empty());
    let c = scenario(
        "euler",
        "[mujoco]\nintegrator = \"implicitfast\"\ntimestep = 0.0005\nlimits = true\n[[mujoco.box]]\nname = \"table\"\npos = [0.6, -0.4, -0.3]\nhalf_size = [0.4, 0.4, 0.02]",
    )
    .unwrap();
    assert_eq!(c.integrator, Integrator::Implicitfast);
    assert_eq!(c.timestep, 5e-4);
    assert!(c.limits && !c.contact);
    assert_eq!(c.boxes[0].half_size, [0.4, 0.4, 0.02]);
}

#[test]
fn bad_values_are_refused_with_file_key_and_expectation() {
    refused(
        "unknown_key",
        "[mujoco]\nstops = true",
        &["stops", "unknown field"],
    );
    refused(
        "integrator",
        "[mujoco]\nintegrator = \"verlet\"",
        &["verlet", "rk4"],
    );
    refused(
        "timestep",
        "[mujoco]\ntimestep = 0.0",
        &["mujoco.timestep", "expected"],
    );
    refused(
        "timestep_period",
        "[mujoco]\ntimestep = 0.01",
        &["mujoco.timestep", "control period"],
    );
    refused(
        "mjcf",
        "[mujoco]\nmjcf = \"nowhere.xml\"",
        &["mujoco.mjcf", "nowhere.xml"],
    );
    refused(
        "box_size",
        "[[mujoco.box]]\nname = \"t\"\npos = [0.0, 0.0, 0.0]\nhalf_size = [0.1, -0.1, 0.1]",
        &["mujoco.box[0].half_size", "value 1"],
    );
    refused(
        "box_name",
        "[[mujoco.box]]\nname = \"t\"\npos = [0.0, 0.0, 0.0]\nhalf_size = [0.1, 0.1, 0.1]\n[[mujoco.box]]\nname = \"t\"\npos = [1.0, 0.0, 0.0]\nhalf_size = [0.1, 0.1, 0.1]",
        &["mujoco.box[1].name", "unique"],
    );
    refused(
        "mismatch",
        "[plant.mismatch]\nmass_scale = 1.1",
        &["plant.mismatch", "no declared mismatch"],
    );
}
