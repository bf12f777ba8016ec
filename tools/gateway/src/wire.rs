//! What crosses the network: three JSON encodings, one per zenoh key, and their decoders.
//! Everything received is untrusted: a decoder checks the size, the JSON, every field's
//! type and range, and refuses what is wrong with a [`Refused`] naming the key and the
//! field. Nothing non-finite is a number on the wire (JSON has no NaN): a tracking figure
//! the controller has not got yet (before its first tick) is `null`.
//!
//! - `rac/<prefix>/telemetry` ([`telemetry_json`]): [`Telemetry`] without its tracking
//!   figures: counters, lifecycle (instances, start, fault code, latched), timing mode,
//!   law, nominal rate, the four cumulative [`LatencyStats`].
//! - `rac/<prefix>/tracking` ([`tracking_json`]): the tracking figures of the same sample
//!   (same `sequence` and `controller_instance`), published just before it.
//! - `rac/<prefix>/histograms` ([`histograms_json`]): each [`HistogramSnapshot`], its
//!   sparse buckets as `[value_ns, count]` pairs, with each metric's `count` (the sum of
//!   its bucket counts) and the interval's percentiles (ns, HDR's `value_at_quantile`).
//!
//! Every message also carries `gateway_ns`: the gateway's CLOCK_MONOTONIC when it sent it.

use protocol::controller_to_monitor::{
    HistogramSnapshot, LatencyStats, METRIC_COUNT, Metric, SPARSE_CAPACITY, Telemetry,
};
use serde_json::{Map, Value, json};
use tools::cmd::monitor::stats::{HistogramConfig, record_sparse};

/// The keys, by what they carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `rac/<prefix>/telemetry`.
    Telemetry,
    /// `rac/<prefix>/tracking`.
    Tracking,
    /// `rac/<prefix>/histograms`.
    Histograms,
}

impl Kind {
    /// Every key.
    pub const ALL: [Self; 3] = [Self::Telemetry, Self::Tracking, Self::Histograms];

    /// The last chunk of the key.
    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Telemetry => "telemetry",
            Self::Tracking => "tracking",
            Self::Histograms => "histograms",
        }
    }

    /// The largest message accepted on the key, bytes: several times what the gateway
    /// sends (telemetry about 0.9 kB, tracking 0.3 kB, histograms at most 4 × 512 buckets,
    /// about 90 kB).
    #[must_use]
    pub const fn max_bytes(self) -> usize {
        match self {
            Self::Telemetry => 8 << 10,
            Self::Tracking => 4 << 10,
            Self::Histograms => 256 << 10,
        }
    }

    /// The zenoh key for the controller on `prefix`.
    #[must_use]
    pub fn key(self, prefix: &str) -> String {
        format!("rac/{prefix}/{}", self.as_str())
    }
}

/// A message refused: the key, the field (a JSON path; empty for the whole message) and
/// what was expected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused {
    /// The zenoh key it came on.
    pub key: String,
    /// The field, e.g. `metrics.compute_time.buckets[3][1]`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.key, self.message)
        } else {
            write!(f, "{}: {}: {}", self.key, self.field, self.message)
        }
    }
}

impl std::error::Error for Refused {}

/// The most samples one metric of one interval may hold (2^32: far beyond any telemetry
/// interval of any loop rate); more is refused, so totals never overflow.
pub const MAX_INTERVAL_COUNT: u64 = 1 << 32;

/// How far from 1 the norm of a received tip orientation may be (the controller sends
/// nalgebra's unit quaternions, norm 1 within a few ulp; `GoalPose`'s tolerance).
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// One cumulative latency (ns), as [`LatencyStats`].
fn stats(s: &LatencyStats) -> Value {
    json!({ "count": s.count, "p50_ns": s.p50_ns, "p99_ns": s.p99_ns, "p999_ns": s.p999_ns, "max_ns": s.max_ns })
}

fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// The telemetry message (the key [`Kind::Telemetry`]).
#[must_use]
pub fn telemetry_json(t: &Telemetry, gateway_ns: u64) -> String {
    json!({
        "sequence": t.sequence,
        "timestamp_ns": t.timestamp_ns,
        "gateway_ns": gateway_ns,
        "controller_instance": t.controller_instance,
        "controller_start_ns": t.controller_start_ns,
        "plant_instance": t.plant_instance,
        "ticks": t.ticks,
        "overruns": t.overruns,
        "late_states": t.late_states,
        "reused_states": t.reused_states,
        "skipped_states": t.skipped_states,
        "host_stalls": t.host_stalls,
        "fault_count": t.fault_count,
        "last_state_sequence": t.last_state_sequence,
        "last_command_sequence": t.last_command_sequence,
        "control_rate_hz": finite(t.control_rate_hz),
        "contact_ticks": t.contact_ticks,
        "contact_force_n": finite(t.contact_force_n),
        "max_contact_force_n": finite(t.max_contact_force_n),
        "fault_code": t.fault_code,
        "faulted": t.faulted != 0,
        "timing_mode": t.timing_mode,
        "law": t.law,
        "wake_lateness": stats(&t.wake_lateness),
        "compute_time": stats(&t.compute_time),
        "state_age": stats(&t.state_age),
        "state_to_torque": stats(&t.state_to_torque),
    })
    .to_string()
}

/// The tracking message of a telemetry sample (the key [`Kind::Tracking`]).
#[must_use]
pub fn tracking_json(t: &Telemetry, gateway_ns: u64) -> String {
    json!({
        "sequence": t.sequence,
        "controller_instance": t.controller_instance,
        "timestamp_ns": t.timestamp_ns,
        "gateway_ns": gateway_ns,
        "position_error_m": finite(t.position_error_m),
        "orientation_error_rad": finite(t.orientation_error_rad),
        "tip_position_desired_m": t.tip_position_desired_m.map(finite),
        "tip_position_actual_m": t.tip_position_actual_m.map(finite),
        "tip_orientation_desired": t.tip_orientation_desired.map(finite),
        "tip_orientation_actual": t.tip_orientation_actual.map(finite),
    })
    .to_string()
}

/// The histogram message of a (validated) snapshot (the key [`Kind::Histograms`]).
#[must_use]
pub fn histograms_json(s: &HistogramSnapshot, gateway_ns: u64) -> String {
    let config = HistogramConfig::of(s);
    let mut histogram = config.histogram();
    let mut metrics = Map::new();
    for metric in Metric::ALL {
        let sparse = s.metric(metric);
        histogram.reset();
        record_sparse(&mut histogram, sparse.entries());
        let q = |q: f64| {
            if histogram.is_empty() {
                0
            } else {
                histogram.value_at_quantile(q)
            }
        };
        let max = if histogram.is_empty() {
            0
        } else {
            histogram.max()
        };
        let buckets: Vec<[u64; 2]> = sparse.entries().map(|(v, c)| [v, c]).collect();
        metrics.insert(
            metric.as_str().to_owned(),
            json!({
                "truncated": sparse.truncated,
                "count": sparse.recorded(),
                "p50_ns": q(0.5), "p99_ns": q(0.99), "p999_ns": q(0.999),
                "max_ns": max,
                "buckets": buckets,
            }),
        );
    }
    json!({
        "sequence": s.sequence,
        "controller_instance": s.controller_instance,
        "interval_start_ns": s.interval_start_ns,
        "interval_end_ns": s.interval_end_ns,
        "gateway_ns": gateway_ns,
        "lowest_discernible_ns": s.lowest_discernible_ns,
        "highest_trackable_ns": s.highest_trackable_ns,
        "significant_figures": s.significant_figures,
        "metrics": metrics,
    })
    .to_string()
}

/// The tracking figures of one telemetry sample, as received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// The telemetry sample's `sequence`.
    pub sequence: u64,
    /// Its `controller_instance`.
    pub controller_instance: u64,
    /// Its `timestamp_ns` (the controller's CLOCK_MONOTONIC).
    pub timestamp_ns: u64,
    /// Tip position error, m (NaN: none yet).
    pub position_error_m: f64,
    /// Tip orientation error, rad (NaN: none yet).
    pub orientation_error_rad: f64,
    /// Desired tip position, base frame, m.
    pub tip_position_desired_m: [f64; 3],
    /// Actual tip position, base frame, m.
    pub tip_position_actual_m: [f64; 3],
    /// Desired tip orientation, base frame: unit quaternion (w, x, y, z); all 0 before the
    /// first tick.
    pub tip_orientation_desired: [f64; 4],
    /// Actual tip orientation, base frame: unit quaternion (w, x, y, z); all 0 before the
    /// first tick.
    pub tip_orientation_actual: [f64; 4],
}

