//! The controller's ports: the plant's description, joint states and their wake-up in;
//! torque commands and their wake-up, telemetry and histograms out.

use super::Namespace;
use super::error::{OpenError, PortError};
use super::services::{listener, node, notifier, publish_subscribe, publisher, subscriber};
use super::{CONTROLLER_NODE, PeerEvents};
use crate::controller_to_monitor::{HistogramSnapshot, Telemetry};
use crate::controller_to_plant::TorqueCommand;
use crate::plant_to_controller::{JointState, RobotDescription};
use crate::service::{ServiceNames, Topic};
use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

/// Every port of a controller (create them on the thread that uses them: iceoryx2's
/// `ipc::Service` ports are not `Send`).
pub struct ControllerPorts {
    node: Node<ipc::Service>,
    description: Subscriber<ipc::Service, RobotDescription, ()>,
    state: Subscriber<ipc::Service, JointState, ()>,
    state_events: Listener<ipc::Service>,
    command: Publisher<ipc::Service, TorqueCommand, ()>,
    command_events: Notifier<ipc::Service>,
    telemetry: Publisher<ipc::Service, Telemetry, ()>,
    histograms: Publisher<ipc::Service, HistogramSnapshot, ()>,
}

impl ControllerPorts {
    /// Creates the node [`CONTROLLER_NODE`] (which cleans up dead nodes of earlier runs)
    /// and every port under `names`.
    ///
    /// # Errors
    /// [`OpenError`]; [`OpenError::Publisher`] if another controller holds the torque
    /// command's publisher.
    pub fn open(names: &ServiceNames, namespace: &Namespace) -> Result<Self, OpenError> {
        let node = node(CONTROLLER_NODE, namespace)?;
        let description = subscriber(
            &publish_subscribe::<RobotDescription>(&node, names, Topic::RobotDescription)?,
            names,
            Topic::RobotDescription,
        )?;
        let state = subscriber(
            &publish_subscribe::<JointState>(&node, names, Topic::JointState)?,
            names,
            Topic::JointState,
        )?;
        let state_events = listener(&node, names, Topic::JointState)?;
        let command = publisher(
            &publish_subscribe::<TorqueCommand>(&node, names, Topic::TorqueCommand)?,
            names,
            Topic::TorqueCommand,
        )?;
        let command_events = notifier(&node, names, Topic::TorqueCommand)?;
        let telemetry = publisher(
            &publish_subscribe::<Telemetry>(&node, names, Topic::Telemetry)?,
            names,
            Topic::Telemetry,
        )?;
        let histograms = publisher(
            &publish_subscribe::<HistogramSnapshot>(&node, names, Topic::Histograms)?,
            names,
            Topic::Histograms,
        )?;
        Ok(Self {
            node,
            description,
            state,
            state_events,
            command,
            command_events,
            telemetry,
            histograms,
        })
    }

    /// The plant's description, if one has been published (it is kept in the history).
    ///
    /// # Errors
    /// [`PortError::Receive`].
    pub fn description(&self) -> Result<Option<RobotDescription>, PortError> {
        Ok(self
            .description
            .receive()
            .map_err(|cause| PortError::Receive {
                topic: Topic::RobotDescription,
                cause,
            })?
            .map(|d| *d))
    }

    /// Connects every port to the peers present now. iceoryx2 sets a connection up (with
    /// allocations) on a port's first use after a peer appears: done here, after the
    /// handshake, the loop's first ticks find them made (a monitor attaching later still
    /// costs the telemetry publisher one set-up).
    ///
    /// # Errors
    /// [`PortError::Connect`].
    pub fn connect(&self) -> Result<(), PortError> {
        let connect = |topic| move |cause| PortError::Connect { topic, cause };
        self.state
            .update_connections()
            .map_err(connect(Topic::JointState))?;
        self.command
            .update_connections()
            .map_err(connect(Topic::TorqueCommand))?;
        self.command_events
            .update_connections()
            .map_err(connect(Topic::TorqueCommand))?;
        self.telemetry
            .update_connections()
            .map_err(connect(Topic::Telemetry))?;
        self.histograms
            .update_connections()
            .map_err(connect(Topic::Histograms))
    }

