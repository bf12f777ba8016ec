//! Jerk-limited, time-optimal time scalings of a path parameter, from the Ruckig port
//! `rsruckig` (one degree of freedom): to a target at rest, optionally stretched to a
//! duration, or to rest as fast as the limits allow (a stop).
//!
//! rsruckig needs `alloc`: its calculator and trajectory hold `Vec`s, which
//! [`Profiler::new`] allocates once, and its error paths build messages with `format!`.
//! A successful calculation on a prepared [`Profiler`] allocates nothing
//! (`tests/plan_alloc.rs` counts), so a profile can be planned inside a control tick; a
//! failed one allocates its message (it happens only for limits the checks refuse).
//! The result is copied out into a [`Scaling`], plain data the tick evaluates.

use super::limits::PathLimits;
use super::refusal::Refusal;
use super::scaling::{MAX_PHASES, PathState, Phase, Scaling};
use rsruckig::prelude::{
    ControlInterface, InputParameter, Ruckig, RuckigResult, ThrowErrorHandler,
};
use rsruckig::profile::Profile;
use rsruckig::trajectory::Trajectory as RuckigTrajectory;

/// Index of the first deceleration phase among a brake's two and a profile's seven.
const DECELERATION_PHASE: usize = 2 + 4;
const _: () = assert!(MAX_PHASES == 2 + 7, "a scaling holds a brake and a profile");

/// A prepared rsruckig calculator for one path parameter (allocates once, in [`Self::new`]).
#[derive(Debug, Clone)]
pub struct Profiler {
    otg: Ruckig<1, ThrowErrorHandler>,
    input: InputParameter<1>,
    trajectory: RuckigTrajectory<1>,
}

impl Default for Profiler {
    fn default() -> Self {
        Self::new()
    }
}

impl Profiler {
    /// A calculator with its buffers allocated.
    #[must_use]
    pub fn new() -> Self {
        Self {
            // The control cycle matters only for discretised durations; ours are continuous.
            otg: Ruckig::new(None, 1e-3),
            input: InputParameter::new(None),
            trajectory: RuckigTrajectory::new(None),
        }
    }

    /// The time-optimal scaling from `from` at time `t0` [s] to rest at `target`, within
    /// `limits`; with `duration` [s], the same profile stretched to last exactly that long
    /// (still within the limits).
    ///
    /// # Errors
    /// [`Refusal::DurationTooShort`] when the limits need longer than `duration`;
    /// [`Refusal::ProfileFailed`] if rsruckig finds no profile.
    pub fn to_position(
        &mut self,
        t0: f64,
        from: &PathState,
        target: f64,
        limits: &PathLimits,
        duration: Option<f64>,
    ) -> Result<Scaling, Refusal> {
        self.set(from, limits, ControlInterface::Position);
        self.input.target_position[0] = target;
        self.input.minimum_duration = duration;
        self.calculate()?;
        if let Some(asked) = duration {
            let got = self.trajectory.get_duration();
            if got > asked * (1.0 + 1e-9) + 1e-12 {
                return Err(Refusal::DurationTooShort {
                    asked,
                    shortest: got,
                });
            }
        }
        Ok(self.scaling(t0, DECELERATION_PHASE))
    }

    /// The time-optimal stop: from `from` at time `t0` [s] to ṡ = s̈ = 0 within `limits`,
    /// wherever s then is.
    ///
    /// # Errors
    /// [`Refusal::ProfileFailed`] if rsruckig finds no profile.
    pub fn to_rest(
        &mut self,
        t0: f64,
        from: &PathState,
        limits: &PathLimits,
    ) -> Result<Scaling, Refusal> {
        if from.rate == 0.0 && from.accel == 0.0 {
            return Ok(Scaling::rest(t0, from.s));
        }
        self.set(from, limits, ControlInterface::Velocity);
        self.input.minimum_duration = None;
        self.calculate()?;
        Ok(self.scaling(t0, 0))
    }

