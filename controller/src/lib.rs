//! Resolved-acceleration control of serial manipulators with unit dual quaternions
//! (Chandra, Corrales-Ramon, Mezouar, IFAC 2020), on the robot model of the `model` crate.
//!
//! The core is `no_std` and allocation-free: fixed sizes through the joint count `N` of
//! `model::Chain`. Frames and units are stated on every item; the base frame B and SI units
//! throughout.
//!
//! - [`trajectory`]: the desired tip motion (the paper's screw motion, a hold, a planned
//!   motion or a streamed reference);
//! - [`plan`]: the screw-motion planner for goals given at run time (screw interpolation,
//!   jerk-limited time-optimal profiles from rsruckig, stop and preemption, waypoints,
//!   streamed setpoints, refusals before the arm moves);
//! - [`goal`]: goals given at run time on the control loop's side: the resolved request
//!   the loop applies, and the executor that applies it to the trajectory at a tick;
//! - [`law`]: the coupled law (eq 35) and the decoupled law (eq 39), task-space
//!   accelerations from pose and twist errors;
//! - [`torque`]: the torque law (eq 2) with damped least squares, a null-space posture task
//!   and saturation at the effort limits;
//! - [`step`]: the pure control step `Controller::step(state, t) -> Result<Command, Fault>`;
//! - [`fault`]: the real-time faults that latch;
//! - [`metrics`]: Table 1's measures (RMSE and standard deviation of the tracking errors),
//!   live and on recorded runs alike;
//! - [`scenario`], [`record`] (feature `std`): the scenario's `[control]` and
//!   `[trajectory]` sections, and a tick as a row of the run's time series;
//! - [`daemon`] (feature `daemon`): the real-time controller daemon around the pure step.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

#[cfg(feature = "daemon")]
pub mod daemon;
pub mod fault;
pub mod goal;
pub mod law;
pub mod metrics;
pub mod plan;
#[cfg(feature = "std")]
pub mod record;
#[cfg(feature = "std")]
pub mod scenario;
pub mod step;
pub mod torque;
pub mod trajectory;
