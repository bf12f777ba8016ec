//! Goals given at run time, in closed loop: the paper's Baxter scenario (in-process
//! simulator, RK4 at 1 kHz, control at 200 Hz) holds its start pose, then follows planned
//! screw motions through `Trajectory::Planned`: two goals one after the other, a third
//! sent mid-motion that preempts the second, and a fourth stopped halfway. Each goal is
//! checked first with the planner's differential IK from the arm's joint state; each is
//! reached within 1 mm and 0.01 rad 0.5 s after its planned end; the reference never
//! steps (per tick its pose, tip-frame twist and acceleration change by at most what the
//! limits allow) and stays within the limits; with both laws.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::law::{Gains, Law};
use controller::plan::feasible::{Follow, follow};
use controller::plan::{Bound, Goal, MotionLimits, Plan, Profiler};
use controller::step::{Controller, Settings};
use controller::trajectory::{Reference, Trajectory};
use model::udq::{self, Pose};
use model::{Chain, screw::Motion};
use nalgebra::{UnitQuaternion, Vector3};
use plant::sim::SimulatedArm;
use scenario::Scenario;

fn limits() -> MotionLimits {
    MotionLimits {
        velocity: Bound::new(0.15, 0.5),
        acceleration: Bound::new(0.5, 1.5),
        jerk: Bound::new(5.0, 15.0),
    }
}

/// The in-process loop with a plan that changes at run time.
struct Run {
    chain: Chain<7>,
    settings: Settings<7>,
    controller: Controller<7>,
    arm: SimulatedArm<7>,
    /// The tip's pose at the start; goals are given relative to it.
    start: Pose,
    plan: Plan,
    profiler: Profiler,
    period: f64,
    t: f64,
    last: Option<Reference>,
    /// Largest per-tick change of the reference over the limits' bound for one tick:
    /// [pose, twist, acceleration], each the worse of translation and rotation.
    steps: [f64; 3],
    /// Largest tip-frame twist and acceleration over the limits, [v, a].
    peaks: [f64; 2],
}

impl Run {
    fn new(law: Law) -> Self {
        let s = Scenario::load(&test_support::repo("configs/scenarios/paper.toml")).unwrap();
        let chain = s.chain::<7>().unwrap();
        let arm = SimulatedArm::<7>::from_scenario(&s).unwrap();
        let start = chain.forward_kinematics(&arm.truth().q);
        let plan = Plan::hold(start, 0.0);
        let settings = Settings {
            law,
            trajectory: Trajectory::Planned(plan),
            ..controller::scenario::settings(&s, &chain).unwrap()
        };
        Self {
            controller: Controller::new(chain.clone(), settings),
            chain,
            settings,
            arm,
            start,
            plan,
            profiler: Profiler::new(),
            period: s.control_period(),
            t: 0.0,
            last: None,
            steps: [0.0; 3],
            peaks: [0.0; 2],
        }
    }

    /// The plan changed: the controller follows the new one from this tick on (the daemon
    /// will swap the trajectory in place; a new controller is the same here, unfaulted).
    fn follow(&mut self) {
        self.controller = Controller::new(
            self.chain.clone(),
            Settings {
                trajectory: Trajectory::Planned(self.plan),
                ..self.settings
            },
        );
    }

    /// A goal relative to the start pose: a shift [m] and a turn about a base axis [rad],
    /// checked by following it in joint space from the arm's state, then queued or
    /// preempting.
    fn goal(&mut self, shift: [f64; 3], axis: Vector3<f64>, angle: f64, preempt: bool) -> Goal {
        let start = self.start;
        let goal = Goal {
            pose: udq::from_position_rotation(
                udq::position(&start) + Vector3::from(shift),
                UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
                    * start.rotation(),
            ),
            limits: limits(),
            duration: None,
        };
        let mut next = self.plan;
        if preempt {
            next.preempt(self.t, &goal, &mut self.profiler).unwrap();
        } else {
            next.append(self.t, &goal, false, &mut self.profiler)
                .unwrap();
        }
        let q = self.arm.truth().q;
        let checked = follow(&self.chain, &q, &next, self.t, &Follow::default());
        assert!(checked.is_ok(), "{checked:?}");
        self.plan = next;
        self.follow();
        goal
    }

