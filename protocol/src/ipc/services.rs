//! Opening the protocol's iceoryx2 services with the settings every side must agree on
//! ([`Topic::qos`], the event ids of [`event_id`]), and the nodes the roles run on.

use super::Namespace;
use super::error::OpenError;
use crate::service::{Qos, ServiceNames, Topic, event_id};
use core::fmt::Debug;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

/// The iceoryx2 node of a role in `namespace`: iceoryx2's own signal handling off (every
/// process handles SIGINT/SIGTERM itself), its log quiet unless `IOX2_LOG_LEVEL` says
/// otherwise, its configuration the namespace's (never a config file). Creating a node
/// also cleans up the resources of dead nodes of earlier runs.
///
/// # Errors
/// [`OpenError::Node`].
pub fn node(name: &'static str, namespace: &Namespace) -> Result<Node<ipc::Service>, OpenError> {
    set_log_level_from_env_or(LogLevel::Error);
    let node_name = NodeName::new(name).map_err(|_| OpenError::Node {
        name,
        cause: iceoryx2::node::NodeCreationFailure::InternalError,
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(namespace.config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|cause| OpenError::Node { name, cause })
}

/// The builder of `topic`'s publish-subscribe service with the protocol's QoS.
fn builder<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    service: &str,
    topic: Topic,
) -> iceoryx2::service::builder::publish_subscribe::Builder<T, (), ipc::Service> {
    let qos = topic.qos();
    node.service_builder(&service_name(service))
        .publish_subscribe::<T>()
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .enable_safe_overflow(qos.enable_safe_overflow)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
}

/// Refuses a service whose settings are not exactly the protocol's: iceoryx2 treats the
/// requested settings as minimums when it opens a service, so a service made beforehand
/// by someone else with more publishers, say, would otherwise be accepted.
fn verify<T: Debug + ZeroCopySend + 'static>(
    factory: PubSubFactory<ipc::Service, T, ()>,
    service: String,
    topic: Topic,
) -> Result<PubSubFactory<ipc::Service, T, ()>, OpenError> {
    let c = factory.static_config();
    let found = Qos {
        history_size: c.history_size(),
        subscriber_max_buffer_size: c.subscriber_max_buffer_size(),
        enable_safe_overflow: c.has_safe_overflow(),
        max_publishers: c.max_publishers(),
        max_subscribers: c.max_subscribers(),
    };
    if found == topic.qos() {
        Ok(factory)
    } else {
        Err(OpenError::Settings {
            service,
            found,
            expected: topic.qos(),
        })
    }
}

/// Opens (or creates) the publish-subscribe service of `topic` with the protocol's QoS,
/// and refuses it unless its settings are exactly those.
pub(crate) fn publish_subscribe<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<PubSubFactory<ipc::Service, T, ()>, OpenError> {
    let service = names.data(topic).to_string();
    let factory = builder::<T>(node, &service, topic)
        .open_or_create()
        .map_err(|cause| OpenError::PublishSubscribe {
            service: service.clone(),
            cause,
        })?;
    verify(factory, service, topic)
}

/// A subscriber on `factory`, the service of `topic`, its buffer the protocol's
/// ([`Qos::subscriber_max_buffer_size`]).
pub(crate) fn subscriber<T: Debug + ZeroCopySend + 'static>(
    factory: &PubSubFactory<ipc::Service, T, ()>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<Subscriber<ipc::Service, T, ()>, OpenError> {
    factory
        .subscriber_builder()
        .buffer_size(topic.qos().subscriber_max_buffer_size)
        .create()
        .map_err(|cause| OpenError::Subscriber {
            service: names.data(topic).to_string(),
            cause,
        })
}

/// A publisher on `factory`, the service of `topic`. When every publisher slot is taken the
/// refusal names the processes holding them: their pids from iceoryx2's node ids, their
/// names from `/proc/<pid>/comm`.
pub(crate) fn publisher<T: Debug + ZeroCopySend + 'static>(
    factory: &PubSubFactory<ipc::Service, T, ()>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<Publisher<ipc::Service, T, ()>, OpenError> {
    factory.publisher_builder().create().map_err(|cause| {
        let holders = if cause == PublisherCreateError::ExceedsMaxSupportedPublishers {
            holders(factory)
        } else {
            String::new()
        };
        OpenError::Publisher {
            service: names.data(topic).to_string(),
            prefix: names.prefix().to_string(),
            topic,
            cause,
            holders,
        }
    })
}

