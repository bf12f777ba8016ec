//! The controller's goal ports: goal requests in ([`GoalRequestPort`], opened by the
//! control thread, whose ticks read them; their event service created but not listened
//! to: no thread waits for requests); goal statuses and their wake-up out
//! ([`GoalStatusPort`], opened by the controller's status thread, so that a client's
//! connecting to them costs the control thread nothing).

use super::Namespace;
use super::error::{OpenError, PortError};
use super::services::{event, node, notifier, publish_subscribe, publisher, subscriber};
use crate::client_to_controller::GoalRequest;
use crate::controller_to_client::GoalStatus;
use crate::service::{ServiceNames, Topic};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;

/// The iceoryx2 node name of the controller's goal ports.
pub const GOALS_NODE: &str = "rac-controller-goals";

/// The requests' port (create it on the thread that uses it: iceoryx2's `ipc::Service`
/// ports are not `Send`).
pub struct GoalRequestPort {
    _node: Node<ipc::Service>,
    requests: Subscriber<ipc::Service, GoalRequest, ()>,
    /// Kept so that the request event service exists for the clients' notifiers.
    _request_events: EventFactory<ipc::Service>,
}

impl GoalRequestPort {
    /// Creates a node [`GOALS_NODE`] and opens (or creates) the request services under
    /// `names` with the protocol's settings.
    ///
    /// # Errors
    /// [`OpenError`].
    pub fn open(names: &ServiceNames, namespace: &Namespace) -> Result<Self, OpenError> {
        let node = node(GOALS_NODE, namespace)?;
        let requests = subscriber(
            &publish_subscribe::<GoalRequest>(&node, names, Topic::GoalRequest)?,
            names,
            Topic::GoalRequest,
        )?;
        let request_events = event(&node, names, Topic::GoalRequest)?;
        Ok(Self {
            _node: node,
            requests,
            _request_events: request_events,
        })
    }

    /// The next request waiting, if any (oldest first). The first call after a client
    /// connected maps its memory (iceoryx2 allocates then, once per client).
    ///
    /// # Errors
    /// [`PortError::Receive`].
    pub fn next_request(&self) -> Result<Option<GoalRequest>, PortError> {
        Ok(self
            .requests
            .receive()
            .map_err(|cause| PortError::Receive {
                topic: Topic::GoalRequest,
                cause,
            })?
            .map(|r| *r))
    }
}

/// The statuses' port (create it on the thread that uses it).
pub struct GoalStatusPort {
    _node: Node<ipc::Service>,
    statuses: Publisher<ipc::Service, GoalStatus, ()>,
    status_events: Notifier<ipc::Service>,
}

impl GoalStatusPort {
    /// Creates a node [`GOALS_NODE`] and opens (or creates) the status services under
    /// `names` with the protocol's settings.
    ///
    /// # Errors
    /// [`OpenError`]; [`OpenError::Publisher`] if another controller publishes statuses
    /// on this prefix.
    pub fn open(names: &ServiceNames, namespace: &Namespace) -> Result<Self, OpenError> {
        let node = node(GOALS_NODE, namespace)?;
        let statuses = publisher(
            &publish_subscribe::<GoalStatus>(&node, names, Topic::GoalStatus)?,
            names,
            Topic::GoalStatus,
        )?;
        let status_events = notifier(&node, names, Topic::GoalStatus)?;
        Ok(Self {
            _node: node,
            statuses,
            status_events,
        })
    }

    /// Publishes a status and wakes the clients (never waits for a subscriber).
    ///
    /// # Errors
    /// [`PortError::Send`], [`PortError::Notify`].
    pub fn publish(&self, status: &GoalStatus) -> Result<(), PortError> {
        self.statuses
            .send_copy(*status)
            .map_err(|cause| PortError::Send {
                topic: Topic::GoalStatus,
                cause,
            })?;
        self.status_events
            .notify()
            .map_err(|cause| PortError::Notify {
                topic: Topic::GoalStatus,
                cause,
            })?;
        Ok(())
    }
}
