//! `wakeup`: the daemon's wake-up lateness next to a bare absolute-deadline loop.

use super::*;

/// `rac-bench wakeup` settings.
#[derive(Clone, Debug, Serialize)]
pub struct WakeupConfig {
    /// Scenario file (absolute).
    pub scenario: PathBuf,
    /// Seconds per measurement.
    pub seconds: f64,
    /// Seconds of daemon start-up not measured.
    pub warmup_s: f64,
    /// Also measure the bare loop while `rac-plant` runs (no controller).
    pub bare_beside_plant: bool,
    /// Loop rates [Hz].
    pub rates: Vec<f64>,
    /// CPU of the bare loop and of the controller's control thread.
    pub core: usize,
    /// CPU of the plant's loop.
    pub plant_core: usize,
    /// Real-time settings (the plant gets priority − 10).
    pub rt: RtSettings,
    /// Stall tolerance [ms] (0: the daemon's and the plant's default thresholds).
    pub stall_tolerance_ms: f64,
    /// Logs and scenario copies go here.
    pub out: PathBuf,
}

/// One row of the wake-up table.
#[derive(Clone, Debug, Serialize)]
pub struct WakeupRow {
    /// `bare loop` or `daemon`.
    pub what: String,
    /// Loop rate [Hz].
    pub rate_hz: f64,
    /// Wake-up lateness (wake − deadline).
    pub lateness: Stats,
    /// Ticks woken more than one period late.
    pub overruns: u64,
    /// Seconds measured.
    pub window_s: f64,
    /// Notes (deadlines skipped, snapshots lost, early stops, the daemon's own counter).
    pub notes: Vec<String>,
}

/// `rac-bench wakeup` result.
#[derive(Clone, Debug, Serialize)]
pub struct WakeupReport {
    /// The machine.
    pub machine: Machine,
    /// The settings.
    pub config: WakeupConfig,
    /// bare/daemon × rates, in the order measured.
    pub rows: Vec<WakeupRow>,
}

/// Builds the wakeup configuration.
///
/// # Errors
/// [`BenchError::Setup`] for a bad scenario, output directory or core.
#[expect(
    clippy::too_many_arguments,
    reason = "one argument per flag of the bench's command line"
)]
pub fn wakeup_config(
    machine: &Machine,
    scenario: &Path,
    seconds: f64,
    rates: Vec<f64>,
    core: Option<usize>,
    plant_core: Option<usize>,
    rt: RtSettings,
    stall_tolerance_ms: f64,
    bare_beside_plant: bool,
    out: &Path,
) -> Result<(WakeupConfig, Scenario), BenchError> {
    let (path, s) = load_scenario(scenario)?;
    let core = core.unwrap_or(machine.cores().0);
    Ok((
        WakeupConfig {
            scenario: path,
            seconds,
            warmup_s: 1.0,
            bare_beside_plant,
            rates,
            core,
            plant_core: plant_core.unwrap_or(core),
            rt,
            stall_tolerance_ms,
            out: out_dir(out)?,
        },
        s,
    ))
}

