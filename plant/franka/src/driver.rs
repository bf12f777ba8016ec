//! A Franka arm over the Franka Control Interface (franka-rs) as a [`Driver`]: the robot
//! side of `rac-franka-bridge`. The protocol side (iceoryx2, handshake, watchdog, safe-state
//! rules, the robot-clocked loop) is [`plant::endpoint`], the same as every plant's.
//!
//! ```text
//!  robot ──UDP state, 1 kHz──▶ wait_sample (read_once) ─▶ read ─▶ publish ─┐ endpoint loop,
//!                                                                         │ ≤ ½ ms for the
//!  robot ◀──UDP torque, once per state── write (write_once) ◀── answer ◀───┘ answer
//!                     └── or, if no answer came: the held τ, sent by the next wait_sample
//! ```
//!
//! One thread, no copies: [`Driver::wait_sample`] blocks in franka-rs' `read_once` until the
//! robot's next state (the robot sets the clock), [`Driver::read`] hands it to the
//! protocol side, which publishes it and waits up to half an FCI cycle for the controller's
//! answer; [`Driver::write`] sends that answer at once with `write_once`. **Exactly one
//! torque goes out per robot state**: the first one written after the state; if none was
//! written (a controller at 200 Hz, a late answer, a dead controller), the next
//! `wait_sample` sends the last controller torque again (zero-order hold, gravity term
//! re-evaluated at the new q) before it waits, so no FCI cycle goes unanswered because of
//! the controller. The hold lasts until the protocol side's watchdog
//! ([`BridgeFile::watchdog_s`]) puts the driver in its safe mode.
//!
//! - **Gravity once**: the robot adds its own gravity compensation in torque mode; the
//!   controller's τ includes G(q) of its model, so the bridge sends τ − G_model(q), G_model
//!   from the scenario's chain at the state's q (the Baxter bridge's `firmware` choice).
//! - **Franka's rules**: each torque is low-pass filtered and rate limited against the
//!   robot's last `tau_J_d` as libfranka's torque callback loop does ([`Shaping`]), clamped
//!   to the chain's effort limits, and checked finite; collision thresholds are set at
//!   connection ([`Collision`]).
//! - **Safe state** ([`SafeMode::Hold`]): the torque motion is finished (the last torque
//!   sent with `torque_command_finished`); the robot then idles, holding its pose with its
//!   own joint controller, independently of this process. States keep coming (non-motion
//!   `read_once`), so the controller keeps seeing the arm.
//! - **The robot's errors** end the motion in the robot (a reflex): `read_once` fails with
//!   the robot's error flags, which become [`DriverFault::Hardware`] codes ([`fault`]),
//!   logged by name; no torque is sent after it (the protocol side latches the fault). Error
//!   recovery (`automatic_error_recovery`) only with [`Options::recover_errors`].
//! - **Start**: torque mode only within `start_tolerance_rad` of the scenario's q₀;
//!   [`FrankaDriver::move_to`] gets there with the robot's joint-position motion generator.
//!
//! Lost robot: franka-rs' `read_once` waits up to its fixed 1 s UDP timeout (there is no
//! API to shorten it), so a dead robot is reported `robot_lost` about 1 s after its last
//! state, not after the protocol side's ten periods. Every call that waits for the robot's
//! TCP answer (franka-rs bounds none of them) runs under the [`Guard`]: cut at
//! `response_timeout_s` (or a stop signal), it ends with the robot lost and a message naming
//! the call.
//!
//! The [`Robot`] is leaked (one per process, for the life of the process): franka-rs'
//! torque handle borrows it, and the driver owns both.

use crate::config::{BridgeFile, Collision, JOINTS, Shaping};
use crate::fault::{self, code};
use crate::guard::{Call, Cut, Guard};
use core::time::Duration;
use franka::{
    ActiveTorqueControl, ControllerMode, Errors, FrankaError, JointPositions, RealtimeConfig,
    Robot, RobotMode, RobotState, Torques,
};
use hdrhistogram::Histogram;
use model::{ArmState, Chain};
use nalgebra::SVector;
use plant::driver::{Clocking, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode};
use plant::safe::EffortLimits;
use plant::stats::Percentiles;
use rt::monotonic_ns;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

type Vec7 = SVector<f64, JOINTS>;

