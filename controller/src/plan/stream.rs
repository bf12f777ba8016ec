//! Streamed setpoints (teleoperation): the reference follows setpoints arriving at up to
//! the control rate, through a jerk-limited correction in screw coordinates, and holds
//! when they stop.
//!
//! The reference is the newest setpoint y, predicted to the tick (its twist constant plus
//! its acceleration times the time since it arrived), composed with a correction:
//! x_r = y(t) ⊗ exp(c/2), with c ∈ ℝ⁶ (rotation; translation) in y's frame. Each tick the
//! correction's state (c, ċ, c̈) is read off the reference of the tick before against the
//! target at that time, and rsruckig brings each of its six coordinates to rest at zero,
//! time-optimally (no synchronisation) within per-axis limits of 1/√3 of the translational
//! and rotational [`MotionLimits`] (so the correction's magnitudes stay within the limits);
//! the filter steps one tick along that. So a jump between setpoints (a new one where the
//! prediction did not go) is smoothed with a continuous twist and acceleration, and once
//! the correction is zero the reference is the predicted stream: a stream that carries its
//! twist is followed with no lag beyond the setpoints' own delay. A stream of poses alone
//! gets its twist from the last two setpoints' poses, over the difference of their
//! senders' stamps when both carry one (else of their arrival times, which jitter). The correction's
//! twist is first-order consistent with c (ċ ± ½·c ×ₘ ċ); the reference's twist and
//! acceleration then come exactly from [`super::compose`].
//!
//! The limits: a setpoint whose own tip-frame twist or acceleration exceeds them is
//! refused ([`Refusal::LimitAboveMaximum`]); the reference's magnitudes are at most the
//! setpoint's plus the correction's, each within the limits (so within twice the limits
//! while a jump is being smoothed; the tests measure it).
//!
//! A setpoint is predicted at most `horizon` past its arrival, or 1.5 times the interval
//! between the arrivals of the last two setpoints if that is longer (at most half the
//! timeout), so a stream slower than the control rate is predicted across its gaps; after
//! that the target is at rest at that predicted pose, so a stream that stops comes to a jerk-limited rest there
//! and holds it. [`Follower::timed_out`] tells when no setpoint came for `timeout` (the
//! stream is over: a status for whoever sends it). Stepping allocates nothing
//! (`tests/plan_alloc.rs`): rsruckig's error path (which formats a message) is not taken,
//! since its target is rest at zero and its limits are positive.

use super::compose::compose;
use super::limits::MotionLimits;
use super::refusal::{Field, Limit, Refusal};
use crate::trajectory::Reference;
use model::screw::Motion;
use model::udq::{self, Pose};
use nalgebra::Vector3;
use rsruckig::prelude::{InputParameter, Ruckig, RuckigResult, Synchronization, ThrowErrorHandler};
use rsruckig::trajectory::Trajectory as RuckigTrajectory;

/// A setpoint: a pose, optionally with its twist and acceleration, all in B (as
/// [`Reference`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// Desired pose.
    pub pose: Pose,
    /// Its twist ω [rad/s; m/s], if the sender knows it.
    pub twist: Option<Motion>,
    /// Its acceleration ω̇ [rad/s²; m/s²], if the sender knows it.
    pub accel: Option<Motion>,
    /// When the sender sampled it, on the sender's own clock [s]: only differences are
    /// used (to estimate the twist of setpoints that carry none).
    pub stamp: Option<f64>,
}

/// How the stream is followed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamSettings {
    /// Limits of the reference (tip frame, see [`MotionLimits`]).
    pub limits: MotionLimits,
    /// Shortest longest prediction of a setpoint past its arrival [s] (covers sender
    /// jitter; a slower stream is predicted longer, see the module).
    pub horizon: f64,
    /// After this long without a setpoint the stream is over [s] (the reference comes to
    /// a jerk-limited rest from the horizon on).
    pub timeout: f64,
}

