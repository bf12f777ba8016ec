//! Baxter over ROS 1 as a [`Driver`]: the robot side of `rac-baxter-bridge`.
//! The protocol side (iceoryx2, handshake, watchdog, safe-state rules) is [`plant::endpoint`],
//! the same as the simulator's.
//!
//! ```text
//!  /robot/joint_states ──ROS thread──▶ newest sample ──▶ wait_sample/read ─┐ (the loop:
//!  (sensor_msgs/JointState, 100 Hz)   (triple buffer)                      │  node.rs,
//!                                                                          │  iceoryx2 to
//!  /robot/limb/<side>/joint_command ◀──writer thread◀── newest command ◀── write / hold ┘  the controller)
//!  (baxter_core_msgs/JointCommand)      (+ suppress_gravity_compensation)
//! ```
//!
//! - **State in**: a subscriber thread decodes each JointState, picks the configured
//!   joints by name (any order; other joints ignored; a message with none of them is
//!   ignored, one with some but not all is a fault) and hands the newest sample to the loop
//!   through a lock-free triple buffer, waking it with `unpark`. [`Driver::wait_sample`]
//!   returns on that wake-up; nothing in the loop allocates or blocks on ROS.
//! - **Commands out**: [`Driver::write`] posts the torque (τ, or τ − G_model(q) with
//!   [`Gravity::Firmware`]) to a writer thread through a second triple buffer; that thread
//!   serializes and sends it (and, with [`Gravity::Suppress`], one
//!   `suppress_gravity_compensation` before each torque command). Each torque command is
//!   sent once; a stale torque is never repeated.
//! - **Safe state**: [`Driver::enter_safe_mode`] switches the arm to position mode
//!   (`mode = 1`) holding the pose at entry; the writer thread re-publishes that hold at
//!   `hold_rate_hz` until [`Driver::leave_safe_mode`]. Baxter itself falls back to holding
//!   its position when commands stop for 0.2 s, which backs this up if the bridge dies.
//!   The bridge starts in the hold, at the pose it finds.
//! - **Latency**: the writer thread records, per torque command, ROS receive → loop read →
//!   write → ROS send into HDR histograms ([`BaxterDriver::latency`]).
//!
//! Faults ([`DriverFault::Hardware`] codes, [`code`]): joints missing from a sample,
//! non-finite values, the master telling the node to shut down, torque mode requested
//! away from the start pose.

use crate::config::{BridgeFile, Gravity};
use crate::msg::{JointCommand, mode};
use core::time::Duration;
use hdrhistogram::Histogram;
use model::ArmState;
use model::Chain;
use nalgebra::SVector;
use plant::driver::{Clocking, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode};
use plant::safe::EffortLimits;
use plant::stats::Percentiles;
use ros1::msg::{Empty, JointState as RosJointState};
use ros1::{NodeOptions, Publisher, RosError, RosNode, Subscriber};
use rt::monotonic_ns;
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{JoinHandle, Thread, ThreadId};
use triple_buffer::{Input, Output, triple_buffer};

/// [`DriverFault::Hardware`] codes of the Baxter driver.
pub mod code {
    /// A joint state lacked some of the configured joints (or their position/velocity).
    pub const MISSING_JOINTS: u32 = 1;
    /// A joint state had a non-finite position or velocity.
    pub const NON_FINITE: u32 = 2;
    /// The ROS master told the bridge's node to shut down (another node took its name).
    pub const SHUT_DOWN: u32 = 3;
    /// Torque mode was requested with the arm away from the scenario's q₀.
    pub const START_POSE: u32 = 4;
}

