//! Statuses and their reasons (`protocol/RUNTIME.md`, "Reason codes"): a [`Rejection`]
//! from a planner's refusal or from the goal desk's own checks, with the value, bounds,
//! index and message the table gives each code. Nothing here allocates: a message is
//! written into a [`Message`] of the status's own capacity.

use crate::goal::{GoalKey, Why};
use crate::plan::refusal::{Described, Limit, Refusal};
use core::fmt::{self, Write as _};
use protocol::controller_to_client::{GoalState, GoalStatus, MESSAGE_CAPACITY, ReasonCode};

/// A status's message, written in place: at most [`MESSAGE_CAPACITY`] bytes (what a
/// status carries), the rest cut at a character boundary.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Message {
    bytes: [u8; MESSAGE_CAPACITY],
    len: usize,
}

impl Message {
    /// `args` written out.
    ///
    /// ```
    /// # use controller::daemon::goals::status::Message;
    /// let m = Message::of(format_args!("{} goals", 32));
    /// assert_eq!(&*m, "32 goals");
    /// assert_eq!(Message::of(format_args!("{}", "é".repeat(100))).len(), 160);
    /// ```
    #[must_use]
    pub fn of(args: fmt::Arguments<'_>) -> Self {
        let mut m = Self {
            bytes: [0; MESSAGE_CAPACITY],
            len: 0,
        };
        let _ = m.write_fmt(args); // never fails: what does not fit is cut
        m
    }
}

impl fmt::Write for Message {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = MESSAGE_CAPACITY - self.len;
        let mut end = s.len().min(room);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        self.bytes[self.len..self.len + end].copy_from_slice(&s.as_bytes()[..end]);
        self.len += end;
        Ok(())
    }
}

impl core::ops::Deref for Message {
    type Target = str;
    fn deref(&self) -> &str {
        // Only whole characters are ever written.
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or_default()
    }
}

impl fmt::Display for Message {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self)
    }
}

impl fmt::Debug for Message {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&**self, f)
    }
}

/// Why a goal was refused or ended, as a status carries it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rejection {
    /// The reason code.
    pub code: ReasonCode,
    /// The value it names.
    pub value: f64,
    /// The lower bound it broke (or the shortest duration, the orientation error).
    pub lower: f64,
    /// The upper bound it broke.
    pub upper: f64,
    /// The joint, axis, waypoint, limit or count it names (RUNTIME.md's table).
    pub index: u32,
    /// In words, naming the value.
    pub message: Message,
}

/// The 1-6 number of one of the six limits, as `index` carries it.
#[must_use]
pub fn limit_index(limit: Limit) -> u32 {
    match limit {
        Limit::VelocityTranslation => 1,
        Limit::VelocityRotation => 2,
        Limit::AccelerationTranslation => 3,
        Limit::AccelerationRotation => 4,
        Limit::JerkTranslation => 5,
        Limit::JerkRotation => 6,
    }
}

fn planner_code(refusal: &Refusal) -> ReasonCode {
    // The planner's codes are the wire's 1-13 (a test checks both tables).
    ReasonCode::try_from(u32::from(refusal.code())).unwrap_or(ReasonCode::ProfileFailed)
}

impl Rejection {
    /// A reason without values.
    #[must_use]
    pub fn new(code: ReasonCode, message: fmt::Arguments<'_>) -> Self {
        Self {
            code,
            value: 0.0,
            lower: 0.0,
            upper: 0.0,
            index: 0,
            message: Message::of(message),
        }
    }

    /// With `value`.
    #[must_use]
    pub fn value(mut self, value: f64) -> Self {
        self.value = value;
        self
    }

    /// A planner's refusal, its joint named by `names` (the chain's, base → tip).
    #[must_use]
    pub fn of(refusal: &Refusal, names: &[String]) -> Self {
        let mut r = Self::new(
            planner_code(refusal),
            format_args!("{}", Described { refusal, names }),
        );
        match *refusal {
            Refusal::NotFinite { .. } | Refusal::ProfileFailed => {}
            Refusal::NotUnitQuaternion { norm } => r.value = norm,
            Refusal::LimitNotPositive { limit, value } => {
                (r.value, r.index) = (value, limit_index(limit));
            }
            Refusal::LimitAboveMaximum { limit, value, max } => {
                (r.value, r.upper, r.index) = (value, max, limit_index(limit));
            }
            Refusal::OutsideWorkspace {
                axis,
                value,
                min,
                max,
            } => (r.value, r.lower, r.upper, r.index) = (value, min, max, u32::from(axis) + 1),
            Refusal::DurationNotPositive { value } => r.value = value,
            Refusal::DurationTooShort { asked, shortest } => (r.value, r.lower) = (asked, shortest),
            Refusal::JointPositionLimit {
                joint,
                value,
                lower,
                upper,
                ..
            } => (r.value, r.lower, r.upper, r.index) = (value, lower, upper, u32::from(joint)),
            Refusal::JointVelocityLimit {
                joint,
                value,
                limit,
                ..
            } => (r.value, r.upper, r.index) = (value, limit, u32::from(joint)),
            Refusal::Unreachable {
                position_error,
                orientation_error,
                ..
            } => (r.value, r.lower) = (position_error, orientation_error),
            Refusal::QueueFull { capacity } => r.value = f64::from(capacity),
            Refusal::TimeBackwards { time, since } => (r.value, r.lower) = (time, since),
        }
        r
    }

