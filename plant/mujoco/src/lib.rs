//! MuJoCo as a plant: the scenario's robot in MuJoCo 3.17 (through mujoco-rs) behind the
//! same driver boundary and protocol side as the project's simulator, so the controller
//! runs against it in real time, plant-clocked or lockstep without knowing the difference.
//!
//! - [`robot`] (feature `mujoco`): the scenario's URDF (or an MJCF) as a MuJoCo model,
//!   off-chain joints welded as the controller's model holds them, meshes dropped,
//!   the scene's boxes added, `[mujoco]`'s options applied;
//! - [`driver`] (feature `mujoco`): [`driver::MujocoDriver`], the robot behind
//!   `plant::driver::Driver`, with the simulator's zero-order hold and safe modes, joint
//!   stop and contact events;
//! - [`check`] (feature `mujoco`): MuJoCo's M, bias forces and tip pose against the model;
//! - [`process`] (feature `mujoco`): `rac-mujoco-plant`, from its flags to its exit status;
//! - [`render`] (feature `render`): offscreen pictures of a recorded run.
//!
//! The scenario's `[mujoco]` section is the `scenario` crate's (`scenario::mujoco`).
//! `MUJOCO.md` beside this crate says how to run any arm on it and what it adds.
#![warn(missing_docs)]

#[cfg(feature = "mujoco")]
pub mod check;
#[cfg(feature = "mujoco")]
pub mod driver;
#[cfg(feature = "mujoco")]
pub mod process;
#[cfg(feature = "render")]
pub mod render;
#[cfg(feature = "mujoco")]
pub mod robot;
