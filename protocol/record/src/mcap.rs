//! Recordings in MCAP (<https://mcap.dev>), the format rosbag2, Foxglove and PlotJuggler
//! read: every message JSON-encoded with a JSON schema (`jsonschema`), so a viewer needs
//! no plugin, the poses under Foxglove's well-known schema names.
//!
//! | topic | schema | per | what |
//! |---|---|---|---|
//! | [`JOINT_STATES`] | `sensor_msgs/msg/JointState` (its fields, as JSON) | row | measured q [rad or m], q̇ [rad/s or m/s]; `header.stamp` the row's time |
//! | [`COMMAND`] | `rac.TorqueCommand` | row | τ [N·m or N] (controller: commanded; plant: applied), the saturation bits and the saturated joints' names, the state's `state_sequence`, the row's time `t` [s] exactly (the stamps are whole nanoseconds) |
//! | [`TF`] | `foxglove.FrameTransforms` | tick | base → `tip_desired`, base → `tip_actual` (base: the chain's base link, [`BASE_FRAME`] without one), and every joint of the chain: its parent link → its child link at the row's q ([`tf`](super::tf)) |
//! | [`TF_STATIC`] | `foxglove.FrameTransforms` | once | every other URDF joint (fixed, or off the chain and locked at 0): parent link → child link, stamped 0 |
//! | [`TIP_DESIRED`], [`TIP_ACTUAL`] | `foxglove.PoseInFrame` | tick | the tip poses in `base` [m] |
//! | [`TIP_TWIST`] | `rac.TipTwist` | tick | desired and measured tip-point twists (angular [rad/s], linear [m/s], base frame) |
//! | [`TRACKING`] | `rac.TrackingError` | tick | p_d − p_c [m], rotation vector of q_d·q_c* [rad], velocity errors, their norms |
//! | [`TIMING`] | `rac.TickTiming` | tick | wake-up lateness, compute, state age, state → torque [ns] |
//! | [`EVENTS`] | `foxglove.Log` | event | lifecycle changes, faults, the stop |
//! | [`TELEMETRY`] | `rac.Telemetry` | 10 Hz | the counters and latency percentiles the monitor sees |
//! | [`ROBOT_DESCRIPTION`] | `std_msgs/msg/String` | once | the URDF |
//! | [`APPLIED`](crate::goals::APPLIED) | `rac.GoalApplied` | goal | a goal the loop applied: its tick's `t` [s], its latency [ns], the resolved request ([`crate::goals`]) |
//! | [`STATUS`](crate::goals::STATUS) | `rac.GoalStatus` | status | a goal status the controller published (every field of `GoalStatus`) |
//!
//! "tick" rows are a controller's ([`Columns::Tracking`]); a plant's rows have the first
//! two topics only. Every message's `log_time` and `publish_time` are the row's time `t`
//! [ns] on the run's clock (t = 0 at the first tick), so a lockstep run gives the same
//! file twice; its `sequence` is the row's index, on every per-row topic. The `rac`
//! metadata record holds the header ([`Header::metadata`], `joints` as a JSON array,
//! `columns`); attachments hold the URDF and the scenario.
//!
//! Numbers are written as Rust's `{:e}` (shortest round-trip) and read back with
//! `serde_json`'s exact parser, so a value read equals the value written, bit for bit
//! (what `rac replay` needs); a non-finite value is `null`. Chunks are uncompressed (no C
//! library to build) and closed at least every [`CHUNK_PERIOD`], so a process killed
//! mid-run leaves a file readable up to its last closed chunk.

use crate::entry::{Entry, Event, EventKind, Sink};
use crate::goals::{self, Applied, GoalEntry};
use crate::json::{array, latency, names, number, stamp, twist, wxyz, xyz};
use crate::tf::LinkFrames;
use crate::{Attachment, Columns, Header, RecordError, Row};
use mcap::records::{MessageHeader, Metadata, Record};
use protocol::controller_to_client::GoalStatus;
use protocol::controller_to_monitor::Telemetry;
use serde_json::Value;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// Measured joint state, per row.
pub const JOINT_STATES: &str = "/joint_states";
/// Torque command (or applied torque), per row.
pub const COMMAND: &str = "/command";
/// The tip frames and the chain's links, per tick.
pub const TF: &str = "/tf";
/// The URDF's constant link transforms, once.
pub const TF_STATIC: &str = "/tf_static";
/// Desired tip pose, per tick.
pub const TIP_DESIRED: &str = "/tip/desired";
/// Measured tip pose, per tick.
pub const TIP_ACTUAL: &str = "/tip/actual";
/// Tip twists, per tick.
pub const TIP_TWIST: &str = "/tip/twist";
/// Tracking errors, per tick.
pub const TRACKING: &str = "/tracking";
/// Loop timings, per tick.
pub const TIMING: &str = "/timing";
/// Lifecycle changes, faults, the stop.
pub const EVENTS: &str = "/events";
/// Telemetry, as published.
pub const TELEMETRY: &str = "/telemetry";
/// The URDF, once.
pub const ROBOT_DESCRIPTION: &str = "/robot_description";

/// A chunk is closed (written whole) at least this often.
pub const CHUNK_PERIOD: Duration = Duration::from_millis(500);