    /// The same, about waypoint `i` (0-based) of a list of `count`: the index names it
    /// where the code's index is a waypoint, the message says which.
    #[must_use]
    pub fn at_waypoint(mut self, i: usize, count: usize) -> Self {
        if count > 1 {
            let message = self.message;
            self.message = Message::of(format_args!("waypoint {} of {count}: {message}", i + 1));
        }
        if matches!(
            self.code,
            ReasonCode::NotFinite | ReasonCode::NotUnitQuaternion | ReasonCode::DurationNotPositive
        ) {
            self.index = (i + 1) as u32;
        }
        self
    }

    /// Why the loop ended a goal.
    #[must_use]
    pub fn of_why(why: &Why, names: &[String]) -> Self {
        match *why {
            Why::Refusal(r) => Self::of(&r, names),
            Why::StreamTimeout { since, timeout } => {
                let mut r = Self::new(
                    ReasonCode::StreamTimeout,
                    format_args!(
                        "no setpoint for {since:.3} s (timeout {timeout} s): holding the last pose"
                    ),
                )
                .value(since);
                r.upper = timeout;
                r
            }
            Why::Fault(code) => Self::new(
                ReasonCode::ControllerFault,
                format_args!(
                    "the controller faulted ({}): the arm is in its safe state",
                    protocol::controller_to_monitor::FaultCode::try_from(code)
                        .map_or("unknown fault", |c| c.name())
                ),
            )
            .value(f64::from(code)),
            Why::Stopped => Self::new(
                ReasonCode::ControllerStopped,
                format_args!("the controller stopped"),
            ),
            Why::UnknownGoal(target) => Self::new(
                ReasonCode::UnknownGoal,
                format_args!(
                    "goal {} of client {:#x} is not moving or queued",
                    target.goal, target.client
                ),
            )
            .value(target.goal as f64),
            Why::GoalTolerance { error, tolerance } => {
                let mut r = Self::new(
                    ReasonCode::GoalTolerance,
                    format_args!(
                        "the motion ended with the tip {:.1} mm and {:.1} mrad from the goal \
                         (goals.tolerance {} mm, {} mrad): the arm holds the goal's pose",
                        error[0] * 1e3,
                        error[1] * 1e3,
                        tolerance[0] * 1e3,
                        tolerance[1] * 1e3
                    ),
                )
                .value(error[0]);
                r.lower = error[1];
                r.upper = tolerance[0];
                r
            }
            Why::TooManyGoals => Self::new(
                ReasonCode::QueueFull,
                format_args!("{} goals are live already", crate::goal::LIVE_CAPACITY),
            )
            .value(crate::goal::LIVE_CAPACITY as f64),
        }
    }
}

/// A status of goal `key` (of kind `kind` as `u32`) in `state`, its clock and ids filled
/// in by the publisher.
#[must_use]
pub fn status(key: GoalKey, kind: u32, state: GoalState) -> GoalStatus {
    let mut s = GoalStatus::zeroed();
    s.client_instance = key.client;
    s.goal_id = key.goal;
    s.kind = kind;
    s.state = state.into();
    s
}

/// `status` with the reason `r`.
pub fn set_reason(status: &mut GoalStatus, r: &Rejection) {
    status.reason = r.code.into();
    status.value = r.value;
    status.lower = r.lower;
    status.upper = r.upper;
    status.index = r.index;
    status.set_message(&r.message);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_planner_codes_are_the_wire_codes() {
        let r = Refusal::JointPositionLimit {
            joint: 7,
            value: -3.2,
            lower: -3.059,
            upper: 3.059,
            time: 1.5,
        };
        let names: Vec<String> = (1..=7).map(|i| format!("j{i}")).collect();
        let rej = Rejection::of(&r, &names);
        assert_eq!(rej.code, ReasonCode::JointPositionLimit);
        assert_eq!(
            (rej.value, rej.lower, rej.upper, rej.index),
            (-3.2, -3.059, 3.059, 7)
        );
        assert!(
            rej.message.contains("'j7'") && rej.message.contains("-3.2"),
            "{}",
            rej.message
        );
        for code in 1..=13u16 {
            let wire = ReasonCode::try_from(u32::from(code)).unwrap();
            assert_eq!(wire as u32, u32::from(code));
        }
        let named = [
            (Refusal::ProfileFailed, ReasonCode::ProfileFailed),
            (Refusal::QueueFull { capacity: 16 }, ReasonCode::QueueFull),
            (
                Refusal::TimeBackwards {
                    time: 1.0,
                    since: 2.0,
                },
                ReasonCode::TimeBackwards,
            ),
            (
                Refusal::NotUnitQuaternion { norm: 2.0 },
                ReasonCode::NotUnitQuaternion,
            ),
        ];
        for (refusal, code) in named {
            assert_eq!(planner_code(&refusal), code, "{refusal:?}");
        }
    }
}
