//! The control step's contract: a non-finite input or intermediate value is a fault,
//! never a non-finite torque; faults latch until cleared; reflexes fire; torques saturate.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::fault::{Fault, Stage};
use controller::law::{Gains, Law};
use controller::step::{Controller, SafetyLimits, Settings};
use controller::trajectory::Trajectory;
use model::urdf::ChainDescription;
use model::{ArmState, Chain};
use nalgebra::SVector;

/// Baxter's right arm, `base` → `right_hand` (7 revolute joints).
fn baxter() -> Chain<7> {
    ChainDescription::from_file(
        &test_support::repo("configs/robots/baxter/baxter.urdf"),
        "base",
        "right_hand",
    )
    .unwrap()
    .chain()
    .unwrap()
}

fn q0() -> SVector<f64, 7> {
    SVector::from_column_slice(&[-0.33, -0.73, -0.54, 1.13, 0.29, 1.07, -1.65])
}

fn controller(law: Law, limits: SafetyLimits) -> Controller<7> {
    let chain = baxter();
    let hold = chain.forward_kinematics(&q0());
    Controller::new(
        chain,
        Settings {
            law,
            trajectory: Trajectory::Hold(hold),
            damping: 1e-3,
            null_space: None,
            limits,
        },
    )
}

const NO_LIMITS: SafetyLimits = SafetyLimits {
    velocity_scale: None,
    position_margin: None,
};

fn at_rest() -> ArmState<7> {
    ArmState {
        q: q0(),
        qd: SVector::zeros(),
    }
}

#[test]
fn holding_still_commands_gravity_compensation() {
    for law in [
        Law::Coupled(Gains::uniform(190.0, 6.0)),
        Law::Decoupled(Gains::uniform(190.0, 6.0)),
    ] {
        let mut c = controller(law, NO_LIMITS);
        let cmd = c.step(&at_rest(), 0.0).unwrap();
        let g = c
            .chain()
            .dynamics(&c.chain().kinematics(&q0()))
            .gravity_torques();
        assert!(
            (cmd.tau - g).norm() < 1e-9,
            "{}: τ {} vs G {}",
            law.name(),
            cmd.tau,
            g
        );
        assert_eq!(cmd.saturated, 0);
        assert!(cmd.tracking.position_norm() < 1e-12);
    }
}

#[test]
fn non_finite_states_are_faults_that_latch() {
    let mut c = controller(Law::Coupled(Gains::uniform(190.0, 6.0)), NO_LIMITS);
    for (joint, bad) in [(2, f64::INFINITY), (5, f64::NEG_INFINITY)] {
        c.clear_fault();
        let mut s = at_rest();
        s.qd[joint] = bad;
        let fault = Fault::NonFiniteState {
            joint,
            q: s.q[joint],
            qd: bad,
        };
        assert_eq!(c.step(&s, 0.0), Err(fault));
        // Latched: a good state does not clear it ...
        assert_eq!(c.step(&at_rest(), 0.005), Err(fault));
        assert_eq!(c.fault(), Some(fault));
    }
    // A NaN is named too (NaN ≠ NaN, so by its message).
    c.clear_fault();
    let mut s = at_rest();
    s.q[1] = f64::NAN;
    let msg = c.step(&s, 0.0).unwrap_err().to_string();
    assert!(
        msg.starts_with("joint 2: measured position or velocity is not finite (q = NaN"),
        "{msg}"
    );
    // ... only the explicit request does.
    c.clear_fault();
    assert!(c.step(&at_rest(), 0.01).is_ok());
    assert_eq!(
        c.step(&at_rest(), f64::NAN),
        Err(Fault::NonFinite {
            stage: Stage::Reference
        })
    );
}

#[test]
fn non_finite_intermediates_are_faults_not_torques() {
    // NaN gains poison the law; NaN damping poisons the solve.
    let mut c = controller(Law::Coupled(Gains::uniform(f64::NAN, 6.0)), NO_LIMITS);
    assert_eq!(
        c.step(&at_rest(), 0.0),
        Err(Fault::NonFinite { stage: Stage::Law })
    );
    let chain = baxter();
    let hold = chain.forward_kinematics(&q0());
    let settings = Settings {
        law: Law::Decoupled(Gains::uniform(190.0, 6.0)),
        trajectory: Trajectory::Hold(hold),
        damping: f64::NAN,
        null_space: None,
        limits: NO_LIMITS,
    };
    let mut c = Controller::new(chain, settings);
    assert_eq!(
        c.step(&at_rest(), 0.0),
        Err(Fault::NonFinite {
            stage: Stage::Solve
        })
    );
    // Astronomically large but finite velocities overflow to ∞ in C·q̇.
    let mut c = controller(Law::Coupled(Gains::uniform(190.0, 6.0)), NO_LIMITS);
    let s = ArmState {
        q: q0(),
        qd: SVector::from_element(1e200),
    };
    assert!(matches!(c.step(&s, 0.0), Err(Fault::NonFinite { .. })));
}

