//! What a control tick calls of the planner allocates nothing: evaluating a plan (alone and
//! through `Controller::step` with `Trajectory::Planned`), planning at the tick (a goal
//! appended, a stop, a preemption, a flood of 50 preemptions per tick as 10 kHz of goals
//! would be), and stepping the streamed-setpoint follower. A counting allocator watches;
//! the profiler and follower are made before counting (their one allocation), and their
//! first calculations are counted too.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::law::{Gains, Law};
use controller::plan::stream::{Follower, Setpoint, StreamSettings};
use controller::plan::{Bound, Goal, MotionLimits, Plan, Profiler};
use controller::step::{Controller, SafetyLimits, Settings};
use controller::trajectory::Trajectory;
use model::udq::{self, Pose};
use model::urdf::ChainDescription;
use model::{ArmState, Chain};
use nalgebra::{SVector, UnitQuaternion, Vector3};

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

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

fn limits() -> MotionLimits {
    MotionLimits {
        velocity: Bound::new(0.2, 0.6),
        acceleration: Bound::new(1.0, 2.0),
        jerk: Bound::new(10.0, 20.0),
    }
}

/// Goals around `start`: a few cm and a few tenths of a radian away.
fn goals(start: &Pose) -> Vec<Goal> {
    (0..8)
        .map(|i| {
            let k = i as f64;
            Goal {
                pose: udq::from_position_rotation(
                    udq::position(start)
                        + Vector3::new(
                            0.05 * (k * 1.3).sin(),
                            0.04 * (k * 0.7).cos(),
                            0.03 * (k * 2.1).sin(),
                        ),
                    UnitQuaternion::from_euler_angles(
                        0.2 * (k * 0.9).sin(),
                        0.1 * k.cos(),
                        0.3 * (k * 1.7).sin(),
                    ) * start.rotation(),
                ),
                limits: limits(),
                duration: (i % 3 == 0).then_some(3.0),
            }
        })
        .collect()
}

#[test]
fn planning_and_evaluating_at_the_tick_allocate_nothing() {
    let chain = baxter();
    let start = chain.forward_kinematics(&q0());
    let goals = goals(&start);
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start, 0.0);
    let mut sink = 0.0;
    let (result, n) = test_support::alloc::count(|| -> Result<(), controller::plan::Refusal> {
        // Waypoints, sequential and blended, then 2000 ticks of evaluation.
        for (i, g) in goals.iter().enumerate() {
            plan.append(0.0, g, i >= 4, &mut profiler)?;
        }
        for k in 0..2000 {
            sink += plan.sample(k as f64 * 0.005).twist.lin.x;
        }
        // A preemption every 50 ticks, a stop, and a flood: 50 goals within one tick.
        let mut t = 1.0;
        for round in 0..40 {
            plan.preempt(t, &goals[round % goals.len()], &mut profiler)?;
            for k in 0..50 {
                sink += plan.sample(t + k as f64 * 0.005).pose.as_ref().real.w;
            }
            t += 0.25;
            if round % 10 == 9 {
                plan.stop(t, &mut profiler)?;
            }
        }
        for (i, g) in goals.iter().cycle().take(50).enumerate() {
            plan.preempt(t + i as f64 * 1e-4, g, &mut profiler)?;
        }
        Ok(())
    });
    result.unwrap();
    std::hint::black_box(sink);
    assert_eq!(n, 0, "allocations planning and evaluating");
}

#[test]
fn a_controller_following_a_plan_allocates_nothing() {
    let chain = baxter();
    let start = chain.forward_kinematics(&q0());
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start, 0.0);
    for g in goals(&start).iter().take(3) {
        plan.append(0.0, g, false, &mut profiler).unwrap();
    }
    let mut controller = Controller::new(
        chain,
        Settings {
            law: Law::Coupled(Gains::uniform(190.0, 6.0)),
            trajectory: Trajectory::Planned(plan),
            damping: 1e-3,
            null_space: None,
            limits: SafetyLimits {
                velocity_scale: None,
                position_margin: None,
            },
        },
    );
    let state = ArmState {
        q: q0(),
        qd: SVector::zeros(),
    };
    let mut sink = 0.0;
    let (faults, n) = test_support::alloc::count(|| {
        (0..4000)
            .filter(|k| match controller.step(&state, *k as f64 * 0.005) {
                Ok(c) => {
                    sink += c.tau[0];
                    false
                }
                Err(_) => true,
            })
            .count()
    });
    std::hint::black_box(sink);
    assert_eq!(faults, 0);
    assert_eq!(n, 0, "allocations in 4000 steps on a plan");
}

#[test]
fn following_a_stream_allocates_nothing() {
    let start = baxter().forward_kinematics(&q0());
    let settings = StreamSettings {
        limits: limits(),
        horizon: 0.01,
        timeout: 0.25,
    };
    let mut follower = Follower::new(start, 0.0, settings);
    let mut sink = 0.0;
    let (result, n) = test_support::alloc::count(|| -> Result<(), controller::plan::Refusal> {
        for k in 1..4000 {
            let t = k as f64 * 0.005;
            // A pose swinging about the start along a fixed screw; its twist estimated.
            let swing =
                model::screw::Motion::new(Vector3::z() * 0.2, Vector3::x() * 0.05) * t.sin();
            let setpoint = Setpoint {
                pose: start * udq::exp(&swing),
                twist: None,
                accel: None,
                stamp: Some(t),
            };
            // Every other tick, as a sender at half the rate; the rest of the ticks without.
            let r = follower.update(t, (k % 2 == 0 && k < 3000).then_some(&setpoint))?;
            sink += r.twist.ang.z;
        }
        Ok(())
    });
    result.unwrap();
    std::hint::black_box(sink);
    assert_eq!(n, 0, "allocations in 4000 follower steps");
}
