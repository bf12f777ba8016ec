//! The protocol side of a plant process, shared by every [`Driver`]: the iceoryx2 node and
//! its services under the prefix, the [`RobotDescription`] handshake, joint states out and
//! torque commands in, the [`Supervisor`] (safe-state rules, watchdog) and the loops.
//! `protocol/RUNTIME.md` is the contract; this module is its plant side.
//!
//! # Loops
//! - **Real time** ([`Timing::RealTime`], stepped drivers): one iteration per physics step
//!   h = 1/`physics_rate_hz`, sleeping to absolute deadlines (`sleep_until_ns`):
//!   wait → if a sensor sample is due (every sensor period of plant time), read it and
//!   publish it (+ notify, + `update_connections` of the description) → take the newest
//!   command, if any → watchdog → step the driver by h under the newest torque (zero-order
//!   hold) or the safe behaviour. A wake-up later than a whole step (a host stall) counts the
//!   deadlines passed as overruns and first runs their iterations at once under the torque
//!   held over them, publishing the samples due (at most [`MAX_CATCH_UP_STEPS`]; beyond,
//!   they are skipped and plant time lags wall time): the simulated arm, like a real one,
//!   does not pause. These catch-up iterations neither read commands nor tick the
//!   watchdog, so the watchdog, counting iterations, does not mistake a stall of this
//!   process for a lost controller.
//! - **Lockstep** ([`Timing::Lockstep`], stepped drivers): publish state k (`sequence` k+1,
//!   `plant_time_ns` k·T) → wait (woken by the `torque_command` event) for the fresh command
//!   whose `state_sequence` answers it → apply it (or the safe behaviour) for exactly one
//!   control period T → k+1. Every fresh command that answers the current state advances
//!   exactly one period, whatever the phase (in the safe state under the safe behaviour);
//!   commands that do not answer it change the phase only. While no answer comes, state k is
//!   re-sent unchanged (same `sequence`, fresh `timestamp_ns`, current flags) every
//!   [`LOCKSTEP_RESEND`], so a controller that subscribes late still gets it; after the
//!   wall-clock timeout the plant enters its safe state (`COMMAND_TIMEOUT`) and goes on
//!   re-sending and waiting, without advancing: simulated time stands still until a
//!   controller answers (a controller that starts late therefore sees the scenario's
//!   initial state, and the run stays deterministic).
//! - **Robot-clocked** (hardware bridges, [`Clocking::Robot`]): wait for the robot's sample →
//!   publish it → wait up to half a sensor period for the command that answers it → write
//!   it → watchdog. A faulty sample, or none for ten sensor periods, puts the driver in its
//!   safe mode and publishes the last good reading as a new state flagged with the fault,
//!   so the controller stops at once. Not used by the simulator.
//!
//! # Ending
//! On SIGINT/SIGTERM (the `stop` flag) or after `duration` of plant time: real time stops
//! once the state at plant time `duration` is published; lockstep publishes states
//! k = 0..=K, K = round(`duration`/T) (the `tools::closed_loop` tick count is K+1), applies
//! the answer to state K and stops without publishing state K+1. The driver is left in its
//! safe mode. If a lockstep step fails in the driver (the simulation diverged), the state
//! published next has the same plant time and `NON_FINITE_STATE`.
//!
//! # Inside the loops
//! No logging except on transitions (safe state entered or left, faults), no blocking beyond
//! the designed waits, and no allocation by the plant's own code. iceoryx2 0.10 itself
//! allocates one small reference-counted block per loaned sample
//! (`Rc<ChunkMutInnerSharedState>`, 48 bytes, freed when sent), i.e. per state sent, and
//! sets up connections (with allocations) when a peer's ports appear; `tests/no_alloc.rs`
//! checks that these are the only ones. Dead nodes are cleaned up at start (as iceoryx2 does
//! on node creation), not in the loop (`try_cleanup_dead_nodes` allocates and takes ~85 µs);
//! a dead controller's node is cleaned up by the next controller's node creation.

