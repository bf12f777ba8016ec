//! `rac-bench`: what the two-process system costs on this machine. Every benchmark starts
//! the real binaries (`rac-controller`, `rac-plant`, siblings of the running executable) on a
//! service prefix of its own (`rac/bench/<pid>/<n>`), measures, prints percentiles, and
//! asserts nothing: benchmarks measure, tests assert behaviour.
//!
//! - [`roundtrip`]: state → torque → next state in lockstep ping-pong. This process plays the
//!   plant (description handshake, Baxter's q0 held still) against a real
//!   `rac-controller --timing lockstep`, so each round trip holds two wake-ups and one full
//!   control tick.
//! - [`wakeup`]: wake-up lateness of the daemon's controller-clocked loop (with `rac-plant` in
//!   real time), taken from the daemon's own interval histograms, next to a bare
//!   absolute-deadline loop with the same real-time settings, one after the other.
//! - [`freshness`]: whether each tick steps on the newest state: the controller's counts of
//!   late, reused and skipped states and its state → torque latency, controller-clocked
//!   and plant-clocked, with `rac-plant` in real time.
//! - [`throughput`]: simulated seconds per wall-clock second of a lockstep run, with the CPU
//!   time of both processes per tick and the in-process (no IPC) speed beside it.
//! - [`goals()`]: 20 seeded random reachable goals from an idle hold through the goal
//!   client: reached or not, the reference's peaks against the limits, the step at a
//!   preemption, the latency from a goal sent to the first tick using it.
//! - [`model_timing`]: ns per call of the robot model (FK, J, J̇·q̇, H, C·q̇ + G, RNEA, ABA,
//!   one tick's terms) in this process; `tools/reference/pinocchio/run.sh` sets pinocchio's
//!   C++ beside it.
//!
//! Children are started from the main thread (never from a pinned SCHED_FIFO thread, whose
//! policy and affinity a child would inherit), their stderr goes to log files under `--out`,
//! and they are stopped (SIGTERM, then SIGKILL) when a benchmark ends, fails or is
//! interrupted.

use controller::step::Controller;
use hdrhistogram::Histogram;
use plant::safe::{DEFAULT_DAMPING_RATIO, DEFAULT_STIFFNESS};
use plant::sim::SimulatedArm;
use plant::sim::driver::SimDriver;
use protocol::controller_to_monitor::{Metric, Telemetry};
use protocol::controller_to_plant::{Mode, TorqueCommand};
use protocol::ipc::{MonitorPorts, Namespace, OpenError, PlantPorts, PortError};
use protocol::plant_to_controller::{JointState, StatusFlags};
use protocol::service::ServiceNames;
use rt::child::{ChildError, Exit, Proc, sibling};
use rt::{RtOptions, monotonic_ns, sleep_until_ns};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

use crate::cmd::monitor::stats::{HistogramConfig, record_sparse};
use scenario::Scenario;

