//! The gateway's ROS 2 node and its loop: one thread that polls, every
//! [`POLL`], the ROS 2 goal subscriptions, the controller's goal statuses and telemetry
//! and the plant's joint states (iceoryx2, as an observer and one goal client), and
//! publishes what they make at their rates. Nothing here is real time: the controller
//! never waits for the gateway (its telemetry and statuses are published whether anyone
//! reads them; the gateway takes the joint states as one more observer, newest only).

use crate::diag::{self, Counts, Seen};
use crate::frames::LinkFrames;
use crate::goals::{GoalFrames, Goals, Refusal};
use crate::msg::{
    DiagnosticArray, Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout, Point, Pose,
    PoseArray, PoseStamped, Quaternion, RosMessage, StringMsg, TFMessage, Time, Transform,
    TransformStamped,
};
use crate::qos;
use clap::Args;
use protocol::client_to_controller::GoalRequest;
use protocol::controller_to_monitor::Telemetry;
use protocol::ipc::{ClientPorts, MonitorPorts, Namespace, OpenError};
use protocol::plant_to_controller::JointState;
use protocol::service::ServiceNames;
use ros2_client::{
    Context, ContextOptions, Message, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use rt::{ExitStatus, HasExitStatus};
use serde_json::json;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

/// How often the loop looks at every input (a goal waits at most this long).
pub const POLL: Duration = Duration::from_millis(2);

/// How often closed iceoryx2 services are tried again (the controller or plant not up).
const REOPEN: Duration = Duration::from_millis(100);

/// `rac-ros2-gateway`'s flags.
#[derive(Args, Debug, Clone)]
pub struct GatewayArgs {
    /// The controller's scenario file: its chain (URDF, base and tip links) names the
    /// frames of `/tf`, of the poses and of the goals.
    #[arg(long)]
    pub scenario: PathBuf,
    /// The controller's service-name prefix.
    #[arg(long, default_value = protocol::service::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The iceoryx2 root directory (as the controller's).
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
    /// The ROS 2 domain (`ROS_DOMAIN_ID`), 0-232.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=232))]
    pub domain_id: u16,
    /// The namespace of the gateway's node and of its topics (`/tf`, `/tf_static` and
    /// `/diagnostics` are absolute, as ROS tools expect them).
    #[arg(long, default_value = "/rac")]
    pub namespace: String,
    /// The node's name.
    #[arg(long, default_value = "rac_ros2_gateway")]
    pub node_name: String,
    /// The rate of `/tf` and `tip/actual` [Hz], 1-500 (at most one per fresh joint
    /// state).
    #[arg(long, default_value_t = 50.0, value_parser = rate)]
    pub pose_rate_hz: f64,
    /// The rate of `/diagnostics` [Hz], 0.1-10.
    #[arg(long, default_value_t = 1.0, value_parser = diagnostics_rate)]
    pub diagnostics_rate_hz: f64,
    /// Stop after this many seconds (default: at SIGINT/SIGTERM).
    #[arg(long, value_parser = tools::goal_client::seconds)]
    pub duration: Option<f64>,
    /// Print the gateway's counts as one JSON line on stdout at exit.
    #[arg(long)]
    pub summary_json: bool,
    /// Log format.
    #[arg(long, value_enum, default_value_t)]
    pub log_format: rt::LogFormat,
}

fn ranged(s: &str, lo: f64, hi: f64) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(format!(
            "expected a rate in Hz from {lo} to {hi}, got '{s}'"
        )),
    }
}

fn rate(s: &str) -> Result<f64, String> {
    ranged(s, 1.0, 500.0)
}

fn diagnostics_rate(s: &str) -> Result<f64, String> {
    ranged(s, 0.1, 10.0)
}

/// Why the gateway stopped, each with its exit status.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// The scenario file (2).
    #[error(transparent)]
    Scenario(#[from] scenario::ConfigError),
    /// The scenario's URDF, read for the frames (2).
    #[error("{file}: {reason}")]
    Urdf {
        /// The URDF file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A flag (2).
    #[error("{0}")]
    Flag(String),
    /// The iceoryx2 namespace or prefix (2).
    #[error("{0}")]
    Namespace(String),
    /// iceoryx2 failed (1).
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// ROS 2 failed (1).
    #[error("ROS 2: {what}: {reason}")]
    Ros {
        /// What was being made.
        what: String,
        /// `ros2-client`'s error.
        reason: String,
    },
}

impl HasExitStatus for GatewayError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Scenario(_) | Self::Urdf { .. } | Self::Flag(_) | Self::Namespace(_) => {
                ExitStatus::Config
            }
            Self::Ipc(_) | Self::Ros { .. } => ExitStatus::Runtime,
        }
    }
}