/// The filter (see the module). Allocates once, in [`Follower::new`].
#[derive(Debug, Clone)]
pub struct Follower {
    otg: Ruckig<6, ThrowErrorHandler>,
    input: InputParameter<6>,
    trajectory: RuckigTrajectory<6>,
    settings: StreamSettings,
    /// Held until the first setpoint.
    initial: Pose,
    reference: Reference,
    time: f64,
    /// The newest setpoint, its twist and acceleration resolved, and its arrival time.
    last: Option<(Setpoint, f64)>,
    /// Halted ([`Follower::halt`]): the target is at rest at this pose.
    halted: Option<Pose>,
    /// How long past its arrival the newest setpoint is predicted [s] (see the module).
    horizon: f64,
}

/// Per-axis bound that keeps a 3-vector's magnitude within `magnitude`.
fn per_axis(magnitude: f64) -> f64 {
    magnitude / libm::sqrt(3.0)
}

impl Follower {
    /// A filter at rest at `pose` at time `t` [s].
    #[must_use]
    pub fn new(pose: Pose, t: f64, settings: StreamSettings) -> Self {
        let mut input = InputParameter::new(None);
        input.synchronization = Synchronization::None;
        let mut follower = Self {
            otg: Ruckig::new(None, 1e-3),
            input,
            trajectory: RuckigTrajectory::new(None),
            settings,
            initial: pose,
            reference: Reference {
                pose,
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            },
            time: t,
            last: None,
            halted: None,
            horizon: settings.horizon,
        };
        let at_rest = follower.reference;
        follower.restart(&at_rest, t, settings);
        follower
    }

    /// Starts over from `reference` at time `t` [s] with `settings`, without allocating:
    /// a new stream that takes over from a moving reference (its pose, twist and
    /// acceleration), so the switch is continuous; until a setpoint comes the target is
    /// rest at `reference`'s pose.
    pub fn restart(&mut self, reference: &Reference, t: f64, settings: StreamSettings) {
        let l = &settings.limits;
        for axis in 0..6 {
            let pick =
                |b: &super::Bound| per_axis(if axis < 3 { b.rotation } else { b.translation });
            self.input.max_velocity[axis] = pick(&l.velocity);
            self.input.max_acceleration[axis] = pick(&l.acceleration);
            self.input.max_jerk[axis] = pick(&l.jerk);
        }
        self.settings = settings;
        self.initial = reference.pose;
        self.reference = *reference;
        self.time = t;
        self.last = None;
        self.halted = None;
        self.horizon = settings.horizon;
    }

    /// Ends the stream at time `t` [s]: from now on the target is at rest where the newest
    /// setpoint is predicted to be now (the reference comes to a jerk-limited rest about
    /// it, as when the setpoints stop), and later setpoints are for the caller to refuse.
    pub fn halt(&mut self, t: f64) {
        if self.halted.is_none() {
            self.halted = Some(self.target(t.max(self.time)).pose);
        }
    }

    /// The settings the stream is followed with.
    #[must_use]
    pub fn settings(&self) -> &StreamSettings {
        &self.settings
    }

    /// When the newest setpoint arrived [s], if one did.
    #[must_use]
    pub fn last_arrival(&self) -> Option<f64> {
        self.last.map(|(_, at)| at)
    }

    /// The reference at the last update.
    #[must_use]
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// True when no setpoint came for the timeout (or none ever came) by time `t` [s].
    #[must_use]
    pub fn timed_out(&self, t: f64) -> bool {
        self.last
            .is_none_or(|(_, at)| t - at > self.settings.timeout)
    }

