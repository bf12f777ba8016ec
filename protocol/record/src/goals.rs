//! Goals in a recording (`protocol/RUNTIME.md`, "Goals"): every goal the control loop
//! applied, at its tick, and every status the goal status thread published, each through its own
//! wait-free queue ([`GoalRecording`], one per producer thread) to the writer thread. The
//! MCAP channels [`APPLIED`] and [`STATUS`], and their JSON (numbers as `{:e}`, read back
//! bit for bit: `rac replay` re-applies the recorded goals).

use crate::json::{array, number};
use protocol::client_to_controller::{GoalPose, GoalRequest, MAX_WAYPOINTS, RequestFlags};
use protocol::controller_to_client::GoalStatus;
use serde_json::Value;
use std::fmt::Write as _;
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// The goals the control loop applied, at their tick.
pub const APPLIED: &str = "/goal/applied";
/// The goal statuses published.
pub const STATUS: &str = "/goal/status";

/// A goal the control loop applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Applied {
    /// The tick's time [s] on the run's clock (the row's `t`).
    pub t: f64,
    /// From the request's `timestamp_ns` to the tick's wake-up [ns] (0 if the request was
    /// stamped later, another clock).
    pub latency_ns: u64,
    /// The request as the loop applied it (resolved: poses in the base frame, limits and
    /// durations filled in).
    pub request: GoalRequest,
}

/// One goal entry for the writer.
#[derive(Clone, Copy, Debug)]
// Fixed size by design: the loop must not allocate.
#[expect(
    clippy::large_enum_variant,
    reason = "fixed size: the loop must not allocate"
)]
pub(crate) enum GoalEntry {
    /// A goal applied.
    Applied(Applied),
    /// A status published.
    Status(GoalStatus),
}

/// One producer's side of the goal queue: a wait-free push, never waiting, never
/// allocating; a full queue drops the entry and counts it with the recording's drops.
pub struct GoalRecording {
    pub(crate) producer: rtrb::Producer<GoalEntry>,
    pub(crate) shared: Arc<crate::live::Shared>,
}

impl GoalRecording {
    /// Records a goal the loop applied.
    #[inline]
    pub fn push_applied(&mut self, applied: &Applied) {
        self.put(GoalEntry::Applied(*applied));
    }

    /// Records a status published.
    #[inline]
    pub fn push_status(&mut self, status: &GoalStatus) {
        self.put(GoalEntry::Status(*status));
    }