/// For each rate: the bare loop, then the daemon (with the plant), one after the other.
///
/// # Errors
/// [`BenchError`] if a process cannot be started or the daemon publishes no histograms.
pub fn wakeup(
    machine: Machine,
    config: WakeupConfig,
    scenario: &Scenario,
    stop: &Arc<AtomicBool>,
) -> Result<WakeupReport, BenchError> {
    let bins = (sibling("rac-plant")?, sibling("rac-controller")?);
    let helper = machine.cores().1.filter(|&c| c != config.core);
    let mut rows = Vec::new();
    for &rate in &config.rates {
        check(stop)?;
        let file = scenario_at_rate(&config.scenario, scenario, rate, &config.out)?;
        eprintln!(
            "rac-bench wakeup: bare loop at {rate} Hz for {} s",
            config.seconds
        );
        rows.push(bare_loop(&config, rate, "bare loop", helper, stop)?);
        if config.bare_beside_plant {
            check(stop)?;
            eprintln!(
                "rac-bench wakeup: bare loop beside rac-plant at {rate} Hz for {} s",
                config.seconds
            );
            let mut plant = Proc::spawn(
                "rac-plant",
                &bins.0,
                &wakeup_plant_args(&config, &file, &unique_prefix(), rate),
                &config.out.join(format!("wakeup-plant-alone-{rate}hz.log")),
                Stdio::null(),
            )?;
            std::thread::sleep(Duration::from_secs_f64(config.warmup_s));
            let row = bare_loop(&config, rate, "bare loop + plant", helper, stop);
            let plant_exit = plant.poll();
            plant.terminate();
            let mut row = row?;
            if let Some(e) = plant_exit {
                row.notes
                    .push(format!("the plant stopped early with {}", e.describe()));
            }
            rows.push(row);
        }
        check(stop)?;
        eprintln!(
            "rac-bench wakeup: daemon at {rate} Hz for {} s ({})",
            config.seconds,
            file.display()
        );
        rows.push(daemon_wakeup(&config, rate, &file, &bins, helper, stop)?);
    }
    Ok(WakeupReport {
        machine,
        config,
        rows,
    })
}

fn overruns_of(h: &Histogram<u64>, period_ns: u64) -> u64 {
    if h.is_empty() || h.max() <= period_ns {
        0
    } else {
        h.count_between(period_ns + 1, h.max())
    }
}

/// Absolute-deadline sleep loop on a thread with the daemon's settings: the floor. Beside
/// it, on the helper core, a thread wakes every [`COLLECT_PERIOD`] as the collector does in
/// the daemon's run: on this VM a CPU's wake-up latency depends on whether the other CPU
/// ever wakes, so both runs get the same neighbour.
fn bare_loop(
    config: &WakeupConfig,
    rate: f64,
    label: &str,
    helper: Option<usize>,
    stop: &Arc<AtomicBool>,
) -> Result<WakeupRow, BenchError> {
    let opts = config.rt.options(Some(config.core));
    let seconds = config.seconds;
    let stop = Arc::clone(stop);
    let finished = Arc::new(AtomicBool::new(false));
    let twin = {
        let finished = Arc::clone(&finished);
        std::thread::Builder::new()
            .name("rac-bench-twin".into())
            .spawn(move || {
                let _pin = pin_helper(helper);
                while !finished.load(Ordering::Relaxed) {
                    std::thread::sleep(COLLECT_PERIOD);
                }
            })
            .map_err(|e| BenchError::Setup(format!("thread: {e}")))?
    };
    let thread = std::thread::Builder::new()
        .name("rac-bench-bare".into())
        .spawn(move || {
            let (_guard, shortfalls) = rt::thread::apply(&opts);
            let period_ns = (1e9 / rate).round() as u64;
            // The daemon's histogram configuration (controller/src/daemon/stats.rs), so that
            // both rows have the same bucket resolution.
            let mut h = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 2)
                .expect("valid histogram bounds");
            let (mut skipped, mut ticks) = (0u64, 0u64);
            let start = monotonic_ns() + period_ns;
            let end = start + (seconds * 1e9) as u64;
            let mut deadline = start;
            while deadline < end && !stop.load(Ordering::Relaxed) {
                sleep_until_ns(deadline);
                let wake = monotonic_ns();
                h.saturating_record((wake - deadline).max(1));
                ticks += 1;
                deadline += period_ns;
                // As the daemon does: skip (and count) the deadlines already past.
                if wake > deadline {
                    let missed = (wake - deadline) / period_ns + 1;
                    skipped += missed;
                    deadline += missed * period_ns;
                }
            }
            (h, skipped, ticks, shortfalls, period_ns)
        })
        .map_err(|e| BenchError::Setup(format!("thread: {e}")))?;
    let joined = thread.join();
    finished.store(true, Ordering::Relaxed);
    let _ = twin.join();
    let (h, skipped, _ticks, shortfalls, period_ns) =
        joined.map_err(|_| BenchError::Setup("the bare loop panicked".into()))?;
    let mut notes = vec![format!("{skipped} deadlines skipped")];
    notes.extend(
        shortfalls
            .iter()
            .map(|s| format!("real-time setting not applied: {s}")),
    );
    Ok(WakeupRow {
        what: label.into(),
        rate_hz: rate,
        overruns: overruns_of(&h, period_ns),
        lateness: Stats::of(&h),
        window_s: seconds,
        notes,
    })
}

