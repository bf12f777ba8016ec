//! `rac monitor` end to end: the real binary against a fake controller.
//!
//! The controller daemon is written elsewhere; here a FAKE controller stands in for it: a
//! thread publishing `Telemetry` and `HistogramSnapshot` over real iceoryx2 services at 10 Hz,
//! with known counters, errors and histograms (the same 20 values per metric in every
//! interval, what a 200 Hz loop records in 100 ms). So the monitor's decoding and statistics
//! are checked against known inputs. Every test uses its own prefix
//! `rac/test/<pid>/<name>`, so tests run side by side.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::io::Read;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use base64::Engine as _;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use protocol::controller_to_monitor::{
    ControlLaw, HistogramSnapshot, LatencyStats, METRIC_COUNT, Metric, Telemetry, TimingMode,
};
use protocol::ipc::{ControllerPorts, Namespace};
use protocol::service::ServiceNames;
use rt::{ExitStatus as Status, monotonic_ns};
use serde_json::Value;

/// The histogram configuration the fake records with (the one recommended to the daemon).
const LOWEST_NS: u64 = 1;
const HIGHEST_NS: u64 = 10_000_000_000;
const SIGFIG: u8 = 2;

const PERIOD: Duration = Duration::from_millis(100);
const TICKS_PER_INTERVAL: u64 = 20;
const POSITION_ERROR_M: f64 = 1.25e-4;
const ORIENTATION_ERROR_RAD: f64 = 2.5e-3;
/// The fake's contact: ticks in contact grow by this each interval; the force now and the
/// largest [N].
const CONTACT_TICKS_PER_INTERVAL: u64 = 3;
const CONTACT_FORCE_N: f64 = 12.5;
const MAX_CONTACT_FORCE_N: f64 = 31.7;
/// The fake's cumulative wake-up lateness, reported in telemetry (ns).
const WAKE_STATS: LatencyStats = LatencyStats {
    count: 0,
    p50_ns: 41_000,
    p99_ns: 150_000,
    p999_ns: 1_250_000,
    max_ns: 1_300_000,
};

use test_support::prefix;

/// The 20 values (ns) of `metric` the fake records in every interval: a spread around a
/// typical figure plus one outlier.
fn interval_values(metric: Metric) -> Vec<u64> {
    let base: u64 = match metric {
        Metric::WakeLateness => 31_000,
        Metric::ComputeTime => 8_000,
        Metric::StateAge => 95_000,
        Metric::StateToTorque => 120_000,
    };
    let mut values: Vec<u64> = (0..19).map(|i| base + base * i * i / 40).collect();
    values.push(base * 40 + 123);
    assert_eq!(values.len() as u64, TICKS_PER_INTERVAL);
    values
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGFIG).unwrap()
}

/// What an HDR histogram of one interval's values says, µs (as the monitor prints it).
fn expected_us(metric: Metric) -> [f64; 4] {
    let mut h = histogram();
    for v in interval_values(metric) {
        h.record(v).unwrap();
    }
    percentiles_us(&h)
}

fn percentiles_us(h: &Histogram<u64>) -> [f64; 4] {
    [
        h.value_at_quantile(0.5),
        h.value_at_quantile(0.99),
        h.value_at_quantile(0.999),
        h.max(),
    ]
    .map(|ns| ns as f64 / 1000.0)
}

/// What the fake did.
#[derive(Debug, Default)]
struct FakeReport {
    telemetry_sent: u64,
    snapshots_sent: u64,
    failures: Vec<String>,
    last_ticks: u64,
}

/// The stand-in controller: publishes on `prefix` until dropped or [`Fake::stop`]ped.
struct Fake {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<FakeReport>>,
}