impl Tracking {
    /// Writes the figures into `t`.
    pub fn apply(&self, t: &mut Telemetry) {
        t.position_error_m = self.position_error_m;
        t.orientation_error_rad = self.orientation_error_rad;
        t.tip_position_desired_m = self.tip_position_desired_m;
        t.tip_position_actual_m = self.tip_position_actual_m;
        t.tip_orientation_desired = self.tip_orientation_desired;
        t.tip_orientation_actual = self.tip_orientation_actual;
    }

    /// No figures (NaN), for a telemetry sample whose tracking did not come.
    pub fn clear(t: &mut Telemetry) {
        t.position_error_m = f64::NAN;
        t.orientation_error_rad = f64::NAN;
        t.tip_position_desired_m = [f64::NAN; 3];
        t.tip_position_actual_m = [f64::NAN; 3];
        t.tip_orientation_desired = [f64::NAN; 4];
        t.tip_orientation_actual = [f64::NAN; 4];
    }
}

/// A decoded message, with the two stamps its delay is measured from.
// A few messages a second, each moved once into the monitor's feed: boxing the telemetry
// (448 bytes) would only add an allocation per message.
#[derive(Debug, Clone, PartialEq)]
#[expect(
    clippy::large_enum_variant,
    reason = "a few messages a second: boxing would add an allocation each"
)]
pub enum Message {
    /// Telemetry (tracking fields NaN: they come on their own key).
    Telemetry(Telemetry),
    /// Tracking figures.
    Tracking(Tracking),
    /// A histogram snapshot, validated.
    Histograms(Box<HistogramSnapshot>),
}

impl Message {
    /// The controller's CLOCK_MONOTONIC of the figures: the telemetry's `timestamp_ns`, the
    /// snapshot's `interval_end_ns`.
    #[must_use]
    pub fn controller_ns(&self) -> u64 {
        match self {
            Self::Telemetry(t) => t.timestamp_ns,
            Self::Tracking(t) => t.timestamp_ns,
            Self::Histograms(s) => s.interval_end_ns,
        }
    }

    /// The sample's sequence number.
    #[must_use]
    pub fn sequence(&self) -> u64 {
        match self {
            Self::Telemetry(t) => t.sequence,
            Self::Tracking(t) => t.sequence,
            Self::Histograms(s) => s.sequence,
        }
    }
}

/// A decoded message and its `gateway_ns`.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The message.
    pub message: Message,
    /// When the gateway sent it (its CLOCK_MONOTONIC, ns).
    pub gateway_ns: u64,
}

/// Reads the fields of one JSON object, naming each by its path.
struct Fields<'a> {
    key: &'a str,
    path: String,
    object: &'a Map<String, Value>,
}

impl<'a> Fields<'a> {
    fn refuse(&self, field: &str, message: impl Into<String>) -> Refused {
        Refused {
            key: self.key.to_owned(),
            field: self.join(field),
            message: message.into(),
        }
    }

    fn join(&self, field: &str) -> String {
        if self.path.is_empty() {
            field.to_owned()
        } else {
            format!("{}.{field}", self.path)
        }
    }

