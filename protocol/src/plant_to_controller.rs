//! Plant (simulator or hardware bridge) → controller: the measured [`JointState`] every
//! sensor period, and the [`RobotDescription`] handshake once at start.
//!
//! Services: [`Topic::JointState`](crate::service::Topic::JointState) and
//! [`Topic::RobotDescription`](crate::service::Topic::RobotDescription).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::flags::bit_flags;
use crate::hash::{FNV1A_64_OFFSET, fnv1a_64_extend};
use crate::{JointCountError, MAX_JOINTS, PROTOCOL_VERSION, UnknownValue, checked_joint_count};

bit_flags! {
    /// What the plant is doing ([`JointState::status`]). The `SAFE_*` bits other than
    /// [`SAFE_STATE`](Self::SAFE_STATE) say which safe behaviour is active; exactly one of
    /// them is set while `SAFE_STATE` is.
    pub struct StatusFlags: "rac::protocol::v6::StatusFlags" {
        /// The plant is in its safe state: it ignores torque commands and applies its own
        /// safe behaviour. It enters it on a fault (see [`FaultFlags`]) or a
        /// [`Mode::SafeStop`](crate::controller_to_plant::Mode::SafeStop) command, and leaves it
        /// only when valid commands arrive again **and** one of them sets
        /// [`CommandFlags::REQUEST_LEAVE_SAFE_STATE`](crate::controller_to_plant::CommandFlags::REQUEST_LEAVE_SAFE_STATE).
        const SAFE_STATE = 0;
        /// Safe behaviour: hold the position at which the safe state was entered (the plant's
        /// own joint PD with gravity compensation).
        const SAFE_HOLD = 1;
        /// Safe behaviour: gravity compensation and joint damping to rest, τ = G(q) − D·q̇.
        const SAFE_DAMP = 2;
        /// The arm touches something this period (a simulator with contact, a robot that
        /// reports it): [`JointState::contact_force`] is the largest contact force.
        const CONTACT = 3;
        /// Lockstep: the plant advances one step per received command (simulated time, not
        /// wall time, see [`JointState::plant_time_ns`]).
        const LOCKSTEP = 4;
        /// The state comes from a simulator, not from hardware.
        const SIMULATED = 5;
        /// [`JointState::tau_measured`] holds measured joint torques; if clear it is all 0.
        const TORQUE_MEASURED = 6;
        /// The plant is applying a [`Mode::Hold`](crate::controller_to_plant::Mode::Hold)
        /// command (holding position on request, not as a fault reaction).
        const HOLDING = 7;
        /// Torque mode: no new command of the session was applied since the previous state,
        /// so the torque over the period this state ends was the previous command, held (a
        /// controller running at a divisor of the plant's sensor rate, such as 200 Hz on a
        /// 1 kHz robot, or an answer that came too late for its period). Never set before
        /// the session's first command, outside torque mode or in lockstep.
        const COMMAND_HELD = 8;
    }
}

bit_flags! {
    /// Why the plant entered its safe state ([`JointState::faults`]). Faults latch: the bits
    /// stay set until the plant leaves its safe state.
    pub struct FaultFlags: "rac::protocol::v6::FaultFlags" {
        /// No valid command arrived within the plant's command timeout (watchdog).
        const COMMAND_TIMEOUT = 0;
        /// A command held a NaN or infinite torque among its first `joint_count` entries.
        const NON_FINITE_COMMAND = 1;
        /// A joint left its position limits
        /// ([`RobotDescription::position_min`]/[`RobotDescription::position_max`]).
        const JOINT_LIMIT = 2;
        /// A joint exceeded its velocity limit ([`RobotDescription::velocity_max`]).
        const VELOCITY_LIMIT = 3;
        /// A command exceeded a joint's effort limit ([`RobotDescription::effort_max`]).
        const TORQUE_LIMIT = 4;
        /// A command carried an unknown [`Mode`](crate::controller_to_plant::Mode) value.
        const UNKNOWN_MODE = 5;
        /// A command's `joint_count` differed from the plant's.
        const JOINT_COUNT_MISMATCH = 6;
        /// A command's sequence number did not increase (same controller instance).
        const SEQUENCE_ERROR = 7;
        /// The plant's own state became non-finite (simulation diverged, sensor fault).
        const NON_FINITE_STATE = 8;
        /// The controller sent [`Mode::SafeStop`](crate::controller_to_plant::Mode::SafeStop).
        const SAFE_STOP_REQUESTED = 9;
        /// The hardware driver reported an error (hardware bridges).
        const DRIVER_ERROR = 10;
    }
}