    /// Takes `setpoint` (if one arrived this tick) and steps the reference to time `t` [s].
    ///
    /// # Errors
    /// [`Refusal::NotFinite`] for a setpoint with a non-finite value and
    /// [`Refusal::LimitAboveMaximum`] for one whose tip-frame twist or acceleration is
    /// beyond the limits (it is ignored, the reference still steps);
    /// [`Refusal::NotFinite`] or [`Refusal::TimeBackwards`] when `t` is not finite or
    /// before the last update (nothing changes).
    pub fn update(&mut self, t: f64, setpoint: Option<&Setpoint>) -> Result<Reference, Refusal> {
        if !t.is_finite() {
            return Err(Refusal::NotFinite { field: Field::Time });
        }
        if t < self.time {
            return Err(Refusal::TimeBackwards {
                time: t,
                since: self.time,
            });
        }
        let refused = setpoint.and_then(|s| self.take(s, t).err());
        let dt = t - self.time;
        let stepped = if dt > 0.0 { self.step(dt) } else { Ok(()) };
        self.time = t;
        stepped?;
        refused.map_or(Ok(self.reference), Err)
    }

    /// Stores a setpoint, resolving a missing twist from the previous setpoint.
    fn take(&mut self, s: &Setpoint, t: f64) -> Result<(), Refusal> {
        if !udq::is_finite(&s.pose) {
            return Err(Refusal::NotFinite {
                field: Field::Position,
            });
        }
        if !s.twist.is_none_or(|m| m.is_finite()) {
            return Err(Refusal::NotFinite {
                field: Field::Twist,
            });
        }
        if !s.accel.is_none_or(|m| m.is_finite()) {
            return Err(Refusal::NotFinite {
                field: Field::Acceleration,
            });
        }
        let l = &self.settings.limits;
        let over = |m: &Option<Motion>, b: &super::Bound, names: [Limit; 2]| {
            let m = udq::adjoint_inv(&s.pose, &m.unwrap_or_default());
            let (lin, ang) = (m.lin.norm(), m.ang.norm());
            if lin > b.translation {
                Some(Refusal::LimitAboveMaximum {
                    limit: names[0],
                    value: lin,
                    max: b.translation,
                })
            } else if ang > b.rotation {
                Some(Refusal::LimitAboveMaximum {
                    limit: names[1],
                    value: ang,
                    max: b.rotation,
                })
            } else {
                None
            }
        };
        let velocity = [Limit::VelocityTranslation, Limit::VelocityRotation];
        let acceleration = [Limit::AccelerationTranslation, Limit::AccelerationRotation];
        if let Some(r) =
            over(&s.twist, &l.velocity, velocity).or(over(&s.accel, &l.acceleration, acceleration))
        {
            return Err(r);
        }
        let twist = s.twist.unwrap_or_else(|| match self.last {
            Some((prev, at)) if t - at <= self.settings.timeout => {
                let dt = match (prev.stamp, s.stamp) {
                    (Some(a), Some(b)) => b - a,
                    _ => t - at,
                };
                if dt > 0.0 {
                    let estimated =
                        udq::adjoint(&prev.pose, &udq::log(&(prev.pose.conjugate() * s.pose)))
                            * (1.0 / dt);
                    self.within_velocity_limits(&s.pose, estimated)
                } else {
                    prev.twist.unwrap_or_default()
                }
            }
            _ => Motion::ZERO,
        });
        if let Some((_, at)) = self.last {
            let gap = t - at;
            if gap <= self.settings.timeout {
                let longest = (0.5 * self.settings.timeout).max(self.settings.horizon);
                self.horizon = (1.5 * gap).clamp(self.settings.horizon, longest);
            }
        }
        self.last = Some((
            Setpoint {
                twist: Some(twist),
                accel: Some(s.accel.unwrap_or(Motion::ZERO)),
                ..*s
            },
            t,
        ));
        Ok(())
    }