    fn get(&self, field: &str) -> Result<&'a Value, Refused> {
        self.object
            .get(field)
            .ok_or_else(|| self.refuse(field, "missing"))
    }

    fn u64(&self, field: &str) -> Result<u64, Refused> {
        self.get(field)?
            .as_u64()
            .ok_or_else(|| self.refuse(field, "expected an unsigned integer"))
    }

    fn u32(&self, field: &str) -> Result<u32, Refused> {
        u32::try_from(self.u64(field)?)
            .map_err(|_| self.refuse(field, "expected an unsigned integer below 2^32"))
    }

    fn bool(&self, field: &str) -> Result<bool, Refused> {
        self.get(field)?
            .as_bool()
            .ok_or_else(|| self.refuse(field, "expected true or false"))
    }

    /// A finite number.
    fn finite(&self, field: &str) -> Result<f64, Refused> {
        self.get(field)?
            .as_f64()
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.refuse(field, "expected a finite number"))
    }

    /// A finite number, or `null` (→ NaN: no figure yet).
    fn figure(value: &Value) -> Option<f64> {
        match value {
            Value::Null => Some(f64::NAN),
            v => v.as_f64().filter(|v| v.is_finite()),
        }
    }

    fn optional_figure(&self, field: &str) -> Result<f64, Refused> {
        Self::figure(self.get(field)?)
            .ok_or_else(|| self.refuse(field, "expected a finite number or null"))
    }

    /// `N` finite numbers or nulls (→ NaN).
    fn figures<const N: usize>(&self, field: &str) -> Result<[f64; N], Refused> {
        let wrong = || self.refuse(field, format!("expected {N} finite numbers or nulls"));
        let items = self.get(field)?.as_array().ok_or_else(wrong)?;
        if items.len() != N {
            return Err(wrong());
        }
        let mut out = [0.0; N];
        for (o, v) in out.iter_mut().zip(items) {
            *o = Self::figure(v).ok_or_else(wrong)?;
        }
        Ok(out)
    }

    fn vector(&self, field: &str) -> Result<[f64; 3], Refused> {
        self.figures(field)
    }

    /// A unit quaternion (w, x, y, z), norm 1 within [`UNIT_TOLERANCE`]; or all 0 (no tick
    /// yet); or all null (no figure).
    fn quaternion(&self, field: &str) -> Result<[f64; 4], Refused> {
        let q: [f64; 4] = self.figures(field)?;
        let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        let none = q.iter().all(|x| x.is_nan()) || q.iter().all(|&x| x == 0.0);
        if none || (norm - 1.0).abs() <= UNIT_TOLERANCE {
            Ok(q)
        } else {
            Err(self.refuse(
                field,
                format!(
                    "expected a unit quaternion (w, x, y, z), all 0 or all null; its norm is {norm}"
                ),
            ))
        }
    }

    /// A finite number ≥ 0.
    fn force(&self, field: &str) -> Result<f64, Refused> {
        Some(self.finite(field)?)
            .filter(|&v| v >= 0.0)
            .ok_or_else(|| self.refuse(field, "expected a force ≥ 0 N"))
    }

    fn object(&self, field: &str) -> Result<Fields<'a>, Refused> {
        let object = self
            .get(field)?
            .as_object()
            .ok_or_else(|| self.refuse(field, "expected an object"))?;
        Ok(Fields {
            key: self.key,
            path: self.join(field),
            object,
        })
    }

    fn stats(&self, field: &str) -> Result<LatencyStats, Refused> {
        let o = self.object(field)?;
        Ok(LatencyStats {
            count: o.u64("count")?,
            p50_ns: o.u64("p50_ns")?,
            p99_ns: o.u64("p99_ns")?,
            p999_ns: o.u64("p999_ns")?,
            max_ns: o.u64("max_ns")?,
        })
    }
}

/// Refuses a message of `len` bytes on `key` if it is longer than [`Kind::max_bytes`].
///
/// # Errors
/// [`Refused`], naming the length.
pub fn check_size(kind: Kind, key: &str, len: usize) -> Result<(), Refused> {
    if len > kind.max_bytes() {
        return Err(Refused {
            key: key.to_owned(),
            field: String::new(),
            message: format!(
                "{len} bytes, more than the {} a message on this key may have",
                kind.max_bytes()
            ),
        });
    }
    Ok(())
}

/// Decodes a message received on `key` of kind `kind`.
///
/// # Errors
/// [`Refused`]: too large, not a JSON object, or a field missing, of the wrong type, out of
/// range, non-finite, or inconsistent (a histogram `count` that is not its buckets' sum).
pub fn decode(kind: Kind, key: &str, bytes: &[u8]) -> Result<Received, Refused> {
    let whole = |message: String| Refused {
        key: key.to_owned(),
        field: String::new(),
        message,
    };
    check_size(kind, key, bytes.len())?;
    let value: Value = serde_json::from_slice(bytes).map_err(|e| {
        whole(format!(
            "not JSON ({e}; NaN and Infinity are not JSON numbers)"
        ))
    })?;
    let object = value
        .as_object()
        .ok_or_else(|| whole("expected a JSON object".to_owned()))?;
    let f = Fields {
        key,
        path: String::new(),
        object,
    };
    let message = match kind {
        Kind::Telemetry => Message::Telemetry(telemetry(&f)?),
        Kind::Tracking => Message::Tracking(tracking(&f)?),
        Kind::Histograms => Message::Histograms(histograms(&f)?),
    };
    Ok(Received {
        message,
        gateway_ns: f.u64("gateway_ns")?,
    })
}

