//! `[control]`: the control law, its gains and rate, the damped least-squares μ, the
//! posture task for redundant arms, the reflexes on the measured state and what the
//! controller does with the plant's contact reports (`[control.contact]`):
//!
//! ```toml
//! [control.contact]
//! max_force = 200.0       # [N]: a reported contact force above it is acted on; absent: none
//! action = "fault"        # fault (ContactForce, the default) | warn (an event, a warning at the end)
//! max_saturated_s = 0.25  # [s] in contact with every torque saturated: ContactSaturated (default 0.25)
//! max_speed_scale = 5.0   # after the first contact, |q̇| above this × the URDF limit: ContactSpeed (default 5)
//! ```

use crate::check::Range;
use crate::{ConfigError, Scenario};
use nalgebra::Vector6;
use serde::Deserialize;

/// Which control law.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LawKind {
    /// Eq 35.
    Coupled,
    /// Eq 39.
    Decoupled,
}

/// A gain: one number for all six axes, or six [rotation x y z, translation x y z].
#[derive(Clone, Copy, Debug, Deserialize, serde::Serialize, PartialEq)]
#[serde(
    untagged,
    expecting = "a number, or a list of 6 numbers [rot x, y, z, trans x, y, z]"
)]
pub enum Gain {
    /// The same on every axis.
    Uniform(f64),
    /// Per axis.
    Diagonal([f64; 6]),
}

impl Gain {
    /// The six values [rotation x y z, translation x y z].
    #[must_use]
    pub fn vector(&self) -> Vector6<f64> {
        match self {
            Self::Uniform(k) => Vector6::repeat(*k),
            Self::Diagonal(k) => Vector6::from_column_slice(k),
        }
    }
}

/// `[control]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Coupled or decoupled.
    pub law: LawKind,
    /// K_p [1/s²].
    pub kp: Gain,
    /// K_v [1/s].
    pub kv: Gain,
    /// Control rate [Hz]: the rate both the controller and a lockstep plant tick at.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// μ of the damped least-squares inverse.
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// Posture task for redundant arms; off when absent.
    #[serde(default)]
    pub null_space: Option<NullSpaceConfig>,
    /// Reflexes on the measured state.
    #[serde(default)]
    pub limits: LimitsConfig,
    /// What the controller does with the plant's contact reports.
    #[serde(default)]
    pub contact: ContactConfig,
}

/// What `control.contact.max_force` calls for.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ContactAction {
    /// Fault (`ContactForce`): safe stop, exit status 5.
    #[default]
    Fault,
    /// Go on: an event in the recording at each stretch above the force, and a warning with
    /// the count at the end of the run.
    Warn,
}

/// `[control.contact]`: the plant's contact reports (its `CONTACT` flag and
/// `contact_force`; a plant that senses no contact never trips these).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// A contact force above this [N] calls for `action`; none when absent.
    #[serde(default)]
    pub max_force: Option<f64>,
    /// What a force above `max_force` calls for.
    #[serde(default)]
    pub action: ContactAction,
    /// How long [s] the arm may stay in contact with every tick's torque saturated before
    /// the `ContactSaturated` fault; [`DEFAULT_MAX_SATURATED_S`] when absent.
    #[serde(default)]
    pub max_saturated_s: Option<f64>,
    /// From the run's first contact on, a joint faster than this multiple of its URDF
    /// velocity limit is the `ContactSpeed` fault; [`DEFAULT_MAX_SPEED_SCALE`] when absent.
    #[serde(default)]
    pub max_speed_scale: Option<f64>,
}

/// `control.contact.max_speed_scale` when absent: five times the rated speed, twice what
/// the paper's run reaches in free space (2.4 × at t = 0.1 s, its start-up transient, in
/// the simulator). The paper's run into the block of `paper_mujoco.toml` (stops on) whips
/// a joint to 12.8 × its limit after the contact, without the stops to 96 ×.
pub const DEFAULT_MAX_SPEED_SCALE: f64 = 5.0;
/// `control.contact.max_speed_scale`.
pub const CONTACT_SPEED_SCALE: Range = Range::closed(0.1, 100.0, "");

/// `control.contact.max_saturated_s` when absent [s]: 50 ticks at 200 Hz. The paper's run
/// into the block of `paper_mujoco.toml` saturates at most 19 ticks in a row in contact.
pub const DEFAULT_MAX_SATURATED_S: f64 = 0.25;
/// `control.contact.max_force` [N].
pub const CONTACT_FORCE: Range = Range::above(0.0, 1e6, "N");
/// `control.contact.max_saturated_s` [s].
pub const CONTACT_SATURATED: Range = Range::above(0.0, 60.0, "s");

fn default_damping() -> f64 {
    1e-3
}

/// `[control.null_space]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NullSpaceConfig {
    /// Rest posture; the initial q when absent.
    #[serde(default)]
    pub rest: Option<Vec<f64>>,
    /// Stiffness [1/s²].
    pub kp: f64,
    /// Damping [1/s].
    pub kd: f64,
}

/// `[control.limits]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    /// Fault above this multiple of the URDF velocity limit; off when absent.
    #[serde(default)]
    pub velocity_scale: Option<f64>,
    /// Fault this far [rad or m] outside the URDF position limits; off when absent.
    #[serde(default)]
    pub position_margin: Option<f64>,
    /// End of run: fail (exit status 5) when more than this fraction of the ticks had a
    /// torque saturated; absent: the controller warns above its default (half the ticks).
    #[serde(default)]
    pub max_saturated_fraction: Option<f64>,
    /// End of run: fail when the final tip position error exceeds this [m]; absent: warn
    /// above the controller's default (10 mm).
    #[serde(default)]
    pub max_final_position_error: Option<f64>,
    /// End of run: fail when the final tip orientation error exceeds this [rad]; absent:
    /// warn above the controller's default (0.1 rad).
    #[serde(default)]
    pub max_final_orientation_error: Option<f64>,
}