/// The measured joint state, plant → controller, once per sensor period (in lockstep: once
/// per applied command). Joint space, SI units; entries `joint_count..MAX_JOINTS` are 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rac::protocol::v6::JointState")]
pub struct JointState {
    /// Sequence number of this sample: 1, 2, … per plant instance; 0 = never written.
    pub sequence: u64,
    /// When the sample was published: the plant's `CLOCK_MONOTONIC`, ns.
    pub timestamp_ns: u64,
    /// When the state was measured, on the plant's time base, ns: simulated time since the
    /// start of the simulation for the simulator (this is the time a lockstep controller
    /// steps with), the driver's measurement time for a hardware bridge (or `timestamp_ns`
    /// if the hardware gives none).
    pub plant_time_ns: u64,
    /// Instance id of the plant process ([`RobotDescription::instance_id`]); a change means
    /// the plant restarted (sequence numbers restart with it).
    pub plant_instance: u64,
    /// [`TorqueCommand::sequence`](crate::controller_to_plant::TorqueCommand::sequence) of
    /// the last command the plant applied before measuring this state; 0 = none yet. Only
    /// the session's controller's commands are ever applied.
    pub last_command_sequence: u64,
    /// The session the plant obeys: the token of the controller that claimed it (see
    /// [`session_offer`](Self::session_offer)); 0 = none, the plant waits for a controller.
    pub session: u64,
    /// While no session is open (`session` 0): the token a controller claims the plant
    /// with, by sending it in
    /// [`TorqueCommand::session`](crate::controller_to_plant::TorqueCommand::session) of a
    /// valid `Torque` command with `REQUEST_LEAVE_SAFE_STATE`. Nonzero, new for every
    /// session; 0 while a session is open.
    pub session_offer: u64,
    /// Commands the plant received and ignored because they were not the session's (from
    /// another publisher, instance or session) since it started.
    pub foreign_commands: u64,
    /// Who holds the session: the iceoryx2 `UniquePublisherId` (its 128-bit value, low 64
    /// bits first) of the `torque_command` publisher whose claim opened it, as iceoryx2's
    /// header of that claim gave it; `[0, 0]` while no session is open. A controller that
    /// claimed the offer but does not find its own publisher's id here lost the claim to
    /// another publisher.
    pub session_holder: [u64; 2],
    /// With [`StatusFlags::CONTACT`]: the largest contact force on the arm over the period
    /// this state ends, N; otherwise 0.
    pub contact_force: f64,
    /// Joint positions q, rad (revolute) or m (prismatic).
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities q̇, rad/s or m/s.
    pub qd: [f64; MAX_JOINTS],
    /// Measured joint torques, N·m or N; valid only with [`StatusFlags::TORQUE_MEASURED`],
    /// otherwise 0.
    pub tau_measured: [f64; MAX_JOINTS],
    /// Number of joints in use, `1..=MAX_JOINTS`.
    pub joint_count: u32,
    /// What the plant is doing.
    pub status: StatusFlags,
    /// Latched faults that put the plant in its safe state; empty when not in it.
    pub faults: FaultFlags,
    /// Always 0 (keeps the layout free of implicit padding).
    pub reserved: u32,
}

impl JointState {
    /// All fields 0 (sequence 0 = "never written").
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            sequence: 0,
            timestamp_ns: 0,
            plant_time_ns: 0,
            plant_instance: 0,
            last_command_sequence: 0,
            session: 0,
            session_offer: 0,
            foreign_commands: 0,
            session_holder: [0; 2],
            contact_force: 0.0,
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
            tau_measured: [0.0; MAX_JOINTS],
            joint_count: 0,
            status: StatusFlags::EMPTY,
            faults: FaultFlags::EMPTY,
            reserved: 0,
        }
    }

    /// [`joint_count`](Self::joint_count), checked to lie in `1..=MAX_JOINTS`.
    ///
    /// # Errors
    /// [`JointCountError`] if it does not.
    pub const fn checked_joint_count(&self) -> Result<usize, JointCountError> {
        checked_joint_count(self.joint_count)
    }

    /// True if the first `n` entries (at most [`MAX_JOINTS`]) of `q`, `qd` and, with
    /// [`StatusFlags::TORQUE_MEASURED`], `tau_measured` are finite. Pass the joint count
    /// agreed in the handshake, not the sample's own `joint_count`.
    #[must_use]
    pub fn is_finite(&self, n: usize) -> bool {
        crate::all_finite(&self.q, n)
            && crate::all_finite(&self.qd, n)
            && (!self.has_measured_torque() || crate::all_finite(&self.tau_measured, n))
    }

    /// [`session_holder`](Self::session_holder) as the publisher id's 128-bit value.
    #[must_use]
    pub const fn session_holder(&self) -> u128 {
        (self.session_holder[0] as u128) | ((self.session_holder[1] as u128) << 64)
    }

    /// Sets [`session_holder`](Self::session_holder) from a publisher id's 128-bit value.
    pub const fn set_session_holder(&mut self, publisher: u128) {
        self.session_holder = [publisher as u64, (publisher >> 64) as u64];
    }

    /// True if [`tau_measured`](Self::tau_measured) is valid.
    #[must_use]
    pub const fn has_measured_torque(&self) -> bool {
        self.status.contains(StatusFlags::TORQUE_MEASURED)
    }
}