    /// The newest joint state since the last call, if any (older ones are dropped).
    ///
    /// # Errors
    /// [`PortError::Receive`].
    #[inline]
    pub fn newest_state(&self) -> Result<Option<JointState>, PortError> {
        let mut newest = None;
        while let Some(s) = self.state.receive().map_err(|cause| PortError::Receive {
            topic: Topic::JointState,
            cause,
        })? {
            newest = Some(*s);
        }
        Ok(newest)
    }

    /// Drains the joint-state wake-ups without waiting.
    ///
    /// # Errors
    /// [`PortError::Wait`].
    pub fn state_events(&self) -> Result<PeerEvents, PortError> {
        let mut ev = PeerEvents::default();
        self.state_events
            .try_wait(|a| ev.note(a.id.as_value()))
            .map_err(|cause| PortError::Wait {
                topic: Topic::JointState,
                cause,
            })?;
        Ok(ev)
    }

    /// Waits up to `timeout` for a joint-state wake-up and takes the wake-ups; returns at
    /// once if a sample is already there or the plant's notifier is gone. It takes the
    /// pending wake-ups and looks at the subscriber before it blocks (`wait`'s `take,
    /// look, block`), so a state published just before it is never slept through.
    ///
    /// # Errors
    /// [`PortError::Wait`].
    pub fn wait_state_events(&self, timeout: Duration) -> Result<PeerEvents, PortError> {
        super::wait::take_look_block(
            &self.state_events,
            timeout,
            || self.state_events(),
            |taken| taken.peer_gone || self.state.has_samples().unwrap_or(true),
        )
    }

    /// Spins up to `spin` (at most `timeout`) for a joint-state sample (no system call),
    /// then, if none came, [`wait_state_events`](Self::wait_state_events). `None`: the
    /// spin saw a sample and left its wake-up pending, so the listener stays notified and
    /// the plant's next wake-ups cost it no system call either (iceoryx2 sends an event's
    /// datagram only to a listener that has taken the last one).
    ///
    /// # Errors
    /// [`PortError::Wait`].
    pub fn spin_then_wait_state_events(
        &self,
        timeout: Duration,
        spin: Duration,
    ) -> Result<Option<PeerEvents>, PortError> {
        if self.spin_for_state(spin.min(timeout)) {
            return Ok(None);
        }
        self.wait_state_events(timeout).map(Some)
    }

    /// Spins up to `spin` until a joint-state sample is there (no system call; its
    /// wake-up is left for the next wait to take); true if one came.
    #[inline]
    pub fn spin_for_state(&self, spin: Duration) -> bool {
        super::wait::spin_until(spin, || self.state.has_samples().unwrap_or(true))
    }

    /// Cleans up dead nodes, so that a killed plant's notifier reports dead. It allocates
    /// and takes about 85 µs: for a fault path, not for every tick.
    pub fn clean_up_dead_nodes(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }

    /// The 128-bit id of this controller's `torque_command` publisher: what the plant
    /// echoes in `JointState::session_holder` once this controller's claim opened its
    /// session.
    #[must_use]
    pub fn command_publisher_id(&self) -> u128 {
        self.command.id().value()
    }

    /// Publishes a torque command and wakes the plant.
    ///
    /// # Errors
    /// [`PortError::Send`], [`PortError::Notify`].
    #[inline]
    pub fn send_command(&self, cmd: &TorqueCommand) -> Result<(), PortError> {
        self.command
            .send_copy(*cmd)
            .map_err(|cause| PortError::Send {
                topic: Topic::TorqueCommand,
                cause,
            })?;
        self.command_events
            .notify()
            .map_err(|cause| PortError::Notify {
                topic: Topic::TorqueCommand,
                cause,
            })?;
        Ok(())
    }

    /// Publishes telemetry (never waits for subscribers).
    ///
    /// # Errors
    /// [`PortError::Send`].
    pub fn send_telemetry(&self, t: &Telemetry) -> Result<(), PortError> {
        self.telemetry
            .send_copy(*t)
            .map(|_| ())
            .map_err(|cause| PortError::Send {
                topic: Topic::Telemetry,
                cause,
            })
    }

    /// Publishes an interval's histograms (never waits for subscribers).
    ///
    /// # Errors
    /// [`PortError::Send`].
    pub fn send_histograms(&self, h: &HistogramSnapshot) -> Result<(), PortError> {
        self.histograms
            .send_copy(*h)
            .map(|_| ())
            .map_err(|cause| PortError::Send {
                topic: Topic::Histograms,
                cause,
            })
    }
}
