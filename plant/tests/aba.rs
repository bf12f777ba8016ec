//! The plant's articulated-body algorithm against the model's Newton-Euler (both in the base
//! frame, different recursions): ABA(q, q̇, RNEA(q, q̇, q̈)) = q̈ on Baxter and on a prismatic/continuous arm, with
//! armature against (H + diag(armature))·q̈ + C·q̇ + G = τ, and forward dynamics allocates
//! nothing.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use model::Chain;
use model::urdf::ChainDescription;
use nalgebra::SVector;
use plant::sim::aba::ArticulatedBodies;
use test_support::{repo, uniform};

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

fn chain<const N: usize>(urdf: &str, tip: &str) -> Chain<N> {
    ChainDescription::from_file(&repo(urdf), "base", tip)
        .unwrap()
        .chain()
        .unwrap()
}

fn inverts_rnea<const N: usize>(chain: &Chain<N>, mut seed: u64) {
    let aba = ArticulatedBodies::new(chain);
    for _ in 0..20 {
        let q = SVector::from(uniform::<N>(&mut seed, 1.5));
        let qd = SVector::from(uniform::<N>(&mut seed, 1.0));
        let qdd = SVector::from(uniform::<N>(&mut seed, 3.0));
        let tau = chain
            .dynamics(&chain.kinematics(&q))
            .inverse_dynamics(&qd, &qdd);
        let back = aba.forward_dynamics(&q, &qd, &tau).unwrap();
        assert!(
            (back - qdd).norm() < 1e-9 * (1.0 + qdd.norm()),
            "ABA(RNEA(q̈)) {back} vs q̈ {qdd}"
        );
    }
}

#[test]
fn aba_inverts_rnea_on_baxter_and_on_a_prismatic_continuous_arm() {
    inverts_rnea(
        &chain::<7>("configs/robots/baxter/baxter.urdf", "right_hand"),
        0x853c_49e6_748f_ea9b,
    );
    inverts_rnea(
        &chain::<3>("tools/tests/fixtures/urdf/mixed3.urdf", "forearm"),
        0xda3e_39cb_94b9_5bdb,
    );
}

/// ABA with armature against the base-frame CRBA and Newton-Euler: the residual of
/// (H + diag(a))·q̈ + C·q̇ + G − τ, armature from 0 to 10× the chain's diagonal of H.
fn solves_with_armature<const N: usize>(chain: &Chain<N>, mut seed: u64) {
    let aba = ArticulatedBodies::new(chain);
    for _ in 0..20 {
        let q = SVector::from(uniform::<N>(&mut seed, 1.5));
        let qd = SVector::from(uniform::<N>(&mut seed, 1.0));
        let tau = SVector::from(uniform::<N>(&mut seed, 20.0));
        let kin = chain.kinematics(&q);
        let dynamics = chain.dynamics(&kin);
        let h = dynamics.mass_matrix();
        let armature = SVector::<f64, N>::from_fn(|i, _| {
            let x: f64 = uniform::<1>(&mut seed, 1.0)[0];
            5.0 * (x + 1.0) * h[(i, i)]
        });
        let qdd = aba
            .forward_dynamics_with_armature(&q, &qd, &tau, &armature)
            .unwrap();
        let bias = dynamics.bias_forces(&qd);
        let residual =
            (h + nalgebra::SMatrix::from_diagonal(&armature)) * qdd + bias.coriolis + bias.gravity
                - tau;
        assert!(
            residual.norm() < 1e-9 * (1.0 + tau.norm()),
            "residual {residual} at armature {armature}"
        );
        // Armature only slows: the plain solve differs.
        let plain = aba.forward_dynamics(&q, &qd, &tau).unwrap();
        assert!(
            (plain - qdd).norm() > 1e-6 * plain.norm(),
            "armature changed nothing"
        );
    }
}

#[test]
fn aba_with_armature_solves_h_plus_the_armature() {
    solves_with_armature(
        &chain::<7>("configs/robots/baxter/baxter.urdf", "right_hand"),
        0x2545_f491_4f6c_dd1d,
    );
    solves_with_armature(
        &chain::<3>("tools/tests/fixtures/urdf/mixed3.urdf", "forearm"),
        0x9e37_79b9_7f4a_7c15,
    );
}

#[test]
fn forward_dynamics_allocates_nothing() {
    let chain = chain::<7>("configs/robots/baxter/baxter.urdf", "right_hand");
    let aba = ArticulatedBodies::new(&chain);
    let mut seed = 7;
    let states: Vec<_> = (0..64)
        .map(|_| {
            (
                SVector::<f64, 7>::from(uniform(&mut seed, 1.5)),
                SVector::<f64, 7>::from(uniform(&mut seed, 1.0)),
                SVector::<f64, 7>::from(uniform(&mut seed, 5.0)),
            )
        })
        .collect();
    let (sink, n) = test_support::alloc::count(|| {
        let mut sink = 0.0;
        for k in 0..10_000 {
            let (q, qd, tau) = &states[k % states.len()];
            sink += aba.forward_dynamics(q, qd, tau).unwrap()[0];
        }
        sink
    });
    std::hint::black_box(sink);
    assert_eq!(n, 0, "allocations in 10 000 ABA calls");
}
