//! Monitoring from another host. A gateway process on the robot's PC subscribes, as
//! `rac monitor` does, to the controller's telemetry over iceoryx2 (`protocol::ipc::MonitorPorts`,
//! an observer: it never creates a service and never makes the controller wait) and
//! publishes each sample on zenoh; a remote monitor on a workstation subscribes to it.
//! Neither is a real-time process: zenoh (and its tokio runtime) stays out of
//! `rac-controller`, `rac-plant` and `rac`, and out of the default build (feature
//! `zenoh`, off by default).
//!
//! What crosses the network: one JSON object per telemetry sample (10 Hz by default, about
//! 1 kB) on the key [`telemetry_key`], made by [`telemetry_json`]; nothing goes the other
//! way (the remote side cannot command anything). Links are TCP only, to explicit
//! `tcp/<address>:<port>` endpoints ([`Endpoint`]); zenoh's multicast and gossip scouting
//! are off, so nothing is announced on the network.

#[cfg(feature = "zenoh")]
pub mod link;

use protocol::controller_to_monitor::{LatencyStats, Telemetry};
use serde_json::{Value, json};

/// A zenoh TCP endpoint, `tcp/<address>:<port>`, checked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint(String);

impl Endpoint {
    /// Parses `tcp/<address>:<port>` (IPv4 or a bracketed IPv6 address, port 1–65535).
    ///
    /// # Errors
    /// What is wrong, naming the text.
    pub fn parse(s: &str) -> Result<Self, String> {
        let expected =
            || format!("expected tcp/<address>:<port>, e.g. tcp/10.0.0.1:7447, got {s:?}");
        let rest = s.strip_prefix("tcp/").ok_or_else(expected)?;
        let addr: std::net::SocketAddr = rest.parse().map_err(|_| expected())?;
        if addr.port() == 0 {
            return Err(expected());
        }
        Ok(Self(s.to_owned()))
    }

    /// As zenoh writes it.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// The zenoh key of the telemetry of the controller on `prefix`.
#[must_use]
pub fn telemetry_key(prefix: &str) -> String {
    format!("rac/{prefix}/telemetry")
}

fn stats(s: &LatencyStats) -> Value {
    json!({ "count": s.count, "p50_ns": s.p50_ns, "p99_ns": s.p99_ns, "p999_ns": s.p999_ns, "max_ns": s.max_ns })
}

/// One telemetry sample as it crosses the network: its fields, plus `gateway_ns`, the
/// gateway's CLOCK_MONOTONIC when it forwarded the sample (on the same host as the
/// controller's `timestamp_ns`).
#[must_use]
pub fn telemetry_json(t: &Telemetry, gateway_ns: u64) -> String {
    let finite = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    json!({
        "sequence": t.sequence,
        "timestamp_ns": t.timestamp_ns,
        "gateway_ns": gateway_ns,
        "controller_instance": t.controller_instance,
        "plant_instance": t.plant_instance,
        "ticks": t.ticks,
        "overruns": t.overruns,
        "late_states": t.late_states,
        "reused_states": t.reused_states,
        "skipped_states": t.skipped_states,
        "fault_count": t.fault_count,
        "fault_code": t.fault_code,
        "faulted": t.faulted != 0,
        "control_rate_hz": finite(t.control_rate_hz),
        "position_error_m": finite(t.position_error_m),
        "orientation_error_rad": finite(t.orientation_error_rad),
        "tip_position_desired_m": t.tip_position_desired_m.map(finite),
        "tip_position_actual_m": t.tip_position_actual_m.map(finite),
        "wake_lateness": stats(&t.wake_lateness),
        "compute_time": stats(&t.compute_time),
        "state_age": stats(&t.state_age),
        "state_to_torque": stats(&t.state_to_torque),
    })
    .to_string()
}

/// What the remote monitor shows of a sample received (untrusted: from the network).
#[derive(Clone, Debug, PartialEq)]
pub struct Remote {
    /// The sample, as received.
    pub value: Value,
    /// Controller → remote [µs] (meaningful when both share a clock: one host).
    pub delay_us: f64,
    /// Controller → gateway [µs].
    pub gateway_delay_us: f64,
}

/// Decodes a sample received at `now_ns` (CLOCK_MONOTONIC).
///
/// # Errors
/// What is wrong with it (not JSON, a missing or non-integer stamp).
pub fn decode(bytes: &[u8], now_ns: u64) -> Result<Remote, String> {
    let value: Value = serde_json::from_slice(bytes).map_err(|e| format!("not JSON: {e}"))?;
    let stamp = |k: &str| {
        value
            .get(k)
            .and_then(Value::as_u64)
            .ok_or_else(|| format!("{k}: expected an unsigned integer"))
    };
    let (sent, forwarded) = (stamp("timestamp_ns")?, stamp("gateway_ns")?);
    let us = |a: u64, b: u64| (b as f64 - a as f64) * 1e-3;
    Ok(Remote {
        delay_us: us(sent, now_ns),
        gateway_delay_us: us(sent, forwarded),
        value,
    })
}

/// One line for a person: sequence, ticks, faults, tracking errors, loop timing, delay.
#[must_use]
pub fn render(r: &Remote) -> String {
    let v = &r.value;
    let n = |k: &str| v.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let p99 = |k: &str| v[k]["p99_ns"].as_f64().unwrap_or(f64::NAN) * 1e-3;
    format!(
        "#{} ticks {} overruns {} faults {} | pos err {:.3e} m, orient err {:.3e} rad | p99 µs: wake {:.1}, compute {:.1}, state→torque {:.1} | delay {:.0} µs",
        n("sequence"),
        n("ticks"),
        n("overruns"),
        n("fault_count"),
        n("position_error_m"),
        n("orientation_error_rad"),
        p99("wake_lateness"),
        p99("compute_time"),
        p99("state_to_torque"),
        r.delay_us
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_explicit_tcp_endpoints_are_accepted() {
        assert!(Endpoint::parse("tcp/10.0.0.1:7447").is_ok());
        assert!(Endpoint::parse("tcp/[::1]:7447").is_ok());
        for bad in [
            "udp/10.0.0.1:7447",
            "tcp/10.0.0.1",
            "tcp/host.example:7447",
            "tcp/10.0.0.1:0",
            "10.0.0.1:7447",
        ] {
            let e = Endpoint::parse(bad).unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn a_sample_crosses_as_json_and_its_delay_is_measured() {
        let mut t = Telemetry::zeroed();
        t.sequence = 7;
        t.timestamp_ns = 1_000_000;
        t.position_error_m = f64::NAN;
        t.compute_time.p99_ns = 12_345;
        let r = decode(telemetry_json(&t, 1_200_000).as_bytes(), 1_500_000).unwrap();
        assert_eq!(r.value["sequence"], 7);
        assert_eq!(r.value["position_error_m"], Value::Null);
        assert_eq!((r.gateway_delay_us, r.delay_us), (200.0, 500.0));
        assert!(render(&r).contains("compute 12.3"), "{}", render(&r));
        assert!(decode(b"{\"timestamp_ns\": -1}", 0).is_err());
        assert!(decode(b"\xff", 0).is_err());
    }
}