/// How often the collector looks for the daemon's histogram snapshots.
const COLLECT_PERIOD: Duration = Duration::from_millis(20);

/// What the collector gathered from the daemon's interval histograms.
struct Window {
    wake: Option<Histogram<u64>>,
    start_ns: Option<u64>,
    end_ns: u64,
    snapshots: u64,
    lost: u64,
    truncated: u64,
    invalid: u64,
    last: Option<Telemetry>,
    overruns_at_start: Option<u64>,
}

fn collect_window(
    prefix: &str,
    seconds: f64,
    warmup_s: f64,
    abort: &AtomicBool,
) -> Result<Window, BenchError> {
    let ports = monitor_ports(prefix, abort, Duration::from_secs(15))?;
    let mut w = Window {
        wake: None,
        start_ns: None,
        end_ns: 0,
        snapshots: 0,
        lost: 0,
        truncated: 0,
        invalid: 0,
        last: None,
        overruns_at_start: None,
    };
    let (warmup_ns, window_ns) = ((warmup_s * 1e9) as u64, (seconds * 1e9) as u64);
    let mut first_ns = None;
    let mut last_seq = None;
    loop {
        while let Some(t) = ports.telemetry()? {
            w.last = Some(t);
        }
        while let Some(snap) = ports.histograms()? {
            if snap.validate().is_err() {
                w.invalid += 1;
                continue;
            }
            if let Some(prev) = last_seq
                && snap.sequence > prev + 1
                && w.start_ns.is_some()
            {
                w.lost += snap.sequence - prev - 1;
            }
            last_seq = Some(snap.sequence);
            let first = *first_ns.get_or_insert(snap.interval_start_ns);
            if w.start_ns.is_none() && snap.interval_start_ns >= first + warmup_ns {
                w.start_ns = Some(snap.interval_start_ns);
                w.overruns_at_start = w.last.map(|t| t.overruns);
            }
            let Some(start) = w.start_ns else { continue };
            if w.end_ns.saturating_sub(start) >= window_ns {
                continue;
            }
            let wake = w
                .wake
                .get_or_insert_with(|| HistogramConfig::of(&snap).histogram());
            let sparse = snap.metric(Metric::WakeLateness);
            record_sparse(wake, sparse.entries());
            w.truncated += u64::from(sparse.truncated);
            w.snapshots += 1;
            w.end_ns = snap.interval_end_ns;
        }
        if let Some(start) = w.start_ns
            && w.end_ns.saturating_sub(start) >= window_ns
        {
            return Ok(w);
        }
        if abort.load(Ordering::Relaxed) {
            return Ok(w);
        }
        std::thread::sleep(COLLECT_PERIOD);
    }
}

/// `rac-plant` in real time at `rate`, on the plant core, priority − 10.
fn wakeup_plant_args(
    config: &WakeupConfig,
    scenario_file: &Path,
    prefix: &str,
    rate: f64,
) -> Vec<String> {
    let mut a = vec![
        "--scenario".to_owned(),
        scenario_file.display().to_string(),
        "--prefix".into(),
        prefix.into(),
    ];
    a.extend(config.rt.flags(config.plant_core, 10, false));
    if let Some(p) = tolerance_periods(config.stall_tolerance_ms, 1.0 / rate) {
        a.extend(["--command-timeout-periods".into(), p.to_string()]);
    }
    a
}