fn ros<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> GatewayError {
    let what = what.into();
    move |e| GatewayError::Ros {
        what,
        reason: format!("{e:?}"),
    }
}

/// ROS time now: the system clock (what a ROS node without `use_sim_time` stamps with).
/// The tip's desired pose of a telemetry sample, as ROS's `Pose` (its quaternion x, y, z,
/// w; telemetry's w first); `None` unless the position is finite and the orientation a
/// unit quaternion (norm 1 within 1e-6: telemetry is read from shared memory, and it is all
/// 0 before the controller's first tick).
fn desired_pose(t: &Telemetry) -> Option<Pose> {
    let (p, q) = (t.tip_position_desired_m, t.tip_orientation_desired);
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    (p.iter().all(|x| x.is_finite()) && (norm - 1.0).abs() <= 1e-6).then_some(Pose {
        position: Point {
            x: p[0],
            y: p[1],
            z: p[2],
        },
        orientation: Quaternion {
            x: q[1],
            y: q[2],
            z: q[3],
            w: q[0],
        },
    })
}

fn now() -> Time {
    Time::from_ns(system_ns())
}

/// The gateway's publishers and subscriptions; dropped before the node (field order).
struct Endpoints {
    pose_goals: Subscription<PoseStamped>,
    waypoint_goals: Subscription<PoseArray>,
    stream_goals: Subscription<PoseStamped>,
    commands: Subscription<StringMsg>,
    status: Publisher<StringMsg>,
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    tip_actual: Publisher<PoseStamped>,
    tip_desired: Publisher<PoseStamped>,
    tracking_error: Publisher<Float64MultiArray>,
    diagnostics: Publisher<DiagnosticArray>,
}

/// The topic names, absolute (the namespace's and ROS's own).
#[derive(Clone, Debug)]
pub struct Topics {
    /// `<ns>/goal/pose`.
    pub pose: String,
    /// `<ns>/goal/waypoints`.
    pub waypoints: String,
    /// `<ns>/goal/stream`.
    pub stream: String,
    /// `<ns>/goal/command`.
    pub command: String,
    /// `<ns>/goal/status`.
    pub status: String,
    /// `<ns>/tip/actual`.
    pub tip_actual: String,
    /// `<ns>/tip/desired`.
    pub tip_desired: String,
    /// `<ns>/tracking_error`.
    pub tracking_error: String,
}

impl Topics {
    /// Under `namespace` (absolute, no trailing `/`; `/` alone for none).
    #[must_use]
    pub fn under(namespace: &str) -> Self {
        let ns = namespace.trim_end_matches('/');
        let t = |s: &str| format!("{ns}/{s}");
        Self {
            pose: t("goal/pose"),
            waypoints: t("goal/waypoints"),
            stream: t("goal/stream"),
            command: t("goal/command"),
            status: t("goal/status"),
            tip_actual: t("tip/actual"),
            tip_desired: t("tip/desired"),
            tracking_error: t("tracking_error"),
        }
    }
}

fn topic<M: RosMessage>(
    node: &mut Node,
    name: &str,
    q: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, GatewayError> {
    let n = ros2_bridge::config::topic_name(name).map_err(GatewayError::Flag)?;
    node.create_topic(&n, M::type_name(), q)
        .map_err(ros(format!("the topic {name}")))
}

fn publisher<M: RosMessage + Message>(
    node: &mut Node,
    name: &str,
    q: QosProfile,
) -> Result<Publisher<M>, GatewayError> {
    let t = topic::<M>(node, name, &q)?;
    node.create_publisher::<M>(&t, Some(q))
        .map_err(ros(format!("advertise {name}")))
}

fn subscription<M: RosMessage + Message + 'static>(
    node: &mut Node,
    name: &str,
    q: QosProfile,
) -> Result<Subscription<M>, GatewayError> {
    let t = topic::<M>(node, name, &q)?;
    node.create_subscription::<M>(&t, Some(q))
        .map_err(ros(format!("subscribe to {name}")))
}

