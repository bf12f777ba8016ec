//! Names and settings of the iceoryx2 services, derived from one configurable prefix
//! (e.g. `rac/<robot>`), so that several setups (and tests running side by side) never
//! share a service. Service names are global on the machine.
//!
//! | service name | pattern | payload | sender → receiver |
//! |---|---|---|---|
//! | `<prefix>/joint_state` | publish-subscribe | [`JointState`] | plant → controller |
//! | `<prefix>/torque_command` | publish-subscribe | [`TorqueCommand`] | controller → plant |
//! | `<prefix>/robot_description` | publish-subscribe | [`RobotDescription`] | plant → controller |
//! | `<prefix>/telemetry` | publish-subscribe | [`Telemetry`] | controller → monitor |
//! | `<prefix>/histograms` | publish-subscribe | [`HistogramSnapshot`] | controller → monitor |
//! | `<prefix>/goal_request` | publish-subscribe | [`GoalRequest`] | goal clients → controller |
//! | `<prefix>/goal_status` | publish-subscribe | [`GoalStatus`] | controller → goal clients |
//! | `<prefix>/<topic>/event` | event | — ([`event_id`]) | the same sender → receiver: wake-up |
//!
//! Publish-subscribe does not wake anyone: the sender of a topic also notifies its event
//! service with [`event_id::NEW_SAMPLE`] after each send; the receiver attaches a listener
//! to its `WaitSet`. Both sides create or open the services with the settings of
//! [`Topic::qos`] and [`event_id`] (iceoryx2 checks them on open).
//!
//! No allocation: [`ServiceNames`] keeps the validated prefix in a fixed buffer, a [`Name`]
//! implements [`Display`](core::fmt::Display) (std users call `.to_string()`) and
//! [`Name::to_fixed`] gives a `&str` without allocation.
//!
//! ```
//! use protocol::service::{ServiceNames, Topic};
//! let names = ServiceNames::new("rac/ur5e")?;
//! assert_eq!(names.data(Topic::JointState).to_fixed().as_str(), "rac/ur5e/joint_state");
//! assert_eq!(names.event(Topic::JointState).to_fixed().as_str(), "rac/ur5e/joint_state/event");
//! # Ok::<(), protocol::service::PrefixError>(())
//! ```
//!
//! [`JointState`]: crate::plant_to_controller::JointState
//! [`RobotDescription`]: crate::plant_to_controller::RobotDescription
//! [`TorqueCommand`]: crate::controller_to_plant::TorqueCommand
//! [`Telemetry`]: crate::controller_to_monitor::Telemetry
//! [`HistogramSnapshot`]: crate::controller_to_monitor::HistogramSnapshot
//! [`GoalRequest`]: crate::client_to_controller::GoalRequest
//! [`GoalStatus`]: crate::controller_to_client::GoalStatus

use core::fmt;

/// The prefix used when none is configured.
pub const DEFAULT_PREFIX: &str = "rac";

/// Longest service name iceoryx2 0.10 accepts (`iceoryx2::constants::MAX_SERVICE_NAME_LENGTH`).
pub const MAX_SERVICE_NAME_LEN: usize = 255;

/// Last path segment of every event service name.
pub const EVENT_SUFFIX: &str = "event";

/// Longest prefix [`ServiceNames::new`] accepts: every name built from it still fits into
/// [`MAX_SERVICE_NAME_LEN`].
pub const MAX_PREFIX_LEN: usize = MAX_SERVICE_NAME_LEN - longest_suffix_len();

const fn longest_suffix_len() -> usize {
    let mut longest = 0;
    let mut i = 0;
    while i < Topic::ALL.len() {
        // "/<topic>/event"
        let len = 1 + Topic::ALL[i].as_str().len() + 1 + EVENT_SUFFIX.len();
        if len > longest {
            longest = len;
        }
        i += 1;
    }
    longest
}

/// What travels: one publish-subscribe service (and its event service) per topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// [`JointState`](crate::plant_to_controller::JointState), plant → controller.
    JointState,
    /// [`TorqueCommand`](crate::controller_to_plant::TorqueCommand), controller → plant.
    TorqueCommand,
    /// [`RobotDescription`](crate::plant_to_controller::RobotDescription), plant →
    /// controller, once at start.
    RobotDescription,
    /// [`Telemetry`](crate::controller_to_monitor::Telemetry), controller → monitor.
    Telemetry,
    /// [`HistogramSnapshot`](crate::controller_to_monitor::HistogramSnapshot), controller →
    /// monitor, with each telemetry sample.
    Histograms,
    /// [`GoalRequest`](crate::client_to_controller::GoalRequest), goal clients →
    /// controller.
    GoalRequest,
    /// [`GoalStatus`](crate::controller_to_client::GoalStatus), controller → goal clients.
    GoalStatus,
}

