//! The plant: a simulated arm for the controller to drive, and the plant process around it.
//!
//! - [`aba`]: forward dynamics by the articulated-body algorithm, in link-local frames,
//!   independent of the controller's base-frame CRBA/RNEA;
//! - [`sim`]: fixed-step integration with zero-order-hold torques and joint losses;
//! - [`mismatch`], [`sensor`]: how the plant differs from the controller's model, and
//!   what its sensors report (delay, noise);
//! - [`arm`] (feature `std`): all of it built from a scenario file;
//! - [`driver`], [`sim_driver`] (feature `std`): the driver boundary between the robot side
//!   and the protocol side of a plant process, and the simulated arm behind it;
//! - [`supervisor`], [`node`], [`record`] (feature `process`): the protocol side: the
//!   safe-state rules and watchdog, the iceoryx2 node with its real-time and lockstep
//!   loops, and the recording of a run (`protocol/RUNTIME.md` is the contract);
//! - [`ros`], [`baxter`] (feature `ros`): a small ROS 1 client, and Baxter over ROS as one
//!   more driver behind the same protocol side (`rac-baxter-bridge`), with a fake Baxter to
//!   test it against (`rac-fake-baxter`; the README).
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod aba;
#[cfg(feature = "std")]
pub mod arm;
#[cfg(feature = "ros")]
pub mod baxter;
#[cfg(feature = "std")]
pub mod driver;
pub mod mismatch;
#[cfg(feature = "process")]
pub mod node;
#[cfg(feature = "process")]
pub mod record;
#[cfg(feature = "ros")]
pub mod ros;
pub mod sensor;
pub mod sim;
#[cfg(feature = "std")]
pub mod sim_driver;
#[cfg(feature = "process")]
pub mod supervisor;
