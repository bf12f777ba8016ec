//! Any ros2_control arm in effort mode as a plant: the bridge between the controller's
//! protocol (iceoryx2, the shared plant side in the `plant` crate) and ROS 2, through
//! `ros2-client` (pure Rust, on RustDDS; no ROS installation needed). The how-to
//! (domain, topics, the robot's controllers, QoS, a checklist for a real arm) is
//! `ROS2.md` beside this crate.
//!
//! - [`msg`]: the ROS 2 message types (serde, XCDR1), for any crate that talks ROS 2;
//! - [`qos`]: the QoS of each topic and why;
//! - [`config`]: the bridge's settings file;
//! - [`gains`]: the safe behaviours' gains, stable at the joint-state rate;
//! - [`joints`]: the chain's joints picked by name out of a robot's joint states;
//! - [`link`]: the ROS 2 node, its receiver and writer threads;
//! - [`driver`]: [`Ros2Driver`], the [`plant::driver::Driver`] over them;
//! - [`bridge`]: `rac-ros2-bridge`, from its flags to its exit status.
#![warn(missing_docs)]

pub mod bridge;
pub mod config;
pub mod driver;
pub mod gains;
pub mod joints;
pub mod link;
pub mod msg;
pub mod qos;

pub use driver::Ros2Driver;
