//! The executor on its own: goals applied at ticks of a 200 Hz clock, what it reports, and
//! a reference that stays continuous through every switch (plan → plan, screw → plan,
//! plan → stream → plan).

use super::*;
use crate::plan::Plan;
use crate::trajectory::{Reference, ScrewMotion, Trajectory};
use model::udq::Pose;
use nalgebra::UnitQuaternion;
use protocol::client_to_controller::Frame;

const T: f64 = 0.005;

fn lim() -> MotionLimits {
    MotionLimits {
        velocity: Bound::new(0.2, 0.6),
        acceleration: Bound::new(1.0, 2.0),
        jerk: Bound::new(10.0, 20.0),
    }
}

fn settings() -> GoalSettings {
    GoalSettings {
        stop_limits: lim(),
        stream_timeout: 0.25,
        stream_horizon: 2.0 * T,
        tolerance: None,
    }
}

fn start_pose() -> Pose {
    udq::from_position_rotation(
        Vector3::new(0.6, -0.4, 0.3),
        UnitQuaternion::from_euler_angles(3.1, 0.0, 0.2),
    )
}

/// A resolved request of `kind` for goal `id` of client 7, with the test's limits.
fn request(kind: GoalKind, id: u64, poses: &[Pose]) -> GoalRequest {
    let mut r = GoalRequest::zeroed();
    r.client_instance = 7;
    r.goal_id = id;
    r.kind = kind.into();
    r.frame = Frame::Base.into();
    r.pose_count = poses.len() as u32;
    let l = lim();
    r.max_velocity = [l.velocity.translation, l.velocity.rotation];
    r.max_acceleration = [l.acceleration.translation, l.acceleration.rotation];
    r.max_jerk = [l.jerk.translation, l.jerk.rotation];
    for (dst, p) in r.poses.iter_mut().zip(poses) {
        *dst = wire_pose(p);
    }
    r
}

fn shifted(x: &Pose, by: [f64; 3], turn: f64) -> Pose {
    udq::from_position_rotation(
        udq::position(x) + Vector3::from(by),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn) * x.rotation(),
    )
}

/// A run of the executor on a 200 Hz clock: the trajectory, what was reported, and the
/// largest per-tick change of the reference's pose, twist and acceleration.
struct Run {
    ex: Executor,
    traj: Trajectory,
    k: u64,
    order: u64,
    reports: Vec<Report>,
    last: Option<Reference>,
    /// Largest |Δtwist| and |Δaccel| per tick (B, 6-vector norms).
    jumps: [f64; 2],
}

impl Run {
    fn new(traj: Trajectory) -> Self {
        Self {
            ex: Executor::new(settings(), false),
            traj,
            k: 0,
            order: 0,
            reports: Vec::new(),
            last: None,
            jumps: [0.0; 2],
        }
    }

    fn t(&self) -> f64 {
        self.k as f64 * T
    }

    /// One tick with `ops` applied before it.
    fn tick(&mut self, ops: &[GoalRequest]) -> Reference {
        let t = self.t();
        let mut out = |r: Report| self.reports.push(r);
        for request in ops {
            self.order += 1;
            let op = Op {
                order: self.order,
                request: *request,
            };
            self.ex.apply(&mut self.traj, t, &op, &mut out);
        }
        self.ex.advance(&mut self.traj, t, &mut out);
        let r = self.traj.sample(t);
        if let Some(p) = self.last {
            let dv = (r.twist - p.twist).to_vector().norm();
            let da = (r.accel - p.accel).to_vector().norm();
            self.jumps[0] = self.jumps[0].max(dv);
            self.jumps[1] = self.jumps[1].max(da);
        }
        self.last = Some(r);
        self.k += 1;
        r
    }

    fn run_for(&mut self, seconds: f64) -> Reference {
        let mut r = self.tick(&[]);
        for _ in 1..(seconds / T).round() as usize {
            r = self.tick(&[]);
        }
        r
    }