    /// `twist` (in B, of the tip at `pose`) scaled down, direction kept, until its
    /// tip-frame magnitudes are within the velocity limits: a twist estimated from two
    /// setpoints whose stamps are close (a burst, a sender's coarse clock) would otherwise
    /// predict the stream far past where it goes.
    fn within_velocity_limits(&self, pose: &Pose, twist: Motion) -> Motion {
        let v = &self.settings.limits.velocity;
        let m = udq::adjoint_inv(pose, &twist);
        let (lin, ang) = (m.lin.norm(), m.ang.norm());
        let scale = [(lin, v.translation), (ang, v.rotation)]
            .iter()
            .filter(|(value, max)| value > max)
            .map(|(value, max)| max / value)
            .fold(1.0, f64::min);
        twist * scale
    }

    /// The target at time `t` [s]: the newest setpoint predicted (ω constant plus ω̇·τ)
    /// up to the horizon, at rest after it.
    fn target(&self, t: f64) -> Reference {
        self.target_in(t, t)
    }

    /// The target at time `t` [s] as it moves at time `regime` (≥ `t`): predicted if
    /// `regime` is within the horizon of the setpoint's arrival, else at rest at the
    /// horizon's pose. A step reads the correction against the target as it moves over
    /// the whole step, so a target that comes to rest within the step leaves no twist
    /// behind in the correction (read against the moving target, the correction would keep
    /// the target's twist, reversed, and the reference would run away from a stream whose
    /// setpoints come less often than the horizon).
    fn target_in(&self, t: f64, regime: f64) -> Reference {
        if let Some(pose) = self.halted {
            return Reference {
                pose,
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            };
        }
        let Some((s, at)) = self.last else {
            return Reference {
                pose: self.initial,
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            };
        };
        let (twist, accel) = (s.twist.unwrap_or_default(), s.accel.unwrap_or_default());
        let moving = regime - at <= self.horizon;
        let tau = if moving { t - at } else { self.horizon };
        let pose = udq::exp(&(twist * tau + accel * (0.5 * tau * tau))) * s.pose;
        if moving {
            Reference {
                pose,
                twist: twist + accel * tau,
                accel,
            }
        } else {
            Reference {
                pose,
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            }
        }
    }

