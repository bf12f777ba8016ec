//! The live view (without `--json`): on a terminal a frame of plain text redrawn about
//! twice a second ([`render`]); otherwise one line a refresh ([`line()`]).

use std::fmt::Write;

use hdrhistogram::Histogram;
use protocol::controller_to_monitor::{
    ControlLaw, FaultCode, LatencyStats, Metric, Telemetry, TimingMode,
};

use super::stats::{MonitorState, Percentiles};

/// ANSI: cursor home, clear screen.
pub const CLEAR: &str = "\x1b[H\x1b[2J";

/// The name of a controller fault code (`Telemetry::fault_code`).
#[must_use]
pub fn fault_name(code: u32) -> &'static str {
    match code {
        0 => "none",
        _ => FaultCode::try_from(code).map_or("unknown", FaultCode::name),
    }
}

/// The name of a `Telemetry::timing_mode` value.
#[must_use]
pub fn timing_mode_name(value: u32) -> &'static str {
    match TimingMode::try_from(value) {
        Ok(TimingMode::ControllerClocked) => "controller-clocked",
        Ok(TimingMode::PlantClocked) => "plant-clocked",
        Ok(TimingMode::Lockstep) => "lockstep",
        Err(_) => "unknown",
    }
}

/// The name of a `Telemetry::law` value.
#[must_use]
pub fn law_name(value: u32) -> &'static str {
    match ControlLaw::try_from(value) {
        Ok(ControlLaw::Coupled) => "coupled",
        Ok(ControlLaw::Decoupled) => "decoupled",
        Err(_) => "unknown",
    }
}

/// The contact figures: "none" before any tick in contact, else the ticks in contact, the
/// newest state's force and the largest since start [N].
#[must_use]
pub fn contact_text(t: &Telemetry) -> String {
    if t.contact_ticks == 0 {
        "none".to_owned()
    } else {
        format!(
            "{} ticks in contact   force {:.1} N now, {:.1} N max",
            t.contact_ticks, t.contact_force_n, t.max_contact_force_n
        )
    }
}

/// Row label of a metric.
const fn label(metric: Metric) -> &'static str {
    match metric {
        Metric::WakeLateness => "wake-up lateness",
        Metric::ComputeTime => "compute",
        Metric::StateAge => "state age",
        Metric::StateToTorque => "state to torque",
    }
}

fn stats_of(t: &Telemetry, metric: Metric) -> &LatencyStats {
    match metric {
        Metric::WakeLateness => &t.wake_lateness,
        Metric::ComputeTime => &t.compute_time,
        Metric::StateAge => &t.state_age,
        Metric::StateToTorque => &t.state_to_torque,
    }
}

fn cells(out: &mut String, p: Option<Percentiles>) {
    match p {
        Some(p) => {
            for v in [p.p50, p.p99, p.p999, p.max] {
                let _ = write!(out, " {v:>9.1}");
            }
        }
        None => out.push_str(&format!(" {:>9} {:>9} {:>9} {:>9}", "-", "-", "-", "-")),
    }
}