/// Why a benchmark could not give its numbers.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Set-up: files, scenario, binaries, arguments.
    #[error("{0}")]
    Setup(String),
    /// A child could not be started.
    #[error(transparent)]
    Start(#[from] ChildError),
    /// iceoryx2 set-up failed in this process.
    #[error("iceoryx2: {0}")]
    Open(#[from] OpenError),
    /// iceoryx2 failed in this process.
    #[error("iceoryx2: {0}")]
    Port(#[from] PortError),
    /// A child process failed or stopped early.
    #[error("{0}")]
    Child(String),
    /// SIGINT or SIGTERM.
    #[error("interrupted")]
    Interrupted,
}

// ---------------------------------------------------------------------------------------
// The machine, statistics, processes
// ---------------------------------------------------------------------------------------

/// What the numbers were measured on.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// CPUs this process may use.
    pub cpus: usize,
    /// `/proc/version`.
    pub kernel: String,
    /// `model name` of `/proc/cpuinfo`.
    pub cpu_model: Option<String>,
    /// `/proc/sys/kernel/sched_rt_runtime_us` (950000 = RT throttling at 95 %).
    pub sched_rt_runtime_us: Option<i64>,
    /// `/sys/kernel/debug/sched/preempt`, if readable (the mode in parentheses).
    pub preempt: Option<String>,
    /// `/proc/loadavg` when the benchmark started (the machine is shared).
    pub load_average: Option<String>,
}

impl Machine {
    /// Reads it from `/proc` and `/sys`.
    #[must_use]
    pub fn probe() -> Self {
        let read = |p: &str| std::fs::read_to_string(p).ok();
        Self {
            cpus: std::thread::available_parallelism().map_or(1, usize::from),
            kernel: read("/proc/version").map_or_else(
                || "unknown".into(),
                |s| s.lines().next().unwrap_or("").trim().to_owned(),
            ),
            cpu_model: read("/proc/cpuinfo").and_then(|s| {
                let field = |name: &str| {
                    s.lines()
                        .find(|l| l.split(':').next().map(str::trim) == Some(name))
                        .and_then(|l| l.split_once(':'))
                        .map(|(_, v)| v.trim().to_owned())
                };
                let name = field("model name")?;
                Some(match (field("cpu family"), field("model")) {
                    (Some(f), Some(m)) => format!("{name} (family {f} model {m})"),
                    _ => name,
                })
            }),
            sched_rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us")
                .and_then(|s| s.trim().parse().ok()),
            preempt: read("/sys/kernel/debug/sched/preempt").map(|s| s.trim().to_owned()),
            load_average: read("/proc/loadavg").map(|s| s.trim().to_owned()),
        }
    }

    /// The highest-numbered CPU (the default for measured threads; core 0 takes most
    /// interrupts) and another one for helpers, if there is one.
    #[must_use]
    pub fn cores(&self) -> (usize, Option<usize>) {
        let last = self.cpus.saturating_sub(1);
        (last, (last > 0).then_some(0))
    }

    fn header(&self) -> String {
        let mut s = format!(
            "machine: {} CPUs, {}\n         {}",
            self.cpus,
            self.cpu_model.as_deref().unwrap_or("unknown CPU"),
            self.kernel
        );
        if let Some(rt) = self.sched_rt_runtime_us {
            let _ = write!(s, "\n         sched_rt_runtime_us = {rt}");
        }
        if let Some(p) = &self.preempt {
            let _ = write!(s, ", preempt: {p}");
        }
        if let Some(l) = &self.load_average {
            let _ = write!(
                s,
                "\n         /proc/loadavg at start: {l} (shared machine: other load perturbs)"
            );
        }
        s
    }
}

/// Percentiles of one histogram of ns, in µs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Values recorded.
    pub count: u64,
    /// Median [µs].
    pub p50_us: f64,
    /// 99th percentile [µs].
    pub p99_us: f64,
    /// 99.9th percentile [µs].
    pub p999_us: f64,
    /// Largest value [µs].
    pub max_us: f64,
    /// Mean [µs].
    pub mean_us: f64,
}

impl Stats {
    /// Of `h` (ns); all 0 when it is empty.
    #[must_use]
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let plant::stats::Percentiles {
            count,
            p50_us,
            p99_us,
            p999_us,
            max_us,
        } = plant::stats::Percentiles::of(h);
        Self {
            count,
            p50_us,
            p99_us,
            p999_us,
            max_us,
            mean_us: h.mean() / 1e3,
        }
    }
}

/// A histogram of ns from 1 ns to 60 s, 3 significant figures.
fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

static RUNS: AtomicU32 = AtomicU32::new(0);

/// A service prefix no other run on the machine uses: `rac/bench/<pid>/<n>`.
#[must_use]
pub fn unique_prefix() -> String {
    format!(
        "rac/bench/{}/{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    )
}

fn check(stop: &AtomicBool) -> Result<(), BenchError> {
    if stop.load(Ordering::Relaxed) {
        Err(BenchError::Interrupted)
    } else {
        Ok(())
    }
}

/// Parses `A,B` (two CPU numbers).
///
/// # Errors
/// A message if it is not that.
pub fn parse_cores(s: &str) -> Result<(usize, usize), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [a, b] => match (a.parse(), b.parse()) {
            (Ok(a), Ok(b)) => Ok((a, b)),
            _ => Err(format!("expected two CPU numbers like 0,1, got '{s}'")),
        },
        _ => Err(format!("expected two CPU numbers like 0,1, got '{s}'")),
    }
}

