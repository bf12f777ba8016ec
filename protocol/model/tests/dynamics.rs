//! Dynamics checked against physics, with no reference data: H is symmetric positive
//! definite, τ = H·q̈ + C·q̇ + G, G is the gradient of the potential energy, the
//! power balance q̇ᵀ(Ḣ − 2C)q̇ = 0 holds (the plant's ABA inverting RNEA is checked in
//! `plant/tests/aba.rs`).

mod common;
use common::{baxter, mixed3, vector};
use model::Chain;
use nalgebra::SVector;

/// Potential energy −Σ mᵢ gᵀ cᵢ of the chain at q [J].
fn potential<const N: usize>(chain: &Chain<N>, q: &SVector<f64, N>) -> f64 {
    let kin = chain.kinematics(q);
    let dynamics = chain.dynamics(&kin);
    // h = m·c about B's origin, so mᵢ cᵢ = hᵢ.
    -dynamics
        .inertias()
        .iter()
        .map(|i| chain.gravity().dot(&i.h))
        .sum::<f64>()
}

fn check<const N: usize>(chain: &Chain<N>, seed: u64) {
    let mut seed = seed;
    for _ in 0..20 {
        let q = vector::<N>(&mut seed, 1.5);
        let qd = vector::<N>(&mut seed, 1.0);
        let qdd = vector::<N>(&mut seed, 3.0);
        let kin = chain.kinematics(&q);
        let d = chain.dynamics(&kin);
        let h = d.mass_matrix();
        assert!((h - h.transpose()).norm() == 0.0);
        assert!(h.cholesky().is_some(), "H is positive definite");
        let b = d.bias_forces(&qd);
        let tau = d.inverse_dynamics(&qd, &qdd);
        assert!((h * qdd + b.coriolis + b.gravity - tau).norm() < 1e-12 * (1.0 + tau.norm()));
        assert!((d.gravity_torques() - b.gravity).norm() == 0.0);
        // G alone (no rotational inertia brought into B): the same bits.
        assert_eq!(chain.gravity_torques(&kin), d.gravity_torques());

        // G = ∂V/∂q by central differences.
        let eps = 1e-6;
        let grad = SVector::<f64, N>::from_fn(|i, _| {
            let mut e = SVector::<f64, N>::zeros();
            e[i] = eps;
            (potential(chain, &(q + e)) - potential(chain, &(q - e))) / (2.0 * eps)
        });
        assert!(
            (grad - b.gravity).norm() < 1e-7 * (1.0 + b.gravity.norm()),
            "G {} vs ∇V {grad}",
            b.gravity
        );

        // q̇ᵀ Ḣ q̇ = 2 q̇ᵀ C q̇ (Ḣ − 2C skew-symmetric), Ḣ by differences along q̇.
        let hq = |q: SVector<f64, N>| chain.dynamics(&chain.kinematics(&q)).mass_matrix();
        let hdot = (hq(q + qd * eps) - hq(q - qd * eps)) / (2.0 * eps);
        let lhs = (qd.transpose() * hdot * qd)[0];
        let rhs = 2.0 * qd.dot(&b.coriolis);
        assert!(
            (lhs - rhs).abs() < 1e-7 * (1.0 + rhs.abs()),
            "q̇ᵀḢq̇ {lhs} vs 2q̇ᵀCq̇ {rhs}"
        );
    }
}

#[test]
fn baxter_dynamics_obeys_physics() {
    check(&baxter(), 0x853c_49e6_748f_ea9b);
}

#[test]
fn prismatic_and_continuous_dynamics_obeys_physics() {
    check(&mixed3(), 0xda3e_39cb_94b9_5bdb);
}

#[test]
fn without_gravity_nothing_holds_the_arm_up() {
    let chain = baxter().with_gravity(nalgebra::Vector3::zeros());
    let q = SVector::<f64, 7>::from_element(0.3);
    let kin = chain.kinematics(&q);
    assert_eq!(
        chain.dynamics(&kin).gravity_torques(),
        SVector::<f64, 7>::zeros()
    );
}