/// Why the bridge cannot start.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The scenario's chain has another joint count than the driver.
    #[error("{names} joint names for {joints} joints")]
    JointCount {
        /// Names given.
        names: usize,
        /// The driver's joints.
        joints: usize,
    },
    /// The scenario's chain is not of the configured limb.
    #[error(
        "side = {side:?} but the scenario's chain has joint {joint:?}: Baxter's {side} arm joints are named {side}_s0 … {side}_w2"
    )]
    Side {
        /// The settings' limb.
        side: String,
        /// The chain's joint of another limb.
        joint: String,
    },
    /// A thread of the bridge could not be started.
    #[error("spawn the {0} thread: {1}")]
    Thread(&'static str, std::io::Error),
    /// The robot's joint states carry non-finite values.
    #[error("the joint states on {topic} carry non-finite positions or velocities")]
    NonFiniteStates {
        /// The topic.
        topic: String,
    },
    /// ROS failed (no master, a port, a refused registration).
    #[error("{0}")]
    Ros(#[from] RosError),
    /// No joint states arrived.
    #[error(
        "no joint states on {topic} within {waited_s} s: is the robot (or the fake) running, enabled, and ROS_MASTER_URI / ROS_IP right?"
    )]
    NoRobot {
        /// The topic.
        topic: String,
        /// How long we waited [s].
        waited_s: f64,
    },
    /// Joint states came, but without every configured joint.
    #[error(
        "the robot lacks the configured joints {missing:?}: its joint states on {topic} name {seen:?}"
    )]
    MissingJoints {
        /// The topic.
        topic: String,
        /// Configured joints never seen.
        missing: Vec<String>,
        /// Joint names seen.
        seen: Vec<String>,
    },
    /// `--move-to-start` did not get there.
    #[error("move to start: {0}")]
    Move(String),
    /// A stop signal came while waiting (a clean stop).
    #[error("stopped by a signal while waiting for {what}")]
    Stopped {
        /// What was waited for.
        what: String,
    },
    /// Nobody listens on a topic the bridge must be heard on.
    #[error(
        "nobody subscribes to {topic} within {waited_s} s: the robot would not hear the bridge (is it enabled?)"
    )]
    NotHeard {
        /// The topic.
        topic: String,
        /// How long we waited [s].
        waited_s: f64,
    },
}

/// One joint-state sample of the configured joints, in chain order.
#[derive(Clone, Copy, Debug)]
struct Sample<const N: usize> {
    /// 0: none yet.
    seq: u64,
    /// When the ROS thread had decoded it (CLOCK_MONOTONIC) [ns].
    rx_ns: u64,
    q: [f64; N],
    qd: [f64; N],
    effort: [f64; N],
    has_effort: bool,
    /// 0, or a [`code`].
    fault: u32,
}

impl<const N: usize> Sample<N> {
    const NONE: Self = Self {
        seq: 0,
        rx_ns: 0,
        q: [0.0; N],
        qd: [0.0; N],
        effort: [0.0; N],
        has_effort: false,
        fault: 0,
    };
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum CommandKind {
    None,
    Torque,
    Position,
}

/// What the writer thread is to send.
#[derive(Clone, Copy, Debug)]
struct Command<const N: usize> {
    kind: CommandKind,
    values: [f64; N],
    seq: u64,
    /// The answered sample's receive time, the loop's read and write times [ns].
    rx_ns: u64,
    read_ns: u64,
    write_ns: u64,
}

/// The bridge's latency per torque command, split by stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Latency {
    /// ROS joint states received → JointCommand sent: what the bridge (with the controller
    /// in between) adds to the robot's loop.
    pub ros_in_to_ros_out: Percentiles,
    /// Received → read by the loop (hand-off in, wake-up).
    pub ros_in_to_loop: Percentiles,
    /// Read → torque written: state published on iceoryx2, the controller's tick, the
    /// command received back.
    pub loop_to_write: Percentiles,
    /// Written → sent on ROS (hand-off out, serialization, socket write).
    pub write_to_ros_out: Percentiles,
}

struct Hists([Histogram<u64>; 4]);

impl Hists {
    fn new() -> Self {
        Self(core::array::from_fn(|_| {
            Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds")
        }))
    }

    fn summary(&self) -> Latency {
        let p = Percentiles::of;
        Latency {
            ros_in_to_ros_out: p(&self.0[0]),
            ros_in_to_loop: p(&self.0[1]),
            loop_to_write: p(&self.0[2]),
            write_to_ros_out: p(&self.0[3]),
        }
    }
}