/// Parses one rate [Hz]: a finite number > 0.
///
/// # Errors
/// A message if it is not one.
pub fn parse_rate(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("expected a rate in Hz like 1000, got '{s}'")),
    }
}

/// Where the two measured threads run: the first is this process's thread (roundtrip) or
/// the plant (throughput), the second the controller's control thread.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Placement {
    /// CPU of the plant side.
    pub plant_side_core: usize,
    /// CPU of the controller's control thread.
    pub controller_core: usize,
    /// Busy wait of both sides for the other's answer before blocking [µs] (lockstep
    /// throughput only; 0: none).
    pub spin_us: u32,
}

impl Placement {
    fn label(&self) -> String {
        let kind = if self.plant_side_core == self.controller_core {
            "same core"
        } else {
            "cross-core"
        };
        let spin = match self.spin_us {
            0 => String::new(),
            us => format!(" spin {us} µs"),
        };
        format!(
            "{kind} ({}, {}){spin}",
            self.plant_side_core, self.controller_core
        )
    }

    /// `--cores` if given, else same core (and, without `--same-core`, cross-core too).
    fn choose(machine: &Machine, same_core: bool, cores: Option<(usize, usize)>) -> Vec<Self> {
        if let Some((a, b)) = cores {
            return vec![Self {
                plant_side_core: a,
                controller_core: b,
                spin_us: 0,
            }];
        }
        let (last, other) = machine.cores();
        let mut v = vec![Self {
            plant_side_core: last,
            controller_core: last,
            spin_us: 0,
        }];
        if let (false, Some(o)) = (same_core, other) {
            v.push(Self {
                plant_side_core: o,
                controller_core: last,
                spin_us: 0,
            });
        }
        v
    }
}

/// Real-time settings of the measured threads, as given on the command line.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RtSettings {
    /// SCHED_FIFO priority; `None` = SCHED_OTHER.
    pub fifo: Option<u8>,
    /// mlockall in every measured process.
    pub lock_memory: bool,
    /// `/dev/cpu_dma_latency` held at 0.
    pub cpu_latency_zero: bool,
}

impl RtSettings {
    fn options(&self, core: Option<usize>) -> RtOptions {
        RtOptions {
            core,
            priority: self.fifo,
            lock_memory: self.lock_memory,
            cpu_latency_zero: self.cpu_latency_zero,
        }
    }

    /// Daemon/plant flags for these settings on `core`, priority `fifo - lower`.
    fn flags(&self, core: usize, lower: u8, with_latency: bool) -> Vec<String> {
        let mut a = vec!["--core".into(), core.to_string()];
        a.extend(self.unpinned_flags(lower, with_latency));
        a
    }

    /// [`flags`](Self::flags) without pinning (the scheduler places the thread).
    fn unpinned_flags(&self, lower: u8, with_latency: bool) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(p) = self.fifo {
            a.extend([
                "--priority".into(),
                p.saturating_sub(lower).max(1).to_string(),
            ]);
        }
        if self.lock_memory {
            a.push("--lock-memory".into());
        }
        if self.cpu_latency_zero && with_latency {
            a.push("--cpu-latency-zero".into());
        }
        a
    }

    fn describe(&self) -> String {
        format!(
            "{}, {}{}",
            self.fifo
                .map_or_else(|| "SCHED_OTHER".to_owned(), |p| format!("SCHED_FIFO {p}")),
            if self.lock_memory {
                "mlockall"
            } else {
                "no mlockall"
            },
            if self.cpu_latency_zero {
                ", /dev/cpu_dma_latency = 0"
            } else {
                ""
            }
        )
    }
}

/// Pins the calling helper thread (collectors) to `core`, if any; errors are ignored.
fn pin_helper(core: Option<usize>) -> Option<rt::RtGuard> {
    core.map(|c| {
        rt::thread::apply(&RtOptions {
            core: Some(c),
            priority: None,
            lock_memory: false,
            cpu_latency_zero: false,
        })
        .0
    })
}

fn load_scenario(path: &Path) -> Result<(PathBuf, Scenario), BenchError> {
    let abs = std::fs::canonicalize(path)
        .map_err(|e| BenchError::Setup(format!("{}: {e}", path.display())))?;
    let s = Scenario::load(&abs).map_err(|e| BenchError::Setup(e.to_string()))?;
    Ok((abs, s))
}

