//! The control loop around the pure [`Controller::step`]: take the newest state, check it,
//! step, publish the torque, record the timings; clocked by the controller (absolute
//! deadlines), by the plant (a wake-up per state) or in lockstep. Nothing in a tick
//! allocates, logs or waits for a subscriber.

use super::config::{DaemonConfig, Timing};
use super::ipc::{IpcError, Ports};
use super::record::Recorder;
use super::stats::{LoopTimes, TrackingStats};
use crate::fault::Fault;
use crate::rt::{monotonic_ns, sleep_until_ns};
use crate::step::{Controller, JointState};
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use nalgebra::SVector;
use protocol::controller_to_monitor::{
    ControlLaw, HistogramSnapshot, Metric, Telemetry, TimingMode,
};
use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::plant_to_controller::{self as wire, StatusFlags};

/// How long after the plant's sensor instant the controller-clocked loop wakes [ns]
/// (at most half a period): room for the plant's own wake-up jitter.
const SENSOR_PHASE_NS: u64 = 300_000;

/// Why the loop ended.
#[derive(Debug)]
pub enum Stop {
    /// SIGINT or SIGTERM.
    Signal,
    /// The configured duration was reached.
    Duration,
    /// A control fault latched.
    Fault(Fault),
    /// The plant went away.
    PlantLost(String),
    /// iceoryx2 failed.
    Ipc(IpcError),
}

impl From<IpcError> for Stop {
    fn from(e: IpcError) -> Self {
        Self::Ipc(e)
    }
}

/// The loop's state between ticks.
pub struct Loop<'a, const N: usize> {
    ports: &'a Ports,
    controller: Controller<N>,
    period: f64,
    period_ns: u64,
    max_age_ns: u64,
    plant_timeout_ns: u64,
    instance: u64,
    plant_instance: u64,
    timing: Timing,
    start_ns: u64,
    /// Deadline index: t = k·T.
    k: u64,
    max_k: Option<u64>,
    ticks: u64,
    overruns: u64,
    faults: u64,
    command_sequence: u64,
    plant_took_over: bool,
    telemetry_period_ns: u64,
    next_telemetry_ns: u64,
    telemetry: Telemetry,
    snapshot: Box<HistogramSnapshot>,
    /// Loop timing histograms.
    pub times: LoopTimes,
    /// Tracking-error statistics.
    pub tracking: TrackingStats,
    /// The optional time series.
    pub recorder: Option<Recorder<N>>,
}

impl<'a, const N: usize> Loop<'a, N> {
    /// A loop for `controller` at `period` [s] talking to the plant `plant_instance`
    /// through `ports`.
    pub fn new(
        cfg: &DaemonConfig,
        ports: &'a Ports,
        controller: Controller<N>,
        period: f64,
        plant_instance: u64,
    ) -> Self {
        const {
            assert!(
                N <= protocol::MAX_JOINTS,
                "more joints than the wire carries"
            )
        };
        let start_ns = monotonic_ns();
        let period_ns = (period * 1e9).round() as u64;
        let rate = 1.0 / period;
        let max_k = cfg.duration.map(|d| (d / period).round() as u64);
        let mut telemetry = Telemetry::zeroed();
        telemetry.controller_instance = start_ns ^ (u64::from(std::process::id()) << 32) | 1;
        telemetry.controller_start_ns = start_ns;
        telemetry.plant_instance = plant_instance;
        telemetry.control_rate_hz = rate;
        telemetry.timing_mode = match cfg.timing {
            Timing::Controller => TimingMode::ControllerClocked,
            Timing::Plant => TimingMode::PlantClocked,
            Timing::Lockstep => TimingMode::Lockstep,
        }
        .into();
        telemetry.law = match controller.settings().law {
            crate::law::Law::Coupled(_) => ControlLaw::Coupled,
            crate::law::Law::Decoupled(_) => ControlLaw::Decoupled,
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
            instance: telemetry.controller_instance,
            plant_instance,
            timing: cfg.timing,
            start_ns,
            k: 0,
            max_k,
            ticks: 0,
            overruns: 0,
            faults: 0,
            command_sequence: 0,
            plant_took_over: false,
            telemetry_period_ns: (1e9 / cfg.telemetry_hz) as u64,
            next_telemetry_ns: start_ns,
            telemetry,
            snapshot,
            times: LoopTimes::new(start_ns),
            tracking: TrackingStats::new(2.0),
            recorder: cfg.record.as_ref().map(|_| {
                Recorder::with_capacity(max_k.map_or(60.0 * rate, |k| k as f64 + 1.0) as usize)
            }),
        }
    }

