//! `rac-bench`: what the two-process system costs on this machine. Every benchmark starts
//! the real binaries (`rac-controller`, `rac-plant`, siblings of the running executable) on a
//! service prefix of its own (`rac/bench/<pid>/<n>`), measures, prints percentiles, and
//! asserts nothing (STYLE.md: "Benchmarks measure; tests assert behaviour").
//!
//! - [`roundtrip`]: state → torque → next state in lockstep ping-pong. This process plays the
//!   plant (description handshake, Baxter's q0 held still) against a real
//!   `rac-controller --timing lockstep`, so each round trip holds two wake-ups and one full
//!   control tick.
//! - [`wakeup`]: wake-up lateness of the daemon's controller-clocked loop (with `rac-plant` in
//!   real time), taken from the daemon's own interval histograms, next to a bare
//!   absolute-deadline loop with the same real-time settings, one after the other.
//! - [`throughput`]: simulated seconds per wall-clock second of a lockstep run, with the CPU
//!   time of both processes per tick and the in-process (no IPC) speed beside it.
//!
//! Children are started from the main thread (never from a pinned SCHED_FIFO thread, whose
//! policy and affinity a child would inherit), their stderr goes to log files under `--out`,
//! and they are stopped (SIGTERM, then SIGKILL) when a benchmark ends, fails or is
//! interrupted.

use controller::rt::{self, RtOptions, monotonic_ns, sleep_until_ns};
use controller::scenario::{LoadedScenario, Scenario};
use controller::step::Controller;
use core::fmt::Debug;
use hdrhistogram::Histogram;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use plant::arm::SimulatedArm;
use plant::sim_driver::{DEFAULT_DAMPING_RATIO, DEFAULT_STIFFNESS, SimDriver};
use protocol::controller_to_monitor::{HistogramSnapshot, Metric, Telemetry};
use protocol::controller_to_plant::{Mode, TorqueCommand};
use protocol::plant_to_controller::{JointState, RobotDescription, StatusFlags};
use protocol::service::{ServiceNames, Topic, event_id};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

use crate::monitor::stats::{HistogramConfig, record_sparse};

/// Why a benchmark could not give its numbers.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Set-up: files, scenario, binaries, arguments.
    #[error("{0}")]
    Setup(String),
    /// iceoryx2 failed in this process.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// A child process failed or stopped early.
    #[error("{0}")]
    Child(String),
    /// SIGINT or SIGTERM.
    #[error("interrupted")]
    Interrupted,
}

fn ipc<E: Debug>(what: &str) -> impl FnOnce(E) -> BenchError + '_ {
    move |e| BenchError::Ipc(format!("{what}: {e:?}"))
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
        let us = |ns: u64| ns as f64 / 1e3;
        Self {
            count: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            mean_us: h.mean() / 1e3,
        }
    }
}

/// A histogram of ns from 1 ns to 60 s, 3 significant figures.
fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

/// How a child process ended, with its resource usage (`wait4`).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Exit {
    /// Exit status, if it exited.
    pub code: Option<i32>,
    /// Signal that ended it, if one did.
    pub signal: Option<i32>,
    /// User CPU time [s].
    pub user_s: f64,
    /// System CPU time [s].
    pub sys_s: f64,
    /// Voluntary context switches (blocking waits).
    pub voluntary_switches: i64,
    /// Involuntary context switches (preemptions).
    pub involuntary_switches: i64,
    /// Wall time from spawn to exit [s].
    pub wall_s: f64,
}

impl Exit {
    /// User + system CPU time [s].
    #[must_use]
    pub fn cpu_s(&self) -> f64 {
        self.user_s + self.sys_s
    }

    fn describe(&self) -> String {
        match (self.code, self.signal) {
            (Some(c), _) => format!("exit status {c}"),
            (_, Some(s)) => format!("signal {s}"),
            _ => "unknown end".into(),
        }
    }
}

/// A child process, stopped (SIGTERM, then SIGKILL) when dropped.
pub struct Proc {
    name: String,
    child: Child,
    log: PathBuf,
    spawned: Instant,
    exit: Option<Exit>,
}