    /// What was reported about goal `id`, in order, as short names.
    fn story(&self, id: u64) -> Vec<&'static str> {
        self.reports
            .iter()
            .filter(|r| r.key.goal == id)
            .map(|r| match r.what {
                What::Started { .. } => "started",
                What::Reached => "reached",
                What::Preempted => "preempted",
                What::Canceled => "canceled",
                What::Aborted(_) => "aborted",
                What::SetpointRefused(_) => "refused",
            })
            .collect()
    }
}

fn distance(a: &Pose, b: &Pose) -> (f64, f64) {
    let e = udq::log(&(a.conjugate() * b));
    ((udq::position(a) - udq::position(b)).norm(), e.ang.norm())
}

/// Per tick the twist may change by at most a·T and the acceleration by j·T (with the
/// limits' larger parts, as a 6-vector about B's origin at this workspace's lever arm: a
/// factor 3 of room).
fn assert_continuous(run: &Run) {
    let l = lim();
    let (dv, da) = (3.0 * l.acceleration.rotation * T, 3.0 * l.jerk.rotation * T);
    assert!(
        run.jumps[0] < dv && run.jumps[1] < da,
        "reference steps: {:?} against {dv}, {da}",
        run.jumps
    );
}

#[test]
fn a_goal_from_a_hold_is_reached_and_reported() {
    let x0 = start_pose();
    let mut run = Run::new(Trajectory::Hold(x0));
    run.run_for(0.1);
    let goal = shifted(&x0, [0.1, -0.05, 0.05], 0.3);
    run.tick(&[request(GoalKind::MoveTo, 1, &[goal])]);
    let Some(Report {
        what: What::Started { end, segments, .. },
        ..
    }) = run.reports.first().copied()
    else {
        panic!("{:?}", run.reports)
    };
    assert_eq!(segments, 1);
    assert!(end > 0.5 && end < 5.0, "{end}");
    let r = run.run_for(end - run.t() + 0.1);
    assert_eq!(run.story(1), ["started", "reached"]);
    let (dp, dr) = distance(&r.pose, &goal);
    assert!(dp < 1e-9 && dr < 1e-9, "{dp} {dr}");
    assert_eq!(r.twist.to_vector().norm(), 0.0);
    assert_continuous(&run);
}

