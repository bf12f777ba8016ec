//! The protocol side of a plant process, shared by every [`Driver`]: the plant's role
//! ports ([`PlantPorts`]) under the prefix, the [`RobotDescription`] handshake, joint states
//! out and torque commands in, the [`Supervisor`] (safe-state rules, watchdog) and the
//! loops (`loops`). `protocol/RUNTIME.md` is the contract; this module is its plant side.
//!
//! # Loops
//! - **Real time** ([`Pacing::RealTime`], stepped drivers): one iteration per physics step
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
//! - **Lockstep** ([`Pacing::Lockstep`], stepped drivers): publish state k (`sequence` k+1,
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
//! the answer to state K and stops without publishing state K+1. With
//! [`Endpoint::end_with_session`] (`rac-plant`'s default), also once the controller ends its
//! session with a `Hold` (its clean end), [`SESSION_END_LINGER`] after it. The driver is left
//! in its safe mode. If a lockstep step fails in the driver (the simulation diverged), the state
//! published next has the same plant time and `NON_FINITE_STATE`.
//!
//! # Contact
//! Every published state carries the driver's [`Driver::take_contact`] for its period:
//! `StatusFlags::CONTACT` and `contact_force` (a force that is not finite and ≥ 0 is sent
//! as 0). The run's totals are in [`RunReport::contact`]; a plant's recording has each
//! row's contact and an event where contact begins and where it ends, naming the two parts
//! ([`Driver::contact_names`]) and the strongest force.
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

mod contact;
mod loops;

pub use contact::{ContactTotals, Pair};

use crate::driver::{Clocking, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode};
use crate::supervisor::{Outcome, Phase, Supervisor};
use core::sync::atomic::AtomicBool;
use core::time::Duration;
use protocol::MAX_JOINTS;
use protocol::controller_to_plant::TorqueCommand;
use protocol::ipc::{Namespace, OpenError, PlantPorts, PortError};
use protocol::plant_to_controller::{
    DescriptionError, FaultFlags, JointNameError, JointState, PlantKind, RobotDescription,
    StatusFlags,
};
use protocol::service::ServiceNames;
use record::{Recording, Row};
use rt::monotonic_ns;

/// How long a plant that ends with its session ([`Endpoint::end_with_session`]) goes on
/// publishing after the controller's `Hold`: longer than the controller waits for a state
/// showing its final command (`DELIVERY_WAIT_NS`, 100 ms), so that it sees it delivered
/// before the plant's ports close.
pub const SESSION_END_LINGER: Duration = Duration::from_millis(200);
const SESSION_END_LINGER_NS: u64 = SESSION_END_LINGER.as_nanos() as u64;

/// How often lockstep re-sends an unanswered state.
pub const LOCKSTEP_RESEND: Duration = Duration::from_millis(100);

/// Real time: the most physics steps taken at once after a late wake-up. A longer stall
/// is skipped, not simulated (0.1 s at 1 kHz, about half a millisecond of work).
pub const MAX_CATCH_UP_STEPS: u64 = 100;

/// How the plant's time advances.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pacing {
    /// Physics in real time at the driver's physics rate (or the robot's own clock).
    RealTime,
    /// One control period per answering command.
    Lockstep {
        /// Wall-clock wait for the answer to a state before the safe state is entered.
        timeout: Duration,
        /// Busy wait for the answer before blocking (zero: block at once).
        spin: Duration,
    },
}

/// The protocol side's settings.
#[derive(Clone, Debug)]
pub struct EndpointConfig {
    /// Service names (the prefix).
    pub names: ServiceNames,
    /// The iceoryx2 namespace (the root directory).
    pub namespace: Namespace,
    /// Real time or lockstep.
    pub pacing: Pacing,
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
    /// Instance id (nonzero, new every start).
    pub instance_id: u64,
}

/// Why the loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantStop {
    /// SIGINT or SIGTERM.
    Signal,
    /// `duration` of plant time reached.
    Duration,
    /// The controller ended its session with a `Hold` (how it ends a run cleanly, at the
    /// end of its `--duration`) and [`SESSION_END_LINGER`] has passed; only with
    /// [`Endpoint::end_with_session`].
    SessionEnded,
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
pub struct RunReport {
    /// Why it ended.
    pub stop: PlantStop,
    /// States published (re-sends not counted).
    pub states_published: u64,
    /// States published with [`StatusFlags::COMMAND_HELD`]: periods that ran on the
    /// previous command because no new one came in time.
    pub held_states: u64,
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
    /// States published with contact, and the strongest contact.
    pub contact: ContactTotals,
}

