//! The documented fast simulator step (`tools::accuracy::FAST`, `docs/performance.md`)
//! keeps Table 1's figures within 5 % of the reference (RK4 at 1 kHz) under every
//! declared mismatch at once (what `rac sweep` runs) at the paper's gains and the sweep's
//! best, and on the exact model at the paper's gains; the one-call Euler step, first
//! order, does not on the exact model. (On the exact model at the sweep's best gains,
//! 2154/88, the fast step is 17 % off: errors of 3e-5 m; `docs/performance.md`.)
//! Deterministic, so these are behaviour tests, not timing tests.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use scenario::Scenario;
use scenario::{Gain, LawKind};
use scenario::{IntegratorKind, MismatchConfig};
use tools::accuracy::{self, Choice, FAST, REFERENCE};

/// Table 1's three runs: the paper's gains for both laws, and the decoupled law's
/// hand-tuned ones.
const PAPER_GAINS: [(LawKind, f64, f64); 3] = [
    (LawKind::Coupled, 190.0, 6.0),
    (LawKind::Decoupled, 190.0, 6.0),
    (LawKind::Decoupled, 270.0, 8.0),
];

/// The sweep's best gains (the highest, where the step's error counts most against the
/// small tracking errors).
const SWEEP_BEST: (LawKind, f64, f64) = (LawKind::Coupled, 2154.4347, 88.1083);

fn paper() -> Scenario {
    Scenario::load(&test_support::repo("configs/scenarios/paper.toml")).unwrap()
}

/// The worst deviation [%] of each of `choices` from the reference on `base`, at each of
/// `gains` (one reference run per gain point).
fn worst_deviations(
    base: &Scenario,
    choices: &[Choice],
    gains: &[(LawKind, f64, f64)],
) -> Vec<Vec<f64>> {
    gains
        .iter()
        .map(|&(law, kp, kv)| {
            let mut s = base.clone();
            s.control.law = law;
            s.control.kp = Gain::Uniform(kp);
            s.control.kv = Gain::Uniform(kv);
            let runs: Vec<Choice> = std::iter::once(REFERENCE)
                .chain(choices.iter().copied())
                .collect();
            let m = accuracy::measure(&s, &runs, 2.0, 1).unwrap();
            assert!(
                m.iter().all(|m| m.fault.is_none()),
                "{}",
                accuracy::to_table(&m)
            );
            eprintln!("{law:?} {kp}/{kv}:\n{}", accuracy::to_table(&m));
            m[1..]
                .iter()
                .map(accuracy::Measured::worst_deviation_pct)
                .collect()
        })
        .collect()
}

#[test]
fn the_fast_step_keeps_table_1_within_5_percent_of_the_reference_under_the_mismatch() {
    let mut base = paper();
    base.plant.mismatch = MismatchConfig {
        joint_losses: true,
        mass_scale: 1.1,
        inertia_scale: 1.1,
        payload_mass: 0.5,
        payload_com: [0.0, 0.0, 0.05],
        noise_q_std: 2e-4,
        noise_qd_std: 5e-3,
        noise_seed: 7,
        delay_ticks: 1,
    };
    let gains = [PAPER_GAINS[0], PAPER_GAINS[2], SWEEP_BEST];
    let worst = worst_deviations(&base, &[FAST], &gains);
    assert!(worst.iter().all(|w| w[0] < 5.0), "{FAST}: {worst:?} %");
}

#[test]
fn the_fast_step_keeps_table_1_within_5_percent_of_the_reference_on_the_exact_model() {
    // The one-call Euler step beside it is not enough here: at the paper's gains the
    // tracking errors are 1e-4 m and 1e-3 rad, and its own error moves them by tens of
    // per cent.
    let euler = Choice {
        integrator: IntegratorKind::EulerTrapezoid,
        physics_rate_hz: 200.0,
    };
    let worst = worst_deviations(&paper(), &[FAST, euler], &PAPER_GAINS);
    assert!(worst.iter().all(|w| w[0] < 5.0), "{FAST}: {worst:?} %");
    assert!(worst[0][1] > 5.0, "{euler} at 190/6: {:?} %", worst[0]);
}
