//! Cost of one full control step (model evaluation + law + damped least squares + torque)
//! for both laws on Baxter, and the in-process simulation speed of the paper scenario.
//!
//! `cargo bench -p tools --bench control`
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::law::{Gains, Law};
use controller::step::Controller;
use criterion::{Criterion, criterion_group, criterion_main};
use model::ArmState;
use scenario::Scenario;
use std::hint::black_box;

fn scenario() -> Scenario {
    Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/scenarios/paper.toml"),
    )
    .unwrap()
}

fn control_step(c: &mut Criterion) {
    let s = scenario();
    let chain = s.chain::<7>().unwrap();
    let base = controller::scenario::settings(&s, &chain).unwrap();
    let state = s.initial_state::<7>();
    let mut g = c.benchmark_group("control_step_baxter");
    for law in [
        Law::Coupled(Gains::uniform(190.0, 6.0)),
        Law::Decoupled(Gains::uniform(190.0, 6.0)),
    ] {
        let mut controller =
            Controller::new(chain.clone(), controller::step::Settings { law, ..base });
        let mut t = 0.0;
        g.bench_function(law.name(), |b| {
            b.iter(|| {
                t += 0.005;
                let js = ArmState {
                    q: state.q,
                    qd: state.qd,
                };
                controller.step(black_box(&js), black_box(t)).unwrap()
            })
        });
    }
    g.finish();
}

fn simulation(c: &mut Criterion) {
    let s = scenario();
    let mut g = c.benchmark_group("in_process_simulation");
    g.sample_size(10);
    // 20 simulated seconds per iteration: the time per iteration divided by 20 is the
    // wall time per simulated second.
    g.bench_function("paper scenario, 20 s, RK4 1 kHz", |b| {
        b.iter(|| tools::closed_loop::run(black_box(&s)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, control_step, simulation);
criterion_main!(benches);