/// What the ROS threads and the loop share (besides the triple buffers).
struct Shared {
    stop: AtomicBool,
    /// The thread waiting in `wait_sample`, woken on each sample.
    waiter: Mutex<Option<Thread>>,
    /// Joint names seen, and the messages that had some but not all configured joints.
    seen: Mutex<(BTreeSet<String>, u64)>,
    /// Messages received, and the first one's time [ns].
    messages: AtomicU64,
    first_message_ns: AtomicU64,
    /// `seq` of the newest command the writer has sent.
    sent_seq: AtomicU64,
    latency: Mutex<Hists>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Behaviour<const N: usize> {
    Torque,
    Hold { target: [f64; N] },
}

/// Baxter's arm over ROS 1 ([`Clocking::Robot`]: its joint states set the rate).
pub struct BaxterDriver<const N: usize> {
    info: DriverInfo<N>,
    node: RosNode,
    _joint_states: Subscriber,
    samples: Output<Sample<N>>,
    commands: Input<Command<N>>,
    writer: Option<JoinHandle<()>>,
    writer_thread: Thread,
    shared: Arc<Shared>,
    waiter_id: Option<ThreadId>,
    last: Sample<N>,
    read_ns: u64,
    behaviour: Behaviour<N>,
    gravity: Gravity,
    chain: Chain<N>,
    g: SVector<f64, N>,
    effort: EffortLimits<N>,
    q0: SVector<f64, N>,
    start_tolerance: f64,
    command_seq: u64,
    tau: SVector<f64, N>,
    topic: String,
}

impl<const N: usize> BaxterDriver<N> {
    /// Connects to ROS, subscribes to the joint states, advertises the commands, waits
    /// (bounded, `robot_timeout_s`) for a joint state with every joint of `chain`, and
    /// starts holding the pose it finds (position mode).
    ///
    /// `ros` says how to reach the master and how the robot reaches the bridge
    /// ([`NodeOptions::from_env`]: `ROS_MASTER_URI`, `ROS_IP`, `ROS_HOSTNAME`); `chain` is
    /// the controller's model (joint names, limits, and G(q) for [`Gravity::Firmware`]);
    /// `q0` the scenario's start configuration.
    ///
    /// Every wait is bounded (the ROS calls by the `ros1` client, the robot's joint states
    /// and subscriptions by `robot_timeout_s`) and ends early, with
    /// [`BridgeError::Stopped`], once `stop` (SIGINT/SIGTERM) is set.
    ///
    /// # Errors
    /// [`BridgeError`]: settings that do not fit, ROS failures, no robot, missing joints,
    /// a stop.
    pub fn connect(
        cfg: &BridgeFile,
        ros: NodeOptions,
        chain: Chain<N>,
        joint_names: &[String],
        q0: SVector<f64, N>,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, BridgeError> {
        if joint_names.len() != N {
            return Err(BridgeError::JointCount {
                names: joint_names.len(),
                joints: N,
            });
        }
        let prefix = format!("{}_", cfg.side);
        if let Some(other) = joint_names.iter().find(|n| !n.starts_with(&prefix)) {
            return Err(BridgeError::Side {
                side: cfg.side.clone(),
                joint: other.clone(),
            });
        }
        let node = RosNode::start(ros, Arc::clone(&stop)).map_err(|e| match e {
            RosError::Stopped { what } => BridgeError::Stopped { what },
            e => BridgeError::Ros(e),
        })?;
        let command_pub = Arc::new(node.advertise::<JointCommand>(&cfg.command_topic())?);
        let suppress_pub = match cfg.gravity {
            Gravity::Suppress => Some(Arc::new(node.advertise::<Empty>(&cfg.suppress_topic())?)),
            Gravity::Firmware => None,
        };
        let heard = (Arc::clone(&command_pub), suppress_pub.clone());
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            waiter: Mutex::new(Some(std::thread::current())),
            seen: Mutex::new((BTreeSet::new(), 0)),
            messages: AtomicU64::new(0),
            first_message_ns: AtomicU64::new(0),
            sent_seq: AtomicU64::new(0),
            latency: Mutex::new(Hists::new()),
        });
        let (sample_in, samples) = triple_buffer(&Sample::<N>::NONE);
        let joint_states = node.subscribe::<RosJointState>(
            &cfg.joint_states_topic,
            joint_state_callback(joint_names.to_vec(), sample_in, Arc::clone(&shared)),
        )?;
        let (commands, command_out) = triple_buffer(&Command::<N> {
            kind: CommandKind::None,
            values: [0.0; N],
            seq: 0,
            rx_ns: 0,
            read_ns: 0,
            write_ns: 0,
        });
        let writer = spawn_writer(
            command_out,
            (Arc::clone(&command_pub), suppress_pub.clone()),
            joint_names.to_vec(),
            (1e9 / cfg.hold_rate_hz) as u64,
            Arc::clone(&shared),
        )?;
        let limits = chain.limits();
        let effort = EffortLimits::from_limits(&limits);
        let info = bridge_info(cfg, joint_names, limits);
        let mut driver = Self {
            info,
            writer_thread: writer.thread().clone(),
            writer: Some(writer),
            node,
            _joint_states: joint_states,
            samples,
            commands,
            shared,
            waiter_id: Some(std::thread::current().id()),
            last: Sample::NONE,
            read_ns: 0,
            behaviour: Behaviour::Hold { target: [0.0; N] },
            gravity: cfg.gravity,
            chain,
            g: SVector::zeros(),
            effort,
            q0,
            start_tolerance: cfg.start_tolerance_rad,
            command_seq: 0,
            tau: SVector::zeros(),
            topic: cfg.joint_states_topic.clone(),
        };
        driver.start(cfg, joint_names, &heard, &stop)?;
        Ok(driver)
    }

