//! The plan's behaviour: goals reached in their planned time within the limits, durations,
//! preemption and stops continuous, sequential and blended waypoints, the queue's
//! operations; limits measured from the tip-frame twist, derivatives by differences.
use super::*;
use crate::plan::screw::tests::{fd_twist, pose};

pub(crate) fn limits() -> MotionLimits {
    MotionLimits {
        velocity: Bound::new(0.3, 0.8),
        acceleration: Bound::new(1.0, 2.0),
        jerk: Bound::new(5.0, 10.0),
    }
}

pub(crate) fn goal(p: [f64; 3], axis: [f64; 3], angle: f64) -> Goal {
    Goal {
        pose: pose(p, axis, angle),
        limits: limits(),
        duration: None,
    }
}

pub(crate) fn start() -> Pose {
    pose([0.6, -0.5, 0.2], [0.0, 1.0, 0.0], 3.0)
}

/// Pose distance: position [m] and rotation angle [rad].
pub(crate) fn off(a: &Pose, b: &Pose) -> (f64, f64) {
    let e = udq::log(&(a.conjugate() * b));
    ((udq::position(a) - udq::position(b)).norm(), e.ang.norm())
}

/// The largest ratios of the tip-frame velocity, acceleration and jerk magnitudes to
/// their limits over [t0, t1], [translation, rotation] each; and checks on the way
/// that twist and acceleration are derivatives of the pose and of the twist. Samples
/// from 1e-4 s after t0 (a plan is defined from its last change on; differences look
/// 1e-5 s back).
pub(crate) fn ratios(plan: &Plan, (t0, t1): (f64, f64), l: &MotionLimits) -> [[f64; 2]; 3] {
    let body = |t: f64| {
        let r = plan.sample(t);
        (
            udq::adjoint_inv(&r.pose, &r.twist),
            udq::adjoint_inv(&r.pose, &r.accel),
        )
    };
    let ratio = |m: &Motion, b: &Bound| [m.lin.norm() / b.translation, m.ang.norm() / b.rotation];
    let mut out = [[0.0f64; 2]; 3];
    let mut t = t0 + 1e-4;
    let h = 1e-6;
    while t <= t1 {
        let (v, a) = body(t);
        let jerk = (body(t + h).1 - body(t - h).1) * (0.5 / h);
        for (o, r) in out.iter_mut().zip([
            ratio(&v, &l.velocity),
            ratio(&a, &l.acceleration),
            ratio(&jerk, &l.jerk),
        ]) {
            o[0] = o[0].max(r[0]);
            o[1] = o[1].max(r[1]);
        }
        let r = plan.sample(t);
        let fd = fd_twist(|t| plan.sample(t).pose, t, 1e-5);
        assert!(
            (fd.to_vector() - r.twist.to_vector()).norm() < 1e-8,
            "twist at {t}: {fd:?} {:?}",
            r.twist
        );
        let fd_acc = (plan.sample(t + 1e-5).twist - plan.sample(t - 1e-5).twist) * 5e4;
        // A jerk step within ±h puts the difference off by up to |j|·h/4 (2.5e-5 here).
        assert!(
            (fd_acc.to_vector() - r.accel.to_vector()).norm() < 3e-5,
            "accel at {t}: {fd_acc:?} {:?}",
            r.accel
        );
        t += 2.5e-3;
    }
    out
}

fn within(r: &[[f64; 2]; 3]) -> bool {
    // FD jerk across a jerk step lands between the two values; 1e-6 for rounding.
    r.iter().flatten().all(|x| *x <= 1.0 + 1e-6)
}

#[test]
fn a_goal_is_reached_in_the_planned_time_within_the_limits() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 1.0);
    let g = goal([0.4, -0.7, 0.35], [0.3, 1.0, 0.2], 2.2);
    plan.append(1.5, &g, false, &mut profiler).unwrap();
    let end = plan.end_time();
    assert!(end > 1.5);
    let (dp, da) = off(&plan.sample(end).pose, &g.pose);
    assert!(dp < 1e-8 && da < 1e-8, "{dp} {da}");
    assert_eq!(plan.sample(1.4).pose, start());
    assert_eq!(plan.sample(end + 1.0).twist, Motion::ZERO);
    let r = ratios(&plan, (1.5, end + 0.1), &limits());
    assert!(within(&r), "{r:?}");
    // Time-optimal: some limit is reached, at velocity or acceleration level.
    assert!(r.iter().flatten().any(|x| *x > 0.999), "{r:?}");
    assert_eq!(plan.pending(1.6), 1);
    assert_eq!(plan.pending(end), 0);
}

