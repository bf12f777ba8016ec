//! [`SimDriver`]: the simulated arm ([`SimulatedArm`]) behind the [`Driver`] boundary, with
//! its safe modes implemented in the plant itself:
//!
//! - hold: τ = K_p·(q_entry − q) − K_d·q̇ + G(q),
//! - damp: τ = G(q) − K_d·q̇,
//!
//! ([`SafeBehaviour`]) with G(q) computed on the plant's OWN chain (the model with the
//! declared mass and payload mismatch: the plant knows what it carries), each torque
//! clamped to the joint's effort limit, and recomputed at every physics step. The gains
//! are [`SafeGains::scaled`] ([`crate::safe`] states them).

use crate::driver::{Clocking, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode};
use crate::safe::{EffortLimits, SafeBehaviour, SafeGains};
use crate::sim::arm::SimulatedArm;
use model::ArmState;
use nalgebra::SVector;
use scenario::{ConfigError, Scenario};

/// The simulated arm as a [`Driver`] ([`Clocking::Stepped`]).
#[derive(Clone, Debug)]
pub struct SimDriver<const N: usize> {
    arm: SimulatedArm<N>,
    info: DriverInfo<N>,
    safe: SafeBehaviour<N>,
    tau: SVector<f64, N>,
    applied: SVector<f64, N>,
    time_ns: u64,
}

impl<const N: usize> SimDriver<N> {
    /// The scenario's arm at its initial state, holding it, with [`SafeGains::scaled`] gains
    /// of the given stiffness and damping ratio on the plant's chain at the initial state.
    ///
    /// # Errors
    /// [`ConfigError`] if the scenario's chain or mismatch cannot be built.
    pub fn from_scenario(
        scenario: &Scenario,
        stiffness: f64,
        damping_ratio: f64,
    ) -> Result<Self, ConfigError> {
        let arm = SimulatedArm::<N>::from_scenario(scenario)?;
        let gains = SafeGains::scaled(arm.plant_chain(), &arm.truth().q, stiffness, damping_ratio);
        let info = DriverInfo {
            kind: DriverKind::Simulator,
            clocking: Clocking::Stepped {
                physics_rate_hz: scenario.plant.physics_rate_hz,
            },
            joint_names: scenario.chain.joint_names.clone(),
            limits: arm.plant_chain().limits(),
            safe_modes: vec![SafeMode::Hold, SafeMode::Damp],
            measures_torque: false,
        };
        Ok(Self::new(arm, info, gains))
    }

    /// A driver over `arm`, described by `info`, with safe-mode `gains`.
    #[must_use]
    pub fn new(arm: SimulatedArm<N>, info: DriverInfo<N>, gains: SafeGains<N>) -> Self {
        let effort = EffortLimits::from_limits(&arm.plant_chain().limits());
        let safe = SafeBehaviour::holding(gains, effort, &arm.truth().q);
        Self {
            arm,
            info,
            safe,
            tau: SVector::zeros(),
            applied: SVector::zeros(),
            time_ns: 0,
        }
    }

    /// The safe-mode gains.
    #[must_use]
    pub fn gains(&self) -> &SafeGains<N> {
        self.safe.gains()
    }

    /// The simulated arm.
    #[must_use]
    pub fn arm(&self) -> &SimulatedArm<N> {
        &self.arm
    }

    /// The torque of the current safe behaviour at the true state; `None` in torque mode.
    #[must_use]
    pub fn safe_torque(&self) -> Option<SVector<f64, N>> {
        let ArmState { q, qd } = *self.arm.truth();
        let chain = self.arm.plant_chain();
        self.safe.torque(&q, &qd, || {
            chain.dynamics(&chain.kinematics(&q)).gravity_torques()
        })
    }
}

impl<const N: usize> Driver<N> for SimDriver<N> {
    fn info(&self) -> &DriverInfo<N> {
        &self.info
    }

    fn read(&mut self) -> Reading<N> {
        Reading {
            measured: self.arm.measure(),
            actual: *self.arm.truth(),
            tau_measured: None,
            time_ns: self.time_ns,
        }
    }

    fn write(&mut self, tau: &SVector<f64, N>) -> Result<(), DriverFault> {
        self.safe.check_write()?;
        self.tau = *tau;
        Ok(())
    }

    fn enter_safe_mode(&mut self, mode: SafeMode) -> Result<(), DriverFault> {
        self.safe.enter(mode, &self.arm.truth().q);
        Ok(())
    }

    fn leave_safe_mode(&mut self) -> Result<(), DriverFault> {
        self.safe.leave();
        Ok(())
    }

    fn applied_torque(&self) -> Option<SVector<f64, N>> {
        Some(self.applied)
    }

    fn step(&mut self, duration: f64) -> Result<(), DriverFault> {
        if self.safe.is_torque() {
            // One call: exactly what the in-process closed loop does (`arm.advance(&tau, T)`).
            self.arm.advance(&self.tau, duration)?;
            self.applied = self.tau;
        } else {
            let h = self.arm.physics_step();
            let steps = libm::ceil(duration / h - 1e-9).max(1.0) as usize;
            let dt = duration / steps as f64;
            for i in 0..steps {
                let tau = self.safe_torque().unwrap_or(self.tau);
                self.arm.advance(&tau, dt)?;
                if i == 0 {
                    self.applied = tau;
                }
            }
        }
        self.time_ns += libm::round(duration * 1e9) as u64;
        Ok(())
    }
}
