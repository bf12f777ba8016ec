//! The control loop around the pure [`Controller::step`]: one [`Loop::tick`] takes a
//! state, checks it, steps, publishes the torque and records the timings; the
//! controller's [`Lifecycle`] with its plant; why the loop ends ([`Stop`]). The timing
//! modes that call the tick are in [`super::timing`], their [`Schedule`] in
//! [`super::schedule`]. Nothing in a tick allocates, logs or waits for a subscriber, a
//! stale state included: whether a plant whose states went stale is gone (iceoryx2's
//! dead-node clean-up, which allocates) is asked once the loop has stopped
//! ([`Loop::check_plant_lost`]).

use super::config::{DaemonConfig, Timing};
use super::contact::{ContactPolicy, ContactWatch, Verdict};
use super::goals::desk::GoalSummary;
use super::goals::hook::GoalLoop;
use super::handshake::Mismatch;
use super::schedule::{Schedule, Wake};
use super::session::{Regressed, Session};
use super::stale::{AgeLimit, Staleness};
use super::stats::LoopTimes;
use super::time::{Instant, Nanos};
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
use rt::ExitStatus;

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

/// What the loop counts, since it started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Control ticks executed.
    pub ticks: u64,
    /// Deadlines missed ([`Schedule::overruns`]).
    pub overruns: u64,
    /// Faults latched.
    pub faults: u64,
    /// Host stalls seen ([`Schedule::host_stalls`]): ticks the controller itself began or
    /// ran more than a control period late.
    pub host_stalls: u64,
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
    /// The tick index, deadlines, overruns and host stalls.
    pub(super) schedule: Schedule,
    /// How old a state may be.
    pub(super) age: AgeLimit,
    instance: u64,
    start: Instant,
    lifecycle: Lifecycle,
    ticks: u64,
    faults: u64,
    /// Freshness of the states ticked on.
    freshness: Freshness,
    pub(super) command_sequence: u64,
    /// The plant's session as its states tell it: the token, its holder, the newest
    /// sequence.
    session: Session,
    /// Why the state of the latched [`Fault::StaleState`] was stale.
    staleness: Option<Staleness>,
    /// Telemetry and histograms for monitors.
    outbox: Outbox,
    /// Loop timing histograms.
    pub times: LoopTimes,
    /// Table 1's figures of the run so far.
    pub tracking: TrackingStats,
    /// The live time series, if recording.
    pub recording: Option<Recording>,
    /// Goals given at run time (`super::goals`), if taken.
    goals: Option<GoalLoop<N>>,
    /// The plant's contact reports and `[control.contact]`'s policy.
    pub contact: ContactWatch,
}

