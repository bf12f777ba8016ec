//! The plant: a simulated arm for the controller to drive.
//!
//! - [`aba`]: forward dynamics by the articulated-body algorithm, in link-local frames,
//!   independent of the controller's base-frame CRBA/RNEA.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod aba;
