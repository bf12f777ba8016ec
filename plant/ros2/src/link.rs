//! The ROS 2 side of the bridge: a node in the configured domain with a `joint_states`
//! subscription and an effort publisher, each served by a thread of its own, and the
//! lock-free hand-offs between them and the plant loop ([`crate::driver`]).
//!
//! - the **receiver** thread waits (mio) on the subscription, takes every message, maps
//!   the chain's joints by name ([`crate::joints::Mapper`]) and writes the newest sample into a triple
//!   buffer, waking the loop thread;
//! - the **writer** thread publishes each effort the loop posts (a second triple buffer)
//!   once, as a `Float64MultiArray` in chain order, and records the latency of each
//!   controller torque from the joint state it answers;
//! - the **spinner** thread runs `ros2-client`'s node spinner (ROS graph discovery, which
//!   [`Link::start`] uses to see that the robot subscribes to the efforts).
//!
//! These threads decode, allocate and log; the loop thread's calls ([`Link::newest`],
//! [`Link::post`], [`Link::park`]) only copy fixed-size values.

use crate::config::{BridgeFile, topic_name};
use crate::joints::{Mapper, Sample, code};
use crate::msg::{Float64MultiArray, JointState, RosMessage};
use crate::qos;
use core::time::Duration;
use hdrhistogram::Histogram;
use plant::stats::Percentiles;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::{Context, ContextOptions, Node, NodeName, NodeOptions, Publisher, Subscription};
use rt::monotonic_ns;
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{JoinHandle, Thread, ThreadId};
use triple_buffer::{Input, Output, triple_buffer};

/// Why the ROS 2 side cannot start (each with the bridge's exit status in
/// [`crate::bridge`]).
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The DDS participant, node, topic or endpoint could not be made.
    #[error("ROS 2: {what}: {reason}")]
    Ros {
        /// What was being made.
        what: &'static str,
        /// `ros2-client`'s error.
        reason: String,
    },
    /// A thread could not be started.
    #[error("spawn the {0} thread: {1}")]
    Thread(&'static str, std::io::Error),
    /// No joint states came.
    #[error(
        "no joint states on {topic} (domain {domain}) within {waited_s} s: is the robot's joint_state_broadcaster active, and ROS_DOMAIN_ID / the network the same?"
    )]
    NoRobot {
        /// The topic.
        topic: String,
        /// The domain.
        domain: u16,
        /// How long we waited [s].
        waited_s: f64,
    },
    /// Joint states came, but without every joint of the chain.
    #[error(
        "the robot lacks the scenario's joints {missing:?}: its joint states on {topic} name {seen:?}"
    )]
    MissingJoints {
        /// The topic.
        topic: String,
        /// The chain's joints never seen.
        missing: Vec<String>,
        /// Joint names seen.
        seen: Vec<String>,
    },
    /// Joint states with every joint, but unusable.
    #[error("the joint states on {topic} {reason}")]
    BadStates {
        /// The topic.
        topic: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// The joint states come at another rate than configured.
    #[error(
        "the joint states on {topic} come at {measured_hz:.1} Hz, the settings say sensor_rate_hz = {configured_hz} (± {tolerance_pct:.0} %): set it to the joint_state_broadcaster's rate"
    )]
    Rate {
        /// The topic.
        topic: String,
        /// Measured over the start-up window [Hz].
        measured_hz: f64,
        /// `sensor_rate_hz` [Hz].
        configured_hz: f64,
        /// `rate_tolerance` [%].
        tolerance_pct: f64,
    },
    /// Nobody subscribes to the efforts.
    #[error(
        "nobody subscribes to {topic} within {waited_s} s: load and activate the effort forward_command_controller on the robot (ROS2.md)"
    )]
    NotHeard {
        /// The topic.
        topic: String,
        /// How long we waited [s].
        waited_s: f64,
    },
}

fn ros(what: &'static str) -> impl FnOnce(ros2_client::CreateError) -> LinkError {
    move |e| LinkError::Ros {
        what,
        reason: e.to_string(),
    }
}

/// What an effort posted to the writer is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// Nothing yet.
    None,
    /// The controller's torque (its latency is recorded).
    Torque,
    /// A safe behaviour's effort from a fresh sample.
    Safe,
    /// An effort that needs no state (zero, or G at the last pose).
    Stateless,
}

/// One effort for the writer, in chain order [N·m or N].
#[derive(Clone, Copy, Debug)]
struct Posted<const N: usize> {
    kind: Command,
    values: [f64; N],
    seq: u64,
    /// The answered sample's receive time, the loop's read and post times [ns].
    rx_ns: u64,
    read_ns: u64,
    post_ns: u64,
}