/// The frame the poses are in when the header names no base link (metadata
/// `robot_base`).
pub const BASE_FRAME: &str = "base";

const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nsec"]}"#;

fn vector3() -> String {
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]}"#.into()
}

fn quaternion() -> String {
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}"#.into()
}

fn numbers() -> &'static str {
    r#"{"type":"array","items":{"type":["number","null"]}}"#
}

/// The topics, their schema names and JSON schemas, in channel order.
fn schemas(columns: Columns) -> Vec<(&'static str, &'static str, String)> {
    let (v3, q) = (vector3(), quaternion());
    let stats = r#"{"type":"object","properties":{"count":{"type":"integer"},"p50_ns":{"type":"integer"},"p99_ns":{"type":"integer"},"p999_ns":{"type":"integer"},"max_ns":{"type":"integer"}},"required":["count","p50_ns","p99_ns","p999_ns","max_ns"]}"#;
    let pose = format!(
        r#"{{"type":"object","properties":{{"position":{v3},"orientation":{q}}},"required":["position","orientation"]}}"#
    );
    let twist = format!(
        r#"{{"type":"object","properties":{{"angular":{v3},"linear":{v3}}},"required":["angular","linear"]}}"#
    );
    let n = numbers();
    let mut all = vec![
        (
            JOINT_STATES,
            "sensor_msgs/msg/JointState",
            format!(
                r#"{{"type":"object","properties":{{"header":{{"type":"object","properties":{{"stamp":{TIME},"frame_id":{{"type":"string"}}}},"required":["stamp","frame_id"]}},"name":{{"type":"array","items":{{"type":"string"}}}},"position":{n},"velocity":{n},"effort":{n}}},"required":["header","name","position","velocity","effort"]}}"#
            ),
        ),
        (
            COMMAND,
            "rac.TorqueCommand",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"t":{{"type":"number"}},"state_sequence":{{"type":"integer","minimum":0}},"tau":{n},"saturated":{{"type":"integer","minimum":0}},"saturated_joints":{{"type":"array","items":{{"type":"string"}}}}}},"required":["timestamp","t","state_sequence","tau","saturated","saturated_joints"]}}"#
            ),
        ),
    ];
    if columns == Columns::Joints {
        return all;
    }
    all.extend([
        (TF, "foxglove.FrameTransforms", frame_transforms(&v3, &q)),
        (TIP_DESIRED, "foxglove.PoseInFrame", pose_in_frame(&pose)),
        (TIP_ACTUAL, "foxglove.PoseInFrame", pose_in_frame(&pose)),
        (
            TIP_TWIST,
            "rac.TipTwist",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"desired":{twist},"actual":{twist}}},"required":["timestamp","frame_id","desired","actual"]}}"#
            ),
        ),
        (
            TRACKING,
            "rac.TrackingError",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"position":{v3},"orientation":{v3},"angular_velocity":{v3},"linear_velocity":{v3},"position_norm":{{"type":"number"}},"orientation_angle":{{"type":"number"}}}},"required":["timestamp","position","orientation","angular_velocity","linear_velocity","position_norm","orientation_angle"]}}"#
            ),
        ),
        (
            TIMING,
            "rac.TickTiming",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"wake_lateness_ns":{{"type":"integer"}},"compute_ns":{{"type":"integer"}},"state_age_ns":{{"type":"integer"}},"state_to_torque_ns":{{"type":"integer"}}}},"required":["timestamp","wake_lateness_ns","compute_ns","state_age_ns","state_to_torque_ns"]}}"#
            ),
        ),
        (
            EVENTS,
            "foxglove.Log",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"level":{{"type":"integer","enum":[0,1,2,3,4,5]}},"message":{{"type":"string"}},"name":{{"type":"string"}},"file":{{"type":"string"}},"line":{{"type":"integer","minimum":0}}}},"required":["timestamp","level","message","name","file","line"]}}"#
            ),
        ),
        (
            TELEMETRY,
            "rac.Telemetry",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"sequence":{{"type":"integer"}},"ticks":{{"type":"integer"}},"overruns":{{"type":"integer"}},"late_states":{{"type":"integer"}},"reused_states":{{"type":"integer"}},"skipped_states":{{"type":"integer"}},"fault_count":{{"type":"integer"}},"fault_code":{{"type":"integer"}},"position_error_m":{{"type":["number","null"]}},"orientation_error_rad":{{"type":["number","null"]}},"wake_lateness":{stats},"compute_time":{stats},"state_age":{stats},"state_to_torque":{stats}}},"required":["timestamp","sequence","ticks","overruns","fault_count","wake_lateness","compute_time","state_age","state_to_torque"]}}"#
            ),
        ),
        (
            ROBOT_DESCRIPTION,
            "std_msgs/msg/String",
            r#"{"type":"object","properties":{"data":{"type":"string"}},"required":["data"]}"#.into(),
        ),
        (TF_STATIC, "foxglove.FrameTransforms", frame_transforms(&v3, &q)),
    ]);
    all.extend(goals::schemas());
    all
}

fn frame_transforms(v3: &str, q: &str) -> String {
    format!(
        r#"{{"type":"object","properties":{{"transforms":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{v3},"rotation":{q}}},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}}}}},"required":["transforms"]}}"#
    )
}

