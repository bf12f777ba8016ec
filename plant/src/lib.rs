//! The plant: a simulated arm for the controller to drive.
//!
//! - [`aba`]: forward dynamics by the articulated-body algorithm, in link-local frames,
//!   independent of the controller's base-frame CRBA/RNEA;
//! - [`sim`]: fixed-step integration with zero-order-hold torques and joint losses;
//! - [`mismatch`], [`sensor`]: how the plant differs from the controller's model, and
//!   what its sensors report (delay, noise);
//! - [`arm`] (feature `std`): all of it built from a scenario file.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod aba;
#[cfg(feature = "std")]
pub mod arm;
pub mod mismatch;
pub mod sensor;
pub mod sim;