/// How the driver connects and behaves beyond the settings file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Options {
    /// franka-rs' real-time policy: `Enforce` (libfranka's default; needs a real-time
    /// kernel) or `Ignore`.
    pub realtime: RealtimeConfig,
    /// Call the robot's `automatic_error_recovery` when it is in `Reflex` at start or when
    /// torque mode is requested. Off: a robot in `Reflex` is refused.
    pub recover_errors: bool,
    /// While nothing listens at the address (connection refused or timed out) or it does
    /// not answer the handshake, try again for this long: a simulator still starting, a
    /// robot still booting. Zero: fail at once.
    pub wait_for_robot: Duration,
}

/// Why the bridge cannot start.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Nothing listens at the address (the connection was refused).
    #[error(
        "nothing listens at {robot} (FCI's TCP port {port}: connection refused): check the address (`robot` in the bridge settings, or --robot), that the robot is switched on and FCI is activated in Desk; for franky-sim, that it runs with --hostname at that address"
    )]
    NothingListens {
        /// The address.
        robot: String,
        /// Its FCI port.
        port: u16,
    },
    /// No TCP answer at all within franka-rs' 1 s connect timeout.
    #[error(
        "no TCP answer from {robot} (port {port}) within 1 s (connection timed out): check the network: the cable to the control box (not the arm's base), the workstation's static address in the robot's subnet, `ping` of the robot"
    )]
    Unreachable {
        /// The address.
        robot: String,
        /// Its FCI port.
        port: u16,
    },
    /// The robot did not answer a command within its bound (the guard cut the wait).
    #[error(
        "{robot} (port {port}) did not answer {what} within {bound_s} s: check that a Franka robot with FCI activated in Desk (or franky-sim) serves that address, not another program on that port, and that nothing else holds its FCI session"
    )]
    NoAnswer {
        /// The address.
        robot: String,
        /// Its FCI port.
        port: u16,
        /// What was waited for.
        what: &'static str,
        /// The bound [s] (`response_timeout_s`, or the move's duration and that).
        bound_s: f64,
    },
    /// A stop signal came while waiting for the robot (a clean stop).
    #[error("stopped by a signal while waiting for {what}")]
    Stopped {
        /// What was waited for.
        what: &'static str,
    },
    /// The connection failed otherwise, or the robot speaks another FCI version.
    #[error("connect to the robot at {robot}: {error}")]
    Connect {
        /// The address.
        robot: String,
        /// franka-rs' error.
        error: FrankaError,
    },
    /// A command at start failed.
    #[error("{what}: {error}")]
    Command {
        /// Which.
        what: &'static str,
        /// franka-rs' error.
        error: FrankaError,
    },
    /// The robot is in an error state and recovery was not requested.
    #[error(
        "the robot is in {mode:?} mode with errors {errors:?}: clear it in Desk, or start the bridge with --recover-errors"
    )]
    InError {
        /// Its mode.
        mode: RobotMode,
        /// Its current error flags.
        errors: Vec<&'static str>,
    },
    /// `--move-to-start` did not get there.
    #[error("move to start: {0}")]
    Move(String),
    /// The guard's thread cannot be started.
    #[error("cannot start the thread that bounds the waits on the robot: {0}")]
    Guard(std::io::Error),
}

/// How the robot was lost during the run.
#[derive(Clone, Debug, PartialEq)]
pub enum Loss {
    /// franka-rs reported the connection gone: no state within its 1 s UDP timeout, or the
    /// TCP connection closed (its message).
    Connection(String),
    /// The robot did not answer a command within its bound; the bridge closed the
    /// connection.
    NoAnswer {
        /// What was waited for.
        what: &'static str,
        /// The bound [s].
        bound_s: f64,
    },
    /// A stop signal ended a wait for the robot; the bridge closed the connection.
    Stopped {
        /// What was waited for.
        what: &'static str,
    },
}

impl core::fmt::Display for Loss {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Connection(e) => write!(
                f,
                "the FCI connection is gone ({e}): no state within franka-rs' 1 s UDP timeout, or the robot closed the connection"
            ),
            Self::NoAnswer { what, bound_s } => write!(
                f,
                "no answer to {what} within {bound_s} s; the bridge closed the FCI connection"
            ),
            Self::Stopped { what } => write!(
                f,
                "a stop signal ended the wait for {what}; the bridge closed the FCI connection"
            ),
        }
    }
}

