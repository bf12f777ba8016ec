//! An observer's ports: the controller's telemetry, histograms and goal statuses in, and,
//! on request, the plant's joint states. The services are opened, never created (an observer must not
//! bring a service into being), as they appear: a monitor may attach before the
//! controller starts.

use super::MONITOR_NODE;
use super::Namespace;
use super::error::{OpenError, PortError};
use super::services::{node, observe, subscriber};
use crate::controller_to_client::GoalStatus;
use crate::controller_to_monitor::{HistogramSnapshot, Telemetry};
use crate::plant_to_controller::JointState;
use crate::service::{ServiceNames, Topic};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// A monitor's node and its two subscribers, each opened once its service exists.
pub struct MonitorPorts {
    names: ServiceNames,
    node: Node<ipc::Service>,
    telemetry: Option<Subscriber<ipc::Service, Telemetry, ()>>,
    histograms: Option<Subscriber<ipc::Service, HistogramSnapshot, ()>>,
    goals: Option<Subscriber<ipc::Service, GoalStatus, ()>>,
    states: Option<Subscriber<ipc::Service, JointState, ()>>,
}

impl MonitorPorts {
    /// The node [`MONITOR_NODE`], no subscriber yet.
    ///
    /// # Errors
    /// [`OpenError::Node`].
    pub fn new(names: &ServiceNames, namespace: &Namespace) -> Result<Self, OpenError> {
        Ok(Self {
            names: *names,
            node: node(MONITOR_NODE, namespace)?,
            telemetry: None,
            histograms: None,
            goals: None,
            states: None,
        })
    }

    /// Opens the services not open yet; `Ok(true)` once both are.
    ///
    /// # Errors
    /// Why the telemetry service could not be opened ([`OpenError::Missing`] while the
    /// controller has not created it). A missing histograms service is not an error: a
    /// controller without it still has its telemetry; nor is a missing goal status
    /// service (a controller older than goals).
    pub fn open_missing(&mut self) -> Result<bool, OpenError> {
        if self.telemetry.is_none() {
            self.telemetry = Some(self.subscribe(Topic::Telemetry)?);
        }
        if self.histograms.is_none() {
            self.histograms = self.subscribe(Topic::Histograms).ok();
        }
        if self.goals.is_none() {
            self.goals = self.subscribe(Topic::GoalStatus).ok();
        }
        Ok(self.histograms.is_some())
    }

    fn subscribe<T: core::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        topic: Topic,
    ) -> Result<Subscriber<ipc::Service, T, ()>, OpenError> {
        subscriber(
            &observe::<T>(&self.node, &self.names, topic)?,
            &self.names,
            topic,
        )
    }

    /// Subscribes to the plant's joint states, if not yet.
    ///
    /// # Errors
    /// Why the service could not be opened ([`OpenError::Missing`] while no plant runs).
    pub fn watch_states(&mut self) -> Result<(), OpenError> {
        if self.states.is_none() {
            self.states = Some(self.subscribe(Topic::JointState)?);
        }
        Ok(())
    }

    /// The next joint state waiting, if any (after [`watch_states`](Self::watch_states)).
    ///
    /// # Errors
    /// [`PortError::Receive`].
    pub fn state(&self) -> Result<Option<JointState>, PortError> {
        receive(self.states.as_ref(), Topic::JointState)
    }

    /// True once the telemetry subscriber is open.
    #[must_use]
    pub fn has_telemetry(&self) -> bool {
        self.telemetry.is_some()
    }

    /// The next telemetry sample waiting, if any.
    ///
    /// # Errors
    /// [`PortError::Receive`].
    pub fn telemetry(&self) -> Result<Option<Telemetry>, PortError> {
        receive(self.telemetry.as_ref(), Topic::Telemetry)
    }

    /// The next goal status waiting, if any (oldest first; on attaching, the controller's
    /// last 16 come first).
    ///
    /// # Errors
    /// [`PortError::Receive`].
    pub fn goal_status(&self) -> Result<Option<GoalStatus>, PortError> {
        receive(self.goals.as_ref(), Topic::GoalStatus)
    }

    /// The next histogram snapshot waiting, if any.
    ///
    /// # Errors
    /// [`PortError::Receive`].
    pub fn histograms(&self) -> Result<Option<HistogramSnapshot>, PortError> {
        receive(self.histograms.as_ref(), Topic::Histograms)
    }
}

fn receive<T: core::fmt::Debug + ZeroCopySend + Copy + 'static>(
    subscriber: Option<&Subscriber<ipc::Service, T, ()>>,
    topic: Topic,
) -> Result<Option<T>, PortError> {
    let Some(s) = subscriber else {
        return Ok(None);
    };
    Ok(s.receive()
        .map_err(|cause| PortError::Receive { topic, cause })?
        .map(|sample| *sample))
}