impl Fake {
    /// Starts publishing and returns once the first samples are out.
    fn start(prefix: &str, with_histograms: bool) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel();
        let names = ServiceNames::new(prefix).unwrap();
        let thread = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || publish(names, with_histograms, &stop, ready_tx))
        };
        ready_rx
            .recv_timeout(Duration::from_secs(10))
            .expect("fake controller started");
        Self {
            stop,
            thread: Some(thread),
        }
    }

    fn stop(mut self) -> FakeReport {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Fake {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn publish(
    names: ServiceNames,
    with_histograms: bool,
    stop: &AtomicBool,
    ready: mpsc::Sender<()>,
) -> FakeReport {
    let ports = ControllerPorts::open(&names, &Namespace::open(None).unwrap()).unwrap();
    // The sparse form of one interval, filled as the daemon will: `iter_recorded()`.
    let mut sparse: [Vec<(u64, u64)>; METRIC_COUNT] = Default::default();
    for metric in Metric::ALL {
        let mut h = histogram();
        for v in interval_values(metric) {
            h.record(v).unwrap();
        }
        sparse[metric.index()] = h
            .iter_recorded()
            .map(|v| (v.value_iterated_to(), v.count_since_last_iteration()))
            .collect();
    }

    let instance = monotonic_ns() ^ u64::from(std::process::id());
    let start_ns = monotonic_ns();
    let mut interval_start = start_ns;
    let mut report = FakeReport::default();
    let mut next = Instant::now();
    let mut ready = Some(ready);
    for sequence in 1.. {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let now_ns = monotonic_ns();
        let ticks = TICKS_PER_INTERVAL * sequence;
        let mut t = Telemetry::zeroed();
        t.sequence = sequence;
        t.timestamp_ns = now_ns;
        t.controller_instance = instance;
        t.controller_start_ns = start_ns;
        t.plant_instance = 0xfeed;
        t.ticks = ticks;
        t.overruns = sequence / 10;
        (t.late_states, t.reused_states, t.skipped_states) =
            (sequence / 5, sequence / 6, sequence / 7);
        t.host_stalls = sequence / 8;
        t.fault_count = 1;
        t.fault_code = 5;
        t.control_rate_hz = 200.0;
        t.position_error_m = POSITION_ERROR_M;
        t.orientation_error_rad = ORIENTATION_ERROR_RAD;
        t.contact_ticks = CONTACT_TICKS_PER_INTERVAL * sequence;
        t.contact_force_n = CONTACT_FORCE_N;
        t.max_contact_force_n = MAX_CONTACT_FORCE_N;
        t.wake_lateness = LatencyStats {
            count: ticks,
            ..WAKE_STATS
        };
        t.timing_mode = TimingMode::ControllerClocked.into();
        t.law = ControlLaw::Decoupled.into();
        match ports.send_telemetry(&t) {
            Ok(()) => report.telemetry_sent += 1,
            Err(e) => report.failures.push(format!("telemetry: {e}")),
        }
        report.last_ticks = ticks;
        if with_histograms {
            let mut h = Box::new(HistogramSnapshot::zeroed());
            h.sequence = sequence;
            h.controller_instance = instance;
            h.interval_start_ns = interval_start;
            h.interval_end_ns = now_ns;
            h.lowest_discernible_ns = LOWEST_NS;
            h.highest_trackable_ns = HIGHEST_NS;
            h.significant_figures = u32::from(SIGFIG);
            for metric in Metric::ALL {
                for &(value, count) in &sparse[metric.index()] {
                    assert!(h.metric_mut(metric).push(value, count));
                }
            }
            match ports.send_histograms(&h) {
                Ok(()) => report.snapshots_sent += 1,
                Err(e) => report.failures.push(format!("snapshot: {e}")),
            }
        }
        interval_start = now_ns;
        if let Some(ready) = ready.take() {
            ready.send(()).unwrap();
        }
        next += PERIOD;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    report
}

/// Runs `rac monitor ARGS` to completion (killed after `limit`).
struct Run {
    status: ExitStatus,
    stdout: String,
    stderr: String,
    elapsed: Duration,
}

fn spawn_monitor(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_rac"))
        .arg("monitor")
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn finish(mut child: Child, started: Instant, limit: Duration) -> Run {
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > limit {
            child.kill().unwrap();
            panic!("rac monitor still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let elapsed = started.elapsed();
    let mut stdout = String::new();
    let mut stderr = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    Run {
        status,
        stdout,
        stderr,
        elapsed,
    }
}

fn run_monitor(args: &[&str]) -> Run {
    let started = Instant::now();
    finish(spawn_monitor(args), started, Duration::from_secs(30))
}

/// The one JSON object of `--json`, checked for exactly the documented shape.
fn summary(run: &Run) -> Value {
    assert!(
        run.status.success(),
        "status {:?}, stderr: {}",
        run.status,
        run.stderr
    );
    let lines: Vec<&str> = run.stdout.lines().collect();
    assert_eq!(lines.len(), 1, "one line of JSON: {:?}", run.stdout);
    let json: Value = serde_json::from_str(lines[0]).unwrap();
    let keys = |v: &Value| {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    let mut expected = [
        "ticks",
        "rate_hz",
        "overruns",
        "late_states",
        "reused_states",
        "skipped_states",
        "host_stalls",
        "faults",
        "wake_latency_us",
        "compute_us",
        "state_to_torque_us",
        "pos_err_m",
        "orient_err_rad",
        "contact_ticks",
        "max_contact_force_n",
        "counts",
        "snapshots",
    ];
    expected.sort_unstable();
    assert_eq!(keys(&json), expected);
    for latency in ["wake_latency_us", "compute_us", "state_to_torque_us"] {
        assert_eq!(
            keys(&json[latency]),
            ["max", "p50", "p99", "p999"],
            "{latency}"
        );
    }
    json
}

fn latency(json: &Value, name: &str) -> [f64; 4] {
    ["p50", "p99", "p999", "max"].map(|p| json[name][p].as_f64().unwrap())
}

/// The monitor's figures are those of an HDR histogram of the published values (every
/// interval holds the same values, so any number of intervals has the same percentiles),
/// and its interval log holds exactly the intervals it accumulated.
#[test]
fn json_summary_and_interval_log_match_the_published_histograms() {
    let prefix = prefix("summary");
    let fake = Fake::start(&prefix, true);
    let hlog = std::env::temp_dir().join(format!("rac-monitor-{}.hlog", std::process::id()));
    let hlog_arg = hlog.to_str().unwrap();
    let run = run_monitor(&[
        "--prefix",
        &prefix,
        "--json",
        "--duration",
        "1.5",
        "--hlog",
        hlog_arg,
    ]);
    let report = fake.stop();
    assert!(report.failures.is_empty(), "{:?}", report.failures);
    let json = summary(&run);

    let ticks = json["ticks"].as_u64().unwrap();
    assert!(ticks > 0 && ticks.is_multiple_of(TICKS_PER_INTERVAL) && ticks <= report.last_ticks);
    let sequence = ticks / TICKS_PER_INTERVAL;
    assert_eq!(json["overruns"].as_u64(), Some(sequence / 10));
    assert_eq!(json["late_states"].as_u64(), Some(sequence / 5));
    assert_eq!(json["reused_states"].as_u64(), Some(sequence / 6));
    assert_eq!(json["skipped_states"].as_u64(), Some(sequence / 7));
    assert_eq!(json["host_stalls"].as_u64(), Some(sequence / 8));
    assert_eq!(json["faults"].as_u64(), Some(1));
    let rate = json["rate_hz"].as_f64().unwrap();
    assert!(
        (100.0..400.0).contains(&rate),
        "rate {rate} Hz, nominal 200"
    );
    assert_eq!(json["pos_err_m"].as_f64(), Some(POSITION_ERROR_M));
    assert_eq!(json["orient_err_rad"].as_f64(), Some(ORIENTATION_ERROR_RAD));
    assert_eq!(
        json["contact_ticks"].as_u64(),
        Some(CONTACT_TICKS_PER_INTERVAL * sequence)
    );
    assert_eq!(
        json["max_contact_force_n"].as_f64(),
        Some(MAX_CONTACT_FORCE_N)
    );
    for (name, metric) in [
        ("wake_latency_us", Metric::WakeLateness),
        ("compute_us", Metric::ComputeTime),
        ("state_to_torque_us", Metric::StateToTorque),
    ] {
        assert_eq!(latency(&json, name), expected_us(metric), "{name}");
    }

    // The interval log: parsed back by hdrhistogram's reader.
    let text = std::fs::read(&hlog).unwrap();
    let _ = std::fs::remove_file(&hlog);
    let mut per_tag: Vec<(String, Histogram<u64>)> = Vec::new();
    let mut base_time = false;
    for entry in IntervalLogIterator::new(&text) {
        match entry.expect("interval log parses") {
            LogEntry::BaseTime(_) => base_time = true,
            LogEntry::StartTime(_) => {}
            LogEntry::Interval(interval) => {
                let bytes = base64::engine::general_purpose::STANDARD
                    .decode(interval.encoded_histogram())
                    .unwrap();
                let h: Histogram<u64> = Deserializer::new().deserialize(&mut &bytes[..]).unwrap();
                assert!(interval.duration() > Duration::ZERO);
                assert_eq!(interval.max(), h.max() as f64, "max column in ns");
                per_tag.push((interval.tag().unwrap().as_str().to_owned(), h));
            }
        }
    }
    assert!(base_time, "BaseTime header");
    let tags = ["wake_latency", "compute", "state_age", "state_to_torque"];
    let intervals = per_tag.len() / tags.len();
    assert!(intervals >= 5, "{intervals} intervals in 1.5 s at 10 Hz");
    assert_eq!(per_tag.len(), intervals * tags.len());
    for (i, (tag, h)) in per_tag.iter().enumerate() {
        assert_eq!(
            tag,
            tags[i % tags.len()],
            "one interval per metric, in order"
        );
        assert_eq!(
            h.len(),
            TICKS_PER_INTERVAL,
            "{tag}: samples of one interval"
        );
    }
    // The log adds up to what the monitor reported.
    for (tag, name) in [
        ("wake_latency", "wake_latency_us"),
        ("compute", "compute_us"),
        ("state_to_torque", "state_to_torque_us"),
    ] {
        let mut total = histogram();
        for (_, h) in per_tag.iter().filter(|(t, _)| t == tag) {
            total.add(h).unwrap();
        }
        assert_eq!(percentiles_us(&total), latency(&json, name), "{tag}");
    }
    let mut state_age = histogram();
    for v in interval_values(Metric::StateAge) {
        state_age.record(v).unwrap();
    }
    let logged = &per_tag.iter().find(|(t, _)| t == "state_age").unwrap().1;
    assert_eq!(
        logged, &state_age,
        "an interval is exactly the controller's histogram"
    );
}

#[test]
fn without_snapshots_the_latencies_are_the_controllers_cumulative_ones() {
    let prefix = prefix("fallback");
    let fake = Fake::start(&prefix, false);
    let run = run_monitor(&["--prefix", &prefix, "--json", "--duration", "0.5"]);
    let report = fake.stop();
    assert!(report.failures.is_empty(), "{:?}", report.failures);
    let json = summary(&run);
    let us = |ns: u64| ns as f64 / 1000.0;
    assert_eq!(
        latency(&json, "wake_latency_us"),
        [
            us(WAKE_STATS.p50_ns),
            us(WAKE_STATS.p99_ns),
            us(WAKE_STATS.p999_ns),
            us(WAKE_STATS.max_ns)
        ]
    );
    assert!(run.stderr.contains("cumulative"), "{}", run.stderr);
}

#[test]
fn no_controller_exits_with_the_documented_status_within_the_wait() {
    let prefix = prefix("absent");
    let run = run_monitor(&["--prefix", &prefix, "--json", "--wait", "0.5"]);
    assert_eq!(run.status.code(), Some(i32::from(Status::PeerLost.code())));
    assert_eq!(Status::PeerLost.code(), 4, "the table of RUNTIME.md");
    assert!(run.stdout.is_empty(), "{}", run.stdout);
    assert!(run.stderr.contains("no controller"), "{}", run.stderr);
    assert!(run.elapsed >= Duration::from_millis(500));
    assert!(run.elapsed < Duration::from_secs(10), "{:?}", run.elapsed);
}

/// Attach and detach twice, once in order and once killed (SIGKILL), while the fake
/// publishes: every send succeeds and the fake keeps its rate.
#[test]
fn attaching_and_detaching_does_not_disturb_the_controller() {
    let prefix = prefix("detach");
    let fake = Fake::start(&prefix, true);
    let started = Instant::now();

    let run = run_monitor(&["--prefix", &prefix, "--json", "--duration", "0.5"]);
    summary(&run);

    let mut killed = spawn_monitor(&["--prefix", &prefix, "--json"]);
    std::thread::sleep(Duration::from_millis(800));
    killed.kill().unwrap();
    killed.wait().unwrap();
    // The dead monitor's buffers fill up; the controller must not care.
    std::thread::sleep(Duration::from_millis(2000));

    let report = fake.stop();
    let elapsed = started.elapsed();
    assert!(report.failures.is_empty(), "{:?}", report.failures);
    assert_eq!(report.telemetry_sent, report.snapshots_sent);
    let expected = elapsed.as_secs_f64() / PERIOD.as_secs_f64();
    assert!(
        report.telemetry_sent as f64 >= 0.8 * expected,
        "{} samples sent in {elapsed:?}",
        report.telemetry_sent
    );
}

/// SIGINT (Ctrl-C) ends the monitor cleanly with status 0 and the summary.
#[test]
fn sigint_exits_cleanly_with_the_summary() {
    let prefix = prefix("sigint");
    let fake = Fake::start(&prefix, true);
    let started = Instant::now();
    let child = spawn_monitor(&["--prefix", &prefix, "--json"]);
    std::thread::sleep(Duration::from_millis(1000));
    let pid = i32::try_from(child.id()).unwrap();
    // SAFETY: sends a signal to our own child process.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let run = finish(child, started, Duration::from_secs(10));
    fake.stop();
    let json = summary(&run);
    assert!(json["ticks"].as_u64().unwrap() > 0);
}

/// The live view (no `--json`) on an output that is not a terminal (here a pipe): one
/// plain line a refresh, no cursor-control codes, with the counters, the fault, the p99s
/// and the errors. (The terminal's frame is `render`'s unit test.)
#[test]
fn live_view_on_a_pipe_is_one_plain_line_a_refresh() {
    let prefix = prefix("live");
    let fake = Fake::start(&prefix, true);
    let run = run_monitor(&["--prefix", &prefix, "--duration", "1.2"]);
    fake.stop();
    assert!(run.status.success(), "{}", run.stderr);
    assert!(!run.stdout.contains('\x1b'), "{:?}", run.stdout);
    let lines: Vec<&str> = run.stdout.lines().collect();
    // One at attaching, then one every 0.5 s and one at the end: 3 to 5 in 1.2 s.
    assert!((3..=5).contains(&lines.len()), "{lines:#?}");
    for l in &lines[1..] {
        assert!(l.starts_with("up "), "{l}");
    }
    let last = lines.last().unwrap();
    for part in [
        "ticks ",
        "overruns ",
        "(StaleState)",
        "wake p99 ",
        "compute p99 ",
        "error 1.250e-4 m 2.500e-3 rad",
        "goal none",
    ] {
        assert!(last.contains(part), "{part:?} missing in\n{last}");
    }
    // Contact: the ticks (3 per interval, so a multiple of 3), the force now and the largest.
    let contact = last.split("contact ").nth(1).unwrap();
    let ticks: u64 = contact.split(' ').next().unwrap().parse().unwrap();
    assert!(
        ticks > 0 && ticks.is_multiple_of(CONTACT_TICKS_PER_INTERVAL),
        "{last}"
    );
    assert!(
        contact.starts_with(&format!("{ticks} ticks 12.5 N (max 31.7 N)  goal")),
        "{last}"
    );
}

/// `--frames` on a pipe: whole frames, each with the contact line (the ticks in contact,
/// the force now and the largest).
#[test]
fn frames_show_the_contact_line() {
    let prefix = prefix("frames");
    let fake = Fake::start(&prefix, false);
    let run = run_monitor(&["--prefix", &prefix, "--duration", "0.8", "--frames"]);
    fake.stop();
    assert!(run.status.success(), "{}", run.stderr);
    let last = &run.stdout[run.stdout.rfind("rac monitor  prefix").unwrap()..];
    let line = last.lines().find(|l| l.starts_with("contact")).unwrap();
    let ticks: u64 = line["contact  ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        ticks > 0 && ticks.is_multiple_of(CONTACT_TICKS_PER_INTERVAL),
        "{line}"
    );
    assert_eq!(
        line,
        format!("contact  {ticks} ticks in contact   force 12.5 N now, 31.7 N max")
    );
}