    /// Waits for the robot's joint states, and for the robot to hear the commands (and the
    /// gravity suppression), then holds the pose it found.
    fn start(
        &mut self,
        cfg: &BridgeFile,
        joint_names: &[String],
        heard: &(Arc<Publisher<JointCommand>>, Option<Arc<Publisher<Empty>>>),
        stop: &AtomicBool,
    ) -> Result<(), BridgeError> {
        let timeout = Duration::from_secs_f64(cfg.robot_timeout_s);
        tracing::info!(
            topic = %self.topic,
            timeout_s = cfg.robot_timeout_s,
            "waiting for the robot's joint states"
        );
        self.wait_for_robot(timeout, joint_names, stop)?;
        // ROS 1 drops what is published before a subscriber has connected: torque mode must
        // not begin before the robot hears the commands and, when suppressing, the
        // suppression (else its own gravity compensation would add to the controller's).
        wait_heard(cfg.command_topic(), || heard.0.subscribers(), timeout, stop)?;
        if let Some(p) = &heard.1 {
            wait_heard(cfg.suppress_topic(), || p.subscribers(), timeout, stop)?;
        }
        let _ = self.read();
        self.hold(self.last.q);
        tracing::info!(
            topic = %self.topic,
            joints = ?joint_names,
            gravity = ?cfg.gravity,
            q = ?self.last.q,
            "robot found; holding its pose in position mode"
        );
        Ok(())
    }