impl Proc {
    fn spawn(
        name: &str,
        program: &Path,
        args: &[String],
        log: &Path,
        stdout: Stdio,
    ) -> Result<Self, BenchError> {
        let log_file = std::fs::File::create(log)
            .map_err(|e| BenchError::Setup(format!("{}: {e}", log.display())))?;
        let spawned = Instant::now();
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(log_file)
            .spawn()
            .map_err(|e| BenchError::Setup(format!("cannot start {}: {e}", program.display())))?;
        Ok(Self {
            name: name.into(),
            child,
            log: log.into(),
            spawned,
            exit: None,
        })
    }

    fn reap(&mut self, flags: i32) -> Option<Exit> {
        if self.exit.is_none() {
            let pid = self.child.id() as libc::pid_t;
            let mut status = 0;
            // SAFETY: an all-zero rusage is a valid value of the plain C struct.
            let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
            // SAFETY: wait4 on our own child's pid with valid out-pointers.
            let r = unsafe { libc::wait4(pid, &mut status, flags, &mut usage) };
            let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            if r == pid {
                self.exit = Some(Exit {
                    code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
                    signal: libc::WIFSIGNALED(status).then(|| libc::WTERMSIG(status)),
                    user_s: tv(usage.ru_utime),
                    sys_s: tv(usage.ru_stime),
                    voluntary_switches: usage.ru_nvcsw,
                    involuntary_switches: usage.ru_nivcsw,
                    wall_s: self.spawned.elapsed().as_secs_f64(),
                });
            } else if r < 0 && std::io::Error::last_os_error().raw_os_error() != Some(libc::EINTR) {
                self.exit = Some(Exit {
                    code: None,
                    signal: None,
                    user_s: 0.0,
                    sys_s: 0.0,
                    voluntary_switches: 0,
                    involuntary_switches: 0,
                    wall_s: self.spawned.elapsed().as_secs_f64(),
                });
            }
        }
        self.exit
    }

    /// Its end, if it has ended (does not block).
    fn poll(&mut self) -> Option<Exit> {
        self.reap(libc::WNOHANG)
    }

    /// Waits up to `timeout` for it to end.
    fn wait_for(&mut self, timeout: Duration) -> Option<Exit> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(e) = self.poll() {
                return Some(e);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// SIGTERM, up to 3 s to end, then SIGKILL.
    fn terminate(&mut self) -> Exit {
        if self.poll().is_none() {
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
            if self.wait_for(Duration::from_secs(3)).is_none() {
                let _ = self.child.kill();
            }
        }
        loop {
            if let Some(e) = self.reap(0) {
                return e;
            }
        }
    }

    /// Everything it wrote to its (piped) stdout; call after it ended.
    fn stdout(&mut self) -> String {
        let mut out = String::new();
        if let Some(mut s) = self.child.stdout.take() {
            let _ = s.read_to_string(&mut out);
        }
        out
    }

    /// The last lines of its log, for error messages.
    fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        format!(
            "{} ({}), last lines:\n  {}",
            self.name,
            self.log.display(),
            lines[lines.len().saturating_sub(4)..].join("\n  ")
        )
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.terminate();
    }
}

/// The binary `name` next to the running executable (`target/release/`).
///
/// # Errors
/// [`BenchError::Setup`] if it is not there.
pub fn sibling(name: &str) -> Result<PathBuf, BenchError> {
    let exe = std::env::current_exe().map_err(|e| BenchError::Setup(e.to_string()))?;
    let path = exe.with_file_name(name);
    if path.exists() {
        Ok(path)
    } else {
        Err(BenchError::Setup(format!(
            "{} not found: build it first (cargo build --release --workspace)",
            path.display()
        )))
    }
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

/// Sets the returned flag on SIGINT or SIGTERM.
///
/// # Errors
/// [`BenchError::Setup`] if the handlers cannot be installed.
pub fn stop_flag() -> Result<Arc<AtomicBool>, BenchError> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .map_err(|e| BenchError::Setup(format!("signal {signal}: {e}")))?;
    }
    Ok(stop)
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
}