fn default_rate() -> f64 {
    DEFAULT_CONTROL_RATE_HZ
}

/// The control rate when `[control]` gives none [Hz] (the paper's).
pub const DEFAULT_CONTROL_RATE_HZ: f64 = 200.0;

/// `control.rate_hz`: the rate both the controller and a lockstep plant tick at.
pub const CONTROL_RATE: Range = Range::closed(1.0, 10_000.0, "Hz");
/// `control.kp` and `control.kv`, each of the six axes [1/s², 1/s]. The tracking error
/// of either law obeys ë + K_v ė + K_p e = 0 per axis: it decays only if both gains are
/// positive (K_p = 0 leaves the pose to drift, K_v = 0 oscillates forever), so a zero
/// gain is a law without feedback on that axis, no controller.
pub const GAIN: Range = Range::above(0.0, 1e5, "").because(
    "the error dynamics ë + K_v ė + K_p e = 0 decay only with K_p > 0 and K_v > 0 on every axis",
);
/// `control.null_space.kp` and `kd` [1/s², 1/s]: the posture task may be a pure damping
/// of the self-motion (kp = 0), or off (both 0).
pub const NULL_SPACE_GAIN: Range = Range::closed(0.0, 1e5, "");
/// `control.damping`: μ of the damped least-squares inverse.
pub const DAMPING: Range = Range::closed(0.0, 1.0, "");
/// `control.limits.velocity_scale`: the reflex trips at this multiple of each joint's
/// URDF velocity limit, its rated speed. Below a tenth of it, it trips on the motion of any
/// task (and on sensor noise at rest); above ten times it, it never trips, since no joint
/// moves an order of magnitude beyond its rating (leave the key out to switch it off).
pub const VELOCITY_SCALE: Range = Range::closed(0.1, 10.0, "").because(
    "a multiple of the URDF velocity limit: below 0.1 it trips on any motion, above 10 it never trips; leave the key out for no reflex",
);
/// `control.limits.position_margin` [rad or m]: how far beyond a URDF position limit the
/// reflex trips. Every arm's hard stops lie within a few degrees (or millimetres) of its
/// limits, so a margin above 1 rad (57°) or 1 m lets a joint pass its stop before the
/// reflex trips: no margin, a typo for "off" (leave the key out).
pub const POSITION_MARGIN: Range = Range::closed(0.0, 1.0, "rad or m").because(
    "beyond 1 rad or 1 m past its limit a joint has passed its hard stop; leave the key out for no reflex",
);
/// `control.limits.max_saturated_fraction`.
pub const SATURATED_FRACTION: Range = Range::closed(0.0, 1.0, "");
/// `control.limits.max_final_position_error` [m].
pub const FINAL_POSITION_ERROR: Range = Range::closed(0.0, 10.0, "m");
/// `control.limits.max_final_orientation_error` [rad] (π is the largest orientation error).
pub const FINAL_ORIENTATION_ERROR: Range = Range::closed(0.0, 3.2, "rad");

impl ControlConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self, s: &Scenario) -> Result<(), ConfigError> {
        s.range("control.rate_hz", self.rate_hz, CONTROL_RATE)?;
        let c = self;
        for (key, gain) in [("control.kp", &c.kp), ("control.kv", &c.kv)] {
            match gain {
                Gain::Uniform(k) => {
                    s.range(key, *k, GAIN)?;
                }
                Gain::Diagonal(k) => s.each(key, k, GAIN)?,
            }
        }
        s.range("control.damping", c.damping, DAMPING)?;
        if let Some(ns) = &c.null_space {
            if let Some(rest) = &ns.rest {
                s.joints("control.null_space.rest", rest)?;
            }
            s.range("control.null_space.kp", ns.kp, NULL_SPACE_GAIN)?;
            s.range("control.null_space.kd", ns.kd, NULL_SPACE_GAIN)?;
        }
        if let Some(v) = c.limits.velocity_scale {
            s.range("control.limits.velocity_scale", v, VELOCITY_SCALE)?;
        }
        if let Some(m) = c.limits.position_margin {
            s.range("control.limits.position_margin", m, POSITION_MARGIN)?;
        }
        for (key, value, range) in [
            (
                "control.limits.max_saturated_fraction",
                c.limits.max_saturated_fraction,
                SATURATED_FRACTION,
            ),
            (
                "control.limits.max_final_position_error",
                c.limits.max_final_position_error,
                FINAL_POSITION_ERROR,
            ),
            (
                "control.limits.max_final_orientation_error",
                c.limits.max_final_orientation_error,
                FINAL_ORIENTATION_ERROR,
            ),
            (
                "control.contact.max_force",
                c.contact.max_force,
                CONTACT_FORCE,
            ),
            (
                "control.contact.max_saturated_s",
                c.contact.max_saturated_s,
                CONTACT_SATURATED,
            ),
            (
                "control.contact.max_speed_scale",
                c.contact.max_speed_scale,
                CONTACT_SPEED_SCALE,
            ),
        ] {
            if let Some(v) = value {
                s.range(key, v, range)?;
            }
        }
        Ok(())
    }
}
