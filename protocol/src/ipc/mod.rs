//! The role ports (feature `ipc`, std): the one way every process opens the protocol's
//! iceoryx2 services. A plant (the simulator, a bridge, a test's fake plant) opens
//! [`PlantPorts`], a controller (the daemon, a test's fake controller) [`ControllerPorts`],
//! an observer (the monitor) [`MonitorPorts`], a goal client [`ClientPorts`] and the
//! controller's goal ports [`GoalRequestPort`] and [`GoalStatusPort`]; each with the settings of [`Topic::qos`] and
//! the event ids of [`event_id`](crate::service::event_id), on the node named for its role.
//! `protocol/RUNTIME.md` states the same settings for implementers in other languages.
//!
//! Every node is created in a [`Namespace`]: a root directory of the running user's, never
//! a config file from the working directory.
//!
//! Set-up returns [`OpenError`] (it owns the service's name); operations on open ports
//! return [`PortError`] (`Copy`). Nothing here allocates after set-up except iceoryx2 itself (one small
//! reference count per sample sent, and a connection's set-up when a peer appears; the
//! roles connect to the peers present in [`connect`](ControllerPorts::connect)).
//!
//! [`Topic::qos`]: crate::service::Topic::qos

mod client;
mod controller;
mod error;
mod goals;
mod monitor;
mod namespace;
mod plant;
mod services;
mod wait;

pub use client::{CLIENT_NODE, ClientPorts};
pub use controller::ControllerPorts;
pub use error::{OpenError, PortError};
pub use goals::{GOALS_NODE, GoalRequestPort, GoalStatusPort};
pub use monitor::MonitorPorts;
pub use namespace::{LOCK_FILE, Namespace, NamespaceError, SECRET_FILE, default_root};
pub use plant::PlantPorts;
pub use services::node;

/// The iceoryx2 node name of a plant process (the simulator or a bridge).
pub const PLANT_NODE: &str = "rac-plant";
/// The iceoryx2 node name of the controller daemon.
pub const CONTROLLER_NODE: &str = "rac-controller";
/// The iceoryx2 node name of a monitor.
pub const MONITOR_NODE: &str = "rac-monitor";

/// What the wake-ups of a peer said, besides "a new sample".
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PeerEvents {
    /// The peer's notifier is gone: it exited (dropped) or died (found dead).
    pub peer_gone: bool,
}

impl PeerEvents {
    fn note(&mut self, id: usize) {
        use crate::service::event_id;
        if matches!(id, event_id::NOTIFIER_DROPPED | event_id::NOTIFIER_DEAD) {
            self.peer_gone = true;
        }
    }
}
