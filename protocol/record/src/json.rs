//! The JSON text of the MCAP messages, written without a serializer into a reused buffer:
//! numbers as Rust's `{:e}` (the shortest text that parses back to the same `f64`; `null`
//! for a non-finite value), Foxglove's time, vector and quaternion objects.

use protocol::controller_to_monitor::LatencyStats;
use serde_json::Value;
use std::fmt::Write as _;

/// A Foxglove time `{"sec", "nsec"}` of `ns` nanoseconds.
pub(crate) fn stamp(b: &mut String, ns: u64) {
    let _ = write!(
        b,
        r#"{{"sec":{},"nsec":{}}}"#,
        ns / 1_000_000_000,
        ns % 1_000_000_000
    );
}

/// A number, `null` if not finite.
pub(crate) fn number(b: &mut String, v: f64) {
    if v.is_finite() {
        let _ = write!(b, "{v:e}");
    } else {
        b.push_str("null");
    }
}

/// An array of numbers.
pub(crate) fn array(b: &mut String, values: &[f64]) {
    b.push('[');
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            b.push(',');
        }
        number(b, *v);
    }
    b.push(']');
}

/// An array of strings.
pub(crate) fn names<'a>(b: &mut String, names: impl Iterator<Item = &'a String>) {
    b.push('[');
    for (i, n) in names.enumerate() {
        if i > 0 {
            b.push(',');
        }
        let _ = write!(b, "{}", Value::from(n.as_str()));
    }
    b.push(']');
}

/// A vector `{"x", "y", "z"}`.
pub(crate) fn xyz(b: &mut String, v: &[f64]) {
    for (i, (k, x)) in ["x", "y", "z"].iter().zip(v).enumerate() {
        b.push_str(if i == 0 { "{" } else { "," });
        let _ = write!(b, r#""{k}":"#);
        number(b, *x);
    }
    b.push('}');
}

/// A quaternion stored (w, x, y, z) as Foxglove's (x, y, z, w) object.
pub(crate) fn wxyz(b: &mut String, q: &[f64]) {
    let [w, x, y, z] = [q[0], q[1], q[2], q[3]];
    for (i, (k, v)) in [("x", x), ("y", y), ("z", z), ("w", w)].iter().enumerate() {
        b.push_str(if i == 0 { "{" } else { "," });
        let _ = write!(b, r#""{k}":"#);
        number(b, *v);
    }
    b.push('}');
}

/// A twist `{"angular", "linear"}` of [ω; v].
pub(crate) fn twist(b: &mut String, t: &[f64; 6]) {
    b.push_str(r#"{"angular":"#);
    xyz(b, &t[..3]);
    b.push_str(r#","linear":"#);
    xyz(b, &t[3..]);
    b.push('}');
}

/// Latency statistics.
pub(crate) fn latency(b: &mut String, s: &LatencyStats) {
    let _ = write!(
        b,
        r#"{{"count":{},"p50_ns":{},"p99_ns":{},"p999_ns":{},"max_ns":{}}}"#,
        s.count, s.p50_ns, s.p99_ns, s.p999_ns, s.max_ns
    );
}
