//! Reading a recording back: its header, rows and events, from the items of the file
//! ([`super::file::walk`]: structure, lengths and CRCs), each message checked against what
//! its topic holds and what the writer writes: a per-row message belongs to the row being
//! built (its `sequence` the row's index, its log time the row's, one per topic per row,
//! rows whole before the next begins); every value of a row is a finite number (the
//! writer writes a non-finite one as `null`, which the loop never records); times,
//! stamps and sequences agree. A file that ends early or holds a damaged byte is refused
//! by [`read`], naming the byte; [`read_prefix`] keeps the whole rows before the damage
//! and says where and why it stopped. A partial row is never data.

use super::file::{self, Item, Stop};
use super::{
    COMMAND, CONTACT, EVENTS, JOINT_STATES, ROBOT_DESCRIPTION, TELEMETRY, TF, TF_STATIC, TIMING,
    TIP_ACTUAL, TIP_DESIRED, TIP_TWIST, TRACKING, schemas,
};
use crate::goals::{self, Applied};
use crate::{Attachment, Columns, Damage, Header, RecordError, Row};
use protocol::controller_to_client::GoalStatus;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Read as _;
use std::path::Path;

/// What [`read`] found in a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Recorded {
    /// The header: joints, columns, the `rac` metadata, the attachments.
    pub header: Header,
    /// The rows, by their index: every one whole.
    pub rows: Vec<Row>,
    /// The events: time [s], kind, text.
    pub events: Vec<(f64, String, String)>,
    /// Telemetry messages.
    pub telemetry: usize,
    /// The controller's counters in the last telemetry message (the controller publishes
    /// one as it stops), if any.
    pub last_telemetry: Option<Counters>,
    /// The goals the control loop applied, in order.
    pub goals: Vec<Applied>,
    /// The goal statuses published, in order.
    pub statuses: Vec<GoalStatus>,
    /// `None` if the file is whole; from [`read_prefix`], where and why reading stopped
    /// (what came before is in `rows`).
    pub truncated: Option<Damage>,
}

/// The controller's counters as a recorded telemetry message (`/telemetry`) holds them.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Counters {
    /// The message's time on the run's clock [s].
    pub t: f64,
    /// Ticks stepped.
    pub ticks: u64,
    /// Overruns (controller-clocked: periods skipped).
    pub overruns: u64,
    /// Faults raised (a faulted tick records no row).
    pub faults: u64,
    /// Ticks that stepped on a state in contact.
    pub contact_ticks: u64,
    /// The largest contact force since start [N] (NaN if the message held `null`).
    pub max_contact_force_n: f64,
}

/// Reads an MCAP recording this crate wrote, whole: every check of the module docs.
///
/// # Errors
/// [`RecordError::Damaged`] naming the file, the byte and what is wrong (a cut file, a
/// CRC that does not match, an inconsistency); [`RecordError::Mcap`] for a file without
/// the `rac` metadata; [`RecordError::Io`].
pub fn read(file: &Path) -> Result<Recorded, RecordError> {
    read_file(file, false)
}

/// Reads an MCAP recording up to its first damage: the whole rows before it, and in
/// [`Recorded::truncated`] where and why reading stopped (a file cut off by a killed
/// process, a damaged chunk). A damage that cannot be placed (the data section's CRC,
/// when every chunk's matched: the metadata may be wrong) is still an error.
///
/// # Errors
/// As [`read`], for what leaves nothing to read: no header before the damage, an
/// unplaced damage.
pub fn read_prefix(file: &Path) -> Result<Recorded, RecordError> {
    read_file(file, true)
}

/// The bytes of `file`, a regular file, as long as it was when opened.
fn bytes_of(file: &Path) -> Result<Vec<u8>, RecordError> {
    let io = |e: std::io::Error| RecordError::Io {
        file: file.to_owned(),
        reason: e.to_string(),
    };
    let f = std::fs::File::open(file).map_err(io)?;
    let meta = f.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        )));
    }
    let len =
        usize::try_from(meta.len()).map_err(|_| io(std::io::ErrorKind::FileTooLarge.into()))?;
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(len)
        .map_err(|e| io(std::io::Error::other(e)))?;
    f.take(meta.len()).read_to_end(&mut bytes).map_err(io)?;
    Ok(bytes)
}

