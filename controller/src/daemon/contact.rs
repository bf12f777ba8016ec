//! What the controller makes of the plant's contact reports (`StatusFlags::CONTACT`,
//! `contact_force`, `protocol/RUNTIME.md`): the ticks in contact and the largest force for
//! the recording and the summary, and `[control.contact]`'s policy:
//! - a force above `max_force` [N]: [`Fault::ContactForce`], or with `action = "warn"` an
//!   event at the start of each stretch of ticks above it and a count for the end of run;
//! - the reflex [`Fault::ContactSaturated`]: contact on every tick of a stretch of
//!   `max_saturated_s` with every tick's torque command saturated (some joint at its
//!   effort limit);
//! - the reflex [`Fault::ContactSpeed`]: from the run's first contact on, a joint faster
//!   than `max_speed_scale` × its URDF velocity limit.
//!
//! Why that reflex: an arm in contact whose torques stay at their limits pushes with all
//! it has against something it cannot move. Going on only winds energy into the contact:
//! in MuJoCo, Baxter's hand against a box on its path pushed with every tick saturated,
//! then whipped its wrist to tens of rad/s (`plant/mujoco/tests/contact.rs`). A plant that
//! never reports contact never trips either. Allocation-free, no clock, no log.

use crate::fault::Fault;
use protocol::MAX_JOINTS;
use protocol::plant_to_controller::{JointState, StatusFlags};
use scenario::control::{
    ContactAction, ContactConfig, DEFAULT_MAX_SATURATED_S, DEFAULT_MAX_SPEED_SCALE,
};

/// `[control.contact]`, resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPolicy {
    /// A contact force above this [N] calls for `action`; `None`: no force limit.
    pub max_force: Option<f64>,
    /// Fault or warn.
    pub action: ContactAction,
    /// How long the arm may stay in contact with every tick saturated [s].
    pub max_saturated_s: f64,
    /// After the first contact, the multiple of each joint's URDF velocity limit it may
    /// move at.
    pub max_speed_scale: f64,
}

impl Default for ContactPolicy {
    fn default() -> Self {
        Self::from_config(&ContactConfig::default())
    }
}

impl ContactPolicy {
    /// The policy of `[control.contact]` (its defaults where a key is absent).
    #[must_use]
    pub fn from_config(c: &ContactConfig) -> Self {
        Self {
            max_force: c.max_force,
            action: c.action,
            max_saturated_s: c.max_saturated_s.unwrap_or(DEFAULT_MAX_SATURATED_S),
            max_speed_scale: c.max_speed_scale.unwrap_or(DEFAULT_MAX_SPEED_SCALE),
        }
    }
}

/// What a state's contact calls for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// A fault to latch.
    Fault(Fault),
    /// `action = "warn"`: a stretch of ticks above `max_force` begins with this state.
    Warn {
        /// The state's contact force [N].
        force_n: f64,
        /// `max_force` [N].
        limit_n: f64,
    },
}

/// Contact counts and the policy's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactWatch {
    /// Ticks that stepped on a state in contact.
    pub ticks: u64,
    /// The newest state is in contact.
    pub in_contact: bool,
    /// The newest state's contact force [N] (0 without contact).
    pub force_n: f64,
    /// The largest contact force of the run [N].
    pub max_force_n: f64,
    /// Ticks whose state's force was above `max_force`.
    pub over_ticks: u64,
    policy: ContactPolicy,
    /// The tick count at which [`Fault::ContactSaturated`] fires (≥ 1).
    saturated_limit: u32,
    /// Ticks in a row in contact whose previous command was saturated.
    saturated_run: u32,
    /// The largest force of that stretch [N].
    run_force_n: f64,
    /// The previous tick's command saturated some joint.
    last_saturated: bool,
    /// The previous state's force was above `max_force`.
    was_over: bool,
    /// The loop's control period [s].
    period: f64,
    /// Some state of the run was in contact.
    touched: bool,
    /// Per joint: `max_speed_scale` × its URDF velocity limit [rad/s or m/s] (∞ without a
    /// limit, and beyond the chain's joints).
    speed_limit: [f64; MAX_JOINTS],
    /// The chain's joints (at most [`MAX_JOINTS`]).
    joints: usize,
}

