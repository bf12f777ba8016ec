//! `/diagnostics`: the controller's state as `diagnostic_msgs/msg/DiagnosticArray`, once a
//! second, from its newest telemetry (`protocol::controller_to_monitor::Telemetry`, about
//! 10 Hz) and the one a second before; and the gateway's own counts.
//!
//! Two statuses: `rac_controller <prefix>` and `rac_ros2_gateway <prefix>`. The
//! controller's level: STALE without telemetry (none yet, or none for
//! [`STALE_AFTER_S`]); ERROR when it faulted (the message names the fault); WARN when
//! its overruns, late, reused or skipped states or host stalls grew since the previous
//! array; else OK. Its values: every counter of the telemetry, the rate, law and timing
//! mode, the tracking error, and the four latencies' p50, p99, p99.9 and max [µs]
//! (cumulative since the controller started).

use crate::msg::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time, level};
use protocol::controller_to_monitor::{ControlLaw, FaultCode, LatencyStats, Telemetry, TimingMode};

/// Telemetry older than this [s] is stale (the controller sends about 10 Hz).
pub const STALE_AFTER_S: f64 = 1.0;

/// What the gateway counted since it started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    /// Goal requests sent to the controller.
    pub goals_sent: u64,
    /// ROS goal messages refused by the gateway (frame, pose count, verb).
    pub goals_refused: u64,
    /// Goal statuses forwarded.
    pub statuses: u64,
    /// Joint states turned into `/tf` and the tip's actual pose.
    pub states_published: u64,
    /// Joint states not used: another joint count than the chain's, or a q not finite.
    pub states_refused: u64,
    /// Telemetry samples taken.
    pub telemetry: u64,
}

/// The newest telemetry, when it came [s ago], and the one the previous array used.
#[derive(Clone, Copy, Debug)]
pub struct Seen<'a> {
    /// The newest sample.
    pub newest: &'a Telemetry,
    /// Its age [s].
    pub age_s: f64,
    /// The sample of the previous array, if any.
    pub previous: Option<&'a Telemetry>,
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_owned(),
        value: value.to_string(),
    }
}

fn latency(values: &mut Vec<KeyValue>, name: &str, s: &LatencyStats) {
    for (q, ns) in [
        ("p50", s.p50_ns),
        ("p99", s.p99_ns),
        ("p999", s.p999_ns),
        ("max", s.max_ns),
    ] {
        values.push(kv(
            &format!("{name}_{q}_us"),
            format!("{:.1}", ns as f64 / 1e3),
        ));
    }
}

/// The controller's level and message.
fn judge(seen: Option<Seen<'_>>) -> (u8, String) {
    let Some(s) = seen else {
        return (level::STALE, "no telemetry from the controller yet".into());
    };
    if s.age_s > STALE_AFTER_S {
        return (
            level::STALE,
            format!(
                "no telemetry for {:.1} s: is the controller running?",
                s.age_s
            ),
        );
    }
    let t = s.newest;
    if t.is_faulted() {
        let name = FaultCode::try_from(t.fault_code).map_or("unknown fault", FaultCode::name);
        return (
            level::ERROR,
            format!("faulted: {name} (code {})", t.fault_code),
        );
    }
    if let Some(p) = s
        .previous
        .filter(|p| p.controller_instance == t.controller_instance)
    {
        let grew: Vec<String> = [
            ("overruns", t.overruns, p.overruns),
            ("late states", t.late_states, p.late_states),
            ("reused states", t.reused_states, p.reused_states),
            ("skipped states", t.skipped_states, p.skipped_states),
            ("host stalls", t.host_stalls, p.host_stalls),
        ]
        .into_iter()
        .filter(|(_, now, before)| now > before)
        .map(|(what, now, before)| format!("{} {what}", now - before))
        .collect();
        if !grew.is_empty() {
            return (
                level::WARN,
                format!("since the last report: {}", grew.join(", ")),
            );
        }
    }
    (level::OK, format!("running at {:.1} Hz", t.control_rate_hz))
}

