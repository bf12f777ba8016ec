//! The errors of the role ports, one enum per kind of operation, each variant naming the
//! service and carrying iceoryx2's own cause. [`PortError`] (operations on open ports) is
//! `Copy`: an error in the loop allocates nothing; [`OpenError`] (set-up) owns the service's
//! name.

use crate::service::{Qos, Topic};
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use std::format;
use std::string::String;

/// Opening a role's node, services or ports failed (set-up).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OpenError {
    /// The iceoryx2 node could not be created (permissions of the iceoryx2 root, a
    /// corrupted namespace).
    #[error("create the iceoryx2 node {name}: {cause}")]
    Node {
        /// The node's name.
        name: &'static str,
        /// iceoryx2's cause.
        cause: NodeCreationFailure,
    },
    /// A publish-subscribe service could not be opened or created with the protocol's
    /// settings (another protocol version, other settings, permissions).
    #[error("open or create {service}: {cause}")]
    PublishSubscribe {
        /// The service.
        service: String,
        /// iceoryx2's cause.
        cause: PublishSubscribeOpenOrCreateError,
    },
    /// An event service could not be opened or created with the protocol's event ids.
    #[error("open or create {service}: {cause}")]
    Event {
        /// The service.
        service: String,
        /// iceoryx2's cause.
        cause: EventOpenOrCreateError,
    },
    /// A service exists with settings other than the protocol's (made beforehand by
    /// another process, or by another version): refused.
    #[error(
        "{service} exists with other settings ({found:?}) than the protocol's ({expected:?}): another program made it; stop it, or use another prefix"
    )]
    Settings {
        /// The service.
        service: String,
        /// Its settings.
        found: Qos,
        /// The protocol's.
        expected: Qos,
    },
    /// An event service exists with event ids other than the protocol's: refused.
    #[error(
        "{service} exists with other event ids than the protocol's: another program made it; stop it, or use another prefix"
    )]
    EventSettings {
        /// The service.
        service: String,
    },
    /// An observer's service does not exist (yet): nobody publishes on it.
    #[error("{service} does not exist")]
    Missing {
        /// The service.
        service: String,
    },
    /// An observer's service exists but could not be opened with the protocol's settings.
    #[error("open {service}: {cause}")]
    Observe {
        /// The service.
        service: String,
        /// iceoryx2's cause.
        cause: PublishSubscribeOpenError,
    },
    /// A publisher could not be created; `ExceedsMaxSupportedPublishers` means other
    /// processes hold the publisher slots (another plant or controller on this prefix),
    /// and the message names them.
    #[error("{}", publisher_refusal(service, prefix, *topic, *cause, holders))]
    Publisher {
        /// The service.
        service: String,
        /// The services' prefix.
        prefix: String,
        /// The topic.
        topic: Topic,
        /// iceoryx2's cause.
        cause: PublisherCreateError,
        /// Who holds the slots, "pid 1234 (rac-plant)", when every slot is taken.
        holders: String,
    },
    /// A subscriber could not be created; `ExceedsMaxSupportedSubscribers` means the
    /// service's subscriber slots are all taken.
    #[error("subscriber of {service}: {cause}{}", subscriber_hint(*.cause))]
    Subscriber {
        /// The service.
        service: String,
        /// iceoryx2's cause.
        cause: SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("notifier of {service}: {cause}")]
    Notifier {
        /// The service.
        service: String,
        /// iceoryx2's cause.
        cause: NotifierCreateError,
    },
    /// A listener could not be created.
    #[error("listener of {service}: {cause}")]
    Listener {
        /// The service.
        service: String,
        /// iceoryx2's cause.
        cause: ListenerCreateError,
    },
}

fn subscriber_hint(cause: SubscriberCreateError) -> &'static str {
    if cause == SubscriberCreateError::ExceedsMaxSupportedSubscribers {
        " (every subscriber slot is taken: detach a monitor or observer; RUNTIME.md gives the limits)"
    } else {
        ""
    }
}

/// What [`OpenError::Publisher`] says: for want of a slot, who holds it and what to do.
fn publisher_refusal(
    service: &str,
    prefix: &str,
    topic: Topic,
    cause: PublisherCreateError,
    holders: &str,
) -> String {
    if cause != PublisherCreateError::ExceedsMaxSupportedPublishers {
        return format!("publisher of {service}: {cause}");
    }
    let role = match topic {
        Topic::JointState | Topic::RobotDescription => "plant",
        Topic::TorqueCommand | Topic::Telemetry | Topic::Histograms | Topic::GoalStatus => {
            "controller"
        }
        Topic::GoalRequest => "goal client",
    };
    let who = if holders.is_empty() {
        "its process unknown".into()
    } else {
        holders.replace("; ", ", ")
    };
    format!(
        "another {role} already serves prefix {prefix} ({who}; {service} has no free publisher slot): stop it, or start this one with another --prefix"
    )
}

/// An operation on open ports failed (in the loop).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PortError {
    /// No sample memory could be loaned for `topic`.
    #[error("loan a {topic} sample: {cause}")]
    Loan {
        /// The topic.
        topic: Topic,
        /// iceoryx2's cause.
        cause: LoanError,
    },
    /// A `topic` sample could not be sent.
    #[error("send {topic}: {cause}")]
    Send {
        /// The topic.
        topic: Topic,
        /// iceoryx2's cause.
        cause: SendError,
    },
    /// A `topic` sample could not be received.
    #[error("receive {topic}: {cause}")]
    Receive {
        /// The topic.
        topic: Topic,
        /// iceoryx2's cause.
        cause: ReceiveError,
    },
    /// The wake-up of `topic` could not be sent.
    #[error("notify {topic}: {cause}")]
    Notify {
        /// The topic.
        topic: Topic,
        /// iceoryx2's cause.
        cause: NotifierNotifyError,
    },
    /// Waiting for the wake-up of `topic` failed.
    #[error("wait for {topic}: {cause}")]
    Wait {
        /// The topic.
        topic: Topic,
        /// iceoryx2's cause.
        cause: ListenerWaitError,
    },
    /// Connecting `topic`'s port to its peers failed.
    #[error("connect {topic}: {cause:?}")]
    Connect {
        /// The topic.
        topic: Topic,
        /// iceoryx2's cause.
        cause: ConnectionFailure,
    },
}