impl ContactWatch {
    /// For a loop with control period `period` [s] under `policy`, for a chain whose
    /// joints' URDF velocity limits are `velocity_limits` (0: none).
    #[must_use]
    pub fn new(policy: ContactPolicy, period: f64, velocity_limits: &[f64]) -> Self {
        let ticks = libm::ceil(policy.max_saturated_s / period - 1e-9);
        let mut speed_limit = [f64::INFINITY; MAX_JOINTS];
        for (l, &v) in speed_limit.iter_mut().zip(velocity_limits) {
            if v > 0.0 {
                *l = policy.max_speed_scale * v;
            }
        }
        Self {
            policy,
            saturated_limit: ticks.clamp(1.0, f64::from(u32::MAX)) as u32,
            period,
            speed_limit,
            joints: velocity_limits.len().min(MAX_JOINTS),
            ..Self::default()
        }
    }

    /// The policy it applies.
    #[must_use]
    pub fn policy(&self) -> &ContactPolicy {
        &self.policy
    }

    /// A state about to be stepped on: counts its contact (a `contact_force` that is not a
    /// finite number ≥ 0 counts as 0: it comes from shared memory) and says what the
    /// policy calls for, if anything.
    pub fn on_state(&mut self, state: &JointState) -> Option<Verdict> {
        let contact = state.status.contains(StatusFlags::CONTACT);
        let f = state.contact_force;
        self.in_contact = contact;
        self.force_n = if contact && f.is_finite() && f >= 0.0 {
            f
        } else {
            0.0
        };
        self.ticks += u64::from(contact);
        self.touched |= contact;
        self.max_force_n = self.max_force_n.max(self.force_n);
        if contact && self.last_saturated {
            self.saturated_run = self.saturated_run.saturating_add(1);
            self.run_force_n = self.run_force_n.max(self.force_n);
        } else {
            self.saturated_run = 0;
            self.run_force_n = 0.0;
        }
        let over = self.policy.max_force.filter(|&limit| self.force_n > limit);
        let was_over = core::mem::replace(&mut self.was_over, over.is_some());
        if let Some(limit_n) = over {
            self.over_ticks += 1;
            match self.policy.action {
                ContactAction::Fault => {
                    return Some(Verdict::Fault(Fault::ContactForce {
                        force_n: self.force_n,
                        limit_n,
                    }));
                }
                ContactAction::Warn if !was_over => {
                    return Some(Verdict::Warn {
                        force_n: self.force_n,
                        limit_n,
                    });
                }
                ContactAction::Warn => {}
            }
        }
        if self.saturated_run >= self.saturated_limit {
            return Some(Verdict::Fault(Fault::ContactSaturated {
                ms: libm::round(f64::from(self.saturated_run) * self.period * 1e3) as u32,
                force_n: self.run_force_n,
            }));
        }
        // A non-finite velocity is the step's `NonFiniteState`, not this.
        let fast = (0..self.joints).find(|&i| state.qd[i].abs() > self.speed_limit[i]);
        match fast {
            Some(joint) if self.touched => Some(Verdict::Fault(Fault::ContactSpeed {
                joint,
                qd: state.qd[joint],
                limit: self.speed_limit[joint],
            })),
            _ => None,
        }
    }