impl Topic {
    /// Every topic.
    pub const ALL: [Topic; 7] = [
        Topic::JointState,
        Topic::TorqueCommand,
        Topic::RobotDescription,
        Topic::Telemetry,
        Topic::Histograms,
        Topic::GoalRequest,
        Topic::GoalStatus,
    ];

    /// The name segment after the prefix.
    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Topic::JointState => "joint_state",
            Topic::TorqueCommand => "torque_command",
            Topic::RobotDescription => "robot_description",
            Topic::Telemetry => "telemetry",
            Topic::Histograms => "histograms",
            Topic::GoalRequest => "goal_request",
            Topic::GoalStatus => "goal_status",
        }
    }

    /// The publish-subscribe settings both sides use when creating or opening the
    /// service of this topic.
    #[must_use]
    pub const fn qos(self) -> Qos {
        match self {
            // Latest sample only: a buffer of 1 that the newest sample overwrites. One plant
            // publishes; the controller and up to 7 observers (monitors, recorders) listen.
            Topic::JointState => Qos {
                history_size: 0,
                subscriber_max_buffer_size: 1,
                enable_safe_overflow: true,
                max_publishers: 1,
                max_subscribers: 8,
            },
            // Latest sample only. Up to 4 publishers: a controller starting while a stale or
            // stray one still holds a slot gets its own; the plant obeys only the publisher
            // of its session (`RUNTIME.md`, "Authority"). The plant and up to 3 observers.
            Topic::TorqueCommand => Qos {
                history_size: 0,
                subscriber_max_buffer_size: 1,
                enable_safe_overflow: true,
                max_publishers: 4,
                max_subscribers: 4,
            },
            // Handshake: a late subscriber gets the last description once the publisher
            // next calls `update_connections()` (or sends).
            Topic::RobotDescription => Qos {
                history_size: 1,
                subscriber_max_buffer_size: 1,
                enable_safe_overflow: true,
                max_publishers: 1,
                max_subscribers: 8,
            },
            // A monitor polling slower than 10 Hz still sees every sample, and the
            // controller never blocks (overflow drops the oldest). Up to 16 monitors.
            Topic::Telemetry => Qos {
                history_size: 1,
                subscriber_max_buffer_size: 16,
                enable_safe_overflow: true,
                max_publishers: 1,
                max_subscribers: 16,
            },
            // Intervals, not state: no history (a late monitor starts with the next
            // interval); 16 buffered cover a monitor polling as slowly as 1.6 s, and the
            // controller never blocks (overflow drops the oldest, which the monitor sees as
            // a gap in `sequence`).
            Topic::Histograms => Qos {
                history_size: 0,
                subscriber_max_buffer_size: 16,
                enable_safe_overflow: true,
                max_publishers: 1,
                max_subscribers: 16,
            },
            // Up to 8 clients at once; the controller drains every request (it wakes on the
            // event, and looks at least every millisecond), 64 buffered cover a burst of
            // 6.4 ms at 10 kHz. Overflow drops the oldest (a client never blocks): the
            // controller sees the gap in the client's sequence and says so in a status. The
            // controller and one observer.
            Topic::GoalRequest => Qos {
                history_size: 0,
                subscriber_max_buffer_size: 64,
                enable_safe_overflow: true,
                max_publishers: 8,
                max_subscribers: 2,
            },
            // A client that subscribes after sending (or `rac goal-status`) still gets the
            // last 16 statuses; 64 buffered for a client reading at 1 kHz through a
            // burst. The controller never blocks. Up to 16 clients and observers.
            Topic::GoalStatus => Qos {
                history_size: 16,
                subscriber_max_buffer_size: 64,
                enable_safe_overflow: true,
                max_publishers: 1,
                max_subscribers: 16,
            },
        }
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Publish-subscribe settings of a topic, as the iceoryx2 service builder takes them
/// (`.history_size(..)`, `.subscriber_max_buffer_size(..)`, `.enable_safe_overflow(..)`,
/// `.max_publishers(..)`, `.max_subscribers(..)`). When opening an existing service
/// iceoryx2 treats them as minimum requirements, so both sides must use the same values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Qos {
    /// Samples a late subscriber can receive on connection.
    pub history_size: usize,
    /// Samples a subscriber buffers (subscriber port `buffer_size` as well).
    pub subscriber_max_buffer_size: usize,
    /// The newest sample overwrites the oldest in a full buffer; the publisher never blocks.
    pub enable_safe_overflow: bool,
    /// Publishers at most.
    pub max_publishers: usize,
    /// Subscribers at most (the receiver plus recorders and monitors).
    pub max_subscribers: usize,
}