impl Endpoints {
    fn new(node: &mut Node, t: &Topics) -> Result<Self, GatewayError> {
        Ok(Self {
            pose_goals: subscription(node, &t.pose, qos::GOALS)?,
            waypoint_goals: subscription(node, &t.waypoints, qos::GOALS)?,
            stream_goals: subscription(node, &t.stream, qos::STREAM)?,
            commands: subscription(node, &t.command, qos::GOALS)?,
            status: publisher(node, &t.status, qos::STATUS)?,
            tf: publisher(node, "/tf", qos::TF)?,
            tf_static: publisher(node, "/tf_static", qos::TF_STATIC)?,
            tip_actual: publisher(node, &t.tip_actual, qos::OUT)?,
            tip_desired: publisher(node, &t.tip_desired, qos::OUT)?,
            tracking_error: publisher(node, &t.tracking_error, qos::OUT)?,
            diagnostics: publisher(node, "/diagnostics", qos::OUT)?,
        })
    }
}

/// Takes every message waiting on `sub` with its writer's DDS source timestamp (ROS
/// time, ns); an undecodable one is logged (once per topic) and skipped.
fn drain_stamped<M: 'static + serde::de::DeserializeOwned>(
    sub: &Subscription<M>,
    topic: &str,
    warned: &mut bool,
) -> Vec<(M, Option<i64>)> {
    let mut out = Vec::new();
    loop {
        match sub.take() {
            Ok(Some((m, info))) => {
                out.push((m, info.source_timestamp().map(|t| t.to_nanos())));
            }
            Ok(None) => return out,
            Err(e) => {
                if !*warned {
                    tracing::warn!(topic, "an undecodable message ignored: {e}");
                    *warned = true;
                }
                return out;
            }
        }
    }
}

/// Takes every message waiting on `sub` (as [`drain_stamped`]).
fn drain<M: 'static + serde::de::DeserializeOwned>(
    sub: &Subscription<M>,
    topic: &str,
    warned: &mut bool,
) -> Vec<M> {
    drain_stamped(sub, topic, warned)
        .into_iter()
        .map(|(m, _)| m)
        .collect()
}

/// Stamps further than this from now [ns] are not taken as a setpoint's sample time.
const STAMP_WINDOW_NS: u64 = 1_000_000_000;

/// A stream setpoint's sample time on this host's `CLOCK_MONOTONIC` [ns], which the
/// controller differentiates to predict the stream between setpoints: the message's
/// header stamp if it is set and within a second of now (ROS time: the system clock,
/// `now_sys_ns`), else the writer's DDS source timestamp on the same terms, else
/// `now_mono_ns`, when the gateway took it.
#[must_use]
pub fn sample_time(stamp: &Time, source_ns: Option<i64>, now_mono_ns: u64, now_sys_ns: u64) -> u64 {
    let near = |t: u64| (t > 0 && now_sys_ns.abs_diff(t) <= STAMP_WINDOW_NS).then_some(t);
    let t = near(stamp.as_ns()).or_else(|| source_ns.and_then(|s| near(u64::try_from(s).ok()?)));
    t.map_or(now_mono_ns, |t| {
        // now_mono − (now_sys − t), in either direction.
        if t <= now_sys_ns {
            now_mono_ns.saturating_sub(now_sys_ns - t)
        } else {
            now_mono_ns.saturating_add(t - now_sys_ns)
        }
    })
}

fn system_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Logs a failed write once per topic.
fn sent<E: std::fmt::Display>(r: Result<(), E>, topic: &str, warned: &mut bool) {
    if let Err(e) = r
        && !*warned
    {
        tracing::warn!(topic, "a message could not be published: {e}");
        *warned = true;
    }
}

/// The gateway's goal client: its instance, its request numbering, its ports once the
/// controller's goal services exist.
struct Client {
    ports: Option<ClientPorts>,
    instance: u64,
    sequence: u64,
}

