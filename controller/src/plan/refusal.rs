//! Why a goal is refused before the arm moves, with stable reason codes for the wire.
//!
//! Every variant is `Copy` and carries the offending value; [`Refusal::code`] numbers
//! never change meaning (new reasons get new numbers). Joints are named by their 1-based
//! number base → tip, the order of the URDF chain's joint names.

/// Which input a refusal is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// The goal's position [m].
    Position,
    /// The goal's orientation quaternion.
    Orientation,
    /// A velocity, acceleration or jerk limit.
    Limit,
    /// The requested duration [s].
    Duration,
    /// A setpoint's twist.
    Twist,
    /// A setpoint's acceleration.
    Acceleration,
    /// The time a request is made at [s].
    Time,
}

impl core::fmt::Display for Field {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Position => "position",
            Self::Orientation => "orientation",
            Self::Limit => "limit",
            Self::Duration => "duration",
            Self::Twist => "twist",
            Self::Acceleration => "acceleration",
            Self::Time => "time",
        })
    }
}

/// One of the six bounds of a [`super::MotionLimits`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// Translational velocity [m/s].
    VelocityTranslation,
    /// Rotational velocity [rad/s].
    VelocityRotation,
    /// Translational acceleration [m/s²].
    AccelerationTranslation,
    /// Rotational acceleration [rad/s²].
    AccelerationRotation,
    /// Translational jerk [m/s³].
    JerkTranslation,
    /// Rotational jerk [rad/s³].
    JerkRotation,
}

impl core::fmt::Display for Limit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::VelocityTranslation => "velocity.translation [m/s]",
            Self::VelocityRotation => "velocity.rotation [rad/s]",
            Self::AccelerationTranslation => "acceleration.translation [m/s²]",
            Self::AccelerationRotation => "acceleration.rotation [rad/s²]",
            Self::JerkTranslation => "jerk.translation [m/s³]",
            Self::JerkRotation => "jerk.rotation [rad/s³]",
        })
    }
}

/// A goal refused, and why.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Code 1: a value is NaN or infinite.
    #[error("{field} is not finite")]
    NotFinite {
        /// Which input.
        field: Field,
    },
    /// Code 2: the orientation quaternion's norm is not 1 within
    /// [`super::check::UNIT_TOLERANCE`].
    #[error("orientation quaternion has norm {norm}, expected 1 (within 1e-6)")]
    NotUnitQuaternion {
        /// Its norm.
        norm: f64,
    },
    /// Code 3: a limit is zero or negative.
    #[error("{limit} is {value}, expected > 0")]
    LimitNotPositive {
        /// Which limit.
        limit: Limit,
        /// Its value.
        value: f64,
    },
    /// Code 4: a limit is above the configured maximum.
    #[error("{limit} is {value}, above the maximum {max}")]
    LimitAboveMaximum {
        /// Which limit.
        limit: Limit,
        /// Its value.
        value: f64,
        /// The maximum.
        max: f64,
    },
    /// Code 5: the goal position is outside the workspace box (axis 0, 1, 2 = x, y, z of B).
    #[error("position {} = {value} m is outside the workspace [{min}, {max}] m", ["x", "y", "z"][*axis as usize % 3])]
    OutsideWorkspace {
        /// 0, 1 or 2 for x, y, z.
        axis: u8,
        /// The coordinate [m].
        value: f64,
        /// Workspace lower bound [m].
        min: f64,
        /// Workspace upper bound [m].
        max: f64,
    },
    /// Code 6: the duration is zero or negative.
    #[error("duration is {value} s, expected > 0 s")]
    DurationNotPositive {
        /// The duration [s].
        value: f64,
    },
    /// Code 7: the duration is shorter than the limits allow.
    #[error("duration {asked} s is shorter than the {shortest} s the limits allow")]
    DurationTooShort {
        /// The duration asked for [s].
        asked: f64,
        /// The shortest duration within the limits [s].
        shortest: f64,
    },
    /// Code 8: following the path, a joint would leave its position limits.
    #[error(
        "joint {joint} would reach {value} at t = {time} s, outside its limits [{lower}, {upper}]"
    )]
    JointPositionLimit {
        /// 1-based joint number, base → tip.
        joint: u8,
        /// The position it would reach [rad or m].
        value: f64,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
        /// When, on the plan's clock [s].
        time: f64,
    },
    /// Code 9: following the path, a joint would exceed its velocity limit.
    #[error(
        "joint {joint} would move at {value} at t = {time} s, above its velocity limit {limit}"
    )]
    JointVelocityLimit {
        /// 1-based joint number, base → tip.
        joint: u8,
        /// The speed it would reach [rad/s or m/s].
        value: f64,
        /// Its velocity limit.
        limit: f64,
        /// When, on the plan's clock [s].
        time: f64,
    },
    /// Code 10: differential IK does not reach the path (beyond reach, or a singularity).
    #[error(
        "the arm cannot follow the path: {position_error} m and {orientation_error} rad off at t = {time} s"
    )]
    Unreachable {
        /// Tip position error [m].
        position_error: f64,
        /// Tip orientation error [rad].
        orientation_error: f64,
        /// When, on the plan's clock [s].
        time: f64,
    },
    /// Code 11: the waypoint queue is full.
    #[error("the waypoint queue is full ({capacity} segments)")]
    QueueFull {
        /// Its capacity.
        capacity: u8,
    },
    /// Code 12: no jerk-limited profile was found (should not happen for valid limits).
    #[error("no time scaling found for the limits")]
    ProfileFailed,
    /// Code 13: the time is before the plan's last change.
    #[error("time {time} s is before the plan's last change at {since} s")]
    TimeBackwards {
        /// The request's time [s].
        time: f64,
        /// The plan's last change [s].
        since: f64,
    },
}