use crate::driver::{Clocking, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode};
use crate::record::Recorder;
use crate::supervisor::{Outcome, Phase, Supervisor};
use controller::rt::{monotonic_ns, sleep_until_ns};
use core::fmt::Debug;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use protocol::MAX_JOINTS;
use protocol::controller_to_plant::TorqueCommand;
use protocol::ipc::{event, publish_subscribe};
use protocol::plant_to_controller::{
    DescriptionError, FaultFlags, JointNameError, JointState, PlantKind, RobotDescription,
    StatusFlags,
};
use protocol::service::{ServiceNames, Topic, event_id};

/// How often lockstep re-sends an unanswered state.
pub const LOCKSTEP_RESEND: Duration = Duration::from_millis(100);

/// Real time: the most physics steps taken at once after a late wake-up. A longer stall
/// is skipped, not simulated (0.1 s at 1 kHz, about half a millisecond of work).
pub const MAX_CATCH_UP_STEPS: u64 = 100;

/// The iceoryx2 node name of a plant.
pub const NODE_NAME: &str = "rac-plant";

/// How the plant's time advances.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Timing {
    /// Physics in real time at the driver's physics rate (or the robot's own clock).
    RealTime,
    /// One control period per answering command.
    Lockstep {
        /// Wall-clock wait for the answer to a state before the safe state is entered.
        timeout: Duration,
    },
}

/// The protocol side's settings.
#[derive(Clone, Debug)]
pub struct NodeConfig {
    /// Service names (the prefix).
    pub names: ServiceNames,
    /// Real time or lockstep.
    pub timing: Timing,
    /// What the safe state does.
    pub safe_mode: SafeMode,
    /// Watchdog: control periods without a fresh command before the safe state, counted in
    /// plant loop iterations (≥ 1).
    pub command_timeout_periods: u32,
    /// The controller's control period T [s] (the scenario's); lockstep steps by exactly it.
    pub control_period: f64,
    /// Rate at which states are published [Hz] (stepped drivers; robot-clocked ones publish
    /// at the robot's rate).
    pub sensor_rate_hz: f64,
    /// Stop once this much plant time has passed [s]; `None` runs until a signal.
    pub duration: Option<f64>,
    /// Rows to preallocate for the record; 0 records nothing.
    pub record_rows: usize,
    /// Instance id (nonzero, new every start).
    pub instance_id: u64,
}

/// Why the loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// SIGINT or SIGTERM.
    Signal,
    /// `duration` of plant time reached.
    Duration,
}

/// Percentiles of the real-time loop's wake-up lateness [ns].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Lateness {
    /// Wake-ups recorded.
    pub count: u64,
    /// Median.
    pub p50_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// 99.9th percentile.
    pub p999_ns: u64,
    /// Largest.
    pub max_ns: u64,
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct RunReport<const N: usize> {
    /// Why it ended.
    pub stop: StopReason,
    /// States published (re-sends not counted).
    pub states_published: u64,
    /// Lockstep re-sends of an unanswered state.
    pub resends: u64,
    /// Commands received.
    pub commands_received: u64,
    /// Times the safe state was entered.
    pub safe_entries: u64,
    /// Driver steps taken (physics steps in real time, control periods in lockstep).
    pub steps: u64,
    /// Real time: physics deadlines a late wake-up passed (their steps are caught up).
    pub overruns: u64,
    /// Real time: physics steps skipped because a stall outlasted [`MAX_CATCH_UP_STEPS`]
    /// (plant time then falls behind wall-clock time by that much).
    pub skipped_steps: u64,
    /// Real time: wake-up lateness of the loop.
    pub lateness: Lateness,
    /// Wall-clock time of the loop [s].
    pub wall_time: f64,
    /// Plant time at the end [ns].
    pub plant_time_ns: u64,
    /// Status and faults of the last state published.
    pub last_status: (StatusFlags, FaultFlags),
    /// The record, if one was asked for.
    pub recorder: Option<Recorder<N>>,
}

/// A failure of the protocol side (exit status 1), or a driver that cannot be described.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {what}: {reason}")]
    Ipc {
        /// What was being done.
        what: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// The driver's description does not fit the protocol.
    #[error("robot description: {0}")]
    Description(String),
}

impl From<JointNameError> for NodeError {
    fn from(e: JointNameError) -> Self {
        Self::Description(e.to_string())
    }
}