    fn put(&mut self, entry: GoalEntry) {
        if self.producer.push(entry).is_err() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The JSON of an applied goal (`rac.GoalApplied`): `t`, `latency_ns`, `request`.
pub(crate) fn encode_applied(b: &mut String, a: &Applied) {
    b.push_str(r#"{"t":"#);
    number(b, a.t);
    let _ = write!(b, r#","latency_ns":{},"request":"#, a.latency_ns);
    let r = &a.request;
    let _ = write!(
        b,
        r#"{{"sequence":{},"timestamp_ns":{},"client_instance":{},"goal_id":{},"controller_instance":{},"target_client":{},"target_goal":{},"kind":{},"frame":{},"flags":{},"pose_count":{},"max_velocity":"#,
        r.sequence,
        r.timestamp_ns,
        r.client_instance,
        r.goal_id,
        r.controller_instance,
        r.target_client,
        r.target_goal,
        r.kind,
        r.frame,
        r.flags.bits(),
        r.pose_count
    );
    array(b, &r.max_velocity);
    b.push_str(r#","max_acceleration":"#);
    array(b, &r.max_acceleration);
    b.push_str(r#","max_jerk":"#);
    array(b, &r.max_jerk);
    b.push_str(r#","twist":"#);
    array(b, &r.twist);
    b.push_str(r#","accel":"#);
    array(b, &r.accel);
    b.push_str(r#","poses":["#);
    let n = r.used_poses().len();
    for (i, p) in r.used_poses().iter().enumerate() {
        if i > 0 {
            b.push(',');
        }
        b.push_str(r#"{"position":"#);
        array(b, &p.position);
        b.push_str(r#","orientation":"#);
        array(b, &p.orientation);
        b.push('}');
    }
    b.push_str(r#"],"durations":"#);
    array(b, &r.durations[..n]);
    b.push_str("}}");
}

/// The JSON of a status (`rac.GoalStatus`): every field, the message as a string.
pub(crate) fn encode_status(b: &mut String, s: &GoalStatus) {
    let _ = write!(
        b,
        r#"{{"sequence":{},"timestamp_ns":{},"controller_instance":{},"client_instance":{},"goal_id":{},"request_sequence":{},"time_s":"#,
        s.sequence,
        s.timestamp_ns,
        s.controller_instance,
        s.client_instance,
        s.goal_id,
        s.request_sequence
    );
    for (name, v) in [
        ("", s.time_s),
        ("value", s.value),
        ("lower", s.lower),
        ("upper", s.upper),
        ("progress", s.progress),
        ("remaining_s", s.remaining_s),
        ("duration_s", s.duration_s),
    ] {
        if !name.is_empty() {
            let _ = write!(b, r#","{name}":"#);
        }
        number(b, v);
    }
    let _ = write!(
        b,
        r#","state":{},"reason":{},"kind":{},"index":{},"waypoint":{},"message":{}}}"#,
        s.state,
        s.reason,
        s.kind,
        s.index,
        s.waypoint,
        Value::from(s.message())
    );
}

/// The JSON schemas of the two channels: `(topic, schema name, schema)`.
pub(crate) fn schemas() -> [(&'static str, &'static str, String); 2] {
    let n = r#"{"type":"array","items":{"type":["number","null"]}}"#;
    let int = r#"{"type":"integer","minimum":0}"#;
    let ints = [
        "sequence",
        "timestamp_ns",
        "client_instance",
        "goal_id",
        "controller_instance",
        "target_client",
        "target_goal",
        "kind",
        "frame",
        "flags",
        "pose_count",
    ];
    let mut request = String::from(r#"{"type":"object","properties":{"#);
    for k in ints {
        let _ = write!(request, r#""{k}":{int},"#);
    }
    for k in [
        "max_velocity",
        "max_acceleration",
        "max_jerk",
        "twist",
        "accel",
        "durations",
    ] {
        let _ = write!(request, r#""{k}":{n},"#);
    }
    let _ = write!(
        request,
        r#""poses":{{"type":"array","items":{{"type":"object","properties":{{"position":{n},"orientation":{n}}},"required":["position","orientation"]}}}}}},"required":["sequence","client_instance","goal_id","kind","pose_count","poses"]}}"#
    );
    let applied = format!(
        r#"{{"type":"object","properties":{{"t":{{"type":"number"}},"latency_ns":{int},"request":{request}}},"required":["t","latency_ns","request"]}}"#
    );
    let num = r#"{"type":["number","null"]}"#;
    let mut status = String::from(r#"{"type":"object","properties":{"#);
    for k in [
        "sequence",
        "timestamp_ns",
        "controller_instance",
        "client_instance",
        "goal_id",
        "request_sequence",
        "state",
        "reason",
        "kind",
        "index",
        "waypoint",
    ] {
        let _ = write!(status, r#""{k}":{int},"#);
    }
    for k in [
        "time_s",
        "value",
        "lower",
        "upper",
        "progress",
        "remaining_s",
        "duration_s",
    ] {
        let _ = write!(status, r#""{k}":{num},"#);
    }
    status.push_str(
        r#""message":{"type":"string"}},"required":["sequence","client_instance","goal_id","state","reason","message"]}"#,
    );
    [
        (APPLIED, "rac.GoalApplied", applied),
        (STATUS, "rac.GoalStatus", status),
    ]
}

fn field<'v>(v: &'v Value, key: &str) -> Result<&'v Value, String> {
    v.get(key).ok_or(format!("no field {key:?}"))
}

fn uint(v: &Value, key: &str) -> Result<u64, String> {
    field(v, key)?
        .as_u64()
        .ok_or(format!("{key}: expected an unsigned integer"))
}

fn u32_of(v: &Value, key: &str) -> Result<u32, String> {
    u32::try_from(uint(v, key)?).map_err(|_| format!("{key}: more than 32 bits"))
}

fn float(v: &Value, key: &str) -> Result<f64, String> {
    match field(v, key)? {
        Value::Null => Ok(f64::NAN),
        x => x.as_f64().ok_or(format!("{key}: expected a number")),
    }
}

fn floats(v: &Value, key: &str, dst: &mut [f64]) -> Result<(), String> {
    let a = field(v, key)?
        .as_array()
        .ok_or(format!("{key}: expected an array"))?;
    if a.len() != dst.len() {
        return Err(format!(
            "{key}: expected {} values, got {}",
            dst.len(),
            a.len()
        ));
    }
    for (d, x) in dst.iter_mut().zip(a) {
        *d = match x {
            Value::Null => f64::NAN,
            x => x.as_f64().ok_or(format!("{key}: expected numbers"))?,
        };
    }
    Ok(())
}

/// An applied goal from its JSON.
pub(crate) fn decode_applied(v: &Value) -> Result<Applied, String> {
    let q = field(v, "request")?;
    let mut r = GoalRequest::zeroed();
    r.sequence = uint(q, "sequence")?;
    r.timestamp_ns = uint(q, "timestamp_ns")?;
    r.client_instance = uint(q, "client_instance")?;
    r.goal_id = uint(q, "goal_id")?;
    r.controller_instance = uint(q, "controller_instance")?;
    r.target_client = uint(q, "target_client")?;
    r.target_goal = uint(q, "target_goal")?;
    r.kind = u32_of(q, "kind")?;
    r.frame = u32_of(q, "frame")?;
    r.flags = RequestFlags::from_bits_retain(u32_of(q, "flags")?);
    r.pose_count = u32_of(q, "pose_count")?;
    let n = r.pose_count as usize;
    if n > MAX_WAYPOINTS {
        return Err(format!("pose_count {n}: at most {MAX_WAYPOINTS}"));
    }
    floats(q, "max_velocity", &mut r.max_velocity)?;
    floats(q, "max_acceleration", &mut r.max_acceleration)?;
    floats(q, "max_jerk", &mut r.max_jerk)?;
    floats(q, "twist", &mut r.twist)?;
    floats(q, "accel", &mut r.accel)?;
    floats(q, "durations", &mut r.durations[..n])?;
    let poses = field(q, "poses")?
        .as_array()
        .ok_or("poses: expected an array")?;
    if poses.len() != n {
        return Err(format!("poses: expected {n}, got {}", poses.len()));
    }
    for (dst, p) in r.poses.iter_mut().zip(poses) {
        let mut pose = GoalPose::zeroed();
        floats(p, "position", &mut pose.position)?;
        floats(p, "orientation", &mut pose.orientation)?;
        *dst = pose;
    }
    Ok(Applied {
        t: float(v, "t")?,
        latency_ns: uint(v, "latency_ns")?,
        request: r,
    })
}

/// A status from its JSON.
pub(crate) fn decode_status(v: &Value) -> Result<GoalStatus, String> {
    let mut s = GoalStatus::zeroed();
    s.sequence = uint(v, "sequence")?;
    s.timestamp_ns = uint(v, "timestamp_ns")?;
    s.controller_instance = uint(v, "controller_instance")?;
    s.client_instance = uint(v, "client_instance")?;
    s.goal_id = uint(v, "goal_id")?;
    s.request_sequence = uint(v, "request_sequence")?;
    s.time_s = float(v, "time_s")?;
    s.value = float(v, "value")?;
    s.lower = float(v, "lower")?;
    s.upper = float(v, "upper")?;
    s.progress = float(v, "progress")?;
    s.remaining_s = float(v, "remaining_s")?;
    s.duration_s = float(v, "duration_s")?;
    s.state = u32_of(v, "state")?;
    s.reason = u32_of(v, "reason")?;
    s.kind = u32_of(v, "kind")?;
    s.index = u32_of(v, "index")?;
    s.waypoint = u32_of(v, "waypoint")?;
    s.set_message(
        field(v, "message")?
            .as_str()
            .ok_or("message: expected a string")?,
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Columns, Header, Row, start_with_goals};
    use protocol::controller_to_client::GoalState;

    #[test]
    fn applied_goals_and_statuses_read_back_bit_for_bit() {
        let file = std::env::temp_dir().join(format!("record-goals-{}.mcap", std::process::id()));
        let header = Header::new(vec!["a".into()], Columns::Tracking);
        let (mut rec, [mut applied, mut statuses], writer) =
            start_with_goals(&file, header, 64, 8).unwrap();
        let mut r = GoalRequest::zeroed();
        r.sequence = 3;
        r.timestamp_ns = u64::MAX - 1;
        r.client_instance = 0x1234_5678_9abc_def1;
        r.goal_id = 9;
        r.kind = 2;
        r.frame = 1;
        r.flags = RequestFlags::BLEND;
        r.pose_count = 2;
        r.max_velocity = [0.1 + 0.2, 1.0 / 3.0];
        r.max_acceleration = [1e-300, 2.0];
        r.max_jerk = [5.0, f64::MIN_POSITIVE];
        r.poses[0] = GoalPose {
            position: [0.6, -0.4, 0.3],
            orientation: [0.0, 1.0, 0.0, 0.0],
        };
        r.poses[1] = GoalPose {
            position: [-1.0 / 7.0, 0.0, 1e10],
            orientation: [0.5, 0.5, -0.5, 0.5],
        };
        r.durations[1] = 2.5;
        let a = Applied {
            t: 0.005 * 37.0,
            latency_ns: 1234,
            request: r,
        };
        let mut s = GoalStatus::zeroed();
        s.sequence = 1;
        s.client_instance = r.client_instance;
        s.goal_id = 9;
        s.state = GoalState::Rejected.into();
        s.reason = 8;
        s.index = 7;
        s.value = -3.1;
        s.lower = -3.059;
        s.upper = 3.059;
        s.time_s = 1.5;
        s.set_message("joint 7 would reach -3.1 ('right_w2') — \"quoted\"");
        rec.push(&Row::ZERO);
        applied.push_applied(&a);
        statuses.push_status(&s);
        drop((rec, applied, statuses));
        writer.finish().unwrap();
        let back = crate::mcap::read(&file).unwrap();
        assert_eq!(back.goals, [a]);
        assert_eq!(back.statuses, [s]);
        std::fs::remove_file(&file).unwrap();
    }
}
