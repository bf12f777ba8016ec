//! `rac demo`: the system as a lab runs it. Starts the plant simulator and the controller
//! daemon as separate processes on a scenario in real time, attaches the monitor, and ends
//! with the tracking table (beside the in-process simulation of the same scenario and, for
//! the paper scenario, the paper's figures) and the latency summary.

use crate::closed_loop;
use crate::cmd::monitor::{self, MonitorArgs};
use controller::metrics::TrackingSummary;
use rt::ExitStatus;
use rt::child::{Proc, sibling};
use scenario::LawKind;
use scenario::Scenario;
use serde::Deserialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{ExitCode, Stdio};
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
    /// The iceoryx2 root directory for both processes and the monitor (default: under the
    /// user's runtime directory).
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
    /// Seconds of control (default: the scenario's duration).
    #[arg(long)]
    pub duration: Option<f64>,
    /// CPU core of the controller's loop.
    #[arg(long, default_value_t = 1)]
    pub core: usize,
    /// CPU core of the plant's loop (default: another CPU than `--core` if the machine has
    /// one, so that the controller can spin for its state; else `--core`).
    #[arg(long)]
    pub plant_core: Option<usize>,
    /// The controller's `--spin-us` when the plant runs on another core: it looks at the
    /// shared memory for this long around each state's instant instead of sleeping until
    /// the state's wake-up (`docs/performance.md`); 0: it sleeps.
    #[arg(long, default_value_t = 200)]
    pub spin_us: u32,
    /// Run without SCHED_FIFO, pinning and locked memory.
    #[arg(long)]
    pub no_rt: bool,
    /// Directory for the logs, the controller's recording (`controller.mcap`) and the
    /// interval log.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

/// Start of Table 1's window [s], as the daemon measures it.
const WINDOW_FROM: f64 = 2.0;

/// How long the controller gets to stop after a Ctrl-C before it is killed (its safe stop
/// takes milliseconds, not seconds).
const STOP_GRACE: Duration = Duration::from_secs(5);

/// The controller daemon's `--summary-json` line (the fields shown).
#[derive(Debug, Deserialize)]
struct ControllerSummary {
    ticks: u64,
    overruns: u64,
    host_stalls: u64,
    faults: u64,
    late_states: u64,
    reused_states: u64,
    skipped_states: u64,
    /// From the plant's stamp to the loop's wake-up [µs].
    state_age_us: Percentiles,
    tracking: Tracking,
}

/// A loop-timing metric of the daemon's summary [µs] (the state age, which the monitor's
/// summary does not carry).
#[derive(Debug, Deserialize)]
struct Percentiles {
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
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

/// Runs the demo; 0 when the controller ran to its end.
pub fn main(args: &DemoArgs) -> ExitCode {
    match run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("rac demo: {e}");
            ExitStatus::Runtime.into()
        }
    }
}

/// The plant's core: `--plant-core`, else the lowest CPU other than `--core` on a machine
/// of two or more, else `--core`.
fn plant_core(args: &DemoArgs) -> usize {
    args.plant_core.unwrap_or_else(|| {
        let cpus = std::thread::available_parallelism().map_or(1, usize::from);
        let other = (0..cpus).find(|&c| c != args.core);
        other.filter(|_| cpus >= 2).unwrap_or(args.core)
    })
}

/// The flags of a child on `prefix`, its loop on `core` at `priority`.
fn child_args(args: &DemoArgs, prefix: &str, core: usize, priority: u8) -> Vec<String> {
    let mut a = vec![
        "--scenario".to_owned(),
        args.scenario.display().to_string(),
        "--prefix".to_owned(),
        prefix.to_owned(),
    ];
    if let Some(root) = &args.ipc_root {
        a.extend(["--ipc-root".into(), root.display().to_string()]);
    }
    if !args.no_rt {
        a.extend([
            "--core".into(),
            core.to_string(),
            "--lock-memory".into(),
            "--priority".into(),
            priority.to_string(),
        ]);
    }
    a
}