impl From<DescriptionError> for NodeError {
    fn from(e: DescriptionError) -> Self {
        Self::Description(e.to_string())
    }
}

fn ipc<E: Debug>(what: impl core::fmt::Display) -> impl FnOnce(E) -> NodeError {
    move |e| NodeError::Ipc {
        what: what.to_string(),
        reason: format!("{e:?}"),
    }
}

/// The [`RobotDescription`] of a driver: names and their hash, limits (0 = none becomes
/// `+inf`), rates, kind, instance id. Checked with [`RobotDescription::validate`].
///
/// # Errors
/// [`NodeError::Description`] if the names or limits do not fit the wire type.
pub fn describe<const N: usize>(
    info: &DriverInfo<N>,
    sensor_rate_hz: f64,
    instance_id: u64,
) -> Result<RobotDescription, NodeError> {
    if N > MAX_JOINTS || info.joint_names.len() != N {
        return Err(NodeError::Description(format!(
            "{} joint names for {N} joints (at most {MAX_JOINTS})",
            info.joint_names.len()
        )));
    }
    let mut d = RobotDescription::new();
    let names: [&str; N] = core::array::from_fn(|i| info.joint_names[i].as_str());
    d.set_joint_names(&names)?;
    d.plant_kind = match info.kind {
        DriverKind::Simulator => PlantKind::Simulator,
        DriverKind::HardwareBridge => PlantKind::HardwareBridge,
    }
    .into();
    d.instance_id = instance_id;
    (d.physics_rate_hz, d.sensor_rate_hz) = match info.clocking {
        Clocking::Stepped { physics_rate_hz } => (physics_rate_hz, sensor_rate_hz),
        Clocking::Robot {
            sensor_rate_hz,
            driver_rate_hz,
        } => (driver_rate_hz, sensor_rate_hz),
    };
    let none_is_inf = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
    for (j, l) in info.limits.iter().enumerate() {
        d.position_min[j] = l.lower;
        d.position_max[j] = l.upper;
        d.velocity_max[j] = none_is_inf(l.velocity);
        d.effort_max[j] = none_is_inf(l.effort);
    }
    d.validate()?;
    Ok(d)
}

/// The protocol's fault bit for a driver fault.
#[must_use]
pub fn fault_flags(fault: &DriverFault) -> FaultFlags {
    match fault {
        DriverFault::Simulation(_) => FaultFlags::NON_FINITE_STATE,
        DriverFault::JointLimit { .. } => FaultFlags::JOINT_LIMIT,
        DriverFault::VelocityLimit { .. } => FaultFlags::VELOCITY_LIMIT,
        DriverFault::NoSample | DriverFault::Hardware { .. } | DriverFault::Unsupported => {
            FaultFlags::DRIVER_ERROR
        }
    }
}

/// The plant's iceoryx2 ports (all on the loop's thread: `ipc::Service` ports are not `Send`).
struct Ports {
    /// Owns the ports' node; kept for the life of the process.
    _node: Node<ipc::Service>,
    state: Publisher<ipc::Service, JointState, ()>,
    state_event: Notifier<ipc::Service>,
    description: Publisher<ipc::Service, RobotDescription, ()>,
    commands: Subscriber<ipc::Service, TorqueCommand, ()>,
    command_event: Listener<ipc::Service>,
}

impl From<protocol::ipc::OpenError> for NodeError {
    fn from(e: protocol::ipc::OpenError) -> Self {
        NodeError::Ipc {
            what: format!("open or create {}", e.service),
            reason: e.detail,
        }
    }
}

impl Ports {
    fn update_connections(&self) -> Result<(), NodeError> {
        self.state
            .update_connections()
            .map_err(ipc("joint_state connections"))?;
        self.state_event
            .update_connections()
            .map_err(ipc("joint_state event connections"))?;
        self.description
            .update_connections()
            .map_err(ipc("robot_description connections"))?;
        self.commands
            .update_connections()
            .map_err(ipc("torque_command connections"))
    }

