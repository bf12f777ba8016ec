//! The robot model both sides stand on: unit dual quaternions and screws, rigid-body
//! inertia, the serial chain `Chain<N>`, its kinematics (FK, screw Jacobian, J̇q̇; eq
//! 18-21, 38 of Chandra et al., IFAC 2020) and dynamics (H, C·q̇, G; eq 1), and the
//! measured joint state. The controller steps on it, and the simulated plant integrates it.
//!
//! The core is `no_std` and allocation-free: fixed sizes through the joint count `N`.
//! Every pose, twist and Jacobian is in the chain's base frame B; SI units throughout.
//!
//! - [`udq`], [`screw`], [`inertia`]: dual quaternions, 6-D motion and force vectors,
//!   rigid-body inertia;
//! - [`chain`], [`kinematics`], [`dynamics`], [`terms`]: the chain and what is evaluated on
//!   it, [`ArmState`] the joint state it is evaluated at;
//! - [`number`]: numbers as refusals show them;
//! - with `std`: [`urdf`] (the chain between two links of a URDF file) and [`file`](mod@file) (the
//!   bounded read of a text file).
//!
//! The scenario file is the `scenario` crate's, the recording of a run the `record`
//! crate's; both stand on this one.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod chain;
pub mod dynamics;
#[cfg(feature = "std")]
pub mod file;
pub mod inertia;
pub mod kinematics;
pub mod number;
pub mod screw;
mod state;
pub mod terms;
pub mod udq;
#[cfg(feature = "std")]
pub mod urdf;

pub use chain::{Chain, Joint, JointKind, Limits, MAX_DOF, ModelError};
pub use state::ArmState;