    /// Ticks, overruns, faults.
    #[must_use]
    pub fn counters(&self) -> (u64, u64, u64) {
        (self.ticks, self.overruns, self.faults)
    }

    /// Samples published so far: torque commands, telemetry and histogram snapshots.
    #[must_use]
    pub fn samples_sent(&self) -> u64 {
        self.command_sequence + 2 * self.telemetry.sequence
    }

    /// Runs until a stop: deadlines (controller-clocked) or one tick per new state.
    pub fn run(&mut self, timing: Timing, stop: &AtomicBool) -> Stop {
        let result = match timing {
            Timing::Controller => self.run_clocked(stop),
            Timing::Plant | Timing::Lockstep => self.run_on_states(stop),
        };
        match result {
            Ok(never) => match never {},
            Err(stop) => stop,
        }
    }

    fn run_clocked(&mut self, stop: &AtomicBool) -> Result<core::convert::Infallible, Stop> {
        let mut state = self.first_state(stop)?;
        // Both processes share CLOCK_MONOTONIC: put the deadlines just after the plant's
        // sensor instants, so each tick finds a state a fraction of a period old.
        let now = monotonic_ns();
        let behind = (now.saturating_sub(state.timestamp_ns) / self.period_ns + 1) * self.period_ns;
        let mut deadline = state.timestamp_ns + behind + SENSOR_PHASE_NS.min(self.period_ns / 2);
        loop {
            self.check_stop(stop)?;
            sleep_until_ns(deadline);
            let mut wake = monotonic_ns();
            let lateness = wake.saturating_sub(deadline);
            if self.ports.state_events()?.peer_gone {
                return Err(Stop::PlantLost(
                    "the plant's joint-state notifier is gone".into(),
                ));
            }
            if let Some(s) = self.ports.newest_state()? {
                state = s;
            }
            if wake.saturating_sub(state.timestamp_ns) > self.max_age_ns {
                // A stall of the whole machine makes every state old at once: give the plant
                // one period to publish a fresh one before calling it stale.
                let _ = self
                    .ports
                    .wait_state_events(Duration::from_nanos(self.period_ns))?;
                if let Some(s) = self.ports.newest_state()? {
                    state = s;
                }
                wake = monotonic_ns();
            }
            self.tick(&state, wake, lateness)?;
            // Count the deadlines this tick ran past and skip them; t keeps real time.
            let done = monotonic_ns();
            deadline += self.period_ns;
            // Follow the plant's sensor phase (it may shift after a stall): move the next
            // deadline by an eighth of the phase error, at most a twentieth of a period.
            let age = wake.saturating_sub(state.timestamp_ns) as i64;
            if age < self.period_ns as i64 {
                let phase = SENSOR_PHASE_NS.min(self.period_ns / 2) as i64;
                let limit = (self.period_ns / 20) as i64;
                deadline = deadline.saturating_add_signed(((phase - age) / 8).clamp(-limit, limit));
            }
            if done > deadline {
                let missed = (done - deadline) / self.period_ns + 1;
                self.overruns += missed;
                self.k += missed;
                deadline += missed * self.period_ns;
            }
        }
    }