fn daemon_wakeup(
    config: &WakeupConfig,
    rate: f64,
    scenario_file: &Path,
    (plant_bin, controller_bin): &(PathBuf, PathBuf),
    helper: Option<usize>,
    stop: &Arc<AtomicBool>,
) -> Result<WakeupRow, BenchError> {
    let prefix = unique_prefix();
    let period_s = 1.0 / rate;
    let tolerance = tolerance_periods(config.stall_tolerance_ms, period_s);
    let plant_args = wakeup_plant_args(config, scenario_file, &prefix, rate);
    let ctl_args = wakeup_controller_args(config, scenario_file, &prefix, tolerance);
    let tag = format!("{rate}hz");
    let mut plant = Proc::spawn(
        "rac-plant",
        plant_bin,
        &plant_args,
        &config.out.join(format!("wakeup-plant-{tag}.log")),
        Stdio::null(),
    )?;
    let mut controller = Proc::spawn(
        "rac-controller",
        controller_bin,
        &ctl_args,
        &config.out.join(format!("wakeup-controller-{tag}.log")),
        Stdio::piped(),
    )?;
    let abort = Arc::new(AtomicBool::new(false));
    let collector = {
        let (abort, prefix) = (Arc::clone(&abort), prefix.clone());
        let (seconds, warmup) = (config.seconds, config.warmup_s);
        std::thread::Builder::new()
            .name("rac-bench-collect".into())
            .spawn(move || {
                let _pin = pin_helper(helper);
                collect_window(&prefix, seconds, warmup, &abort)
            })
            .map_err(|e| BenchError::Setup(format!("thread: {e}")))?
    };
    let early = watch_children(&collector, &mut controller, &mut plant, &abort, stop);
    let window = collector
        .join()
        .map_err(|_| BenchError::Setup("the collector panicked".into()))?;
    controller.terminate();
    plant.terminate();
    check(stop)?;
    let window = window.map_err(|e| {
        BenchError::Child(format!(
            "{e}\n{}\n{}",
            controller.log_tail(4),
            plant.log_tail(4)
        ))
    })?;
    let summary = daemon_summary(&controller.stdout());
    let Some(wake) = window.wake.as_ref() else {
        return Err(BenchError::Child(format!(
            "no histogram interval after the {} s warm-up{}\n{}",
            config.warmup_s,
            early.map_or_else(String::new, |e| format!(": {e}")),
            controller.log_tail(4)
        )));
    };
    let window_s = window
        .start_ns
        .map_or(0.0, |s| (window.end_ns - s) as f64 * 1e-9);
    let notes = window_notes(
        &window,
        window_s,
        early.as_deref(),
        summary.as_ref(),
        controller.log(),
    );
    Ok(WakeupRow {
        what: "daemon".into(),
        rate_hz: rate,
        overruns: overruns_of(wake, (period_s * 1e9).round() as u64),
        lateness: Stats::of(wake),
        window_s,
        notes,
    })
}

/// The controller's flags for a wake-up run on `prefix`.
fn wakeup_controller_args(
    config: &WakeupConfig,
    scenario_file: &Path,
    prefix: &str,
    tolerance: Option<u32>,
) -> Vec<String> {
    let mut args = vec![
        "--scenario".to_owned(),
        scenario_file.display().to_string(),
        "--prefix".into(),
        prefix.to_owned(),
    ];
    args.extend(config.rt.flags(config.core, 0, true));
    args.push("--summary-json".into());
    if let Some(p) = tolerance {
        args.extend(["--max-state-age-periods".into(), p.to_string()]);
    }
    args
}