#[test]
fn invalid_goal_values_are_refused_without_planning() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    let g = goal([0.4, -0.7, 0.35], [0.3, 1.0, 0.2], 2.2);
    let mut bad = g;
    bad.limits.jerk.rotation = 0.0;
    assert_eq!(
        plan.append(0.0, &bad, false, &mut profiler)
            .unwrap_err()
            .code(),
        3
    );
    bad = Goal {
        duration: Some(-1.0),
        ..g
    };
    assert_eq!(
        plan.append(0.0, &bad, false, &mut profiler)
            .unwrap_err()
            .code(),
        6
    );
    bad = Goal {
        pose: Pose::new_unchecked(g.pose.into_inner() * f64::NAN),
        ..g
    };
    assert_eq!(
        plan.append(0.0, &bad, false, &mut profiler)
            .unwrap_err()
            .code(),
        1
    );
    assert_eq!(
        plan.append(f64::NAN, &g, false, &mut profiler)
            .unwrap_err()
            .code(),
        1
    );
    assert_eq!(plan, Plan::hold(start(), 0.0));
    // A nanometre away is already there.
    let near = Goal {
        pose: udq::from_position_rotation(
            udq::position(&start()) + nalgebra::Vector3::x() * 1e-10,
            start().rotation(),
        ),
        ..g
    };
    plan.append(0.0, &near, false, &mut profiler).unwrap();
    assert_eq!(plan.pending(0.0), 0);
}

/// `TimeBackwards` (code 13) cannot come through the daemon: its goal desk plans at the
/// later of the next tick and [`Plan::changed`]. Here: every change before the last one's
/// time is refused, naming both times, and leaves the plan as it was.
#[test]
fn a_change_before_the_last_one_is_refused_and_the_plan_is_unchanged() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    let g = goal([0.4, -0.7, 0.35], [0.3, 1.0, 0.2], 2.2);
    plan.append(1.5, &g, false, &mut profiler).unwrap();
    let before = plan;
    assert_eq!(plan.changed(), 1.5);
    let backwards = Refusal::TimeBackwards {
        time: 1.0,
        since: 1.5,
    };
    assert_eq!(plan.append(1.0, &g, false, &mut profiler), Err(backwards));
    assert_eq!(plan.preempt(1.0, &g, &mut profiler), Err(backwards));
    assert_eq!(plan.replace(1.0, &[g], true, &mut profiler), Err(backwards));
    assert_eq!(plan.stop(1.0, &mut profiler), Err(backwards));
    assert_eq!(backwards.code(), 13);
    assert_eq!(plan, before);
    // At the last change's own time it is taken.
    plan.stop(1.5, &mut profiler).unwrap();
}

#[test]
fn a_duration_is_kept() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    let g = Goal {
        duration: Some(6.0),
        ..goal([0.4, -0.7, 0.35], [0.3, 1.0, 0.2], 2.2)
    };
    plan.append(0.0, &g, false, &mut profiler).unwrap();
    assert!((plan.end_time() - 6.0).abs() < 1e-9);
    let short = Goal {
        duration: Some(0.2),
        ..goal([0.6, -0.5, 0.2], [0.0, 1.0, 0.0], 3.0)
    };
    let before = plan;
    let err = plan.append(0.0, &short, false, &mut profiler).unwrap_err();
    assert_eq!(err.code(), 7);
    assert_eq!(plan, before, "a refused goal leaves the plan as it was");
}

#[test]
fn preemption_mid_motion_is_continuous_and_within_the_limits() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    plan.append(
        0.0,
        &goal([0.3, -0.8, 0.4], [0.0, 1.0, 0.3], 2.4),
        false,
        &mut profiler,
    )
    .unwrap();
    let tp = plan.end_time() * 0.4;
    let old = plan;
    let g = goal([0.7, -0.3, 0.1], [1.0, 0.2, 0.0], 2.8);
    plan.preempt(tp, &g, &mut profiler).unwrap();
    // No step at the switch: the new plan at tp is the old one at tp.
    let (a, b) = (old.sample(tp), plan.sample(tp));
    assert!(off(&a.pose, &b.pose).0 < 1e-12 && off(&a.pose, &b.pose).1 < 1e-12);
    assert!((a.twist.to_vector() - b.twist.to_vector()).norm() < 1e-9);
    assert!((a.accel.to_vector() - b.accel.to_vector()).norm() < 1e-7);
    assert!(a.twist.to_vector().norm() > 0.1, "it was moving");
    let r = ratios(&plan, (tp, plan.end_time() + 0.1), &limits());
    assert!(within(&r), "{r:?}");
    let (dp, da) = off(&plan.sample(plan.end_time()).pose, &g.pose);
    assert!(dp < 1e-8 && da < 1e-8, "{dp} {da}");
    // The stop went on along the first screw: its end pose is on the first path.
    let path = ScrewPath::between(&start(), &old.end_pose());
    let stop_end = plan.layers[0]
        .path
        .pose(plan.layers[0].scaling.final_value());
    let s = plan.layers[0].scaling.final_value();
    assert!(s > 0.4 && s < 1.0 + 1e-9, "{s}");
    assert!(off(&(plan.base * stop_end), &path.pose(s)).0 < 1e-12);
}

