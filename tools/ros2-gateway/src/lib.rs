//! The controller as a ROS 2 node: `rac-ros2-gateway` attaches to a running controller as
//! its monitors and goal clients do (iceoryx2: telemetry, goal statuses and the plant's
//! joint states as an observer; goal requests as one goal client) and speaks ROS 2 on the
//! other side, over `ros2-client` (pure Rust, RustDDS), so that the controller daemon
//! never links DDS. `plant/ros2/ROS2.md`, "The controller as a ROS 2 node", lists every
//! topic, message and QoS.
//!
//! - [`msg`]: the ROS 2 messages it adds to the bridge's ([`ros2_bridge::msg`]);
//! - [`qos`]: each topic's QoS and why;
//! - [`frames`]: the URDF's link frames at a measured q (`/tf`, the tip's pose);
//! - [`goals`]: ROS goal messages → goal requests, the frames they may be in;
//! - [`diag`]: the controller's telemetry → `/diagnostics`;
//! - [`node`]: the node, its loop, its flags and exit statuses.
#![warn(missing_docs)]

pub mod diag;
pub mod frames;
pub mod goals;
pub mod msg;
pub mod node;
pub mod qos;