/// Watches both children until the collector is done; aborts it (and says why) if one
/// ends early or a stop is requested.
fn watch_children<T>(
    collector: &std::thread::JoinHandle<T>,
    controller: &mut Proc,
    plant: &mut Proc,
    abort: &AtomicBool,
    stop: &AtomicBool,
) -> Option<String> {
    let mut early = None;
    while !collector.is_finished() {
        if let Some(e) = controller.poll() {
            early = Some(format!(
                "the controller stopped early with {}",
                e.describe()
            ));
        } else if let Some(e) = plant.poll() {
            early = Some(format!("the plant stopped early with {}", e.describe()));
        }
        if early.is_some() || stop.load(Ordering::Relaxed) {
            abort.store(true, Ordering::Relaxed);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    early
}
/// What the daemon's row says besides its percentiles.
fn window_notes(
    window: &Window,
    window_s: f64,
    early: Option<&str>,
    summary: Option<&DaemonSummary>,
    log: &Path,
) -> Vec<String> {
    let mut notes = Vec::new();
    if let (Some(t), Some(o)) = (window.last, window.overruns_at_start) {
        notes.push(format!(
            "daemon's overrun counter +{} in the window",
            t.overruns.saturating_sub(o)
        ));
    }
    if let Some(e) = early {
        notes.push(format!("{e} after {window_s:.1} s of the window"));
        if let Some(s) = summary {
            notes.push(format!("daemon stop: {}", s.stop));
        }
        notes.push(format!("see {}", log.display()));
    }
    for (n, what) in [
        (window.lost, "interval snapshots lost"),
        (window.truncated, "samples truncated"),
        (window.invalid, "snapshots refused"),
    ] {
        if n > 0 {
            notes.push(format!("{n} {what}"));
        }
    }
    notes
}

impl WakeupReport {
    /// The human-readable report.
    #[must_use]
    pub fn human(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "rac-bench wakeup: wake-up lateness (wake − absolute deadline), daemon vs bare loop\n{}\n",
            self.machine.header()
        );
        let _ = writeln!(
            s,
            "settings: {} s per row, measured one after the other (never concurrently);\n          bare loop = clock_nanosleep(TIMER_ABSTIME) loop on a thread of this process, core {}, {}\n          daemon    = rac-controller (controller-clocked) control thread on core {}, same settings, with\n                      rac-plant in real time on core {} (priority − 10); its exact WakeLateness histograms\n                      from the `histograms` topic, after {} s of start-up\n          1 kHz: a copy of {} with [control] rate_hz = 1000 (plant sensor rate follows)",
            c.seconds,
            c.core,
            c.rt.describe(),
            c.core,
            c.plant_core,
            c.warmup_s,
            c.scenario.display()
        );
        if c.stall_tolerance_ms > 0.0 {
            let _ = writeln!(
                s,
                "          stall tolerance {} ms: --max-state-age-periods (controller) and --command-timeout-periods\n                      (plant) raised so a host stall is measured instead of ending the run with a fault",
                c.stall_tolerance_ms
            );
        }
        s.push('\n');
        s.push_str(&table_header(
            "wake-up lateness (µs)",
            "ticks",
            "  overruns (> 1 period late)",
        ));
        for r in &self.rows {
            let label = format!("{} @ {} Hz", r.what, r.rate_hz);
            let mut line = row(&label, &r.lateness, &format!("{:>10}", r.overruns));
            if (r.window_s - c.seconds).abs() > 0.5 {
                line.insert_str(line.len() - 1, &format!("   (window {:.1} s)", r.window_s));
            }
            s.push_str(&line);
        }
        let _ = writeln!(s);
        for r in &self.rows {
            if !r.notes.is_empty() {
                let _ = writeln!(s, "  {} @ {} Hz: {}", r.what, r.rate_hz, r.notes.join("; "));
            }
        }
        s
    }
}

// ---------------------------------------------------------------------------------------
// throughput
// ---------------------------------------------------------------------------------------
