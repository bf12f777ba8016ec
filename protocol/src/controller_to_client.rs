//! Controller → goal clients: a [`GoalStatus`] for every step of every goal's life
//! (accepted or rejected, active with its progress, and how it ended), naming the goal by
//! its client instance and id. Every client sees every status (one topic) and picks its
//! own by `client_instance`.
//!
//! Service: [`Topic::GoalStatus`](crate::service::Topic::GoalStatus).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::UnknownValue;
use crate::wire_enum::wire_enum;

/// Bytes of [`GoalStatus::message`].
pub const MESSAGE_CAPACITY: usize = 160;

wire_enum! {
    /// Where a goal is in its life ([`GoalStatus::state`]). `Rejected`, `Reached`,
    /// `Preempted`, `Canceled` and `Aborted` are final: no later status names the goal.
    pub enum GoalState: "GoalStatus state" {
        /// Checked and handed to the control loop (not moving yet).
        Accepted = 1,
        /// Refused before the arm moved, with a reason (final).
        Rejected = 2,
        /// The control loop follows it: progress and remaining time.
        Active = 3,
        /// The planned motion ended: the reference is at the goal, at rest (final).
        Reached = 4,
        /// A newer goal replaced it before it was reached (final).
        Preempted = 5,
        /// A stop, hold or cancel ended it (final).
        Canceled = 6,
        /// It ended without being reached, with a reason: a fault, the controller's end, a
        /// stream's timeout (final).
        Aborted = 7,
        /// One setpoint of a stream was refused, with a reason; the stream goes on.
        SetpointRefused = 8,
    }
}

impl GoalState {
    /// True for the states after which no status names the goal.
    #[must_use]
    pub const fn is_final(self) -> bool {
        matches!(
            self,
            Self::Rejected | Self::Reached | Self::Preempted | Self::Canceled | Self::Aborted
        )
    }
}

wire_enum! {
    /// Why a goal was rejected or aborted, or a setpoint refused ([`GoalStatus::reason`];
    /// 0 = none). Codes 1-13 are the planner's refusals, the same numbers as the
    /// controller's `plan::Refusal::code`. The meaning of [`GoalStatus::value`],
    /// [`lower`](GoalStatus::lower), [`upper`](GoalStatus::upper) and
    /// [`index`](GoalStatus::index) per code is in `protocol/RUNTIME.md`, "Goals".
    pub enum ReasonCode: "GoalStatus reason" {
        /// A value is NaN or infinite.
        NotFinite = 1,
        /// The quaternion's norm is not 1 within 1e-6.
        NotUnitQuaternion = 2,
        /// A limit is 0 or negative.
        LimitNotPositive = 3,
        /// A limit is above the controller's maximum.
        LimitAboveMaximum = 4,
        /// The goal's position is outside the workspace box.
        OutsideWorkspace = 5,
        /// A duration is negative.
        DurationNotPositive = 6,
        /// A duration is shorter than the limits allow.
        DurationTooShort = 7,
        /// Following the path, a joint would leave its position limits.
        JointPositionLimit = 8,
        /// Following the path, a joint would exceed its velocity limit.
        JointVelocityLimit = 9,
        /// The arm cannot follow the path (out of reach, a singularity).
        Unreachable = 10,
        /// The plan's queue is full.
        QueueFull = 11,
        /// No time scaling was found.
        ProfileFailed = 12,
        /// The request's time is before the plan's last change.
        TimeBackwards = 13,
        /// The controller's goal queue is full: too many requests at once.
        Busy = 14,
        /// A newer goal of the same batch replaced it before it was checked.
        Superseded = 15,
        /// Requests of this client were lost (a gap in its sequence numbers).
        RequestsLost = 16,
        /// The scenario accepts no goals (`goals.accept = false`).
        GoalsDisabled = 17,
        /// An integer field does not make a request (an unknown kind or frame, a zero id, a
        /// pose count or flags the kind does not take, a sequence that did not grow).
        InvalidRequest = 18,
        /// The controller is not running its loop (not started yet, faulted, stopping).
        NotRunning = 19,
        /// The request names another controller instance.
        OtherController = 20,
        /// A cancel names a goal that is not moving or queued.
        UnknownGoal = 21,
        /// The goal id was used before by the same client.
        DuplicateGoal = 22,
        /// A stream had no setpoint for the stream timeout: the arm holds its last pose.
        StreamTimeout = 23,
        /// The controller faulted (the arm is in its safe state).
        ControllerFault = 24,
        /// The controller stopped (a signal, its duration, a lost plant).
        ControllerStopped = 25,
        /// When the goal's motion ended, the tip was further from it than the goal
        /// tolerance (`goals.tolerance`): held back (an obstacle, a contact) or off its model.
        GoalTolerance = 26,
    }
}

