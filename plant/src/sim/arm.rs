//! The simulated arm of a scenario: the plant model with its declared mismatch, the
//! integrator and the sensor, as the in-process simulation and the plant process use it.

use crate::sim::integrator::{Integrator, JointLosses, SimError, Simulator};
use crate::sim::mismatch::{BodyMismatch, Payload};
use crate::sim::sensor::{Noise, Sensor};
use model::{ArmState, Chain};
use nalgebra::{SVector, Vector3};
use scenario::IntegratorKind;
use scenario::{ConfigError, Scenario};

/// A simulated arm with sensors.
#[derive(Clone, Debug)]
pub struct SimulatedArm<const N: usize> {
    sim: Simulator<N>,
    sensor: Sensor<N>,
    plant: Chain<N>,
    physics_step: f64,
}

impl<const N: usize> SimulatedArm<N> {
    /// The arm of scenario `s` (its `[plant]` section), at the initial state.
    ///
    /// # Errors
    /// [`ConfigError`] if the chain or the mismatch cannot be built.
    pub fn from_scenario(s: &Scenario) -> Result<Self, ConfigError> {
        let p = &s.plant;
        let model = s.chain::<N>()?;
        let m = &p.mismatch;
        let bodies = BodyMismatch {
            mass_scale: m.mass_scale,
            inertia_scale: m.inertia_scale,
            payload: (m.payload_mass > 0.0).then(|| Payload {
                mass: m.payload_mass,
                com: Vector3::from(m.payload_com),
            }),
        };
        let plant = bodies
            .apply(&model)
            .map_err(|e| s.key("plant.mismatch").invalid(e.to_string()))?;
        let losses = if m.joint_losses {
            JointLosses::from_urdf(&model)
        } else {
            JointLosses::none()
        };
        let integrator = match p.integrator {
            IntegratorKind::Rk4 => Integrator::Rk4,
            IntegratorKind::SemiImplicitEuler => Integrator::SemiImplicitEuler,
            IntegratorKind::EulerTrapezoid => Integrator::EulerTrapezoid,
            IntegratorKind::LinearAcceleration => Integrator::LinearAcceleration,
        };
        let noisy = m.noise_q_std > 0.0 || m.noise_qd_std > 0.0;
        let noise = noisy.then_some(Noise {
            q_std: m.noise_q_std,
            qd_std: m.noise_qd_std,
            seed: m.noise_seed,
        });
        let physics_step = 1.0 / p.physics_rate_hz;
        Ok(Self {
            sim: Simulator::new(&plant, losses, integrator, physics_step, s.initial_state()),
            sensor: Sensor::new(noise, m.delay_ticks),
            plant,
            physics_step,
        })
    }

    /// One sensor reading of the current state (call once per sensor tick).
    pub fn measure(&mut self) -> ArmState<N> {
        self.sensor.measure(self.sim.state())
    }

    /// The true state.
    #[must_use]
    pub fn truth(&self) -> &ArmState<N> {
        self.sim.state()
    }

    /// The plant's own chain: the model's with the declared mismatch (scaled bodies,
    /// payload) applied, as the simulation integrates it. Joint losses are not part of it.
    #[must_use]
    pub fn plant_chain(&self) -> &Chain<N> {
        &self.plant
    }

    /// The integrator's largest step [s] (the inverse of `plant.physics_rate_hz`).
    #[must_use]
    pub fn physics_step(&self) -> f64 {
        self.physics_step
    }

    /// Simulated time [s].
    #[must_use]
    pub fn time(&self) -> f64 {
        self.sim.time()
    }

    /// Applies τ for `duration` [s] (zero-order hold).
    pub fn advance(&mut self, tau: &SVector<f64, N>, duration: f64) -> Result<(), SimError> {
        self.sim.advance(tau, duration)
    }
}