    fn open(names: &ServiceNames) -> Result<Self, NodeError> {
        let node = NodeBuilder::new()
            .name(&NodeName::new(NODE_NAME).map_err(ipc("node name"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(ipc("create node"))?;
        // Creating the node already cleans up dead nodes; once more, to be sure the
        // publishers of a killed plant (max_publishers 1) are gone before ours are created.
        let cleanup = node.try_cleanup_dead_nodes();
        tracing::debug!(
            cleanups = cleanup.cleanups,
            failed = cleanup.failed_cleanups,
            "dead nodes cleaned up"
        );
        let state = publish_subscribe::<JointState>(&node, names, Topic::JointState)?
            .publisher_builder()
            .create()
            .map_err(ipc(
                "joint_state publisher (is another plant running on this prefix?)",
            ))?;
        let state_event = event(&node, names, Topic::JointState)?
            .notifier_builder()
            .default_event_id(EventId::new(event_id::NEW_SAMPLE))
            .create()
            .map_err(ipc("joint_state notifier"))?;
        let description =
            publish_subscribe::<RobotDescription>(&node, names, Topic::RobotDescription)?
                .publisher_builder()
                .create()
                .map_err(ipc("robot_description publisher"))?;
        let commands = publish_subscribe::<TorqueCommand>(&node, names, Topic::TorqueCommand)?
            .subscriber_builder()
            .buffer_size(Topic::TorqueCommand.qos().subscriber_max_buffer_size)
            .create()
            .map_err(ipc("torque_command subscriber"))?;
        let command_event = event(&node, names, Topic::TorqueCommand)?
            .listener_builder()
            .create()
            .map_err(ipc("torque_command listener"))?;
        Ok(Self {
            _node: node,
            state,
            state_event,
            description,
            commands,
            command_event,
        })
    }
}

/// Runs the plant: [`PlantNode::open`], then [`PlantNode::run`].
///
/// # Errors
/// [`NodeError`] if the services cannot be opened or an iceoryx2 call fails in the loop.
pub fn run<const N: usize, D: Driver<N>>(
    driver: &mut D,
    config: &NodeConfig,
    stop: &AtomicBool,
) -> Result<RunReport<N>, NodeError> {
    PlantNode::open(driver, config)?.run(stop)
}

impl<'a, const N: usize, D: Driver<N>> PlantNode<'a, N, D> {
    /// Set-up (allocates; call before real-time settings such as `mlockall` if memory
    /// should be locked with everything in it): checks the driver's description, opens the
    /// services, publishes the description, puts the driver in its safe mode.
    ///
    /// # Errors
    /// [`NodeError`] if the driver does not fit the protocol or the services cannot be
    /// opened.
    pub fn open(driver: &'a mut D, config: &'a NodeConfig) -> Result<Self, NodeError> {
        let description = describe(driver.info(), config.sensor_rate_hz, config.instance_id)?;
        if !driver.info().safe_modes.contains(&config.safe_mode) {
            return Err(NodeError::Description(format!(
                "the driver has no safe mode {:?}",
                config.safe_mode
            )));
        }
        if matches!(config.timing, Timing::Lockstep { .. })
            && !matches!(driver.info().clocking, Clocking::Stepped { .. })
        {
            return Err(NodeError::Description(
                "lockstep needs a driver that the plant steps (a simulator)".into(),
            ));
        }
        let ports = Ports::open(&config.names)?;
        ports
            .description
            .send_copy(description)
            .map_err(ipc("send robot_description"))?;
        // Connect to the peers that exist already here, in the set-up (it allocates).
        ports.update_connections()?;

        let loop_rate_hz = match (driver.info().clocking, config.timing) {
            (Clocking::Stepped { physics_rate_hz }, Timing::RealTime) => physics_rate_hz,
            (Clocking::Robot { sensor_rate_hz, .. }, _) => sensor_rate_hz,
            (_, Timing::Lockstep { .. }) => 1.0 / config.control_period,
        };
        let timeout_iterations = libm::ceil(
            f64::from(config.command_timeout_periods) * config.control_period * loop_rate_hz - 1e-9,
        )
        .max(1.0) as u32;
        let mut status_base = StatusFlags::EMPTY;
        status_base.set(
            StatusFlags::SIMULATED,
            driver.info().kind == DriverKind::Simulator,
        );
        status_base.set(
            StatusFlags::LOCKSTEP,
            matches!(config.timing, Timing::Lockstep { .. }),
        );
        let mut node = Self {
            supervisor: Supervisor::new(config.safe_mode, timeout_iterations),
            driver,
            driver_phase: Phase::Torque,
            ports,
            config,
            status_base,
            sequence: 0,
            last_state: JointState::zeroed(),
            lateness: hdrhistogram::Histogram::new_with_bounds(1, 60_000_000_000, 3)
                .map_err(|e| NodeError::Description(format!("histogram: {e}")))?,
            report: RunReport {
                stop: StopReason::Signal,
                states_published: 0,
                resends: 0,
                commands_received: 0,
                safe_entries: 0,
                steps: 0,
                overruns: 0,
                skipped_steps: 0,
                lateness: Lateness::default(),
                wall_time: 0.0,
                plant_time_ns: 0,
                last_status: (StatusFlags::EMPTY, FaultFlags::EMPTY),
                recorder: (config.record_rows > 0)
                    .then(|| Recorder::with_capacity(config.record_rows)),
            },
        };
        // Start in the safe state: the driver's safe mode, `SAFE_STATE` without a fault.
        node.sync_driver(false);
        tracing::info!(
            prefix = config.names.prefix(),
            instance = format_args!("{:#x}", config.instance_id),
            timing = ?config.timing,
            safe_mode = ?config.safe_mode,
            sensor_rate_hz = config.sensor_rate_hz,
            loop_rate_hz,
            watchdog_iterations = timeout_iterations,
            "plant started, in its safe state until a controller asks to leave it"
        );
        Ok(node)
    }

    /// The loop of `config.timing` until `stop` is set or `config.duration` of plant time
    /// has passed; allocation-free. The driver is left in its safe mode.
    ///
    /// # Errors
    /// [`NodeError`] if an iceoryx2 call fails in the loop.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<RunReport<N>, NodeError> {
        let start = monotonic_ns();
        let result = match (self.driver.info().clocking, self.config.timing) {
            (Clocking::Stepped { physics_rate_hz }, Timing::RealTime) => {
                self.real_time(physics_rate_hz, stop)
            }
            (Clocking::Stepped { .. }, Timing::Lockstep { timeout }) => {
                self.lockstep(timeout, stop)
            }
            (Clocking::Robot { sensor_rate_hz, .. }, _) => self.robot_clocked(sensor_rate_hz, stop),
        };
        // Whatever happened, leave the robot in its safe mode.
        if self.driver_phase == Phase::Torque {
            let _ = self.driver.enter_safe_mode(self.config.safe_mode);
        }
        let stop_reason = result?;
        let mut report = RunReport {
            recorder: self.report.recorder.take(),
            ..self.report.clone()
        };
        let (lateness, last_state) = (&self.lateness, &self.last_state);
        report.stop = stop_reason;
        report.wall_time = (monotonic_ns() - start) as f64 * 1e-9;
        report.plant_time_ns = last_state.plant_time_ns;
        report.last_status = (last_state.status, last_state.faults);
        if !lateness.is_empty() {
            report.lateness = Lateness {
                count: lateness.len(),
                p50_ns: lateness.value_at_quantile(0.5),
                p99_ns: lateness.value_at_quantile(0.99),
                p999_ns: lateness.value_at_quantile(0.999),
                max_ns: lateness.max(),
            };
        }
        Ok(report)
    }
}

/// The plant process's protocol side over one driver: [`open`](Self::open), then
/// [`run`](Self::run).
pub struct PlantNode<'a, const N: usize, D: Driver<N>> {
    driver: &'a mut D,
    supervisor: Supervisor<N>,
    /// What the driver was last told to do.
    driver_phase: Phase,
    ports: Ports,
    config: &'a NodeConfig,
    status_base: StatusFlags,
    /// `sequence` of the last state published.
    sequence: u64,
    last_state: JointState,
    lateness: hdrhistogram::Histogram<u64>,
    report: RunReport<N>,
}

impl<const N: usize, D: Driver<N>> PlantNode<'_, N, D> {
    /// Publishes a new state from `reading` (the next sequence) and records its true state
    /// at time `t` [s].
    fn publish(&mut self, reading: &Reading<N>, t: f64) -> Result<(), NodeError> {
        self.sequence += 1;
        let mut s = JointState::zeroed();
        s.sequence = self.sequence;
        s.plant_time_ns = reading.time_ns;
        s.plant_instance = self.config.instance_id;
        s.joint_count = N as u32;
        s.q[..N].copy_from_slice(reading.measured.q.as_slice());
        s.qd[..N].copy_from_slice(reading.measured.qd.as_slice());
        s.status = self.status_base;
        if let Some(tau) = &reading.tau_measured {
            s.tau_measured[..N].copy_from_slice(tau.as_slice());
            s.status.insert(StatusFlags::TORQUE_MEASURED);
        }
        self.last_state = s;
        if let Some(r) = &mut self.report.recorder {
            r.state(t, &reading.actual.q, &reading.actual.qd);
        }
        self.report.states_published += 1;
        self.send()
    }