/// The array at `stamp` for the controller on `prefix`.
#[must_use]
pub fn diagnostics(
    stamp: Time,
    prefix: &str,
    seen: Option<Seen<'_>>,
    counts: &Counts,
) -> DiagnosticArray {
    let (lvl, message) = judge(seen);
    let mut values = Vec::new();
    if let Some(s) = seen {
        let t = s.newest;
        values.extend([
            kv(
                "controller_instance",
                format!("{:#x}", t.controller_instance),
            ),
            kv("plant_instance", format!("{:#x}", t.plant_instance)),
            kv("telemetry_age_s", format!("{:.3}", s.age_s)),
            kv("control_rate_hz", format!("{:.3}", t.control_rate_hz)),
            kv(
                "law",
                ControlLaw::try_from(t.law).map_or("unknown".into(), |l| format!("{l:?}")),
            ),
            kv(
                "timing_mode",
                TimingMode::try_from(t.timing_mode).map_or("unknown".into(), |m| format!("{m:?}")),
            ),
            kv("ticks", t.ticks),
            kv("overruns", t.overruns),
            kv("late_states", t.late_states),
            kv("reused_states", t.reused_states),
            kv("skipped_states", t.skipped_states),
            kv("host_stalls", t.host_stalls),
            kv("fault_count", t.fault_count),
            kv("fault_code", t.fault_code),
            kv("faulted", t.is_faulted()),
            kv("position_error_m", format!("{:e}", t.position_error_m)),
            kv(
                "orientation_error_rad",
                format!("{:e}", t.orientation_error_rad),
            ),
            kv("contact_ticks", t.contact_ticks),
            kv("contact_force_n", t.contact_force_n),
            kv("max_contact_force_n", t.max_contact_force_n),
        ]);
        latency(&mut values, "wake_lateness", &t.wake_lateness);
        latency(&mut values, "compute_time", &t.compute_time);
        latency(&mut values, "state_age", &t.state_age);
        latency(&mut values, "state_to_torque", &t.state_to_torque);
    }
    let controller = DiagnosticStatus {
        level: lvl,
        name: format!("rac_controller {prefix}"),
        message,
        hardware_id: prefix.to_owned(),
        values,
    };
    let c = counts;
    let gateway = DiagnosticStatus {
        level: level::OK,
        name: format!("rac_ros2_gateway {prefix}"),
        message: format!("{} goals sent, {} refused", c.goals_sent, c.goals_refused),
        hardware_id: prefix.to_owned(),
        values: vec![
            kv("goals_sent", c.goals_sent),
            kv("goals_refused", c.goals_refused),
            kv("statuses", c.statuses),
            kv("states_published", c.states_published),
            kv("states_refused", c.states_refused),
            kv("telemetry", c.telemetry),
        ],
    };
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![controller, gateway],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry() -> Telemetry {
        let mut t = Telemetry::zeroed();
        t.controller_instance = 9;
        t.control_rate_hz = 200.0;
        t.law = ControlLaw::Coupled.into();
        t.timing_mode = TimingMode::ControllerClocked.into();
        t.ticks = 1000;
        t.compute_time.p99_ns = 12_345;
        t
    }

    fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
        &s.values.iter().find(|v| v.key == key).expect(key).value
    }

    #[test]
    fn a_running_controller_is_ok_with_its_figures() {
        let t = telemetry();
        let a = diagnostics(
            Time::default(),
            "rac",
            Some(Seen {
                newest: &t,
                age_s: 0.05,
                previous: None,
            }),
            &Counts::default(),
        );
        let s = &a.status[0];
        assert_eq!(
            (s.level, s.name.as_str()),
            (level::OK, "rac_controller rac")
        );
        assert_eq!(value(s, "law"), "Coupled");
        assert_eq!(value(s, "timing_mode"), "ControllerClocked");
        assert_eq!(value(s, "compute_time_p99_us"), "12.3");
        assert_eq!(value(s, "ticks"), "1000");
        assert_eq!(a.status[1].name, "rac_ros2_gateway rac");
    }

    #[test]
    fn overruns_since_the_last_array_warn_and_a_fault_is_an_error() {
        let before = telemetry();
        let mut now = telemetry();
        now.overruns = 3;
        now.late_states = 1;
        let seen = Seen {
            newest: &now,
            age_s: 0.0,
            previous: Some(&before),
        };
        let s = &diagnostics(Time::default(), "rac", Some(seen), &Counts::default()).status[0];
        assert_eq!(s.level, level::WARN);
        assert!(
            s.message.contains("3 overruns") && s.message.contains("1 late states"),
            "{}",
            s.message
        );
        now.faulted = 1;
        now.fault_code = FaultCode::StaleState.into();
        let seen = Seen {
            newest: &now,
            age_s: 0.0,
            previous: Some(&before),
        };
        let s = &diagnostics(Time::default(), "rac", Some(seen), &Counts::default()).status[0];
        assert_eq!(s.level, level::ERROR);
        assert!(s.message.contains("StaleState"), "{}", s.message);
    }

    #[test]
    fn no_or_old_telemetry_is_stale() {
        let s = &diagnostics(Time::default(), "rac", None, &Counts::default()).status[0];
        assert_eq!(s.level, level::STALE);
        let t = telemetry();
        let seen = Seen {
            newest: &t,
            age_s: 2.5,
            previous: None,
        };
        let s = &diagnostics(Time::default(), "rac", Some(seen), &Counts::default()).status[0];
        assert_eq!(s.level, level::STALE);
        assert!(s.message.contains("2.5 s"), "{}", s.message);
    }
}
