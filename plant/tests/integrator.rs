//! The Euler steps, implicit in the joint losses: with Baxter's URDF damping (0.7
//! N·m·s/rad, stiff for the light wrist) a step of the control period, 5 ms, follows a fine
//! RK4 reference over 2 s of the free arm (the symplectic step to 2 % of the largest joint
//! travel, the trapezoidal one, made for held-torque control periods, to 5 %), where the
//! same step taken explicitly diverges within 0.1 s. The linear-acceleration step (an
//! Euler-trapezoid predictor and a corrector, two ABA calls) converges at second order or
//! better on the lossless arm, the Euler steps at first, and one step of it errs by O(h⁴)
//! in position and O(h³) in velocity, the Euler-trapezoid step's by O(h³) and O(h²).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

mod common;

use common::N;
use model::{ArmState, Chain};
use nalgebra::SVector;
use plant::sim::aba::ArticulatedBodies;
use plant::sim::integrator::{Integrator, JointLosses, SimError, Simulator};

const STEP: f64 = 0.005;
const SECONDS: usize = 2;

/// Baxter's right arm, as the paper scenario names it.
fn baxter() -> Chain<N> {
    common::scenario().chain().unwrap()
}

/// The paper's q0 at rest, and a torque that holds it plus 0.5 N·m on every joint: the arm
/// moves off and its damping works throughout.
fn start(chain: &Chain<N>) -> (ArmState<N>, SVector<f64, N>) {
    let q = SVector::from([-0.332, -0.732, -0.536, 1.130, 0.291, 1.068, -1.646]);
    let g = chain.dynamics(&chain.kinematics(&q)).gravity_torques();
    let state = ArmState {
        q,
        qd: SVector::zeros(),
    };
    (state, g.add_scalar(0.5))
}

/// Positions after each 5 ms of `integrator` stepping at most `max_step`.
fn run(integrator: Integrator, max_step: f64) -> Result<Vec<SVector<f64, N>>, SimError> {
    run_with(
        integrator,
        max_step,
        &JointLosses::from_urdf(&baxter()),
        SECONDS * 200,
    )
}

/// The same, with joint `losses`, for `ticks` control periods.
fn run_with(
    integrator: Integrator,
    max_step: f64,
    losses: &JointLosses<N>,
    ticks: usize,
) -> Result<Vec<SVector<f64, N>>, SimError> {
    let chain = baxter();
    let (initial, tau) = start(&chain);
    let mut sim = Simulator::new(&chain, *losses, integrator, max_step, initial);
    (0..ticks)
        .map(|_| {
            sim.advance(&tau, STEP)?;
            Ok(sim.state().q)
        })
        .collect()
}

#[test]
fn a_control_period_step_implicit_in_the_damping_follows_the_reference() {
    let reference = run(Integrator::Rk4, 1e-4).unwrap();
    for (integrator, share) in [
        (Integrator::SemiImplicitEuler, 0.02),
        (Integrator::EulerTrapezoid, 0.05),
        (Integrator::LinearAcceleration, 0.05),
    ] {
        let euler = run(integrator, STEP).unwrap();
        let (mut worst, mut travel) = (0.0_f64, 0.0_f64);
        for (e, r) in euler.iter().zip(&reference) {
            worst = worst.max((e - r).amax());
            travel = travel.max((r - reference[0]).amax());
        }
        eprintln!(
            "{integrator:?}, 2 s: largest joint travel {travel:.3} rad, largest deviation {worst:.2e} rad"
        );
        assert!(travel > 0.5, "the arm hardly moved ({travel} rad)");
        assert!(
            worst < share * travel,
            "{integrator:?}: deviation {worst} rad of {travel} rad travelled"
        );
    }
}

