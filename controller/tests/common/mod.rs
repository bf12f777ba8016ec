//! Robots and states shared by the integration tests.
#![allow(dead_code)]

use controller::model::Chain;
use controller::urdf::ChainDescription;
use nalgebra::SVector;
use std::path::{Path, PathBuf};

pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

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

/// A deterministic pseudo-random vector in [-span, span] (xorshift; no dependency).
pub fn vector<const N: usize>(seed: &mut u64, span: f64) -> SVector<f64, N> {
    SVector::from_fn(|_, _| {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        span * ((*seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
    })
}