impl Refusal {
    /// The stable reason code (1-13) the wire carries.
    #[must_use]
    pub fn code(&self) -> u16 {
        match self {
            Self::NotFinite { .. } => 1,
            Self::NotUnitQuaternion { .. } => 2,
            Self::LimitNotPositive { .. } => 3,
            Self::LimitAboveMaximum { .. } => 4,
            Self::OutsideWorkspace { .. } => 5,
            Self::DurationNotPositive { .. } => 6,
            Self::DurationTooShort { .. } => 7,
            Self::JointPositionLimit { .. } => 8,
            Self::JointVelocityLimit { .. } => 9,
            Self::Unreachable { .. } => 10,
            Self::QueueFull { .. } => 11,
            Self::ProfileFailed => 12,
            Self::TimeBackwards { .. } => 13,
        }
    }

    /// The 1-based number of the joint a refusal names, if any.
    #[must_use]
    pub fn joint(&self) -> Option<u8> {
        match self {
            Self::JointPositionLimit { joint, .. } | Self::JointVelocityLimit { joint, .. } => {
                Some(*joint)
            }
            _ => None,
        }
    }
}

/// The refusal's message with its joint named by its URDF name (`names` base → tip).
#[cfg(feature = "std")]
#[must_use]
pub fn describe(refusal: &Refusal, names: &[String]) -> String {
    Described { refusal, names }.to_string()
}

/// [`describe`]'s message as a value to write (no allocation): the refusal, and its
/// joint's URDF name from `names` (base → tip) if it names one.
#[cfg(feature = "std")]
#[derive(Clone, Copy, Debug)]
pub struct Described<'a> {
    /// The refusal.
    pub refusal: &'a Refusal,
    /// The chain's joint names, base → tip.
    pub names: &'a [String],
}

#[cfg(feature = "std")]
impl core::fmt::Display for Described<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let refusal = self.refusal;
        match refusal
            .joint()
            .and_then(|j| self.names.get(usize::from(j).wrapping_sub(1)))
        {
            Some(name) => write!(f, "{refusal} ('{name}')"),
            None => write!(f, "{refusal}"),
        }
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    #[test]
    fn codes_are_distinct_and_messages_name_the_value() {
        let all = [
            Refusal::NotFinite {
                field: Field::Position,
            },
            Refusal::NotUnitQuaternion { norm: 1.1 },
            Refusal::LimitNotPositive {
                limit: Limit::JerkRotation,
                value: 0.0,
            },
            Refusal::LimitAboveMaximum {
                limit: Limit::VelocityTranslation,
                value: 2.0,
                max: 1.0,
            },
            Refusal::OutsideWorkspace {
                axis: 2,
                value: -0.5,
                min: -0.2,
                max: 1.0,
            },
            Refusal::DurationNotPositive { value: -1.0 },
            Refusal::DurationTooShort {
                asked: 0.1,
                shortest: 0.8,
            },
            Refusal::JointPositionLimit {
                joint: 4,
                value: 2.7,
                lower: -0.05,
                upper: 2.618,
                time: 1.5,
            },
            Refusal::JointVelocityLimit {
                joint: 1,
                value: 3.0,
                limit: 2.0,
                time: 0.5,
            },
            Refusal::Unreachable {
                position_error: 0.1,
                orientation_error: 0.0,
                time: 2.0,
            },
            Refusal::QueueFull { capacity: 16 },
            Refusal::ProfileFailed,
            Refusal::TimeBackwards {
                time: 1.0,
                since: 2.0,
            },
        ];
        let codes: Vec<u16> = all.iter().map(Refusal::code).collect();
        assert_eq!(codes, (1..=13).collect::<Vec<u16>>());
        assert_eq!(
            all[4].to_string(),
            "position z = -0.5 m is outside the workspace [-0.2, 1] m"
        );
        assert_eq!(
            all[2].to_string(),
            "jerk.rotation [rad/s³] is 0, expected > 0"
        );
        let names: Vec<String> = ["s0", "s1", "e0", "e1"].map(String::from).to_vec();
        assert_eq!(
            describe(&all[7], &names),
            "joint 4 would reach 2.7 at t = 1.5 s, outside its limits [-0.05, 2.618] ('e1')"
        );
        assert_eq!(describe(&all[0], &names), "position is not finite");
    }
}