#[test]
fn the_linear_acceleration_step_converges_at_second_order_or_better_the_euler_steps_at_first() {
    // Lossless (the exact model's plant): the error after 0.5 s against a fine RK4, at
    // steps of 1 and 0.5 ms (at 5 ms the free arm's fast motion is not yet in the
    // asymptotic range). Halving the step divides a method's error by about 2^order.
    let losses = JointLosses::none();
    let ticks = 100;
    let end = |integrator, step| run_with(integrator, step, &losses, ticks).unwrap()[ticks - 1];
    let reference = end(Integrator::Rk4, 1e-4);
    let order = |integrator| {
        let error = |step| (end(integrator, step) - reference).amax();
        let (coarse, fine) = (error(1e-3), error(5e-4));
        let order = (coarse / fine).log2();
        eprintln!(
            "{integrator:?}: {coarse:.2e} rad at 1 ms, {fine:.2e} at 0.5 ms: order {order:.2}"
        );
        order
    };
    for integrator in [Integrator::SemiImplicitEuler, Integrator::EulerTrapezoid] {
        let observed = order(integrator);
        assert!(
            (observed - 1.0).abs() < 0.3,
            "{integrator:?}: order {observed}"
        );
    }
    let observed = order(Integrator::LinearAcceleration);
    assert!(observed > 1.8, "linear acceleration: order {observed}");
}

#[test]
fn one_linear_acceleration_step_errs_by_h4_in_position_and_h3_in_velocity() {
    // One step from a moving state, lossless, against a fine RK4 over the same step:
    // halving h divides a step's own error by 2^(order + 1). Newmark's β = 1/6 is what
    // makes the position's O(h⁴); any other β (or the Euler steps' q⁺) leaves O(h³).
    let chain = baxter();
    let (mut initial, tau) = start(&chain);
    initial.qd = SVector::from([0.6, -0.4, 0.5, 0.8, -0.7, 0.5, 0.9]);
    let step = |integrator, max_step, h| {
        let mut sim = Simulator::new(&chain, JointLosses::none(), integrator, max_step, initial);
        sim.advance(&tau, h).unwrap();
        *sim.state()
    };
    let errors = |integrator, h| {
        let (s, r) = (step(integrator, h, h), step(Integrator::Rk4, 1e-5, h));
        ((s.q - r.q).amax(), (s.qd - r.qd).amax())
    };
    let ratios = |integrator| {
        let ((q1, v1), (q2, v2)) = (errors(integrator, 2e-3), errors(integrator, 1e-3));
        eprintln!(
            "{integrator:?}: one step of 2 ms / 1 ms errs by q {q1:.2e} / {q2:.2e} rad, q̇ {v1:.2e} / {v2:.2e} rad/s"
        );
        (q1 / q2, v1 / v2)
    };
    let (q, v) = ratios(Integrator::LinearAcceleration);
    assert!(
        q > 13.0 && v > 6.5,
        "linear acceleration: ratios q {q}, q̇ {v} (expected 16, 8)"
    );
    let (q, v) = ratios(Integrator::EulerTrapezoid);
    assert!(
        q < 10.0 && v < 5.0,
        "Euler-trapezoid: ratios q {q}, q̇ {v} (expected 8, 4)"
    );
}

/// The step at which explicit 5 ms steps, q̇ += h·ABA(q, q̇, τ + τ_loss(q̇)), blow up, if
/// they do within the run: what the implicit step replaces.
fn explicit_divergence(losses: &JointLosses<N>) -> Option<usize> {
    let chain = baxter();
    let (state, tau) = start(&chain);
    let aba = ArticulatedBodies::new(&chain);
    let (mut q, mut qd) = (state.q, state.qd);
    for k in 0..SECONDS * 200 {
        match aba.forward_dynamics(&q, &qd, &(tau + losses.torque(&qd))) {
            Ok(qdd) if qdd.iter().all(|x| x.is_finite() && x.abs() < 1e6) => {
                qd += qdd * STEP;
                q += qd * STEP;
            }
            _ => return Some(k),
        }
    }
    None
}

#[test]
fn the_same_step_taken_explicitly_diverges_by_the_damping() {
    let chain = baxter();
    let damped = explicit_divergence(&JointLosses::from_urdf(&chain));
    let undamped = explicit_divergence(&JointLosses::none());
    eprintln!("explicit 5 ms steps diverge at step {damped:?} (damped), {undamped:?} (undamped)");
    // Damped, within 0.1 s; undamped the free arm's own fast motion breaks a 5 ms step
    // too, but only after about a second of it.
    assert!(damped.is_some_and(|k| k < 20), "damped: {damped:?}");
    assert!(undamped.is_none_or(|k| k > 100), "undamped: {undamped:?}");
}