    /// The tick's command: whether it saturated some joint's torque.
    pub fn on_command(&mut self, saturated: bool) {
        self.last_saturated = saturated;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(contact: bool, force: f64) -> JointState {
        let mut s = JointState::zeroed();
        s.status.set(StatusFlags::CONTACT, contact);
        s.contact_force = force;
        s
    }

    fn policy(max_force: Option<f64>, action: ContactAction) -> ContactPolicy {
        ContactPolicy {
            max_force,
            action,
            max_saturated_s: 0.25,
            max_speed_scale: 2.0,
        }
    }

    #[test]
    fn the_saturation_reflex_fires_after_a_quarter_second_of_saturated_contact_and_not_before() {
        let period = 0.005;
        let mut w = ContactWatch::new(policy(None, ContactAction::Fault), period, &[]);
        // In contact, not saturated: counted, no fault.
        for _ in 0..100 {
            assert_eq!(w.on_state(&state(true, 10.0)), None);
            w.on_command(false);
        }
        // Saturated, not in contact: no fault either.
        for _ in 0..100 {
            assert_eq!(w.on_state(&state(false, 0.0)), None);
            w.on_command(true);
        }
        // Both, 49 ticks, then a tick out of contact restarts the count.
        for k in 0..49 {
            assert_eq!(w.on_state(&state(true, 20.0 + f64::from(k))), None);
            w.on_command(true);
        }
        assert_eq!(w.on_state(&state(false, 0.0)), None);
        w.on_command(true);
        for _ in 0..49 {
            assert_eq!(w.on_state(&state(true, 30.0)), None);
            w.on_command(true);
        }
        assert_eq!(
            w.on_state(&state(true, 35.0)),
            Some(Verdict::Fault(Fault::ContactSaturated {
                ms: 250,
                force_n: 35.0
            }))
        );
        assert_eq!(w.ticks, 100 + 49 + 50);
        assert_eq!(w.max_force_n, 68.0);
        assert_eq!(w.force_n, 35.0);
        assert_eq!(w.over_ticks, 0, "no force limit");
    }

    #[test]
    fn a_force_above_the_limit_faults_at_once_or_warns_once_per_stretch() {
        let mut fault = ContactWatch::new(policy(Some(50.0), ContactAction::Fault), 0.005, &[]);
        assert_eq!(fault.on_state(&state(true, 50.0)), None, "at the limit");
        assert_eq!(
            fault.on_state(&state(true, 50.5)),
            Some(Verdict::Fault(Fault::ContactForce {
                force_n: 50.5,
                limit_n: 50.0
            }))
        );
        let mut warn = ContactWatch::new(policy(Some(50.0), ContactAction::Warn), 0.005, &[]);
        let verdicts: Vec<_> = [10.0, 60.0, 70.0, 40.0, 55.0, 0.0]
            .iter()
            .map(|&f| warn.on_state(&state(f > 0.0, f)))
            .collect();
        let warned = |force_n| {
            Some(Verdict::Warn {
                force_n,
                limit_n: 50.0,
            })
        };
        assert_eq!(
            verdicts,
            [None, warned(60.0), None, None, warned(55.0), None]
        );
        assert_eq!(
            (warn.over_ticks, warn.ticks, warn.max_force_n),
            (3, 5, 70.0)
        );
    }

    #[test]
    fn after_the_first_contact_a_joint_beyond_twice_its_limit_faults_and_not_before() {
        let mut w = ContactWatch::new(policy(None, ContactAction::Fault), 0.005, &[1.5, 0.0]);
        let moving = |contact: bool, qd: [f64; 2]| {
            let mut s = state(contact, if contact { 5.0 } else { 0.0 });
            s.qd[..2].copy_from_slice(&qd);
            s.qd[5] = 1e9; // beyond the chain's joints: not looked at
            s
        };
        assert_eq!(
            w.on_state(&moving(false, [-3.5, 0.0])),
            None,
            "no contact yet"
        );
        assert_eq!(
            w.on_state(&moving(true, [3.0, 1e6])),
            None,
            "at 2 × 1.5; joint 2 unlimited"
        );
        assert_eq!(
            w.on_state(&moving(false, [f64::NAN, 0.0])),
            None,
            "NonFiniteState's"
        );
        assert_eq!(
            w.on_state(&moving(false, [-3.01, 0.0])),
            Some(Verdict::Fault(Fault::ContactSpeed {
                joint: 0,
                qd: -3.01,
                limit: 3.0
            })),
            "out of contact again, but after it"
        );
    }

    #[test]
    fn a_force_from_shared_memory_that_is_not_a_force_counts_as_0() {
        let mut w = ContactWatch::new(policy(Some(1.0), ContactAction::Fault), 0.001, &[]);
        for bad in [f64::NAN, f64::INFINITY, -5.0] {
            assert_eq!(w.on_state(&state(true, bad)), None);
            assert_eq!(w.force_n, 0.0);
        }
        // A force without the flag is no contact.
        assert_eq!(w.on_state(&state(false, 7.0)), None);
        assert_eq!((w.force_n, w.max_force_n, w.ticks), (0.0, 0.0, 3));
        assert_eq!(
            ContactWatch::new(ContactPolicy::default(), 0.001, &[]).saturated_limit,
            250
        );
        let slow = ContactPolicy {
            max_saturated_s: 0.25,
            ..ContactPolicy::default()
        };
        assert_eq!(ContactWatch::new(slow, 1.0, &[]).saturated_limit, 1);
    }
}
