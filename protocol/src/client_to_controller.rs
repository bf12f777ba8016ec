//! Goal client → controller: the [`GoalRequest`], whenever a client (a planner, a script,
//! `rac goto`, a teleoperation device) wants the arm to go somewhere while the controller
//! runs. The controller answers every request with [`GoalStatus`]es
//! ([`controller_to_client`](crate::controller_to_client)).
//!
//! Ids work like a ROS 2 action's: each client process picks a nonzero
//! [`client_instance`](GoalRequest::client_instance) at start and a nonzero
//! [`goal_id`](GoalRequest::goal_id) per goal, unique within its instance; every status
//! names both. A stream's setpoints all carry the stream's goal id.
//!
//! Frames and units: positions [m] and unit quaternions (w, x, y, z) of the chain's tip,
//! in the base frame B of the controller's chain unless [`Frame`] says otherwise; twists as
//! the tip point's velocity; SI units throughout.
//!
//! Service: [`Topic::GoalRequest`](crate::service::Topic::GoalRequest).
//!
//! [`GoalStatus`]: crate::controller_to_client::GoalStatus

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::UnknownValue;
use crate::flags::bit_flags;
use crate::wire_enum::wire_enum;

/// Most poses one request carries (a waypoint list's capacity; the controller's plan holds
/// as many segments).
pub const MAX_WAYPOINTS: usize = 16;

wire_enum! {
    /// What a request asks for ([`GoalRequest::kind`]).
    pub enum GoalKind: "GoalRequest kind" {
        /// Go to one pose (`poses[0]`), preempting whatever moves or is queued.
        MoveTo = 1,
        /// Go through `pose_count` poses in order: replacing what moves and is queued, or
        /// appended behind it with [`RequestFlags::APPEND`]; blended with
        /// [`RequestFlags::BLEND`].
        Waypoints = 2,
        /// One setpoint of a stream (`poses[0]`, with its twist and acceleration if
        /// flagged): followed at up to the control rate; without a setpoint for the
        /// controller's stream timeout the arm holds the last one.
        Stream = 3,
        /// Come to rest smoothly along the current path and hold there (the same motion as
        /// [`Stop`](Self::Stop)).
        Hold = 4,
        /// Come to rest smoothly along the current path (every moving segment decelerates
        /// along its own screw; what is queued is dropped).
        Stop = 5,
        /// Cancel the goal [`target_goal`](GoalRequest::target_goal) of
        /// [`target_client`](GoalRequest::target_client): if it is still moving or queued,
        /// stop as [`Stop`](Self::Stop) does.
        Cancel = 6,
    }
}

wire_enum! {
    /// What the poses of a request are relative to ([`GoalRequest::frame`]).
    pub enum Frame: "GoalRequest frame" {
        /// The base frame B of the chain.
        Base = 1,
        /// Relative to the current reference pose x_r (the controller's desired tip pose
        /// when it checks the request; for a stream, when its first setpoint came): the
        /// position is an offset in B's axes, p = p_r + Δp, and the rotation is applied
        /// in B's axes at the tip, R = ΔR·R_r.
        Relative = 2,
        /// In the tip frame of the current reference pose: x = x_r ⊗ Δx (offset and
        /// rotation in the tip's axes).
        Tool = 3,
    }
}

bit_flags! {
    /// Options of a request ([`GoalRequest::flags`]).
    pub struct RequestFlags: "rac::protocol::v6::RequestFlags" {
        /// `Waypoints`: queue behind what moves and is queued, instead of replacing it.
        const APPEND = 0;
        /// `Waypoints`: blend the segments (each planned at half its limits, the next one
        /// starting as the one before it begins its final deceleration), instead of
        /// stopping at every waypoint.
        const BLEND = 1;
        /// `Stream`: [`GoalRequest::twist`] holds the setpoint's twist.
        const HAS_TWIST = 2;
        /// `Stream`: [`GoalRequest::accel`] holds the setpoint's acceleration.
        const HAS_ACCEL = 3;
    }
}

