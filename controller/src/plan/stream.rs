//! Streamed setpoints (teleoperation): a jerk-limited tracking filter in screw
//! coordinates that follows setpoints arriving at up to the control rate, and holds when
//! they stop.
//!
//! Each tick the filter re-anchors at the reference pose x_r of the tick before: the
//! current state there is c = 0, ċ = V (the tip-frame twist x_r*·ω_r·x_r), c̈ = V̇; the
//! target is the newest setpoint y predicted to that tick, c_y = 2·ln(x_r* ⊗ y), with its
//! twist and acceleration re-expressed in x_r's frame. rsruckig plans each of the six
//! coordinates time-optimally to its target (no synchronisation) within per-axis limits
//! of 1/√3 of the translational and rotational [`MotionLimits`] (so their magnitudes stay
//! within the limits), and the filter steps one tick along it: x_r ← x_r ⊗ exp(c/2). Once
//! locked on a setpoint stream that carries its twist, the reference is the stream,
//! predicted (no lag); a stream of poses alone gets its twist from the last two
//! setpoints' poses and arrival times. The twist returned is first-order consistent with
//! the pose over a tick (V = ċ − ½·c ×ₘ ċ).
//!
//! A setpoint is predicted at most `horizon` past its arrival, then held (the target at
//! rest at that pose); after `timeout` without a setpoint the filter holds the last
//! setpoint's pose at rest. Calculating allocates nothing (`tests/plan_alloc.rs`): the
//! target is clamped beforehand to what rsruckig accepts, so its error path (which
//! formats a message) is not taken for finite inputs.

use super::limits::MotionLimits;
use super::refusal::{Field, Refusal};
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
}

/// How the stream is followed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamSettings {
    /// Limits of the reference (tip frame, see [`MotionLimits`]).
    pub limits: MotionLimits,
    /// Longest prediction of a setpoint past its arrival [s] (covers sender jitter).
    pub horizon: f64,
    /// After this long without a setpoint the stream is over [s]: hold the last pose.
    pub timeout: f64,
}

/// The filter (see the module). Allocates once, in [`Follower::new`].
#[derive(Debug, Clone)]
pub struct Follower {
    otg: Ruckig<6, ThrowErrorHandler>,
    input: InputParameter<6>,
    trajectory: RuckigTrajectory<6>,
    settings: StreamSettings,
    reference: Reference,
    time: f64,
    /// The newest setpoint, its twist and acceleration resolved, and its arrival time.
    last: Option<(Setpoint, f64)>,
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
        let l = &settings.limits;
        for axis in 0..6 {
            let pick = |b: &super::Bound| per_axis(if axis < 3 { b.rotation } else { b.translation });
            input.max_velocity[axis] = pick(&l.velocity);
            input.max_acceleration[axis] = pick(&l.acceleration);
            input.max_jerk[axis] = pick(&l.jerk);
        }
        Self {
            otg: Ruckig::new(None, 1e-3),
            input,
            trajectory: RuckigTrajectory::new(None),
            settings,
            reference: Reference {
                pose,
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            },
            time: t,
            last: None,
        }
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
    /// [`Refusal::NotFinite`] for a setpoint with a non-finite value (it is ignored, the
    /// reference still steps); [`Refusal::TimeBackwards`] when `t` is before the last
    /// update (nothing changes).
    pub fn update(&mut self, t: f64, setpoint: Option<&Setpoint>) -> Result<Reference, Refusal> {
        if !(t >= self.time) {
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
            return Err(Refusal::NotFinite { field: Field::Twist });
        }
        if !s.accel.is_none_or(|m| m.is_finite()) {
            return Err(Refusal::NotFinite {
                field: Field::Acceleration,
            });
        }
        let twist = s.twist.unwrap_or_else(|| match self.last {
            Some((prev, at)) if t > at && t - at <= self.settings.timeout => {
                udq::adjoint(&prev.pose, &udq::log(&(prev.pose.conjugate() * s.pose))) * (1.0 / (t - at))
            }
            _ => Motion::ZERO,
        });
        self.last = Some((
            Setpoint {
                pose: s.pose,
                twist: Some(twist),
                accel: Some(s.accel.unwrap_or(Motion::ZERO)),
            },
            t,
        ));
        Ok(())
    }