    /// Sends `last_state` with the current flags and a fresh timestamp, and notifies.
    fn send(&mut self) -> Result<(), NodeError> {
        let s = &mut self.last_state;
        s.status = (s.status.difference(PHASE_BITS)) | self.supervisor.status();
        s.faults = self.supervisor.faults();
        s.last_command_sequence = self.supervisor.applied_sequence();
        s.timestamp_ns = monotonic_ns();
        let sample = self
            .ports
            .state
            .loan_uninit()
            .map_err(ipc("loan joint_state"))?;
        sample
            .write_payload(*s)
            .send()
            .map_err(ipc("send joint_state"))?;
        self.ports
            .state_event
            .notify()
            .map_err(ipc("notify joint_state"))?;
        // Late subscribers of the description get it from the history.
        self.ports
            .description
            .update_connections()
            .map_err(ipc("robot_description connections"))?;
        Ok(())
    }

    /// The newest command received since the last call, if any.
    fn receive(&mut self) -> Result<Option<TorqueCommand>, NodeError> {
        let mut newest = None;
        while let Some(sample) = self
            .ports
            .commands
            .receive()
            .map_err(ipc("receive torque_command"))?
        {
            newest = Some(*sample);
            self.report.commands_received += 1;
        }
        Ok(newest)
    }