/// What the FCI side saw over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FciStats {
    /// Robot states received (in and out of torque mode).
    pub states: u64,
    /// Robot cycles whose state never reached the bridge (gaps in the robot's time while
    /// in torque mode): the robot got no command for them.
    pub missed_cycles: u64,
    /// Torque-mode cycles answered with the controller's fresh torque.
    pub fresh: u64,
    /// Torque-mode cycles answered with the held torque.
    pub held: u64,
    /// State received (`read_once` returned) → fresh torque sent (`write_once` returned).
    pub state_to_fresh_torque: Percentiles,
    /// State received → held torque sent.
    pub state_to_held_torque: Percentiles,
}

/// The newest robot state, what the loop needs of it.
#[derive(Clone, Copy, Debug)]
struct Sample {
    q: [f64; JOINTS],
    dq: [f64; JOINTS],
    tau_j: [f64; JOINTS],
    tau_j_d: [f64; JOINTS],
    /// Robot time [ms].
    time_ms: u64,
    /// When `read_once` returned (CLOCK_MONOTONIC) [ns].
    rx_ns: u64,
    /// The robot's mode and current error flags.
    mode: RobotMode,
    errors: Errors,
}

impl Sample {
    fn of(s: &RobotState, rx_ns: u64) -> Self {
        Self {
            q: s.q,
            dq: s.dq,
            tau_j: s.tau_J,
            tau_j_d: s.tau_J_d,
            time_ms: s.time.as_millis(),
            rx_ns,
            mode: s.robot_mode,
            errors: s.current_errors,
        }
    }
}

/// A Franka arm over FCI ([`Clocking::Robot`] at 1 kHz).
pub struct FrankaDriver {
    robot: &'static Robot,
    control: Option<ActiveTorqueControl<'static>>,
    info: DriverInfo<JOINTS>,
    chain: Chain<JOINTS>,
    q0: Vec7,
    start_tolerance: f64,
    shaping: Shaping,
    options: Options,
    last: Sample,
    /// A torque went out for `last` (or none is due).
    answered: bool,
    /// `last` came within the running torque motion (its time gap to the next counts).
    in_motion: bool,
    /// The controller's τ, held.
    tau: Vec7,
    /// G_model(q) at `last.q`.
    g: Vec7,
    /// The torque sent last [N·m] (after gravity removal and shaping).
    sent: [f64; JOINTS],
    effort: EffortLimits<JOINTS>,
    stats: FciStats,
    fresh_hist: Histogram<u64>,
    held_hist: Histogram<u64>,
    /// The FCI connection is gone, and why (franka-rs cannot reconnect a `Robot`).
    lost: Option<Loss>,
    /// Bounds the waits on the robot's answers.
    guard: Guard,
    /// The robot's address (`robot` of the settings), for messages.
    address: String,
    /// `response_timeout_s`.
    response: Duration,
    /// Set when the robot is lost, to end the loop.
    stop_on_loss: Option<Arc<AtomicBool>>,
    /// Requests for torque mode refused (logged the first time and every 1000th: a
    /// controller may ask again every cycle).
    refusals: u64,
}

