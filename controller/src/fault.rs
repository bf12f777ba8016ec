//! Real-time faults: small `Copy` values naming the reflex that fired (libfranka
//! style). A fault latches in the controller; only an explicit request clears it.

use protocol::controller_to_monitor::FaultCode;

/// Where in the control step a non-finite value appeared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub enum Stage {
    /// The desired motion at the requested time.
    Reference,
    /// FK, Jacobians or dynamics at the measured state.
    Model,
    /// The task-space acceleration command of the control law.
    Law,
    /// The damped least-squares solve for q̈*.
    Solve,
    /// The joint torques of eq 2.
    Torque,
}

/// A reason to stop driving the arm and command its safe state.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub enum Fault {
    /// A measured joint position or velocity is NaN or infinite.
    #[error("joint {joint}: measured position or velocity is not finite")]
    NonFiniteState {
        /// Joint index, base → tip from 0.
        joint: usize,
    },
    /// A value computed in the control step is NaN or infinite.
    #[error("non-finite value in the control step ({stage:?})")]
    NonFinite {
        /// Where it appeared.
        stage: Stage,
    },
    /// A joint moves faster than its limit allows.
    #[error("joint {joint}: velocity beyond its limit")]
    JointVelocityLimit {
        /// Joint index.
        joint: usize,
    },
    /// A joint is outside its position limits.
    #[error("joint {joint}: position outside its limits")]
    JointPositionLimit {
        /// Joint index.
        joint: usize,
    },
    /// The newest joint state is older than allowed.
    #[error("joint state is {age_us} µs old")]
    StaleState {
        /// Its age [µs].
        age_us: u64,
    },
    /// The plant flagged a fault of its own, fell back into its safe state, or never left
    /// it for us (the take-over time or the run ended first).
    #[error("the plant refuses our commands (its fault flags {flags:#x})")]
    PlantFault {
        /// The plant's fault bits.
        flags: u32,
    },
    /// The plant obeys another controller: another session than ours, or it applied a
    /// command we did not send.
    #[error("the plant obeys another controller (its session {session:#x})")]
    ForeignSession {
        /// The plant's session token.
        session: u64,
    },
    /// Another controller's claim of the offer we claimed was admitted: the plant's session
    /// carries our token but names another publisher as its holder (we lost the claim).
    #[error(
        "another controller claimed the plant's offer at the same time and the plant admitted it (session {session:#x}): this controller never commanded the arm"
    )]
    ClaimLost {
        /// The session token both claimed.
        session: u64,
    },
    /// A state stamped later than now: the plant's clock cannot be trusted.
    #[error("joint state stamped {ahead_us} µs in the future")]
    FutureState {
        /// How far ahead [µs].
        ahead_us: u64,
    },
    /// A measured value far beyond what the joint can do.
    #[error("joint {joint}: measured state implausible (q = {q}, q̇ = {qd}, far beyond its limits)")]
    ImplausibleState {
        /// Joint index.
        joint: usize,
        /// Its measured position [rad or m].
        q: f64,
        /// Its measured velocity [rad/s or m/s].
        qd: f64,
    },
    /// A state's sequence did not grow.
    #[error("joint state sequence {got} after {previous}")]
    StateSequence {
        /// The newest sequence seen before.
        previous: u64,
        /// This state's.
        got: u64,
    },
}

impl Fault {
    /// Its code on the wire ([`Telemetry::fault_code`](protocol::controller_to_monitor::Telemetry::fault_code)).
    #[must_use]
    pub const fn code(&self) -> FaultCode {
        match self {
            Self::NonFiniteState { .. } => FaultCode::NonFiniteState,
            Self::NonFinite { .. } => FaultCode::NonFinite,
            Self::JointVelocityLimit { .. } => FaultCode::JointVelocityLimit,
            Self::JointPositionLimit { .. } => FaultCode::JointPositionLimit,
            Self::StaleState { .. } => FaultCode::StaleState,
            Self::PlantFault { .. } => FaultCode::PlantFault,
            Self::ForeignSession { .. } => FaultCode::ForeignSession,
            Self::FutureState { .. } => FaultCode::FutureState,
            Self::ImplausibleState { .. } => FaultCode::ImplausibleState,
            Self::StateSequence { .. } => FaultCode::StateSequence,
            Self::ClaimLost { .. } => FaultCode::ClaimLost,
        }
    }
}