/// A copy of the scenario file `src` with `[control] rate_hz = rate` (and the URDF path made
/// absolute) under `out`, or `src` itself if it already has that rate.
fn scenario_at_rate(
    src: &Path,
    s: &Scenario,
    rate: f64,
    out: &Path,
) -> Result<PathBuf, BenchError> {
    if (s.control.rate_hz - rate).abs() < 1e-9 {
        return Ok(src.to_owned());
    }
    let bad = |e: String| BenchError::Setup(format!("{}: {e}", src.display()));
    let text = std::fs::read_to_string(src).map_err(|e| bad(e.to_string()))?;
    let mut doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| bad(e.to_string()))?;
    let dir = src.parent().unwrap_or(Path::new("."));
    let urdf = dir.join(&s.robot.urdf);
    let set = |doc: &mut toml::Table, table: &str, key: &str, v: toml::Value| {
        doc.get_mut(table)
            .and_then(toml::Value::as_table_mut)
            .map(|t| t.insert(key.into(), v))
            .ok_or_else(|| bad(format!("no [{table}] table")))
    };
    set(
        &mut doc,
        "robot",
        "urdf",
        toml::Value::String(urdf.display().to_string()),
    )?;
    set(&mut doc, "control", "rate_hz", toml::Value::Float(rate))?;
    let stem = src
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario");
    let path = out.join(format!("{stem}-{rate}hz.toml"));
    let body = toml::to_string(&doc).map_err(|e| bad(e.to_string()))?;
    let header = format!(
        "# Written by rac-bench: {} with [control] rate_hz = {rate}.\n",
        src.display()
    );
    std::fs::write(&path, header + &body)
        .map_err(|e| BenchError::Setup(format!("{}: {e}", path.display())))?;
    Scenario::load(&path).map_err(|e| BenchError::Setup(e.to_string()))?;
    Ok(path)
}

/// `--max-state-age-periods` / `--command-timeout-periods` for a stall tolerance.
fn tolerance_periods(tolerance_ms: f64, period_s: f64) -> Option<u32> {
    (tolerance_ms > 0.0).then(|| (tolerance_ms * 1e-3 / period_s).ceil().max(3.0) as u32)
}

/// The daemon's `--summary-json` line (the fields used here).
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct DaemonSummary {
    /// Control ticks.
    pub ticks: u64,
    /// Missed deadlines (controller-clocked) or ticks longer than a period.
    pub overruns: u64,
    /// Controller-clocked ticks that stepped at their deadline, their state not in.
    pub late_states: u64,
    /// Ticks on the same state as the tick before.
    pub reused_states: u64,
    /// States no tick stepped on.
    pub skipped_states: u64,
    /// Ticks the controller itself began or ran a control period late (the host stalled
    /// it).
    pub host_stalls: u64,
    /// Faults.
    pub faults: u64,
    /// Why it stopped.
    pub stop: String,
    /// Seconds since its loop started.
    pub uptime_s: f64,
    /// Wake-up lateness [µs].
    pub wake_latency_us: Percentiles,
    /// Compute time (wake → command stamped) [µs].
    pub compute_us: Percentiles,
    /// State stamped → command stamped [µs].
    pub state_to_torque_us: Percentiles,
    /// State stamped → tick woke [µs].
    pub state_age_us: Percentiles,
}

/// Percentiles as the daemon prints them [µs].
#[derive(Clone, Copy, Debug, Deserialize, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
}

fn daemon_summary(stdout: &str) -> Option<DaemonSummary> {
    stdout.lines().find_map(|l| serde_json::from_str(l).ok())
}

fn out_dir(out: &Path) -> Result<PathBuf, BenchError> {
    std::fs::create_dir_all(out)
        .map_err(|e| BenchError::Setup(format!("{}: {e}", out.display())))?;
    Ok(out.to_owned())
}

/// Width of the label column of the percentile tables.
const LABEL: usize = 34;

fn row(label: &str, s: &Stats, extra: &str) -> String {
    format!(
        "{label:<LABEL$}{:>9.1}{:>9.1}{:>10.1}{:>10.1}{:>9}{extra}\n",
        s.p50_us, s.p99_us, s.p999_us, s.max_us, s.count
    )
}