impl FrankaDriver {
    /// Connects to the robot at `cfg.robot`, sets its collision thresholds, reads its
    /// state and, if it is in `Reflex` and `options.recover_errors`, recovers it. The
    /// driver starts in its safe mode (the robot idle, holding).
    ///
    /// `chain` is the controller's model (joint names, limits, G(q)), `q0` the scenario's
    /// start configuration.
    ///
    /// # Errors
    /// [`BridgeError`] if the robot cannot be reached or refuses.
    pub fn connect(
        cfg: &BridgeFile,
        options: Options,
        chain: Chain<JOINTS>,
        joint_names: &[String],
        q0: Vec7,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, BridgeError> {
        let stop_flag: &AtomicBool = &stop;
        let guard = Guard::start(&cfg.robot, Arc::clone(&stop)).map_err(BridgeError::Guard)?;
        let response = Duration::from_secs_f64(cfg.response_timeout_s);
        tracing::info!(
            robot = %cfg.robot,
            port = guard.port(),
            response_timeout_s = cfg.response_timeout_s,
            "connecting to the robot (FCI)"
        );
        let first = monotonic_ns();
        let mut retrying = false;
        let robot = loop {
            let attempt = guard
                .call(Call::Connect, QUICK, response, || {
                    Robot::new(&cfg.robot, options.realtime)
                })
                .map_err(|cut| no_answer(cfg, &guard, Call::Connect, cut))?
                .map_err(|error| connect_error(cfg, &guard, error));
            match attempt {
                // Not there yet (or, starting, not answering yet): again, within the wait.
                Err(
                    e @ (BridgeError::NothingListens { .. }
                    | BridgeError::Unreachable { .. }
                    | BridgeError::NoAnswer { .. }),
                ) if Duration::from_nanos(monotonic_ns() - first) < options.wait_for_robot => {
                    if !retrying {
                        retrying = true;
                        tracing::info!(
                            wait_for_robot_s = options.wait_for_robot.as_secs_f64(),
                            "{e}; trying again every 0.5 s (--wait-for-robot)"
                        );
                    }
                    if !rt::clock::sleep_until_ns_or_stop(monotonic_ns() + RETRY_NS, stop_flag) {
                        return Err(BridgeError::Stopped {
                            what: Call::Connect.what(),
                        });
                    }
                }
                attempt => break attempt?,
            }
        };
        let robot: &'static Robot = Box::leak(Box::new(robot));
        let bounded = |call, f: &dyn Fn() -> Result<(), BridgeError>| {
            guard
                .call(call, QUICK, response, f)
                .map_err(|cut| no_answer(cfg, &guard, call, cut))?
        };
        bounded(Call::Collision, &|| set_collision(robot, &cfg.collision))?;
        let state = read(robot, "read the robot's state")?;
        bounded(Call::Recovery, &|| {
            check_mode(
                robot,
                state.robot_mode,
                &state.current_errors,
                options.recover_errors,
            )
        })?;
        let limits = chain.limits();
        let effort = EffortLimits::from_limits(&limits);
        let info = DriverInfo {
            kind: DriverKind::HardwareBridge,
            clocking: Clocking::Robot {
                sensor_rate_hz: 1.0 / crate::config::FCI_PERIOD_S,
                driver_rate_hz: 1.0 / crate::config::FCI_PERIOD_S,
            },
            joint_names: joint_names.to_vec(),
            limits,
            safe_modes: vec![SafeMode::Hold],
            measures_torque: true,
        };
        let hist = || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds");
        let mut driver = Self {
            robot,
            control: None,
            info,
            chain,
            q0,
            start_tolerance: cfg.start_tolerance_rad,
            shaping: cfg.shaping,
            options,
            last: Sample::of(&state, monotonic_ns()),
            answered: true,
            in_motion: false,
            tau: Vec7::zeros(),
            g: Vec7::zeros(),
            sent: [0.0; JOINTS],
            effort,
            stats: FciStats::default(),
            fresh_hist: hist(),
            held_hist: hist(),
            lost: None,
            guard,
            address: cfg.robot.clone(),
            response,
            stop_on_loss: None,
            refusals: 0,
        };
        driver.g = driver.gravity(&driver.last.q);
        tracing::info!(
            robot = %cfg.robot,
            fci_version = robot.server_version(),
            mode = ?state.robot_mode,
            q = ?state.q,
            shaping = ?cfg.shaping,
            "robot connected; idle, holding its pose"
        );
        Ok(driver)
    }

    /// Sets `stop` once the robot is lost (after the protocol side has published the
    /// fault), so that the loop ends and the process can say so.
    pub fn stop_when_lost(&mut self, stop: Arc<AtomicBool>) {
        self.stop_on_loss = Some(stop);
    }

    /// How the FCI connection was lost, once it is.
    #[must_use]
    pub fn lost(&self) -> Option<&Loss> {
        self.lost.as_ref()
    }

    /// The robot's mode and error flags in its newest state.
    #[must_use]
    pub fn robot_mode(&self) -> (RobotMode, Vec<&'static str>) {
        (self.last.mode, self.last.errors.names())
    }

    /// Counts a refusal of torque mode; true if it is to be logged.
    fn refused(&mut self) -> bool {
        self.refusals += 1;
        self.refusals % 1000 == 1
    }

    /// What the FCI side saw so far.
    #[must_use]
    pub fn stats(&self) -> FciStats {
        FciStats {
            state_to_fresh_torque: Percentiles::of(&self.fresh_hist),
            state_to_held_torque: Percentiles::of(&self.held_hist),
            ..self.stats
        }
    }

    /// G_model(q) of the controller's chain [N·m].
    fn gravity(&self, q: &[f64; JOINTS]) -> Vec7 {
        let q = Vec7::from(*q);
        self.chain
            .dynamics(&self.chain.kinematics(&q))
            .gravity_torques()
    }

    /// `--move-to-start`: drives the arm to `target` with the robot's joint-position motion
    /// generator and its joint impedance controller, on a cosine profile whose peak joint
    /// speed is `speed` [rad/s] (every joint arriving together), then checks that every
    /// joint is within `tolerance` [rad]. Before the protocol side starts.
    ///
    /// The profile bounds velocity, acceleration and jerk by itself (at 0.3 rad/s over
    /// 1 rad: 0.3 rad/s, 0.14 rad/s², a 0.14 rad/s² step at the start and end, far inside
    /// the FR3's 10 rad/s² and 5000 rad/s³), so franka-rs' client-side rate limiter is off
    /// here (libfranka 0.21's default too): against franky-sim, whose reported `dq_d` and
    /// `ddq_d` are finite differences of its own, the limiter held the motion back (at
    /// 0.6 rad/s it ended 0.23 rad short); the 100 Hz low-pass stays on.
    ///
    /// # Errors
    /// [`BridgeError::Move`] if the robot refuses, aborts or does not get there.
    pub fn move_to(
        &mut self,
        target: &Vec7,
        speed: f64,
        tolerance: f64,
        stop: &AtomicBool,
    ) -> Result<(), BridgeError> {
        let start = Vec7::from(self.last.q);
        let distance = (target - start).amax();
        // q(t) = q_s + (q_e − q_s)(1 − cos(π t / T)) / 2 peaks at π d / (2T).
        let duration = (core::f64::consts::PI * distance / (2.0 * speed)).max(0.1);
        // Bounded by progress: every state of the motion re-arms the response bound
        // (franky-sim runs at 0.25-0.9x real time here; a real robot's motion takes its
        // duration), the `Move` answers at its start and end each get the bound.
        tracing::info!(
            distance_rad = distance,
            duration_s = duration,
            response_timeout_s = self.response.as_secs_f64(),
            "moving to the start pose with the robot's joint-position motion generator; the bridge offers itself to a controller once there (a controller started meanwhile waits up to its --plant-timeout)"
        );
        let mut t = 0.0;
        let mut stopped = false;
        let (robot, guard) = (self.robot, &self.guard);
        let moved = guard.call(Call::MoveToStart, QUICK, self.response, || {
            robot.control_joint_positions(
                |_state, dt| {
                    guard.alive();
                    t += dt.as_secs_f64();
                    if stop.load(Ordering::Relaxed) {
                        stopped = true;
                    }
                    let s = (t / duration).min(1.0);
                    let q = start
                        + (target - start) * (0.5 * (1.0 - (core::f64::consts::PI * s).cos()));
                    let mut out = JointPositions::new(q.into());
                    out.motion_finished = s >= 1.0 || stopped;
                    out
                },
                ControllerMode::JointImpedance,
                false,
                franka::DEFAULT_CUTOFF_FREQUENCY,
            )
        });
        match moved {
            Err(cut) => return Err(self.cut_error(Call::MoveToStart, cut)),
            Ok(Err(_)) if stopped => {
                return Err(BridgeError::Stopped {
                    what: Call::MoveToStart.what(),
                });
            }
            Ok(Err(e)) => return Err(BridgeError::Move(e.to_string())),
            Ok(Ok(())) => {}
        }
        if stopped {
            return Err(BridgeError::Stopped {
                what: Call::MoveToStart.what(),
            });
        }
        // Let the internal controller settle, then check.
        let settle_end = monotonic_ns() + SETTLE_NS;
        loop {
            let state = read(self.robot, "read the robot's state")?;
            self.last = Sample::of(&state, monotonic_ns());
            let error = (Vec7::from(state.q) - target).amax();
            if error <= tolerance {
                tracing::info!(error_rad = error, "at the start pose");
                return Ok(());
            }
            if monotonic_ns() > settle_end {
                return Err(BridgeError::Move(format!(
                    "{error} rad from the start pose after the motion (tolerance {tolerance} rad)"
                )));
            }
        }
    }

    /// Shapes `tau` [N·m] as libfranka's torque loop does (low-pass, then rate limit,
    /// both against the robot's last `tau_J_d`), then clamps it to the effort limits.
    /// `tau` is finite.
    fn shape(&self, tau: &Vec7) -> [f64; JOINTS] {
        let last = &self.last.tau_j_d;
        let mut out: [f64; JOINTS] = (*tau).into();
        if self.shaping.cutoff_frequency_hz < franka::MAX_CUTOFF_FREQUENCY {
            for (o, l) in out.iter_mut().zip(last) {
                *o = franka::low_pass_filter(
                    franka::DELTA_T,
                    *o,
                    *l,
                    self.shaping.cutoff_frequency_hz,
                )
                .unwrap_or(*l);
            }
        }
        if self.shaping.limit_rate {
            out = franka::limit_rate_torques(&franka::MAX_TORQUE_RATE, &out, last).unwrap_or(*last);
        }
        self.effort.clamp(&Vec7::from(out)).into()
    }

    /// Sends the held (or just written) controller torque for the current state.
    fn send(&mut self, fresh: bool) -> Result<(), DriverFault> {
        // Non-finite values cannot come through: τ is checked by the protocol side, G(q)
        // of a finite q is finite, and `shape` falls back to the last `tau_J_d`.
        let tau = self.shape(&(self.tau - self.g));
        let Some(control) = self.control.as_mut() else {
            return Err(DriverFault::Unsupported);
        };
        let result = control.write_once(&Torques::new(tau));
        self.answered = true;
        if let Err(e) = result {
            return Err(self.lost_control(&e));
        }
        self.sent = tau;
        let latency = monotonic_ns().saturating_sub(self.last.rx_ns);
        if fresh {
            self.stats.fresh += 1;
            self.fresh_hist.saturating_record(latency);
        } else {
            self.stats.held += 1;
            self.held_hist.saturating_record(latency);
        }
        Ok(())
    }

    /// The torque motion ended by an error: drop it (an unfinished one is cancelled), log
    /// the robot's error names once, and return the fault.
    fn lost_control(&mut self, e: &FrankaError) -> DriverFault {
        self.drop_control();
        let code = fault::of(e);
        if code == code::ROBOT_LOST && self.lost.is_none() {
            self.lost = Some(Loss::Connection(e.to_string()));
        }
        let flags = match e {
            FrankaError::Control(c) => c.last_motion_errors.names(),
            _ => Vec::new(),
        };
        tracing::error!(
            code,
            name = fault::name(code),
            robot_errors = ?flags,
            error = %e,
            "the robot ended torque control; no torque is sent until a controller claims the plant again"
        );
        DriverFault::Hardware { code }
    }

    /// A wait on the robot was cut (no answer within its bound, or a stop signal): the
    /// connection is closed, the robot lost.
    fn cut_control(&mut self, call: Call, cut: Cut) -> DriverFault {
        self.drop_control();
        let loss = match cut {
            Cut::Timeout { bound_s } => Loss::NoAnswer {
                what: call.what(),
                bound_s,
            },
            Cut::Signal => Loss::Stopped { what: call.what() },
        };
        tracing::error!(
            code = code::ROBOT_LOST,
            name = fault::name(code::ROBOT_LOST),
            robot = %self.address,
            "{loss}"
        );
        self.lost = Some(loss);
        DriverFault::Hardware {
            code: code::ROBOT_LOST,
        }
    }

    /// Drops the torque motion; an unfinished one is cancelled (franka-rs sends `StopMove`
    /// and waits for its answer: bounded too).
    fn drop_control(&mut self) {
        self.answered = true;
        self.in_motion = false;
        if let Some(control) = self.control.take() {
            let _ = self
                .guard
                .call(Call::FinishTorque, QUICK, self.response, || drop(control));
        }
    }

    /// A start-up wait cut by the guard, as the bridge's error.
    fn cut_error(&self, call: Call, cut: Cut) -> BridgeError {
        match cut {
            Cut::Timeout { bound_s } => BridgeError::NoAnswer {
                robot: self.address.clone(),
                port: self.guard.port(),
                what: call.what(),
                bound_s,
            },
            Cut::Signal => BridgeError::Stopped { what: call.what() },
        }
    }

    /// Takes a new state from the robot: checks it, counts the cycles it skipped.
    fn take(&mut self, s: &RobotState, rx_ns: u64) -> Result<(), DriverFault> {
        if !s.q.iter().chain(&s.dq).all(|v| v.is_finite()) {
            return Err(DriverFault::Hardware {
                code: code::NON_FINITE_STATE,
            });
        }
        let time_ms = s.time.as_millis();
        if self.in_motion && time_ms > self.last.time_ms + 1 {
            self.stats.missed_cycles += time_ms - self.last.time_ms - 1;
        }
        self.in_motion = self.control.is_some();
        self.stats.states += 1;
        self.last = Sample::of(s, rx_ns);
        self.answered = self.control.is_none();
        Ok(())
    }
}

impl Driver<JOINTS> for FrankaDriver {
    fn info(&self) -> &DriverInfo<JOINTS> {
        &self.info
    }