    /// The target at time `t` [s]: the newest setpoint predicted (ω constant plus ω̇·τ)
    /// up to the horizon, at rest after it or after the timeout.
    fn target(&self, t: f64) -> Reference {
        let Some((s, at)) = self.last else {
            return Reference {
                twist: Motion::ZERO,
                accel: Motion::ZERO,
                ..self.reference
            };
        };
        let (twist, accel) = (s.twist.unwrap_or_default(), s.accel.unwrap_or_default());
        let tau = t - at;
        if tau > self.settings.timeout {
            return Reference {
                pose: s.pose,
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            };
        }
        let moving = tau <= self.settings.horizon;
        let tau = tau.min(self.settings.horizon);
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
        let x = self.reference.pose;
        let target = self.target(self.time);
        let to_local = |m: &Motion| udq::adjoint_inv(&x, m).to_vector();
        let (v0, a0) = (to_local(&self.reference.twist), to_local(&self.reference.accel));
        let cf = udq::log(&(x.conjugate() * target.pose)).to_vector();
        let (vf, af) = (to_local(&target.twist), to_local(&target.accel));
        for axis in 0..6 {
            let (v_max, a_max, j_max) = (
                self.input.max_velocity[axis],
                self.input.max_acceleration[axis],
                self.input.max_jerk[axis],
            );
            self.input.current_position[axis] = 0.0;
            self.input.current_velocity[axis] = v0[axis];
            self.input.current_acceleration[axis] = a0[axis];
            self.input.target_position[axis] = cf[axis];
            // What rsruckig accepts as a target: |a_f| ≤ a_max and |v_f| + a_f²/(2·j_max)
            // ≤ v_max (the velocity it reaches while the acceleration ramps to zero).
            let a = af[axis].clamp(-a_max, a_max);
            let v = vf[axis].clamp(-v_max, v_max);
            let (v, a) = if v.abs() + a * a / (2.0 * j_max) <= v_max * (1.0 - 1e-9) {
                (v, a)
            } else {
                (v * (1.0 - 1e-9), 0.0)
            };
            self.input.target_velocity[axis] = v;
            self.input.target_acceleration[axis] = a;
        }
        match self.otg.calculate(&self.input, &mut self.trajectory) {
            Ok(RuckigResult::Working) => {}
            _ => return Err(Refusal::ProfileFailed),
        }
        let (mut c, mut cd, mut cdd) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        let (mut pc, mut pcd, mut pcdd) = (
            rsruckig::util::DataArrayOrVec::Stack(c),
            rsruckig::util::DataArrayOrVec::Stack(cd),
            rsruckig::util::DataArrayOrVec::Stack(cdd),
        );
        self.trajectory.at_time(
            dt,
            &mut Some(&mut pc),
            &mut Some(&mut pcd),
            &mut Some(&mut pcdd),
            &mut None,
            &mut None,
        );
        for i in 0..6 {
            (c[i], cd[i], cdd[i]) = (pc[i], pcd[i], pcdd[i]);
        }
        let motion = |v: [f64; 6]| Motion::new(Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]));
        let (c, cd, cdd) = (motion(c), motion(cd), motion(cdd));
        let pose = x * udq::exp(&c);
        // Tip-frame twist and acceleration at c, to first order in c.
        let body_twist = cd - c.cross(&cd) * 0.5;
        let body_accel = cdd - c.cross(&cdd) * 0.5;
        self.reference = Reference {
            pose,
            twist: udq::adjoint(&pose, &body_twist),
            accel: udq::adjoint(&pose, &body_accel),
        };
        Ok(())
    }
}
