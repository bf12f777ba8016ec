//! Controller → plant: the [`TorqueCommand`], once per control tick.
//!
//! Service: [`Topic::TorqueCommand`](crate::service::Topic::TorqueCommand).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::flags::bit_flags;
use crate::{JointCountError, MAX_JOINTS, UnknownValue, checked_joint_count};

/// What the plant shall do with a [`TorqueCommand`] ([`TorqueCommand::mode`]).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Apply [`TorqueCommand::tau`].
    Torque = 1,
    /// Ignore `tau`; hold the current position with the plant's own joint PD (and gravity
    /// compensation), e.g. while the controller starts or idles. Not a fault: no safe state.
    Hold = 2,
    /// Enter the safe state (the controller faulted). Latches in the plant
    /// ([`FaultFlags::SAFE_STOP_REQUESTED`](crate::plant_to_controller::FaultFlags::SAFE_STOP_REQUESTED))
    /// until a later valid command sets [`CommandFlags::REQUEST_LEAVE_SAFE_STATE`].
    SafeStop = 3,
}

impl TryFrom<u32> for Mode {
    type Error = UnknownValue;

    /// Refuses every value but 1, 2, 3 (0 in particular: an unwritten command).
    fn try_from(value: u32) -> Result<Self, UnknownValue> {
        match value {
            1 => Ok(Self::Torque),
            2 => Ok(Self::Hold),
            3 => Ok(Self::SafeStop),
            _ => Err(UnknownValue {
                what: "TorqueCommand mode",
                value,
            }),
        }
    }
}

impl From<Mode> for u32 {
    fn from(mode: Mode) -> u32 {
        mode as u32
    }
}

bit_flags! {
    /// Requests that travel with a command ([`TorqueCommand::flags`]).
    pub struct CommandFlags: "rac::protocol::v6::CommandFlags" {
        /// Ask the plant to leave its safe state. The plant leaves it only on a fresh, valid
        /// [`Mode::Torque`] command that carries this flag; resuming commands alone never
        /// clear a fault. The controller sets it only while taking over after its own start
        /// (starting a controller is the operator's explicit request), never as a retry.
        const REQUEST_LEAVE_SAFE_STATE = 0;
    }
}

/// The joint torques for one control tick, controller → plant. Joint space, SI units;
/// entries `joint_count..MAX_JOINTS` are 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rac::protocol::v6::TorqueCommand")]
pub struct TorqueCommand {
    /// Sequence number of this command: 1, 2, … per controller instance; 0 = never written.
    pub sequence: u64,
    /// [`JointState::sequence`](crate::plant_to_controller::JointState::sequence) of the
    /// state this command was computed from; 0 = none (e.g. a `Hold` before the first
    /// state).
    pub state_sequence: u64,
    /// When the command was published: the controller's `CLOCK_MONOTONIC`, ns.
    pub timestamp_ns: u64,
    /// Instance id of the controller process (nonzero, new on every start); a change means
    /// the controller restarted and its sequence numbers restarted.
    pub controller_instance: u64,
    /// The session this command belongs to: the plant's
    /// [`JointState::session_offer`](crate::plant_to_controller::JointState::session_offer)
    /// when claiming, then the same token in every command of the session. The plant
    /// ignores (and counts) commands of any other session, instance or publisher.
    pub session: u64,
    /// Commanded joint torques τ, N·m (revolute) or N (prismatic); used only in
    /// [`Mode::Torque`].
    pub tau: [f64; MAX_JOINTS],
    /// Number of joints in use, `1..=MAX_JOINTS`; must equal the plant's.
    pub joint_count: u32,
    /// [`Mode`] as `u32`; read it with [`mode`](Self::mode), write it with
    /// [`set_mode`](Self::set_mode).
    pub mode: u32,
    /// Requests to the plant.
    pub flags: CommandFlags,
    /// Always 0 (keeps the layout free of implicit padding).
    pub reserved: u32,
}

impl TorqueCommand {
    /// All fields 0; note that mode 0 is refused by [`mode`](Self::mode).
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            sequence: 0,
            state_sequence: 0,
            timestamp_ns: 0,
            controller_instance: 0,
            session: 0,
            tau: [0.0; MAX_JOINTS],
            joint_count: 0,
            mode: 0,
            flags: CommandFlags::EMPTY,
            reserved: 0,
        }
    }

    /// The [`Mode`] of this command.
    ///
    /// # Errors
    /// [`UnknownValue`] for any `mode` that names no [`Mode`]; the plant then faults with
    /// [`FaultFlags::UNKNOWN_MODE`](crate::plant_to_controller::FaultFlags::UNKNOWN_MODE).
    pub fn mode(&self) -> Result<Mode, UnknownValue> {
        Mode::try_from(self.mode)
    }

    /// Sets `mode`.
    pub const fn set_mode(&mut self, mode: Mode) {
        self.mode = mode as u32;
    }

    /// [`joint_count`](Self::joint_count), checked to lie in `1..=MAX_JOINTS`.
    ///
    /// # Errors
    /// [`JointCountError`] if it does not.
    pub const fn checked_joint_count(&self) -> Result<usize, JointCountError> {
        checked_joint_count(self.joint_count)
    }

    /// True if the first `n` torques (at most [`MAX_JOINTS`]) are finite. Pass the plant's
    /// joint count, not the command's own `joint_count`.
    #[must_use]
    pub fn is_finite(&self, n: usize) -> bool {
        crate::all_finite(&self.tau, n)
    }

    /// True if the command asks the plant to leave its safe state.
    #[must_use]
    pub const fn requests_leave_safe_state(&self) -> bool {
        self.flags.contains(CommandFlags::REQUEST_LEAVE_SAFE_STATE)
    }
}

impl Default for TorqueCommand {
    fn default() -> Self {
        Self::zeroed()
    }
}
