//! The control loop around the pure [`Controller::step`]: one [`Loop::tick`] takes a
//! state, checks it, steps, publishes the torque and records the timings; the
//! controller's [`Lifecycle`] with its plant; why the loop ends ([`Stop`]). The timing
//! modes that call the tick are in [`super::timing`]. Nothing in a tick allocates, logs or
//! waits for a subscriber.

use super::config::{DaemonConfig, Timing};
use super::goals::hook::GoalLoop;
use super::handshake::Mismatch;
use super::stats::LoopTimes;
use crate::fault::Fault;
use crate::law::Law;
use crate::metrics::{TickFigures, TrackingStats, beyond_limits};
use crate::step::{Command, Controller};
use model::ArmState;
use nalgebra::SVector;
use protocol::controller_to_monitor::{
    ControlLaw, HistogramSnapshot, Metric, Telemetry, TimingMode,
};
use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::ipc::{ControllerPorts, PortError};
use protocol::plant_to_controller::{self as wire, StatusFlags};
use record::{Event, EventKind, Recording};
use rt::{ExitStatus, monotonic_ns};

/// How long the controller may take to claim the plant's session [s of control, counted
/// in commands sent × period]: a plant not in our session after this long refuses us, or
/// obeys another controller (a fault).
pub const TAKE_OVER_TIMEOUT_S: f64 = 1.0;

/// A state stamped later than its receipt by more than this is from a clock that cannot
/// be trusted [ns].
pub const FUTURE_TOLERANCE_NS: u64 = 1_000_000;

/// How long the controller keeps its ports open after its final command at most [ns]: see
/// [`Loop::await_delivery`]. Long enough for any plant reading commands at 10 Hz or more.
pub const DELIVERY_WAIT_NS: u64 = 100_000_000;

/// A joint further than this outside its position limits is implausible [rad or m]: 100 rad
/// is 16 turns, no arm's reading. Not smaller because a simulator without joint stops lets
/// a redundant arm drift a few turns in its null space (the 20 s Baxter run through ROS
/// reaches 12.6 rad beyond a wrist limit); the tight check is the position reflex,
/// `control.limits.position_margin`.
pub const IMPLAUSIBLE_MARGIN: f64 = 100.0;

/// A joint faster than this many times its velocity limit is implausible.
pub const IMPLAUSIBLE_SPEED: f64 = 100.0;

/// Where the controller stands with its plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lifecycle {
    /// The handshake is done; no command sent yet.
    WaitingForPlant,
    /// Commands go out with `REQUEST_LEAVE_SAFE_STATE`; the plant may still report its
    /// safe state, for at most [`TAKE_OVER_TIMEOUT_S`].
    TakingOver,
    /// The plant has left its safe state and applies our torques; its safe state or a
    /// fault bit is now a fault.
    Active,
    /// A fault latched: `SafeStop` commands only.
    Faulted,
    /// The loop ended; the final command (hold or safe stop) goes out.
    Stopping,
}

/// How the plant was lost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PlantLoss {
    /// Its joint-state notifier went away (it exited, or was found dead).
    #[error("the plant's joint-state notifier is gone")]
    NotifierGone,
    /// It published no joint state after the handshake.
    #[error("the plant published no joint state")]
    NoFirstState,
    /// It stopped publishing.
    #[error("no joint state for {silent_ms} ms")]
    Silent {
        /// How long [ms].
        silent_ms: u64,
    },
}

/// Why the loop ended.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Stop {
    /// SIGINT or SIGTERM.
    #[error("stopped by signal")]
    Signal,
    /// The configured duration was reached.
    #[error("duration reached")]
    Duration,
    /// A control fault latched.
    #[error("control fault: {0}")]
    Fault(Fault),
    /// The plant went away.
    #[error("plant lost: {0}")]
    PlantLost(PlantLoss),
    /// Another plant instance than the one of the handshake publishes states.
    #[error("a different plant instance ({instance:#x}) is publishing: the plant restarted")]
    PlantRestarted {
        /// The instance seen.
        instance: u64,
    },
    /// The plant broke the handshake's terms (a state with another joint count).
    #[error("plant mismatch: {0}")]
    PlantMismatch(Mismatch),
    /// iceoryx2 failed.
    #[error("iceoryx2: {0}")]
    Ipc(PortError),
}