/// The view, as text. `silent_s`: seconds since the last telemetry arrived; `origin`:
/// where it comes from (named when it falls silent).
#[must_use]
pub fn render(prefix: &str, state: &MonitorState, silent_s: Option<f64>, origin: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "rac monitor  prefix {prefix}  (Ctrl-C to quit)");
    let Some(t) = state.latest.as_ref() else {
        let _ = writeln!(out, "\nwaiting for a controller (telemetry) ...");
        return out;
    };
    let uptime = t.timestamp_ns.saturating_sub(t.controller_start_ns) as f64 * 1e-9;
    let _ = writeln!(
        out,
        "controller {:#x}  up {uptime:.1} s  plant {:#x}  telemetry #{}",
        t.controller_instance, t.plant_instance, t.sequence
    );
    if let Some(s) = silent_s.filter(|&s| s > 1.0) {
        let _ = writeln!(
            out,
            "!! no telemetry for {s:.1} s from {origin}: stopped or stalled; the figures below are from before"
        );
    }
    let rate = |r: Option<f64>| r.map_or_else(|| "-".to_owned(), |r| format!("{r:.1}"));
    let _ = writeln!(
        out,
        "\nloop     {} Hz last 1 s, {} Hz since attach (nominal {:.1} Hz)",
        rate(state.rate.recent_rate()),
        rate(state.rate.window_rate(t)),
        t.control_rate_hz
    );
    let _ = writeln!(
        out,
        "ticks    {}   overruns {}   host stalls {}   states late {} reused {} skipped {}   faults {} (code {} {}){}",
        t.ticks,
        t.overruns,
        t.host_stalls,
        t.late_states,
        t.reused_states,
        t.skipped_states,
        t.fault_count,
        t.fault_code,
        fault_name(t.fault_code),
        if t.is_faulted() {
            "  LATCHED: safe stop"
        } else {
            ""
        }
    );
    let _ = writeln!(
        out,
        "timing   {}   law {}",
        timing_mode_name(t.timing_mode),
        law_name(t.law)
    );
    let _ = writeln!(
        out,
        "error    position {:.3e} m   orientation {:.3e} rad",
        t.position_error_m, t.orientation_error_rad
    );
    let _ = writeln!(out, "contact  {}", contact_text(t));
    let _ = writeln!(out, "goal     {}", state.goal.active_text());
    let _ = writeln!(out, "last     {}", state.goal.last_text());

    let _ = writeln!(
        out,
        "\n{:<18} {:^39} | {:^39}",
        "µs", "last 1 s (histograms)", "since controller start"
    );
    let _ = write!(out, "{:<18}", "");
    for _ in 0..2 {
        let _ = write!(
            out,
            " {:>9} {:>9} {:>9} {:>9}",
            "p50", "p99", "p99.9", "max"
        );
    }
    out.push('\n');
    for metric in Metric::ALL {
        let _ = write!(out, "{:<18}", label(metric));
        let recent = state.histograms.recent(metric);
        cells(
            &mut out,
            recent
                .as_ref()
                .filter(|h: &&Histogram<u64>| !h.is_empty())
                .map(Percentiles::of_histogram),
        );
        out.push_str(" |");
        let stats = stats_of(t, metric);
        cells(
            &mut out,
            (stats.count > 0).then(|| Percentiles::of_stats(stats)),
        );
        out.push('\n');
    }
    let h = &state.histograms;
    if h.received == 0 {
        let _ = writeln!(out, "\nno histogram snapshots yet");
    } else {
        let _ = writeln!(
            out,
            "\nsnapshots {} received, {} lost, {} invalid; {} samples truncated by the controller",
            h.received, h.lost, h.invalid, h.truncated
        );
    }
    if state.rate.restarts > 0 {
        let _ = writeln!(out, "controller restarted {} times", state.rate.restarts);
    }
    out
}

/// The p99 of `metric` [µs]: of the last second's histograms, else since the controller's
/// start (`-` without samples).
fn p99(state: &MonitorState, t: &Telemetry, metric: Metric) -> String {
    let recent = state
        .histograms
        .recent(metric)
        .filter(|h| !h.is_empty())
        .map(|h| Percentiles::of_histogram(&h));
    let stats = stats_of(t, metric);
    recent
        .or_else(|| (stats.count > 0).then(|| Percentiles::of_stats(stats)))
        .map_or_else(|| "-".to_owned(), |p| format!("{:.1}", p.p99))
}

