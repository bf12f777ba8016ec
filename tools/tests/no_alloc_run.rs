//! Zero allocations over all control steps of a full 20 s paper run: a counting global
//! allocator watches the whole loop (sensor, control step, logging into a preallocated
//! log, plant integration), and the figures-only loop every `rac sweep` run uses.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::metrics::TrackingStats;
use controller::step::Controller;
use plant::sim::SimulatedArm;
use scenario::Scenario;
use tools::closed_loop::{self, RunLog};

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

/// The paper scenario with noise and delay (the sensor's noise path too), its controller,
/// arm, control period and ticks.
fn paper() -> (Scenario, Controller<7>, SimulatedArm<7>, f64, usize) {
    let mut s = Scenario::load(&test_support::repo("configs/scenarios/paper.toml")).unwrap();
    s.plant.mismatch.noise_q_std = 1e-4;
    s.plant.mismatch.delay_ticks = 1;
    s.plant.mismatch.joint_losses = true;
    let chain = s.chain::<7>().unwrap();
    let settings = controller::scenario::settings(&s, &chain).unwrap();
    let controller = Controller::new(chain, settings);
    let arm = SimulatedArm::<7>::from_scenario(&s).unwrap();
    let period = s.control_period();
    let ticks = (s.duration() / period).round() as usize + 1;
    (s, controller, arm, period, ticks)
}

#[test]
fn a_full_paper_run_allocates_nothing_in_the_loop() {
    let (s, mut controller, mut arm, period, ticks) = paper();
    let mut log = RunLog {
        joints: s.chain.joint_names.clone(),
        limits: controller.chain().limits().to_vec(),
        period,
        rows: Vec::with_capacity(ticks),
        fault: None,
    };
    let (result, during) = test_support::alloc::count(|| {
        closed_loop::closed_loop(&mut controller, &mut arm, period, ticks, &mut log)
    });
    result.unwrap();
    assert_eq!(log.rows.len(), 4001);
    assert!(log.fault.is_none());
    assert_eq!(
        during,
        0,
        "allocations during {} control steps",
        log.rows.len()
    );
}

#[test]
fn the_figures_only_loop_of_a_sweep_run_allocates_nothing() {
    let (_, mut controller, mut arm, period, ticks) = paper();
    let limits = controller.chain().limits().to_vec();
    let mut stats = TrackingStats::new(2.0, 20.0);
    let (result, during) = test_support::alloc::count(|| {
        closed_loop::drive(&mut controller, &mut arm, period, ticks, |row| {
            stats.add(&closed_loop::tick_figures(row, 7, Some(&limits)));
        })
    });
    assert_eq!(result.unwrap(), None, "no fault");
    assert_eq!(stats.summary().ticks, 4001);
    assert_eq!(during, 0, "allocations during {ticks} control steps");
}