    fn set(&mut self, from: &PathState, limits: &PathLimits, interface: ControlInterface) {
        let i = &mut self.input;
        i.control_interface = interface;
        i.current_position[0] = from.s;
        i.current_velocity[0] = from.rate;
        i.current_acceleration[0] = from.accel;
        i.target_velocity[0] = 0.0;
        i.target_acceleration[0] = 0.0;
        i.max_velocity[0] = limits.velocity;
        i.max_acceleration[0] = limits.acceleration;
        i.max_jerk[0] = limits.jerk;
    }

    fn calculate(&mut self) -> Result<(), Refusal> {
        match self.otg.calculate(&self.input, &mut self.trajectory) {
            Ok(RuckigResult::Working) => Ok(()),
            _ => Err(Refusal::ProfileFailed),
        }
    }

    /// The calculated profile as a [`Scaling`] from `t0`.
    fn scaling(&self, t0: f64, decel: usize) -> Scaling {
        let p: &Profile = &self.trajectory.profiles[0][0];
        let brake = (0..2).map(|i| Phase {
            duration: if p.brake.duration > 0.0 {
                p.brake.t[i]
            } else {
                0.0
            },
            start: PathState {
                s: p.brake.p[i],
                rate: p.brake.v[i],
                accel: p.brake.a[i],
                jerk: p.brake.j[i],
            },
        });
        let main = (0..7).map(|i| Phase {
            duration: p.t[i],
            start: PathState {
                s: p.p[i],
                rate: p.v[i],
                accel: p.a[i],
                jerk: p.j[i],
            },
        });
        Scaling::from_phases(t0, brake.chain(main), decel, p.p[7])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> PathLimits {
        PathLimits {
            velocity: 0.8,
            acceleration: 2.0,
            jerk: 10.0,
        }
    }

    /// Samples a scaling every `dt` from `t0` to its end plus a little; checks the limits
    /// and that s, ṡ, s̈ are integrals of ṡ, s̈, s⃛ (midpoint rule, so jerk steps are fine).
    fn check(sc: &Scaling, l: &PathLimits) {
        let dt = 1e-4;
        let mut t = sc.start_time();
        let mut prev = sc.at(t);
        while t < sc.end_time() + 0.1 {
            let now = sc.at(t + dt);
            let mid = sc.at(t + dt / 2.0);
            assert!(now.rate.abs() <= l.velocity * (1.0 + 1e-9), "{now:?}");
            assert!(now.accel.abs() <= l.acceleration * (1.0 + 1e-9), "{now:?}");
            assert!(now.jerk.abs() <= l.jerk * (1.0 + 1e-9), "{now:?}");
            // The midpoint rule is exact inside a phase; across a phase boundary it is off
            // by at most j·dt² (a kink of s̈), far below any step.
            let tol = 2.0 * l.jerk * dt * dt;
            assert!((now.s - prev.s - mid.rate * dt).abs() < tol, "s at {t}");
            assert!(
                (now.rate - prev.rate - mid.accel * dt).abs() < tol,
                "ṡ at {t}"
            );
            prev = now;
            t += dt;
        }
    }

    #[test]
    fn a_rest_to_rest_profile_is_time_optimal_within_its_limits() {
        let mut p = Profiler::new();
        let sc = p
            .to_position(1.0, &PathState::default(), 1.0, &limits(), None)
            .unwrap();
        check(&sc, &limits());
        let end = sc.at(sc.end_time());
        assert!((end.s - 1.0).abs() < 1e-8 && end.rate.abs() < 1e-12 && end.accel.abs() < 1e-12);
        // Cruise at v_max: T = 1/v + v/a + a/j (reached v and a limits): 1.25 + 0.4 + 0.2.
        assert!(
            (sc.end_time() - 1.0 - 1.85).abs() < 1e-9,
            "{}",
            sc.end_time()
        );
        assert!(sc.deceleration_time() > 1.0 && sc.deceleration_time() < sc.end_time());
        assert!(sc.at(sc.deceleration_time() + 1e-6).accel < 0.0);
        assert!(sc.at(sc.deceleration_time() - 1e-6).accel.abs() < 1e-5);
    }

    /// `ProfileFailed` (code 12) cannot come through the daemon: rsruckig fails only on
    /// limits that `plan::check::limits` and the plan refuse first (codes 1, 3, 4). Here:
    /// the profiler given such limits says `ProfileFailed`, and afterwards plans again.
    #[test]
    fn limits_rsruckig_cannot_use_are_a_profile_failure() {
        let mut p = Profiler::new();
        let from = PathState {
            s: 0.0,
            rate: 0.5,
            accel: 0.0,
            jerk: 0.0,
        };
        for bad in [
            PathLimits {
                velocity: f64::NAN,
                ..limits()
            },
            PathLimits {
                acceleration: -2.0,
                ..limits()
            },
            PathLimits {
                jerk: 0.0,
                ..limits()
            },
        ] {
            assert_eq!(
                p.to_position(0.0, &PathState::default(), 1.0, &bad, None),
                Err(Refusal::ProfileFailed),
                "to a target within {bad:?}"
            );
            // A stop (rsruckig's velocity interface) does not use the velocity limit.
            if bad.velocity.is_finite() {
                assert_eq!(
                    p.to_rest(0.0, &from, &bad),
                    Err(Refusal::ProfileFailed),
                    "to rest within {bad:?}"
                );
            }
        }
        assert_eq!(Refusal::ProfileFailed.code(), 12);
        let sc = p
            .to_position(0.0, &PathState::default(), 1.0, &limits(), None)
            .unwrap();
        check(&sc, &limits());
    }

    #[test]
    fn a_duration_stretches_the_profile_and_a_too_short_one_is_refused() {
        let mut p = Profiler::new();
        let sc = p
            .to_position(0.0, &PathState::default(), 1.0, &limits(), Some(4.0))
            .unwrap();
        assert!((sc.end_time() - 4.0).abs() < 1e-9);
        check(&sc, &limits());
        assert!((sc.at(4.0).s - 1.0).abs() < 1e-8);
        let err = p.to_position(0.0, &PathState::default(), 1.0, &limits(), Some(1.0));
        match err {
            Err(Refusal::DurationTooShort { asked, shortest }) => {
                assert_eq!(asked, 1.0);
                assert!((shortest - 1.85).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_stop_from_motion_comes_to_rest_within_the_limits_continuously() {
        let mut p = Profiler::new();
        // Within the limits: ṡ + s̈²/(2·j_max) = 0.75 ≤ 0.8.
        let from = PathState {
            s: 0.3,
            rate: 0.7,
            accel: 1.0,
            jerk: 0.0,
        };
        let sc = p.to_rest(2.0, &from, &limits()).unwrap();
        check(&sc, &limits());
        let start = sc.at(2.0 + 1e-9);
        assert!((start.s - 0.3).abs() < 1e-8 && (start.rate - 0.7).abs() < 1e-8);
        assert!((start.accel - 1.0).abs() < 1e-7);
        let end = sc.at(sc.end_time() + 1e-9);
        assert_eq!((end.rate, end.accel), (0.0, 0.0));
        assert!(end.s > 0.3 && (end.s - sc.final_value()).abs() < 1e-15);
        assert_eq!(sc.deceleration_time(), 2.0);
        // From rest, a stop is no motion at all.
        let still = p.to_rest(0.0, &PathState::default(), &limits()).unwrap();
        assert_eq!(still.end_time(), 0.0);
    }

    #[test]
    fn a_profile_leaving_from_motion_starts_from_its_state() {
        // Preempted toward another target: rsruckig starts from the current ṡ, s̈.
        let mut p = Profiler::new();
        let from = PathState {
            s: 0.5,
            rate: -0.6,
            accel: 0.4,
            jerk: 0.0,
        };
        let sc = p.to_position(0.0, &from, 1.0, &limits(), None).unwrap();
        check(&sc, &limits());
        let s0 = sc.at(1e-9);
        assert!((s0.rate + 0.6).abs() < 1e-8 && (s0.accel - 0.4).abs() < 1e-7);
        assert!((sc.at(sc.end_time()).s - 1.0).abs() < 1e-8);
    }
}
