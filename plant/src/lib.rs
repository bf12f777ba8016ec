//! The plant side of the system: what every plant shares, and the simulated arm.
//!
//! - [`driver`]: the boundary between the robot side of a plant process (a simulator, a
//!   hardware bridge) and its protocol side;
//! - [`supervisor`], [`endpoint`] (feature `process`): the protocol side every plant
//!   shares: the safe-state rules and the command watchdog as a pure state machine, and
//!   the iceoryx2 endpoint with its real-time, lockstep and robot-clocked loops
//!   (`protocol/RUNTIME.md` is the contract);
//! - [`safe`]: the safe behaviours a plant computes itself (hold, damp), their gains and
//!   the effort limits;
//! - [`sim`]: the simulated arm: articulated-body forward dynamics in the base frame
//!   (its own recursions on the model's kinematics), integration with a
//!   zero-order hold, the declared model mismatch, the sensor, and its driver
//!   (`plant/SIMULATOR.md` states its physics);
//! - [`process`] (feature `process`): `rac-plant`, from its flags to its exit status, and
//!   what every plant process shares (flags, errors);
//! - [`stats`] (feature `process`): latency percentiles for the processes' reports.
//!
//! Hardware bridges are crates of their own beside this one (`plant/baxter`), on the same
//! driver boundary and protocol side.
#![warn(missing_docs)]

pub mod driver;
#[cfg(feature = "process")]
pub mod endpoint;
#[cfg(feature = "process")]
pub mod process;
pub mod safe;
pub mod sim;
#[cfg(feature = "process")]
pub mod stats;
#[cfg(feature = "process")]
pub mod supervisor;