fn telemetry(f: &Fields) -> Result<Telemetry, Refused> {
    let mut t = Telemetry::zeroed();
    t.sequence = f.u64("sequence")?;
    t.timestamp_ns = f.u64("timestamp_ns")?;
    t.controller_instance = f.u64("controller_instance")?;
    t.controller_start_ns = f.u64("controller_start_ns")?;
    t.plant_instance = f.u64("plant_instance")?;
    t.ticks = f.u64("ticks")?;
    t.overruns = f.u64("overruns")?;
    t.late_states = f.u64("late_states")?;
    t.reused_states = f.u64("reused_states")?;
    t.skipped_states = f.u64("skipped_states")?;
    t.host_stalls = f.u64("host_stalls")?;
    t.fault_count = f.u64("fault_count")?;
    t.last_state_sequence = f.u64("last_state_sequence")?;
    t.last_command_sequence = f.u64("last_command_sequence")?;
    t.control_rate_hz = f.finite("control_rate_hz")?;
    t.contact_ticks = f.u64("contact_ticks")?;
    t.contact_force_n = f.force("contact_force_n")?;
    t.max_contact_force_n = f.force("max_contact_force_n")?;
    t.fault_code = f.u32("fault_code")?;
    t.faulted = u32::from(f.bool("faulted")?);
    t.timing_mode = f.u32("timing_mode")?;
    t.law = f.u32("law")?;
    t.wake_lateness = f.stats("wake_lateness")?;
    t.compute_time = f.stats("compute_time")?;
    t.state_age = f.stats("state_age")?;
    t.state_to_torque = f.stats("state_to_torque")?;
    Tracking::clear(&mut t);
    Ok(t)
}

fn tracking(f: &Fields) -> Result<Tracking, Refused> {
    Ok(Tracking {
        sequence: f.u64("sequence")?,
        controller_instance: f.u64("controller_instance")?,
        timestamp_ns: f.u64("timestamp_ns")?,
        position_error_m: f.optional_figure("position_error_m")?,
        orientation_error_rad: f.optional_figure("orientation_error_rad")?,
        tip_position_desired_m: f.vector("tip_position_desired_m")?,
        tip_position_actual_m: f.vector("tip_position_actual_m")?,
        tip_orientation_desired: f.quaternion("tip_orientation_desired")?,
        tip_orientation_actual: f.quaternion("tip_orientation_actual")?,
    })
}

