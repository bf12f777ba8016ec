//! Opening the protocol's iceoryx2 services with the settings every side must agree on
//! ([`Topic::qos`], the event ids of [`event_id`]), so that the plant, the controller, the
//! monitor and the tools open them one way (feature `ipc`, std).

extern crate std;

use crate::service::{ServiceNames, Topic, event_id};
use core::fmt::Debug;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::format;
use std::string::{String, ToString};

/// A service that could not be opened or created.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2 service {service}: {detail}")]
pub struct OpenError {
    /// The service's name.
    pub service: String,
    /// iceoryx2's error.
    pub detail: String,
}

/// Opens (or creates) the publish-subscribe service of `topic` with the protocol's QoS.
pub fn publish_subscribe<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<PubSubFactory<ipc::Service, T, ()>, OpenError> {
    pub_sub(node, names, topic, true)
}

/// Opens the publish-subscribe service of `topic` if it exists, never creating it: for
/// observers (the monitor, tests) that must not bring a service into being.
pub fn open_publish_subscribe<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<PubSubFactory<ipc::Service, T, ()>, OpenError> {
    pub_sub(node, names, topic, false)
}

fn pub_sub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
    create: bool,
) -> Result<PubSubFactory<ipc::Service, T, ()>, OpenError> {
    let qos = topic.qos();
    let service = names.data(topic).to_string();
    let err = |e: &dyn Debug| OpenError {
        service: service.clone(),
        detail: format!("{e:?}"),
    };
    let builder = node
        .service_builder(&ServiceName::new(&service).map_err(|e| err(&e))?)
        .publish_subscribe::<T>()
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .enable_safe_overflow(qos.enable_safe_overflow)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers);
    if create {
        builder.open_or_create().map_err(|e| err(&e))
    } else {
        builder.open().map_err(|e| err(&e))
    }
}

/// Opens (or creates) the event service of `topic` with the protocol's event ids.
pub fn event(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<EventFactory<ipc::Service>, OpenError> {
    let service = names.event(topic).to_string();
    let err = |e: &dyn Debug| OpenError {
        service: service.clone(),
        detail: format!("{e:?}"),
    };
    node.service_builder(&ServiceName::new(&service).map_err(|e| err(&e))?)
        .event()
        .event_id_max_value(event_id::MAX_VALUE)
        .notifier_created_event(EventId::new(event_id::NOTIFIER_CREATED))
        .notifier_dropped_event(EventId::new(event_id::NOTIFIER_DROPPED))
        .notifier_dead_event(EventId::new(event_id::NOTIFIER_DEAD))
        .open_or_create()
        .map_err(|e| err(&e))
}