impl From<PortError> for Stop {
    fn from(e: PortError) -> Self {
        Self::Ipc(e)
    }
}

impl Stop {
    /// The process's exit status for this stop (`protocol/RUNTIME.md`, "Exit statuses").
    #[must_use]
    pub fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Signal | Self::Duration => ExitStatus::Clean,
            Self::Fault(_) => ExitStatus::Fault,
            Self::PlantLost(_) | Self::PlantRestarted { .. } => ExitStatus::PeerLost,
            Self::PlantMismatch(_) => ExitStatus::PeerMismatch,
            Self::Ipc(_) => ExitStatus::Runtime,
        }
    }

    /// The last command's mode: a hold after a clean end of the run, a safe stop otherwise.
    #[must_use]
    pub fn final_mode(&self) -> Mode {
        match self {
            Self::Duration => Mode::Hold,
            _ => Mode::SafeStop,
        }
    }
}

/// How fresh the states the ticks stepped on were.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Freshness {
    /// Controller-clocked ticks that stepped at their deadline, their slot's state not in.
    pub late: u64,
    /// Ticks that stepped on the same state as the tick before.
    pub reused: u64,
    /// States no tick stepped on: gaps in the sequence beyond the plant's states per tick.
    pub skipped: u64,
    /// Ticks whose state says the plant held the previous command over the period before
    /// it (`COMMAND_HELD`): the plant ran faster than this controller answered.
    pub held: u64,
    /// States the plant publishes per control period (at least 1).
    states_per_tick: u64,
    /// `sequence` of the state the last tick stepped on (0: none yet).
    last: u64,
}

impl Freshness {
    /// No tick yet, for a plant publishing `states_per_tick` states per control period.
    #[must_use]
    pub fn new(states_per_tick: f64) -> Self {
        Self {
            states_per_tick: (states_per_tick.round() as u64).max(1),
            ..Self::default()
        }
    }

    /// A tick stepped on state `sequence`, flagged `COMMAND_HELD` by the plant if `held`.
    pub fn ticked_on(&mut self, sequence: u64, held: bool) {
        self.held += u64::from(held);
        if self.last != 0 {
            match sequence.saturating_sub(self.last) {
                0 => self.reused += 1,
                gap => self.skipped += gap.saturating_sub(self.states_per_tick),
            }
        }
        self.last = sequence;
    }
}

/// The loop's state between ticks.
pub struct Loop<'a, const N: usize> {
    pub(super) ports: &'a ControllerPorts,
    controller: Controller<N>,
    pub(super) period: f64,
    pub(super) period_ns: u64,
    pub(super) max_age_ns: u64,
    pub(super) plant_timeout_ns: u64,
    /// Busy wait for a state before blocking (plant-clocked and lockstep).
    pub(super) spin: core::time::Duration,
    instance: u64,
    plant_instance: u64,
    pub(super) timing: Timing,
    start_ns: u64,
    lifecycle: Lifecycle,
    /// Deadline index: t = k·T.
    pub(super) k: u64,
    max_k: Option<u64>,
    ticks: u64,
    pub(super) overruns: u64,
    faults: u64,
    /// Freshness of the states ticked on.
    pub(super) freshness: Freshness,
    pub(super) command_sequence: u64,
    /// The session token we claim the plant with and command in (0: none offered yet).
    session: u64,
    /// Our `torque_command` publisher's iceoryx2 id: the session is ours only while the
    /// plant echoes it as the session's holder.
    publisher: u128,
    /// `sequence` of the newest state accepted.
    last_state_sequence: u64,
    /// The fault bits of the newest state ([`wire::JointState::faults`]).
    plant_faults: u32,
    /// The newest state's count of commands the plant ignored as not its session's.
    plant_foreign_commands: u64,
    telemetry_period_ns: u64,
    next_telemetry_ns: u64,
    telemetry: Telemetry,
    snapshot: Box<HistogramSnapshot>,
    /// Loop timing histograms.
    pub times: LoopTimes,
    /// Table 1's figures of the run so far.
    pub tracking: TrackingStats,
    /// The live time series, if recording.
    pub recording: Option<Recording>,
    /// Goals given at run time (`super::goals`), if taken.
    goals: Option<GoalLoop>,
}