impl Default for JointState {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// What kind of process the plant is ([`RobotDescription::plant_kind`]).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlantKind {
    /// The articulated-body simulator of the `plant` crate.
    Simulator = 1,
    /// A bridge to real hardware.
    HardwareBridge = 2,
}

impl TryFrom<u32> for PlantKind {
    type Error = UnknownValue;

    fn try_from(value: u32) -> Result<Self, UnknownValue> {
        match value {
            1 => Ok(Self::Simulator),
            2 => Ok(Self::HardwareBridge),
            _ => Err(UnknownValue {
                what: "RobotDescription plant_kind",
                value,
            }),
        }
    }
}

impl From<PlantKind> for u32 {
    fn from(kind: PlantKind) -> u32 {
        kind as u32
    }
}

/// Bytes per joint name in [`RobotDescription::joint_names`]: UTF-8, NUL-padded, not
/// necessarily NUL-terminated (a name may use all of them). 64 rather than 32 so that
/// prefixed ROS names (`robot1/left_arm_shoulder_pan_joint`) fit.
pub const JOINT_NAME_CAPACITY: usize = 64;

/// A joint name that cannot be stored in or read from a [`RobotDescription`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum JointNameError {
    /// The number of names is not in `1..=MAX_JOINTS`.
    #[error("{0}")]
    Count(#[from] JointCountError),
    /// The index is not below the joint count.
    #[error("joint index {index} out of range (joint count {joint_count})")]
    IndexOutOfRange {
        /// Requested joint index.
        index: usize,
        /// Joint count of the description.
        joint_count: u32,
    },
    /// Empty name.
    #[error("joint {index}: empty name")]
    Empty {
        /// Joint index.
        index: usize,
    },
    /// The name is longer than [`JOINT_NAME_CAPACITY`] bytes.
    #[error("joint {index}: name is {len} bytes, at most {JOINT_NAME_CAPACITY} fit")]
    TooLong {
        /// Joint index.
        index: usize,
        /// Length of the name in bytes (UTF-8).
        len: usize,
    },
    /// The name contains a NUL character.
    #[error("joint {index}: name contains a NUL character")]
    ContainsNul {
        /// Joint index.
        index: usize,
    },
    /// The stored bytes are not UTF-8.
    #[error("joint {index}: stored name is not valid UTF-8")]
    InvalidUtf8 {
        /// Joint index.
        index: usize,
    },
}

