//! The measured state of an arm's joints, as the controller steps on it and a plant
//! reports it.

use nalgebra::SVector;

/// Positions and velocities of the N joints, base → tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState<const N: usize> {
    /// Positions [rad or m].
    pub q: SVector<f64, N>,
    /// Velocities [rad/s or m/s].
    pub qd: SVector<f64, N>,
}
