//! The simulated arm: the plant model (the controller's chain with the declared
//! mismatch), articulated-body forward dynamics, a fixed-step integrator with a zero-order
//! hold on the torque, the sensor (delay, noise), and the arm as a [`Driver`](crate::driver::Driver).
//! `plant/SIMULATOR.md` states the physics.
//!
//! - [`aba`]: forward dynamics by the articulated-body algorithm, in the base frame;
//! - [`integrator`]: RK4 or semi-implicit Euler sub-steps, joint losses;
//! - [`mismatch`], [`sensor`]: how the plant differs from the controller's model, and what
//!   its sensors report;
//! - [`arm`]: all of it built from a scenario;
//! - [`driver`]: [`SimDriver`], the arm behind the driver boundary, with its safe modes.

pub mod aba;
pub mod arm;
pub mod driver;
pub mod integrator;
pub mod mismatch;
pub mod sensor;

pub use arm::SimulatedArm;
pub use driver::SimDriver;