    fn read(&mut self) -> Reading<JOINTS> {
        self.g = self.gravity(&self.last.q);
        let state = ArmState {
            q: Vec7::from(self.last.q),
            qd: Vec7::from(self.last.dq),
        };
        Reading {
            measured: state,
            actual: state,
            tau_measured: Some(Vec7::from(self.last.tau_j)),
            time_ns: self.last.time_ms * 1_000_000,
        }
    }

    fn write(&mut self, tau: &Vec7) -> Result<(), DriverFault> {
        if self.control.is_none() {
            return Err(DriverFault::Unsupported);
        }
        self.tau = *tau;
        if self.answered {
            // This cycle has its torque; τ goes out (held) with the next one.
            return Ok(());
        }
        self.send(true)
    }

    fn enter_safe_mode(&mut self, mode: SafeMode) -> Result<(), DriverFault> {
        if mode != SafeMode::Hold {
            return Err(DriverFault::Unsupported);
        }
        let Some(mut control) = self.control.take() else {
            return Ok(());
        };
        self.answered = true;
        self.in_motion = false;
        let finished = Torques::new(self.sent);
        let result = self
            .guard
            .call(Call::FinishTorque, QUICK, self.response, || {
                let result = control.write_once(&franka::motion_finished(finished));
                drop(control);
                result
            });
        match result {
            Ok(Ok(())) => {
                tracing::info!("torque control finished; the robot holds its pose");
                Ok(())
            }
            Ok(Err(e)) => Err(self.lost_control(&e)),
            Err(cut) => Err(self.cut_control(Call::FinishTorque, cut)),
        }
    }

