//! A goal client's ports: requests and their wake-up out; the controller's goal statuses
//! and their wake-up in. The data services are opened, never created: a client finds out
//! at once that no controller accepts goals on its prefix.

use super::Namespace;
use super::error::{OpenError, PortError};
use super::services::{listener, node, notifier, observe, publisher, subscriber};
use crate::client_to_controller::GoalRequest;
use crate::controller_to_client::GoalStatus;
use crate::service::{ServiceNames, Topic};
use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// The iceoryx2 node name of a goal client.
pub const CLIENT_NODE: &str = "rac-goal-client";

/// A goal client's ports (create them on the thread that uses them).
pub struct ClientPorts {
    _node: Node<ipc::Service>,
    requests: Publisher<ipc::Service, GoalRequest, ()>,
    request_events: Notifier<ipc::Service>,
    statuses: Subscriber<ipc::Service, GoalStatus, ()>,
    status_events: Listener<ipc::Service>,
}

impl ClientPorts {
    /// Creates the node [`CLIENT_NODE`] and opens the goal services under `names`; the
    /// status subscriber first, so that no status of a request sent after this is missed
    /// (it receives the last 16 statuses sent before, too).
    ///
    /// # Errors
    /// [`OpenError::Missing`] when no controller has created the goal services (none runs
    /// on this prefix, or it is older than goals); [`OpenError::Publisher`] when every
    /// publisher slot is taken (8 clients at once); others.
    pub fn open(names: &ServiceNames, namespace: &Namespace) -> Result<Self, OpenError> {
        let node = node(CLIENT_NODE, namespace)?;
        let statuses = subscriber(
            &observe::<GoalStatus>(&node, names, Topic::GoalStatus)?,
            names,
            Topic::GoalStatus,
        )?;
        let status_events = listener(&node, names, Topic::GoalStatus)?;
        let requests = publisher(
            &observe::<GoalRequest>(&node, names, Topic::GoalRequest)?,
            names,
            Topic::GoalRequest,
        )?;
        let request_events = notifier(&node, names, Topic::GoalRequest)?;
        Ok(Self {
            _node: node,
            requests,
            request_events,
            statuses,
            status_events,
        })
    }

    /// Publishes a request (the controller's next tick reads it) and notifies its event.
    ///
    /// # Errors
    /// [`PortError::Send`], [`PortError::Notify`].
    pub fn send(&self, request: &GoalRequest) -> Result<(), PortError> {
        self.requests
            .send_copy(*request)
            .map_err(|cause| PortError::Send {
                topic: Topic::GoalRequest,
                cause,
            })?;
        self.request_events
            .notify()
            .map_err(|cause| PortError::Notify {
                topic: Topic::GoalRequest,
                cause,
            })?;
        Ok(())
    }

    /// The next status waiting, if any (oldest first).
    ///
    /// # Errors
    /// [`PortError::Receive`].
    pub fn next_status(&self) -> Result<Option<GoalStatus>, PortError> {
        Ok(self
            .statuses
            .receive()
            .map_err(|cause| PortError::Receive {
                topic: Topic::GoalStatus,
                cause,
            })?
            .map(|s| *s))
    }

    /// Waits up to `timeout` for a status's wake-up (returns at once if a status is
    /// there), taking the wake-ups.
    ///
    /// # Errors
    /// [`PortError::Wait`].
    pub fn wait_for_status(&self, timeout: Duration) -> Result<(), PortError> {
        let take = || {
            self.status_events
                .try_wait(|_| ())
                .map(|_| ())
                .map_err(|cause| PortError::Wait {
                    topic: Topic::GoalStatus,
                    cause,
                })
        };
        super::wait::take_look_block(&self.status_events, timeout, take, |()| {
            self.statuses.has_samples().unwrap_or(true)
        })
    }
}