fn run(args: &DemoArgs) -> Result<ExitCode, String> {
    let scenario = Scenario::load(&args.scenario).map_err(|e| e.to_string())?;
    let duration = args.duration.unwrap_or_else(|| scenario.duration());
    let (plant_bin, controller_bin) = (
        sibling("rac-plant").map_err(|e| e.to_string())?,
        sibling("rac-controller").map_err(|e| e.to_string())?,
    );
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(|| format!("rac/demo/{}", std::process::id()));
    let stop = rt::signal::stop_flag().map_err(|e| e.to_string())?;
    let (plant_log, controller_log) = (args.out.join("plant.log"), args.out.join("controller.log"));
    let record = args.out.join("controller.mcap");
    println!(
        "rac demo: {} on prefix {prefix}, {duration} s in real time",
        args.scenario.display()
    );
    let (plant, mut controller) = start_children(
        args,
        &prefix,
        (&plant_bin, &plant_log),
        (&controller_bin, &controller_log),
        &record,
        duration,
    )?;
    let hlog = args.out.join("latency.hlog");
    let (exit, latency) = watch(
        &mut controller,
        &prefix,
        args.ipc_root.as_deref(),
        &hlog,
        &stop,
    )?;
    drop(plant);
    let summary: Option<ControllerSummary> = controller
        .stdout()
        .lines()
        .find_map(|l| serde_json::from_str(l).ok());
    println!();
    if !exit.success() {
        println!(
            "the controller stopped with {}; {}",
            exit.describe(),
            controller.log_tail(5)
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
        "recording (MCAP: Foxglove, PlotJuggler, `rac report --from`, `rac replay`): {}; latency interval log: {}",
        record.display(),
        hlog.display()
    );
    let figures = args.out.join("figures");
    match crate::cmd::report::recording_figures(&record, WINDOW_FROM, &figures) {
        Ok(files) => println!(
            "figures of this run (the paper's Figs 2-5, {} PNG files): {}; `rac report --from {}` makes them again with Table 1's measures",
            files.len(),
            figures.display(),
            record.display()
        ),
        Err(e) => println!(
            "figures: {e}; `rac report --from {}` makes them",
            record.display()
        ),
    }
    let _ = std::io::stdout().flush();
    Ok(if exit.success() {
        ExitStatus::Clean.into()
    } else {
        ExitStatus::Runtime.into()
    })
}

/// Starts the plant and the controller (recording into `record`, for `duration` s).
fn start_children(
    args: &DemoArgs,
    prefix: &str,
    (plant_bin, plant_log): (&Path, &Path),
    (controller_bin, controller_log): (&Path, &Path),
    record: &Path,
    duration: f64,
) -> Result<(Proc, Proc), String> {
    let plant_core = plant_core(args);
    // Spinning on the controller's core while the plant shares it would delay the state.
    let spin = !args.no_rt && plant_core != args.core && args.spin_us > 0;
    let placement = if args.no_rt {
        String::new()
    } else {
        format!(", core {plant_core}")
    };
    println!(
        "  plant      {} (log {}{placement})",
        plant_bin.display(),
        plant_log.display()
    );
    let plant = Proc::spawn(
        "rac-plant",
        plant_bin,
        &child_args(args, prefix, plant_core, 70),
        plant_log,
        Stdio::null(),
    )
    .map_err(|e| e.to_string())?;
    let mut controller_args = child_args(args, prefix, args.core, 80);
    if spin {
        controller_args.extend(["--spin-us".into(), args.spin_us.to_string()]);
    }
    controller_args.extend([
        "--duration".into(),
        duration.to_string(),
        "--summary-json".into(),
        "--record".into(),
        record.display().to_string(),
    ]);
    let placement = match (args.no_rt, spin) {
        (true, _) => String::new(),
        (false, true) => format!(", core {}, spinning {} µs", args.core, args.spin_us),
        (false, false) => format!(", core {}", args.core),
    };
    println!(
        "  controller {} (log {}{placement})",
        controller_bin.display(),
        controller_log.display()
    );
    let controller = Proc::spawn(
        "rac-controller",
        controller_bin,
        &controller_args,
        controller_log,
        Stdio::piped(),
    )
    .map_err(|e| e.to_string())?;
    Ok((plant, controller))
}

/// Attaches the monitor (it stops once the controller has exited), passes a Ctrl-C on to
/// the controller, and waits for the controller's end.
fn watch(
    controller: &mut Proc,
    prefix: &str,
    ipc_root: Option<&Path>,
    hlog: &Path,
    stop: &AtomicBool,
) -> Result<
    (
        rt::child::Exit,
        Result<monitor::Summary, monitor::MonitorError>,
    ),
    String,
> {
    let monitor_stop = Arc::new(AtomicBool::new(false));
    let monitor_args = MonitorArgs {
        prefix: prefix.to_owned(),
        ipc_root: ipc_root.map(Path::to_path_buf),
        json: false,
        frames: false,
        duration: None,
        wait: Duration::from_secs(15),
        hlog: Some(hlog.to_owned()),
        exit_after_silence: None,
    };
    let monitor = {
        let stop = Arc::clone(&monitor_stop);
        std::thread::spawn(move || monitor::run(&monitor_args, &stop, &mut std::io::stdout()))
    };
    let mut signalled: Option<Instant> = None;
    let exit = loop {
        if stop.load(Ordering::Relaxed) && signalled.is_none() {
            // Ctrl-C reached the children too (same process group); SIGTERM may not have.
            controller.request_stop();
            signalled = Some(Instant::now());
        }
        if signalled.is_some_and(|t| t.elapsed() > STOP_GRACE) {
            break controller.kill();
        }
        if let Some(exit) = controller.wait_for(Duration::from_millis(50)) {
            break exit;
        }
    };
    monitor_stop.store(true, Ordering::Relaxed);
    let latency = monitor
        .join()
        .map_err(|_| "monitor thread failed".to_owned())?;
    Ok((exit, latency))
}

/// Tracking: this run beside the in-process simulation and, for the paper, Table 1.
fn tracking_table(scenario: &Scenario, s: &ControllerSummary, duration: f64) -> String {
    let mut in_process = scenario.clone();
    in_process.run.duration = Some(duration);
    let sim: Option<TrackingSummary> = closed_loop::run(&in_process)
        .ok()
        .map(|log| log.summary((WINDOW_FROM, duration)));
    let paper =
        (scenario.name.as_deref() == Some("paper")).then_some([0.0089, 0.0026, 0.1852, 0.0718]);
    let t = &s.tracking;
    // (figure, this run, in-process simulation, paper)
    type Row<'a> = (&'a str, Option<f64>, Option<f64>, Option<f64>);
    let rows: [Row; 7] = [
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
    let law = match scenario.control.law {
        LawKind::Coupled => "coupled",
        LawKind::Decoupled => "decoupled",
    };
    let mut out = format!(
        "Tracking over t ∈ ({WINDOW_FROM}, {duration}] s ({law} law)\n{:<20}{:>16}{:>16}{:>16}\n",
        "", "this run", "in-process", "paper (Tab. 1)"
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
        "ticks {}, overruns {}, host stalls {}, faults {}; states late {}, reused {}, skipped {}\n",
        s.ticks,
        s.overruns,
        s.host_stalls,
        s.faults,
        s.late_states,
        s.reused_states,
        s.skipped_states
    ));
    out.push_str(&legend(&TRACKING_LEGEND));
    out
}

