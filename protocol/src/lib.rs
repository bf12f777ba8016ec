//! What crosses the process boundary: the wire types between the plant (simulator or
//! hardware bridge), the controller daemon and the monitor, and the names of the iceoryx2
//! services that carry them.
//!
//! Modules are named by direction of traffic:
//!
//! | module | sender → receiver | types | when |
//! |---|---|---|---|
//! | [`plant_to_controller`] | plant → controller | [`JointState`], [`RobotDescription`] | every sensor period; once at start (handshake) |
//! | [`controller_to_plant`] | controller → plant | [`TorqueCommand`] | every control tick |
//! | [`controller_to_monitor`] | controller → monitor | [`Telemetry`], [`HistogramSnapshot`] | ≈ 10 Hz |
//! | [`client_to_controller`] | goal client → controller | [`GoalRequest`] | whenever a client sends a goal or a setpoint |
//! | [`controller_to_client`] | controller → goal clients | [`GoalStatus`] | each step of a goal's life |
//! | [`service`] | — | [`ServiceNames`], [`Topic`], event ids | set-up |
//!
//! [`JointState`]: plant_to_controller::JointState
//! [`RobotDescription`]: plant_to_controller::RobotDescription
//! [`TorqueCommand`]: controller_to_plant::TorqueCommand
//! [`Telemetry`]: controller_to_monitor::Telemetry
//! [`HistogramSnapshot`]: controller_to_monitor::HistogramSnapshot
//! [`GoalRequest`]: client_to_controller::GoalRequest
//! [`GoalStatus`]: controller_to_client::GoalStatus
//! [`ServiceNames`]: service::ServiceNames
//! [`Topic`]: service::Topic
//!
//! # Conventions (all wire types)
//! - **Units and frames**: SI units; joint-space quantities are per joint in the order of
//!   the chain (index 0 = joint nearest the base): positions in rad (revolute) or m
//!   (prismatic), velocities in rad/s or m/s, torques in N·m or N. Cartesian quantities are
//!   in the base frame of the controller's chain.
//! - **Fixed size**: arrays hold [`MAX_JOINTS`] entries; only the first `joint_count` are
//!   meaningful, the rest are 0.
//! - **Plain data**: `#[repr(C)]`, no pointers, no implicit padding (explicit `reserved`
//!   fields, always 0), and every bit pattern is a valid value: booleans and enums travel as
//!   `u32` (enums have checked conversions that refuse unknown values; 0 is never a valid
//!   enum value, so an unwritten, zeroed sample is refused rather than acted on), flags as
//!   `u32` bit sets. A receiver can always read a sample without undefined behaviour and
//!   then validate it.
//! - **Sequence numbers** start at 1 for each sender instance and grow by 1 per sample; 0
//!   means "none". They restart when a process restarts; the `*_instance` fields tell a
//!   restart apart from reordering.
//! - **Timestamps** (`timestamp_ns`) are the sender's `CLOCK_MONOTONIC` in nanoseconds,
//!   read just before publishing. Sender and receiver share one machine (shared memory), so
//!   `now − timestamp_ns` is the age of a sample.
//! - **Instance ids** are opaque nonzero `u64`s a process picks once at start (for example
//!   its `CLOCK_MONOTONIC` start time in ns, or that xor'ed with its pid), different for every
//!   start; 0 = unknown.
//! - **Construction**: every type has a `const fn zeroed()` (also its `Default`), so a daemon
//!   can `loan_uninit()` and `write_payload(T::zeroed())` (or `loan()`) without allocation,
//!   then fill the fields in place.
//!
//! # Versioning
//! Changing the layout, the meaning of a field, a unit, a flag bit or an enum value of any
//! wire type requires bumping [`PROTOCOL_VERSION`] **and** the `vN` in every
//! `#[type_name("rac::protocol::vN::…")]` (a test checks that they agree) **and** the numbers
//! in `tests/layout.rs` (which freezes every size and offset). Because the version is part of
//! the iceoryx2 type name, a controller and a plant of different protocol versions cannot even
//! open each other's services (`IncompatibleTypes`); the [`RobotDescription`] handshake
//! carries the version as well, for a readable error.
//!
//! [`RobotDescription`]: plant_to_controller::RobotDescription
//!
//! # iceoryx2
//! The types derive iceoryx2's `ZeroCopySend` through the two small crates it is made of
//! (`iceoryx2-bb-elementary-traits`, `#![no_std]` and dependency-free, and the proc-macro
//! `iceoryx2-bb-derive-macros`), so this crate stays `no_std` while std crates publish the
//! types with `iceoryx2::prelude::*` (same trait).
#![no_std]
#![warn(missing_docs)]

#[cfg(feature = "ipc")]
extern crate std;

mod flags;
mod wire_enum;

pub mod client_to_controller;
pub mod controller_to_client;
pub mod controller_to_monitor;
pub mod controller_to_plant;
pub mod hash;
#[cfg(feature = "ipc")]
pub mod ipc;
pub mod plant_to_controller;
pub mod service;

/// The largest number of joints a wire type can carry; samples are fixed-size.
pub const MAX_JOINTS: usize = 12;

/// The version of this protocol. Bump it (and the `vN` in the type names, and the layout
/// test) on any change of a wire type; see the crate docs, "Versioning".
pub const PROTOCOL_VERSION: u32 = 6;

/// A `u32` on the wire that does not name a value of the expected enum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} value {value} on the wire (protocol version {PROTOCOL_VERSION})")]
pub struct UnknownValue {
    /// Which enum was expected, e.g. `"TorqueCommand mode"`.
    pub what: &'static str,
    /// The value received.
    pub value: u32,
}

/// A joint count outside `1..=MAX_JOINTS`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("joint count {count} out of range 1..={MAX_JOINTS}")]
pub struct JointCountError {
    /// The joint count received.
    pub count: u32,
}

/// Checks a joint count from the wire: `Ok(n)` with `1 <= n <= MAX_JOINTS`.
///
/// # Errors
/// [`JointCountError`] if the count is 0 or exceeds [`MAX_JOINTS`].
pub const fn checked_joint_count(count: u32) -> Result<usize, JointCountError> {
    if count == 0 || count as usize > MAX_JOINTS {
        Err(JointCountError { count })
    } else {
        Ok(count as usize)
    }
}

/// True if the first `n` values (at most [`MAX_JOINTS`]) are finite.
pub(crate) fn all_finite(values: &[f64; MAX_JOINTS], n: usize) -> bool {
    values[..n.min(MAX_JOINTS)].iter().all(|v| v.is_finite())
}
