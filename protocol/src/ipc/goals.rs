//! The controller's goal ports, opened by its goal thread (not the real-time thread): goal
//! requests and their wake-up in; goal statuses and their wake-up out.

use super::Namespace;
use super::error::{OpenError, PortError};
use super::services::{listener, node, notifier, publish_subscribe, publisher, subscriber};
use crate::client_to_controller::GoalRequest;
use crate::controller_to_client::GoalStatus;
use crate::service::{ServiceNames, Topic};
use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// The iceoryx2 node name of the controller's goal thread.
pub const GOALS_NODE: &str = "rac-controller-goals";

/// The goal thread's ports (create them on the thread that uses them: iceoryx2's
/// `ipc::Service` ports are not `Send`).
pub struct GoalPorts {
    _node: Node<ipc::Service>,
    requests: Subscriber<ipc::Service, GoalRequest, ()>,
    request_events: Listener<ipc::Service>,
    statuses: Publisher<ipc::Service, GoalStatus, ()>,
    status_events: Notifier<ipc::Service>,
}

impl GoalPorts {
    /// Creates the node [`GOALS_NODE`] and opens (or creates) the goal services under
    /// `names` with the protocol's settings.
    ///
    /// # Errors
    /// [`OpenError`]; [`OpenError::Publisher`] if another controller publishes statuses
    /// on this prefix.
    pub fn open(names: &ServiceNames, namespace: &Namespace) -> Result<Self, OpenError> {
        let node = node(GOALS_NODE, namespace)?;
        let requests = subscriber(
            &publish_subscribe::<GoalRequest>(&node, names, Topic::GoalRequest)?,
            names,
            Topic::GoalRequest,
        )?;
        let request_events = listener(&node, names, Topic::GoalRequest)?;
        let statuses = publisher(
            &publish_subscribe::<GoalStatus>(&node, names, Topic::GoalStatus)?,
            names,
            Topic::GoalStatus,
        )?;
        let status_events = notifier(&node, names, Topic::GoalStatus)?;
        Ok(Self {
            _node: node,
            requests,
            request_events,
            statuses,
            status_events,
        })
    }

    /// The next request waiting, if any (oldest first).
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

    /// Waits up to `timeout` for a request's wake-up (returns at once if a request is
    /// there), taking the wake-ups (`wait`'s take, look, block).
    ///
    /// # Errors
    /// [`PortError::Wait`].
    pub fn wait_for_request(&self, timeout: Duration) -> Result<(), PortError> {
        let take = || {
            self.request_events
                .try_wait(|_| ())
                .map(|_| ())
                .map_err(|cause| PortError::Wait {
                    topic: Topic::GoalRequest,
                    cause,
                })
        };
        super::wait::take_look_block(&self.request_events, timeout, take, |()| {
            self.requests.has_samples().unwrap_or(true)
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
