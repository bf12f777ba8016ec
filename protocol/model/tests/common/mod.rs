//! Robots and states shared by the integration tests.
#![allow(
    clippy::unwrap_used,
    dead_code,
    reason = "each test binary uses a part; an unwrap is a test's assertion"
)]

use model::Chain;
use model::urdf::ChainDescription;
use nalgebra::SVector;

pub use test_support::repo;

/// Baxter's right arm, `base` → `right_hand` (7 revolute joints).
pub fn baxter() -> Chain<7> {
    ChainDescription::from_file(
        &repo("configs/robots/baxter/baxter.urdf"),
        "base",
        "right_hand",
    )
    .unwrap()
    .chain()
    .unwrap()
}

/// A three-joint test arm: prismatic, continuous, revolute, with attached bodies.
pub fn mixed3() -> Chain<3> {
    ChainDescription::from_file(
        &repo("tools/tests/fixtures/urdf/mixed3.urdf"),
        "base",
        "forearm",
    )
    .unwrap()
    .chain()
    .unwrap()
}

/// A deterministic pseudo-random vector in [-span, span].
pub fn vector<const N: usize>(seed: &mut u64, span: f64) -> SVector<f64, N> {
    SVector::from(test_support::uniform::<N>(seed, span))
}
