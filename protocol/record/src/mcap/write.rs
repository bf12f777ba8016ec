//! The writer thread's MCAP encoder: the schemas, channels, metadata and attachments at
//! start, then each entry's messages, JSON written into a reused buffer; chunks closed at
//! least every [`CHUNK_PERIOD`].

use super::schema::schemas;
use super::{
    BASE_FRAME, CHUNK_PERIOD, COMMAND, CONTACT, EVENTS, JOINT_STATES, ROBOT_DESCRIPTION, TELEMETRY,
    TF, TF_STATIC, TIMING, TIP_ACTUAL, TIP_DESIRED, TIP_TWIST, TRACKING, URDF_MEDIA_TYPE,
};
use crate::entry::{Entry, Event, EventKind, Sink};
use crate::goals::{self, GoalEntry};
use crate::json::{array, latency, names, number, stamp, twist, wxyz, xyz};
use crate::tf::LinkFrames;
use crate::{Columns, Header, Row};
use mcap::records::{MessageHeader, Metadata};
use protocol::controller_to_monitor::Telemetry;
use serde_json::Value;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::time::Instant;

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
        let b = &mut self.buf;
        b.clear();
        b.push_str(r#"{"timestamp":"#);
        stamp(b, ns);
        let _ = write!(b, r#","contact":{},"force_n":"#, r.contact);
        // Only a finite force ≥ 0 (the schema's), whatever the row holds.
        let force = if r.contact_force.is_finite() {
            r.contact_force.max(0.0)
        } else {
            0.0
        };
        number(b, force);
        b.push('}');
        self.emit(CONTACT, seq, ns)?;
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
            EventKind::Contact => 3,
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
            r#","sequence":{},"ticks":{},"overruns":{},"late_states":{},"reused_states":{},"skipped_states":{},"host_stalls":{},"fault_count":{},"fault_code":{},"position_error_m":"#,
            t.sequence,
            t.ticks,
            t.overruns,
            t.late_states,
            t.reused_states,
            t.skipped_states,
            t.host_stalls,
            t.fault_count,
            t.fault_code
        );
        number(b, t.position_error_m);
        b.push_str(r#","orientation_error_rad":"#);
        number(b, t.orientation_error_rad);
        let _ = write!(
            b,
            r#","contact_ticks":{},"contact_force_n":"#,
            t.contact_ticks
        );
        number(b, t.contact_force_n);
        b.push_str(r#","max_contact_force_n":"#);
        number(b, t.max_contact_force_n);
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

#[cfg(test)]
impl McapSink {
    /// Closes the open chunk now (the tests' fixtures: chunks where they want them).
    pub(super) fn close_chunk(&mut self) -> std::io::Result<()> {
        self.w.flush().map_err(mcap_io)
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

/// `t` [s] as nanoseconds (0 for a negative or non-finite time).
pub(super) fn time_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}