    /// One step of `dt` [s] from the last reference toward the target.
    fn step(&mut self, dt: f64) -> Result<(), Refusal> {
        let before = self.target_in(self.time, self.time + dt);
        let r = &self.reference;
        // The correction D = y* ⊗ x_r with its own twist w and acceleration α (x_r = y ⊗ D,
        // inverting [`compose`]), then c and its rates to first order in c.
        let d = before.pose.conjugate() * r.pose;
        let w_b = r.twist - before.twist;
        let w = udq::adjoint_inv(&before.pose, &w_b);
        let alpha = udq::adjoint_inv(
            &before.pose,
            &(r.accel - before.accel - before.twist.cross(&w_b)),
        );
        let c = udq::log(&d);
        let (cd, cdd) = (w - c.cross(&w) * 0.5, alpha - c.cross(&alpha) * 0.5);
        let (c, cd, cdd) = (c.to_vector(), cd.to_vector(), cdd.to_vector());
        for axis in 0..6 {
            self.input.current_position[axis] = c[axis];
            self.input.current_velocity[axis] = cd[axis];
            self.input.current_acceleration[axis] = cdd[axis];
            self.input.target_position[axis] = 0.0;
            self.input.target_velocity[axis] = 0.0;
            self.input.target_acceleration[axis] = 0.0;
        }
        match self.otg.calculate(&self.input, &mut self.trajectory) {
            Ok(RuckigResult::Working) => {}
            _ => return Err(Refusal::ProfileFailed),
        }
        let zero = || rsruckig::util::DataArrayOrVec::Stack([0.0; 6]);
        let (p, v, a) = (&mut zero(), &mut zero(), &mut zero());
        self.trajectory.at_time(
            dt,
            &mut Some(p),
            &mut Some(v),
            &mut Some(a),
            &mut None,
            &mut None,
        );
        let motion = |m: &rsruckig::util::DataArrayOrVec<f64, 6>| {
            Motion::new(
                Vector3::new(m[0], m[1], m[2]),
                Vector3::new(m[3], m[4], m[5]),
            )
        };
        let (c, cd, cdd) = (motion(p), motion(v), motion(a));
        let correction = Reference {
            pose: udq::exp(&c),
            twist: cd + c.cross(&cd) * 0.5,
            accel: cdd + c.cross(&cdd) * 0.5,
        };
        self.reference = compose(&self.target(self.time + dt), &correction);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::limits::Bound;
    use nalgebra::UnitQuaternion;

    const T: f64 = 0.005;

    fn settings() -> StreamSettings {
        StreamSettings {
            limits: MotionLimits {
                velocity: Bound::new(0.5, 1.0),
                acceleration: Bound::new(2.0, 4.0),
                jerk: Bound::new(40.0, 80.0),
            },
            horizon: 2.0 * T,
            timeout: 0.25,
        }
    }

    /// A teleoperated motion: the tip on a Lissajous curve, turning about z; its twist and
    /// acceleration in B (v₀ = ṗ − ω × p, v̇₀ = p̈ − ω̇ × p − ω × ṗ).
    fn stream(t: f64) -> Reference {
        let c = Vector3::new(0.6, -0.4, 0.3);
        let p = c + Vector3::new(0.1 * t.sin(), 0.05 * (2.0 * t).sin(), 0.0);
        let pd = Vector3::new(0.1 * t.cos(), 0.1 * (2.0 * t).cos(), 0.0);
        let pdd = Vector3::new(-0.1 * t.sin(), -0.2 * (2.0 * t).sin(), 0.0);
        let w = Vector3::z() * (0.3 * t.cos());
        let wd = Vector3::z() * (-0.3 * t.sin());
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3 * t.sin())
            * UnitQuaternion::from_euler_angles(3.1, 0.0, 0.2);
        Reference {
            pose: udq::from_position_rotation(p, r),
            twist: Motion::new(w, pd - w.cross(&p)),
            accel: Motion::new(wd, pdd - wd.cross(&p) - w.cross(&pd)),
        }
    }