    /// Consumes pending wake-ups of the command event (they carry no data).
    fn drain_events(&self) {
        let _ = self.ports.command_event.try_wait(|_| {});
    }

    /// Waits up to `timeout` for a command wake-up.
    fn wait_event(&self, timeout: Duration) -> Result<(), NodeError> {
        match self.ports.command_event.timed_wait(|_| {}, timeout) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(ipc("wait for torque_command event")(e)),
        }
    }

    fn on_command(&mut self, command: &TorqueCommand) -> Outcome {
        let outcome = self.supervisor.on_command(command);
        self.after(outcome, Some(command));
        outcome
    }

    fn on_iteration(&mut self) {
        let outcome = self.supervisor.on_iteration();
        self.after(outcome, None);
    }

    /// Logs a transition and tells the driver.
    fn after(&mut self, outcome: Outcome, command: Option<&TorqueCommand>) {
        if outcome.entered_safe {
            self.report.safe_entries += 1;
            tracing::warn!(
                faults = ?outcome.new_faults,
                command_sequence = command.map(|c| c.sequence),
                behaviour = ?self.supervisor.safe_mode(),
                "entered the safe state"
            );
        } else if !outcome.new_faults.is_empty() {
            tracing::warn!(
                faults = ?outcome.new_faults,
                command_sequence = command.map(|c| c.sequence),
                "fault while in the safe state"
            );
        }
        if outcome.left_safe {
            tracing::info!(
                command_sequence = command.map(|c| c.sequence),
                "left the safe state on the controller's request"
            );
        }
        self.sync_driver(outcome.accepted);
    }

    /// Brings the driver to the supervisor's phase, and writes an accepted torque.
    fn sync_driver(&mut self, accepted: bool) {
        let want = self.supervisor.phase();
        if want != self.driver_phase {
            let result = match want {
                // A driver already holding on request holds on as the safe behaviour.
                Phase::Safe
                    if self.driver_phase == Phase::Hold
                        && self.supervisor.safe_mode() == SafeMode::Hold =>
                {
                    Ok(())
                }
                Phase::Safe => self.driver.enter_safe_mode(self.supervisor.safe_mode()),
                Phase::Hold => self.driver.enter_safe_mode(SafeMode::Hold),
                Phase::Torque => self.driver.leave_safe_mode(),
            };
            self.driver_phase = want;
            if let Err(fault) = result {
                self.driver_fault(fault);
                return;
            }
        }
        if want == Phase::Torque
            && accepted
            && let Err(fault) = self.driver.write(self.supervisor.tau())
        {
            self.driver_fault(fault);
        }
    }

    /// A fault of the robot side: latch it, and put the driver in its safe mode (once).
    fn driver_fault(&mut self, fault: DriverFault) {
        let outcome = self.supervisor.fault(fault_flags(&fault));
        if outcome.entered_safe || !outcome.new_faults.is_empty() {
            tracing::error!(%fault, "driver fault");
        }
        if outcome.entered_safe {
            self.report.safe_entries += 1;
        }
        if self.driver_phase != Phase::Safe {
            self.driver_phase = Phase::Safe;
            if let Err(again) = self.driver.enter_safe_mode(self.supervisor.safe_mode()) {
                tracing::error!(fault = %again, "the driver cannot enter its safe mode");
            }
        }
    }

    fn step(&mut self, duration: f64) {
        match self.driver.step(duration) {
            Ok(()) => self.report.steps += 1,
            Err(fault) => self.driver_fault(fault),
        }
        if let Some(r) = &mut self.report.recorder
            && let Some(tau) = self.driver.applied_torque()
        {
            r.torque(&tau);
        }
    }

    /// The real-time loop of a stepped driver.
    fn real_time(
        &mut self,
        physics_rate_hz: f64,
        stop: &AtomicBool,
    ) -> Result<StopReason, NodeError> {
        let h = 1.0 / physics_rate_hz;
        let h_ns = (libm::round(h * 1e9) as u64).max(1);
        let sensor_ns = (libm::round(1e9 / self.config.sensor_rate_hz) as u64).max(1);
        let end_ns = self.config.duration.map(|d| libm::round(d * 1e9) as u64);
        // Loop time: iterations × h. It is the plant time as long as every step succeeds,
        // and keeps the sensor schedule going (with the frozen state) when one fails.
        let mut loop_ns = 0u64;
        let mut next_sensor_ns = 0u64;
        let mut deadline = monotonic_ns();
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(StopReason::Signal);
            }
            sleep_until_ns(deadline);
            let late = monotonic_ns().saturating_sub(deadline);
            self.lateness.saturating_record(late);
            // The arm does not stop while this process is late: the iterations of the
            // deadlines passed are run now, stepping under the torque held over them (zero-
            // order hold) and publishing the samples due (each on its sensor instant), but
            // neither reading commands nor ticking the watchdog; plant time keeps wall time.
            let missed = late / h_ns;
            deadline += (missed + 1) * h_ns;
            self.report.overruns += missed;
            let catch_up = missed.min(MAX_CATCH_UP_STEPS);
            self.report.skipped_steps += missed - catch_up;
            for i in 0..=catch_up {
                if loop_ns >= next_sensor_ns {
                    let reading = self.driver.read();
                    self.publish(&reading, reading.time_ns as f64 * 1e-9)?;
                    next_sensor_ns += sensor_ns;
                }
                if end_ns.is_some_and(|end| loop_ns >= end) {
                    return Ok(StopReason::Duration);
                }
                if i == catch_up {
                    self.drain_events();
                    if let Some(command) = self.receive()? {
                        self.on_command(&command);
                    }
                    self.on_iteration();
                }
                self.step(h);
                loop_ns += h_ns;
            }
        }
    }

    /// The lockstep loop of a stepped driver.
    fn lockstep(&mut self, timeout: Duration, stop: &AtomicBool) -> Result<StopReason, NodeError> {
        let period = self.config.control_period;
        let last_tick = self.config.duration.map(|d| libm::round(d / period) as u64);
        let timeout_ns = timeout.as_nanos() as u64;
        let resend_ns = LOCKSTEP_RESEND.as_nanos() as u64;
        let mut k = 0u64;
        let reading = self.driver.read();
        self.publish(&reading, 0.0)?;
        let mut published_at = monotonic_ns();
        let mut sent_at = published_at;
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(StopReason::Signal);
            }
            self.drain_events();
            if let Some(command) = self.receive()? {
                let before = (self.supervisor.status(), self.supervisor.faults());
                let outcome = self.on_command(&command);
                if outcome.fresh && command.state_sequence == self.sequence {
                    self.step(period);
                    k += 1;
                    if last_tick.is_some_and(|last| k > last) {
                        return Ok(StopReason::Duration);
                    }
                    let reading = self.driver.read();
                    self.publish(&reading, k as f64 * period)?;
                    published_at = monotonic_ns();
                    sent_at = published_at;
                } else if before != (self.supervisor.status(), self.supervisor.faults()) {
                    self.resend()?;
                    sent_at = monotonic_ns();
                }
                continue;
            }
            let now = monotonic_ns();
            if self.supervisor.phase() != Phase::Safe && now - published_at >= timeout_ns {
                let outcome = self.supervisor.fault(FaultFlags::COMMAND_TIMEOUT);
                self.after(outcome, None);
                self.resend()?;
                sent_at = now;
            } else if now - sent_at >= resend_ns {
                self.resend()?;
                sent_at = now;
            }
            let mut wake = sent_at + resend_ns;
            if self.supervisor.phase() != Phase::Safe {
                wake = wake.min(published_at + timeout_ns);
            }
            self.wait_event(Duration::from_nanos(wake.saturating_sub(now).max(1)))?;
        }
    }

    fn resend(&mut self) -> Result<(), NodeError> {
        self.report.resends += 1;
        self.send()
    }

    /// The loop of a robot-clocked driver (hardware bridge).
    fn robot_clocked(
        &mut self,
        sensor_rate_hz: f64,
        stop: &AtomicBool,
    ) -> Result<StopReason, NodeError> {
        let period_ns = (libm::round(1e9 / sensor_rate_hz) as u64).max(1);
        let sample_timeout = Duration::from_nanos(period_ns * 10);
        let start_ns = monotonic_ns();
        let end_ns = self.config.duration.map(|d| libm::round(d * 1e9) as u64);
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(StopReason::Signal);
            }
            let fault = match self.driver.wait_sample(sample_timeout) {
                Ok(true) => None,
                Ok(false) => Some(DriverFault::NoSample),
                Err(fault) => Some(fault),
            };
            if let Some(fault) = fault {
                // The controller hears of it at once: the last good reading again, as a
                // new state flagged with the fault (the driver is in its safe mode).
                self.driver_fault(fault);
                let reading = self.driver.read();
                self.publish(&reading, reading.time_ns as f64 * 1e-9)?;
                continue;
            }
            let reading = self.driver.read();
            self.publish(&reading, reading.time_ns as f64 * 1e-9)?;
            if end_ns.is_some_and(|end| monotonic_ns() - start_ns >= end) {
                return Ok(StopReason::Duration);
            }
            // Give the controller half a period to answer this state.
            let answer_by = monotonic_ns() + period_ns / 2;
            loop {
                self.drain_events();
                if let Some(command) = self.receive()? {
                    let outcome = self.on_command(&command);
                    if command.state_sequence == self.sequence || !outcome.fresh {
                        break;
                    }
                }
                let now = monotonic_ns();
                if now >= answer_by {
                    break;
                }
                self.wait_event(Duration::from_nanos(answer_by - now))?;
            }
            self.on_iteration();
        }
    }
}

/// The status bits the supervisor owns (replaced on every send).
const PHASE_BITS: StatusFlags = StatusFlags::SAFE_STATE
    .union(StatusFlags::SAFE_HOLD)
    .union(StatusFlags::SAFE_DAMP)
    .union(StatusFlags::SAFE_BRAKE)
    .union(StatusFlags::HOLDING);
