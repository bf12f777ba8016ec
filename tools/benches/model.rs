//! ns per call of the model on Baxter's right arm: FK, J, J̇q̇, H, C·q̇ + G, RNEA, ABA
//! and the whole per-tick evaluation the torque law (eq 2) needs.
//!
//! `cargo bench -p tools --bench model`; compare with pinocchio's C++ on the same
//! machine in the same hour (`docs/performance.md` says how it was built and run).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::hint::black_box;

type State = (SVector<f64, 7>, SVector<f64, 7>, SVector<f64, 7>);

/// 64 pre-drawn states, cycled, as pinocchio's benchmark does.
fn states() -> Vec<State> {
    let mut seed = 12345u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..64)
        .map(|_| {
            (
                SVector::from_fn(|_, _| 1.5 * next()),
                SVector::from_fn(|_, _| next()),
                SVector::from_fn(|_, _| 2.0 * next()),
            )
        })
        .collect()
}

fn model(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let desc = model::urdf::ChainDescription::from_file(
        &root.join("configs/robots/baxter/baxter.urdf"),
        "base",
        "right_hand",
    )
    .unwrap();
    let chain = desc.chain::<7>().unwrap();
    let aba = plant::sim::aba::ArticulatedBodies::new(&chain);
    let states = states();
    let mut k = 0usize;
    let mut next = || {
        k = (k + 1) & 63;
        &states[k]
    };

    let mut g = c.benchmark_group("baxter_right_arm");
    g.bench_function("fk", |b| {
        b.iter(|| chain.forward_kinematics(black_box(&next().0)))
    });
    g.bench_function("jacobian (fk + screws)", |b| {
        b.iter(|| chain.kinematics(black_box(&next().0)).jacobian())
    });
    g.bench_function("jdot_qd (given kinematics)", |b| {
        let kin = chain.kinematics(&states[0].0);
        b.iter(|| kin.jdot_qd(black_box(&next().1)))
    });
    g.bench_function("mass_matrix (fk + crba)", |b| {
        b.iter(|| {
            let kin = chain.kinematics(black_box(&next().0));
            chain.dynamics(&kin).mass_matrix()
        })
    });
    g.bench_function("coriolis + gravity (fk + rnea)", |b| {
        b.iter(|| {
            let s = next();
            let kin = chain.kinematics(black_box(&s.0));
            chain.dynamics(&kin).bias_forces(black_box(&s.1))
        })
    });
    g.bench_function("rnea (fk + rnea)", |b| {
        b.iter(|| {
            let s = next();
            let kin = chain.kinematics(black_box(&s.0));
            chain
                .dynamics(&kin)
                .inverse_dynamics(black_box(&s.1), black_box(&s.2))
        })
    });
    g.bench_function("aba", |b| {
        b.iter(|| {
            let s = next();
            aba.forward_dynamics(black_box(&s.0), black_box(&s.1), black_box(&s.2))
        })
    });
    g.bench_function("per-tick model (fk, J, Jdot qd, H, C qd, G)", |b| {
        b.iter(|| {
            let s = next();
            chain.terms(black_box(&s.0), black_box(&s.1))
        })
    });
    g.finish();
}

criterion_group!(benches, model);
criterion_main!(benches);