#[test]
fn a_stop_comes_to_rest_on_the_same_screw_and_holds() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    let g = goal([0.3, -0.8, 0.4], [0.0, 1.0, 0.3], 2.4);
    plan.append(0.0, &g, false, &mut profiler).unwrap();
    plan.append(
        0.0,
        &goal([0.5, -0.5, 0.5], [0.0, 0.0, 1.0], 0.5),
        false,
        &mut profiler,
    )
    .unwrap();
    let ts = plan.end_time() * 0.2;
    let old = plan;
    plan.stop(ts, &mut profiler).unwrap();
    assert_eq!(plan.pending(ts), 1, "the queued segment is dropped");
    let end = plan.end_time();
    assert!(end > ts && end < old.layers[0].scaling.end_time());
    let r = ratios(&plan, (ts, end + 0.1), &limits());
    assert!(within(&r), "{r:?}");
    let rest = plan.sample(end);
    assert_eq!((rest.twist, rest.accel), (Motion::ZERO, Motion::ZERO));
    assert_eq!(plan.sample(end + 5.0).pose, rest.pose);
    let path = ScrewPath::between(&start(), &g.pose);
    let s = plan.layers[0].scaling.final_value();
    assert!(off(&rest.pose, &path.pose(s)).0 < 1e-12);
    // Requests before the last change are refused.
    assert_eq!(plan.stop(ts - 0.1, &mut profiler).unwrap_err().code(), 13);
}

#[test]
fn sequential_waypoints_stop_at_each_and_blended_ones_overlap() {
    let mut profiler = Profiler::new();
    // Pure translations: the blend's half budgets bound every part.
    let r = start().rotation();
    let at = |p: [f64; 3]| Goal {
        pose: udq::from_position_rotation(nalgebra::Vector3::from(p), r),
        limits: limits(),
        duration: None,
    };
    let points = [[0.6, -0.3, 0.2], [0.4, -0.3, 0.3], [0.4, -0.5, 0.4]];
    let mut seq = Plan::hold(start(), 0.0);
    let mut blend = seq;
    for p in points {
        seq.append(0.0, &at(p), false, &mut profiler).unwrap();
        blend.append(0.0, &at(p), true, &mut profiler).unwrap();
    }
    // Sequential: at rest on each waypoint when its segment ends.
    for (i, p) in points.iter().enumerate() {
        let t = seq.layers[i].scaling.end_time();
        let x = seq.sample(t);
        assert!((udq::position(&x.pose) - nalgebra::Vector3::from(*p)).norm() < 1e-8);
        assert!(x.twist.to_vector().norm() < 1e-9);
    }
    let rs = ratios(&seq, (0.0, seq.end_time() + 0.1), &limits());
    assert!(within(&rs), "{rs:?}");
    let rb = ratios(&blend, (0.0, blend.end_time() + 0.1), &limits());
    assert!(within(&rb), "{rb:?}");
    // Blended: the next segment starts at the previous one's deceleration, the tip
    // never stops on the way, and it ends on the last waypoint.
    let times: Vec<SegmentTimes> = blend.segments().collect();
    assert_eq!(times.len(), 3);
    assert_eq!(times[1].start, times[0].deceleration);
    assert!(times[1].start < times[0].end && times[0].start < times[0].deceleration);
    let (t0, t1) = (
        blend.layers[0].scaling.start_time() + 0.3,
        blend.layers[2].scaling.end_time() - 0.3,
    );
    let mut t = t0;
    while t < t1 {
        assert!(
            udq::adjoint_inv(&blend.sample(t).pose, &blend.sample(t).twist)
                .lin
                .norm()
                > 1e-3,
            "{t}"
        );
        t += 0.01;
    }
    let (dp, _) = off(&blend.sample(blend.end_time()).pose, &at(points[2]).pose);
    assert!(dp < 1e-8);
    // Half budgets, and time saved by the overlap is not lost to it.
    assert!(blend.end_time() < 2.0 * seq.end_time());
}