fn read_file(file: &Path, allow_truncated: bool) -> Result<Recorded, RecordError> {
    let bytes = bytes_of(file)?;
    let damaged = |d: Damage, whole_rows: usize| RecordError::Damaged {
        file: file.to_owned(),
        offset: d.offset,
        what: d.what,
        cut: d.cut,
        whole_rows,
    };
    let mut reader = Reader::default();
    let walked = file::walk(&bytes, &mut |offset, item| reader.item(offset, item));
    let damage = match walked {
        Ok(()) => reader.last_row_whole().err(),
        Err(Stop::At(d)) => Some(d),
        Err(Stop::Unlocated(d)) => return Err(damaged(d, 0)),
    };
    if damage.is_some() && reader.last_row_whole().is_err() {
        reader.rows.pop();
    }
    let whole = reader.rows.len();
    let Some(mut header) = reader.header else {
        return Err(match damage {
            Some(d) => damaged(d, 0),
            None => RecordError::Mcap {
                file: file.to_owned(),
                reason: "no `rac` metadata record: not a recording of this project".into(),
            },
        });
    };
    if let Some(d) = damage.as_ref().filter(|_| !allow_truncated) {
        return Err(damaged(d.clone(), whole));
    }
    header.attachments = reader.attachments;
    Ok(Recorded {
        header,
        rows: reader.rows,
        events: reader.events,
        telemetry: reader.telemetry,
        last_telemetry: reader.last_telemetry,
        goals: reader.goals,
        statuses: reader.statuses,
        truncated: damage,
    })
}

/// The per-row topics, in the order the writer writes a row's messages: bit i of
/// [`Reader::filled`] is topic i.
const PER_ROW: [&str; 9] = [
    JOINT_STATES,
    COMMAND,
    TF,
    TIP_DESIRED,
    TIP_ACTUAL,
    TIP_TWIST,
    TRACKING,
    TIMING,
    CONTACT,
];

/// The topics a row of `columns` has, as bits; [`CONTACT`] only in a file that has its
/// channel (`contact`: files written before it have none, and read with no contact).
fn row_topics(columns: Columns, contact: bool) -> u16 {
    let contact = if contact { 1 << 8 } else { 0 };
    match columns {
        Columns::Joints => 0b11 | contact,
        Columns::Tracking => 0xff | contact,
    }
}

#[derive(Default)]
struct Reader {
    header: Option<Header>,
    attachments: Vec<Attachment>,
    /// Schema id → (name, encoding).
    schemas: BTreeMap<u16, (String, String)>,
    /// Channel id → topic.
    channels: BTreeMap<u16, &'static str>,
    rows: Vec<Row>,
    /// The last row's topics so far (bits as [`PER_ROW`]), its log time [ns], the offset
    /// of its first message.
    filled: u16,
    row_ns: u64,
    row_at: u64,
    events: Vec<(f64, String, String)>,
    telemetry: usize,
    last_telemetry: Option<Counters>,
    goals: Vec<Applied>,
    statuses: Vec<GoalStatus>,
    /// Messages of the once-only topics seen.
    once: u8,
}