/// The bridge's latency per controller torque, by stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Latency {
    /// Joint state taken from DDS → effort published to DDS (`publish` returned): what
    /// the bridge, with the controller in between, adds to the robot's loop.
    pub ros_in_to_ros_out: Percentiles,
    /// Taken → read by the loop (hand-off, wake-up).
    pub ros_in_to_loop: Percentiles,
    /// Read → torque written: the state over iceoryx2, the controller's tick, the
    /// command back.
    pub loop_to_write: Percentiles,
    /// Written → published (hand-off, serialization, DDS write).
    pub write_to_ros_out: Percentiles,
}

/// Counts of the ROS 2 side.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    /// Joint-state messages taken.
    pub messages: u64,
    /// Of them, naming none of the chain's joints (ignored).
    pub foreign: u64,
    /// Of them, faulty (missing joints, lengths, non-finite).
    pub faulty: u64,
    /// Efforts published.
    pub efforts: u64,
    /// Efforts DDS refused to write.
    pub write_errors: u64,
}

struct Shared {
    stop: AtomicBool,
    /// The thread waiting in `park`, woken on each sample.
    waiter: Mutex<Option<Thread>>,
    /// Joint names seen in messages that lacked some of ours.
    seen: Mutex<BTreeSet<String>>,
    missing: Mutex<Vec<String>>,
    messages: AtomicU64,
    foreign: AtomicU64,
    faulty: AtomicU64,
    /// Good samples, and the first's and last's receive times [ns].
    good: AtomicU64,
    first_good_ns: AtomicU64,
    last_good_ns: AtomicU64,
    /// The first fault code of a message with every joint (for the start-up error).
    first_fault: AtomicU64,
    efforts: AtomicU64,
    write_errors: AtomicU64,
    /// `seq` of the newest effort published.
    sent_seq: AtomicU64,
    latency: Mutex<[Histogram<u64>; 4]>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The bridge's ROS 2 node and its threads.
pub struct Link<const N: usize> {
    samples: Output<Sample<N>>,
    commands: Input<Posted<N>>,
    shared: Arc<Shared>,
    writer_thread: Thread,
    threads: Vec<JoinHandle<()>>,
    waiter_id: Option<ThreadId>,
    first: Sample<N>,
    seq: u64,
    // Dropped last: the node (its drop stops the spinner), then the context.
    _node: Node,
    _context: Context,
}

impl<const N: usize> Link<N> {
    /// Joins domain `cfg.domain_id` as node `cfg.node_name`, subscribes to the joint
    /// states and advertises the efforts (QoS: [`crate::qos`]), then waits, each for at
    /// most `robot_timeout_s`, for joint states with every joint of `joint_names` (at
    /// `sensor_rate_hz` within `rate_tolerance`) and for a subscriber of the efforts.
    ///
    /// # Errors
    /// [`LinkError`].
    pub fn start(cfg: &BridgeFile, joint_names: &[String]) -> Result<Self, LinkError> {
        let context = Context::with_options(ContextOptions::new().domain_id(cfg.domain_id))
            .map_err(ros("join the DDS domain"))?;
        let name =
            NodeName::new(&cfg.node_namespace, &cfg.node_name).map_err(|e| LinkError::Ros {
                what: "name the node",
                reason: e.to_string(),
            })?;
        let mut node = context
            .new_node(
                name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| LinkError::Ros {
                what: "create the node",
                reason: format!("{e:?}"),
            })?;
        let topic = |t: &str| {
            topic_name(t).map_err(|reason| LinkError::Ros {
                what: "topic",
                reason,
            })
        };
        let states_topic = node
            .create_topic(
                &topic(&cfg.joint_states_topic)?,
                JointState::type_name(),
                &qos::JOINT_STATES,
            )
            .map_err(ros("the joint_states topic"))?;
        let command_topic = node
            .create_topic(
                &topic(&cfg.command_topic)?,
                Float64MultiArray::type_name(),
                &qos::COMMANDS,
            )
            .map_err(ros("the command topic"))?;
        let subscription = node
            .create_subscription::<JointState>(&states_topic, Some(qos::JOINT_STATES))
            .map_err(ros("subscribe to the joint states"))?;
        let publisher = node
            .create_publisher::<Float64MultiArray>(&command_topic, Some(qos::COMMANDS))
            .map_err(ros("advertise the efforts"))?;
        let spinner = node.spinner().map_err(ros("the node's spinner"))?;

        let hist = || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds");
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            waiter: Mutex::new(Some(std::thread::current())),
            seen: Mutex::new(BTreeSet::new()),
            missing: Mutex::new(Vec::new()),
            messages: AtomicU64::new(0),
            foreign: AtomicU64::new(0),
            faulty: AtomicU64::new(0),
            good: AtomicU64::new(0),
            first_good_ns: AtomicU64::new(0),
            last_good_ns: AtomicU64::new(0),
            first_fault: AtomicU64::new(0),
            efforts: AtomicU64::new(0),
            write_errors: AtomicU64::new(0),
            sent_seq: AtomicU64::new(0),
            latency: Mutex::new([hist(), hist(), hist(), hist()]),
        });
        let mut threads = Vec::new();
        threads.push(spawn("ros2-spinner", move || {
            if let Err(e) = futures::executor::block_on(spinner.spin()) {
                tracing::error!("the ROS 2 node's spinner stopped: {e}");
            }
        })?);
        let (sample_in, samples) = triple_buffer(&Sample::<N>::NONE);
        let mapper = Mapper::<N>::new(joint_names);
        let rx = Arc::clone(&shared);
        threads.push(spawn("ros2-receiver", move || {
            receiver_loop(subscription, mapper, sample_in, &rx);
        })?);
        let (commands, command_out) = triple_buffer(&Posted::<N> {
            kind: Command::None,
            values: [0.0; N],
            seq: 0,
            rx_ns: 0,
            read_ns: 0,
            post_ns: 0,
        });
        let mut link = Self {
            samples,
            commands,
            shared: Arc::clone(&shared),
            writer_thread: std::thread::current(),
            threads,
            waiter_id: Some(std::thread::current().id()),
            first: Sample::NONE,
            seq: 0,
            _node: node,
            _context: context,
        };
        let timeout = Duration::from_secs_f64(cfg.robot_timeout_s);
        let ready = link
            .wait_for_robot(cfg, joint_names, timeout)
            .and_then(|()| link.wait_heard(&publisher, &cfg.command_topic, timeout));
        if let Err(e) = ready {
            // The publisher goes before the node (RustDDS logs an error otherwise).
            drop(publisher);
            return Err(e);
        }
        let tx = Arc::clone(&shared);
        let writer = spawn("ros2-writer", move || {
            writer_loop(command_out, &publisher, &tx)
        })?;
        link.writer_thread = writer.thread().clone();
        link.threads.push(writer);
        tracing::info!(
            domain = cfg.domain_id,
            joint_states = %cfg.joint_states_topic,
            commands = %cfg.command_topic,
            q = ?link.first.q,
            "robot found: joint states with every joint, the efforts heard"
        );
        Ok(link)
    }

    /// Waits for a good sample, refuses missing joints and another rate.
    fn wait_for_robot(
        &mut self,
        cfg: &BridgeFile,
        joint_names: &[String],
        timeout: Duration,
    ) -> Result<(), LinkError> {
        /// Joint states without all of our joints for this long after the first: refuse.
        const GRACE_NS: u64 = 1_000_000_000;
        let topic = cfg.joint_states_topic.clone();
        let start = monotonic_ns();
        let deadline = start + timeout.as_nanos() as u64;
        let s = &self.shared;
        let first_message = loop {
            let now = monotonic_ns();
            if s.good.load(Ordering::Acquire) > 0 {
                break None;
            }
            if s.messages.load(Ordering::Acquire) > 0 {
                break Some(now);
            }
            if now >= deadline {
                return Err(LinkError::NoRobot {
                    topic,
                    domain: cfg.domain_id,
                    waited_s: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        if let Some(first) = first_message {
            let refuse_at = (first + GRACE_NS).min(deadline);
            while s.good.load(Ordering::Acquire) == 0 {
                if monotonic_ns() >= refuse_at {
                    return Err(self.refusal(topic, joint_names));
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        // The rate, over at least half a second and 20 periods.
        let window_ns = (0.5e9_f64).max(20e9 / cfg.sensor_rate_hz) as u64;
        let rate_deadline = monotonic_ns() + window_ns + 200_000_000;
        let (measured, good) = loop {
            let good = s.good.load(Ordering::Acquire);
            let span = s
                .last_good_ns
                .load(Ordering::Acquire)
                .saturating_sub(s.first_good_ns.load(Ordering::Acquire));
            if span >= window_ns || monotonic_ns() >= rate_deadline {
                break (
                    (good.saturating_sub(1)) as f64 * 1e9 / span.max(1) as f64,
                    good,
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        if good < 3 || (measured / cfg.sensor_rate_hz - 1.0).abs() > cfg.rate_tolerance {
            return Err(LinkError::Rate {
                topic,
                measured_hz: if good < 3 { 0.0 } else { measured },
                configured_hz: cfg.sensor_rate_hz,
                tolerance_pct: cfg.rate_tolerance * 100.0,
            });
        }
        tracing::info!(
            measured_hz = measured,
            configured_hz = cfg.sensor_rate_hz,
            "joint-state rate"
        );
        self.first = self.newest().unwrap_or(Sample::NONE);
        Ok(())
    }

    /// The start-up error for joint states that never had every joint of `joint_names`.
    fn refusal(&self, topic: String, joint_names: &[String]) -> LinkError {
        let fault = self.shared.first_fault.load(Ordering::Acquire) as u32;
        if fault == code::BAD_MESSAGE {
            return LinkError::BadStates {
                topic,
                reason: "do not carry one position and one velocity per joint name",
            };
        }
        if fault == code::NON_FINITE {
            return LinkError::BadStates {
                topic,
                reason: "carry non-finite positions or velocities",
            };
        }
        // Only messages naming none of the chain's joints: all of them are missing.
        let missing = lock(&self.shared.missing).clone();
        LinkError::MissingJoints {
            topic,
            missing: if missing.is_empty() {
                joint_names.to_vec()
            } else {
                missing
            },
            seen: lock(&self.shared.seen).iter().cloned().collect(),
        }
    }

    fn wait_heard(
        &self,
        publisher: &Publisher<Float64MultiArray>,
        topic: &str,
        timeout: Duration,
    ) -> Result<(), LinkError> {
        let start = std::time::Instant::now();
        while publisher.get_subscription_count(&self._node) == 0 {
            if start.elapsed() > timeout {
                return Err(LinkError::NotHeard {
                    topic: topic.to_owned(),
                    waited_s: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(())
    }

    /// The newest good sample at the end of the start-up.
    #[must_use]
    pub fn first(&self) -> Sample<N> {
        self.first
    }

    /// The newest sample the receiver handed over (good or faulty), if any yet.
    pub fn newest(&mut self) -> Option<Sample<N>> {
        self.samples.update();
        let s = *self.samples.output_buffer();
        (s.seq > 0).then_some(s)
    }

    /// Posts an effort for the writer thread (the newest replaces one not yet sent).
    /// `rx_ns`, `read_ns`: when the answered sample was taken and read [ns].
    pub fn post(&mut self, kind: Command, values: [f64; N], rx_ns: u64, read_ns: u64) {
        self.seq += 1;
        self.commands.write(Posted {
            kind,
            values,
            seq: self.seq,
            rx_ns,
            read_ns,
            post_ns: monotonic_ns(),
        });
        self.writer_thread.unpark();
    }

    /// Sleeps up to `timeout`, or until the receiver hands over a sample.
    pub fn park(&mut self, timeout: Duration) {
        let me = std::thread::current();
        if self.waiter_id != Some(me.id()) {
            self.waiter_id = Some(me.id());
            *lock(&self.shared.waiter) = Some(me);
        }
        std::thread::park_timeout(timeout);
    }

    /// Waits up to `timeout` until the writer has published everything posted.
    pub fn flush(&self, timeout: Duration) {
        let deadline = monotonic_ns() + timeout.as_nanos() as u64;
        while self.shared.sent_seq.load(Ordering::Acquire) < self.seq && monotonic_ns() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The latency of the controller's torques so far.
    #[must_use]
    pub fn latency(&self) -> Latency {
        let h = lock(&self.shared.latency);
        let p = Percentiles::of;
        Latency {
            ros_in_to_ros_out: p(&h[0]),
            ros_in_to_loop: p(&h[1]),
            loop_to_write: p(&h[2]),
            write_to_ros_out: p(&h[3]),
        }
    }

    /// The counts so far.
    #[must_use]
    pub fn counts(&self) -> Counts {
        let s = &self.shared;
        let c = |a: &AtomicU64| a.load(Ordering::Acquire);
        Counts {
            messages: c(&s.messages),
            foreign: c(&s.foreign),
            faulty: c(&s.faulty),
            efforts: c(&s.efforts),
            write_errors: c(&s.write_errors),
        }
    }
}

impl<const N: usize> Drop for Link<N> {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        self.writer_thread.unpark();
        for t in self.threads.drain(..) {
            if t.thread().name() == Some("ros2-spinner") {
                // Stopped by the node's drop, after this.
                continue;
            }
            let _ = t.join();
        }
    }
}

fn spawn(
    name: &'static str,
    f: impl FnOnce() + Send + 'static,
) -> Result<JoinHandle<()>, LinkError> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .map_err(|e| LinkError::Thread(name, e))
}

/// The receiver thread: take every joint state, map it, hand over the newest.
fn receiver_loop<const N: usize>(
    mut subscription: Subscription<JointState>,
    mut mapper: Mapper<N>,
    mut input: Input<Sample<N>>,
    shared: &Shared,
) {
    let Ok(mut poll) = Poll::new() else {
        tracing::error!("the joint-state receiver cannot poll: no joint states");
        return;
    };
    if let Err(e) = poll
        .registry()
        .register(&mut subscription, Token(0), Interest::READABLE)
    {
        tracing::error!("the joint-state receiver cannot wait on DDS: {e}");
        return;
    }
    let mut events = Events::with_capacity(4);
    let mut seq = 0u64;
    let mut warned = false;
    while !shared.stop.load(Ordering::Acquire) {
        if poll
            .poll(&mut events, Some(Duration::from_millis(100)))
            .is_err()
        {
            continue;
        }
        // Edge-triggered: take everything that came; hand over each message's sample
        // (the loop reads the newest).
        loop {
            let msg = match subscription.take() {
                Ok(Some((msg, _info))) => msg,
                Ok(None) => break,
                Err(e) => {
                    if !warned {
                        tracing::warn!("undecodable joint state ignored: {e}");
                        warned = true;
                    }
                    break;
                }
            };
            let rx_ns = monotonic_ns();
            shared.messages.fetch_add(1, Ordering::AcqRel);
            let Some(mut s) = mapper.map(&msg, seq + 1, rx_ns) else {
                shared.foreign.fetch_add(1, Ordering::AcqRel);
                lock(&shared.seen).extend(msg.name.iter().cloned());
                continue;
            };
            seq += 1;
            if s.fault == 0 {
                if shared.good.fetch_add(1, Ordering::AcqRel) == 0 {
                    shared.first_good_ns.store(rx_ns, Ordering::Release);
                }
                shared.last_good_ns.store(rx_ns, Ordering::Release);
            } else {
                shared.faulty.fetch_add(1, Ordering::AcqRel);
                let _ = shared.first_fault.compare_exchange(
                    0,
                    u64::from(s.fault),
                    Ordering::AcqRel,
                    Ordering::Acquire,
                );
                if s.fault == code::MISSING_JOINTS {
                    lock(&shared.seen).extend(msg.name.iter().cloned());
                    *lock(&shared.missing) = mapper.missing();
                }
            }
            s.seq = seq;
            input.write(s);
            if let Some(t) = lock(&shared.waiter).as_ref() {
                t.unpark();
            }
        }
    }
}

/// The writer thread: publishes each posted effort once.
fn writer_loop<const N: usize>(
    mut commands: Output<Posted<N>>,
    publisher: &Publisher<Float64MultiArray>,
    shared: &Shared,
) {
    let mut warned = false;
    loop {
        let stopping = shared.stop.load(Ordering::Acquire);
        if commands.update() {
            let c = *commands.output_buffer();
            if c.kind != Command::None {
                let result = publisher.publish(Float64MultiArray::vector(c.values.to_vec()));
                let tx_ns = monotonic_ns();
                match result {
                    Ok(()) => {
                        shared.efforts.fetch_add(1, Ordering::AcqRel);
                    }
                    Err(e) => {
                        shared.write_errors.fetch_add(1, Ordering::AcqRel);
                        if !warned {
                            tracing::warn!("an effort could not be published: {e}");
                            warned = true;
                        }
                    }
                }
                if c.kind == Command::Torque && c.rx_ns > 0 {
                    let mut h = lock(&shared.latency);
                    for (k, v) in [
                        tx_ns.saturating_sub(c.rx_ns),
                        c.read_ns.saturating_sub(c.rx_ns),
                        c.post_ns.saturating_sub(c.read_ns),
                        tx_ns.saturating_sub(c.post_ns),
                    ]
                    .into_iter()
                    .enumerate()
                    {
                        h[k].saturating_record(v.max(1));
                    }
                }
            }
            shared.sent_seq.fetch_max(c.seq, Ordering::AcqRel);
        }
        if stopping {
            return;
        }
        std::thread::park_timeout(Duration::from_millis(100));
    }
}