    /// Runs the follower over a stream sent every T with a jitter in [0, 1 ms] and a phase
    /// that makes some setpoints arrive a tick late; `full` setpoints carry their twist and
    /// acceleration. Setpoints stop at `stop` [s]. Returns the largest lag [ticks] after
    /// 1 s (position error over speed), and the follower at the end.
    fn run(full: bool, stop: f64, end: f64) -> (f64, Follower, Vec<(f64, Reference)>) {
        let mut f = Follower::new(stream(0.0).pose, 0.0, settings());
        let mut seed = 12345u64;
        let mut jitter = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 1e-3
        };
        let mut sent = 0usize;
        let mut pending: Option<Setpoint> = None;
        let mut lag: f64 = 0.0;
        let mut out = Vec::new();
        let ticks = (end / T).round() as usize;
        for n in 0..=ticks {
            let t = n as f64 * T;
            // Setpoints sampled at k·T + 4.5 ms arrive 0-1 ms later; the newest is taken.
            loop {
                let ts = sent as f64 * T + 4.5e-3;
                if ts > stop {
                    break;
                }
                let arrives = ts + jitter();
                if arrives > t {
                    break;
                }
                let y = stream(ts);
                pending = Some(Setpoint {
                    pose: y.pose,
                    twist: full.then_some(y.twist),
                    accel: full.then_some(y.accel),
                    stamp: Some(ts),
                });
                sent += 1;
            }
            let r = f.update(t, pending.take().as_ref()).unwrap();
            out.push((t, r));
            if t > 1.0 && t < stop {
                let y = stream(t);
                let speed = y.point().velocity.norm();
                let e = (r.point().position - y.point().position).norm();
                lag = lag.max(e / (speed * T));
            }
        }
        (lag, f, out)
    }

    #[test]
    fn a_stream_with_its_twist_is_followed_within_two_ticks() {
        let (lag, _, out) = run(true, 10.0, 4.0);
        std::println!("stream with twist and acceleration: largest lag {lag:.2} ticks");
        assert!(lag <= 2.0, "{lag}");
        // The reference keeps to its velocity limits (tip-frame twist magnitudes per tick);
        // its acceleration is the stream's plus the correction's (the start-up jump here).
        let l = settings().limits;
        let mut peak = [0.0f64; 2];
        for (_, r) in &out {
            let v = udq::adjoint_inv(&r.pose, &r.twist);
            let a = udq::adjoint_inv(&r.pose, &r.accel);
            peak[0] = peak[0]
                .max(v.lin.norm() / l.velocity.translation)
                .max(v.ang.norm() / l.velocity.rotation);
            peak[1] = peak[1]
                .max(a.lin.norm() / l.acceleration.translation)
                .max(a.ang.norm() / l.acceleration.rotation);
        }
        std::println!("stream: peak velocity and acceleration over the limits {peak:?}");
        assert!(peak[0] <= 1.0 + 1e-9 && peak[1] <= 2.0, "{peak:?}");
    }

    #[test]
    fn a_stream_of_poses_alone_is_followed_with_little_lag() {
        let (lag, _, _) = run(false, 10.0, 4.0);
        std::println!("stream of poses alone: largest lag {lag:.2} ticks");
        assert!(lag <= 3.0, "{lag}");
    }

    /// Setpoints 15, 20 and 25 ms apart (66.7, 50 and 40 Hz), longer than the horizon
    /// (10 ms): between them the target comes to rest, and the next one moves it on. The
    /// reference stays within a tenth of a setpoint interval's travel of the stream, never runs
    /// away (it did, by 0.17-0.79 m in a second, while the correction was read against the
    /// target still moving: the target's twist stayed in the correction, reversed).
    #[test]
    fn a_stream_slower_than_the_horizon_is_followed_without_running_away() {
        for every in [3u32, 4, 5] {
            for full in [false, true] {
                let mut f = Follower::new(stream(0.0).pose, 0.0, settings());
                let mut worst: f64 = 0.0;
                for n in 0..800u32 {
                    let t = f64::from(n) * T;
                    let y = stream(t);
                    let sp = (n % every == 0).then_some(Setpoint {
                        pose: y.pose,
                        twist: full.then_some(y.twist),
                        accel: full.then_some(y.accel),
                        stamp: Some(t),
                    });
                    let r = f.update(t, sp.as_ref()).unwrap();
                    if t > 1.0 {
                        worst = worst.max((r.point().position - y.point().position).norm());
                    }
                }
                // Against a tenth of the travel over one interval at the stream's top
                // speed (0.14 m/s); seen: 0.11-0.25 mm for poses alone, under 1 µm with
                // their twist (and 15-48 mm before the fix).
                let travel = 0.14 * f64::from(every) * T;
                std::println!(
                    "setpoints every {every} ticks (twist: {full}): {:.2} mm off, {:.2} mm travel",
                    worst * 1e3,
                    travel * 1e3
                );
                assert!(
                    worst < 0.1 * travel,
                    "every {every}, full {full}: {worst} m"
                );
            }
        }
    }

    /// Two setpoints 2 cm apart whose stamps differ by a microsecond (a burst): the twist
    /// estimated from them (20 km/s) is brought within the velocity limits, so the target
    /// is predicted at most the limit's speed times the horizon past the second.
    #[test]
    fn a_twist_estimated_from_close_stamps_is_held_to_the_limits() {
        let x0 = stream(0.0).pose;
        let mut f = Follower::new(x0, 0.0, settings());
        let at = |dz: f64, stamp: f64| Setpoint {
            pose: udq::from_position_rotation(
                udq::position(&x0) + Vector3::new(0.0, 0.0, dz),
                x0.rotation(),
            ),
            twist: None,
            accel: None,
            stamp: Some(stamp),
        };
        f.update(T, Some(&at(0.0, 1.0))).unwrap();
        f.update(2.0 * T, Some(&at(0.02, 1.0 + 1e-6))).unwrap();
        let (_, twist) = f.last.map(|(s, _)| (s.pose, s.twist.unwrap())).unwrap();
        let v = udq::adjoint_inv(&f.last.unwrap().0.pose, &twist).lin.norm();
        let max = settings().limits.velocity.translation;
        assert!((v - max).abs() < 1e-12, "{v} against {max}");
        // Followed to rest at most max·horizon past the second setpoint.
        for n in 3..200 {
            f.update(f64::from(n) * T, None).unwrap();
        }
        let past = udq::position(&f.reference().pose).z - udq::position(&x0).z - 0.02;
        assert!(past.abs() <= max * settings().horizon + 1e-9, "{past}");
    }

    #[test]
    fn a_stream_that_stops_holds_the_last_pose() {
        let stop = 2.0;
        let (_, f, out) = run(true, stop, 3.0);
        assert!(!f.timed_out(stop + 0.2) && f.timed_out(3.0));
        let (_, last) = out.last().unwrap();
        // At rest, within the predicted horizon of the last setpoint (sampled ≤ 2.0 s).
        assert!(last.twist.to_vector().norm() < 1e-9);
        let predicted = stream(stop + settings().horizon).point().position;
        let held = (last.point().position - predicted).norm();
        assert!(held < 0.2e-3, "{held}");
        // It comes to rest there without a step in its twist (per tick at most the
        // acceleration limits' magnitudes times T: the stream's own acceleration and the
        // correction's, each within the limits), about the timeout later.
        let l = settings().limits;
        let step = out
            .windows(2)
            .filter(|w| w[0].0 >= stop)
            .map(|w| {
                let d = udq::adjoint_inv(&w[1].1.pose, &(w[1].1.twist - w[0].1.twist));
                (d.lin.norm() / (l.acceleration.translation * T))
                    .max(d.ang.norm() / (l.acceleration.rotation * T))
            })
            .fold(0.0, f64::max);
        let rest = out
            .iter()
            .find(|(t, r)| *t > stop && r.twist.to_vector().norm() < 1e-9)
            .unwrap()
            .0;
        std::println!(
            "a stream that stops: at rest {:.3} s later, largest twist step {step:.2} of a·T",
            rest - stop
        );
        assert!(step <= 2.0, "{step}");
        assert!(rest - stop < 1.5 * settings().timeout, "{rest}");
    }

    #[test]
    fn bad_setpoints_are_refused_and_time_must_not_go_back() {
        let mut f = Follower::new(stream(0.0).pose, 0.0, settings());
        let mut bad = Setpoint {
            pose: stream(0.0).pose,
            twist: Some(Motion::new(
                Vector3::new(f64::NAN, 0.0, 0.0),
                Vector3::zeros(),
            )),
            accel: None,
            stamp: None,
        };
        assert_eq!(
            f.update(T, Some(&bad)),
            Err(Refusal::NotFinite {
                field: Field::Twist
            })
        );
        bad.twist = None;
        bad.accel = Some(Motion::new(
            Vector3::zeros(),
            Vector3::repeat(f64::INFINITY),
        ));
        assert_eq!(
            f.update(2.0 * T, Some(&bad)),
            Err(Refusal::NotFinite {
                field: Field::Acceleration
            })
        );
        assert_eq!(f.update(T, None).unwrap_err().code(), 13);
        assert!(f.timed_out(2.0 * T), "nothing was taken");
        let d = f.reference().pose.conjugate() * stream(0.0).pose;
        assert!(
            udq::log(&d).to_vector().norm() < 1e-15,
            "it holds where it started"
        );
    }
}