impl Client {
    fn send(&mut self, mut r: GoalRequest) -> Result<(), String> {
        let Some(ports) = &self.ports else {
            return Err("no controller takes goals on this prefix yet".into());
        };
        self.sequence += 1;
        r.sequence = self.sequence;
        r.client_instance = self.instance;
        if r.timestamp_ns == 0 {
            r.timestamp_ns = rt::monotonic_ns();
        }
        ports.send(&r).map_err(|e| e.to_string())
    }
}

/// The gateway's state between two polls.
struct Gateway {
    prefix: String,
    topics: Topics,
    frames: LinkFrames,
    goals: Goals,
    client: Client,
    counts: Counts,
    /// The newest telemetry, when it came, and the one the previous diagnostics used.
    telemetry: Option<(Telemetry, Instant)>,
    reported: Option<Telemetry>,
    /// The newest joint state and the sequence last published.
    state: Option<JointState>,
    published_state: u64,
    /// The stream's goal id and the sample time of its last setpoint sent [ns].
    stream_sent: Option<(u64, u64)>,
    warned: [bool; 16],
}

impl Gateway {
    fn refuse(&mut self, ep: &Endpoints, topic: &str, e: &Refusal) {
        self.counts.goals_refused += 1;
        tracing::warn!(topic, "goal refused: {e}");
        let data = json!({"state": "RefusedByGateway", "topic": topic, "message": e.to_string()})
            .to_string();
        sent(
            ep.status.publish(StringMsg { data }),
            &self.topics.status,
            &mut self.warned[0],
        );
    }

    fn send(&mut self, ep: &Endpoints, topic: &str, r: Result<GoalRequest, Refusal>) {
        let r = match r {
            Ok(r) => r,
            Err(e) => return self.refuse(ep, topic, &e),
        };
        let (id, kind) = (r.goal_id, r.kind().map_or("?", |k| k.name()));
        match self.client.send(r) {
            Ok(()) => {
                self.counts.goals_sent += 1;
                if kind != "Stream" {
                    tracing::info!(topic, goal = id, kind, "goal sent");
                }
            }
            Err(reason) => {
                self.counts.goals_refused += 1;
                tracing::warn!(topic, goal = id, "goal not sent: {reason}");
                let data = json!({"state": "RefusedByGateway", "topic": topic, "goal_id": id, "message": reason}).to_string();
                sent(
                    ep.status.publish(StringMsg { data }),
                    &self.topics.status,
                    &mut self.warned[0],
                );
            }
        }
    }

    fn goals_in(&mut self, ep: &Endpoints) {
        let t = self.topics.clone();
        for m in drain(&ep.pose_goals, &t.pose, &mut self.warned[1]) {
            let r = self.goals.move_to(&m.header.frame_id, &m.pose);
            self.send(ep, &t.pose, r);
        }
        for m in drain(&ep.waypoint_goals, &t.waypoints, &mut self.warned[2]) {
            let r = self.goals.waypoints(&m.header.frame_id, &m.poses);
            self.send(ep, &t.waypoints, r);
        }
        // A stream is newest-wins: of the setpoints that came since the last poll only
        // the newest is sent, at its sample time; one not newer than the stream's last is
        // dropped (the controller predicts by the difference of the setpoints' times).
        if let Some((m, source)) =
            drain_stamped(&ep.stream_goals, &t.stream, &mut self.warned[3]).pop()
        {
            let at = sample_time(&m.header.stamp, source, rt::monotonic_ns(), system_ns());
            let r = self
                .goals
                .setpoint(&m.header.frame_id, &m.pose)
                .map(|mut r| {
                    r.timestamp_ns = at;
                    r
                });
            match r {
                Ok(r)
                    if self
                        .stream_sent
                        .is_some_and(|(id, last)| id == r.goal_id && at <= last) =>
                {
                    tracing::debug!(
                        goal = r.goal_id,
                        "a setpoint not newer than the last dropped"
                    );
                }
                Ok(r) => {
                    self.stream_sent = Some((r.goal_id, at));
                    self.send(ep, &t.stream, Ok(r));
                }
                Err(e) => self.send(ep, &t.stream, Err(e)),
            }
        }
        for m in drain(&ep.commands, &t.command, &mut self.warned[4]) {
            let r = self.goals.command(&m.data);
            self.send(ep, &t.command, r);
        }
    }

