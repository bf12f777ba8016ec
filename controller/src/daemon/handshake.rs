//! The handshake with the plant: wait for its robot description, and refuse a plant that
//! is not the robot the controller's chain describes (`protocol/RUNTIME.md`, "Start-up").

use super::config::Timing;
use protocol::ipc::{ControllerPorts, PortError};
use protocol::plant_to_controller::{DescriptionError, RobotDescription};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How a plant differs from what the controller expects (exit status 3).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Mismatch {
    /// Another protocol version.
    #[error(
        "protocol version {plant} (the controller speaks {})",
        protocol::PROTOCOL_VERSION
    )]
    Version {
        /// The plant's.
        plant: u32,
    },
    /// A description that does not hold together (names, hash, limits, rates).
    #[error("invalid robot description: {0}")]
    Description(DescriptionError),
    /// Another joint count.
    #[error("{plant} joints (the controller's chain has {chain})")]
    JointCount {
        /// The plant's.
        plant: u32,
        /// The chain's.
        chain: usize,
    },
    /// Another joint at an index.
    #[error(
        "joint {} is '{plant}' (the controller's chain has '{chain}'): the plant runs another robot or chain than the scenario's [robot]",
        joint + 1
    )]
    JointName {
        /// Index, base → tip from 0 (shown from 1).
        joint: usize,
        /// The plant's name.
        plant: String,
        /// The chain's.
        chain: String,
    },
    /// In lockstep, a sensor rate other than the control rate.
    #[error(
        "lockstep needs the plant's sensor rate ({plant_hz} Hz) to equal the control rate ({control_hz} Hz)"
    )]
    LockstepRate {
        /// The plant's sensor rate [Hz].
        plant_hz: f64,
        /// The scenario's control rate [Hz].
        control_hz: f64,
    },
    /// A joint state with another joint count than the handshake's.
    #[error("the plant's state has {state} joints, its description {described}")]
    StateJointCount {
        /// The state's.
        state: u32,
        /// The description's.
        described: usize,
    },
}

/// Why the handshake did not give a description.
#[derive(Debug)]
pub enum Wait {
    /// Stopped by a signal.
    Stopped,
    /// No description within the timeout.
    TimedOut,
    /// iceoryx2 failed.
    Port(PortError),
}

/// The plant's description, waiting up to `timeout` for it, or until `stop`.
///
/// # Errors
/// [`Wait`].
pub fn wait_for_plant(
    ports: &ControllerPorts,
    timeout: Duration,
    stop: &AtomicBool,
) -> Result<RobotDescription, Wait> {
    wait_for_plant_while(ports, timeout, stop, || {})
}

/// [`wait_for_plant`], calling `meanwhile` every 5 ms while it waits (the goal desk
/// refuses the requests that come before the loop runs).
///
/// # Errors
/// [`Wait`].
pub fn wait_for_plant_while(
    ports: &ControllerPorts,
    timeout: Duration,
    stop: &AtomicBool,
    mut meanwhile: impl FnMut(),
) -> Result<RobotDescription, Wait> {
    let end = Instant::now() + timeout;
    loop {
        if let Some(d) = ports.description().map_err(Wait::Port)? {
            return Ok(d);
        }
        if stop.load(Ordering::Relaxed) {
            return Err(Wait::Stopped);
        }
        if Instant::now() >= end {
            return Err(Wait::TimedOut);
        }
        meanwhile();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Refuses a plant whose protocol version, joint count or joint names differ from the
/// controller's chain `names`, or (lockstep) whose sensor rate is not `control_hz`.
///
/// # Errors
/// The first [`Mismatch`].
pub fn check_plant(
    d: &RobotDescription,
    names: &[String],
    timing: Timing,
    control_hz: f64,
) -> Result<(), Mismatch> {
    if d.protocol_version != protocol::PROTOCOL_VERSION {
        return Err(Mismatch::Version {
            plant: d.protocol_version,
        });
    }
    d.validate().map_err(Mismatch::Description)?;
    if d.joint_count as usize != names.len() {
        return Err(Mismatch::JointCount {
            plant: d.joint_count,
            chain: names.len(),
        });
    }
    for (joint, want) in names.iter().enumerate() {
        let got = d.joint_name(joint).unwrap_or("<invalid>");
        if got != want {
            return Err(Mismatch::JointName {
                joint,
                plant: got.to_owned(),
                chain: want.clone(),
            });
        }
    }
    if timing == Timing::Lockstep && (d.sensor_rate_hz - control_hz).abs() > 1e-9 * control_hz {
        return Err(Mismatch::LockstepRate {
            plant_hz: d.sensor_rate_hz,
            control_hz,
        });
    }
    Ok(())
}