/// The processes holding `factory`'s publishers: "pid 1234 (rac-plant)", `; `-separated.
fn holders<T: Debug + ZeroCopySend + 'static>(
    factory: &PubSubFactory<ipc::Service, T, ()>,
) -> String {
    let mut pids = Vec::new();
    factory.dynamic_config().list_publishers(|p| {
        if let Ok(pid) = p.node_id.pid::<ipc::Service>() {
            pids.push(pid.value());
        }
        CallbackProgression::Continue
    });
    pids.iter()
        .map(
            |pid| match std::fs::read_to_string(format!("/proc/{pid}/comm")) {
                Ok(name) => format!("pid {pid} ({})", name.trim()),
                Err(_) => format!("pid {pid}, no longer running"),
            },
        )
        .collect::<Vec<_>>()
        .join("; ")
}

/// Opens the publish-subscribe service of `topic` if it exists, never creating it: for
/// observers (the monitor, tests) that must not bring a service into being.
pub(crate) fn observe<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<PubSubFactory<ipc::Service, T, ()>, OpenError> {
    let service = names.data(topic).to_string();
    let factory = builder::<T>(node, &service, topic)
        .open()
        .map_err(|cause| match cause {
            PublishSubscribeOpenError::DoesNotExist => OpenError::Missing {
                service: service.clone(),
            },
            cause => OpenError::Observe {
                service: service.clone(),
                cause,
            },
        })?;
    verify(factory, service, topic)
}

/// A listener on the event service of `topic` (the waiting side of its wake-ups).
pub(crate) fn listener(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<Listener<ipc::Service>, OpenError> {
    event(node, names, topic)?
        .listener_builder()
        .create()
        .map_err(|cause| OpenError::Listener {
            service: names.event(topic).to_string(),
            cause,
        })
}

/// A notifier on the event service of `topic`, notifying [`event_id::NEW_SAMPLE`].
pub(crate) fn notifier(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<Notifier<ipc::Service>, OpenError> {
    event(node, names, topic)?
        .notifier_builder()
        .default_event_id(EventId::new(event_id::NEW_SAMPLE))
        .create()
        .map_err(|cause| OpenError::Notifier {
            service: names.event(topic).to_string(),
            cause,
        })
}

/// Opens (or creates) the event service of `topic` with the protocol's event ids.
pub(crate) fn event(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<EventFactory<ipc::Service>, OpenError> {
    let service = names.event(topic).to_string();
    let factory = node
        .service_builder(&service_name(&service))
        .event()
        .event_id_max_value(event_id::MAX_VALUE)
        .notifier_created_event(EventId::new(event_id::NOTIFIER_CREATED))
        .notifier_dropped_event(EventId::new(event_id::NOTIFIER_DROPPED))
        .notifier_dead_event(EventId::new(event_id::NOTIFIER_DEAD))
        .open_or_create()
        .map_err(|cause| OpenError::Event {
            service: service.clone(),
            cause,
        })?;
    let c = factory.static_config();
    let id = |e: Option<EventId>| e.map(|e| e.as_value());
    let ours = c.event_id_max_value() == event_id::MAX_VALUE
        && id(c.notifier_created_event()) == Some(event_id::NOTIFIER_CREATED)
        && id(c.notifier_dropped_event()) == Some(event_id::NOTIFIER_DROPPED)
        && id(c.notifier_dead_event()) == Some(event_id::NOTIFIER_DEAD);
    if ours {
        Ok(factory)
    } else {
        Err(OpenError::EventSettings { service })
    }
}

/// The iceoryx2 name of a service name this crate built (validated prefix, known topic:
/// always a valid iceoryx2 service name).
fn service_name(name: &str) -> ServiceName {
    ServiceName::new(name).unwrap_or_else(|_| unreachable!("protocol service names are valid"))
}