/// The view as one line (no cursor-control codes), for an output that is not a terminal:
/// uptime, ticks, rate, overruns, faults, p99 of wake-up lateness and compute [µs], the
/// tracking errors, contact, the active goal.
#[must_use]
pub fn line(prefix: &str, state: &MonitorState, silent_s: Option<f64>) -> String {
    let Some(t) = state.latest.as_ref() else {
        return format!("rac monitor: waiting for a controller (telemetry) on prefix {prefix}");
    };
    let uptime = t.timestamp_ns.saturating_sub(t.controller_start_ns) as f64 * 1e-9;
    let rate = state
        .rate
        .recent_rate()
        .map_or_else(|| "-".to_owned(), |r| format!("{r:.1}"));
    let mut out = format!(
        "up {uptime:.1} s  ticks {}  rate {rate} Hz  overruns {}  faults {} ({})  \
         wake p99 {} µs  compute p99 {} µs  error {:.3e} m {:.3e} rad  contact {}  goal {}",
        t.ticks,
        t.overruns,
        t.fault_count,
        fault_name(t.fault_code),
        p99(state, t, Metric::WakeLateness),
        p99(state, t, Metric::ComputeTime),
        t.position_error_m,
        t.orientation_error_rad,
        contact_short(t),
        state.goal.short_text()
    );
    if t.is_faulted() {
        out.push_str("  LATCHED: safe stop");
    }
    if let Some(s) = silent_s.filter(|&s| s > 1.0) {
        let _ = write!(out, "  !! no telemetry for {s:.1} s");
    }
    out
}

/// [`contact_text`] for [`line()`]: "none", or "41 ticks 12.5 N (max 87.5 N)".
fn contact_short(t: &Telemetry) -> String {
    if t.contact_ticks == 0 {
        "none".to_owned()
    } else {
        format!(
            "{} ticks {:.1} N (max {:.1} N)",
            t.contact_ticks, t.contact_force_n, t.max_contact_force_n
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(fault_name(0), "none");
        assert_eq!(fault_name(5), "StaleState");
        assert_eq!(fault_name(7), "PlantFault");
        assert_eq!(fault_name(6), "unknown");
        assert_eq!(fault_name(8), "ForeignSession");
        assert_eq!(fault_name(12), "ClaimLost");
        assert_eq!(fault_name(13), "ContactForce");
        assert_eq!(fault_name(14), "ContactSaturated");
        assert_eq!(fault_name(15), "ContactSpeed");
        assert_eq!(fault_name(16), "unknown");
        assert_eq!(timing_mode_name(3), "lockstep");
        assert_eq!(timing_mode_name(0), "unknown");
        assert_eq!(law_name(2), "decoupled");
    }

    #[test]
    fn view_shows_the_telemetry() {
        let mut state = MonitorState::default();
        assert!(render("rac", &state, None, "-").contains("waiting"));
        let mut t = Telemetry::zeroed();
        t.ticks = 1234;
        t.host_stalls = 7;
        t.fault_count = 1;
        t.fault_code = 12;
        t.faulted = 1;
        t.timing_mode = 1;
        t.law = 1;
        t.compute_time.count = 3;
        t.compute_time.p99_ns = 12_300;
        state.on_telemetry(&t);
        let shown = render("rac", &state, None, "-");
        assert!(shown.contains("\ncontact  none\n"), "{shown}");
        assert!(line("rac", &state, None).contains("contact none  goal"));
        t.contact_ticks = 41;
        t.contact_force_n = 12.3;
        t.max_contact_force_n = 87.5;
        state.on_telemetry(&t);
        let view = render("rac", &state, Some(2.0), "tcp/10.0.0.1:7447");
        let one = line("rac", &state, Some(2.0));
        for part in [
            "ticks 1234",
            "contact 41 ticks 12.3 N (max 87.5 N)",
            "faults 1 (ClaimLost)",
            "compute p99 12.3 µs",
            "goal none",
            "LATCHED",
            "no telemetry for 2.0 s",
        ] {
            assert!(one.contains(part), "{part:?} missing in {one}");
        }
        assert!(!one.contains('\n') && !one.contains('\x1b'), "{one:?}");
        for part in [
            "contact  41 ticks in contact   force 12.3 N now, 87.5 N max",
            "goal     none",
            "last     none",
            "ticks    1234",
            "host stalls 7",
            "code 12 ClaimLost",
            "LATCHED",
            "controller-clocked",
            "law coupled",
            "no telemetry for 2.0 s from tcp/10.0.0.1:7447",
            "12.3",
        ] {
            assert!(view.contains(part), "{part:?} missing in\n{view}");
        }
    }
}
