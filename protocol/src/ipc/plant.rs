//! A plant's ports: its description, joint states and their wake-up out; torque
//! commands and their wake-up in.

use super::Namespace;
use super::PLANT_NODE;
use super::error::{OpenError, PortError};
use super::services::{listener, node, notifier, publish_subscribe, publisher, subscriber};
use crate::controller_to_plant::TorqueCommand;
use crate::plant_to_controller::{JointState, RobotDescription};
use crate::service::{ServiceNames, Topic};
use core::time::Duration;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

/// Every port of a plant (create them on the thread that uses them: iceoryx2's
/// `ipc::Service` ports are not `Send`).
pub struct PlantPorts {
    /// Owns the ports' node; kept for the life of the ports.
    _node: Node<ipc::Service>,
    state: Publisher<ipc::Service, JointState, ()>,
    state_event: Notifier<ipc::Service>,
    description: Publisher<ipc::Service, RobotDescription, ()>,
    commands: Subscriber<ipc::Service, TorqueCommand, ()>,
    command_event: Listener<ipc::Service>,
}

impl PlantPorts {
    /// Creates the node [`PLANT_NODE`] and every port under `names`. Creating the node
    /// cleans up dead nodes; this cleans up once more, so that the publishers of a killed
    /// plant (one publisher per service) are gone before ours are created.
    ///
    /// # Errors
    /// [`OpenError`]; [`OpenError::Publisher`] if another plant runs on this prefix.
    pub fn open(names: &ServiceNames, namespace: &Namespace) -> Result<Self, OpenError> {
        let node = node(PLANT_NODE, namespace)?;
        let _ = node.try_cleanup_dead_nodes();
        let state = publisher(
            &publish_subscribe::<JointState>(&node, names, Topic::JointState)?,
            names,
            Topic::JointState,
        )?;
        let state_event = notifier(&node, names, Topic::JointState)?;
        let description = publisher(
            &publish_subscribe::<RobotDescription>(&node, names, Topic::RobotDescription)?,
            names,
            Topic::RobotDescription,
        )?;
        let commands = subscriber(
            &publish_subscribe::<TorqueCommand>(&node, names, Topic::TorqueCommand)?,
            names,
            Topic::TorqueCommand,
        )?;
        let command_event = listener(&node, names, Topic::TorqueCommand)?;
        Ok(Self {
            _node: node,
            state,
            state_event,
            description,
            commands,
            command_event,
        })
    }

    /// Publishes the robot description (kept in the history for late controllers).
    ///
    /// # Errors
    /// [`PortError::Send`].
    pub fn publish_description(&self, d: &RobotDescription) -> Result<(), PortError> {
        self.description
            .send_copy(*d)
            .map(|_| ())
            .map_err(|cause| PortError::Send {
                topic: Topic::RobotDescription,
                cause,
            })
    }

    /// Connects every port to the peers present now (it allocates: for the set-up).
    ///
    /// # Errors
    /// [`PortError::Connect`].
    pub fn connect(&self) -> Result<(), PortError> {
        let connect = |topic| move |cause| PortError::Connect { topic, cause };
        self.state
            .update_connections()
            .map_err(connect(Topic::JointState))?;
        self.state_event
            .update_connections()
            .map_err(connect(Topic::JointState))?;
        self.description
            .update_connections()
            .map_err(connect(Topic::RobotDescription))?;
        self.commands
            .update_connections()
            .map_err(connect(Topic::TorqueCommand))
    }

    /// Sends a joint state (loaned in place, no copy beyond the sample's), wakes the
    /// controller, and lets a late subscriber of the description get it from the history.
    ///
    /// # Errors
    /// [`PortError::Loan`], [`PortError::Send`], [`PortError::Notify`],
    /// [`PortError::Connect`].
    #[inline]
    pub fn send_state(&self, s: &JointState) -> Result<(), PortError> {
        let topic = Topic::JointState;
        let sample = self
            .state
            .loan_uninit()
            .map_err(|cause| PortError::Loan { topic, cause })?;
        sample
            .write_payload(*s)
            .send()
            .map_err(|cause| PortError::Send { topic, cause })?;
        self.state_event
            .notify()
            .map_err(|cause| PortError::Notify { topic, cause })?;
        self.description
            .update_connections()
            .map_err(|cause| PortError::Connect {
                topic: Topic::RobotDescription,
                cause,
            })
    }

    /// Every command received since the last call, in order, each with the id of the
    /// iceoryx2 publisher that sent it (the plant obeys one publisher: the session's).
    ///
    /// # Errors
    /// [`PortError::Receive`].
    #[inline]
    pub fn receive_commands(
        &self,
        mut each: impl FnMut(&TorqueCommand, u128),
    ) -> Result<(), PortError> {
        while let Some(sample) = self
            .commands
            .receive()
            .map_err(|cause| PortError::Receive {
                topic: Topic::TorqueCommand,
                cause,
            })?
        {
            each(&sample, sample.header().publisher_id().value());
        }
        Ok(())
    }

    /// Consumes pending command wake-ups without waiting (they carry no data).
    ///
    /// # Errors
    /// [`PortError::Wait`].
    pub fn drain_command_events(&self) -> Result<(), PortError> {
        match self.command_event.try_wait(|_| {}) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(cause) => Err(PortError::Wait {
                topic: Topic::TorqueCommand,
                cause,
            }),
        }
    }

    /// Waits up to `timeout` for a command wake-up (a signal ends the wait early), after
    /// spinning up to `spin` (at most `timeout`) for a command sample (no system call;
    /// zero: no spin).
    ///
    /// A sample seen by the spin returns at once and leaves its wake-up pending: the
    /// listener stays notified, so the controller's next wake-ups cost it no system call
    /// either (iceoryx2 sends an event's datagram only to a listener that has taken the
    /// last one). Otherwise it takes the pending wake-ups, looks once more for a sample
    /// (one whose wake-up it just took), and only then blocks (`wait`'s `take, look,
    /// block`).
    ///
    /// # Errors
    /// [`PortError::Wait`].
    pub fn wait_command_event(&self, timeout: Duration, spin: Duration) -> Result<(), PortError> {
        let sample = || self.commands.has_samples().unwrap_or(true);
        if super::wait::spin_until(spin.min(timeout), sample) {
            return Ok(());
        }
        super::wait::take_look_block(
            &self.command_event,
            timeout,
            || self.drain_command_events(),
            |()| sample(),
        )
    }
}