/// One tip pose: a position and a unit quaternion.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rac::protocol::v6::GoalPose")]
pub struct GoalPose {
    /// The tip's position [m] (in the request's [`Frame`]).
    pub position: [f64; 3],
    /// The tip's orientation as a unit quaternion (w, x, y, z): norm 1 within 1e-6 (the
    /// controller normalises it).
    pub orientation: [f64; 4],
}

impl GoalPose {
    /// The origin with the identity rotation.
    pub const IDENTITY: Self = Self {
        position: [0.0; 3],
        orientation: [1.0, 0.0, 0.0, 0.0],
    };

    /// All 0 (not a valid pose: its quaternion has norm 0).
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            position: [0.0; 3],
            orientation: [0.0; 4],
        }
    }
}

impl Default for GoalPose {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// A goal, or one setpoint of a stream, client → controller. See the module's docs for
/// ids, frames and units; `protocol/RUNTIME.md`, "Goals", for what the controller does
/// with it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rac::protocol::v6::GoalRequest")]
pub struct GoalRequest {
    /// 1, 2, … per client instance, one per request; a gap tells the controller that
    /// requests were lost (it says so in a status).
    pub sequence: u64,
    /// When the request was published: the client's `CLOCK_MONOTONIC`, ns. For a stream
    /// setpoint also its sample time (differences of it give a twist that is not sent).
    pub timestamp_ns: u64,
    /// The client's instance id: nonzero, new at every client start.
    pub client_instance: u64,
    /// The goal's id: nonzero, unique within the client instance (a stream: the same on
    /// every setpoint of the stream).
    pub goal_id: u64,
    /// The controller the request is for (`Telemetry::controller_instance`, or a status's
    /// `controller_instance`); 0 = whichever runs. Another running controller refuses it.
    pub controller_instance: u64,
    /// `Cancel`: the client instance of the goal to cancel (0 = this client).
    pub target_client: u64,
    /// `Cancel`: the id of the goal to cancel.
    pub target_goal: u64,
    /// [`GoalKind`] as `u32`.
    pub kind: u32,
    /// [`Frame`] of the poses as `u32`; read only by kinds with poses.
    pub frame: u32,
    /// [`RequestFlags`].
    pub flags: RequestFlags,
    /// Poses in use: 1 for `MoveTo` and `Stream`, 1..=[`MAX_WAYPOINTS`] for `Waypoints`,
    /// 0 for the others.
    pub pose_count: u32,
    /// Largest tip velocity [translation m/s, rotation rad/s] (tip frame, the magnitudes
    /// of the tip point's velocity and of the angular velocity); 0 = the controller's
    /// default. At most the controller's maximum.
    pub max_velocity: [f64; 2],
    /// Largest tip acceleration [m/s², rad/s²], likewise.
    pub max_acceleration: [f64; 2],
    /// Largest tip jerk [m/s³, rad/s³], likewise.
    pub max_jerk: [f64; 2],
    /// `Stream` with [`RequestFlags::HAS_TWIST`]: the setpoint's twist, angular velocity
    /// ω [rad/s] then the tip point's velocity ṗ [m/s], in the axes of the request's
    /// frame (B for `Base` and `Relative`, the reference tip's for `Tool`).
    pub twist: [f64; 6],
    /// `Stream` with [`RequestFlags::HAS_ACCEL`]: ω̇ [rad/s²] then p̈ [m/s²], likewise.
    pub accel: [f64; 6],
    /// The poses; entries `pose_count..` are 0.
    pub poses: [GoalPose; MAX_WAYPOINTS],
    /// Per pose: how long the segment to it takes [s] (the profile stretched, within the
    /// limits); 0 = as fast as the limits allow.
    pub durations: [f64; MAX_WAYPOINTS],
}

/// A request whose integer fields do not make a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// An enum field holds no value of this protocol version.
    #[error(transparent)]
    Unknown(#[from] UnknownValue),
    /// A field is 0 that must not be.
    #[error("{field} is 0, expected a nonzero id")]
    Zero {
        /// Which field.
        field: &'static str,
    },
    /// `pose_count` does not fit the kind.
    #[error("pose_count is {count}, expected {expected} for {kind}")]
    PoseCount {
        /// The kind's name.
        kind: &'static str,
        /// What came.
        count: u32,
        /// What the kind takes.
        expected: &'static str,
    },
    /// A flag this version does not define, or one the kind does not take.
    #[error("flags {bits:#x} not allowed for {kind} (it takes {allowed:#x})")]
    Flags {
        /// The kind's name.
        kind: &'static str,
        /// The flags sent.
        bits: u32,
        /// The flags the kind takes.
        allowed: u32,
    },
}

impl GoalRequest {
    /// All fields 0 (kind 0 is refused: an unwritten request).
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            sequence: 0,
            timestamp_ns: 0,
            client_instance: 0,
            goal_id: 0,
            controller_instance: 0,
            target_client: 0,
            target_goal: 0,
            kind: 0,
            frame: 0,
            flags: RequestFlags::EMPTY,
            pose_count: 0,
            max_velocity: [0.0; 2],
            max_acceleration: [0.0; 2],
            max_jerk: [0.0; 2],
            twist: [0.0; 6],
            accel: [0.0; 6],
            poses: [GoalPose::zeroed(); MAX_WAYPOINTS],
            durations: [0.0; MAX_WAYPOINTS],
        }
    }

    /// The [`GoalKind`].
    ///
    /// # Errors
    /// [`UnknownValue`] for a value that names none.
    pub fn kind(&self) -> Result<GoalKind, UnknownValue> {
        GoalKind::try_from(self.kind)
    }

    /// The [`Frame`].
    ///
    /// # Errors
    /// [`UnknownValue`] for a value that names none.
    pub fn frame(&self) -> Result<Frame, UnknownValue> {
        Frame::try_from(self.frame)
    }

    /// The poses in use (`pose_count` of them, at most [`MAX_WAYPOINTS`]).
    #[must_use]
    pub fn used_poses(&self) -> &[GoalPose] {
        &self.poses[..(self.pose_count as usize).min(MAX_WAYPOINTS)]
    }

    /// Checks the integer fields: ids nonzero, a known kind, a frame for kinds with poses,
    /// a pose count and flags that fit the kind. The numbers (finite, unit quaternions,
    /// limits, the workspace) are the controller's checks.
    ///
    /// # Errors
    /// The first [`RequestError`].
    pub fn check(&self) -> Result<GoalKind, RequestError> {
        for (field, v) in [
            ("client_instance", self.client_instance),
            ("goal_id", self.goal_id),
        ] {
            if v == 0 {
                return Err(RequestError::Zero { field });
            }
        }
        let kind = self.kind()?;
        let (range, expected, allowed) = match kind {
            GoalKind::MoveTo => (1..=1, "1", RequestFlags::EMPTY),
            GoalKind::Waypoints => (
                1..=MAX_WAYPOINTS as u32,
                "1 to 16",
                RequestFlags::APPEND.union(RequestFlags::BLEND),
            ),
            GoalKind::Stream => (
                1..=1,
                "1",
                RequestFlags::HAS_TWIST.union(RequestFlags::HAS_ACCEL),
            ),
            GoalKind::Hold | GoalKind::Stop | GoalKind::Cancel => (0..=0, "0", RequestFlags::EMPTY),
        };
        if !range.contains(&self.pose_count) {
            return Err(RequestError::PoseCount {
                kind: kind.name(),
                count: self.pose_count,
                expected,
            });
        }
        if !allowed.contains(self.flags) {
            return Err(RequestError::Flags {
                kind: kind.name(),
                bits: self.flags.bits(),
                allowed: allowed.bits(),
            });
        }
        if self.pose_count > 0 {
            self.frame()?;
        }
        if kind == GoalKind::Cancel && self.target_goal == 0 {
            return Err(RequestError::Zero {
                field: "target_goal",
            });
        }
        Ok(kind)
    }
}

impl Default for GoalRequest {
    fn default() -> Self {
        Self::zeroed()
    }
}