    /// Waits for the first sample with every joint, or refuses the robot.
    fn wait_for_robot(
        &mut self,
        timeout: Duration,
        names: &[String],
        stop: &AtomicBool,
    ) -> Result<(), BridgeError> {
        /// Joint states without our joints for this long after the first: refuse.
        const GRACE_NS: u64 = 1_000_000_000;
        let start = monotonic_ns();
        let deadline = start + timeout.as_nanos() as u64;
        loop {
            self.samples.update();
            let s = *self.samples.output_buffer();
            if s.seq > 0 && s.fault == 0 {
                self.last = s;
                return Ok(());
            }
            let now = monotonic_ns();
            let first = self.shared.first_message_ns.load(Ordering::Acquire);
            let got_some = self.shared.messages.load(Ordering::Acquire) > 0;
            if got_some && (now >= deadline || now.saturating_sub(first) >= GRACE_NS) {
                let seen = lock(&self.shared.seen).0.clone();
                let missing: Vec<String> = names
                    .iter()
                    .filter(|n| !seen.contains(*n))
                    .cloned()
                    .collect();
                if s.fault == code::NON_FINITE && missing.is_empty() {
                    return Err(BridgeError::NonFiniteStates {
                        topic: self.topic.clone(),
                    });
                }
                return Err(BridgeError::MissingJoints {
                    topic: self.topic.clone(),
                    missing: if missing.is_empty() {
                        // All seen, never together (or without positions / velocities).
                        names.to_vec()
                    } else {
                        missing
                    },
                    seen: seen.into_iter().collect(),
                });
            }
            if now >= deadline {
                return Err(BridgeError::NoRobot {
                    topic: self.topic.clone(),
                    waited_s: timeout.as_secs_f64(),
                });
            }
            if stop.load(Ordering::Relaxed) {
                return Err(BridgeError::Stopped {
                    what: format!("the robot's joint states on {}", self.topic),
                });
            }
            std::thread::park_timeout(Duration::from_millis(20));
        }
    }

    /// Posts a position-mode hold at `target` (re-published by the writer thread); a
    /// non-finite target holds at the last good sample's pose instead.
    fn hold(&mut self, target: [f64; N]) {
        let target = if target.iter().all(|q| q.is_finite()) {
            target
        } else {
            self.last.q
        };
        self.behaviour = Behaviour::Hold { target };
        self.post(CommandKind::Position, target);
    }

    fn post(&mut self, kind: CommandKind, values: [f64; N]) {
        self.command_seq += 1;
        self.commands.write(Command {
            kind,
            values,
            seq: self.command_seq,
            rx_ns: self.last.rx_ns,
            read_ns: self.read_ns,
            write_ns: monotonic_ns(),
        });
        self.writer_thread.unpark();
    }

    /// `--move-to-start`: in position mode, moves the position target from the current
    /// pose to `target` at `speed` [rad/s] per joint (every joint arriving together), one
    /// step per joint state, then waits until every joint is within `tolerance` [rad].
    /// Before the protocol side starts.
    ///
    /// # Errors
    /// [`BridgeError::Move`] if the robot stops sending or does not get there in time.
    pub fn move_to(
        &mut self,
        target: &SVector<f64, N>,
        speed: f64,
        tolerance: f64,
        stop: &AtomicBool,
    ) -> Result<(), BridgeError> {
        let start = SVector::from(self.last.q);
        let distance = (target - start).amax();
        let duration = distance / speed;
        let settle = 10.0;
        tracing::info!(
            distance_rad = distance,
            duration_s = duration,
            "moving to the start pose in position mode"
        );
        let t0 = monotonic_ns();
        loop {
            if stop.load(Ordering::Relaxed) {
                return Err(BridgeError::Move("stopped by signal".into()));
            }
            match self.wait_sample(Duration::from_millis(500)) {
                Ok(true) => {}
                Ok(false) => return Err(BridgeError::Move("no joint states for 0.5 s".into())),
                Err(f) => return Err(BridgeError::Move(format!("robot fault: {f}"))),
            }
            let reading = self.read();
            let t = (monotonic_ns() - t0) as f64 * 1e-9;
            let s = if duration > 0.0 {
                (t / duration).min(1.0)
            } else {
                1.0
            };
            let setpoint = start + (target - start) * s;
            self.hold(setpoint.into());
            let error = (target - reading.measured.q).amax();
            if s >= 1.0 && error <= tolerance {
                tracing::info!(error_rad = error, "at the start pose");
                return Ok(());
            }
            if t > duration + settle {
                return Err(BridgeError::Move(format!(
                    "still {error:.3} rad from the start pose {settle} s after the move (tolerance {tolerance} rad)"
                )));
            }
        }
    }