    fn statuses_out(&mut self, ep: &Endpoints) {
        let Some(ports) = &self.client.ports else {
            return;
        };
        let mut statuses = Vec::new();
        loop {
            match ports.next_status() {
                Ok(Some(s)) => statuses.push(s),
                Ok(None) => break,
                Err(e) => {
                    if !self.warned[5] {
                        tracing::warn!("goal statuses: {e}");
                        self.warned[5] = true;
                    }
                    break;
                }
            }
        }
        for s in statuses {
            let mine = s.client_instance == self.client.instance;
            if mine {
                self.goals.on_status(&s);
            }
            let mut v = tools::goal_client::to_json(&s);
            v["from_this_gateway"] = json!(mine);
            self.counts.statuses += 1;
            sent(
                ep.status.publish(StringMsg {
                    data: v.to_string(),
                }),
                &self.topics.status,
                &mut self.warned[6],
            );
        }
    }

    fn telemetry_in(&mut self, ep: &Endpoints, monitor: &MonitorPorts) {
        while let Ok(Some(_)) = monitor.histograms() {}
        while let Ok(Some(t)) = monitor.telemetry() {
            self.counts.telemetry += 1;
            self.telemetry = Some((t, Instant::now()));
            let stamp = now();
            if let Some(pose) = desired_pose(&t) {
                let msg = PoseStamped {
                    header: Header {
                        stamp,
                        frame_id: self.frames.base().to_owned(),
                    },
                    pose,
                };
                sent(
                    ep.tip_desired.publish(msg),
                    &self.topics.tip_desired,
                    &mut self.warned[7],
                );
            }
            let e = [t.position_error_m, t.orientation_error_rad];
            if e.iter().all(|x| x.is_finite()) {
                let msg = Float64MultiArray {
                    layout: MultiArrayLayout {
                        dim: vec![MultiArrayDimension {
                            label: "position_error_m,orientation_error_rad".into(),
                            size: 2,
                            stride: 2,
                        }],
                        data_offset: 0,
                    },
                    data: e.to_vec(),
                };
                sent(
                    ep.tracking_error.publish(msg),
                    &self.topics.tracking_error,
                    &mut self.warned[8],
                );
            }
        }
    }

    /// The chain's q of a joint state, if it is the chain's and finite.
    fn q(&mut self, s: &JointState) -> Option<Vec<f64>> {
        let n = self.frames.dof();
        let q = s.q.get(..n)?;
        if s.joint_count as usize != n || !q.iter().all(|x| x.is_finite()) {
            self.counts.states_refused += 1;
            if !self.warned[9] {
                tracing::warn!(
                    joint_count = s.joint_count,
                    chain = n,
                    "a joint state not of the scenario's chain, or not finite: not published"
                );
                self.warned[9] = true;
            }
            return None;
        }
        Some(q.to_vec())
    }

    fn poses_out(&mut self, ep: &Endpoints) {
        let Some(s) = self.state else { return };
        if s.sequence == self.published_state {
            return;
        }
        self.published_state = s.sequence;
        let Some(q) = self.q(&s) else { return };
        let stamp = now();
        let transforms = self
            .frames
            .moving(&q)
            .map(|f| TransformStamped {
                header: Header {
                    stamp,
                    frame_id: f.parent.to_owned(),
                },
                child_frame_id: f.child.to_owned(),
                transform: Transform::from(&f.pose),
            })
            .collect();
        sent(
            ep.tf.publish(TFMessage { transforms }),
            "/tf",
            &mut self.warned[10],
        );
        let tip = PoseStamped {
            header: Header {
                stamp,
                frame_id: self.frames.base().to_owned(),
            },
            pose: Pose::from(&self.frames.tip_pose(&q)),
        };
        sent(
            ep.tip_actual.publish(tip),
            &self.topics.tip_actual,
            &mut self.warned[11],
        );
        self.counts.states_published += 1;
    }

    fn diagnostics_out(&mut self, ep: &Endpoints) {
        let seen = self.telemetry.as_ref().map(|(t, at)| Seen {
            newest: t,
            age_s: at.elapsed().as_secs_f64(),
            previous: self.reported.as_ref(),
        });
        let a = diag::diagnostics(now(), &self.prefix, seen, &self.counts);
        sent(
            ep.diagnostics.publish(a),
            "/diagnostics",
            &mut self.warned[12],
        );
        self.reported = self.telemetry.map(|(t, _)| t);
    }

