//! `[plant]`: how the simulated arm integrates and how it differs from the controller's
//! model (the declared mismatch).

use crate::check::Range;
use crate::{ConfigError, Scenario};
use serde::Deserialize;

/// How the simulated plant integrates.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Fourth-order Runge-Kutta.
    #[default]
    Rk4,
    /// Semi-implicit (symplectic) Euler, implicit in the joint losses.
    SemiImplicitEuler,
    /// Euler for the velocity (implicit in the joint losses), the trapezoidal rule for the
    /// position: one ABA call a step, first order.
    EulerTrapezoid,
    /// Newmark's linear-acceleration method, an Euler-trapezoid predictor and a corrector
    /// along the linearly varying acceleration: two ABA calls a step, second order; the
    /// documented fast choice for throughput runs and `rac sweep` (`docs/performance.md`).
    LinearAcceleration,
}

/// `[plant]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Physics rate [Hz]: the integrator's largest step is its inverse.
    pub physics_rate_hz: f64,
    /// Integrator.
    pub integrator: IntegratorKind,
    /// How the plant differs from the controller's model.
    pub mismatch: MismatchConfig,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            physics_rate_hz: 1000.0,
            integrator: IntegratorKind::Rk4,
            mismatch: MismatchConfig::default(),
        }
    }
}

/// `[plant.mismatch]`: all off by default.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MismatchConfig {
    /// Apply the URDF's joint damping and friction in the plant (the controller ignores them).
    pub joint_losses: bool,
    /// Factor on the plant's link masses.
    pub mass_scale: f64,
    /// Factor on the plant's link rotational inertias.
    pub inertia_scale: f64,
    /// Unmodelled payload at the tip [kg].
    pub payload_mass: f64,
    /// Its centre of mass in the tip frame [m].
    pub payload_com: [f64; 3],
    /// Standard deviation of the noise on measured q [rad or m].
    pub noise_q_std: f64,
    /// Standard deviation of the noise on measured q̇ [rad/s or m/s].
    pub noise_qd_std: f64,
    /// Seed of the noise.
    pub noise_seed: u64,
    /// Measurement delay [sensor samples] (control ticks in-process and whenever the plant's
    /// sensor runs at the control rate, its default).
    pub delay_ticks: usize,
}

impl Default for MismatchConfig {
    fn default() -> Self {
        Self {
            joint_losses: false,
            mass_scale: 1.0,
            inertia_scale: 1.0,
            payload_mass: 0.0,
            payload_com: [0.0; 3],
            noise_q_std: 0.0,
            noise_qd_std: 0.0,
            noise_seed: 1,
            delay_ticks: 0,
        }
    }
}

/// `plant.physics_rate_hz` [Hz]: the integrator's largest step is its inverse. An arm's
/// joint dynamics act within tens of milliseconds, so a step longer than 0.1 s (below
/// 10 Hz) simulates no arm; it is also the longest step MuJoCo takes (`mujoco.timestep`,
/// whose default is this rate's inverse), so every plant accepts the same rates.
pub const PHYSICS_RATE: Range = Range::closed(10.0, 20_000.0, "Hz");
/// `plant.mismatch.mass_scale` and `inertia_scale`.
pub const SCALE: Range = Range::closed(0.01, 100.0, "");
/// `plant.mismatch.payload_mass` [kg].
pub const PAYLOAD_MASS: Range = Range::closed(0.0, 1000.0, "kg");
/// Each coordinate of `plant.mismatch.payload_com` [m].
pub const PAYLOAD_COM: Range = Range::closed(-10.0, 10.0, "m");
/// `plant.mismatch.noise_q_std` [rad or m].
pub const NOISE_Q: Range = Range::closed(0.0, 0.1, "rad or m");
/// `plant.mismatch.noise_qd_std` [rad/s or m/s].
pub const NOISE_QD: Range = Range::closed(0.0, 1.0, "rad/s or m/s");
/// `plant.mismatch.delay_ticks`: at most this many samples.
pub const MAX_DELAY_TICKS: usize = 16;

impl PlantConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self, s: &Scenario) -> Result<(), ConfigError> {
        s.range("plant.physics_rate_hz", self.physics_rate_hz, PHYSICS_RATE)?;
        if self.physics_rate_hz < s.control.rate_hz {
            return Err(s.key("plant.physics_rate_hz").invalid(format!(
                "expected at least control.rate_hz = {} Hz (one physics step or more per control period), got {}",
                s.control.rate_hz, self.physics_rate_hz
            )))?;
        }
        let m = &self.mismatch;
        s.range("plant.mismatch.mass_scale", m.mass_scale, SCALE)?;
        s.range("plant.mismatch.inertia_scale", m.inertia_scale, SCALE)?;
        s.range("plant.mismatch.payload_mass", m.payload_mass, PAYLOAD_MASS)?;
        s.each("plant.mismatch.payload_com", &m.payload_com, PAYLOAD_COM)?;
        s.range("plant.mismatch.noise_q_std", m.noise_q_std, NOISE_Q)?;
        s.range("plant.mismatch.noise_qd_std", m.noise_qd_std, NOISE_QD)?;
        if m.delay_ticks > MAX_DELAY_TICKS {
            return Err(s.key("plant.mismatch.delay_ticks").invalid(format!(
                "expected at most {MAX_DELAY_TICKS} samples, got {}",
                m.delay_ticks
            )))?;
        }
        Ok(())
    }
}
