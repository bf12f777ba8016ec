//! Real-time faults: small `Copy` values naming the reflex that fired (libfranka
//! style), with the value that fired it and the limit it crossed. A fault latches in the
//! controller; only an explicit request clears it.
//!
//! Joints are carried as indices (base → tip, from 0) and shown 1-based, as a person
//! counts them: "joint 5" is the fifth joint of the chain. Where the chain's joint names are
//! known (the daemon), [`Fault::named`] shows the URDF name beside the number:
//!
//! ```
//! use controller::fault::Fault;
//! let f = Fault::JointVelocityLimit { joint: 4, qd: 4.5, limit: 4.0 };
//! assert_eq!(
//!     f.to_string(),
//!     "joint 5: velocity 4.5 beyond the reflex's limit ±4 rad/s or m/s (control.limits.velocity_scale × its URDF velocity limit)"
//! );
//! let names = ["s0", "s1", "e0", "e1", "right_w0"];
//! assert!(f.named(&names).to_string().starts_with("joint 5 (right_w0): velocity 4.5"));
//! ```

use core::fmt;
use model::number::Number;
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

/// A reason to stop driving the arm and command its safe state. Positions are in rad
/// (revolute) or m (prismatic), velocities in rad/s or m/s.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub enum Fault {
    /// A measured joint position or velocity is NaN or infinite.
    NonFiniteState {
        /// Joint index, base → tip from 0.
        joint: usize,
        /// Its measured position.
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        q: f64,
        /// Its measured velocity.
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        qd: f64,
    },
    /// A value computed in the control step is NaN or infinite.
    NonFinite {
        /// Where it appeared.
        stage: Stage,
    },
    /// A joint moves faster than `control.limits.velocity_scale` × its URDF velocity limit.
    JointVelocityLimit {
        /// Joint index, base → tip from 0.
        joint: usize,
        /// Its measured velocity.
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        qd: f64,
        /// The reflex's limit on |q̇| (the scale times the URDF's).
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        limit: f64,
    },
    /// A joint is further than `control.limits.position_margin` outside its URDF limits.
    JointPositionLimit {
        /// Joint index, base → tip from 0.
        joint: usize,
        /// Its measured position.
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        q: f64,
        /// The lowest position the reflex accepts (the URDF's lower limit − the margin).
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        lower: f64,
        /// The highest (the URDF's upper limit + the margin).
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        upper: f64,
    },
    /// The newest joint state is older than allowed.
    StaleState {
        /// Its age [µs].
        age_us: u64,
    },
    /// The plant flagged a fault of its own, fell back into its safe state, or never left
    /// it for us (the take-over time or the run ended first).
    PlantFault {
        /// The plant's fault bits.
        flags: u32,
    },
    /// The plant obeys another controller: another session than ours, or it applied a
    /// command we did not send.
    ForeignSession {
        /// The plant's session token.
        session: u64,
    },
    /// Another controller's claim of the offer we claimed was admitted: the plant's session
    /// carries our token but names another publisher as its holder (we lost the claim).
    ClaimLost {
        /// The session token both claimed.
        session: u64,
    },
    /// A state stamped later than now: the plant's clock cannot be trusted.
    FutureState {
        /// How far ahead [µs].
        ahead_us: u64,
    },
    /// A measured value far beyond what the joint can do.
    ImplausibleState {
        /// Joint index, base → tip from 0.
        joint: usize,
        /// Its measured position.
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        q: f64,
        /// Its measured velocity.
        #[cfg_attr(feature = "std", serde(with = "nonfinite"))]
        qd: f64,
    },
    /// The plant reported a contact force on the arm above `control.contact.max_force`
    /// (its `CONTACT` flag and `contact_force`).
    ContactForce {
        /// The force the plant reported [N].
        force_n: f64,
        /// The limit [N].
        limit_n: f64,
    },
    /// The arm was in contact (the plant's `CONTACT`) on every tick of a stretch of
    /// `control.contact.max_saturated_s` with every tick's torque command saturated: it
    /// pushes with all it has against something it cannot move, and the energy only
    /// builds up (in MuJoCo, an arm pushing so whips its joints to tens of rad/s).
    ContactSaturated {
        /// How long [ms].
        ms: u32,
        /// The largest contact force of the stretch [N].
        force_n: f64,
    },
    /// After the run's first contact (the plant's `CONTACT`), a joint moved faster than
    /// `control.contact.max_speed_scale` × its URDF velocity limit: an arm knocked about
    /// by a contact (MuJoCo's whip round a block reaches 96 × the limit).
    ContactSpeed {
        /// Joint index, base → tip from 0.
        joint: usize,
        /// Its measured velocity [rad/s or m/s].
        qd: f64,
        /// The limit on |q̇| (the scale times the URDF's).
        limit: f64,
    },
    /// A state's sequence did not grow.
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
            Self::ContactForce { .. } => FaultCode::ContactForce,
            Self::ContactSaturated { .. } => FaultCode::ContactSaturated,
            Self::ContactSpeed { .. } => FaultCode::ContactSpeed,
        }
    }

    /// The index (base → tip, from 0) of the joint the fault names, if any.
    #[must_use]
    pub const fn joint(&self) -> Option<usize> {
        match self {
            Self::NonFiniteState { joint, .. }
            | Self::JointVelocityLimit { joint, .. }
            | Self::JointPositionLimit { joint, .. }
            | Self::ImplausibleState { joint, .. }
            | Self::ContactSpeed { joint, .. } => Some(*joint),
            _ => None,
        }
    }

    /// The fault's message with its joint's name from `names` (the chain's, base → tip)
    /// beside its number: "joint 5 (right_w0): …". Formats without allocating.
    #[must_use]
    pub fn named<'a, S: AsRef<str>>(&'a self, names: &'a [S]) -> Named<'a, S> {
        Named { fault: self, names }
    }

    /// Writes the message, the joint labelled `joint` ("joint 5" or "joint 5 (name)").
    fn write(&self, f: &mut fmt::Formatter<'_>, joint: &dyn fmt::Display) -> fmt::Result {
        let n = Number;
        match *self {
            Self::NonFiniteState { q, qd, .. } => write!(
                f,
                "{joint}: measured position or velocity is not finite (q = {}, q̇ = {})",
                n(q),
                n(qd)
            ),
            Self::NonFinite { stage } => {
                write!(f, "non-finite value in the control step ({stage:?})")
            }
            Self::JointVelocityLimit { qd, limit, .. } => write!(
                f,
                "{joint}: velocity {} beyond the reflex's limit ±{} rad/s or m/s (control.limits.velocity_scale × its URDF velocity limit)",
                n(qd),
                n(limit)
            ),
            Self::JointPositionLimit {
                q, lower, upper, ..
            } => write!(
                f,
                "{joint}: position {} outside [{}, {}] rad or m (its URDF limits widened by control.limits.position_margin)",
                n(q),
                n(lower),
                n(upper)
            ),
            Self::StaleState { age_us } => write!(f, "joint state is {age_us} µs old"),
            Self::PlantFault { flags } => write!(
                f,
                "the plant refuses our commands (its fault flags {flags:#x})"
            ),
            Self::ForeignSession { session } => write!(
                f,
                "the plant obeys another controller (its session {session:#x})"
            ),
            Self::ClaimLost { session } => write!(
                f,
                "another controller claimed the plant's offer at the same time and the plant admitted it (session {session:#x}): this controller never commanded the arm"
            ),
            Self::FutureState { ahead_us } => {
                write!(f, "joint state stamped {ahead_us} µs in the future")
            }
            Self::ImplausibleState { q, qd, .. } => write!(
                f,
                "{joint}: measured state implausible (q = {}, q̇ = {}, far beyond its limits)",
                n(q),
                n(qd)
            ),
            Self::StateSequence { previous, got } => {
                write!(f, "joint state sequence {got} after {previous}")
            }
            Self::ContactForce { force_n, limit_n } => write!(
                f,
                "the plant reports a contact force of {force_n:.1} N on the arm, above control.contact.max_force = {} N",
                n(limit_n)
            ),
            Self::ContactSpeed { qd, limit, .. } => write!(
                f,
                "{joint}: velocity {} beyond ±{} rad/s or m/s after the arm touched something (control.contact.max_speed_scale × its URDF velocity limit)",
                n(qd),
                n(limit)
            ),
            Self::ContactSaturated { ms, force_n } => write!(
                f,
                "the arm pushed against an obstacle for {ms} ms: in contact (largest force then {force_n:.1} N) with every tick's torque saturated (control.contact.max_saturated_s)"
            ),
        }
    }
}