/// A driver that does not fit the protocol or the configuration (a configuration error,
/// exit status 2).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DescribeError {
    /// Joint names that are not N, or more than the wire carries.
    #[error("{names} joint names for {joints} joints (at most {MAX_JOINTS})")]
    JointCount {
        /// Names given.
        names: usize,
        /// The driver's joints.
        joints: usize,
    },
    /// A joint name that does not fit the wire.
    #[error("robot description: {0}")]
    JointName(#[from] JointNameError),
    /// Limits or rates the description refuses.
    #[error("robot description: {0}")]
    Description(#[from] DescriptionError),
    /// The configured safe mode is not one the driver has.
    #[error("the driver has no safe mode {0:?}")]
    SafeMode(SafeMode),
    /// Lockstep with a driver the plant does not step (a robot sets its own time).
    #[error("lockstep needs a driver that the plant steps (a simulator)")]
    Lockstep,
}

/// Why the protocol side could not run.
#[derive(Debug, thiserror::Error)]
pub enum EndpointError {
    /// The driver does not fit (exit status 2).
    #[error(transparent)]
    Describe(#[from] DescribeError),
    /// The services could not be opened (exit status 1).
    #[error("iceoryx2: {0}")]
    Open(#[from] OpenError),
    /// An iceoryx2 call failed in the loop (exit status 1).
    #[error("iceoryx2: {0}")]
    Port(#[from] PortError),
}

impl rt::HasExitStatus for EndpointError {
    fn exit_status(&self) -> rt::ExitStatus {
        match self {
            Self::Describe(_) => rt::ExitStatus::Config,
            Self::Open(_) | Self::Port(_) => rt::ExitStatus::Runtime,
        }
    }
}

/// The [`RobotDescription`] of a driver: names and their hash, limits (0 = none becomes
/// `+inf`), rates, kind, instance id. Checked with [`RobotDescription::validate`].
///
/// # Errors
/// [`DescribeError`] if the names or limits do not fit the wire type.
pub fn describe<const N: usize>(
    info: &DriverInfo<N>,
    sensor_rate_hz: f64,
    instance_id: u64,
) -> Result<RobotDescription, DescribeError> {
    if N > MAX_JOINTS || info.joint_names.len() != N {
        return Err(DescribeError::JointCount {
            names: info.joint_names.len(),
            joints: N,
        });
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

/// Runs the plant: [`Endpoint::open`], then [`Endpoint::run`] (the ports close when it
/// returns).
///
/// # Errors
/// [`EndpointError`] if the driver does not fit, the services cannot be opened or an
/// iceoryx2 call fails in the loop.
pub fn run<const N: usize, D: Driver<N>>(
    driver: &mut D,
    config: &EndpointConfig,
    recording: Option<Recording>,
    stop: &AtomicBool,
) -> Result<RunReport, EndpointError> {
    Endpoint::open(driver, config, recording)?.run(stop)
}

/// The plant process's protocol side over one driver: [`open`](Self::open), then
/// [`run`](Self::run).
pub struct Endpoint<'a, const N: usize, D: Driver<N>> {
    driver: &'a mut D,
    supervisor: Supervisor<N>,
    /// What the driver was last told to do.
    driver_phase: Phase,
    ports: PlantPorts,
    config: &'a EndpointConfig,
    status_base: StatusFlags,
    /// `sequence` of the last state published.
    sequence: u64,
    /// The supervisor's applied command sequence when the last state was published.
    applied_at_publish: u64,
    last_state: JointState,
    lateness: hdrhistogram::Histogram<u64>,
    report: RunReport,
    recording: Option<Recording>,
    /// The row of the last published state, waiting for the torque applied after it.
    pending: Option<(Row, bool)>,
    /// A foreign command has been logged (once per run).
    foreign_logged: bool,
    /// Contact state by state.
    contact: contact::ContactTrack,
    /// The newest session that admitted a command: (token, controller instance, publisher).
    /// After it ends, its controller's commands (those already under way, its final
    /// `SafeStop` or `Hold`) are ignored and counted like any other, but not warned about:
    /// they are expected, not another controller's.
    last_session: (u64, u64, u128),
    /// End the run once a controller's `Hold` ends its session ([`PlantStop::SessionEnded`]).
    end_with_session: bool,
    /// When a `Hold` of the session was applied [ns, monotonic]: the run ends with the first
    /// state sent [`SESSION_END_LINGER`] after it.
    session_held_at: Option<u64>,
}

impl<'a, const N: usize, D: Driver<N>> Endpoint<'a, N, D> {
    /// Set-up (allocates; call before real-time settings such as `mlockall` if memory
    /// should be locked with everything in it): checks the driver's description, opens the
    /// services, publishes the description, puts the driver in its safe mode. With
    /// `recording`, each published state's true joint state and the torque applied after
    /// it go into the run's time series.
    ///
    /// # Errors
    /// [`EndpointError`] if the driver does not fit the protocol or the services cannot be
    /// opened.
    pub fn open(
        driver: &'a mut D,
        config: &'a EndpointConfig,
        recording: Option<Recording>,
    ) -> Result<Self, EndpointError> {
        let description = describe(driver.info(), config.sensor_rate_hz, config.instance_id)?;
        if !driver.info().safe_modes.contains(&config.safe_mode) {
            return Err(DescribeError::SafeMode(config.safe_mode).into());
        }
        let lockstep = matches!(config.pacing, Pacing::Lockstep { .. });
        if lockstep && !matches!(driver.info().clocking, Clocking::Stepped { .. }) {
            return Err(DescribeError::Lockstep.into());
        }
        let ports = PlantPorts::open(&config.names, &config.namespace)?;
        ports.publish_description(&description)?;
        // Connect to the peers that exist already here, in the set-up (it allocates).
        ports.connect()?;

        let loop_rate_hz = match (driver.info().clocking, config.pacing) {
            (Clocking::Stepped { physics_rate_hz }, Pacing::RealTime) => physics_rate_hz,
            (Clocking::Robot { sensor_rate_hz, .. }, _) => sensor_rate_hz,
            (_, Pacing::Lockstep { .. }) => 1.0 / config.control_period,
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
        status_base.set(StatusFlags::LOCKSTEP, lockstep);
        let mut endpoint = Self {
            supervisor: Supervisor::new(config.safe_mode, timeout_iterations, config.instance_id),
            driver,
            driver_phase: Phase::Torque,
            ports,
            config,
            status_base,
            sequence: 0,
            applied_at_publish: 0,
            last_state: JointState::zeroed(),
            lateness: hdrhistogram::Histogram::new_with_bounds(1, 60_000_000_000, 3)
                .unwrap_or_else(|_| unreachable!("valid histogram bounds")),
            report: RunReport {
                stop: PlantStop::Signal,
                states_published: 0,
                held_states: 0,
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
                contact: ContactTotals::default(),
            },
            recording,
            pending: None,
            foreign_logged: false,
            contact: contact::ContactTrack::default(),
            last_session: (0, 0, 0),
            end_with_session: false,
            session_held_at: None,
        };
        // Start in the safe state: the driver's safe mode, `SAFE_STATE` without a fault.
        endpoint.sync_driver(false);
        tracing::info!(
            prefix = config.names.prefix(),
            instance = format_args!("{:#x}", config.instance_id),
            pacing = ?config.pacing,
            safe_mode = ?config.safe_mode,
            sensor_rate_hz = config.sensor_rate_hz,
            loop_rate_hz,
            watchdog_iterations = timeout_iterations,
            "plant started, in its safe state until a controller asks to leave it"
        );
        Ok(endpoint)
    }

    /// Ends [`run`](Self::run) with [`PlantStop::SessionEnded`] once a controller ends its
    /// session with a `Hold` (its clean end), at the first state sent
    /// [`SESSION_END_LINGER`] after it (the states before show the `Hold` applied in
    /// `last_command_sequence`, holding). A session that ends otherwise (a
    /// lost controller's watchdog, a `SafeStop`, a fault) leaves the plant in its safe state,
    /// serving the next controller. Off by default (a hardware bridge serves on).
    pub fn end_with_session(&mut self, on: bool) {
        self.end_with_session = on;
    }

    /// The loop of `config.pacing` until `stop` is set or `config.duration` of plant time
    /// has passed; allocation-free. The driver is left in its safe mode.
    ///
    /// # Errors
    /// [`EndpointError::Port`] if an iceoryx2 call fails in the loop.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<RunReport, EndpointError> {
        let start = monotonic_ns();
        let result = match (self.driver.info().clocking, self.config.pacing) {
            (Clocking::Stepped { physics_rate_hz }, Pacing::RealTime) => {
                self.real_time(physics_rate_hz, stop)
            }
            (Clocking::Stepped { .. }, Pacing::Lockstep { timeout, spin }) => {
                self.lockstep(timeout, spin, stop)
            }
            (Clocking::Robot { sensor_rate_hz, .. }, _) => self.robot_clocked(sensor_rate_hz, stop),
        };
        // Whatever happened, leave the robot in its safe mode.
        if self.driver_phase == Phase::Torque {
            let _ = self.driver.enter_safe_mode(self.config.safe_mode);
        }
        self.flush_row();
        let t_end = self.last_state.plant_time_ns as f64 * 1e-9;
        if let (Some(e), Some(r)) = (
            self.contact.finish(t_end, self.driver.contact_names()),
            &mut self.recording,
        ) {
            r.push_event(&e);
        }
        let mut report = self.report.clone();
        report.contact = self.contact.totals;
        report.stop = result?;
        report.wall_time = (monotonic_ns() - start) as f64 * 1e-9;
        report.plant_time_ns = self.last_state.plant_time_ns;
        report.last_status = (self.last_state.status, self.last_state.faults);
        let lateness = &self.lateness;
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

    /// Publishes a new state from `reading` (the next sequence) and records its true state
    /// at time `t` [s].
    fn publish(&mut self, reading: &Reading<N>, t: f64) -> Result<(), PortError> {
        self.sequence += 1;
        let mut s = JointState::zeroed();
        s.sequence = self.sequence;
        s.plant_time_ns = reading.time_ns;
        s.plant_instance = self.config.instance_id;
        s.joint_count = N as u32;
        s.q[..N].copy_from_slice(reading.measured.q.as_slice());
        s.qd[..N].copy_from_slice(reading.measured.qd.as_slice());
        s.status = self.status_base;
        let touch = self.driver.take_contact();
        let (contact, event) = self
            .contact
            .on_state(t, &touch, self.driver.contact_names());
        s.status.set(StatusFlags::CONTACT, contact.in_contact);
        s.contact_force = contact.force;
        if let Some(tau) = &reading.tau_measured {
            s.tau_measured[..N].copy_from_slice(tau.as_slice());
            s.status.insert(StatusFlags::TORQUE_MEASURED);
        }
        let applied = self.supervisor.applied_sequence();
        let held = self.supervisor.phase() == Phase::Torque
            && applied != 0
            && applied == self.applied_at_publish;
        self.applied_at_publish = applied;
        s.status.set(StatusFlags::COMMAND_HELD, held);
        self.report.held_states += u64::from(held);
        self.last_state = s;
        if self.recording.is_some() {
            self.flush_row();
            let mut row = Row::ZERO;
            row.t = t;
            row.state_sequence = self.sequence;
            row.q[..N].copy_from_slice(reading.actual.q.as_slice());
            row.qd[..N].copy_from_slice(reading.actual.qd.as_slice());
            row.contact = contact.in_contact;
            row.contact_force = contact.force;
            self.pending = Some((row, true));
            if let (Some(e), Some(r)) = (event, &mut self.recording) {
                r.push_event(&e);
            }
        }
        self.report.states_published += 1;
        self.send()
    }

    /// Hands the pending row to the recording.
    fn flush_row(&mut self) {
        if let (Some((row, _)), Some(r)) = (self.pending.take(), &mut self.recording) {
            r.push(&row);
        }
    }

    /// Sends `last_state` with the current flags and a fresh timestamp, and notifies.
    fn send(&mut self) -> Result<(), PortError> {
        let s = &mut self.last_state;
        s.status = (s.status.difference(PHASE_BITS)) | self.supervisor.status();
        if self.supervisor.phase() != Phase::Torque {
            s.status.remove(StatusFlags::COMMAND_HELD);
        }
        s.faults = self.supervisor.faults();
        s.last_command_sequence = self.supervisor.applied_sequence();
        s.session = self.supervisor.session();
        s.session_offer = self.supervisor.offer();
        s.foreign_commands = self.supervisor.foreign();
        s.set_session_holder(self.supervisor.holder());
        s.timestamp_ns = monotonic_ns();
        self.ports.send_state(s)
    }

    /// The newest command since the last call that the supervisor admits (the session's,
    /// or a claim of it), with its publisher; every other one is ignored and counted, and
    /// the first of them logged. Of two publishers whose commands are admitted in one call
    /// (two claims of one offer), the first read is the only one: the other's are foreign
    /// (`protocol/RUNTIME.md` §5, the claim rule).
    fn receive(&mut self) -> Result<Option<(TorqueCommand, u128)>, PortError> {
        let mut newest: Option<(TorqueCommand, u128)> = None;
        let (supervisor, report) = (&mut self.supervisor, &mut self.report);
        let mut foreign = None;
        let mut late = 0u64;
        let ended = (self.last_session.0 != supervisor.session()).then_some(self.last_session);
        self.ports.receive_commands(|command, publisher| {
            report.commands_received += 1;
            let first = newest.is_none_or(|(_, p)| p == publisher);
            if first && supervisor.admits(command, publisher) {
                newest = Some((*command, publisher));
            } else {
                supervisor.ignore();
                if ended.is_some_and(|(_, instance, from)| {
                    (instance, from) == (command.controller_instance, publisher)
                }) {
                    late += 1;
                } else {
                    foreign.get_or_insert((command.controller_instance, publisher));
                }
            }
        })?;
        if late > 0 {
            tracing::debug!(
                commands = late,
                session = format_args!("{:#x}", self.last_session.0),
                "ignoring commands of the controller whose session ended (sent before it saw the safe state, or its final command; counted in foreign_commands)"
            );
        }
        if let Some((instance, publisher)) = foreign
            && !self.foreign_logged
        {
            self.foreign_logged = true;
            tracing::warn!(
                controller_instance = format_args!("{instance:#x}"),
                publisher = format_args!("{publisher:#x}"),
                session = format_args!("{:#x}", self.supervisor.session()),
                "ignoring commands that are not the session's (counted in foreign_commands)"
            );
        }
        Ok(newest)
    }

    fn on_command(&mut self, (command, publisher): &(TorqueCommand, u128)) -> Outcome {
        let outcome = self.supervisor.on_command(command, *publisher);
        if outcome.fresh && self.supervisor.phase() == Phase::Hold {
            self.session_held_at.get_or_insert_with(monotonic_ns);
        }
        if self.supervisor.session() != 0 {
            self.last_session = (
                self.supervisor.session(),
                command.controller_instance,
                *publisher,
            );
        }
        self.after(outcome, Some(command));
        outcome
    }

    /// The run ends here: a `Hold` ended the session at least [`SESSION_END_LINGER`] ago
    /// (states have been sent since).
    fn session_ended(&self) -> bool {
        self.end_with_session
            && self
                .session_held_at
                .is_some_and(|t| monotonic_ns().saturating_sub(t) >= SESSION_END_LINGER_NS)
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
                controller_instance = command.map(|c| format!("{:#x}", c.controller_instance)),
                session = format_args!("{:#x}", self.supervisor.session()),
                "a controller claimed the plant: session open, torque mode"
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
        if let Some((row, open @ true)) = &mut self.pending
            && let Some(tau) = self.driver.applied_torque()
        {
            row.tau[..N].copy_from_slice(tau.as_slice());
            *open = false;
        }
    }
}

/// The status bits the supervisor owns (replaced on every send). `COMMAND_HELD` is
/// decided when a state is published and only cleared by a send outside torque mode.
const PHASE_BITS: StatusFlags = StatusFlags::SAFE_STATE
    .union(StatusFlags::SAFE_HOLD)
    .union(StatusFlags::SAFE_DAMP)
    .union(StatusFlags::HOLDING);
