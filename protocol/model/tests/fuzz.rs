//! Fuzzing the URDF loader: mutated robot descriptions never panic or hang, and every
//! chain the loader accepts has finite kinematics and dynamics (the bounds of
//! `model::urdf::bounds` are what make that true). Seeds: the shipped Baxter and Panda
//! URDFs and the corpus in `protocol/model/fuzz/urdf/` (`test_support::fuzz`).

use model::Chain;
use model::urdf::ChainDescription;
use nalgebra::SVector;
use std::path::Path;
use test_support::{fuzz, repo};

/// The (base, tip) pairs of the seeds.
const CHAINS: [(&str, &str); 3] = [
    ("base", "right_hand"),
    ("panda_link0", "panda_link8"),
    ("base", "tip"),
];

/// Kinematics and dynamics at the middle of the limits (0 for unlimited joints), with a
/// velocity: all finite.
fn finite<const N: usize>(d: &ChainDescription) -> bool {
    let Ok(chain) = d.chain::<N>() else {
        return true; // refused is fine
    };
    let chain: Chain<N> = chain;
    let q = SVector::<f64, N>::from_fn(|i, _| {
        let l = &d.joints[i].limits;
        let mid = 0.5 * (l.lower + l.upper);
        if mid.is_finite() { mid } else { 0.0 }
    });
    let qd = SVector::<f64, N>::repeat(1.0);
    let kin = chain.kinematics(&q);
    let dynamics = chain.dynamics(&kin);
    let bias = dynamics.bias_forces(&qd);
    let ok = kin.jacobian().iter().all(|x| x.is_finite())
        && kin.position().iter().all(|x| x.is_finite())
        && dynamics.mass_matrix().iter().all(|x| x.is_finite())
        && bias.coriolis.iter().all(|x| x.is_finite())
        && bias.gravity.iter().all(|x| x.is_finite());
    assert!(
        ok,
        "an accepted chain has non-finite kinematics or dynamics: {d:?}"
    );
    true
}

#[test]
fn the_urdf_loader_survives_mutated_input_and_accepts_only_finite_models() {
    let seeds: Vec<Vec<u8>> = [
        "configs/robots/baxter/baxter.urdf",
        "configs/robots/panda/panda.urdf",
    ]
    .iter()
    .map(|f| std::fs::read(repo(f)).unwrap())
    .collect();
    let file = Path::new("fuzz.urdf");
    fuzz::run("urdf", &repo("protocol/model/fuzz/urdf"), &seeds, |bytes| {
        let Ok(robot) = urdf_rs::read_from_string(&String::from_utf8_lossy(bytes)) else {
            return false;
        };
        let mut accepted = false;
        for (base, tip) in CHAINS {
            if let Ok(d) = ChainDescription::from_robot(&robot, file, base, tip) {
                accepted = true;
                model::with_dof!(d.dof(), finite(&d), otherwise true);
            }
        }
        accepted
    });
}
