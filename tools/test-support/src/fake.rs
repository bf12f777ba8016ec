//! Fakes driven by hand, sample by sample: a controller for the tests of plants
//! (`protocol::ipc::ControllerPorts`), and a plant for the tests of controllers
//! (`protocol::ipc::PlantPorts`), free to send what no honest plant would; and a watcher
//! of a plant's states (`protocol::ipc::MonitorPorts`).

use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::ipc::{ControllerPorts, MonitorPorts, Namespace, PlantPorts};
use protocol::plant_to_controller::{JointState, PlantKind, RobotDescription};
use protocol::service::ServiceNames;
use std::time::{Duration, Instant};

/// The controller's end of the services on [`prefix`](crate::prefix)`(test)`. Its commands
/// carry the session of the newest state it received: the plant's open session, else the
/// one it offers (so a command with `leave` claims it), unless [`session`](Self::session)
/// is set.
pub struct FakeController {
    ports: ControllerPorts,
    /// `sequence` of the last command sent.
    pub sequence: u64,
    /// The `controller_instance` its commands carry.
    pub instance: u64,
    /// A session token to send instead of the plant's (a stray or stale controller).
    pub session: Option<u64>,
    /// The session of the newest state received.
    seen: u64,
}

impl FakeController {
    /// Opens the controller's ports for `test`.
    ///
    /// # Panics
    /// If they cannot be opened.
    #[must_use]
    pub fn new(test: &str) -> Self {
        let names = ServiceNames::new(&crate::prefix(test)).expect("a valid prefix");
        Self {
            ports: ControllerPorts::open(&names, &Namespace::open(None).expect("the namespace"))
                .expect("the controller's ports"),
            sequence: 0,
            instance: 0xc0ffee,
            session: None,
            seen: 0,
        }
    }