    fn tick(&mut self) {
        let measured = self.arm.measure();
        let command = self.controller.step(&measured, self.t).unwrap();
        let r = command.reference;
        let l = limits();
        let body = |m: &Motion| udq::adjoint_inv(&r.pose, m);
        let (v, a) = (body(&r.twist), body(&r.accel));
        let ratio =
            |m: &Motion, b: &Bound| (m.lin.norm() / b.translation).max(m.ang.norm() / b.rotation);
        self.peaks[0] = self.peaks[0].max(ratio(&v, &l.velocity));
        self.peaks[1] = self.peaks[1].max(ratio(&a, &l.acceleration));
        if let Some(p) = self.last {
            let dt = self.period;
            let e = udq::log(&(p.pose.conjugate() * r.pose));
            let pb = |m: &Motion| udq::adjoint_inv(&p.pose, m);
            let dv = v - pb(&p.twist);
            let da = a - pb(&p.accel);
            let steps = [
                ratio(
                    &e,
                    &Bound::new(l.velocity.translation * dt, l.velocity.rotation * dt),
                ),
                ratio(
                    &dv,
                    &Bound::new(
                        l.acceleration.translation * dt,
                        l.acceleration.rotation * dt,
                    ),
                ),
                ratio(
                    &da,
                    &Bound::new(l.jerk.translation * dt, l.jerk.rotation * dt),
                ),
            ];
            for (s, x) in self.steps.iter_mut().zip(steps) {
                *s = s.max(x);
            }
        }
        self.last = Some(r);
        self.arm.advance(&command.tau, self.period).unwrap();
        self.t += self.period;
    }

    fn until(&mut self, t: f64) {
        while self.t < t - 1e-9 {
            self.tick();
        }
    }

    /// The true tip's distance to `pose`: [m], [rad].
    fn off(&self, pose: &Pose) -> (f64, f64) {
        let tip = self.chain.forward_kinematics(&self.arm.truth().q);
        let e = udq::log(&(tip.conjugate() * pose));
        (
            (udq::position(&tip) - udq::position(pose)).norm(),
            e.ang.norm(),
        )
    }

    fn assert_reached(&self, goal: &Pose, what: &str) {
        let (p, o) = self.off(goal);
        println!("{what}: {p:.2e} m, {o:.2e} rad off at t = {:.3} s", self.t);
        assert!(
            p < 1e-3 && o < 0.01,
            "{what}: {p} m, {o} rad off at t = {} s",
            self.t
        );
    }
}

#[test]
fn goals_at_run_time_are_reached_preempted_and_stopped_in_closed_loop() {
    for law in [
        Law::Coupled(Gains::uniform(190.0, 6.0)),
        Law::Decoupled(Gains::uniform(190.0, 6.0)),
    ] {
        let mut run = Run::new(law);
        run.until(0.5);
        run.assert_reached(&run.start, "holding the start");

        let g1 = run.goal([0.10, 0.08, 0.05], Vector3::z(), 0.3, false);
        let end = run.plan.end_time();
        run.until(end + 0.5);
        run.assert_reached(&g1.pose, "goal 1");

        let g2 = run.goal([-0.05, 0.15, -0.05], Vector3::x(), 0.2, false);
        let (t2, end2) = (run.t, run.plan.end_time());
        run.until(t2 + 0.5 * (end2 - t2));
        let moving = run.last.unwrap().twist.to_vector().norm();
        assert!(moving > 0.05, "mid-motion: {moving}");
        let g3 = run.goal([0.05, -0.05, 0.10], Vector3::y(), -0.25, true);
        let end3 = run.plan.end_time();
        run.until(end3 + 0.5);
        run.assert_reached(&g3.pose, "goal 3, preempting goal 2");
        assert!(run.off(&g2.pose).0 > 0.05, "goal 2 was not finished");

        let g4 = run.goal([0.0, 0.0, 0.0], Vector3::z(), 0.0, false);
        let (t4, end4) = (run.t, run.plan.end_time());
        run.until(t4 + 0.4 * (end4 - t4));
        run.plan.stop(run.t, &mut Profiler::new()).unwrap();
        run.follow();
        let stopped = run.plan.end_pose();
        run.until(run.plan.end_time() + 0.5);
        run.assert_reached(&stopped, "the stop's end pose");
        assert!(run.off(&g4.pose).0 > 0.02, "stopped short of goal 4");
        assert_eq!(run.last.unwrap().twist, Motion::ZERO);

        println!(
            "{law:?}: per-tick change over its bound [pose, twist, accel] {:?}, peaks over the limits [v, a] {:?}",
            run.steps, run.peaks
        );
        // No step anywhere, the switches included; within the limits throughout.
        assert!(
            run.steps.iter().all(|s| *s <= 1.0 + 1e-6),
            "{law:?}: {:?}",
            run.steps
        );
        assert!(
            run.peaks.iter().all(|p| *p <= 1.0 + 1e-9),
            "{law:?}: {:?}",
            run.peaks
        );
        assert!(
            run.peaks[0] > 0.99,
            "time-optimal: some velocity limit reached"
        );
    }
}
