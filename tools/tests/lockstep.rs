//! Lockstep against the controller's own step, bit for bit: the real `rac-plant` driven
//! by this test with `Controller::step` (moved here from `plant/tests/process.rs`, so
//! that the plant crate does not depend on the controller crate). Its published states and
//! its record equal the in-process closed loop's (measure, step, advance for T), and a
//! second run is identical.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use core::time::Duration;
use model::ArmState;
use nalgebra::SVector;
use protocol::controller_to_plant::Mode;
use protocol::plant_to_controller::{JointState, StatusFlags};
use record::Row;
use scenario::Scenario;
use std::time::Instant;
use test_support::fake::FakeController;
use test_support::{Proc, bin, prefix, repo, scratch};

const N: usize = 7;

fn paper() -> Scenario {
    Scenario::load(&repo("configs/scenarios/paper.toml")).unwrap()
}

fn measured(s: &JointState) -> ArmState<N> {
    ArmState {
        q: SVector::from_fn(|i, _| s.q[i]),
        qd: SVector::from_fn(|i, _| s.qd[i]),
    }
}

/// One lockstep run of the plant driven by the real controller step: the states it
/// published, and its record.
fn lockstep_run(test: &str, duration: f64) -> (Vec<JointState>, Vec<Row>) {
    let dir = scratch(test);
    let record = dir.join("record.csv");
    let (scenario_file, p, duration_arg) = (
        repo("configs/scenarios/paper.toml"),
        prefix(test),
        duration.to_string(),
    );
    let mut plant = Proc::start(
        &bin("rac-plant"),
        &[
            "--scenario",
            scenario_file.to_str().unwrap(),
            "--prefix",
            &p,
            "--lockstep",
            "--duration",
            &duration_arg,
            "--record",
            record.to_str().unwrap(),
        ],
        &dir,
        &[],
    );
    let mut ctl = FakeController::new(test);
    let d = ctl.description(Duration::from_secs(10));
    let s = paper();
    let chain = s.chain::<N>().unwrap();
    let settings = controller::scenario::settings(&s, &chain).unwrap();
    let mut controller = controller::step::Controller::new(chain, settings);
    let period = s.control_period();
    let ticks = (duration / period).round() as u64 + 1;
    let mut states = Vec::new();
    while (states.len() as u64) < ticks {
        let state = ctl.state();
        if states
            .last()
            .is_some_and(|l: &JointState| l.sequence == state.sequence)
        {
            continue; // a re-send of a state already answered
        }
        let k = states.len() as u64;
        assert_eq!(state.sequence, k + 1);
        assert_eq!(state.plant_instance, d.instance_id);
        let command = controller
            .step(&measured(&state), k as f64 * period)
            .unwrap();
        ctl.send(Mode::Torque, command.tau.as_slice(), state.sequence, true);
        states.push(state);
    }
    let status = plant.wait(Duration::from_secs(30));
    assert!(status.success(), "plant: {status}; log:\n{}", plant.log());
    let (header, rows) = record::read_csv(&record).unwrap();
    assert_eq!(header.joints, s.chain.joint_names);
    (states, rows)
}

/// Checks a lockstep run (published states and record) against the in-process loop of
/// `tools::closed_loop` (measure, step, advance for T), bit for bit.
fn assert_matches_the_closed_loop(states: &[JointState], rows: &[Row]) {
    let s = paper();
    let chain = s.chain::<N>().unwrap();
    let settings = controller::scenario::settings(&s, &chain).unwrap();
    let mut controller = controller::step::Controller::new(chain, settings);
    let mut arm = plant::sim::SimulatedArm::<N>::from_scenario(&s).unwrap();
    let period = s.control_period();
    assert_eq!(rows.len(), states.len(), "one record row per state");
    for (k, (state, row)) in states.iter().zip(rows).enumerate() {
        let t = k as f64 * period;
        let m = arm.measure();
        let command = controller.step(&m, t).unwrap();
        let truth = *arm.truth();
        assert_eq!(measured(state), m, "published state {k}");
        assert_eq!(state.plant_time_ns, k as u64 * 5_000_000);
        assert!(state.status.contains(StatusFlags::LOCKSTEP));
        if k > 0 {
            assert!(!state.status.contains(StatusFlags::SAFE_STATE), "state {k}");
            assert_eq!(state.last_command_sequence, k as u64);
        }
        assert_eq!(row.t, t, "row {k}: t");
        assert_eq!(&row.q[..N], truth.q.as_slice(), "row {k}: q");
        assert_eq!(&row.qd[..N], truth.qd.as_slice(), "row {k}: qd");
        assert_eq!(&row.tau[..N], command.tau.as_slice(), "row {k}: tau");
        arm.advance(&command.tau, period).unwrap();
    }
}

#[test]
fn lockstep_reproduces_the_in_process_closed_loop_bit_for_bit() {
    let duration = 1.0;
    let (first, rows) = lockstep_run("lockstep_a", duration);

    assert_eq!(first.len(), 201);
    assert_matches_the_closed_loop(&first, &rows);

    // Deterministic: a second run gives identical states (timestamps aside).
    let (second, _) = lockstep_run("lockstep_b", duration);
    assert_eq!(second.len(), first.len());
    for (a, b) in first.iter().zip(&second) {
        assert_eq!((a.sequence, a.plant_time_ns), (b.sequence, b.plant_time_ns));
        assert_eq!((a.q, a.qd, a.status), (b.q, b.qd, b.status));
    }
}

/// A measurement: the lockstep rate over the whole paper scenario (20 s, 4001 steps, plant
/// start-up included), with the real controller step in this process; checked bit for bit
/// against the in-process loop as well. `cargo test --release -p tools --test lockstep --
/// --ignored --nocapture lockstep_rate`.
#[test]
#[ignore = "a measurement, not a check"]
fn lockstep_rate_on_the_whole_paper_scenario() {
    let start = Instant::now();
    let duration = paper().duration();
    let (states, rows) = lockstep_run("lockstep_rate", duration);
    let wall = start.elapsed().as_secs_f64();
    assert_matches_the_closed_loop(&states, &rows);
    println!(
        "lockstep: {} steps of {} s of plant time in {wall:.3} s wall: {:.0} steps/s, {:.1}x real time",
        states.len(),
        duration,
        states.len() as f64 / wall,
        duration / wall
    );
}