impl<'a, const N: usize> Loop<'a, N> {
    /// A loop for `controller` at `period` [s] talking to the plant of `plant` (its
    /// handshake description) through `ports`, recording into `recording` if given.
    pub fn new(
        cfg: &DaemonConfig,
        ports: &'a ControllerPorts,
        controller: Controller<N>,
        period: f64,
        plant: &wire::RobotDescription,
        recording: Option<Recording>,
    ) -> Self {
        let plant_instance = plant.instance_id;
        const {
            assert!(
                N <= protocol::MAX_JOINTS,
                "more joints than the wire carries"
            )
        };
        let start_ns = monotonic_ns();
        let period_ns = (period * 1e9).round() as u64;
        let mut telemetry = Telemetry::zeroed();
        telemetry.controller_instance = start_ns ^ (u64::from(std::process::id()) << 32) | 1;
        telemetry.controller_start_ns = start_ns;
        telemetry.plant_instance = plant_instance;
        telemetry.control_rate_hz = 1.0 / period;
        telemetry.timing_mode = match cfg.timing {
            Timing::Controller => TimingMode::ControllerClocked,
            Timing::Plant => TimingMode::PlantClocked,
            Timing::Lockstep => TimingMode::Lockstep,
        }
        .into();
        telemetry.law = match controller.settings().law {
            Law::Coupled(_) => ControlLaw::Coupled,
            Law::Decoupled(_) => ControlLaw::Decoupled,
        }
        .into();
        let mut snapshot = Box::new(HistogramSnapshot::zeroed());
        snapshot.controller_instance = telemetry.controller_instance;
        Self {
            ports,
            controller,
            period,
            period_ns,
            max_age_ns: (cfg.max_state_age_periods * period * 1e9) as u64,
            plant_timeout_ns: (cfg.plant_timeout * 1e9) as u64,
            spin: cfg.spin,
            instance: telemetry.controller_instance,
            plant_instance,
            timing: cfg.timing,
            start_ns,
            lifecycle: Lifecycle::WaitingForPlant,
            k: 0,
            max_k: cfg.duration.map(|d| (d / period).round() as u64),
            ticks: 0,
            overruns: 0,
            faults: 0,
            freshness: Freshness::new(plant.sensor_rate_hz * period),
            command_sequence: 0,
            session: 0,
            publisher: ports.command_publisher_id(),
            last_state_sequence: 0,
            plant_faults: 0,
            plant_foreign_commands: 0,
            telemetry_period_ns: (1e9 / cfg.telemetry_hz) as u64,
            next_telemetry_ns: start_ns,
            telemetry,
            snapshot,
            times: LoopTimes::new(start_ns),
            tracking: TrackingStats::new(2.0, f64::INFINITY),
            recording,
            goals: None,
        }
    }

    /// The loop taking goals through `goals` (`super::goals`).
    #[must_use]
    pub fn with_goals(mut self, mut goals: GoalLoop) -> Self {
        goals.introduce(self.instance, self.period);
        self.goals = Some(goals);
        self
    }

    /// The loop ended for `reason`: every live goal is aborted.
    pub fn finish_goals(&mut self, reason: &Stop) {
        let t = self.k as f64 * self.period;
        if let Some(g) = &mut self.goals {
            let fault = match reason {
                Stop::Fault(f) => Some(u32::from(f.code())),
                _ => None,
            };
            g.finish(t, fault);
        }
    }

    /// Ticks, overruns, faults.
    #[must_use]
    pub fn counters(&self) -> (u64, u64, u64) {
        (self.ticks, self.overruns, self.faults)
    }

    /// Late, reused and skipped states so far.
    #[must_use]
    pub fn freshness(&self) -> Freshness {
        self.freshness
    }