/// One step of a goal's life, controller → clients.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rac::protocol::v6::GoalStatus")]
pub struct GoalStatus {
    /// 1, 2, … per controller instance.
    pub sequence: u64,
    /// When it was published: the controller's `CLOCK_MONOTONIC`, ns.
    pub timestamp_ns: u64,
    /// The controller's instance id (as in its telemetry).
    pub controller_instance: u64,
    /// The goal's client instance.
    pub client_instance: u64,
    /// The goal's id (0 in a `RequestsLost` status: no goal is known).
    pub goal_id: u64,
    /// The `sequence` of the request this status answers (`Accepted`, `Rejected`,
    /// `SetpointRefused`; for `RequestsLost` the first one lost); 0 for what the control
    /// loop reports.
    pub request_sequence: u64,
    /// The controller's run clock when it happened [s] (0 at its first tick).
    pub time_s: f64,
    /// The value a reason names (its unit per reason, `RUNTIME.md`); 0 without.
    pub value: f64,
    /// The lower bound the value broke, or the shortest duration; 0 without.
    pub lower: f64,
    /// The upper bound (a maximum) the value broke; 0 without.
    pub upper: f64,
    /// `Active`: the fraction of the goal's planned time passed, 0 to 1; 1 once
    /// `Reached`; 0 otherwise.
    pub progress: f64,
    /// `Accepted`, `Active`: the planned time left until it is reached [s]; 0 otherwise.
    pub remaining_s: f64,
    /// `Accepted`, `Active`, `Reached`: the planned duration of its motion [s] (the time
    /// from its acceptance to its end as planned then).
    pub duration_s: f64,
    /// [`GoalState`] as `u32`.
    pub state: u32,
    /// [`ReasonCode`] as `u32`; 0 = none.
    pub reason: u32,
    /// The goal's `GoalKind` as `u32` (0 if the request's kind was not known).
    pub kind: u32,
    /// What the reason names by number: the joint (1-based, base → tip), the axis (1, 2, 3
    /// = x, y, z), the waypoint (1-based) or the count; 0 = none.
    pub index: u32,
    /// `Active` waypoints: the waypoint the tip is heading for (1-based); 0 otherwise.
    pub waypoint: u32,
    /// Always 0.
    pub reserved: u32,
    /// The reason's message, naming the value (UTF-8, NUL-padded, not necessarily
    /// NUL-terminated); empty without a reason.
    pub message: [u8; MESSAGE_CAPACITY],
}

impl GoalStatus {
    /// All fields 0 (state 0 is refused: an unwritten status).
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            sequence: 0,
            timestamp_ns: 0,
            controller_instance: 0,
            client_instance: 0,
            goal_id: 0,
            request_sequence: 0,
            time_s: 0.0,
            value: 0.0,
            lower: 0.0,
            upper: 0.0,
            progress: 0.0,
            remaining_s: 0.0,
            duration_s: 0.0,
            state: 0,
            reason: 0,
            kind: 0,
            index: 0,
            waypoint: 0,
            reserved: 0,
            message: [0; MESSAGE_CAPACITY],
        }
    }

    /// The [`GoalState`].
    ///
    /// # Errors
    /// [`UnknownValue`] for a value that names none.
    pub fn state(&self) -> Result<GoalState, UnknownValue> {
        GoalState::try_from(self.state)
    }

    /// The [`ReasonCode`], `None` for 0.
    ///
    /// # Errors
    /// [`UnknownValue`] for a nonzero value that names none.
    pub fn reason(&self) -> Result<Option<ReasonCode>, UnknownValue> {
        match self.reason {
            0 => Ok(None),
            r => ReasonCode::try_from(r).map(Some),
        }
    }

    /// Writes `text` into [`message`](Self::message), cut at a character boundary.
    pub fn set_message(&mut self, text: &str) {
        self.message = [0; MESSAGE_CAPACITY];
        let mut end = text.len().min(MESSAGE_CAPACITY);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        self.message[..end].copy_from_slice(&text.as_bytes()[..end]);
    }

    /// The message: the bytes before the first NUL, up to the last whole UTF-8 character.
    #[must_use]
    pub fn message(&self) -> &str {
        let len = self
            .message
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(MESSAGE_CAPACITY);
        match core::str::from_utf8(&self.message[..len]) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&self.message[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

impl Default for GoalStatus {
    fn default() -> Self {
        Self::zeroed()
    }
}