/// Event ids on every event service of this protocol. Both sides create or open event
/// services with `.event_id_max_value(event_id::MAX_VALUE)`,
/// `.notifier_created_event(EventId::new(event_id::NOTIFIER_CREATED))`,
/// `.notifier_dropped_event(EventId::new(event_id::NOTIFIER_DROPPED))` and
/// `.notifier_dead_event(EventId::new(event_id::NOTIFIER_DEAD))`.
pub mod event_id {
    /// A new sample was sent on the paired publish-subscribe service (the notifier's
    /// default event id: `.default_event_id(EventId::new(NEW_SAMPLE))`).
    pub const NEW_SAMPLE: usize = 1;
    /// A sender connected (emitted by iceoryx2 when the notifier is created).
    pub const NOTIFIER_CREATED: usize = 2;
    /// A sender left in order (emitted by iceoryx2 when the notifier is dropped).
    pub const NOTIFIER_DROPPED: usize = 3;
    /// A sender died (emitted by iceoryx2 when someone cleans up its dead node).
    pub const NOTIFIER_DEAD: usize = 4;
    /// Largest event id used (`event_id_max_value`).
    pub const MAX_VALUE: usize = 7;
}

/// Pattern of an iceoryx2 service of a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// The publish-subscribe service that carries the samples.
    Data,
    /// The event service that wakes the receiver.
    Event,
}

/// A prefix refused by [`ServiceNames::new`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PrefixError {
    /// Empty prefix.
    #[error("service prefix is empty")]
    Empty,
    /// Longer than [`MAX_PREFIX_LEN`].
    #[error("service prefix is {len} bytes long, at most {MAX_PREFIX_LEN} are allowed")]
    TooLong {
        /// Length in bytes.
        len: usize,
    },
    /// A character outside `A-Z a-z 0-9 _ - . /`.
    #[error(
        "service prefix has {character:?} at byte {index}; allowed are ASCII letters, digits, '_', '-', '.' and '/' between segments"
    )]
    InvalidCharacter {
        /// Byte index.
        index: usize,
        /// The character.
        character: char,
    },
    /// A leading, trailing or doubled `/`.
    #[error(
        "service prefix has an empty segment at byte {index} (leading, trailing or doubled '/')"
    )]
    EmptySegment {
        /// Byte index of the offending `/`.
        index: usize,
    },
}

/// Checks a service prefix: non-empty, at most [`MAX_PREFIX_LEN`] bytes, segments of ASCII
/// letters, digits, `_`, `-`, `.` separated by single `/`s (no leading or trailing `/`).
///
/// # Errors
/// The first [`PrefixError`] found.
pub fn validate_prefix(prefix: &str) -> Result<(), PrefixError> {
    if prefix.is_empty() {
        return Err(PrefixError::Empty);
    }
    let mut previous_was_separator = true; // a leading '/' is an empty segment
    for (index, character) in prefix.char_indices() {
        match character {
            '/' => {
                if previous_was_separator {
                    return Err(PrefixError::EmptySegment { index });
                }
                previous_was_separator = true;
            }
            'A'..='Z' | 'a'..='z' | '0'..='9' | '_' | '-' | '.' => previous_was_separator = false,
            _ => return Err(PrefixError::InvalidCharacter { index, character }),
        }
    }
    if previous_was_separator {
        return Err(PrefixError::EmptySegment {
            index: prefix.len() - 1,
        });
    }
    if prefix.len() > MAX_PREFIX_LEN {
        return Err(PrefixError::TooLong { len: prefix.len() });
    }
    Ok(())
}

/// The service names under one validated prefix. Owns the prefix (fixed buffer, no
/// allocation), so it can be stored and copied freely.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct ServiceNames {
    prefix: [u8; MAX_PREFIX_LEN],
    len: usize,
}

