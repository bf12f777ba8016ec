//! `rac demo`: the system as a lab runs it. Starts the plant simulator and the controller
//! daemon as separate processes on a scenario in real time, attaches the monitor, and ends
//! with the tracking table (beside the in-process simulation of the same scenario and, for
//! the paper scenario, the paper's figures) and the latency summary.

use crate::monitor::{self, MonitorArgs};
use controller::scenario::Scenario;
use serde::Deserialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `rac demo` options.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Scenario to run.
    #[arg(long, default_value = "configs/scenarios/paper.toml")]
    pub scenario: PathBuf,
    /// Service-name prefix (unique per run by default, so a stale run never interferes).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Seconds of control (default: the scenario's duration).
    #[arg(long)]
    pub duration: Option<f64>,
    /// CPU core for both real-time loops (same core: cheaper wake-ups, see the README).
    #[arg(long, default_value_t = 1)]
    pub core: usize,
    /// Run without SCHED_FIFO, pinning and locked memory.
    #[arg(long)]
    pub no_rt: bool,
    /// Directory for the logs, the controller's time series and the interval log.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

/// The controller daemon's `--summary-json` line.
#[derive(Debug, Deserialize)]
struct ControllerSummary {
    ticks: u64,
    overruns: u64,
    faults: u64,
    tracking: Tracking,
}

/// The daemon's tracking figures; `null` (NaN) when the run ended before the window began.
#[derive(Debug, Deserialize)]
struct Tracking {
    rmse_pos_m: Option<f64>,
    std_pos_m: Option<f64>,
    rmse_orient_rad: Option<f64>,
    std_orient_rad: Option<f64>,
    final_pos_err_m: Option<f64>,
    final_orient_err_rad: Option<f64>,
    max_torque_nm: Option<f64>,
}

fn sibling(name: &str) -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let path = exe.with_file_name(name);
    if path.exists() {
        Ok(path)
    } else {
        Err(format!(
            "{} not found: build it first (cargo build --release --workspace)",
            path.display()
        ))
    }
}

fn spawn(program: &Path, args: &[String], log: &Path, stdout: Stdio) -> Result<Child, String> {
    let log_file = std::fs::File::create(log).map_err(|e| format!("{}: {e}", log.display()))?;
    Command::new(program)
        .args(args)
        .stdout(stdout)
        .stderr(log_file)
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", program.display()))
}

/// A child process, stopped when dropped: on every way out of the demo, error or panic.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        terminate(&mut self.0);
    }
}

/// SIGTERM, then SIGKILL after a second, unless it has exited.
fn terminate(child: &mut Child) {
    if let Ok(None) = child.try_wait() {
        // SAFETY: kill(2) on a child's pid with SIGTERM.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        for _ in 0..50 {
            if let Ok(Some(_)) = child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
}

fn tail(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(5)..].join("\n")
}

