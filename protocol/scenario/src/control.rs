//! `[control]`: the control law, its gains and rate, the damped least-squares μ, the
//! posture task for redundant arms and the reflexes on the measured state.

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
}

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
/// `control.kp`, `control.kv` and the null-space gains [1/s², 1/s].
pub const GAIN: Range = Range::closed(0.0, 1e5, "");
/// `control.damping`: μ of the damped least-squares inverse.
pub const DAMPING: Range = Range::closed(0.0, 1.0, "");
/// `control.limits.velocity_scale`.
pub const VELOCITY_SCALE: Range = Range::above(0.0, 1e3, "");
/// `control.limits.position_margin` [rad or m].
pub const POSITION_MARGIN: Range = Range::closed(0.0, 1e3, "rad or m");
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
            for k in gain.vector().iter() {
                s.range(key, *k, GAIN)?;
            }
        }
        s.range("control.damping", c.damping, DAMPING)?;
        if let Some(ns) = &c.null_space {
            if let Some(rest) = &ns.rest {
                s.joints("control.null_space.rest", rest)?;
            }
            s.range("control.null_space.kp", ns.kp, GAIN)?;
            s.range("control.null_space.kd", ns.kd, GAIN)?;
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
        ] {
            if let Some(v) = value {
                s.range(key, v, range)?;
            }
        }
        Ok(())
    }
}