    /// Where the controller stands with its plant.
    #[must_use]
    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle
    }

    /// Samples published so far: torque commands, telemetry and histogram snapshots.
    #[must_use]
    pub fn samples_sent(&self) -> u64 {
        self.command_sequence + 2 * self.telemetry.sequence
    }

    /// A stop for the signal or the end of the run, if either has come. A run whose
    /// duration ends before the plant ever obeyed it did not run: that end is the plant's
    /// refusal ([`Fault::PlantFault`]), not a success, however short the run.
    pub(super) fn check_stop(&mut self, stop: &core::sync::atomic::AtomicBool) -> Result<(), Stop> {
        if stop.load(core::sync::atomic::Ordering::Relaxed) {
            return Err(Stop::Signal);
        }
        if self.max_k.is_some_and(|m| self.k > m) {
            if matches!(
                self.lifecycle,
                Lifecycle::WaitingForPlant | Lifecycle::TakingOver
            ) {
                return Err(self.fault(Fault::PlantFault {
                    flags: self.plant_faults,
                }));
            }
            return Err(Stop::Duration);
        }
        Ok(())
    }

    /// Checks a newly received state before it is used: its origin, its joint count, its
    /// sequence (growing; in lockstep a re-send repeats it: `Ok(false)`, skip it) and its
    /// clock (not from the future). `now` is when it was received [ns].
    ///
    /// # Errors
    /// The [`Stop`] it calls for: another plant instance, another joint count, or a
    /// latched fault ([`Fault::StateSequence`], [`Fault::FutureState`]).
    pub(super) fn accept(&mut self, state: &wire::JointState, now: u64) -> Result<bool, Stop> {
        if state.plant_instance != self.plant_instance {
            return Err(Stop::PlantRestarted {
                instance: state.plant_instance,
            });
        }
        if state.joint_count as usize != N {
            return Err(Stop::PlantMismatch(Mismatch::StateJointCount {
                state: state.joint_count,
                described: N,
            }));
        }
        if state.sequence == self.last_state_sequence && self.timing == Timing::Lockstep {
            return Ok(false);
        }
        if state.sequence <= self.last_state_sequence {
            return Err(self.fault(Fault::StateSequence {
                previous: self.last_state_sequence,
                got: state.sequence,
            }));
        }
        self.last_state_sequence = state.sequence;
        self.plant_foreign_commands = state.foreign_commands;
        // Both processes share CLOCK_MONOTONIC: a state stamped later than its receipt
        // (beyond the publish/receive race) comes from a clock that cannot be trusted.
        if state.timestamp_ns > now.saturating_add(FUTURE_TOLERANCE_NS) {
            let now = monotonic_ns();
            if state.timestamp_ns > now.saturating_add(FUTURE_TOLERANCE_NS) {
                return Err(self.fault(Fault::FutureState {
                    ahead_us: (state.timestamp_ns - now) / 1000,
                }));
            }
        }
        Ok(true)
    }

    /// Latches `fault` outside the step, and the stop it calls for.
    fn fault(&mut self, fault: Fault) -> Stop {
        self.controller.latch(fault);
        self.lifecycle = Lifecycle::Faulted;
        self.faults += 1;
        self.note(EventKind::Fault, format_args!("{fault}"));
        Stop::Fault(fault)
    }

    /// Records an event at this tick's time, if recording (wait-free, no allocation).
    pub fn note(&mut self, kind: EventKind, text: core::fmt::Arguments<'_>) {
        let t = self.k as f64 * self.period;
        if let Some(r) = &mut self.recording {
            r.push_event(&Event::new(t, kind, text));
        }
    }

    /// Checks the state's freshness, plausibility and the plant's flags and session;
    /// latches what is wrong (the step then returns it).
    fn check_state(&mut self, state: &wire::JointState, age_ns: u64) -> Result<(), Stop> {
        // In lockstep the plant waits for each answer: wall-clock age means nothing there.
        if age_ns > self.max_age_ns && self.timing != Timing::Lockstep {
            // Dead or just late? A dead plant's notifier reports once dead nodes are cleaned.
            self.ports.clean_up_dead_nodes();
            if self.ports.state_events()?.peer_gone {
                return Err(Stop::PlantLost(PlantLoss::NotifierGone));
            }
            self.controller.latch(Fault::StaleState {
                age_us: age_ns / 1000,
            });
        }
        if let Some(joint) = self.implausible(state) {
            self.controller.latch(Fault::ImplausibleState {
                joint,
                q: state.q[joint],
                qd: state.qd[joint],
            });
        }
        if let Some(fault) = self.follow_session(state) {
            self.controller.latch(fault);
        }
        Ok(())
    }

    /// The first joint whose measured state is far beyond what it can do: more than
    /// [`IMPLAUSIBLE_MARGIN`] outside its position limits, or faster than
    /// [`IMPLAUSIBLE_SPEED`] times its velocity limit.
    fn implausible(&self, state: &wire::JointState) -> Option<usize> {
        self.controller
            .chain()
            .joints()
            .iter()
            .enumerate()
            .position(|(i, j)| {
                let (q, qd, l) = (state.q[i], state.qd[i], &j.limits);
                let far = q < l.lower - IMPLAUSIBLE_MARGIN || q > l.upper + IMPLAUSIBLE_MARGIN;
                let fast = l.velocity > 0.0 && qd.abs() > IMPLAUSIBLE_SPEED * l.velocity;
                far || fast
            })
    }

    /// The lifecycle's step on this state: claiming the plant's offered session, keeping
    /// it; the fault if the plant refuses us or obeys someone else.
    fn follow_session(&mut self, state: &wire::JointState) -> Option<Fault> {
        let safe = state.status.contains(StatusFlags::SAFE_STATE);
        self.plant_faults = state.faults.bits();
        let refused = Fault::PlantFault {
            flags: state.faults.bits(),
        };
        let foreign = Fault::ForeignSession {
            session: state.session,
        };
        let ours = state.session_holder() == self.publisher;
        match self.lifecycle {
            Lifecycle::WaitingForPlant | Lifecycle::TakingOver => {
                if self.session != 0 && state.session == self.session {
                    if !ours {
                        // Another publisher's claim of the offer we claimed was admitted.
                        return Some(Fault::ClaimLost {
                            session: state.session,
                        });
                    }
                    self.lifecycle = Lifecycle::Active;
                    return None;
                }
                // Not ours yet: take the plant's current offer (a new one after each
                // session), until the take-over time is up.
                if state.session == 0 && state.session_offer != 0 {
                    self.session = state.session_offer;
                }
                let waited = self.command_sequence as f64 * self.period;
                match waited > TAKE_OVER_TIMEOUT_S {
                    true if state.session != 0 => Some(foreign),
                    true => Some(refused),
                    false => None,
                }
            }
            Lifecycle::Active if state.session != self.session => {
                Some(if state.session == 0 { refused } else { foreign })
            }
            Lifecycle::Active if !ours => Some(foreign),
            // The plant applied a command we never sent.
            Lifecycle::Active if state.last_command_sequence > self.command_sequence => {
                Some(foreign)
            }
            Lifecycle::Active if safe || !state.faults.is_empty() => Some(refused),
            Lifecycle::Active | Lifecycle::Faulted | Lifecycle::Stopping => None,
        }
    }

    /// One control tick on `state`, woken at `wake` [ns] `lateness` [ns] after its due time.
    #[inline]
    pub fn tick(&mut self, state: &wire::JointState, wake: u64, lateness: u64) -> Result<(), Stop> {
        let before = self.lifecycle;
        let age = wake.saturating_sub(state.timestamp_ns);
        self.check_state(state, age)?;
        let measured = ArmState {
            q: SVector::from_column_slice(&state.q[..N]),
            qd: SVector::from_column_slice(&state.qd[..N]),
        };
        let t = self.k as f64 * self.period;
        if let Some(g) = &mut self.goals {
            g.before_step(&mut self.controller, t, &measured.q, wake);
        }
        let command = self.controller.step(&measured, t);
        if let Some(g) = &mut self.goals {
            g.after_step(&self.controller, t, &measured.q, &command);
        }
        if self.lifecycle == Lifecycle::WaitingForPlant {
            self.lifecycle = Lifecycle::TakingOver;
        }
        if self.lifecycle != before {
            let now = self.lifecycle;
            self.note(EventKind::Lifecycle, format_args!("{before:?} -> {now:?}"));
        }
        let wire_cmd = self.command(state.sequence, &command);
        self.ports.send_command(&wire_cmd)?;
        let sent = monotonic_ns();

        // In Metric::ALL's order.
        let times = [
            lateness,
            wire_cmd.timestamp_ns - wake,
            age,
            wire_cmd.timestamp_ns.saturating_sub(state.timestamp_ns),
        ];
        for (m, ns) in Metric::ALL.into_iter().zip(times) {
            self.times.record(m, ns);
        }
        self.ticks += 1;
        self.freshness.ticked_on(
            state.sequence,
            state.status.contains(StatusFlags::COMMAND_HELD),
        );
        self.telemetry.last_state_sequence = state.sequence;
        self.telemetry.last_command_sequence = self.command_sequence;
        match &command {
            Ok(c) => self.account(t, state.sequence, &measured, c, times),
            Err(f) => {
                self.lifecycle = Lifecycle::Faulted;
                self.faults += 1;
                self.note(EventKind::Fault, format_args!("{f}"));
                self.publish_telemetry(sent, Some(*f))?;
                return Err(Stop::Fault(*f));
            }
        }
        // Telemetry by the wall clock, whatever the mode's tick rate (lockstep runs fast).
        if sent >= self.next_telemetry_ns {
            self.next_telemetry_ns = sent + self.telemetry_period_ns;
            self.publish_telemetry(sent, None)?;
        }
        self.k += 1;
        Ok(())
    }

    /// The wire command of this tick's step result, answering state `state_sequence`.
    fn command(&mut self, state_sequence: u64, step: &Result<Command<N>, Fault>) -> TorqueCommand {
        let mut cmd = TorqueCommand::zeroed();
        self.command_sequence += 1;
        cmd.sequence = self.command_sequence;
        cmd.state_sequence = state_sequence;
        cmd.controller_instance = self.instance;
        cmd.session = self.session;
        cmd.joint_count = N as u32;
        match step {
            Ok(c) => {
                cmd.tau[..N].copy_from_slice(c.tau.as_slice());
                cmd.set_mode(Mode::Torque);
                // Ask the plant to leave its safe state only while taking over: a plant that
                // falls back into it later stays there (and that is a fault here).
                if self.lifecycle == Lifecycle::TakingOver {
                    cmd.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
                }
            }
            Err(_) => cmd.set_mode(Mode::SafeStop),
        }
        cmd.timestamp_ns = monotonic_ns();
        cmd
    }

    /// Tracking statistics, telemetry and the record (with the tick's `times` [ns], in
    /// [`Metric::ALL`]'s order) of a successful step.
    fn account(
        &mut self,
        t: f64,
        state_sequence: u64,
        measured: &ArmState<N>,
        c: &Command<N>,
        times: [u64; 4],
    ) {
        let (pos, orient) = (c.tracking.position_norm(), c.tracking.orientation_angle());
        let (beyond_position_limit, beyond_velocity_limit) = beyond_limits(
            self.controller.chain().joints().iter().map(|j| &j.limits),
            measured.q.as_slice(),
            measured.qd.as_slice(),
        );
        self.tracking.add(&TickFigures {
            t,
            position_error: pos,
            orientation_error: orient,
            max_abs_torque: c.tau.iter().fold(0.0f64, |m, x| m.max(x.abs())),
            saturated: c.saturated != 0,
            beyond_position_limit,
            beyond_velocity_limit,
        });
        self.telemetry.position_error_m = pos;
        self.telemetry.orientation_error_rad = orient;
        let pd = model::udq::position(&c.reference.pose);
        let pc = model::udq::position(&c.pose);
        self.telemetry.tip_position_desired_m = [pd.x, pd.y, pd.z];
        self.telemetry.tip_position_actual_m = [pc.x, pc.y, pc.z];
        if let Some(r) = &mut self.recording {
            let mut row = c.to_row(t, state_sequence, measured);
            row.times_ns = times;
            r.push(&row);
        }
    }

    /// Publishes telemetry and the interval's histograms.
    ///
    /// # Errors
    /// [`PortError`].
    pub fn publish_telemetry(&mut self, now: u64, fault: Option<Fault>) -> Result<(), PortError> {
        let t = &mut self.telemetry;
        t.sequence += 1;
        t.timestamp_ns = now;
        t.ticks = self.ticks;
        t.overruns = self.overruns;
        t.late_states = self.freshness.late;
        t.reused_states = self.freshness.reused;
        t.skipped_states = self.freshness.skipped;
        t.fault_count = self.faults;
        if let Some(f) = fault.or(self.controller.fault()) {
            t.fault_code = f.code().into();
            t.faulted = 1;
        }
        t.wake_lateness = self.times.stats(Metric::WakeLateness);
        t.compute_time = self.times.stats(Metric::ComputeTime);
        t.state_age = self.times.stats(Metric::StateAge);
        t.state_to_torque = self.times.stats(Metric::StateToTorque);
        self.snapshot.sequence = t.sequence;
        self.times.take_interval(&mut self.snapshot, now);
        if let Some(r) = &mut self.recording {
            r.push_telemetry(&self.telemetry);
        }
        self.ports.send_telemetry(&self.telemetry)?;
        self.ports.send_histograms(&self.snapshot)
    }

    /// Sends one last command in `mode` (hold or safe stop) answering the newest state.
    ///
    /// # Errors
    /// [`PortError`].
    pub fn send_final(&mut self, mode: Mode) -> Result<(), PortError> {
        self.lifecycle = Lifecycle::Stopping;
        let mut cmd = TorqueCommand::zeroed();
        self.command_sequence += 1;
        cmd.sequence = self.command_sequence;
        cmd.state_sequence = self.telemetry.last_state_sequence;
        cmd.controller_instance = self.instance;
        cmd.session = self.session;
        cmd.joint_count = N as u32;
        cmd.set_mode(mode);
        cmd.timestamp_ns = monotonic_ns();
        self.ports.send_command(&cmd)?;
        self.publish_telemetry(monotonic_ns(), None)
    }

    /// Keeps the ports open after the final command until a state shows that the plant
    /// received it (it applied it, `last_command_sequence`, or ignored it as not its
    /// session's, `foreign_commands` grew), for at most [`DELIVERY_WAIT_NS`]. Without this
    /// wait a controller that faults on its first state could exit before the plant's
    /// subscriber connected to its publisher, and iceoryx2 drops the samples of a
    /// publisher gone by then.
    ///
    /// # Errors
    /// [`PortError`].
    pub fn await_delivery(&self) -> Result<(), PortError> {
        let end = monotonic_ns().saturating_add(DELIVERY_WAIT_NS);
        let sent = self.command_sequence;
        loop {
            if let Some(s) = self.ports.newest_state()?
                && (s.last_command_sequence >= sent
                    || s.foreign_commands > self.plant_foreign_commands)
            {
                return Ok(());
            }
            let left = end.saturating_sub(monotonic_ns());
            if left == 0 {
                return Ok(());
            }
            self.ports
                .wait_state_events(core::time::Duration::from_nanos(left))?;
        }
    }

    /// Seconds since the loop started.
    #[must_use]
    pub fn uptime(&self) -> f64 {
        (monotonic_ns() - self.start_ns) as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::Freshness;

    #[test]
    fn freshness_counts_reused_skipped_and_held_states() {
        let mut f = Freshness::new(1.0);
        for s in [1, 2, 2, 3, 6, 7] {
            f.ticked_on(s, s == 6);
        }
        assert_eq!((f.reused, f.skipped, f.held), (1, 2, 1));
        // A plant at five states per period skips none by design.
        let mut f = Freshness::new(5.0);
        for s in [3, 8, 13, 19] {
            f.ticked_on(s, true);
        }
        assert_eq!((f.reused, f.skipped, f.held), (0, 1, 4));
    }
}