/// "joint 5", the 1-based number of joint index 4.
struct Numbered(usize);

impl fmt::Display for Numbered {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "joint {}", self.0 + 1)
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write(f, &Numbered(self.joint().unwrap_or(0)))
    }
}

impl core::error::Error for Fault {}

/// A [`Fault`] shown with its joint's name ([`Fault::named`]).
pub struct Named<'a, S> {
    fault: &'a Fault,
    names: &'a [S],
}

/// "joint 5 (right_w0)", or "joint 5" without a name.
struct Labelled<'a>(usize, Option<&'a str>);

impl fmt::Display for Labelled<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.1 {
            Some(name) => write!(f, "joint {} ({name})", self.0 + 1),
            None => write!(f, "joint {}", self.0 + 1),
        }
    }
}

impl<S: AsRef<str>> fmt::Display for Named<'_, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let i = self.fault.joint().unwrap_or(0);
        let name = self.names.get(i).map(AsRef::as_ref);
        self.fault.write(f, &Labelled(i, name))
    }
}

/// serde for a fault's measured values and limits, exact for every `f64`: JSON has no NaN
/// or infinity, so those are written as the strings `"NaN"`, `"inf"` and `"-inf"` (a
/// `NonFiniteState` fault carries them; a sweep's shard files must round-trip them).
#[cfg(feature = "std")]
mod nonfinite {
    use serde::Deserialize as _;
    use serde::de::Error as _;