    fn run_on_states(&mut self, stop: &AtomicBool) -> Result<core::convert::Infallible, Stop> {
        let mut silent_since = monotonic_ns();
        let mut answered = 0;
        if self.timing == Timing::Plant {
            // States that came in during the handshake are old by now: wait for the next.
            let _ = self.ports.newest_state()?;
        }
        loop {
            self.check_stop(stop)?;
            let events = self.ports.wait_state_events(Duration::from_millis(50))?;
            if events.peer_gone {
                return Err(Stop::PlantLost(
                    "the plant's joint-state notifier is gone".into(),
                ));
            }
            let Some(state) = self.ports.newest_state()? else {
                // A wake-up without a new state is common (a late notification of a state
                // already taken). Only a plant that answered and then fell silent for ten
                // periods is worth the dead-node clean-up (which allocates, and lets a
                // killed plant's notifier report dead); before the first state (lockstep
                // re-sends one published before we connected) the timeout alone counts.
                let silent = monotonic_ns() - silent_since;
                if silent > 10 * self.period_ns && self.command_sequence > 0 {
                    self.ports.clean_up_dead_nodes();
                }
                if silent > self.plant_timeout_ns {
                    return Err(Stop::PlantLost(format!(
                        "no joint state for {:.3} s",
                        silent as f64 * 1e-9
                    )));
                }
                continue;
            };
            if state.sequence == answered && state.plant_instance == self.plant_instance {
                continue; // the same state republished: it has its answer
            }
            answered = state.sequence;
            let wake = monotonic_ns();
            silent_since = wake;
            self.tick(&state, wake, wake.saturating_sub(state.timestamp_ns))?;
            if monotonic_ns() - wake > self.period_ns {
                self.overruns += 1;
            }
        }
    }

    /// Waits for the plant's first state after the handshake.
    fn first_state(&mut self, stop: &AtomicBool) -> Result<wire::JointState, Stop> {
        let start = monotonic_ns();
        loop {
            self.check_stop(stop)?;
            if let Some(s) = self.ports.newest_state()? {
                return Ok(s);
            }
            if monotonic_ns() - start > self.plant_timeout_ns {
                return Err(Stop::PlantLost("the plant published no joint state".into()));
            }
            let _ = self.ports.wait_state_events(Duration::from_millis(10))?;
        }
    }

    fn check_stop(&self, stop: &AtomicBool) -> Result<(), Stop> {
        if stop.load(Ordering::Relaxed) {
            return Err(Stop::Signal);
        }
        if self.max_k.is_some_and(|m| self.k > m) {
            return Err(Stop::Duration);
        }
        Ok(())
    }

    /// Checks the state's freshness, origin and the plant's flags; latches what is wrong.
    fn check_state(&mut self, state: &wire::JointState, age_ns: u64) -> Result<(), Stop> {
        if state.plant_instance != self.plant_instance {
            return Err(Stop::PlantLost(
                "a different plant instance is publishing (restarted?)".into(),
            ));
        }
        if state.joint_count as usize != N {
            return Err(Stop::PlantLost(format!(
                "the plant's state has {} joints, its description {N}",
                state.joint_count
            )));
        }
        // In lockstep the plant waits for each answer: wall-clock age means nothing there.
        if age_ns > self.max_age_ns && self.timing != Timing::Lockstep {
            // Dead or just late? A dead plant's notifier reports once dead nodes are cleaned.
            self.ports.clean_up_dead_nodes();
            if self.ports.state_events()?.peer_gone {
                return Err(Stop::PlantLost("the plant process is gone".into()));
            }
            self.controller.latch(Fault::StaleState {
                age_us: age_ns / 1000,
            });
        }
        // The plant leaves its safe state on our first commands; back in it later, or
        // still in it after a second of commands, it is refusing us.
        let safe = state.status.contains(StatusFlags::SAFE_STATE);
        if !self.plant_took_over && !safe && self.command_sequence > 0 {
            self.plant_took_over = true;
        } else if (self.plant_took_over && (safe || !state.faults.is_empty()))
            || (!self.plant_took_over && self.command_sequence as f64 * self.period > 1.0)
        {
            self.controller.latch(Fault::PlantFault {
                flags: state.faults.bits(),
            });
        }
        Ok(())
    }