/// What the tracking table's columns and counters are, a line each.
const TRACKING_LEGEND: [&str; 7] = [
    "this run: the plant and controller processes above, over iceoryx2, in real time",
    "in-process: the same scenario stepped in this process, no IPC and no timing (what this",
    "  run gives with perfect timing); paper: Table 1, the authors' runs on a real Baxter",
    "overruns: ticks that ran past the next period's deadline (that period is skipped)",
    "late: ticks that stepped at their deadline, their period's state not in (on the state",
    "  before); reused: ticks on the same state as the tick before; skipped: plant states",
    "  no tick stepped on",
];

/// What the loop-timing rows are, a line each.
const TIMING_LEGEND: [&str; 4] = [
    "wake-up lateness: how long after its due instant (its state's stamp) the loop woke",
    "compute: from waking to the command's stamp (the control step)",
    "state age: from the plant's stamp on the state to the loop waking on it",
    "state → torque: from the plant's stamp on the state to the command answering it",
];

/// `lines`, each indented by two spaces and ended.
fn legend(lines: &[&str]) -> String {
    lines.iter().map(|l| format!("  {l}\n")).collect()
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
    let of = |p: &monitor::Percentiles| [p.p50, p.p99, p.p999, p.max];
    let age = &s.state_age_us;
    for (label, p) in [
        ("wake-up lateness", of(&l.wake_latency_us)),
        ("compute", of(&l.compute_us)),
        ("state age", [age.p50, age.p99, age.p999, age.max]),
        ("state → torque", of(&l.state_to_torque_us)),
    ] {
        out.push_str(&format!(
            "{label:<22}{:>10.1}{:>10.1}{:>10.1}{:>10.1}\n",
            p[0], p[1], p[2], p[3]
        ));
    }
    out.push_str(&legend(&TIMING_LEGEND));
    out
}