/// Runs the demo; returns 0 when the controller ran to its end.
pub fn main(args: &DemoArgs) -> ExitCode {
    match run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("rac demo: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &DemoArgs) -> Result<ExitCode, String> {
    let scenario = Scenario::load(&args.scenario).map_err(|e| e.to_string())?;
    let duration = args.duration.unwrap_or_else(|| scenario.duration());
    let (plant_bin, controller_bin) = (sibling("rac-plant")?, sibling("rac-controller")?);
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(|| format!("rac/demo/{}", std::process::id()));
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).map_err(|e| e.to_string())?;
    }

    let scenario_arg = args.scenario.display().to_string();
    let mut common = vec![
        "--scenario".to_owned(),
        scenario_arg,
        "--prefix".to_owned(),
        prefix.clone(),
    ];
    if !args.no_rt {
        common.extend([
            "--core".into(),
            args.core.to_string(),
            "--lock-memory".into(),
        ]);
    }
    let with_priority = |p: u8| {
        let mut a = common.clone();
        if !args.no_rt {
            a.extend(["--priority".into(), p.to_string()]);
        }
        a
    };
    let (plant_log, controller_log) = (args.out.join("plant.log"), args.out.join("controller.log"));
    let record = args.out.join("controller.csv");
    println!(
        "rac demo: {} on prefix {prefix}, {duration} s in real time",
        args.scenario.display()
    );
    println!(
        "  plant      {} (log {})",
        plant_bin.display(),
        plant_log.display()
    );
    let plant = Reaped(spawn(
        &plant_bin,
        &with_priority(70),
        &plant_log,
        Stdio::null(),
    )?);
    let mut controller_args = with_priority(80);
    controller_args.extend([
        "--duration".into(),
        duration.to_string(),
        "--summary-json".into(),
        "--record".into(),
        record.display().to_string(),
    ]);
    println!(
        "  controller {} (log {})",
        controller_bin.display(),
        controller_log.display()
    );
    let mut controller = Reaped(spawn(
        &controller_bin,
        &controller_args,
        &controller_log,
        Stdio::piped(),
    )?);

    // The monitor attaches like any other; it stops when the controller has exited.
    let monitor_stop = Arc::new(AtomicBool::new(false));
    let monitor_args = MonitorArgs {
        prefix: prefix.clone(),
        json: false,
        duration: None,
        wait: Duration::from_secs(15),
        hlog: Some(args.out.join("latency.hlog")),
    };
    let monitor = {
        let stop = Arc::clone(&monitor_stop);
        std::thread::spawn(move || monitor::run(&monitor_args, &stop, &mut std::io::stdout()))
    };
    let mut signalled: Option<Instant> = None;
    let status = loop {
        if stop.load(Ordering::Relaxed) && signalled.is_none() {
            // Ctrl-C reached the children too (same process group); SIGTERM may not have.
            // SAFETY: kill(2) on our child's pid.
            unsafe { libc::kill(controller.0.id() as i32, libc::SIGTERM) };
            signalled = Some(Instant::now());
        }
        if signalled.is_some_and(|t| t.elapsed() > Duration::from_secs(5)) {
            let _ = controller.0.kill(); // its safe stop takes milliseconds, not seconds
        }
        match controller.0.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => return Err(e.to_string()),
        }
    };
    monitor_stop.store(true, Ordering::Relaxed);
    let latency = monitor
        .join()
        .map_err(|_| "monitor thread failed".to_owned())?;
    drop(plant);
    let mut out = String::new();
    let summary: Option<ControllerSummary> = controller.0.stdout.take().and_then(|mut s| {
        std::io::Read::read_to_string(&mut s, &mut out).ok()?;
        out.lines().find_map(|l| serde_json::from_str(l).ok())
    });

    println!();
    if !status.success() {
        println!(
            "the controller stopped with {status}; last lines of its log:\n{}",
            tail(&controller_log)
        );
    }
    let Some(summary) = summary else {
        return Err(format!(
            "the controller gave no summary; see {}",
            controller_log.display()
        ));
    };
    println!("{}", tracking_table(&scenario, &summary, duration));
    match latency {
        Ok(l) => println!("{}", latency_table(&l, &summary)),
        Err(e) => println!("monitor: {e}"),
    }
    println!(
        "time series: {}; latency interval log: {}",
        record.display(),
        args.out.join("latency.hlog").display()
    );
    let _ = std::io::stdout().flush();
    Ok(if status.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Tracking: this run beside the in-process simulation and, for the paper, Table 1.
fn tracking_table(
    scenario: &controller::scenario::LoadedScenario,
    s: &ControllerSummary,
    duration: f64,
) -> String {
    let mut sim_scenario = scenario.clone();
    sim_scenario.scenario.run.duration = Some(duration);
    let sim = crate::closed_loop::run(&sim_scenario)
        .ok()
        .map(|log| crate::metrics::Summary::of(&log, (2.0, duration)));
    let paper = (scenario.scenario.name.as_deref() == Some("paper"))
        .then_some([0.0089, 0.0026, 0.1852, 0.0718]);
    let t = &s.tracking;
    let rows = [
        (
            "RMSE pos (m)",
            t.rmse_pos_m,
            sim.map(|m| m.rmse_pos_m),
            paper.map(|p| p[0]),
        ),
        (
            "StD pos (m)",
            t.std_pos_m,
            sim.map(|m| m.std_pos_m),
            paper.map(|p| p[1]),
        ),
        (
            "RMSE orient (rad)",
            t.rmse_orient_rad,
            sim.map(|m| m.rmse_orient_rad),
            paper.map(|p| p[2]),
        ),
        (
            "StD orient (rad)",
            t.std_orient_rad,
            sim.map(|m| m.std_orient_rad),
            paper.map(|p| p[3]),
        ),
        (
            "final pos (m)",
            t.final_pos_err_m,
            sim.map(|m| m.final_pos_err_m),
            None,
        ),
        (
            "final orient (rad)",
            t.final_orient_err_rad,
            sim.map(|m| m.final_orient_err_rad),
            None,
        ),
        (
            "max |τ| (N·m)",
            t.max_torque_nm,
            sim.map(|m| m.max_torque_nm),
            None,
        ),
    ];
    let cell = |v: Option<f64>| {
        v.filter(|v| v.is_finite())
            .map_or_else(|| "—".to_owned(), |v| format!("{v:.4e}"))
    };
    let mut out = format!(
        "Tracking over t ∈ (2, {duration}] s ({} law)\n{:<20}{:>16}{:>16}{:>16}\n",
        match scenario.scenario.control.law {
            controller::scenario::LawKind::Coupled => "coupled",
            controller::scenario::LawKind::Decoupled => "decoupled",
        },
        "",
        "this run",
        "in-process",
        "paper (Tab. 1)"
    );
    for (label, ours, sim, paper) in rows {
        out.push_str(&format!(
            "{label:<20}{:>16}{:>16}{:>16}\n",
            cell(ours),
            cell(sim),
            cell(paper)
        ));
    }
    out.push_str(&format!(
        "ticks {}, overruns {}, faults {}",
        s.ticks, s.overruns, s.faults
    ));
    out
}

fn latency_table(l: &monitor::Summary, s: &ControllerSummary) -> String {
    let rate = l
        .rate_hz
        .map_or_else(|| "—".to_owned(), |r| format!("{r:.2}"));
    let mut out = format!(
        "\nLoop timing (µs), measured loop rate {rate} Hz, overruns {}\n",
        s.overruns
    );
    out.push_str(&format!(
        "{:<22}{:>10}{:>10}{:>10}{:>10}\n",
        "", "p50", "p99", "p99.9", "max"
    ));
    for (label, p) in [
        ("wake-up lateness", &l.wake_latency_us),
        ("compute", &l.compute_us),
        ("state → torque", &l.state_to_torque_us),
    ] {
        out.push_str(&format!(
            "{label:<22}{:>10.1}{:>10.1}{:>10.1}{:>10.1}\n",
            p.p50, p.p99, p.p999, p.max
        ));
    }
    out
}
