//! Cost of the planner's parts on Baxter's right arm: planning a goal from rest (one
//! rsruckig profile), a preemption mid-motion (a stop profile and a new one), evaluating a
//! plan (one segment, and two during a blend), a stream follower tick (a six-axis
//! rsruckig profile), and checking a 2-3 s path with differential IK at the adaptive step
//! (`Follow::default()`, about 64 samples) and at 5 ms steps (the control period).
//!
//! `cargo bench -p controller --bench plan`
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::plan::feasible::{Follow, follow};
use controller::plan::stream::{Follower, Setpoint, StreamSettings};
use controller::plan::{Bound, Goal, MotionLimits, Plan, Profiler};
use criterion::{Criterion, criterion_group, criterion_main};
use model::screw::Motion;
use model::udq::{self, Pose};
use model::urdf::ChainDescription;
use nalgebra::{SVector, UnitQuaternion, Vector3};
use std::hint::black_box;

fn limits() -> MotionLimits {
    MotionLimits {
        velocity: Bound::new(0.15, 0.5),
        acceleration: Bound::new(0.5, 1.5),
        jerk: Bound::new(5.0, 15.0),
    }
}

fn q0() -> SVector<f64, 7> {
    SVector::from_column_slice(&[-0.332, -0.732, -0.536, 1.130, 0.291, 1.068, -1.646])
}

fn goal(start: &Pose, shift: [f64; 3], angle: f64) -> Goal {
    Goal {
        pose: udq::from_position_rotation(
            udq::position(start) + Vector3::from(shift),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle) * start.rotation(),
        ),
        limits: limits(),
        duration: None,
    }
}

fn planner(c: &mut Criterion) {
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs/robots/baxter/baxter.urdf");
    let chain = ChainDescription::from_file(&urdf, "base", "right_hand")
        .unwrap()
        .chain::<7>()
        .unwrap();
    let start = chain.forward_kinematics(&q0());
    let (g1, g2) = (
        goal(&start, [0.1, 0.08, 0.05], 0.3),
        goal(&start, [0.05, -0.05, 0.1], -0.25),
    );
    let mut profiler = Profiler::new();
    let hold = Plan::hold(start, 0.0);
    let mut moving = hold;
    moving.append(0.0, &g1, false, &mut profiler).unwrap();
    let mid = 0.5 * moving.end_time();
    let mut blended = hold;
    blended.append(0.0, &g1, true, &mut profiler).unwrap();
    blended.append(0.0, &g2, true, &mut profiler).unwrap();
    // Inside the overlap: the second segment starts at the first one's deceleration.
    let times: Vec<_> = blended.segments().collect();
    let overlap = 0.5 * (times[1].start + times[0].end);

    let mut g = c.benchmark_group("plan_baxter");
    g.bench_function("append_goal_from_rest", |b| {
        b.iter(|| {
            let mut p = hold;
            p.append(0.0, black_box(&g1), false, &mut profiler).unwrap();
            p
        })
    });
    g.bench_function("preempt_mid_motion", |b| {
        b.iter(|| {
            let mut p = moving;
            p.preempt(black_box(mid), &g2, &mut profiler).unwrap();
            p
        })
    });
    g.bench_function("sample_one_segment", |b| {
        b.iter(|| moving.sample(black_box(mid)))
    });
    g.bench_function("sample_blend_two_segments", |b| {
        b.iter(|| blended.sample(black_box(overlap)))
    });
    let settings = StreamSettings {
        limits: limits(),
        horizon: 0.01,
        timeout: 0.25,
    };
    let mut follower = Follower::new(start, 0.0, settings);
    let mut t = 0.0_f64;
    g.bench_function("stream_follower_tick", |b| {
        b.iter(|| {
            t += 0.005;
            let swing = Motion::new(Vector3::z() * 0.2, Vector3::x() * 0.05) * t.sin();
            let s = Setpoint {
                pose: start * udq::exp(&swing),
                twist: None,
                accel: None,
                stamp: Some(t),
            };
            follower.update(t, Some(black_box(&s))).unwrap()
        })
    });
    g.sample_size(20);
    g.bench_function("feasibility_follow_goal", |b| {
        b.iter(|| follow(&chain, &q0(), black_box(&moving), 0.0, &Follow::default()).unwrap())
    });
    // The same check at the control period (the step before 2026-12-25): the ratio of the
    // two is what the adaptive step saves.
    let fine = Follow {
        samples: 0,
        ..Follow::default()
    };
    g.bench_function("feasibility_follow_goal_5ms_step", |b| {
        b.iter(|| follow(&chain, &q0(), black_box(&moving), 0.0, &fine).unwrap())
    });
    g.finish();
}

criterion_group!(benches, planner);
criterion_main!(benches);