    /// The plant's description (from the history), waiting up to `timeout`.
    ///
    /// # Panics
    /// If none comes.
    pub fn description(&self, timeout: Duration) -> RobotDescription {
        let start = Instant::now();
        loop {
            if let Some(d) = self.ports.description().expect("receive the description") {
                return d;
            }
            assert!(start.elapsed() < timeout, "no robot description");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The newest state, waiting up to `timeout` for one.
    pub fn next_state(&mut self, timeout: Duration) -> Option<JointState> {
        let start = Instant::now();
        loop {
            if let Some(s) = self.ports.newest_state().expect("receive a state") {
                self.seen = if s.session != 0 {
                    s.session
                } else {
                    s.session_offer
                };
                return Some(s);
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return None;
            }
            let _ = self
                .ports
                .wait_state_events(left.min(Duration::from_millis(20)));
        }
    }

    /// The newest state, waiting up to 10 s.
    ///
    /// # Panics
    /// If none comes.
    pub fn state(&mut self) -> JointState {
        self.next_state(Duration::from_secs(10))
            .expect("a joint state within 10 s")
    }

    /// Sends a command with the next sequence, answering `state_sequence`.
    ///
    /// # Panics
    /// If it cannot be sent.
    pub fn send(&mut self, mode: Mode, tau: &[f64], state_sequence: u64, leave: bool) {
        self.sequence += 1;
        let mut c = TorqueCommand::zeroed();
        c.sequence = self.sequence;
        c.state_sequence = state_sequence;
        c.timestamp_ns = rt::monotonic_ns();
        c.controller_instance = self.instance;
        c.session = self.session.unwrap_or(self.seen);
        c.joint_count = tau.len() as u32;
        c.tau[..tau.len()].copy_from_slice(tau);
        c.set_mode(mode);
        if leave {
            c.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
        }
        self.ports.send_command(&c).expect("send a command");
    }

    /// Receives (without answering) until `pred` holds for a state, up to `timeout`.
    ///
    /// # Panics
    /// If none does.
    pub fn wait_for(
        &mut self,
        timeout: Duration,
        pred: impl Fn(&JointState) -> bool,
    ) -> JointState {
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

/// The plant's end of the services on [`prefix`](crate::prefix)`(test)`: publishes a
/// description, then whatever states the test makes.
pub struct FakePlant {
    ports: PlantPorts,
    /// The next state sent: [`send`](Self::send) fills `sequence`, `timestamp_ns` and
    /// `plant_instance` first unless the test's edit overrides them.
    pub state: JointState,
    /// Whether [`send`](Self::send) first updates every port's connections (the default),
    /// or leaves the command subscriber to connect to a new controller when it next
    /// receives, as iceoryx2 does by itself.
    pub connect_on_send: bool,
}

impl FakePlant {
    /// Opens the plant's ports for `test` and publishes `description`.
    ///
    /// # Panics
    /// If they cannot be opened.
    #[must_use]
    pub fn new(test: &str, description: &RobotDescription) -> Self {
        let names = ServiceNames::new(&crate::prefix(test)).expect("a valid prefix");
        let ports = PlantPorts::open(&names, &Namespace::open(None).expect("the namespace"))
            .expect("the plant's ports");
        ports
            .publish_description(description)
            .expect("publish the description");
        let mut state = JointState::zeroed();
        state.joint_count = description.joint_count;
        state.plant_instance = description.instance_id;
        state.session_offer = 0x5e55_1010;
        Self {
            ports,
            state,
            connect_on_send: true,
        }
    }

    /// Sends [`state`](Self::state) with the next sequence and a fresh timestamp, after
    /// `edit` (which may override both).
    ///
    /// # Panics
    /// If it cannot be sent.
    pub fn send(&mut self, edit: impl FnOnce(&mut JointState)) {
        self.state.sequence += 1;
        self.state.timestamp_ns = rt::monotonic_ns();
        edit(&mut self.state);
        if self.connect_on_send {
            self.ports.connect().expect("connect");
        }
        self.ports.send_state(&self.state).expect("send a state");
    }

    /// The commands received since the last call.
    ///
    /// # Panics
    /// If receiving fails.
    pub fn commands(&self) -> Vec<TorqueCommand> {
        self.commands_with_publishers()
            .into_iter()
            .map(|(c, _)| c)
            .collect()
    }

    /// The commands received since the last call, each with its publisher's id.
    ///
    /// # Panics
    /// If receiving fails.
    pub fn commands_with_publishers(&self) -> Vec<(TorqueCommand, u128)> {
        let mut all = Vec::new();
        self.ports
            .receive_commands(|c, publisher| all.push((*c, publisher)))
            .expect("receive commands");
        all
    }

    /// Plays an honest plant for one exchange: a claim (a `Torque` command carrying the
    /// offered token) opens the session in the next state, which names the claim's
    /// publisher as the holder. The commands received.
    pub fn follow_claims(&mut self) -> Vec<TorqueCommand> {
        let commands = self.commands_with_publishers();
        for (c, publisher) in &commands {
            if self.state.session == 0
                && c.session == self.state.session_offer
                && c.requests_leave_safe_state()
            {
                self.state.session = c.session;
                self.state.session_offer = 0;
                self.state.set_session_holder(*publisher);
                self.state.status = protocol::plant_to_controller::StatusFlags::EMPTY;
            }
            self.state.last_command_sequence = c.sequence;
        }
        commands.into_iter().map(|(c, _)| c).collect()
    }
}

/// The honest description of the paper's arm (`configs/scenarios/paper.toml`) for a fake
/// plant: its joints and limits, a simulator at 1 kHz publishing at 200 Hz.
///
/// # Panics
/// If the paper scenario does not load.
#[must_use]
pub fn paper_description() -> RobotDescription {
    let s = scenario::Scenario::load(&crate::paper()).expect("the paper scenario");
    let mut d = RobotDescription::new();
    let names: Vec<&str> = s.chain.joint_names.iter().map(String::as_str).collect();
    d.set_joint_names(&names).expect("the paper's joint names");
    d.plant_kind = PlantKind::Simulator.into();
    d.instance_id = 0xfa4e;
    (d.physics_rate_hz, d.sensor_rate_hz) = (1000.0, 200.0);
    for (i, j) in s.chain.joints.iter().enumerate() {
        (d.position_min[i], d.position_max[i]) = (j.limits.lower, j.limits.upper);
        let none_is_inf = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
        d.velocity_max[i] = none_is_inf(j.limits.velocity);
        d.effort_max[i] = none_is_inf(j.limits.effort);
    }
    d
}

/// Watches a plant's joint states like any other observer (the monitor's ports).
pub struct StateWatch {
    ports: MonitorPorts,
}

impl StateWatch {
    /// Attaches to the plant on prefix `p`, waiting up to 10 s for its services.
    ///
    /// # Panics
    /// If they do not appear in time.
    #[must_use]
    pub fn new(p: &str) -> Self {
        let namespace = Namespace::open(None).expect("the user's iceoryx2 namespace");
        let names = ServiceNames::new(p).expect("a valid test prefix");
        let mut ports = MonitorPorts::new(&names, &namespace).expect("the monitor's ports");
        let end = Instant::now() + Duration::from_secs(10);
        while let Err(e) = ports.watch_states() {
            assert!(Instant::now() < end, "plant services never appeared: {e}");
            std::thread::sleep(Duration::from_millis(20));
        }
        Self { ports }
    }

    /// Waits up to `timeout` for a state satisfying `pred`.
    ///
    /// # Panics
    /// If the subscriber fails.
    pub fn until(
        &self,
        timeout: Duration,
        pred: impl Fn(&JointState) -> bool,
    ) -> Option<JointState> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            while let Some(s) = self.ports.state().expect("the joint_state subscriber") {
                if pred(&s) {
                    return Some(s);
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }
}