impl ServiceNames {
    /// Validates `prefix` (see [`validate_prefix`]) and keeps a copy.
    ///
    /// # Errors
    /// [`PrefixError`] if the prefix is refused.
    pub fn new(prefix: &str) -> Result<Self, PrefixError> {
        validate_prefix(prefix)?;
        let mut buffer = [0; MAX_PREFIX_LEN];
        buffer[..prefix.len()].copy_from_slice(prefix.as_bytes());
        Ok(Self {
            prefix: buffer,
            len: prefix.len(),
        })
    }

    /// The prefix.
    #[must_use]
    pub fn prefix(&self) -> &str {
        // Validated ASCII on construction.
        core::str::from_utf8(&self.prefix[..self.len]).unwrap_or_default()
    }

    /// Name of the publish-subscribe service of `topic`: `<prefix>/<topic>`.
    #[must_use]
    pub fn data(&self, topic: Topic) -> Name<'_> {
        Name {
            prefix: self.prefix(),
            topic,
            channel: Channel::Data,
        }
    }

    /// Name of the event service of `topic`: `<prefix>/<topic>/event`.
    #[must_use]
    pub fn event(&self, topic: Topic) -> Name<'_> {
        Name {
            prefix: self.prefix(),
            topic,
            channel: Channel::Event,
        }
    }

    /// Name of the `channel` service of `topic`.
    #[must_use]
    pub fn name(&self, topic: Topic, channel: Channel) -> Name<'_> {
        Name {
            prefix: self.prefix(),
            topic,
            channel,
        }
    }
}

impl Default for ServiceNames {
    /// The names under [`DEFAULT_PREFIX`].
    fn default() -> Self {
        Self::new(DEFAULT_PREFIX).unwrap_or_else(|_| unreachable!("DEFAULT_PREFIX is valid"))
    }
}

impl fmt::Debug for ServiceNames {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ServiceNames")
            .field("prefix", &self.prefix())
            .finish()
    }
}

/// One service name; `Display` writes it, [`to_fixed`](Self::to_fixed) stores it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Name<'a> {
    prefix: &'a str,
    topic: Topic,
    channel: Channel,
}

impl Name<'_> {
    /// The topic.
    #[must_use]
    pub const fn topic(&self) -> Topic {
        self.topic
    }

    /// Data or event service.
    #[must_use]
    pub const fn channel(&self) -> Channel {
        self.channel
    }

    /// Length of the name in bytes (≤ [`MAX_SERVICE_NAME_LEN`]).
    #[must_use]
    pub const fn len(&self) -> usize {
        let data = self.prefix.len() + 1 + self.topic.as_str().len();
        match self.channel {
            Channel::Data => data,
            Channel::Event => data + 1 + EVENT_SUFFIX.len(),
        }
    }

    /// Always false (names are never empty); for clippy's `len_without_is_empty`.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        false
    }

    /// The name in a fixed-capacity buffer, for `&str` without allocation.
    #[must_use]
    pub fn to_fixed(&self) -> FixedName {
        let mut name = FixedName {
            bytes: [0; MAX_SERVICE_NAME_LEN],
            len: 0,
        };
        for part in [self.prefix, "/", self.topic.as_str()] {
            name.push(part);
        }
        if self.channel == Channel::Event {
            name.push("/");
            name.push(EVENT_SUFFIX);
        }
        name
    }
}

impl fmt::Display for Name<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.prefix, self.topic.as_str())?;
        if self.channel == Channel::Event {
            write!(f, "/{EVENT_SUFFIX}")?;
        }
        Ok(())
    }
}

/// A service name stored in place (up to [`MAX_SERVICE_NAME_LEN`] bytes).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct FixedName {
    bytes: [u8; MAX_SERVICE_NAME_LEN],
    len: usize,
}

impl FixedName {
    /// Appends `part`; the prefix limit guarantees it fits.
    fn push(&mut self, part: &str) {
        let end = self.len + part.len();
        self.bytes[self.len..end].copy_from_slice(part.as_bytes());
        self.len = end;
    }

    /// The name.
    #[must_use]
    pub fn as_str(&self) -> &str {
        // Built from validated ASCII only.
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or_default()
    }
}

impl core::ops::Deref for FixedName {
    type Target = str;
    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl AsRef<str> for FixedName {
    fn as_ref(&self) -> &str {
        self.as_str()
    }
}

impl fmt::Display for FixedName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Debug for FixedName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}