    pub(super) fn serialize<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        match *v {
            v if v.is_finite() => s.serialize_f64(v),
            v if v.is_nan() => s.serialize_str("NaN"),
            v if v > 0.0 => s.serialize_str("inf"),
            _ => s.serialize_str("-inf"),
        }
    }

    pub(super) fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        #[derive(serde::Deserialize)]
        #[serde(untagged)]
        enum Repr {
            Number(f64),
            Text(String),
        }
        match Repr::deserialize(d)? {
            Repr::Number(v) => Ok(v),
            Repr::Text(t) => match t.as_str() {
                "NaN" => Ok(f64::NAN),
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                _ => Err(D::Error::custom(format!(
                    "expected a number, \"NaN\", \"inf\" or \"-inf\", got {t:?}"
                ))),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::string::ToString;

    #[test]
    fn messages_number_joints_from_one_and_give_the_value_and_limit() {
        let names = ["right_s0", "right_s1", "right_e0", "right_e1"];
        let f = Fault::JointPositionLimit {
            joint: 3,
            q: -0.2,
            lower: -0.05,
            upper: 2.618,
        };
        assert_eq!(
            f.named(&names).to_string(),
            "joint 4 (right_e1): position -0.2 outside [-0.05, 2.618] rad or m (its URDF limits widened by control.limits.position_margin)"
        );
        let f = Fault::NonFiniteState {
            joint: 0,
            q: f64::NAN,
            qd: 0.0,
        };
        assert_eq!(
            f.to_string(),
            "joint 1: measured position or velocity is not finite (q = NaN, q̇ = 0)"
        );
        let f = Fault::ImplausibleState {
            joint: 6,
            q: 1e300,
            qd: 0.0,
        };
        // A name list too short (it never is in the daemon) still numbers the joint.
        assert!(
            f.named(&names)
                .to_string()
                .starts_with("joint 7: measured state implausible (q = 1e300")
        );
        let f = Fault::StaleState { age_us: 17630 };
        assert_eq!(f.named(&names).to_string(), f.to_string());
        assert_eq!(f.joint(), None);
    }
}