    /// The latency figures so far.
    #[must_use]
    pub fn latency(&self) -> Latency {
        lock(&self.shared.latency).summary()
    }

    /// The ROS node (for its name, or whether the master shut it down).
    #[must_use]
    pub fn node(&self) -> &RosNode {
        &self.node
    }
}

impl<const N: usize> Drop for BaxterDriver<N> {
    fn drop(&mut self) {
        // Never leave the arm on a torque command (a panic unwinding past the protocol
        // side's own hold ends here too).
        if self.behaviour == Behaviour::Torque {
            self.hold(self.last.q);
        }
        // Let the writer send the last command (the hold), then stop it.
        let deadline = monotonic_ns() + 200_000_000;
        while self.shared.sent_seq.load(Ordering::Acquire) < self.command_seq
            && monotonic_ns() < deadline
        {
            std::thread::sleep(Duration::from_millis(2));
        }
        self.shared.stop.store(true, Ordering::Release);
        self.writer_thread.unpark();
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
        self.node.shutdown();
    }
}

impl<const N: usize> Driver<N> for BaxterDriver<N> {
    fn info(&self) -> &DriverInfo<N> {
        &self.info
    }

    fn read(&mut self) -> Reading<N> {
        // Only a good sample becomes the state (and the pose a hold falls back to); a faulty
        // one is left for `wait_sample` to report.
        self.samples.update();
        let newest = *self.samples.output_buffer();
        if newest.seq > self.last.seq && newest.fault == 0 {
            self.last = newest;
        }
        let s = self.last;
        self.read_ns = monotonic_ns();
        let state = ArmState {
            q: SVector::from(s.q),
            qd: SVector::from(s.qd),
        };
        if self.gravity == Gravity::Firmware {
            self.g = self
                .chain
                .dynamics(&self.chain.kinematics(&state.q))
                .gravity_torques();
        }
        Reading {
            measured: state,
            actual: state,
            tau_measured: s.has_effort.then(|| SVector::from(s.effort)),
            time_ns: s.rx_ns,
        }
    }

    fn write(&mut self, tau: &SVector<f64, N>) -> Result<(), DriverFault> {
        if self.behaviour != Behaviour::Torque {
            return Err(DriverFault::Unsupported);
        }
        self.tau = *tau;
        let forwarded = match self.gravity {
            Gravity::Firmware => tau - self.g,
            Gravity::Suppress => *tau,
        };
        let forwarded = self.effort.clamp(&forwarded);
        self.post(CommandKind::Torque, forwarded.into());
        Ok(())
    }

    fn enter_safe_mode(&mut self, mode: SafeMode) -> Result<(), DriverFault> {
        if mode != SafeMode::Hold {
            return Err(DriverFault::Unsupported);
        }
        // The newest pose, even if the loop has not read it.
        self.samples.update();
        let s = *self.samples.output_buffer();
        let target = if s.seq > 0 && s.fault == 0 {
            s.q
        } else {
            self.last.q
        };
        self.hold(target);
        Ok(())
    }

    fn leave_safe_mode(&mut self) -> Result<(), DriverFault> {
        if self.start_tolerance > 0.0 {
            let error = (SVector::from(self.last.q) - self.q0).amax();
            if error > self.start_tolerance {
                // A transition, logged once (the protocol side latches the fault).
                tracing::error!(
                    error_rad = error,
                    tolerance_rad = self.start_tolerance,
                    "torque mode refused: the arm is not at the scenario's start pose (restart the bridge with --move-to-start)"
                );
                return Err(DriverFault::Hardware {
                    code: code::START_POSE,
                });
            }
        }
        self.behaviour = Behaviour::Torque;
        Ok(())
    }

    fn applied_torque(&self) -> Option<SVector<f64, N>> {
        (self.behaviour == Behaviour::Torque).then_some(self.tau)
    }