fn histograms(f: &Fields) -> Result<Box<HistogramSnapshot>, Refused> {
    let mut s = Box::new(HistogramSnapshot::zeroed());
    s.sequence = f.u64("sequence")?;
    s.controller_instance = f.u64("controller_instance")?;
    s.interval_start_ns = f.u64("interval_start_ns")?;
    s.interval_end_ns = f.u64("interval_end_ns")?;
    s.lowest_discernible_ns = f.u64("lowest_discernible_ns")?;
    s.highest_trackable_ns = f.u64("highest_trackable_ns")?;
    s.significant_figures = f.u32("significant_figures")?;
    let metrics = f.object("metrics")?;
    if metrics.object.len() != METRIC_COUNT {
        return Err(f.refuse(
            "metrics",
            format!("expected exactly the {METRIC_COUNT} metrics"),
        ));
    }
    for metric in Metric::ALL {
        let m = metrics.object(metric.as_str())?;
        let sparse = s.metric_mut(metric);
        sparse.truncated = m.u32("truncated")?;
        let buckets = m
            .get("buckets")?
            .as_array()
            .ok_or_else(|| m.refuse("buckets", "expected an array"))?;
        if buckets.len() > SPARSE_CAPACITY {
            return Err(m.refuse(
                "buckets",
                format!("{} buckets, more than {SPARSE_CAPACITY}", buckets.len()),
            ));
        }
        let mut sum = 0u64;
        for (i, bucket) in buckets.iter().enumerate() {
            let field = format!("buckets[{i}]");
            let pair = bucket
                .as_array()
                .filter(|p| p.len() == 2)
                .ok_or_else(|| m.refuse(&field, "expected [value_ns, count]"))?;
            let (Some(value), Some(count)) = (pair[0].as_u64(), pair[1].as_u64()) else {
                return Err(m.refuse(&field, "expected two unsigned integers"));
            };
            if count == 0 {
                return Err(m.refuse(&field, "a bucket's count is at least 1"));
            }
            sum = sum.saturating_add(count);
            if sum > MAX_INTERVAL_COUNT {
                return Err(m.refuse(
                    &field,
                    format!("more than {MAX_INTERVAL_COUNT} samples in one interval"),
                ));
            }
            sparse.push(value, count);
        }
        let count = m.u64("count")?;
        if count != sum {
            return Err(m.refuse("count", format!("{count}, but the buckets hold {sum}")));
        }
        for field in ["p50_ns", "p99_ns", "p999_ns", "max_ns"] {
            m.u64(field)?;
        }
    }
    s.validate().map_err(|e| f.refuse("", e.to_string()))?;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry() -> Telemetry {
        let mut t = Telemetry::zeroed();
        t.sequence = 7;
        t.timestamp_ns = 1_000_000;
        t.controller_instance = 3;
        t.control_rate_hz = 200.0;
        t.ticks = 1234;
        t.host_stalls = 3;
        t.timing_mode = 1;
        t.law = 2;
        t.compute_time.p99_ns = 12_345;
        t.position_error_m = 0.125;
        t.orientation_error_rad = f64::NAN;
        t.tip_position_actual_m = [0.1, 0.2, 0.3];
        t.tip_orientation_desired = [0.5, -0.5, 0.5, 0.5];
        t.tip_orientation_actual = [0.0, 0.6, 0.0, 0.8];
        t.contact_ticks = 17;
        t.contact_force_n = 0.0;
        t.max_contact_force_n = 42.5;
        t
    }

    fn snapshot() -> HistogramSnapshot {
        let mut s = HistogramSnapshot::zeroed();
        s.sequence = 7;
        s.interval_start_ns = 900_000;
        s.interval_end_ns = 1_000_000;
        s.lowest_discernible_ns = 1;
        s.highest_trackable_ns = 10_000_000_000;
        s.significant_figures = 2;
        s.metric_mut(Metric::ComputeTime).push(20_095, 18);
        s.metric_mut(Metric::ComputeTime).push(41_215, 2);
        s
    }

    #[test]
    fn every_message_decodes_to_what_was_sent() {
        let t = telemetry();
        let got = decode(Kind::Telemetry, "k", telemetry_json(&t, 5).as_bytes()).unwrap();
        assert_eq!(got.gateway_ns, 5);
        let Message::Telemetry(mut back) = got.message else {
            panic!("telemetry")
        };
        let Message::Tracking(tr) = decode(Kind::Tracking, "k", tracking_json(&t, 5).as_bytes())
            .unwrap()
            .message
        else {
            panic!("tracking")
        };
        tr.apply(&mut back);
        // NaN ≠ NaN: compare the bits.
        assert_eq!(format!("{back:?}"), format!("{t:?}"));

        let s = snapshot();
        let json = histograms_json(&s, 5);
        let v: Value = serde_json::from_str(&json).unwrap();
        let m = &v["metrics"]["compute_time"];
        assert_eq!(
            (m["count"].as_u64(), m["p50_ns"].as_u64()),
            (Some(20), Some(20_095))
        );
        assert_eq!(
            (m["p99_ns"].as_u64(), m["max_ns"].as_u64()),
            (Some(41_215), Some(41_215))
        );
        let Message::Histograms(back) = decode(Kind::Histograms, "k", json.as_bytes())
            .unwrap()
            .message
        else {
            panic!("histograms")
        };
        assert_eq!(*back, s);
    }

    fn refused(kind: Kind, v: &Value) -> Refused {
        decode(kind, "rac/p/x", v.to_string().as_bytes()).unwrap_err()
    }

    #[test]
    fn what_is_wrong_is_refused_naming_the_key_and_the_field() {
        let t: Value = serde_json::from_str(&telemetry_json(&telemetry(), 5)).unwrap();
        let mut bad = t.clone();
        bad["ticks"] = json!(-1);
        assert_eq!(refused(Kind::Telemetry, &bad).field, "ticks");
        bad = t.clone();
        bad["compute_time"]["p99_ns"] = json!(1.5);
        let e = refused(Kind::Telemetry, &bad);
        assert_eq!(
            e.to_string(),
            "rac/p/x: compute_time.p99_ns: expected an unsigned integer"
        );
        bad = t.clone();
        bad["control_rate_hz"] = Value::Null;
        assert_eq!(refused(Kind::Telemetry, &bad).field, "control_rate_hz");
        bad = t.clone();
        bad["fault_code"] = json!(1u64 << 40);
        assert_eq!(refused(Kind::Telemetry, &bad).field, "fault_code");
        bad = t.clone();
        bad["max_contact_force_n"] = json!(-1.0);
        let e = refused(Kind::Telemetry, &bad);
        assert_eq!(
            e.to_string(),
            "rac/p/x: max_contact_force_n: expected a force ≥ 0 N"
        );
        bad = t;
        bad.as_object_mut().unwrap().remove("contact_ticks");
        assert_eq!(refused(Kind::Telemetry, &bad).field, "contact_ticks");

        let tr: Value = serde_json::from_str(&tracking_json(&telemetry(), 5)).unwrap();
        let mut bad = tr.clone();
        bad["tip_position_actual_m"] = json!([1.0, 2.0]);
        assert_eq!(refused(Kind::Tracking, &bad).field, "tip_position_actual_m");
        bad = tr.clone();
        bad["tip_orientation_actual"] = json!([1.0, 0.0, 0.0, 0.1]);
        let e = refused(Kind::Tracking, &bad);
        assert_eq!(e.field, "tip_orientation_actual");
        assert!(e.message.contains("unit quaternion"), "{e}");
        bad["tip_orientation_actual"] = json!([0.0, 0.0, 0.0]);
        assert_eq!(
            refused(Kind::Tracking, &bad).field,
            "tip_orientation_actual"
        );
        for none in [json!([0.0, 0.0, 0.0, 0.0]), json!([null, null, null, null])] {
            bad["tip_orientation_actual"] = none;
            assert!(decode(Kind::Tracking, "k", bad.to_string().as_bytes()).is_ok());
        }
        bad = tr;
        bad["position_error_m"] = json!("NaN");
        assert_eq!(refused(Kind::Tracking, &bad).field, "position_error_m");

        let h: Value = serde_json::from_str(&histograms_json(&snapshot(), 5)).unwrap();
        let mut bad = h.clone();
        bad["metrics"]["compute_time"]["count"] = json!(21);
        let e = refused(Kind::Histograms, &bad);
        assert_eq!(e.field, "metrics.compute_time.count");
        assert!(e.message.contains("buckets hold 20"), "{e}");
        bad = h.clone();
        bad["metrics"]["state_age"]["buckets"] = json!([[5, 0]]);
        assert_eq!(
            refused(Kind::Histograms, &bad).field,
            "metrics.state_age.buckets[0]"
        );
        bad = h.clone();
        bad["metrics"]["state_age"]["buckets"] = json!(vec![[5, 1]; SPARSE_CAPACITY + 1]);
        assert_eq!(
            refused(Kind::Histograms, &bad).field,
            "metrics.state_age.buckets"
        );
        bad = h.clone();
        bad["metrics"]["state_age"]["buckets"] = json!([[5, u64::MAX]]);
        assert!(
            refused(Kind::Histograms, &bad)
                .message
                .contains("more than")
        );
        bad = h.clone();
        bad["significant_figures"] = json!(9);
        assert!(
            refused(Kind::Histograms, &bad)
                .message
                .contains("configuration")
        );
        bad = h;
        bad["metrics"]
            .as_object_mut()
            .unwrap()
            .remove("compute_time");
        assert_eq!(refused(Kind::Histograms, &bad).field, "metrics");

        let whole = |bytes: &[u8]| decode(Kind::Tracking, "rac/p/tracking", bytes).unwrap_err();
        assert!(whole(b"{\"sequence\": NaN}").message.contains("not JSON"));
        assert!(whole(b"[1]").message.contains("object"));
        let huge = vec![b' '; Kind::Tracking.max_bytes() + 1];
        let e = whole(&huge);
        assert!(
            e.to_string().starts_with("rac/p/tracking: 4097 bytes"),
            "{e}"
        );
    }
}