/// With a goal tolerance, a goal whose motion ends with the tip (as last observed)
/// further from it is aborted, naming the error; within it, reached; a stop's end is
/// judged the same way; without an observation (or a tolerance) every end is reached.
#[test]
fn the_goal_tolerance_decides_reached_or_aborted() {
    let x0 = start_pose();
    let tolerance = [0.005, 0.05];
    let mut run = Run::new(Trajectory::Hold(x0));
    run.ex = Executor::new(
        GoalSettings {
            tolerance: Some(tolerance),
            ..settings()
        },
        false,
    );
    run.run_for(0.05);
    // Never observed: reached.
    run.tick(&[request(
        GoalKind::MoveTo,
        1,
        &[shifted(&x0, [0.05, 0.0, 0.0], 0.0)],
    )]);
    run.run_for(3.0);
    assert_eq!(run.story(1), ["started", "reached"]);
    // The tip 4 mm and 40 mrad off as the motion ends: within, reached.
    run.tick(&[request(
        GoalKind::MoveTo,
        2,
        &[shifted(&x0, [0.0, 0.05, 0.0], 0.0)],
    )]);
    run.ex.observe(0.004, 0.04);
    run.run_for(3.0);
    assert_eq!(run.story(2), ["started", "reached"]);
    // 45 mm off (held back): aborted with that error; the reference still ends at rest
    // on the goal (the arm holds its pose).
    let goal = shifted(&x0, [0.05, 0.05, 0.0], 0.2);
    run.tick(&[request(GoalKind::MoveTo, 3, &[goal])]);
    run.ex.observe(0.045, 0.01);
    let r = run.run_for(3.0);
    assert_eq!(run.story(3), ["started", "aborted"]);
    let last = run.reports.iter().rev().find(|r| r.key.goal == 3).unwrap();
    assert_eq!(
        last.what,
        What::Aborted(Why::GoalTolerance {
            error: [0.045, 0.01],
            tolerance
        })
    );
    let (dp, dr) = distance(&r.pose, &goal);
    assert!(dp < 1e-9 && dr < 1e-9 && r.twist.to_vector().norm() == 0.0);
    // Only the orientation off, and a NaN: both outside.
    for (id, error) in [(4, [0.0, 0.06]), (5, [f64::NAN, 0.0])] {
        run.tick(&[request(
            GoalKind::MoveTo,
            id,
            &[shifted(&x0, [0.0, 0.0, 0.01 * id as f64], 0.0)],
        )]);
        run.ex.observe(error[0], error[1]);
        run.run_for(3.0);
        assert_eq!(run.story(id), ["started", "aborted"], "{error:?}");
    }
    // A stop mid-motion, its end 10 mm off: aborted too.
    run.ex.observe(0.0, 0.0);
    run.tick(&[request(
        GoalKind::MoveTo,
        6,
        &[shifted(&x0, [0.2, 0.0, 0.0], 0.0)],
    )]);
    run.run_for(0.5);
    run.tick(&[request(GoalKind::Stop, 7, &[])]);
    run.ex.observe(0.01, 0.0);
    run.run_for(3.0);
    assert_eq!(run.story(6), ["started", "canceled"]);
    assert_eq!(run.story(7), ["started", "aborted"]);
}

#[test]
fn a_goal_mid_motion_preempts_without_a_step() {
    let x0 = start_pose();
    let mut run = Run::new(Trajectory::Planned(Plan::hold(x0, 0.0)));
    run.tick(&[request(
        GoalKind::MoveTo,
        1,
        &[shifted(&x0, [0.2, 0.0, 0.0], 0.0)],
    )]);
    let moving = run.run_for(0.6);
    assert!(moving.twist.to_vector().norm() > 0.05, "moving");
    let second = shifted(&x0, [0.0, 0.1, 0.1], -0.2);
    run.tick(&[request(GoalKind::MoveTo, 2, &[second])]);
    let r = run.run_for(6.0);
    assert_eq!(run.story(1), ["started", "preempted"]);
    assert_eq!(run.story(2), ["started", "reached"]);
    assert!(distance(&r.pose, &second).0 < 1e-9);
    assert_continuous(&run);
}

#[test]
fn the_scenario_screw_motion_is_handed_over_moving() {
    let x0 = start_pose();
    let screw = ScrewMotion::new(
        Vector3::new(0.6, -0.0, 0.3),
        Vector3::z(),
        0.0,
        x0,
        (0.0, 1.0),
        4.0,
    )
    .unwrap();
    let mut run = Run::new(Trajectory::Screw(screw));
    run.run_for(1.5);
    // The cubic's own acceleration jumps at its start: measure from here on.
    run.jumps = [0.0; 2];
    let t = run.t();
    let before = screw.sample(t);
    let goal = shifted(&x0, [0.0, 0.0, 0.1], 0.0);
    let at = run.tick(&[request(GoalKind::MoveTo, 1, &[goal])]);
    // The plan continues the screw motion exactly at the switch.
    assert!(distance(&at.pose, &before.pose).0 < 1e-12);
    assert!((at.twist - before.twist).to_vector().norm() < 1e-12);
    assert!((at.accel - before.accel).to_vector().norm() < 1e-12);
    let r = run.run_for(8.0);
    assert_eq!(run.story(1), ["started", "reached"]);
    assert!(distance(&r.pose, &goal).0 < 1e-9);
    assert_continuous(&run);
}

