//! Shared by the plant's integration tests: the paper scenario, a fake controller's end
//! of the iceoryx2 services, small conversions.
#![allow(dead_code)] // each test binary uses a part

use controller::model::Chain;
use controller::scenario::{LoadedScenario, Scenario};
use controller::step::JointState as ModelState;
use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use nalgebra::SVector;
use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::plant_to_controller::{JointState, RobotDescription};
use protocol::service::{ServiceNames, Topic, event_id};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

pub const N: usize = 7;

/// An optimized build keeps up with real time (RK4 at 1 kHz); a debug build does not, so
/// wall-clock rates are checked only in optimized builds (CI runs `--release`). Everything
/// else is checked in plant time and holds in both.
pub const REAL_TIME: bool = !cfg!(debug_assertions);
pub const BAXTER: [&str; N] = [
    "right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2",
];

pub fn scenario_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/scenarios/paper.toml")
}

pub fn scenario() -> LoadedScenario {
    Scenario::load(&scenario_path()).unwrap()
}

pub fn prefix(test: &str) -> String {
    format!("rac/test/{}/{test}", std::process::id())
}

/// Opens or creates the publish-subscribe service of `topic` with the protocol's QoS.
pub fn pubsub<T: core::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> PubSubFactory<ipc::Service, T, ()> {
    protocol::ipc::publish_subscribe::<T>(node, names, topic).unwrap()
}

/// The controller's end of the services.
pub struct FakeController {
    _node: Node<ipc::Service>,
    states: Subscriber<ipc::Service, JointState, ()>,
    state_event: Listener<ipc::Service>,
    description: Subscriber<ipc::Service, RobotDescription, ()>,
    commands: Publisher<ipc::Service, TorqueCommand, ()>,
    command_event: Notifier<ipc::Service>,
    pub sequence: u64,
}

impl FakeController {
    pub fn new(test: &str) -> Self {
        set_log_level_from_env_or(LogLevel::Error);
        let names = ServiceNames::new(&prefix(test)).unwrap();
        let node = NodeBuilder::new()
            .name(&NodeName::new("rac-test-controller").unwrap())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .unwrap();
        let states = pubsub::<JointState>(&node, &names, Topic::JointState)
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .unwrap();
        let description = pubsub::<RobotDescription>(&node, &names, Topic::RobotDescription)
            .subscriber_builder()
            .create()
            .unwrap();
        let commands = pubsub::<TorqueCommand>(&node, &names, Topic::TorqueCommand)
            .publisher_builder()
            .create()
            .unwrap();
        let event = |topic: Topic| protocol::ipc::event(&node, &names, topic).unwrap();
        let state_event = event(Topic::JointState)
            .listener_builder()
            .create()
            .unwrap();
        let command_event = event(Topic::TorqueCommand)
            .notifier_builder()
            .default_event_id(EventId::new(event_id::NEW_SAMPLE))
            .create()
            .unwrap();
        Self {
            _node: node,
            states,
            state_event,
            description,
            commands,
            command_event,
            sequence: 0,
        }
    }

    /// The plant's description (from the history), waiting up to `timeout`.
    pub fn description(&self, timeout: Duration) -> RobotDescription {
        let start = Instant::now();
        loop {
            if let Some(d) = self.description.receive().unwrap() {
                return *d;
            }
            assert!(start.elapsed() < timeout, "no robot description");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The newest state, waiting up to `timeout` for one.
    pub fn next_state(&self, timeout: Duration) -> Option<JointState> {
        let start = Instant::now();
        loop {
            if let Some(s) = self.states.receive().unwrap() {
                return Some(*s);
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return None;
            }
            let _ = self
                .state_event
                .timed_wait(|_| {}, left.min(Duration::from_millis(20)));
        }
    }

    pub fn state(&self) -> JointState {
        self.next_state(Duration::from_secs(10))
            .expect("a joint state within 10 s")
    }

    pub fn send(&mut self, mode: Mode, tau: &[f64; N], state_sequence: u64, leave: bool) {
        self.sequence += 1;
        let mut c = TorqueCommand::zeroed();
        c.sequence = self.sequence;
        c.state_sequence = state_sequence;
        c.timestamp_ns = controller::rt::monotonic_ns();
        c.controller_instance = 0xc0ffee;
        c.joint_count = N as u32;
        c.tau[..N].copy_from_slice(tau);
        c.set_mode(mode);
        if leave {
            c.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
        }
        self.commands.send_copy(c).unwrap();
        self.command_event.notify().unwrap();
    }

    /// Answers the next `count` states with `command(state)`; returns them.
    pub fn drive(
        &mut self,
        count: usize,
        mut command: impl FnMut(&JointState) -> (Mode, [f64; N], bool),
    ) -> Vec<JointState> {
        let mut seen = Vec::with_capacity(count);
        while seen.len() < count {
            let s = self.state();
            let (mode, tau, leave) = command(&s);
            self.send(mode, &tau, s.sequence, leave);
            seen.push(s);
        }
        seen
    }

    /// Receives (without answering) until `pred` holds for a state, up to `timeout`.
    pub fn wait_for(&self, timeout: Duration, pred: impl Fn(&JointState) -> bool) -> JointState {
        let start = Instant::now();
        loop {
            if let Some(s) = self.next_state(Duration::from_millis(50))
                && pred(&s)
            {
                return s;
            }
            assert!(
                start.elapsed() < timeout,
                "no state with the expected flags within {timeout:?}"
            );
        }
    }
}

pub fn q_of(s: &JointState) -> [f64; N] {
    core::array::from_fn(|i| s.q[i])
}

pub fn model_state(s: &JointState) -> ModelState<N> {
    ModelState {
        q: SVector::from_fn(|i, _| s.q[i]),
        qd: SVector::from_fn(|i, _| s.qd[i]),
    }
}

/// Gravity compensation of the measured state on the controller's model.
pub fn gravity(s: &JointState) -> [f64; N] {
    static CHAIN: OnceLock<Chain<N>> = OnceLock::new();
    let chain = CHAIN.get_or_init(|| scenario().chain::<N>().unwrap());
    let g = chain
        .dynamics(&chain.kinematics(&model_state(s).q))
        .gravity_torques();
    core::array::from_fn(|i| g[i])
}