#[test]
fn blending_rotating_segments_keeps_the_rotational_velocity_bound() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    for g in [
        goal([0.45, -0.6, 0.3], [0.0, 1.0, 0.3], 2.4),
        goal([0.35, -0.4, 0.4], [1.0, 0.0, 0.2], 2.9),
        goal([0.5, -0.5, 0.25], [0.2, 1.0, 0.0], 2.6),
    ] {
        plan.append(0.0, &g, true, &mut profiler).unwrap();
    }
    let r = ratios(&plan, (0.0, plan.end_time() + 0.1), &limits());
    assert!(r[0][1] <= 1.0 + 1e-9, "{r:?}");
    // What the split does not bound, measured (0.99 of the limits when written).
    assert!(r.iter().flatten().all(|x| *x <= 1.15), "{r:?}");
    std::println!("blended rotating segments, ratios to the limits [v, a, j] × [lin, ang]: {r:?}");
}

#[test]
fn preempting_during_a_blend_stops_both_segments_continuously() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    for g in [
        goal([0.45, -0.6, 0.3], [0.0, 1.0, 0.3], 2.4),
        goal([0.35, -0.4, 0.4], [1.0, 0.0, 0.2], 2.9),
    ] {
        plan.append(0.0, &g, true, &mut profiler).unwrap();
    }
    let times: Vec<SegmentTimes> = plan.segments().collect();
    let tp = 0.5 * (times[1].start + times[0].end);
    let old = plan;
    let g = goal([0.6, -0.4, 0.2], [0.0, 1.0, 0.0], 2.8);
    plan.preempt(tp, &g, &mut profiler).unwrap();
    let (a, b) = (old.sample(tp), plan.sample(tp));
    assert!(off(&a.pose, &b.pose).0 < 1e-12 && off(&a.pose, &b.pose).1 < 1e-12);
    assert!((a.twist.to_vector() - b.twist.to_vector()).norm() < 1e-9);
    assert!((a.accel.to_vector() - b.accel.to_vector()).norm() < 1e-7);
    let stops: Vec<SegmentTimes> = plan.segments().collect();
    assert_eq!(
        stops.len(),
        3,
        "both blended segments stop, then the new goal"
    );
    assert!(stops[2].start >= stops[0].end.max(stops[1].end));
    let r = ratios(&plan, (tp, plan.end_time() + 0.1), &limits());
    std::println!("stopping a rotating blend, ratios to the limits: {r:?}");
    assert!(r.iter().flatten().all(|x| *x <= 1.15), "{r:?}");
    assert!(off(&plan.sample(plan.end_time()).pose, &g.pose).0 < 1e-8);
}

#[test]
fn a_plan_is_plain_data_of_bounded_size() {
    // Inline in `Trajectory` (and so in the controller's settings).
    let size = core::mem::size_of::<Plan>();
    std::println!("size of a plan: {size} bytes");
    assert!(size <= 16 * 1024, "{size}");
}

#[test]
fn replace_cancel_and_a_full_queue() {
    let mut profiler = Profiler::new();
    let mut plan = Plan::hold(start(), 0.0);
    let mut x = 0.3;
    for _ in 0..CAPACITY {
        x += 0.01;
        plan.append(
            0.0,
            &goal([x, -0.5, 0.2], [0.0, 1.0, 0.0], 3.0),
            false,
            &mut profiler,
        )
        .unwrap();
    }
    let full = plan;
    let err = plan.append(
        0.0,
        &goal([0.1, -0.5, 0.2], [0.0, 1.0, 0.0], 3.0),
        false,
        &mut profiler,
    );
    assert_eq!(
        err,
        Err(Refusal::QueueFull {
            capacity: CAPACITY as u8
        })
    );
    assert_eq!(plan, full);
    // Once the first segments are done, they are folded away and there is room again.
    let t = plan.layers[1].scaling.end_time();
    plan.append(
        t,
        &goal([0.1, -0.5, 0.2], [0.0, 1.0, 0.0], 3.0),
        false,
        &mut profiler,
    )
    .unwrap();
    assert_eq!(plan.pending(t), CAPACITY - 1);
    // Replace: two new goals after a stop; cancel: a stop.
    let tr = t + 0.05;
    let new = [
        goal([0.5, -0.6, 0.3], [0.0, 1.0, 0.0], 2.9),
        goal([0.5, -0.6, 0.4], [0.0, 1.0, 0.0], 2.9),
    ];
    plan.replace(tr, &new, false, &mut profiler).unwrap();
    assert_eq!(
        plan.pending(tr),
        3,
        "the stopping segment and the two new ones"
    );
    assert!(off(&plan.end_pose(), &new[1].pose).0 < 1e-8);
    let tc = tr + 0.05;
    plan.stop(tc, &mut profiler).unwrap();
    assert!(plan.pending(tc) <= 1);
    // The same goal as the end pose adds no segment.
    let here = Goal {
        pose: plan.end_pose(),
        ..new[0]
    };
    let n = plan.pending(tc);
    plan.append(tc, &here, false, &mut profiler).unwrap();
    assert_eq!(plan.pending(tc), n);
}