impl Placement {
    fn label(&self) -> String {
        let kind = if self.plant_side_core == self.controller_core {
            "same core"
        } else {
            "cross-core"
        };
        format!(
            "{kind} ({}, {})",
            self.plant_side_core, self.controller_core
        )
    }

    /// `--cores` if given, else same core (and, without `--same-core`, cross-core too).
    fn choose(machine: &Machine, same_core: bool, cores: Option<(usize, usize)>) -> Vec<Self> {
        if let Some((a, b)) = cores {
            return vec![Self {
                plant_side_core: a,
                controller_core: b,
            }];
        }
        let (last, other) = machine.cores();
        let mut v = vec![Self {
            plant_side_core: last,
            controller_core: last,
        }];
        if let (false, Some(o)) = (same_core, other) {
            v.push(Self {
                plant_side_core: o,
                controller_core: last,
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
        rt::apply(&RtOptions {
            core: Some(c),
            priority: None,
            lock_memory: false,
            cpu_latency_zero: false,
        })
        .0
    })
}

fn load_scenario(path: &Path) -> Result<(PathBuf, LoadedScenario), BenchError> {
    let abs = std::fs::canonicalize(path)
        .map_err(|e| BenchError::Setup(format!("{}: {e}", path.display())))?;
    let s = Scenario::load(&abs).map_err(|e| BenchError::Setup(e.to_string()))?;
    Ok((abs, s))
}

/// A copy of the scenario file `src` with `[control] rate_hz = rate` (and the URDF path made
/// absolute) under `out`, or `src` itself if it already has that rate.
fn scenario_at_rate(
    src: &Path,
    s: &LoadedScenario,
    rate: f64,
    out: &Path,
) -> Result<PathBuf, BenchError> {
    if (s.scenario.control.rate_hz - rate).abs() < 1e-9 {
        return Ok(src.to_owned());
    }
    let bad = |e: String| BenchError::Setup(format!("{}: {e}", src.display()));
    let text = std::fs::read_to_string(src).map_err(|e| bad(e.to_string()))?;
    let mut doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| bad(e.to_string()))?;
    let dir = src.parent().unwrap_or(Path::new("."));
    let urdf = dir.join(&s.scenario.robot.urdf);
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
// iceoryx2 ports
// ---------------------------------------------------------------------------------------

fn node(name: &str) -> Result<Node<ipc::Service>, BenchError> {
    set_log_level_from_env_or(LogLevel::Error);
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(ipc("node name"))?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(ipc("create node"))
}

fn pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
    create: bool,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    BenchError,
> {
    let opened = if create {
        protocol::ipc::publish_subscribe(node, names, topic)
    } else {
        protocol::ipc::open_publish_subscribe(node, names, topic)
    };
    opened.map_err(|e| BenchError::Ipc(e.to_string()))
}

fn event(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BenchError> {
    protocol::ipc::event(node, names, topic).map_err(|e| BenchError::Ipc(e.to_string()))
}

/// The plant's side of the protocol, as `plant::node` opens it (roundtrip).
struct PlantPorts {
    _node: Node<ipc::Service>,
    state: Publisher<ipc::Service, JointState, ()>,
    state_event: Notifier<ipc::Service>,
    description: Publisher<ipc::Service, RobotDescription, ()>,
    commands: Subscriber<ipc::Service, TorqueCommand, ()>,
    command_event: Listener<ipc::Service>,
}

impl PlantPorts {
    fn open(prefix: &str) -> Result<Self, BenchError> {
        let names = ServiceNames::new(prefix).map_err(ipc("prefix"))?;
        let node = node("rac-bench")?;
        Ok(Self {
            state: pubsub::<JointState>(&node, &names, Topic::JointState, true)?
                .publisher_builder()
                .create()
                .map_err(ipc("joint_state publisher"))?,
            state_event: event(&node, &names, Topic::JointState)?
                .notifier_builder()
                .default_event_id(EventId::new(event_id::NEW_SAMPLE))
                .create()
                .map_err(ipc("joint_state notifier"))?,
            description: pubsub::<RobotDescription>(&node, &names, Topic::RobotDescription, true)?
                .publisher_builder()
                .create()
                .map_err(ipc("robot_description publisher"))?,
            commands: pubsub::<TorqueCommand>(&node, &names, Topic::TorqueCommand, true)?
                .subscriber_builder()
                .buffer_size(Topic::TorqueCommand.qos().subscriber_max_buffer_size)
                .create()
                .map_err(ipc("torque_command subscriber"))?,
            command_event: event(&node, &names, Topic::TorqueCommand)?
                .listener_builder()
                .create()
                .map_err(ipc("torque_command listener"))?,
            _node: node,
        })
    }

    #[inline]
    fn send_state(&self, s: &JointState) -> Result<(), BenchError> {
        self.state.send_copy(*s).map_err(ipc("send joint_state"))?;
        self.state_event
            .notify()
            .map_err(ipc("notify joint_state"))?;
        Ok(())
    }

    /// The command answering state `sequence`, waiting until `deadline_ns` at most.
    #[inline]
    fn answer(&self, sequence: u64, deadline_ns: u64) -> Result<Option<TorqueCommand>, BenchError> {
        loop {
            while let Some(c) = self
                .commands
                .receive()
                .map_err(ipc("receive torque_command"))?
            {
                if c.state_sequence == sequence {
                    return Ok(Some(*c));
                }
            }
            let now = monotonic_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            let wait = Duration::from_nanos((deadline_ns - now).min(50_000_000));
            match self.command_event.timed_wait(|_| {}, wait) {
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(ipc("wait for torque_command")(e)),
            }
        }
    }
}

/// Subscribers of the controller's telemetry and histograms (opened, never created).
struct MonitorPorts {
    _node: Node<ipc::Service>,
    telemetry: Subscriber<ipc::Service, Telemetry, ()>,
    histograms: Subscriber<ipc::Service, HistogramSnapshot, ()>,
}

impl MonitorPorts {
    /// Opens both, retrying until the controller created them, `abort` or `timeout`.
    fn open(prefix: &str, abort: &AtomicBool, timeout: Duration) -> Result<Self, BenchError> {
        let names = ServiceNames::new(prefix).map_err(ipc("prefix"))?;
        let node = node("rac-bench-monitor")?;
        let end = Instant::now() + timeout;
        loop {
            let t = pubsub::<Telemetry>(&node, &names, Topic::Telemetry, false);
            let h = pubsub::<HistogramSnapshot>(&node, &names, Topic::Histograms, false);
            if let (Ok(t), Ok(h)) = (t, h) {
                let buffer = Topic::Histograms.qos().subscriber_max_buffer_size;
                return Ok(Self {
                    telemetry: t
                        .subscriber_builder()
                        .buffer_size(Topic::Telemetry.qos().subscriber_max_buffer_size)
                        .create()
                        .map_err(ipc("telemetry subscriber"))?,
                    histograms: h
                        .subscriber_builder()
                        .buffer_size(buffer)
                        .create()
                        .map_err(ipc("histograms subscriber"))?,
                    _node: node,
                });
            }
            if abort.load(Ordering::Relaxed) || Instant::now() >= end {
                return Err(BenchError::Child(format!(
                    "the controller's telemetry services on {prefix} did not appear"
                )));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

// ---------------------------------------------------------------------------------------
// roundtrip
// ---------------------------------------------------------------------------------------

mod roundtrip;
mod throughput;
mod wakeup;
pub use roundtrip::*;
pub use throughput::*;
pub use wakeup::*;

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(loaded.scenario.control.rate_hz, 1000.0);
        assert_eq!(loaded.chain.joint_names, s.chain.joint_names);
        assert_eq!(scenario_at_rate(&src, &s, 200.0, &out).unwrap(), src);
        let _ = std::fs::remove_dir_all(&out);
    }
}