/// The handshake, plant → controller, published once at start (history 1, see
/// [`service`](crate::service)): which robot the plant drives, its limits and rates. The
/// controller checks it ([`validate`](Self::validate), then the names hash against its own
/// model) before it sends a single torque.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rac::protocol::v6::RobotDescription")]
pub struct RobotDescription {
    /// [`PROTOCOL_VERSION`] of the plant.
    pub protocol_version: u32,
    /// Number of joints, `1..=MAX_JOINTS`.
    pub joint_count: u32,
    /// [`PlantKind`] as `u32`; read it with [`plant_kind`](Self::plant_kind).
    pub plant_kind: u32,
    /// Always 0 (keeps the layout free of implicit padding).
    pub reserved: u32,
    /// Instance id of the plant process (nonzero, new on every start); repeated in every
    /// [`JointState::plant_instance`], so the controller can tell a restarted plant.
    pub instance_id: u64,
    /// [`joint_names_hash`](crate::hash::joint_names_hash) of the first `joint_count`
    /// names of [`joint_names`](Self::joint_names).
    pub joint_names_hash: u64,
    /// Rate at which the plant integrates its dynamics (simulator) or runs its driver loop
    /// (hardware), Hz.
    pub physics_rate_hz: f64,
    /// Rate at which the plant publishes [`JointState`], Hz (in lockstep: per simulated
    /// second).
    pub sensor_rate_hz: f64,
    /// Lower position limit per joint, rad or m; `-inf` if none (continuous joint).
    pub position_min: [f64; MAX_JOINTS],
    /// Upper position limit per joint, rad or m; `+inf` if none.
    pub position_max: [f64; MAX_JOINTS],
    /// Velocity limit per joint (|q̇| ≤ limit), rad/s or m/s, > 0; `+inf` if none.
    pub velocity_max: [f64; MAX_JOINTS],
    /// Effort limit per joint (|τ| ≤ limit), N·m or N, > 0; `+inf` if none.
    pub effort_max: [f64; MAX_JOINTS],
    /// Joint names in chain order (base first), UTF-8, NUL-padded; use
    /// [`set_joint_names`](Self::set_joint_names) and [`joint_name`](Self::joint_name).
    pub joint_names: [[u8; JOINT_NAME_CAPACITY]; MAX_JOINTS],
}

impl RobotDescription {
    /// All fields 0 (`protocol_version` 0 is refused by [`validate`](Self::validate)).
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            protocol_version: 0,
            joint_count: 0,
            plant_kind: 0,
            reserved: 0,
            instance_id: 0,
            joint_names_hash: 0,
            physics_rate_hz: 0.0,
            sensor_rate_hz: 0.0,
            position_min: [0.0; MAX_JOINTS],
            position_max: [0.0; MAX_JOINTS],
            velocity_max: [0.0; MAX_JOINTS],
            effort_max: [0.0; MAX_JOINTS],
            joint_names: [[0; JOINT_NAME_CAPACITY]; MAX_JOINTS],
        }
    }

    /// [`zeroed`](Self::zeroed) with `protocol_version` = [`PROTOCOL_VERSION`].
    #[must_use]
    pub const fn new() -> Self {
        let mut d = Self::zeroed();
        d.protocol_version = PROTOCOL_VERSION;
        d
    }

    /// [`PlantKind`] of the plant.
    ///
    /// # Errors
    /// [`UnknownValue`] if `plant_kind` names none.
    pub fn plant_kind(&self) -> Result<PlantKind, UnknownValue> {
        PlantKind::try_from(self.plant_kind)
    }

    /// Sets `joint_count`, the names (clearing unused slots) and `joint_names_hash`
    /// together. On error `self` is unchanged.
    ///
    /// # Errors
    /// [`JointNameError`] if there are 0 or more than [`MAX_JOINTS`] names, or a name is
    /// empty, longer than [`JOINT_NAME_CAPACITY`] bytes or contains NUL.
    pub fn set_joint_names(&mut self, names: &[&str]) -> Result<(), JointNameError> {
        let count = u32::try_from(names.len()).unwrap_or(u32::MAX);
        checked_joint_count(count)?;
        let mut slots = [[0u8; JOINT_NAME_CAPACITY]; MAX_JOINTS];
        for (index, (name, slot)) in names.iter().zip(slots.iter_mut()).enumerate() {
            let bytes = name.as_bytes();
            if bytes.is_empty() {
                return Err(JointNameError::Empty { index });
            }
            if bytes.len() > JOINT_NAME_CAPACITY {
                return Err(JointNameError::TooLong {
                    index,
                    len: bytes.len(),
                });
            }
            if bytes.contains(&0) {
                return Err(JointNameError::ContainsNul { index });
            }
            slot[..bytes.len()].copy_from_slice(bytes);
        }
        self.joint_count = count;
        self.joint_names = slots;
        self.joint_names_hash = crate::hash::joint_names_hash(names);
        Ok(())
    }

    /// The name of joint `index` (`< joint_count`).
    ///
    /// # Errors
    /// [`JointNameError`] if the joint count is invalid, the index is out of range, or the
    /// stored name is empty or not UTF-8.
    pub fn joint_name(&self, index: usize) -> Result<&str, JointNameError> {
        let count = checked_joint_count(self.joint_count)?;
        if index >= count {
            return Err(JointNameError::IndexOutOfRange {
                index,
                joint_count: self.joint_count,
            });
        }
        let slot = &self.joint_names[index];
        let len = slot
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(JOINT_NAME_CAPACITY);
        if len == 0 {
            return Err(JointNameError::Empty { index });
        }
        core::str::from_utf8(&slot[..len]).map_err(|_| JointNameError::InvalidUtf8 { index })
    }

    /// The names hash recomputed from the stored names (compare with
    /// [`joint_names_hash`](Self::joint_names_hash)).
    ///
    /// # Errors
    /// As [`joint_name`](Self::joint_name).
    pub fn compute_joint_names_hash(&self) -> Result<u64, JointNameError> {
        let count = checked_joint_count(self.joint_count)?;
        let mut state = FNV1A_64_OFFSET;
        for index in 0..count {
            state = fnv1a_64_extend(state, self.joint_name(index)?.as_bytes());
            state = fnv1a_64_extend(state, &[0]);
        }
        Ok(state)
    }

    /// Checks everything the description can check on its own: protocol version, joint
    /// count, plant kind, names and their hash, limits (min ≤ max, no NaN, velocity and
    /// effort limits > 0) and rates (finite, > 0). Whether it is the *right* robot is the
    /// controller's comparison of `joint_names_hash` with its model's.
    ///
    /// # Errors
    /// The first [`DescriptionError`] found.
    pub fn validate(&self) -> Result<(), DescriptionError> {
        if self.protocol_version != PROTOCOL_VERSION {
            return Err(DescriptionError::Version {
                found: self.protocol_version,
            });
        }
        let count = checked_joint_count(self.joint_count)?;
        self.plant_kind()?;
        let computed = self.compute_joint_names_hash()?;
        if computed != self.joint_names_hash {
            return Err(DescriptionError::NamesHash {
                stored: self.joint_names_hash,
                computed,
            });
        }
        for joint in 0..count {
            let (min, max) = (self.position_min[joint], self.position_max[joint]);
            if min.is_nan() || max.is_nan() || min > max {
                return Err(DescriptionError::PositionLimits { joint, min, max });
            }
            let velocity = self.velocity_max[joint];
            if velocity.is_nan() || velocity <= 0.0 {
                return Err(DescriptionError::VelocityLimit {
                    joint,
                    value: velocity,
                });
            }
            let effort = self.effort_max[joint];
            if effort.is_nan() || effort <= 0.0 {
                return Err(DescriptionError::EffortLimit {
                    joint,
                    value: effort,
                });
            }
        }
        for (what, value) in [
            ("physics_rate_hz", self.physics_rate_hz),
            ("sensor_rate_hz", self.sensor_rate_hz),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DescriptionError::Rate { what, value });
            }
        }
        Ok(())
    }
}