    fn static_frames(&self) -> TFMessage {
        let stamp = now();
        TFMessage {
            transforms: self
                .frames
                .fixed()
                .map(|f| TransformStamped {
                    header: Header {
                        stamp,
                        frame_id: f.parent.to_owned(),
                    },
                    child_frame_id: f.child.to_owned(),
                    transform: Transform::from(&f.pose),
                })
                .collect(),
        }
    }
}

/// Runs the gateway until `stop` (or `--duration`); returns its counts.
///
/// # Errors
/// [`GatewayError`].
pub fn run(args: &GatewayArgs, stop: &AtomicBool) -> Result<Counts, GatewayError> {
    let scenario = scenario::Scenario::load(&args.scenario)?;
    let c = &scenario.chain;
    let urdf = |reason: String| GatewayError::Urdf {
        file: c.file.clone(),
        reason,
    };
    let text = model::file::read_text(&c.file).map_err(|e| urdf(e.to_string()))?;
    let frames = LinkFrames::new(&text, &c.joint_names, &c.base, &c.tip).map_err(urdf)?;
    let names = ServiceNames::new(&args.prefix)
        .map_err(|e| GatewayError::Namespace(format!("--prefix: {e}")))?;
    let ns = Namespace::open(args.ipc_root.as_deref())
        .map_err(|e| GatewayError::Namespace(e.to_string()))?;
    let mut monitor =
        MonitorPorts::new(&names, &ns).map_err(|e| GatewayError::Ipc(e.to_string()))?;

    let context = Context::with_options(ContextOptions::new().domain_id(args.domain_id))
        .map_err(ros("join the DDS domain"))?;
    let name = NodeName::new(&args.namespace, &args.node_name).map_err(|e| {
        GatewayError::Flag(format!(
            "--namespace {:?} --node-name {:?}: {e} (expected an absolute namespace, e.g. /rac, and a name of letters, digits and '_')",
            args.namespace, args.node_name
        ))
    })?;
    let mut node = context
        .new_node(
            name,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(ros("create the node"))?;
    let topics = Topics::under(&args.namespace);
    let ep = Endpoints::new(&mut node, &topics)?;
    let spinner = node.spinner().map_err(ros("the node's spinner"))?;
    std::thread::Builder::new()
        .name("ros2-spinner".into())
        .spawn(move || {
            if let Err(e) = futures::executor::block_on(spinner.spin()) {
                tracing::error!("the ROS 2 node's spinner stopped: {e}");
            }
        })
        .map_err(|e| GatewayError::Ros {
            what: "spawn the spinner".into(),
            reason: e.to_string(),
        })?;

    let mut gw = Gateway {
        prefix: args.prefix.clone(),
        goals: Goals::new(GoalFrames {
            base: c.base.clone(),
            tip: c.tip.clone(),
        }),
        topics,
        frames,
        client: Client {
            ports: None,
            instance: (rt::monotonic_ns() ^ (u64::from(std::process::id()) << 32)) | 1,
            sequence: 0,
        },
        counts: Counts::default(),
        telemetry: None,
        reported: None,
        state: None,
        published_state: 0,
        stream_sent: None,
        warned: [false; 16],
    };
    sent(
        ep.tf_static.publish(gw.static_frames()),
        "/tf_static",
        &mut gw.warned[13],
    );
    tracing::info!(
        prefix = %args.prefix,
        domain = args.domain_id,
        namespace = %args.namespace,
        base = %c.base,
        tip = %c.tip,
        "gateway up: goals in on {}, {}, {}, {}",
        gw.topics.pose, gw.topics.waypoints, gw.topics.stream, gw.topics.command
    );

    let start = Instant::now();
    let pose_period = Duration::from_secs_f64(1.0 / args.pose_rate_hz);
    let diag_period = Duration::from_secs_f64(1.0 / args.diagnostics_rate_hz);
    let (mut next_pose, mut next_diag, mut next_open) = (start, start + diag_period, start);
    let (mut telemetry_open, mut states_open) = (false, false);
    while !stop.load(Ordering::Relaxed)
        && args
            .duration
            .is_none_or(|d| start.elapsed().as_secs_f64() < d)
    {
        let t = Instant::now();
        if t >= next_open {
            next_open = t + REOPEN;
            if !telemetry_open {
                telemetry_open = monitor.open_missing().unwrap_or(false);
            }
            if !states_open {
                states_open = monitor.watch_states().is_ok();
            }
            if gw.client.ports.is_none() {
                match ClientPorts::open(&names, &ns) {
                    Ok(p) => {
                        tracing::info!(
                            instance = format!("{:#x}", gw.client.instance),
                            "the controller's goal services are open"
                        );
                        gw.client.ports = Some(p);
                    }
                    Err(OpenError::Missing { .. }) => {}
                    Err(e) => {
                        if !gw.warned[14] {
                            tracing::warn!("the goal services: {e}");
                            gw.warned[14] = true;
                        }
                    }
                }
            }
        }
        gw.goals_in(&ep);
        gw.statuses_out(&ep);
        gw.telemetry_in(&ep, &monitor);
        while let Ok(Some(s)) = monitor.state() {
            gw.state = Some(s);
        }
        if t >= next_pose {
            next_pose += pose_period;
            if next_pose < t {
                next_pose = t + pose_period;
            }
            gw.poses_out(&ep);
        }
        if t >= next_diag {
            next_diag += diag_period;
            gw.diagnostics_out(&ep);
        }
        std::thread::sleep(POLL);
    }
    let counts = gw.counts;
    drop(ep);
    drop(node);
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_are_under_the_namespace() {
        let t = Topics::under("/rac");
        assert_eq!(
            (t.pose.as_str(), t.status.as_str()),
            ("/rac/goal/pose", "/rac/goal/status")
        );
        assert_eq!(Topics::under("/").tip_actual, "/tip/actual");
    }

    #[test]
    fn the_desired_pose_is_ros_ordered_and_only_of_a_unit_quaternion() {
        let mut t = Telemetry::zeroed();
        t.tip_position_desired_m = [0.5, -0.1, 0.3];
        assert_eq!(desired_pose(&t), None, "all 0 before the first tick");
        t.tip_orientation_desired = [0.0, 0.6, 0.0, 0.8];
        let pose = desired_pose(&t).unwrap();
        assert_eq!(
            pose.position,
            Point {
                x: 0.5,
                y: -0.1,
                z: 0.3
            }
        );
        assert_eq!(
            pose.orientation,
            Quaternion {
                x: 0.6,
                y: 0.0,
                z: 0.8,
                w: 0.0
            }
        );
        t.tip_orientation_desired = [1.0, 0.0, 0.0, 0.01];
        assert_eq!(desired_pose(&t), None, "not unit");
        t.tip_orientation_desired = [1.0, 0.0, 0.0, 0.0];
        t.tip_position_desired_m[1] = f64::NAN;
        assert_eq!(desired_pose(&t), None, "not finite");
    }

    #[test]
    fn a_setpoints_time_is_its_stamp_or_its_source_time_or_now_on_the_monotonic_clock() {
        let (mono, sys) = (50_000_000_000u64, 1_700_000_000_000_000_000u64);
        let stamp = Time::from_ns(sys - 30_000_000);
        assert_eq!(sample_time(&stamp, None, mono, sys), mono - 30_000_000);
        let ahead = Time::from_ns(sys + 2_000_000);
        assert_eq!(sample_time(&ahead, None, mono, sys), mono + 2_000_000);
        // Unset or far stamps: the source timestamp, else now.
        let source = Some((sys - 5_000_000) as i64);
        assert_eq!(
            sample_time(&Time::default(), source, mono, sys),
            mono - 5_000_000
        );
        let stale = Time::from_ns(sys - 5_000_000_000);
        assert_eq!(sample_time(&stale, source, mono, sys), mono - 5_000_000);
        assert_eq!(sample_time(&stale, None, mono, sys), mono);
        assert_eq!(sample_time(&Time::default(), Some(-4), mono, sys), mono);
    }

    #[test]
    fn rates_out_of_range_are_refused_naming_the_range() {
        assert_eq!(rate("50"), Ok(50.0));
        let e = rate("0").unwrap_err();
        assert!(e.contains("1 to 500") && e.contains("'0'"), "{e}");
        assert!(diagnostics_rate("nan").is_err());
    }
}
