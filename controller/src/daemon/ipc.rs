//! The controller's iceoryx2 ports (created on the control thread: iceoryx2 ports are not
//! `Send`) and the handshake with the plant. See `protocol/RUNTIME.md`.

use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use protocol::controller_to_monitor::{HistogramSnapshot, Telemetry};
use protocol::controller_to_plant::TorqueCommand;
use protocol::ipc::{event, publish_subscribe};
use protocol::plant_to_controller::{JointState, RobotDescription};
use protocol::service::{ServiceNames, Topic, event_id};
use std::fmt::Debug;

/// Any iceoryx2 failure, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {what}: {detail}")]
pub struct IpcError {
    /// The operation.
    pub what: String,
    /// iceoryx2's error.
    pub detail: String,
}

/// The error of a failed `what`; builds nothing until it fails (it sits in the loop).
fn ipc<E: Debug>(what: &'static str) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError {
        what: what.into(),
        detail: format!("{e:?}"),
    }
}

/// What a new state's arrival looked like to the listener.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PeerEvents {
    /// A new-sample notification arrived.
    pub new_sample: bool,
    /// The plant's notifier is gone: it exited (dropped) or died (found dead).
    pub peer_gone: bool,
}

/// Every port of the controller.
pub struct Ports {
    node: Node<ipc::Service>,
    description: Subscriber<ipc::Service, RobotDescription, ()>,
    state: Subscriber<ipc::Service, JointState, ()>,
    state_events: Listener<ipc::Service>,
    command: Publisher<ipc::Service, TorqueCommand, ()>,
    command_events: Notifier<ipc::Service>,
    telemetry: Publisher<ipc::Service, Telemetry, ()>,
    histograms: Publisher<ipc::Service, HistogramSnapshot, ()>,
}

impl From<protocol::ipc::OpenError> for IpcError {
    fn from(e: protocol::ipc::OpenError) -> Self {
        Self {
            what: format!("open {}", e.service),
            detail: e.detail,
        }
    }
}

impl Ports {
    /// Creates the node `rac-controller` (which cleans up dead nodes of earlier runs) and
    /// every port under `prefix`.
    pub fn open(prefix: &str) -> Result<Self, IpcError> {
        set_log_level_from_env_or(LogLevel::Error);
        let names = ServiceNames::new(prefix).map_err(ipc("prefix"))?;
        let node = NodeBuilder::new()
            .name(&NodeName::new("rac-controller").map_err(ipc("node name"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(ipc("create node"))?;
        let state_buffer = Topic::JointState.qos().subscriber_max_buffer_size;
        Ok(Self {
            description: publish_subscribe::<RobotDescription>(
                &node,
                &names,
                Topic::RobotDescription,
            )?
            .subscriber_builder()
            .create()
            .map_err(ipc("robot description subscriber"))?,
            state: publish_subscribe::<JointState>(&node, &names, Topic::JointState)?
                .subscriber_builder()
                .buffer_size(state_buffer)
                .create()
                .map_err(ipc("joint state subscriber"))?,
            state_events: event(&node, &names, Topic::JointState)?
                .listener_builder()
                .create()
                .map_err(ipc("joint state listener"))?,
            command: publish_subscribe::<TorqueCommand>(&node, &names, Topic::TorqueCommand)?
                .publisher_builder()
                .create()
                .map_err(ipc(
                    "torque command publisher (is another controller running on this prefix?)",
                ))?,
            command_events: event(&node, &names, Topic::TorqueCommand)?
                .notifier_builder()
                .default_event_id(EventId::new(event_id::NEW_SAMPLE))
                .create()
                .map_err(ipc("torque command notifier"))?,
            telemetry: publish_subscribe::<Telemetry>(&node, &names, Topic::Telemetry)?
                .publisher_builder()
                .create()
                .map_err(ipc("telemetry publisher"))?,
            histograms: publish_subscribe::<HistogramSnapshot>(&node, &names, Topic::Histograms)?
                .publisher_builder()
                .create()
                .map_err(ipc("histogram publisher"))?,
            node,
        })
    }

    /// The plant's description, waiting up to `timeout` for it.
    pub fn wait_description(
        &self,
        timeout: Duration,
    ) -> Result<Option<RobotDescription>, IpcError> {
        let end = std::time::Instant::now() + timeout;
        loop {
            if let Some(d) = self
                .description
                .receive()
                .map_err(ipc("receive robot description"))?
            {
                return Ok(Some(*d));
            }
            if std::time::Instant::now() >= end {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Connects every port to the peers present now. iceoryx2 sets a connection up (with
    /// allocations) on a port's first use after a peer appears: done here, after the
    /// handshake, the loop's first ticks find them made (a monitor attaching later still
    /// costs the telemetry publisher one set-up).
    pub fn connect(&self) -> Result<(), IpcError> {
        self.state
            .update_connections()
            .map_err(ipc("joint state connections"))?;
        self.command
            .update_connections()
            .map_err(ipc("torque command connections"))?;
        self.command_events
            .update_connections()
            .map_err(ipc("torque command event connections"))?;
        self.telemetry
            .update_connections()
            .map_err(ipc("telemetry connections"))?;
        self.histograms
            .update_connections()
            .map_err(ipc("histogram connections"))
    }

    /// The newest joint state since the last call, if any.
    #[inline]
    pub fn newest_state(&self) -> Result<Option<JointState>, IpcError> {
        let mut newest = None;
        while let Some(s) = self.state.receive().map_err(ipc("receive joint state"))? {
            newest = Some(*s);
        }
        Ok(newest)
    }

    /// Drains the joint-state events without waiting.
    pub fn state_events(&self) -> Result<PeerEvents, IpcError> {
        let mut ev = PeerEvents::default();
        self.state_events
            .try_wait(|a| note(&mut ev, a.id.as_value()))
            .map_err(ipc("joint state events"))?;
        Ok(ev)
    }

    /// Waits up to `timeout` for joint-state events.
    pub fn wait_state_events(&self, timeout: Duration) -> Result<PeerEvents, IpcError> {
        let mut ev = PeerEvents::default();
        self.state_events
            .timed_wait(|a| note(&mut ev, a.id.as_value()), timeout)
            .map_err(ipc("wait for joint state"))?;
        Ok(ev)
    }

    /// Cleans up dead nodes so that a killed plant's notifier reports dead (not for the tick).
    pub fn clean_up_dead_nodes(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }

    /// Publishes a torque command and wakes the plant.
    #[inline]
    pub fn send_command(&self, cmd: &TorqueCommand) -> Result<(), IpcError> {
        self.command
            .send_copy(*cmd)
            .map_err(ipc("send torque command"))?;
        self.command_events
            .notify()
            .map_err(ipc("notify torque command"))?;
        Ok(())
    }

    /// Publishes telemetry and the interval's histograms (never waits for subscribers).
    pub fn send_telemetry(&self, t: &Telemetry, h: &HistogramSnapshot) -> Result<(), IpcError> {
        self.telemetry
            .send_copy(*t)
            .map_err(ipc("send telemetry"))?;
        self.histograms
            .send_copy(*h)
            .map_err(ipc("send histograms"))?;
        Ok(())
    }
}

fn note(ev: &mut PeerEvents, id: usize) {
    match id {
        event_id::NEW_SAMPLE => ev.new_sample = true,
        event_id::NOTIFIER_DROPPED | event_id::NOTIFIER_DEAD => ev.peer_gone = true,
        _ => {}
    }
}