    fn wait_sample(&mut self, timeout: Duration) -> Result<bool, DriverFault> {
        let me = std::thread::current();
        if self.waiter_id != Some(me.id()) {
            self.waiter_id = Some(me.id());
            *lock(&self.shared.waiter) = Some(me);
        }
        let deadline = monotonic_ns() + timeout.as_nanos() as u64;
        loop {
            if self.node.is_kicked() {
                return Err(DriverFault::Hardware {
                    code: code::SHUT_DOWN,
                });
            }
            self.samples.update();
            let s = self.samples.output_buffer();
            if s.seq > self.last.seq {
                if s.fault != 0 {
                    let code = s.fault;
                    self.last.seq = s.seq;
                    return Err(DriverFault::Hardware { code });
                }
                return Ok(true);
            }
            let now = monotonic_ns();
            if now >= deadline {
                return Ok(false);
            }
            std::thread::park_timeout(Duration::from_nanos(deadline - now));
        }
    }
}

/// The joint-state subscriber's callback: decode, pick the configured joints, hand over.
fn joint_state_callback<const N: usize>(
    names: Vec<String>,
    mut input: Input<Sample<N>>,
    shared: Arc<Shared>,
) -> impl FnMut(&[u8]) + Send + 'static {
    let mut msg = RosJointState::default();
    let mut cached_names: Vec<String> = Vec::new();
    let mut index: [Option<usize>; N] = [None; N];
    let mut seq = 0u64;
    let mut warned = false;
    move |bytes| {
        let rx_ns = monotonic_ns();
        if let Err(e) = msg.decode_into(bytes) {
            if !warned {
                tracing::warn!("undecodable joint state ignored: {e}");
                warned = true;
            }
            return;
        }
        if shared.messages.fetch_add(1, Ordering::AcqRel) == 0 {
            shared.first_message_ns.store(rx_ns, Ordering::Release);
        }
        if msg.name != cached_names {
            cached_names.clone_from(&msg.name);
            for (i, want) in names.iter().enumerate() {
                index[i] = msg.name.iter().position(|n| n == want);
            }
            lock(&shared.seen).0.extend(msg.name.iter().cloned());
        }
        let found = index.iter().filter(|i| i.is_some()).count();
        if found == 0 {
            // Another publisher's joints (a gripper, the head): not ours.
            return;
        }
        seq += 1;
        let mut s = Sample::<N> {
            seq,
            rx_ns,
            ..Sample::NONE
        };
        let n = msg.name.len();
        if found < N || msg.position.len() != n || msg.velocity.len() != n {
            s.fault = code::MISSING_JOINTS;
            lock(&shared.seen).1 += 1;
        } else {
            s.has_effort = msg.effort.len() == n;
            for (i, k) in index.iter().enumerate() {
                let k = k.unwrap_or(0);
                s.q[i] = msg.position[k];
                s.qd[i] = msg.velocity[k];
                if s.has_effort {
                    s.effort[i] = msg.effort[k];
                }
            }
            if !(s.q.iter().chain(&s.qd).all(|v| v.is_finite())) {
                s.fault = code::NON_FINITE;
            }
        }
        input.write(s);
        if let Some(t) = lock(&shared.waiter).as_ref() {
            t.unpark();
        }
    }
}

