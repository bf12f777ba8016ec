//! The documented fast simulator step (`tools::accuracy::FAST`, `docs/performance.md`)
//! keeps the paper scenario's Table 1 figures within 5 % of the reference (RK4 at 1 kHz)
//! under every declared mismatch at once (what `rac sweep` runs), for both laws;
//! deterministic, so this is a behaviour test, not a timing test.

use controller::scenario::{Gain, LawKind};
use plant::scenario::MismatchConfig;
use tools::accuracy::{self, FAST, REFERENCE};
use tools::closed_loop::InProcess;

#[test]
fn the_fast_step_keeps_table_1_within_5_percent_of_the_reference() {
    let mut base = InProcess::load(&test_support::repo("configs/scenarios/paper.toml")).unwrap();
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
    // The paper's gains, and the sweep's best (the highest, where the step's error counts
    // most against the small tracking errors).
    for (law, kp, kv) in [
        (LawKind::Coupled, 190.0, 6.0),
        (LawKind::Decoupled, 270.0, 8.0),
        (LawKind::Coupled, 2154.4347, 88.1083),
    ] {
        let mut s = base.clone();
        s.controller.control.law = law;
        s.controller.control.kp = Gain::Uniform(kp);
        s.controller.control.kv = Gain::Uniform(kv);
        let m = accuracy::measure(&s, &[REFERENCE, FAST], 2.0, 1).unwrap();
        assert!(m.iter().all(|m| m.fault.is_none()));
        eprintln!(
            "{law:?} {kp}/{kv}: worst {:.2} %",
            m[1].worst_deviation_pct()
        );
        eprintln!("{}", accuracy::to_table(&m));
        assert!(
            m[1].worst_deviation_pct() < 5.0,
            "{law:?} {kp}/{kv}: {}",
            accuracy::to_table(&m)
        );
    }
}