impl Reader {
    fn item(&mut self, offset: u64, item: Item<'_>) -> Result<(), String> {
        match item {
            Item::Schema { id, name, encoding } => {
                self.schemas.insert(id, (name.into(), encoding.into()));
            }
            Item::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
            } => self.channel(id, schema_id, topic, message_encoding)?,
            Item::Metadata {
                name: "rac",
                entries,
            } => {
                if self.header.is_some() {
                    return Err("a second `rac` metadata record".into());
                }
                let map = entries
                    .into_iter()
                    .map(|(k, v)| (k.to_owned(), v.to_owned()))
                    .collect();
                self.header = Some(header(map)?);
            }
            Item::Metadata { .. } => {}
            Item::Attachment {
                name,
                media_type,
                data,
            } => self.attachments.push(Attachment {
                name: name.into(),
                media_type: media_type.into(),
                data: data.to_vec(),
            }),
            Item::Message {
                channel_id,
                sequence,
                log_time,
                publish_time,
                data,
            } => {
                let topic = self.channels[&channel_id];
                let at = |e: String| format!("{topic} message {sequence}: {e}");
                if publish_time != log_time {
                    return Err(at(format!(
                        "published at {publish_time} ns, logged at {log_time} ns: the writer gives both the row's time"
                    )));
                }
                let v: Value = serde_json::from_slice(data).map_err(|e| at(e.to_string()))?;
                self.message(offset, topic, sequence, log_time, &v)
                    .map_err(at)?;
            }
        }
        Ok(())
    }

    fn channel(
        &mut self,
        id: u16,
        schema_id: u16,
        topic: &str,
        encoding: &str,
    ) -> Result<(), String> {
        let all = schemas(Columns::Tracking);
        let Some(&(known, schema_name, _)) = all.iter().find(|(t, _, _)| *t == topic) else {
            return Err(format!(
                "the channel {id}: {topic:?} is not a topic of this project's recordings"
            ));
        };
        let schema = self.schemas.get(&schema_id);
        let expected = (schema_name.to_owned(), "jsonschema".to_owned());
        if encoding != "json" || schema != Some(&expected) {
            return Err(format!(
                "the channel {id} ({topic}): messages {encoding:?} with the schema {schema:?}, expected \"json\" with {expected:?}"
            ));
        }
        if self.channels.values().any(|t| *t == known) && self.channels.get(&id) != Some(&known) {
            return Err(format!("a second channel for {topic}"));
        }
        self.channels.insert(id, known);
        Ok(())
    }

    /// Whether the last row has every topic of its columns.
    fn last_row_whole(&self) -> Result<(), Damage> {
        let Some(h) = &self.header else {
            return Ok(());
        };
        let want = row_topics(h.columns, self.channels.values().any(|t| *t == CONTACT));
        if self.rows.is_empty() || self.filled == want {
            return Ok(());
        }
        Err(Damage::corrupt(
            self.row_at,
            format!(
                "row {} has no {} message: the file ends inside a row",
                self.rows.len() - 1,
                missing(want & !self.filled)
            ),
        ))
    }

    fn message(
        &mut self,
        offset: u64,
        topic: &'static str,
        seq: u32,
        log_time: u64,
        v: &Value,
    ) -> Result<(), String> {
        let h = self
            .header
            .as_ref()
            .ok_or("a message before the `rac` metadata")?;
        let (n, columns) = (h.joints.len(), h.columns);
        if !schemas(columns).iter().any(|(t, _, _)| *t == topic) {
            return Err("a topic a plant's recording does not have".into());
        }
        if let Some(bit) = PER_ROW.iter().position(|t| *t == topic) {
            let bit = 1u16 << bit;
            if topic == JOINT_STATES {
                if let Err(e) = self.last_row_whole() {
                    return Err(e.what.replace(
                        "the file ends inside a row",
                        "the next row begins before it is whole",
                    ));
                }
                if seq as usize != self.rows.len() {
                    return Err(format!("expected row {}", self.rows.len()));
                }
                self.rows.push(Row::ZERO);
                (self.filled, self.row_ns, self.row_at) = (0, log_time, offset);
            } else if self.rows.is_empty() || seq as usize != self.rows.len() - 1 {
                return Err(format!(
                    "row {seq} is not the row being read ({} rows so far)",
                    self.rows.len()
                ));
            }
            if self.filled & bit != 0 {
                return Err(format!("a second {topic} message for row {seq}"));
            }
            if log_time != self.row_ns {
                return Err(format!(
                    "logged at {log_time} ns, the row's {JOINT_STATES} at {} ns",
                    self.row_ns
                ));
            }
            self.filled |= bit;
            let joints = &self.header.as_ref().ok_or("no header")?.joints;
            let r = self.rows.last_mut().ok_or("no row")?;
            return row_message(topic, v, r, joints, n, log_time);
        }
        if topic == EVENTS {
            if seq as usize != self.events.len() {
                return Err(format!("expected event {}", self.events.len()));
            }
            let t = stamp_of(v, log_time)?;
            let text = |k| field(v, k).and_then(|s| s.as_str().ok_or(format!("{k}: not a string")));
            let kind = text("name")?;
            if !["lifecycle", "fault", "stop", "contact"].contains(&kind) {
                return Err(format!("name: {kind:?} is not an event kind"));
            }
            self.events.push((t, kind.into(), text("message")?.into()));
            return Ok(());
        }
        if topic == TELEMETRY {
            if seq as usize != self.telemetry {
                return Err(format!("expected telemetry sample {}", self.telemetry));
            }
            let t = stamp_of(v, log_time)?;
            let count = |k: &str| {
                field(v, k)?
                    .as_u64()
                    .ok_or(format!("{k}: expected a count"))
            };
            let force = |k: &str| {
                let f = field(v, k)?;
                f.as_f64()
                    .or(f.is_null().then_some(f64::NAN))
                    .ok_or(format!("{k}: expected a number or null"))
            };
            // The newest force is checked for its type only; the largest is what is kept.
            force("contact_force_n")?;
            self.last_telemetry = Some(Counters {
                t,
                ticks: count("ticks")?,
                overruns: count("overruns")?,
                faults: count("fault_count")?,
                contact_ticks: count("contact_ticks")?,
                max_contact_force_n: force("max_contact_force_n")?,
            });
            self.telemetry += 1;
            return Ok(());
        }
        if topic == goals::APPLIED {
            if seq as usize != self.goals.len() {
                return Err(format!("expected applied goal {}", self.goals.len()));
            }
            self.goals.push(goals::decode_applied(v)?);
            return Ok(());
        }
        if topic == goals::STATUS {
            if seq as usize != self.statuses.len() {
                return Err(format!("expected goal status {}", self.statuses.len()));
            }
            self.statuses.push(goals::decode_status(v)?);
            return Ok(());
        }
        // The once-only topics.
        let bit = if topic == ROBOT_DESCRIPTION { 1 } else { 2 };
        if seq != 0 || self.once & bit != 0 {
            return Err("a second message on a topic written once".into());
        }
        self.once |= bit;
        if topic == TF_STATIC {
            field(v, "transforms")?
                .as_array()
                .ok_or("transforms: expected an array")?;
        } else {
            field(v, "data")?
                .as_str()
                .ok_or("data: expected a string")?;
        }
        Ok(())
    }
}