/// Waits up to `timeout` for `subscribers()` to count at least one on `topic`, or until
/// `stop`.
fn wait_heard(
    topic: String,
    subscribers: impl Fn() -> usize,
    timeout: Duration,
    stop: &AtomicBool,
) -> Result<(), BridgeError> {
    let start = std::time::Instant::now();
    if subscribers() == 0 {
        tracing::info!(%topic, timeout_s = timeout.as_secs_f64(), "waiting for the robot to subscribe");
    }
    while subscribers() == 0 {
        if start.elapsed() > timeout {
            return Err(BridgeError::NotHeard {
                topic,
                waited_s: timeout.as_secs_f64(),
            });
        }
        if stop.load(Ordering::Relaxed) {
            return Err(BridgeError::Stopped {
                what: format!("the robot to subscribe to {topic}"),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

/// The writer thread: sends each new torque command once, and the position hold again
/// every hold period while it is the newest command.
fn writer_loop<const N: usize>(
    mut commands: Output<Command<N>>,
    command_pub: &Publisher<JointCommand>,
    suppress_pub: Option<&Publisher<Empty>>,
    names: Vec<String>,
    hold_period_ns: u64,
    shared: &Shared,
) {
    let mut msg = JointCommand {
        mode: 0,
        command: vec![0.0; N],
        names,
    };
    let mut last_hold_ns = 0u64;
    let mut warned_alone = false;
    while !shared.stop.load(Ordering::Acquire) {
        let new = commands.update();
        let c = *commands.output_buffer();
        let now = monotonic_ns();
        let send = match c.kind {
            CommandKind::None => false,
            CommandKind::Torque => new,
            CommandKind::Position => new || now.saturating_sub(last_hold_ns) >= hold_period_ns,
        };
        if send {
            if c.kind == CommandKind::Torque
                && let Some(p) = suppress_pub
            {
                p.publish(&Empty);
            }
            msg.mode = match c.kind {
                CommandKind::Torque => mode::TORQUE_MODE,
                _ => mode::POSITION_MODE,
            };
            msg.command.copy_from_slice(&c.values);
            let receivers = command_pub.publish(&msg);
            let tx_ns = monotonic_ns();
            if c.kind == CommandKind::Position {
                last_hold_ns = now;
            } else if c.rx_ns > 0 {
                let mut h = lock(&shared.latency);
                for (k, v) in [
                    tx_ns.saturating_sub(c.rx_ns),
                    c.read_ns.saturating_sub(c.rx_ns),
                    c.write_ns.saturating_sub(c.read_ns),
                    tx_ns.saturating_sub(c.write_ns),
                ]
                .into_iter()
                .enumerate()
                {
                    h.0[k].saturating_record(v.max(1));
                }
            }
            shared.sent_seq.fetch_max(c.seq, Ordering::AcqRel);
            if receivers == 0 && !warned_alone {
                tracing::warn!(
                    "nobody subscribes to the joint commands yet: is the robot enabled?"
                );
                warned_alone = true;
            } else if receivers > 0 {
                warned_alone = false;
            }
        }
        let wait_ns = match c.kind {
            CommandKind::Position => {
                hold_period_ns.saturating_sub(monotonic_ns().saturating_sub(last_hold_ns))
            }
            _ => hold_period_ns,
        };
        std::thread::park_timeout(Duration::from_nanos(wait_ns.max(100_000)));
    }
}
/// What the bridge tells about itself: a robot-clocked hardware bridge with a hold.
fn bridge_info<const N: usize>(
    cfg: &BridgeFile,
    joint_names: &[String],
    limits: [model::Limits; N],
) -> DriverInfo<N> {
    DriverInfo {
        kind: DriverKind::HardwareBridge,
        clocking: Clocking::Robot {
            sensor_rate_hz: cfg.sensor_rate_hz,
            driver_rate_hz: cfg.driver_rate_hz,
        },
        joint_names: joint_names.to_vec(),
        limits,
        safe_modes: vec![SafeMode::Hold],
        measures_torque: true,
    }
}

/// Starts the writer thread: commands from the loop (through `command_out`) to ROS.
fn spawn_writer<const N: usize>(
    command_out: Output<Command<N>>,
    (command_pub, suppress_pub): (Arc<Publisher<JointCommand>>, Option<Arc<Publisher<Empty>>>),
    names: Vec<String>,
    hold_period_ns: u64,
    shared: Arc<Shared>,
) -> Result<JoinHandle<()>, BridgeError> {
    std::thread::Builder::new()
        .name("baxter-writer".into())
        .spawn(move || {
            writer_loop(
                command_out,
                &command_pub,
                suppress_pub.as_deref(),
                names,
                hold_period_ns,
                &shared,
            );
        })
        .map_err(|e| BridgeError::Thread("writer", e))
}