#[test]
fn appended_waypoints_start_when_the_queue_before_them_ends() {
    let x0 = start_pose();
    let mut run = Run::new(Trajectory::Hold(x0));
    let a = shifted(&x0, [0.1, 0.0, 0.0], 0.0);
    let b = shifted(&x0, [0.1, 0.1, 0.0], 0.0);
    let c = shifted(&x0, [0.0, 0.1, 0.0], 0.2);
    run.tick(&[request(GoalKind::Waypoints, 1, &[a, b])]);
    let mut append = request(GoalKind::Waypoints, 2, &[c]);
    append.flags = RequestFlags::APPEND;
    run.tick(&[append]);
    let first_end = match run.reports[0].what {
        What::Started {
            end,
            segments,
            ends,
            ..
        } => {
            assert_eq!(segments, 2);
            assert_eq!(ends[1], end);
            end
        }
        other => panic!("{other:?}"),
    };
    assert_eq!(run.story(2), Vec::<&str>::new(), "queued, not started");
    let r = run.run_for(15.0);
    assert_eq!(run.story(1), ["started", "reached"]);
    assert_eq!(run.story(2), ["started", "reached"]);
    let started_2 = run
        .reports
        .iter()
        .find(|r| r.key.goal == 2)
        .map(|r| r.t)
        .unwrap();
    assert!(
        (started_2 - first_end).abs() <= T,
        "{started_2} {first_end}"
    );
    assert!(distance(&r.pose, &c).0 < 1e-9);
    assert_continuous(&run);
}

#[test]
fn a_stream_takes_over_a_moving_plan_and_a_stop_hands_back() {
    let x0 = start_pose();
    let mut run = Run::new(Trajectory::Hold(x0));
    run.tick(&[request(
        GoalKind::MoveTo,
        1,
        &[shifted(&x0, [0.2, 0.0, 0.0], 0.0)],
    )]);
    run.run_for(0.5);
    // Setpoints along y at 10 cm/s, one per tick, with their twist: the filter turns the
    // plan's 0.2 m/s along x around within its limits (about 1 s), then follows.
    let mut last = x0;
    for k in 0..300 {
        let y = shifted(&x0, [0.05, 0.0005 * f64::from(k), 0.0], 0.0);
        let mut sp = request(GoalKind::Stream, 2, &[y]);
        sp.flags = RequestFlags::HAS_TWIST;
        sp.twist = [0.0, 0.0, 0.0, 0.0, 0.1, 0.0];
        sp.timestamp_ns = (run.t() * 1e9) as u64;
        run.tick(&[sp]);
        last = y;
    }
    assert!(run.ex.streaming());
    assert_eq!(run.story(1), ["started", "preempted"]);
    assert_eq!(run.story(2), ["started"]);
    let r = run.traj.sample(run.t());
    let off = distance(&r.pose, &last).0;
    assert!(off < 2e-3, "following the stream: {off} m off");
    // A stop: the stream's filter comes to rest, then a plan holds it.
    run.tick(&[request(GoalKind::Stop, 3, &[])]);
    run.run_for(1.0);
    assert!(!run.ex.streaming());
    assert!(matches!(run.traj, Trajectory::Planned(_)));
    assert_eq!(run.story(2), ["started", "canceled"]);
    assert_eq!(run.story(3), ["started", "reached"]);
    assert_continuous(&run);
}