/// Fills `r` from a message on the per-row `topic`.
fn row_message(
    topic: &str,
    v: &Value,
    r: &mut Row,
    joints: &[String],
    n: usize,
    log_time: u64,
) -> Result<(), String> {
    match topic {
        JOINT_STATES => {
            let h = field(v, "header")?;
            let stamp_ns = time_ns_of(field(h, "stamp")?)?;
            if stamp_ns != log_time {
                return Err(format!(
                    "header.stamp: {stamp_ns} ns, logged at {log_time} ns"
                ));
            }
            r.t = stamp_ns as f64 * 1e-9;
            let names: Vec<&str> = field(v, "name")?
                .as_array()
                .ok_or("name: expected an array")?
                .iter()
                .map(|s| s.as_str().unwrap_or("\u{0}"))
                .collect();
            if names != joints {
                return Err(format!(
                    "name: {names:?}, the recording's joints are {joints:?}"
                ));
            }
            floats(field(v, "position")?, &mut r.q[..n]).map_err(|e| format!("position: {e}"))?;
            floats(field(v, "velocity")?, &mut r.qd[..n]).map_err(|e| format!("velocity: {e}"))?;
        }
        COMMAND => {
            stamp_of(v, log_time)?;
            r.t = float(field(v, "t")?).map_err(|e| format!("t: {e}"))?;
            if super::write::time_ns(r.t) != log_time {
                return Err(format!("t: {} s, logged at {log_time} ns", r.t));
            }
            r.state_sequence = uint(field(v, "state_sequence")?)?;
            floats(field(v, "tau")?, &mut r.tau[..n]).map_err(|e| format!("tau: {e}"))?;
            r.saturated = u32::try_from(uint(field(v, "saturated")?)?)
                .ok()
                .filter(|s| n >= 32 || s >> n == 0)
                .ok_or(format!("saturated: a bit beyond the {n} joints"))?;
        }
        CONTACT => {
            stamp_of(v, log_time)?;
            r.contact = field(v, "contact")?
                .as_bool()
                .ok_or("contact: expected true or false")?;
            r.contact_force = float(field(v, "force_n")?)
                .ok()
                .filter(|f| *f >= 0.0)
                .ok_or("force_n: expected a finite force ≥ 0 [N]")?;
        }
        TF => {
            let transforms = field(v, "transforms")?
                .as_array()
                .ok_or("transforms: expected an array")?;
            for t in transforms {
                stamp_of(t, log_time)?;
            }
        }
        TIP_DESIRED | TIP_ACTUAL => {
            stamp_of(v, log_time)?;
            let dst = if topic == TIP_DESIRED {
                &mut r.desired
            } else {
                &mut r.actual
            };
            pose(field(v, "pose")?, dst).map_err(|e| format!("pose.{e}"))?;
        }
        TIP_TWIST => {
            stamp_of(v, log_time)?;
            twist_of(field(v, "desired")?, &mut r.desired_twist)
                .map_err(|e| format!("desired.{e}"))?;
            twist_of(field(v, "actual")?, &mut r.actual_twist)
                .map_err(|e| format!("actual.{e}"))?;
        }
        TRACKING => {
            stamp_of(v, log_time)?;
            let (p, o) = r.pose_error.split_at_mut(3);
            let (w, l) = r.velocity_error.split_at_mut(3);
            for (k, dst) in [
                ("position", p),
                ("orientation", o),
                ("angular_velocity", w),
                ("linear_velocity", l),
            ] {
                vec3(field(v, k)?, dst).map_err(|e| format!("{k}.{e}"))?;
            }
        }
        _ => {
            stamp_of(v, log_time)?;
            let keys = [
                "wake_lateness_ns",
                "compute_ns",
                "state_age_ns",
                "state_to_torque_ns",
            ];
            for (dst, k) in r.times_ns.iter_mut().zip(keys) {
                *dst = uint(field(v, k)?).map_err(|e| format!("{k}: {e}"))?;
            }
        }
    }
    Ok(())
}