fn table_header(title: &str, count: &str, extra: &str) -> String {
    format!(
        "{title:<LABEL$}{:>9}{:>9}{:>10}{:>10}{count:>9}{extra}\n",
        "p50", "p99", "p99.9", "max"
    )
}

// ---------------------------------------------------------------------------------------
// iceoryx2 ports: the project's own role ports
// ---------------------------------------------------------------------------------------

/// The default namespace, as the children started without `--ipc-root` use it.
fn namespace() -> Result<Namespace, BenchError> {
    Namespace::open(None).map_err(|e| BenchError::Setup(e.to_string()))
}

/// The command answering state `sequence`, with the id of the publisher that sent it,
/// waiting until `deadline_ns` at most.
#[inline]
fn answer_of(
    ports: &PlantPorts,
    sequence: u64,
    deadline_ns: u64,
) -> Result<Option<(TorqueCommand, u128)>, BenchError> {
    loop {
        let mut answer = None;
        ports.receive_commands(|c, publisher| {
            if c.state_sequence == sequence {
                answer = Some((*c, publisher));
            }
        })?;
        if answer.is_some() {
            return Ok(answer);
        }
        let now = monotonic_ns();
        if now >= deadline_ns {
            return Ok(None);
        }
        ports.wait_command_event(
            Duration::from_nanos((deadline_ns - now).min(50_000_000)),
            Duration::ZERO,
        )?;
    }
}

/// A monitor's ports on `prefix`, retrying until the controller created its services,
/// `abort` or `timeout`.
fn monitor_ports(
    prefix: &str,
    abort: &AtomicBool,
    timeout: Duration,
) -> Result<MonitorPorts, BenchError> {
    let names = ServiceNames::new(prefix).map_err(|e| BenchError::Setup(e.to_string()))?;
    let mut ports = MonitorPorts::new(&names, &namespace()?)?;
    let end = Instant::now() + timeout;
    loop {
        if let Ok(true) = ports.open_missing() {
            return Ok(ports);
        }
        if abort.load(Ordering::Relaxed) || Instant::now() >= end {
            return Err(BenchError::Child(format!(
                "the controller's telemetry services on {prefix} did not appear"
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

// ---------------------------------------------------------------------------------------
// roundtrip
// ---------------------------------------------------------------------------------------

mod bare;
pub mod cli;
mod freshness;
mod goals;
// Not `mod model`: that would shadow the `model` crate in this module and its children.
#[path = "model.rs"]
mod model_timing;
mod roundtrip;
mod stream;
mod throughput;
mod wakeup;
pub use bare::{BareRun, BareWait};
pub use freshness::*;
pub use goals::*;
pub use model_timing::*;
pub use roundtrip::*;
pub use stream::*;
pub use throughput::*;
pub use wakeup::*;

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::Scenario;

    #[test]
    fn core_pairs_and_rates_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_cores("0, 1"), Ok((0, 1)));
        assert!(parse_cores("1").is_err() && parse_cores("a,1").is_err());
        assert_eq!(parse_rate("1000"), Ok(1000.0));
        assert!(parse_rate("0").is_err() && parse_rate("nan").is_err());
    }

    #[test]
    fn a_stall_tolerance_becomes_whole_periods_and_zero_keeps_the_defaults() {
        assert_eq!(tolerance_periods(250.0, 0.005), Some(50));
        assert_eq!(tolerance_periods(250.0, 0.001), Some(250));
        assert_eq!(tolerance_periods(1.0, 0.005), Some(3));
        assert_eq!(tolerance_periods(0.0, 0.005), None);
    }

    #[test]
    fn the_scenario_copy_has_the_new_rate_and_loads_from_elsewhere() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/scenarios/paper.toml");
        let (src, s) = load_scenario(&src).expect("paper scenario");
        let out = std::env::temp_dir().join(format!("rac-bench-test-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let copy = scenario_at_rate(&src, &s, 1000.0, &out).expect("copy");
        let loaded = Scenario::load(&copy).expect("the copy loads");
        assert_eq!(loaded.control.rate_hz, 1000.0);
        assert_eq!(loaded.chain.joint_names, s.chain.joint_names);
        assert_eq!(scenario_at_rate(&src, &s, 200.0, &out).unwrap(), src);
        let _ = std::fs::remove_dir_all(&out);
    }
}