    fn leave_safe_mode(&mut self) -> Result<(), DriverFault> {
        if self.start_tolerance > 0.0 {
            let error = (Vec7::from(self.last.q) - self.q0).amax();
            if error > self.start_tolerance {
                if self.refused() {
                    tracing::error!(
                        error_rad = error,
                        tolerance_rad = self.start_tolerance,
                        refusals = self.refusals,
                        "torque mode refused: the arm is not at the scenario's start pose (restart the bridge with --move-to-start)"
                    );
                }
                return Err(DriverFault::Hardware {
                    code: code::START_POSE,
                });
            }
        }
        // The newest state (the robot's mode), without waiting for one: the loop just read it.
        let (mode, errors) = (self.last.mode, self.last.errors);
        let (robot, recover) = (self.robot, self.options.recover_errors);
        let checked = self.guard.call(Call::Recovery, QUICK, self.response, || {
            check_mode(robot, mode, &errors, recover)
        });
        match checked {
            Err(cut) => return Err(self.cut_control(Call::Recovery, cut)),
            Ok(Err(e)) => {
                if self.refused() {
                    tracing::error!(error = %e, refusals = self.refusals, "torque mode refused");
                }
                return Err(DriverFault::Hardware {
                    code: fault::first_flag(&errors).unwrap_or(code::REFUSED),
                });
            }
            Ok(Ok(())) => {}
        }
        let control = match self
            .guard
            .call(Call::StartTorque, QUICK, self.response, || {
                robot.start_torque_control()
            }) {
            Err(cut) => return Err(self.cut_control(Call::StartTorque, cut)),
            Ok(Err(e)) => return Err(self.lost_control(&e)),
            Ok(Ok(control)) => control,
        };
        self.control = Some(control);
        // The first torque answers the first state of the motion.
        self.answered = true;
        self.in_motion = false;
        self.tau = Vec7::zeros();
        tracing::info!("torque control started");
        Ok(())
    }