/// The names of the topics in `bits`.
fn missing(bits: u16) -> String {
    let names: Vec<&str> = PER_ROW
        .iter()
        .enumerate()
        .filter(|(i, _)| bits >> i & 1 == 1)
        .map(|(_, t)| *t)
        .collect();
    names.join(", ")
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
    h.check().map_err(|e| format!("rac metadata: {e}"))?;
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

/// A finite number (`null`, the writer's non-finite, is refused: a row is finite).
fn float(v: &Value) -> Result<f64, String> {
    match v {
        Value::Null => {
            Err("null (a non-finite value), but every value of a recorded row is finite".into())
        }
        v => v
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or(format!("expected a number, got {v}")),
    }
}

/// A Foxglove time `{sec, nsec}` [ns].
fn time_ns_of(v: &Value) -> Result<u64, String> {
    let sec = uint(field(v, "sec")?)?;
    let nsec = uint(field(v, "nsec")?)?;
    if nsec >= 1_000_000_000 {
        return Err(format!("nsec: {nsec}, not below 1e9"));
    }
    sec.checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(nsec))
        .ok_or(format!("sec: {sec} s is beyond 2^64 ns"))
}

/// The message's `timestamp` [s], which must be its log time.
fn stamp_of(v: &Value, log_time: u64) -> Result<f64, String> {
    let ns = time_ns_of(field(v, "timestamp")?).map_err(|e| format!("timestamp: {e}"))?;
    if ns != log_time {
        return Err(format!("timestamp: {ns} ns, logged at {log_time} ns"));
    }
    Ok(ns as f64 * 1e-9)
}

fn floats(v: &Value, dst: &mut [f64]) -> Result<(), String> {
    let a = v.as_array().ok_or("expected an array")?;
    if a.len() != dst.len() {
        return Err(format!("expected {} values, got {}", dst.len(), a.len()));
    }
    for (i, (d, x)) in dst.iter_mut().zip(a).enumerate() {
        *d = float(x).map_err(|e| format!("[{i}]: {e}"))?;
    }
    Ok(())
}

fn vec3(v: &Value, dst: &mut [f64]) -> Result<(), String> {
    for (d, k) in dst.iter_mut().zip(["x", "y", "z"]) {
        *d = float(field(v, k)?).map_err(|e| format!("{k}: {e}"))?;
    }
    Ok(())
}

fn pose(v: &Value, dst: &mut [f64; 7]) -> Result<(), String> {
    vec3(field(v, "position")?, &mut dst[..3]).map_err(|e| format!("position.{e}"))?;
    let q = field(v, "orientation")?;
    for (d, k) in dst[3..].iter_mut().zip(["w", "x", "y", "z"]) {
        *d = float(field(q, k)?).map_err(|e| format!("orientation.{k}: {e}"))?;
    }
    Ok(())
}

fn twist_of(v: &Value, dst: &mut [f64; 6]) -> Result<(), String> {
    vec3(field(v, "angular")?, &mut dst[..3]).map_err(|e| format!("angular.{e}"))?;
    vec3(field(v, "linear")?, &mut dst[3..]).map_err(|e| format!("linear.{e}"))
}
