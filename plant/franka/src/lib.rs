//! A Franka arm (FR3) as a plant: the bridge between the controller's protocol (iceoryx2,
//! the shared plant side in the `plant` crate) and the Franka Control Interface, through
//! franka-rs (a pure-Rust FCI client; its lib is named `franka`). The how-to, the tests'
//! simulator (franky-sim) and its Connect-reply fix are in `FRANKA.md` beside this crate.
//!
//! - [`driver`]: [`FrankaDriver`], the [`plant::driver::Driver`] over FCI at 1 kHz;
//! - [`config`]: the bridge's settings file;
//! - [`fault`]: the fault codes and their names (the robot's 41 error flags and the
//!   bridge's own);
//! - [`guard`]: the bound on every wait for the robot's answer (franka-rs has none);
//! - [`bridge`]: `rac-franka-bridge`, from its flags to its exit status.
#![warn(missing_docs)]

pub mod bridge;
pub mod config;
pub mod driver;
pub mod fault;
pub mod guard;

pub use driver::{BridgeError, FrankaDriver, Loss};