/// What the loop publishes for monitors: telemetry by the wall clock, whatever the tick
/// rate (lockstep runs fast), each with the interval's histograms.
struct Outbox {
    period: Nanos,
    next: Instant,
    telemetry: Telemetry,
    snapshot: Box<HistogramSnapshot>,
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
        let start = Instant::now();
        let start_ns = start.as_ns();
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
            schedule: Schedule::new(
                cfg.timing,
                period,
                cfg.duration,
                cfg.spin,
                Nanos::from_ns((cfg.plant_timeout * 1e9) as u64),
            ),
            age: AgeLimit::new(Nanos::from_ns(
                (cfg.max_state_age_periods * period * 1e9) as u64,
            )),
            instance: telemetry.controller_instance,
            start,
            lifecycle: Lifecycle::WaitingForPlant,
            ticks: 0,
            faults: 0,
            freshness: Freshness::new(plant.sensor_rate_hz * period),
            command_sequence: 0,
            session: Session::new(plant_instance, ports.command_publisher_id()),
            staleness: None,
            outbox: Outbox {
                period: Nanos::from_ns((1e9 / cfg.telemetry_hz) as u64),
                next: start,
                telemetry,
                snapshot,
            },
            times: LoopTimes::new(start_ns),
            tracking: TrackingStats::new(2.0, f64::INFINITY),
            recording,
            goals: None,
            contact: ContactWatch::new(ContactPolicy::default(), period, &[]),
        }
    }

    /// The loop applying `policy` to the plant's contact reports ([`super::contact`]).
    #[must_use]
    pub fn with_contact(mut self, policy: ContactPolicy) -> Self {
        let mut velocity = [0.0; protocol::MAX_JOINTS];
        for (v, j) in velocity.iter_mut().zip(self.controller.chain().joints()) {
            *v = j.limits.velocity;
        }
        self.contact = ContactWatch::new(policy, self.schedule.period_s(), &velocity[..N]);
        self
    }

    /// The loop taking goals through `goals` (`super::goals`).
    #[must_use]
    pub fn with_goals(mut self, mut goals: GoalLoop<N>) -> Self {
        goals.introduce(self.instance, self.schedule.period_s());
        self.goals = Some(goals);
        self
    }

    /// The loop ended for `reason`: every live goal is aborted.
    pub fn finish_goals(&mut self, reason: &Stop) {
        let t = self.schedule.time_s();
        if let Some(g) = &mut self.goals {
            let fault = match reason {
                Stop::Fault(f) => Some(u32::from(f.code())),
                _ => None,
            };
            g.finish(t, fault);
        }
    }

    /// Ticks, overruns, faults and host stalls so far.
    #[must_use]
    pub fn counters(&self) -> Counters {
        Counters {
            ticks: self.ticks,
            overruns: self.schedule.overruns(),
            faults: self.faults,
            host_stalls: self.schedule.host_stalls(),
        }
    }

    /// Why the state of a latched stale-state fault was stale, and what to do.
    #[must_use]
    pub fn staleness(&self) -> Option<Staleness> {
        self.staleness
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
        self.command_sequence + 2 * self.outbox.telemetry.sequence
    }

    /// The goal desk's count over the run and its port error, if goals were taken.
    pub fn goal_summary(&mut self) -> Option<(GoalSummary, Option<&PortError>)> {
        self.goals.as_mut().map(GoalLoop::summary)
    }

    /// A stop for the signal or the end of the run, if either has come. A run whose
    /// duration ends before the plant ever obeyed it did not run: that end is the plant's
    /// refusal ([`Fault::PlantFault`]), not a success, however short the run.
    pub(super) fn check_stop(&mut self, stop: &core::sync::atomic::AtomicBool) -> Result<(), Stop> {
        if stop.load(core::sync::atomic::Ordering::Relaxed) {
            return Err(Stop::Signal);
        }
        if self.schedule.ended() {
            if matches!(
                self.lifecycle,
                Lifecycle::WaitingForPlant | Lifecycle::TakingOver
            ) {
                return Err(self.fault(Fault::PlantFault {
                    flags: self.session.plant_faults(),
                }));
            }
            return Err(Stop::Duration);
        }
        Ok(())
    }

    /// Checks a newly received state before it is used: its origin, its joint count, its
    /// sequence (growing; in lockstep a re-send repeats it: `Ok(false)`, skip it) and its
    /// clock (not from the future). `now` is when it was received.
    ///
    /// # Errors
    /// The [`Stop`] it calls for: another plant instance, another joint count, or a
    /// latched fault ([`Fault::StateSequence`], [`Fault::FutureState`]).
    pub(super) fn accept(&mut self, state: &wire::JointState, now: Instant) -> Result<bool, Stop> {
        if let Err(instance) = self.session.same_plant(state) {
            return Err(Stop::PlantRestarted { instance });
        }
        if state.joint_count as usize != N {
            return Err(Stop::PlantMismatch(Mismatch::StateJointCount {
                state: state.joint_count,
                described: N,
            }));
        }
        let lockstep = self.schedule.timing() == Timing::Lockstep;
        match self.session.take_sequence(state, lockstep) {
            Ok(true) => {}
            Ok(false) => return Ok(false),
            Err(Regressed { previous, got }) => {
                return Err(self.fault(Fault::StateSequence { previous, got }));
            }
        }
        // Both processes share CLOCK_MONOTONIC: a state stamped later than its receipt
        // (beyond the publish/receive race) comes from a clock that cannot be trusted.
        let (stamp, tolerance) = (
            Instant::from_ns(state.timestamp_ns),
            Nanos::from_ns(FUTURE_TOLERANCE_NS),
        );
        if stamp > now + tolerance {
            let now = Instant::now();
            if stamp > now + tolerance {
                return Err(self.fault(Fault::FutureState {
                    ahead_us: stamp.since(now).as_us(),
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
        let t = self.schedule.time_s();
        if let Some(r) = &mut self.recording {
            r.push_event(&Event::new(t, kind, text));
        }
    }

    /// Checks the state's freshness (its `age` at a tick the controller began `stalled`
    /// late), plausibility and the plant's flags and session; latches what is wrong (the
    /// step then returns it).
    fn check_state(&mut self, state: &wire::JointState, age: Nanos, stalled: Nanos) {
        // In lockstep the plant waits for each answer: wall-clock age means nothing there.
        if self.schedule.timing() != Timing::Lockstep
            && let Err(why) = self.age.judge(age, stalled)
        {
            if self.controller.fault().is_none() {
                self.staleness = Some(why);
            }
            self.controller.latch(Fault::StaleState {
                age_us: age.as_us(),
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
        match self.contact.on_state(state) {
            Some(Verdict::Fault(fault)) => self.controller.latch(fault),
            Some(Verdict::Warn { force_n, limit_n }) => self.note(
                EventKind::Contact,
                format_args!(
                    "contact force {force_n:.1} N above control.contact.max_force = {limit_n} N (action warn)"
                ),
            ),
            None => {}
        }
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

    /// The lifecycle's step on this state ([`Session::follow`]): the fault if the plant
    /// refuses us or obeys someone else.
    fn follow_session(&mut self, state: &wire::JointState) -> Option<Fault> {
        let (lifecycle, fault) = self.session.follow(
            self.lifecycle,
            state,
            self.command_sequence,
            self.schedule.period_s(),
        );
        self.lifecycle = lifecycle;
        fault
    }

    /// One control tick on `state`, woken as `wake` says (when, when it was due, how late
    /// the controller itself was).
    #[inline]
    pub fn tick(&mut self, state: &wire::JointState, wake: Wake) -> Result<(), Stop> {
        self.freshness.late += u64::from(wake.late);
        let before = self.lifecycle;
        let stamp = Instant::from_ns(state.timestamp_ns);
        let age = wake.at.since(stamp);
        self.check_state(state, age, wake.stalled);
        let measured = ArmState {
            q: SVector::from_column_slice(&state.q[..N]),
            qd: SVector::from_column_slice(&state.qd[..N]),
        };
        let t = self.schedule.time_s();
        if let Some(g) = &mut self.goals {
            g.before_step(&mut self.controller, t, &measured.q, wake.at.as_ns());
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
        let sent = Instant::now();
        if let Some(g) = &mut self.goals {
            g.after_command();
        }

        // In Metric::ALL's order.
        let commanded = Instant::from_ns(wire_cmd.timestamp_ns);
        let times = [
            wake.lateness().as_ns(),
            commanded.since(wake.at).as_ns(),
            age.as_ns(),
            commanded.since(stamp).as_ns(),
        ];
        for (m, ns) in Metric::ALL.into_iter().zip(times) {
            self.times.record(m, ns);
        }
        self.ticks += 1;
        self.freshness.ticked_on(
            state.sequence,
            state.status.contains(StatusFlags::COMMAND_HELD),
        );
        self.outbox.telemetry.last_state_sequence = state.sequence;
        self.outbox.telemetry.last_command_sequence = self.command_sequence;
        match &command {
            Ok(c) => self.account(t, state.sequence, &measured, c, times),
            Err(f) => {
                self.lifecycle = Lifecycle::Faulted;
                self.faults += 1;
                match (f, self.staleness) {
                    (Fault::StaleState { .. }, Some(why)) => {
                        self.note(EventKind::Fault, format_args!("{f}: {}", why.cause()));
                    }
                    _ => self.note(EventKind::Fault, format_args!("{f}")),
                }
                self.publish_telemetry(sent, Some(*f))?;
                return Err(Stop::Fault(*f));
            }
        }
        // Telemetry by the wall clock, whatever the mode's tick rate (lockstep runs fast).
        if sent >= self.outbox.next {
            self.outbox.next = sent + self.outbox.period;
            self.publish_telemetry(sent, None)?;
        }
        self.schedule.count_tick();
        Ok(())
    }

    /// The wire command of this tick's step result, answering state `state_sequence`.
    fn command(&mut self, state_sequence: u64, step: &Result<Command<N>, Fault>) -> TorqueCommand {
        let mut cmd = TorqueCommand::zeroed();
        self.command_sequence += 1;
        cmd.sequence = self.command_sequence;
        cmd.state_sequence = state_sequence;
        cmd.controller_instance = self.instance;
        cmd.session = self.session.token();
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
        cmd.timestamp_ns = Instant::now().as_ns();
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
        let telemetry = &mut self.outbox.telemetry;
        telemetry.position_error_m = pos;
        telemetry.orientation_error_rad = orient;
        let pd = model::udq::position(&c.reference.pose);
        let pc = model::udq::position(&c.pose);
        telemetry.tip_position_desired_m = [pd.x, pd.y, pd.z];
        telemetry.tip_position_actual_m = [pc.x, pc.y, pc.z];
        telemetry.tip_orientation_desired = wire_quaternion(&c.reference.pose);
        telemetry.tip_orientation_actual = wire_quaternion(&c.pose);
        self.contact.on_command(c.saturated != 0);
        if let Some(r) = &mut self.recording {
            let mut row = c.to_row(t, state_sequence, measured);
            row.times_ns = times;
            row.contact = self.contact.in_contact;
            row.contact_force = self.contact.force_n;
            r.push(&row);
        }
    }

    /// Publishes telemetry stamped `now` and the interval's histograms.
    ///
    /// # Errors
    /// [`PortError`].
    pub fn publish_telemetry(
        &mut self,
        now: Instant,
        fault: Option<Fault>,
    ) -> Result<(), PortError> {
        let Outbox {
            telemetry: t,
            snapshot,
            ..
        } = &mut self.outbox;
        t.sequence += 1;
        t.timestamp_ns = now.as_ns();
        t.ticks = self.ticks;
        t.overruns = self.schedule.overruns();
        t.late_states = self.freshness.late;
        t.reused_states = self.freshness.reused;
        t.skipped_states = self.freshness.skipped;
        t.host_stalls = self.schedule.host_stalls();
        t.fault_count = self.faults;
        t.contact_ticks = self.contact.ticks;
        t.contact_force_n = self.contact.force_n;
        t.max_contact_force_n = self.contact.max_force_n;
        if let Some(f) = fault.or(self.controller.fault()) {
            t.fault_code = f.code().into();
            t.faulted = 1;
        }
        t.wake_lateness = self.times.stats(Metric::WakeLateness);
        t.compute_time = self.times.stats(Metric::ComputeTime);
        t.state_age = self.times.stats(Metric::StateAge);
        t.state_to_torque = self.times.stats(Metric::StateToTorque);
        snapshot.sequence = t.sequence;
        self.times.take_interval(snapshot, now.as_ns());
        if let Some(r) = &mut self.recording {
            r.push_telemetry(t);
        }
        self.ports.send_telemetry(t)?;
        self.ports.send_histograms(snapshot)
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
        cmd.state_sequence = self.outbox.telemetry.last_state_sequence;
        cmd.controller_instance = self.instance;
        cmd.session = self.session.token();
        cmd.joint_count = N as u32;
        cmd.set_mode(mode);
        cmd.timestamp_ns = Instant::now().as_ns();
        self.ports.send_command(&cmd)?;
        self.publish_telemetry(Instant::now(), None)
    }

    /// `stop` as the run's end: a stale-state fault of a plant whose notifier is gone (it
    /// exited or was killed) is the plant's loss, exit status 4. A dead plant's notifier
    /// reports only once dead nodes are cleaned up, which allocates (about 85 µs): this
    /// asks once, after the loop, never in a tick.
    #[must_use]
    pub fn check_plant_lost(&self, stop: Stop) -> Stop {
        if !matches!(stop, Stop::Fault(Fault::StaleState { .. })) {
            return stop;
        }
        self.ports.clean_up_dead_nodes();
        match self.ports.state_events() {
            Ok(events) if events.peer_gone => Stop::PlantLost(PlantLoss::NotifierGone),
            Ok(_) => stop,
            Err(e) => Stop::Ipc(e),
        }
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
        let end = Instant::now() + Nanos::from_ns(DELIVERY_WAIT_NS);
        let sent = self.command_sequence;
        loop {
            if let Some(s) = self.ports.newest_state()?
                && (s.last_command_sequence >= sent
                    || s.foreign_commands > self.session.foreign_commands())
            {
                return Ok(());
            }
            let left = end.since(Instant::now());
            if left == Nanos::ZERO {
                return Ok(());
            }
            self.ports.wait_state_events(left.into())?;
        }
    }

    /// Seconds since the loop started.
    #[must_use]
    pub fn uptime(&self) -> f64 {
        Instant::now().since(self.start).as_secs_f64()
    }
}

/// The rotation of `pose` as the wire's unit quaternion (w, x, y, z), the sign with w ≥ 0
/// (`q` and `−q` are the same rotation; `GoalPose::orientation`'s convention).
fn wire_quaternion(pose: &model::udq::Pose) -> [f64; 4] {
    model::udq::wxyz(&model::udq::canonical(pose).rotation())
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

    #[test]
    fn a_pose_s_quaternion_goes_out_with_w_at_least_0() {
        use model::udq::{Pose, from_position_rotation};
        use nalgebra::{UnitQuaternion, Vector3};
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
        let x = from_position_rotation(Vector3::new(0.1, 0.2, 0.3), r);
        let negated = Pose::new_unchecked(-x.into_inner());
        let (c, s) = (0.25f64.cos(), 0.25f64.sin());
        for pose in [x, negated] {
            let q = super::wire_quaternion(&pose);
            assert!(
                (q[0] - c).abs() < 1e-15 && (q[3] - s).abs() < 1e-15,
                "{q:?}"
            );
            assert_eq!((q[1], q[2]), (0.0, 0.0));
        }
    }
}