    /// One control tick on `state`, woken at `wake` [ns] `lateness` [ns] after its due time.
    #[inline]
    pub fn tick(&mut self, state: &wire::JointState, wake: u64, lateness: u64) -> Result<(), Stop> {
        let age = wake.saturating_sub(state.timestamp_ns);
        self.check_state(state, age)?;
        let measured = JointState {
            q: SVector::from_column_slice(&state.q[..N]),
            qd: SVector::from_column_slice(&state.qd[..N]),
        };
        let t = self.k as f64 * self.period;
        let command = self.controller.step(&measured, t);
        let mut wire_cmd = TorqueCommand::zeroed();
        self.command_sequence += 1;
        wire_cmd.sequence = self.command_sequence;
        wire_cmd.state_sequence = state.sequence;
        wire_cmd.controller_instance = self.instance;
        wire_cmd.joint_count = N as u32;
        let fault = match &command {
            Ok(c) => {
                wire_cmd.tau[..N].copy_from_slice(c.tau.as_slice());
                wire_cmd.set_mode(Mode::Torque);
                // Ask the plant to leave its safe state only while taking over: a plant that
                // falls back into it later stays there (and that is a fault here).
                if !self.plant_took_over {
                    wire_cmd.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
                }
                None
            }
            Err(f) => {
                wire_cmd.set_mode(Mode::SafeStop);
                Some(*f)
            }
        };
        wire_cmd.timestamp_ns = monotonic_ns();
        self.ports.send_command(&wire_cmd)?;
        let sent = monotonic_ns();

        self.times.record(Metric::WakeLateness, lateness);
        self.times
            .record(Metric::ComputeTime, wire_cmd.timestamp_ns - wake);
        self.times.record(Metric::StateAge, age);
        self.times.record(
            Metric::StateToTorque,
            wire_cmd.timestamp_ns.saturating_sub(state.timestamp_ns),
        );
        self.ticks += 1;
        self.telemetry.last_state_sequence = state.sequence;
        self.telemetry.last_command_sequence = self.command_sequence;
        if let Ok(c) = &command {
            let (pos, orient) = (c.tracking.position_norm(), c.tracking.orientation_angle());
            let max_tau = c.tau.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            self.tracking.add(t, pos, orient, max_tau, c.saturated != 0);
            self.telemetry.position_error_m = pos;
            self.telemetry.orientation_error_rad = orient;
            let pd = crate::udq::position(&c.reference.pose);
            let pc = crate::udq::position(&c.pose);
            self.telemetry.tip_position_desired_m = [pd.x, pd.y, pd.z];
            self.telemetry.tip_position_actual_m = [pc.x, pc.y, pc.z];
            if let Some(r) = &mut self.recorder {
                r.push(t, state.sequence, &measured, c);
            }
        }
        if let Some(f) = fault {
            self.faults += 1;
            self.publish_telemetry(sent, Some(f))?;
            return Err(Stop::Fault(f));
        }
        // Telemetry by the wall clock, whatever the mode's tick rate (lockstep runs fast).
        if sent >= self.next_telemetry_ns {
            self.next_telemetry_ns = sent + self.telemetry_period_ns;
            self.publish_telemetry(sent, None)?;
        }
        self.k += 1;
        Ok(())
    }

    /// Publishes telemetry and the interval's histograms.
    pub fn publish_telemetry(&mut self, now: u64, fault: Option<Fault>) -> Result<(), IpcError> {
        let t = &mut self.telemetry;
        t.sequence += 1;
        t.timestamp_ns = now;
        t.ticks = self.ticks;
        t.overruns = self.overruns;
        t.fault_count = self.faults;
        if let Some(f) = fault.or(self.controller.fault()) {
            t.fault_code = f.code();
            t.faulted = 1;
        }
        t.wake_lateness = self.times.stats(Metric::WakeLateness);
        t.compute_time = self.times.stats(Metric::ComputeTime);
        t.state_age = self.times.stats(Metric::StateAge);
        t.state_to_torque = self.times.stats(Metric::StateToTorque);
        self.snapshot.sequence = t.sequence;
        self.times.take_interval(&mut self.snapshot, now);
        self.ports.send_telemetry(&self.telemetry, &self.snapshot)
    }

    /// Sends one last command in `mode` (hold or safe stop) answering the newest state.
    pub fn send_final(&mut self, mode: Mode) -> Result<(), IpcError> {
        let mut cmd = TorqueCommand::zeroed();
        self.command_sequence += 1;
        cmd.sequence = self.command_sequence;
        cmd.state_sequence = self.telemetry.last_state_sequence;
        cmd.controller_instance = self.instance;
        cmd.joint_count = N as u32;
        cmd.set_mode(mode);
        cmd.timestamp_ns = monotonic_ns();
        self.ports.send_command(&cmd)?;
        self.publish_telemetry(monotonic_ns(), None)
    }

    /// Seconds since the loop started.
    #[must_use]
    pub fn uptime(&self) -> f64 {
        (monotonic_ns() - self.start_ns) as f64 * 1e-9
    }
}
