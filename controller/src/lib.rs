//! Resolved-acceleration control of serial manipulators with unit dual quaternions
//! (Chandra, Corrales-Ramon, Mezouar, IFAC 2020).
//!
//! The core (everything but [`urdf`]) is `no_std` and allocation-free: fixed sizes
//! through the joint count `N` of [`model::Chain`]. Frames and units are stated on
//! every item; the base frame B and SI units throughout.
//!
//! - [`udq`], [`screw`], [`inertia`]: dual quaternions, 6-D motion and force vectors,
//!   rigid-body inertia;
//! - [`model`], [`kinematics`], [`dynamics`]: the chain, FK/J/J̇ (eq 18-21, 38), and
//!   H, C·q̇, G, τ (eq 1);
//! - [`trajectory`], [`law`], [`torque`], [`step`], [`fault`]: the desired motion, the
//!   coupled (eq 35) and decoupled (eq 39) laws, the torque law (eq 2) and the pure
//!   control step `Controller::step(state, t) -> Result<Command, Fault>`;
//! - [`urdf`], [`scenario`] (feature `std`): the chain between two links of a URDF file,
//!   and the TOML scenario files that configure a run;
//! - [`rt`], [`daemon`] (features `rt`, `daemon`): real-time plumbing and the controller
//!   daemon around the pure step.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

#[cfg(feature = "daemon")]
pub mod daemon;
pub mod dynamics;
pub mod fault;
pub mod inertia;
pub mod kinematics;
pub mod law;
pub mod model;
#[cfg(feature = "rt")]
pub mod rt;
#[cfg(feature = "std")]
pub mod scenario;
pub mod screw;
pub mod step;
pub mod terms;
pub mod torque;
pub mod trajectory;
pub mod udq;
#[cfg(feature = "std")]
pub mod urdf;