#[test]
fn joint_limit_reflexes_fire() {
    let limits = SafetyLimits {
        velocity_scale: Some(1.0),
        position_margin: Some(0.0),
    };
    let mut c = controller(Law::Coupled(Gains::uniform(190.0, 6.0)), limits);
    let mut s = at_rest();
    s.qd[4] = 4.5; // right_w0 is limited to 4 rad/s
    assert_eq!(
        c.step(&s, 0.0),
        Err(Fault::JointVelocityLimit {
            joint: 4,
            qd: 4.5,
            limit: 4.0
        })
    );
    c.clear_fault();
    let mut s = at_rest();
    s.q[3] = -0.2; // right_e1 ∈ [-0.05, 2.618]
    let fault = c.step(&s, 0.0).unwrap_err();
    assert_eq!(
        fault,
        Fault::JointPositionLimit {
            joint: 3,
            q: -0.2,
            lower: -0.05,
            upper: 2.618
        }
    );
    assert_eq!(
        fault
            .named(&["right_s0", "right_s1", "right_e0", "right_e1"])
            .to_string(),
        "joint 4 (right_e1): position -0.2 outside [-0.05, 2.618] rad or m (its URDF limits widened by control.limits.position_margin)"
    );
}

#[test]
fn large_errors_saturate_at_the_effort_limits() {
    let mut c = controller(Law::Coupled(Gains::uniform(190.0, 6.0)), NO_LIMITS);
    let mut s = at_rest();
    s.q[1] += 0.4;
    s.q[5] -= 0.5;
    let cmd = c.step(&s, 0.0).unwrap();
    assert_ne!(cmd.saturated, 0);
    for (i, l) in c.chain().limits().iter().enumerate() {
        assert!(cmd.tau[i].abs() <= l.effort);
        assert_eq!(
            cmd.saturated & (1 << i) != 0,
            cmd.tau[i].abs() == l.effort,
            "joint {i}"
        );
    }
}

#[test]
fn a_new_trajectory_takes_effect_at_the_next_step() {
    let mut c = controller(Law::Coupled(Gains::uniform(190.0, 6.0)), NO_LIMITS);
    let held = c.step(&at_rest(), 0.0).unwrap();
    assert!(held.tracking.position_norm() < 1e-12);
    // The pose of another posture: the next step tracks it, its error is the offset.
    let mut q = q0();
    q[1] -= 0.1;
    let goal = c.chain().forward_kinematics(&q);
    *c.trajectory_mut() = Trajectory::Hold(goal);
    let cmd = c.step(&at_rest(), 0.005).unwrap();
    assert_eq!(cmd.reference.pose, goal);
    let offset = (model::udq::position(&goal) - model::udq::position(&held.pose)).norm();
    assert!(offset > 0.01, "the goal moved {offset} m");
    assert!((cmd.tracking.position_norm() - offset).abs() < 1e-12);
    // A latched fault stays latched through a new trajectory.
    let mut bad = at_rest();
    bad.q[0] = f64::NAN;
    assert!(c.step(&bad, 0.01).is_err());
    *c.trajectory_mut() = Trajectory::Hold(held.pose);
    assert!(matches!(
        c.step(&at_rest(), 0.015),
        Err(Fault::NonFiniteState { joint: 0, .. })
    ));
}

#[test]
fn a_posture_task_changes_the_torques_but_hardly_the_tip_acceleration() {
    use controller::torque::NullSpaceTask;
    // Off the rest posture and moving, so that the posture task has work to do.
    let state = ArmState {
        q: q0() + SVector::from_column_slice(&[0.3, -0.2, 0.4, 0.1, -0.3, 0.2, 0.5]),
        qd: SVector::from_column_slice(&[0.2, -0.1, 0.3, 0.1, -0.2, 0.1, 0.2]),
    };
    let law = Law::Coupled(Gains::uniform(190.0, 6.0));
    // Holding the tip where it is: no tip error to saturate a joint.
    let mut settings = *controller(law, NO_LIMITS).settings();
    settings.trajectory = Trajectory::Hold(baxter().forward_kinematics(&state.q));
    let mut plain = Controller::new(baxter(), settings);
    settings.null_space = Some(NullSpaceTask {
        rest: q0(),
        kp: 10.0,
        kd: 5.0,
    });
    let mut posture = Controller::new(baxter(), settings);
    let (a, b) = (
        plain.step(&state, 0.0).unwrap(),
        posture.step(&state, 0.0).unwrap(),
    );
    assert_eq!((a.saturated, b.saturated), (0, 0));
    // q̈ = H⁻¹(τ − C·q̇ − G) of each; their difference hardly moves the tip.
    let chain = baxter();
    let kin = chain.kinematics(&state.q);
    let dynamics = chain.dynamics(&kin);
    let bias = dynamics.bias_forces(&state.qd);
    let h = dynamics.mass_matrix().cholesky().unwrap();
    let qdd = |tau: SVector<f64, 7>| h.solve(&(tau - bias.coriolis - bias.gravity));
    let dqdd = qdd(b.tau) - qdd(a.tau);
    assert!(dqdd.norm() > 0.1, "the posture task did nothing: {dqdd}");
    let tip = kin.jacobian() * dqdd;
    // Up to the projector's leak ε/(σ² + ε): measured 4.5e-4 of |Δq̈| here; through the
    // law's damped inverse (μ = 10ε, the step before 2026-12-25) 4.4e-3, which fails.
    assert!(
        tip.norm() < 1e-3 * dqdd.norm(),
        "J·Δq̈ = {tip} for Δq̈ = {dqdd}"
    );
}