fn pose_in_frame(pose: &str) -> String {
    format!(
        r#"{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{pose}}},"required":["timestamp","frame_id","pose"]}}"#
    )
}

/// The writer thread's MCAP encoder.
pub(crate) struct McapSink {
    w: mcap::Writer<BufWriter<std::fs::File>>,
    header: Header,
    /// Channel ids by topic, in [`schemas`] order.
    channels: Vec<(&'static str, u16)>,
    /// Rows written (the per-row topics' `sequence`).
    rows: u32,
    events: u32,
    telemetry: u32,
    applied: u32,
    statuses: u32,
    /// The newest row's time [ns]: the stamp of telemetry.
    now_ns: u64,
    /// The frame the tip poses are in, as a JSON string.
    base: String,
    /// The URDF's link frames (a controller's recording with a URDF attachment).
    links: Option<LinkFrames>,
    last_chunk: Instant,
    buf: String,
}

fn mcap_io(e: mcap::McapError) -> std::io::Error {
    match e {
        mcap::McapError::Io(e) => e,
        other => std::io::Error::other(other.to_string()),
    }
}

impl McapSink {
    /// Writes the file's start (schemas, channels, the `rac` metadata, the attachments,
    /// the robot description message) to `out`.
    pub(crate) fn new(out: BufWriter<std::fs::File>, header: Header) -> std::io::Result<Self> {
        let options = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("udq-rac ", env!("CARGO_PKG_VERSION")));
        let mut w = options.create(out).map_err(mcap_io)?;
        let mut channels = Vec::new();
        for (topic, name, schema) in schemas(header.columns) {
            let id = w
                .add_schema(name, "jsonschema", schema.as_bytes())
                .map_err(mcap_io)?;
            let ch = w
                .add_channel(id, topic, "json", &BTreeMap::new())
                .map_err(mcap_io)?;
            channels.push((topic, ch));
        }
        let mut metadata = header.metadata.clone();
        metadata.insert(
            "joints".into(),
            Value::from(header.joints.clone()).to_string(),
        );
        let columns = match header.columns {
            Columns::Joints => "joints",
            Columns::Tracking => "tracking",
        };
        metadata.insert("columns".into(), columns.into());
        w.write_metadata(&Metadata {
            name: "rac".into(),
            metadata,
        })
        .map_err(mcap_io)?;
        for a in &header.attachments {
            w.attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                data: Cow::Borrowed(&a.data),
            })
            .map_err(mcap_io)?;
        }
        let base = header
            .metadata
            .get("robot_base")
            .map_or(BASE_FRAME, String::as_str);
        let base = Value::from(base).to_string();
        let mut sink = Self {
            w,
            header,
            channels,
            rows: 0,
            events: 0,
            telemetry: 0,
            applied: 0,
            statuses: 0,
            now_ns: 0,
            base,
            links: None,
            last_chunk: Instant::now(),
            buf: String::with_capacity(16384),
        };
        let urdf = sink
            .header
            .attachments
            .iter()
            .find(|a| a.media_type == URDF_MEDIA_TYPE)
            .map(|a| {
                (
                    a.name.clone(),
                    String::from_utf8_lossy(&a.data).into_owned(),
                )
            });
        if let (Some((name, urdf)), Columns::Tracking) = (urdf, sink.header.columns) {
            let links = LinkFrames::new(&urdf, &sink.header.joints)
                .map_err(|e| std::io::Error::other(format!("attachment {name}: {e}")))?;
            sink.buf = serde_json::json!({ "data": urdf }).to_string();
            sink.emit(ROBOT_DESCRIPTION, 0, 0)?;
            sink.buf.clear();
            sink.buf.push_str(r#"{"transforms":["#);
            let first = sink.buf.len();
            links.write_fixed(&mut sink.buf, 0);
            if sink.buf[first..].starts_with(',') {
                sink.buf.remove(first);
            }
            sink.buf.push_str("]}");
            sink.emit(TF_STATIC, 0, 0)?;
            sink.links = Some(links);
        }
        Ok(sink)
    }

    /// Writes `self.buf` on `topic`.
    fn emit(&mut self, topic: &str, sequence: u32, time_ns: u64) -> std::io::Result<()> {
        let Some(&(_, channel_id)) = self.channels.iter().find(|(t, _)| *t == topic) else {
            return Ok(());
        };
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.w
            .write_to_known_channel(&header, self.buf.as_bytes())
            .map_err(mcap_io)
    }

    fn row(&mut self, r: &Row) -> std::io::Result<()> {
        let (seq, ns) = (self.rows, time_ns(r.t));
        self.now_ns = ns;
        let n = self.header.joints.len();
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"header":{"stamp":"#);
        stamp(b, ns);
        b.push_str(r#","frame_id":""},"name":"#);
        names(b, self.header.joints.iter());
        b.push_str(r#","position":"#);
        array(b, &r.q[..n]);
        b.push_str(r#","velocity":"#);
        array(b, &r.qd[..n]);
        b.push_str(r#","effort":[]}"#);
        self.emit(JOINT_STATES, seq, ns)?;
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"timestamp":"#);
        stamp(b, ns);
        b.push_str(r#","t":"#);
        number(b, r.t);
        let _ = write!(b, r#","state_sequence":{},"tau":"#, r.state_sequence);
        array(b, &r.tau[..n]);
        let _ = write!(b, r#","saturated":{},"saturated_joints":"#, r.saturated);
        let joints = &self.header.joints;
        names(
            b,
            joints
                .iter()
                .enumerate()
                .filter(|(i, _)| r.saturated >> i & 1 == 1)
                .map(|(_, j)| j),
        );
        b.push('}');
        self.emit(COMMAND, seq, ns)?;
        if self.header.columns == Columns::Tracking {
            self.tick(r, seq, ns)?;
        }
        self.rows = self.rows.wrapping_add(1);
        Ok(())
    }

    /// The controller's per-tick topics.
    fn tick(&mut self, r: &Row, seq: u32, ns: u64) -> std::io::Result<()> {
        let b = &mut self.buf;
        b.clear();
        let base = &self.base;
        b.push_str(r#"{"transforms":["#);
        for (i, (child, p)) in [("tip_desired", &r.desired), ("tip_actual", &r.actual)]
            .into_iter()
            .enumerate()
        {
            if i > 0 {
                b.push(',');
            }
            b.push_str(r#"{"timestamp":"#);
            stamp(b, ns);
            let _ = write!(
                b,
                r#","parent_frame_id":{base},"child_frame_id":"{child}","translation":"#
            );
            xyz(b, &p[..3]);
            b.push_str(r#","rotation":"#);
            wxyz(b, &p[3..]);
            b.push('}');
        }
        if let Some(links) = &self.links {
            links.write_moving(b, ns, &r.q[..self.header.joints.len()]);
        }
        b.push_str("]}");
        self.emit(TF, seq, ns)?;
        for (topic, p) in [(TIP_DESIRED, r.desired), (TIP_ACTUAL, r.actual)] {
            let b = &mut self.buf;
            b.clear();
            b.push_str(r#"{"timestamp":"#);
            stamp(b, ns);
            let _ = write!(b, r#","frame_id":{},"pose":{{"position":"#, self.base);
            xyz(b, &p[..3]);
            b.push_str(r#","orientation":"#);
            wxyz(b, &p[3..]);
            b.push_str("}}");
            self.emit(topic, seq, ns)?;
        }
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"timestamp":"#);
        stamp(b, ns);
        let _ = write!(b, r#","frame_id":{},"desired":"#, self.base);
        twist(b, &r.desired_twist);
        b.push_str(r#","actual":"#);
        twist(b, &r.actual_twist);
        b.push('}');
        self.emit(TIP_TWIST, seq, ns)?;
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"timestamp":"#);
        stamp(b, ns);
        let e = &r.pose_error;
        let v = &r.velocity_error;
        for (name, values) in [
            ("position", &e[..3]),
            ("orientation", &e[3..]),
            ("angular_velocity", &v[..3]),
            ("linear_velocity", &v[3..]),
        ] {
            let _ = write!(b, r#","{name}":"#);
            xyz(b, values);
        }
        b.push_str(r#","position_norm":"#);
        number(b, r.position_error());
        b.push_str(r#","orientation_angle":"#);
        number(b, r.orientation_error());
        b.push('}');
        self.emit(TRACKING, seq, ns)?;
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"timestamp":"#);
        stamp(b, ns);
        let [wake, compute, age, to_torque] = r.times_ns;
        let _ = write!(
            b,
            r#","wake_lateness_ns":{wake},"compute_ns":{compute},"state_age_ns":{age},"state_to_torque_ns":{to_torque}}}"#
        );
        self.emit(TIMING, seq, ns)
    }

    fn event(&mut self, e: &Event) -> std::io::Result<()> {
        let ns = time_ns(e.t);
        let level = match e.kind {
            EventKind::Lifecycle | EventKind::Stop => 2,
            EventKind::Fault => 4,
        };
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"timestamp":"#);
        stamp(b, ns);
        let _ = write!(
            b,
            r#","level":{level},"message":{},"name":"{}","file":"","line":0}}"#,
            Value::from(e.text()),
            e.kind.name()
        );
        let seq = self.events;
        self.events = self.events.wrapping_add(1);
        self.emit(EVENTS, seq, ns)
    }

    fn telemetry(&mut self, t: &Telemetry) -> std::io::Result<()> {
        let ns = self.now_ns;
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"timestamp":"#);
        stamp(b, ns);
        let _ = write!(
            b,
            r#","sequence":{},"ticks":{},"overruns":{},"late_states":{},"reused_states":{},"skipped_states":{},"fault_count":{},"fault_code":{},"position_error_m":"#,
            t.sequence,
            t.ticks,
            t.overruns,
            t.late_states,
            t.reused_states,
            t.skipped_states,
            t.fault_count,
            t.fault_code
        );
        number(b, t.position_error_m);
        b.push_str(r#","orientation_error_rad":"#);
        number(b, t.orientation_error_rad);
        for (name, s) in [
            ("wake_lateness", &t.wake_lateness),
            ("compute_time", &t.compute_time),
            ("state_age", &t.state_age),
            ("state_to_torque", &t.state_to_torque),
        ] {
            let _ = write!(b, r#","{name}":"#);
            latency(b, s);
        }
        b.push('}');
        let seq = self.telemetry;
        self.telemetry = self.telemetry.wrapping_add(1);
        self.emit(TELEMETRY, seq, ns)
    }
}

impl Sink for McapSink {
    fn put(&mut self, entry: &Entry) -> std::io::Result<()> {
        match entry {
            Entry::Tick(r) => self.row(r),
            Entry::Event(e) => self.event(e),
            Entry::Telemetry(t) => self.telemetry(t),
        }
    }

    fn goal(&mut self, entry: &GoalEntry) -> std::io::Result<()> {
        self.buf.clear();
        let (topic, seq, ns) = match entry {
            GoalEntry::Applied(a) => {
                goals::encode_applied(&mut self.buf, a);
                self.applied = self.applied.wrapping_add(1);
                (goals::APPLIED, self.applied - 1, time_ns(a.t))
            }
            GoalEntry::Status(s) => {
                goals::encode_status(&mut self.buf, s);
                self.statuses = self.statuses.wrapping_add(1);
                (goals::STATUS, self.statuses - 1, time_ns(s.time_s))
            }
        };
        self.emit(topic, seq, ns)
    }

    fn batch(&mut self) -> std::io::Result<()> {
        if self.last_chunk.elapsed() >= CHUNK_PERIOD {
            self.last_chunk = Instant::now();
            self.w.flush().map_err(mcap_io)?;
        }
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> std::io::Result<()> {
        self.w.finish().map_err(mcap_io)?;
        let mut out = self.w.into_inner();
        out.flush()?;
        out.get_ref().sync_data()
    }
}

/// The media type of a URDF attachment (its text is also the [`ROBOT_DESCRIPTION`]).
pub const URDF_MEDIA_TYPE: &str = "application/xml";

/// `t` [s] as nanoseconds (0 for a negative or non-finite time).
fn time_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

/// What [`read`] found in a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Recorded {
    /// The header: joints, columns, the `rac` metadata, the attachments.
    pub header: Header,
    /// The rows, by their index.
    pub rows: Vec<Row>,
    /// The events: time [s], kind, text.
    pub events: Vec<(f64, String, String)>,
    /// Telemetry messages.
    pub telemetry: usize,
    /// The goals the control loop applied, in order.
    pub goals: Vec<Applied>,
    /// The goal statuses published, in order.
    pub statuses: Vec<GoalStatus>,
    /// `None` if the file is complete; else why reading stopped early (a file cut off
    /// mid-run: what came before is in `rows`).
    pub truncated: Option<String>,
}

/// Reads an MCAP recording this module wrote; a file cut off mid-run is read up to its
/// last complete record ([`Recorded::truncated`] says so).
///
/// # Errors
/// [`RecordError::Mcap`] naming the file and what is wrong (not MCAP, no `rac` metadata,
/// a message that is not what its topic holds).
pub fn read(file: &Path) -> Result<Recorded, RecordError> {
    let bytes = std::fs::read(file).map_err(|e| RecordError::Io {
        file: file.to_owned(),
        reason: e.to_string(),
    })?;
    let bad = |reason: String| RecordError::Mcap {
        file: file.to_owned(),
        reason,
    };
    let records = mcap::read::ChunkFlattener::new(&bytes).map_err(|e| bad(e.to_string()))?;
    let mut reader = Reader::default();
    let mut truncated = None;
    for record in records {
        match record {
            Ok(r) => reader.record(r).map_err(&bad)?,
            Err(e) => {
                truncated = Some(e.to_string());
                break;
            }
        }
    }
    let header = reader.header.ok_or_else(|| match &truncated {
        Some(why) if reader.channels.is_empty() => bad(format!("not an MCAP file: {why}")),
        _ => bad("no `rac` metadata record: not a recording of this project".into()),
    })?;
    Ok(Recorded {
        rows: reader.rows,
        header,
        events: reader.events,
        telemetry: reader.telemetry,
        goals: reader.goals,
        statuses: reader.statuses,
        truncated,
    })
}

#[derive(Default)]
struct Reader {
    header: Option<Header>,
    channels: BTreeMap<u16, String>,
    rows: Vec<Row>,
    events: Vec<(f64, String, String)>,
    telemetry: usize,
    goals: Vec<Applied>,
    statuses: Vec<GoalStatus>,
}

impl Reader {
    fn record(&mut self, record: Record<'_>) -> Result<(), String> {
        match record {
            Record::Metadata(m) if m.name == "rac" => self.header = Some(header(m.metadata)?),
            Record::Attachment { header, data, .. } => {
                if let Some(h) = &mut self.header {
                    h.attachments.push(Attachment {
                        name: header.name,
                        media_type: header.media_type,
                        data: data.into_owned(),
                    });
                }
            }
            Record::Channel(c) => {
                self.channels.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                let topic = self.channels.get(&header.channel_id).cloned();
                let topic = topic.ok_or(format!(
                    "a message on unknown channel {}",
                    header.channel_id
                ))?;
                let at = |e: String| format!("{topic} message {}: {e}", header.sequence);
                let v: Value = serde_json::from_slice(&data).map_err(|e| at(e.to_string()))?;
                self.message(&topic, header.sequence as usize, &v)
                    .map_err(at)?;
            }
            _ => {}
        }
        Ok(())
    }

    fn message(&mut self, topic: &str, seq: usize, v: &Value) -> Result<(), String> {
        let n = self
            .header
            .as_ref()
            .ok_or("a message before the `rac` metadata")?
            .joints
            .len();
        if topic == JOINT_STATES {
            if seq != self.rows.len() {
                return Err(format!("expected row {}", self.rows.len()));
            }
            let mut r = Row::ZERO;
            let s = field(v, "header")?;
            let s = field(s, "stamp")?;
            r.t = uint(field(s, "sec")?)? as f64 + uint(field(s, "nsec")?)? as f64 * 1e-9;
            floats(field(v, "position")?, &mut r.q[..n])?;
            floats(field(v, "velocity")?, &mut r.qd[..n])?;
            self.rows.push(r);
            return Ok(());
        }
        if topic == EVENTS {
            let t = time(field(v, "timestamp")?)?;
            let text = |k| field(v, k).and_then(|s| s.as_str().ok_or(format!("{k}: not a string")));
            self.events
                .push((t, text("name")?.into(), text("message")?.into()));
            return Ok(());
        }
        if topic == TELEMETRY {
            self.telemetry += 1;
            return Ok(());
        }
        if topic == ROBOT_DESCRIPTION || topic == TF_STATIC {
            return Ok(());
        }
        if topic == goals::APPLIED {
            self.goals.push(goals::decode_applied(v)?);
            return Ok(());
        }
        if topic == goals::STATUS {
            self.statuses.push(goals::decode_status(v)?);
            return Ok(());
        }
        let r = self
            .rows
            .get_mut(seq)
            .ok_or(format!("row {seq} has no {JOINT_STATES} message before it"))?;
        match topic {
            COMMAND => {
                r.t = float(field(v, "t")?)?;
                r.state_sequence = uint(field(v, "state_sequence")?)?;
                floats(field(v, "tau")?, &mut r.tau[..n])?;
                r.saturated = u32::try_from(uint(field(v, "saturated")?)?)
                    .map_err(|_| "saturated: more than 32 bits")?;
            }
            TIP_DESIRED => pose(field(v, "pose")?, &mut r.desired)?,
            TIP_ACTUAL => pose(field(v, "pose")?, &mut r.actual)?,
            TIP_TWIST => {
                twist_of(field(v, "desired")?, &mut r.desired_twist)?;
                twist_of(field(v, "actual")?, &mut r.actual_twist)?;
            }
            TRACKING => {
                vec3(field(v, "position")?, &mut r.pose_error[..3])?;
                vec3(field(v, "orientation")?, &mut r.pose_error[3..])?;
                vec3(field(v, "angular_velocity")?, &mut r.velocity_error[..3])?;
                vec3(field(v, "linear_velocity")?, &mut r.velocity_error[3..])?;
            }
            TIMING => {
                let keys = [
                    "wake_lateness_ns",
                    "compute_ns",
                    "state_age_ns",
                    "state_to_torque_ns",
                ];
                for (dst, k) in r.times_ns.iter_mut().zip(keys) {
                    *dst = uint(field(v, k)?)?;
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// The header from the `rac` metadata record.
fn header(mut metadata: BTreeMap<String, String>) -> Result<Header, String> {
    let joints = metadata
        .remove("joints")
        .ok_or("rac metadata: no `joints`")?;
    let joints: Vec<String> = serde_json::from_str(&joints)
        .map_err(|e| format!("rac metadata: joints: expected a JSON array of names: {e}"))?;
    let columns = match metadata.remove("columns").as_deref() {
        Some("joints") => Columns::Joints,
        Some("tracking") => Columns::Tracking,
        other => {
            return Err(format!(
                "rac metadata: columns: expected joints or tracking, got {other:?}"
            ));
        }
    };
    let h = Header {
        joints,
        columns,
        metadata,
        attachments: Vec::new(),
    };
    h.check().map_err(|e| e.to_string())?;
    Ok(h)
}

/// `v[key]`.
fn field<'v>(v: &'v Value, key: &str) -> Result<&'v Value, String> {
    v.get(key).ok_or(format!("no field {key:?}"))
}

fn uint(v: &Value) -> Result<u64, String> {
    v.as_u64()
        .ok_or(format!("expected an unsigned integer, got {v}"))
}

fn float(v: &Value) -> Result<f64, String> {
    match v {
        Value::Null => Ok(f64::NAN),
        v => v.as_f64().ok_or(format!("expected a number, got {v}")),
    }
}

fn time(v: &Value) -> Result<f64, String> {
    Ok(uint(field(v, "sec")?)? as f64 + uint(field(v, "nsec")?)? as f64 * 1e-9)
}

fn floats(v: &Value, dst: &mut [f64]) -> Result<(), String> {
    let a = v.as_array().ok_or("expected an array")?;
    if a.len() != dst.len() {
        return Err(format!("expected {} values, got {}", dst.len(), a.len()));
    }
    for (d, x) in dst.iter_mut().zip(a) {
        *d = float(x)?;
    }
    Ok(())
}

fn vec3(v: &Value, dst: &mut [f64]) -> Result<(), String> {
    for (d, k) in dst.iter_mut().zip(["x", "y", "z"]) {
        *d = float(field(v, k)?)?;
    }
    Ok(())
}

fn pose(v: &Value, dst: &mut [f64; 7]) -> Result<(), String> {
    vec3(field(v, "position")?, &mut dst[..3])?;
    let q = field(v, "orientation")?;
    for (d, k) in dst[3..].iter_mut().zip(["w", "x", "y", "z"]) {
        *d = float(field(q, k)?)?;
    }
    Ok(())
}

fn twist_of(v: &Value, dst: &mut [f64; 6]) -> Result<(), String> {
    vec3(field(v, "angular")?, &mut dst[..3])?;
    vec3(field(v, "linear")?, &mut dst[3..])
}

#[cfg(test)]
mod tests {
    use super::super::start;
    use super::*;

    fn row(k: u64) -> Row {
        let mut r = Row::ZERO;
        r.t = k as f64 * 0.005;
        r.state_sequence = k + 1;
        r.q[..2].copy_from_slice(&[0.1 + 0.2, -1.0 / 3.0]);
        r.qd[1] = 1e-300 * k as f64;
        r.tau[..2].copy_from_slice(&[f64::MIN_POSITIVE, -7.25]);
        r.saturated = 0b10;
        r.desired = [1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.5];
        r.actual = [1.0, 2.0, 3.000_1, 1.0, 0.0, 0.0, 0.0];
        r.pose_error = [0.0, 0.0, -1e-4, 0.0, 0.0, 1e-17];
        r.velocity_error = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0 + k as f64];
        r.desired_twist = [0.1; 6];
        r.actual_twist = [-0.2; 6];
        r.times_ns = [k, 2 * k, 3 * k, u64::MAX];
        r
    }

    fn temp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("model-mcap-{}-{name}", std::process::id()))
    }

    /// Two moving joints named as the rows' (one with quotes), a fixed one.
    const URDF: &str = r#"<robot name="r"><link name="l0"/><link name="l1"/><link name="l &quot;2&quot;"/><link name="t"/>
      <joint name="a" type="revolute"><parent link="l0"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="b &quot;2&quot;" type="prismatic"><parent link="l1"/><child link="l &quot;2&quot;"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="f" type="fixed"><parent link="l &quot;2&quot;"/><child link="t"/><origin xyz="0 0 0.1"/></joint></robot>"#;

    fn header() -> Header {
        let mut h = Header::new(vec!["a".into(), "b \"2\"".into()], Columns::Tracking);
        h.metadata.insert("law".into(), "coupled".into());
        h.attachments.push(Attachment {
            name: "robot.urdf".into(),
            media_type: URDF_MEDIA_TYPE.into(),
            data: URDF.as_bytes().to_vec(),
        });
        h
    }

    #[test]
    fn every_row_event_and_attachment_reads_back_bit_for_bit() {
        let file = temp("round.mcap");
        let (mut rec, writer) = start(&file, header(), 4096).unwrap();
        let rows: Vec<Row> = (0..300).map(row).collect();
        rec.push_event(&Event::new(
            0.0,
            EventKind::Lifecycle,
            format_args!("taking over"),
        ));
        for r in &rows {
            rec.push(r);
        }
        rec.push_telemetry(&Telemetry::zeroed());
        rec.push_event(&Event::new(
            1.5,
            EventKind::Fault,
            format_args!("joint {} \"x\"", 3),
        ));
        drop(rec);
        let summary = writer.finish().unwrap();
        assert_eq!((summary.rows, summary.dropped), (300, 0));
        let back = read(&file).unwrap();
        assert_eq!(back.truncated, None);
        assert_eq!(back.header, header());
        assert_eq!(back.telemetry, 1);
        assert_eq!(back.events.len(), 2);
        assert_eq!(
            back.events[1],
            (1.5, "fault".into(), "joint 3 \"x\"".into())
        );
        assert_eq!(back.rows.len(), rows.len());
        for (b, r) in back.rows.iter().zip(&rows) {
            assert_eq!(b, r);
        }
        std::fs::remove_file(&file).unwrap();
    }

    #[test]
    fn the_links_are_in_tf_every_tick_and_the_fixed_joints_in_tf_static_once() {
        let file = temp("links.mcap");
        let (mut rec, writer) = start(&file, header(), 64).unwrap();
        for k in 0..3 {
            rec.push(&row(k));
        }
        drop(rec);
        writer.finish().unwrap();
        let bytes = std::fs::read(&file).unwrap();
        let mut topics = BTreeMap::new();
        let mut seen: Vec<(String, Value)> = Vec::new();
        for r in mcap::read::ChunkFlattener::new(&bytes).unwrap() {
            match r.unwrap() {
                Record::Channel(c) => {
                    topics.insert(c.id, c.topic);
                }
                Record::Message { header, data } => {
                    let topic = topics[&header.channel_id].clone();
                    if topic == TF || topic == TF_STATIC {
                        seen.push((topic, serde_json::from_slice(&data).unwrap()));
                    }
                }
                _ => {}
            }
        }
        let frames = |v: &Value| -> Vec<(String, String)> {
            v["transforms"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| {
                    let id = |k: &str| t[k].as_str().unwrap().to_owned();
                    (id("parent_frame_id"), id("child_frame_id"))
                })
                .collect()
        };
        let pair = |a: &str, b: &str| (a.to_owned(), b.to_owned());
        assert_eq!(seen[0].0, TF_STATIC, "before the first tick");
        assert_eq!(frames(&seen[0].1), [pair("l \"2\"", "t")]);
        assert_eq!(seen.iter().filter(|(t, _)| t == TF_STATIC).count(), 1);
        let tf: Vec<&Value> = seen
            .iter()
            .filter(|(t, _)| t == TF)
            .map(|(_, v)| v)
            .collect();
        assert_eq!(tf.len(), 3);
        assert_eq!(
            frames(tf[2]),
            [
                pair("base", "tip_desired"),
                pair("base", "tip_actual"),
                pair("l0", "l1"),
                pair("l1", "l \"2\""),
            ]
        );
        // Joint a turns about z by q[0]; joint b "2" slides along x by q[1].
        let r = row(2);
        let (a, b) = (&tf[2]["transforms"][2], &tf[2]["transforms"][3]);
        let half = r.q[0] / 2.0;
        assert!((a["rotation"]["z"].as_f64().unwrap() - half.sin()).abs() < 1e-15);
        assert!((a["rotation"]["w"].as_f64().unwrap() - half.cos()).abs() < 1e-15);
        assert_eq!(b["translation"]["x"].as_f64().unwrap(), r.q[1]);
        std::fs::remove_file(&file).unwrap();
    }

    /// The writer thread's encoding cost per tick [ns] and the file's bytes per tick, for
    /// the Baxter chain, with the URDF attached (per-link TF) and without (tip frames
    /// only): `cargo test --release -p model --lib encoding_cost -- --ignored --nocapture`.
    #[test]
    #[ignore = "a measurement, not a check"]
    fn encoding_cost_per_tick() {
        let urdf = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/robots/baxter/baxter.urdf"
        );
        let joints: Vec<String> = ["s0", "s1", "e0", "e1", "w0", "w1", "w2"]
            .iter()
            .map(|j| format!("right_{j}"))
            .collect();
        let encode = |with_urdf: bool, ticks: u64| {
            let mut h = Header::new(joints.clone(), Columns::Tracking);
            h.metadata.insert("robot_base".into(), "base".into());
            if with_urdf {
                let a = Attachment::read(Path::new(urdf), "robot.urdf", URDF_MEDIA_TYPE);
                h.attachments.push(a.unwrap());
            }
            let file = temp(&format!("cost-{with_urdf}-{ticks}.mcap"));
            let out = BufWriter::new(std::fs::File::create(&file).unwrap());
            let mut sink = McapSink::new(out, h).unwrap();
            let mut per_tick = Vec::new();
            for k in 0..ticks {
                let mut r = row(k);
                r.q[..7].copy_from_slice(&[1e-4 * k as f64; 7]);
                let t0 = Instant::now();
                sink.put(&Entry::Tick(r)).unwrap();
                sink.batch().unwrap();
                per_tick.push(t0.elapsed().as_nanos());
            }
            Box::new(sink).finish().unwrap();
            per_tick.sort_unstable();
            let size = std::fs::metadata(&file).unwrap().len();
            std::fs::remove_file(&file).unwrap();
            (per_tick, size)
        };
        let ticks = 4000;
        for with_urdf in [false, true] {
            let (_, empty) = encode(with_urdf, 0);
            let (t, size) = encode(with_urdf, ticks);
            eprintln!(
                "per-link TF {}: encode + write per tick median {} ns, p90 {} ns; {} bytes per tick ({empty} bytes without ticks)",
                if with_urdf { "on " } else { "off" },
                t[t.len() / 2],
                t[t.len() * 9 / 10],
                (size - empty) / ticks,
            );
        }
    }

    #[test]
    fn a_cut_off_file_reads_up_to_its_last_whole_chunk_and_says_so() {
        let file = temp("cut.mcap");
        let (mut rec, writer) = start(&file, header(), 4096).unwrap();
        // Three chunks of at least 100 rows each: the writer closes one per CHUNK_PERIOD.
        for k in 0..300 {
            rec.push(&row(k));
            if k % 100 == 99 {
                std::thread::sleep(CHUNK_PERIOD + Duration::from_millis(100));
            }
        }
        drop(rec);
        writer.finish().unwrap();
        let bytes = std::fs::read(&file).unwrap();
        let whole = read(&file).unwrap().rows.len();
        assert_eq!(whole, 300);
        std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
        let cut = read(&file).unwrap();
        assert!(cut.truncated.is_some());
        assert!(
            !cut.rows.is_empty() && cut.rows.len() < whole,
            "{}",
            cut.rows.len()
        );
        assert!(
            cut.rows
                .iter()
                .enumerate()
                .all(|(k, r)| r.state_sequence == k as u64 + 1)
        );
        std::fs::write(&file, b"not mcap").unwrap();
        assert!(matches!(read(&file), Err(RecordError::Mcap { .. })));
        std::fs::remove_file(&file).unwrap();
    }
}