    fn applied_torque(&self) -> Option<Vec7> {
        self.control.is_some().then_some(self.tau)
    }

    fn wait_sample(&mut self, _timeout: Duration) -> Result<bool, DriverFault> {
        if self.lost.is_some() {
            if let Some(stop) = &self.stop_on_loss {
                stop.store(true, Ordering::Relaxed);
            }
            return Err(DriverFault::Hardware {
                code: code::ROBOT_LOST,
            });
        }
        if !self.answered {
            self.send(false)?;
        }
        let result = match self.control.as_mut() {
            // After a motion error franka-rs waits for the robot's `Move` answer (TCP).
            Some(control) => match self.guard.call(
                Call::TorqueState,
                QUICK,
                self.response + franka::network::DEFAULT_UDP_TIMEOUT,
                || control.read_once(),
            ) {
                Ok(r) => r.map(|(s, _)| s),
                Err(cut) => return Err(self.cut_control(Call::TorqueState, cut)),
            },
            // UDP only: bounded by franka-rs' 1 s timeout.
            None => self.robot.read_once(),
        };
        let rx_ns = monotonic_ns();
        match result {
            Ok(s) => self.take(&s, rx_ns).map(|()| true),
            Err(e) => Err(self.lost_control(&e)),
        }
    }
}

/// How long a command's answer is expected to take before the guard logs the wait.
const QUICK: Duration = Duration::from_secs(1);
/// `--wait-for-robot`: the pause between connection attempts [ns].
const RETRY_NS: u64 = 500_000_000;
/// After `--move-to-start`'s motion: the time the robot's controller gets to settle [ns].
const SETTLE_NS: u64 = 2_000_000_000;

/// A connection wait cut by the guard, as the bridge's error.
fn no_answer(cfg: &BridgeFile, guard: &Guard, call: Call, cut: Cut) -> BridgeError {
    match cut {
        Cut::Timeout { bound_s } => BridgeError::NoAnswer {
            robot: cfg.robot.clone(),
            port: guard.port(),
            what: call.what(),
            bound_s,
        },
        Cut::Signal => BridgeError::Stopped { what: call.what() },
    }
}

/// franka-rs' connection errors, with what to check (its texts are libfranka's: nothing
/// listening reads "Connection to FCI refused. Please install FCI feature or enable FCI
/// mode in Desk.", which sends a user to Desk when the address is wrong).
fn connect_error(cfg: &BridgeFile, guard: &Guard, error: FrankaError) -> BridgeError {
    let (robot, port) = (cfg.robot.clone(), guard.port());
    match &error {
        FrankaError::Network(m) if m.contains("Connection to FCI refused") => {
            BridgeError::NothingListens { robot, port }
        }
        FrankaError::Network(m) if m.contains("Connection timeout") => {
            BridgeError::Unreachable { robot, port }
        }
        _ => BridgeError::Connect { robot, error },
    }
}

fn read(robot: &Robot, what: &'static str) -> Result<RobotState, BridgeError> {
    robot
        .read_once()
        .map_err(|error| BridgeError::Command { what, error })
}

fn set_collision(robot: &Robot, c: &Collision) -> Result<(), BridgeError> {
    robot
        .set_collision_behavior_simple(
            c.lower_torque_nm,
            c.upper_torque_nm,
            c.lower_force,
            c.upper_force,
        )
        .map_err(|error| BridgeError::Command {
            what: "set the collision thresholds",
            error,
        })
}

/// Refuses a robot in `Reflex` or `UserStopped` mode, or recovers a `Reflex` if asked.
fn check_mode(
    robot: &Robot,
    mode: RobotMode,
    errors: &Errors,
    recover: bool,
) -> Result<(), BridgeError> {
    if !matches!(mode, RobotMode::Reflex | RobotMode::UserStopped) {
        return Ok(());
    }
    let errors = errors.names();
    if recover && mode == RobotMode::Reflex {
        tracing::warn!(
            ?errors,
            "the robot is in Reflex mode: automatic error recovery (--recover-errors)"
        );
        return robot
            .automatic_error_recovery()
            .map_err(|error| BridgeError::Command {
                what: "automatic error recovery",
                error,
            });
    }
    Err(BridgeError::InError { mode, errors })
}