#[test]
fn a_stream_that_stops_holds_and_times_out() {
    let x0 = start_pose();
    let mut run = Run::new(Trajectory::Hold(x0));
    let y = shifted(&x0, [0.0, 0.0, 0.01], 0.0);
    run.tick(&[request(GoalKind::Stream, 5, &[y])]);
    run.run_for(0.2);
    assert_eq!(run.story(5), ["started"], "within the timeout");
    run.run_for(0.1);
    assert_eq!(run.story(5), ["started", "aborted"]);
    let Some(Report {
        what: What::Aborted(Why::StreamTimeout { since, timeout }),
        ..
    }) = run.reports.last().copied()
    else {
        panic!("{:?}", run.reports)
    };
    assert!(since > timeout && since < timeout + 2.0 * T, "{since}");
    // At rest at the setpoint (a jerk-limited move of 1 cm takes (32·d/j)^⅓ = 0.38 s).
    let held = run.run_for(0.5);
    let off = distance(&held.pose, &y).0;
    assert!(off < 1e-9 && held.twist.to_vector().norm() < 1e-12, "{off}");
    assert_continuous(&run);
}

#[test]
fn a_move_while_streaming_waits_for_the_stream_to_rest() {
    let x0 = start_pose();
    let mut run = Run::new(Trajectory::Hold(x0));
    for k in 0..40 {
        let y = shifted(&x0, [0.002 * f64::from(k), 0.0, 0.0], 0.0);
        run.tick(&[request(GoalKind::Stream, 1, &[y])]);
    }
    let goal = shifted(&x0, [0.0, 0.1, 0.0], 0.0);
    run.tick(&[request(GoalKind::MoveTo, 2, &[goal])]);
    assert!(run.ex.streaming(), "still coming to rest");
    let r = run.run_for(5.0);
    assert_eq!(run.story(1), ["started", "preempted"]);
    assert_eq!(run.story(2), ["started", "reached"]);
    assert!(distance(&r.pose, &goal).0 < 1e-9);
    assert_continuous(&run);
}

#[test]
fn cancels_stops_and_aborts() {
    let x0 = start_pose();
    let mut run = Run::new(Trajectory::Hold(x0));
    let mut cancel = request(GoalKind::Cancel, 9, &[]);
    cancel.target_goal = 1;
    run.tick(&[cancel]);
    assert!(matches!(
        run.reports[0].what,
        What::Aborted(Why::UnknownGoal(GoalKey { client: 7, goal: 1 }))
    ));
    run.tick(&[request(
        GoalKind::MoveTo,
        1,
        &[shifted(&x0, [0.2, 0.0, 0.0], 0.0)],
    )]);
    run.run_for(0.5);
    cancel.goal_id = 10;
    run.tick(&[cancel]);
    let r = run.run_for(3.0);
    assert_eq!(run.story(1), ["started", "canceled"]);
    assert_eq!(run.story(10), ["started", "reached"]);
    assert_eq!(r.twist.to_vector().norm(), 0.0);
    assert_continuous(&run);
    run.tick(&[request(
        GoalKind::MoveTo,
        11,
        &[shifted(&x0, [0.0, 0.2, 0.0], 0.0)],
    )]);
    let mut out = Vec::new();
    run.ex
        .abort_all(run.t(), Why::Stopped, &mut |r| out.push(r));
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].what, What::Aborted(Why::Stopped));
    assert_eq!(run.ex.live(), 0);
}

#[test]
fn an_idle_start_holds_the_first_tip_pose_and_bad_ops_abort() {
    let mut ex = Executor::new(settings(), true);
    let mut traj = Trajectory::Hold(Pose::identity());
    let tip = start_pose();
    ex.start(&mut traj, 0.0, &tip);
    assert!(ex.take_changed() && !ex.take_changed());
    assert_eq!(traj.sample(1.0).pose, tip);
    let mut bad = request(GoalKind::MoveTo, 1, &[tip]);
    bad.poses[0].orientation = [0.0, 2.0, 0.0, 0.0];
    let mut out = Vec::new();
    ex.apply(
        &mut traj,
        0.0,
        &Op {
            order: 1,
            request: bad,
        },
        &mut |r| out.push(r),
    );
    assert!(matches!(
        out[0].what,
        What::Aborted(Why::Refusal(Refusal::NotUnitQuaternion { .. }))
    ));
    assert_eq!(traj.sample(1.0).pose, tip, "unchanged");
}