impl Default for RobotDescription {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// A [`RobotDescription`] that fails [`RobotDescription::validate`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DescriptionError {
    /// The plant speaks another protocol version.
    #[error("plant speaks protocol version {found}, this build speaks {PROTOCOL_VERSION}")]
    Version {
        /// The plant's version.
        found: u32,
    },
    /// Invalid joint count.
    #[error("robot description: {0}")]
    JointCount(#[from] JointCountError),
    /// Unknown plant kind.
    #[error("robot description: {0}")]
    PlantKind(#[from] UnknownValue),
    /// Invalid joint name.
    #[error("robot description: {0}")]
    JointName(#[from] JointNameError),
    /// The stored hash does not match the stored names.
    #[error(
        "robot description: joint_names_hash {stored:#018x} does not match the names ({computed:#018x})"
    )]
    NamesHash {
        /// `joint_names_hash` as received.
        stored: u64,
        /// Hash of the received names.
        computed: u64,
    },
    /// Position limits with min > max or NaN.
    #[error("robot description: joint {joint}: position limits [{min}, {max}] are not ordered")]
    PositionLimits {
        /// Joint index.
        joint: usize,
        /// `position_min[joint]`.
        min: f64,
        /// `position_max[joint]`.
        max: f64,
    },
    /// Velocity limit not > 0.
    #[error("robot description: joint {joint}: velocity limit {value} must be > 0")]
    VelocityLimit {
        /// Joint index.
        joint: usize,
        /// `velocity_max[joint]`.
        value: f64,
    },
    /// Effort limit not > 0.
    #[error("robot description: joint {joint}: effort limit {value} must be > 0")]
    EffortLimit {
        /// Joint index.
        joint: usize,
        /// `effort_max[joint]`.
        value: f64,
    },
    /// A rate that is not finite and > 0.
    #[error("robot description: {what} = {value} must be finite and > 0")]
    Rate {
        /// Field name.
        what: &'static str,
        /// Its value.
        value: f64,
    },
}
