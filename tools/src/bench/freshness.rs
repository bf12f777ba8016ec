//! `freshness`: does every tick answer the newest state? `rac-plant` in real time with
//! `rac-controller`, controller-clocked and plant-clocked one after the other (and
//! controller-clocked with a spin, the plant on the other core), each run a fixed number
//! of ticks: the controller's own counts of late, reused and skipped states and host
//! stalls, and its state → torque and state-age percentiles (`--summary-json`). The state
//! age is the figure of a tick that steps as soon as its state comes (well under a period:
//! a tick that waited for its deadline would see half a period); `tools/tests/freshness.rs`
//! checks the behaviour, this measures it.

use super::*;

/// `rac-bench freshness` settings.
#[derive(Clone, Debug, Serialize)]
pub struct FreshnessConfig {
    /// Scenario file (absolute).
    pub scenario: PathBuf,
    /// Control ticks per run.
    pub ticks: u64,
    /// Runs per timing mode (alternating modes; medians are reported).
    pub runs: u32,
    /// CPU of the controller's control thread.
    pub core: usize,
    /// CPU of the plant's loop.
    pub plant_core: usize,
    /// Spin [µs] of the spinning run (`--spin-us`; 0: none), the plant on the other core.
    pub spin_us: u32,
    /// Real-time settings (the plant gets priority − 10).
    pub rt: RtSettings,
    /// Stall tolerance [ms] (0: the daemon's and the plant's default thresholds).
    pub stall_tolerance_ms: f64,
    /// Logs go here.
    pub out: PathBuf,
}

/// One run.
#[derive(Clone, Debug, Serialize)]
pub struct FreshnessRow {
    /// The mode's label (its timing, `-spin` if spinning).
    pub mode: String,
    /// `controller` or `plant`.
    pub timing: String,
    /// The controller's `--spin-us`.
    pub spin_us: u32,
    /// CPU of the plant's loop in this run.
    pub plant_core: usize,
    /// Ticks, late, reused and skipped states, overruns and how the run ended.
    pub summary: DaemonSummary,
}

/// `rac-bench freshness` result.
#[derive(Clone, Debug, Serialize)]
pub struct FreshnessReport {
    /// The machine.
    pub machine: Machine,
    /// The settings.
    pub config: FreshnessConfig,
    /// Every run, in the order measured.
    pub rows: Vec<FreshnessRow>,
}

/// One timing mode compared: a run of each per round.
#[derive(Clone, Copy, Debug)]
struct Mode {
    label: &'static str,
    timing: &'static str,
    spin_us: u32,
    plant_core: usize,
}

impl FreshnessConfig {
    /// The modes each round runs, in order: controller- and plant-clocked on the
    /// configured cores, then (with a spin, on a machine of two CPUs or more)
    /// controller-clocked spinning, the plant on another CPU than the controller.
    fn modes(&self, machine: &Machine) -> Vec<Mode> {
        let mode = |label, timing| Mode {
            label,
            timing,
            spin_us: 0,
            plant_core: self.plant_core,
        };
        let mut modes = vec![
            mode("controller-clocked", "controller"),
            mode("plant-clocked", "plant"),
        ];
        let other = (0..machine.cpus).find(|&c| c != self.core);
        if let (true, Some(other)) = (self.spin_us > 0, other) {
            modes.push(Mode {
                label: "controller-spin",
                timing: "controller",
                spin_us: self.spin_us,
                plant_core: if self.plant_core == self.core {
                    other
                } else {
                    self.plant_core
                },
            });
        }
        modes
    }
}

/// Builds the freshness configuration.
///
/// # Errors
/// [`BenchError::Setup`] for a bad scenario or output directory.
#[expect(
    clippy::too_many_arguments,
    reason = "one argument per flag of the bench's command line"
)]
pub fn freshness_config(
    machine: &Machine,
    scenario: &Path,
    ticks: u64,
    runs: u32,
    core: Option<usize>,
    plant_core: Option<usize>,
    spin_us: u32,
    rt: RtSettings,
    stall_tolerance_ms: f64,
    out: &Path,
) -> Result<(FreshnessConfig, Scenario), BenchError> {
    let (path, s) = load_scenario(scenario)?;
    let core = core.unwrap_or(machine.cores().0);
    Ok((
        FreshnessConfig {
            scenario: path,
            ticks,
            runs,
            core,
            plant_core: plant_core.unwrap_or(core),
            spin_us,
            rt,
            stall_tolerance_ms,
            out: out_dir(out)?,
        },
        s,
    ))
}

/// Runs each mode `runs` times, alternating.
///
/// # Errors
/// [`BenchError`] if a process cannot be started, fails, or prints no summary.
pub fn freshness(
    machine: Machine,
    config: FreshnessConfig,
    scenario: &Scenario,
    stop: &Arc<AtomicBool>,
) -> Result<FreshnessReport, BenchError> {
    let bins = (sibling("rac-plant")?, sibling("rac-controller")?);
    let period = 1.0 / scenario.control.rate_hz;
    let modes = config.modes(&machine);
    let mut rows = Vec::new();
    for run in 1..=config.runs {
        for mode in &modes {
            check(stop)?;
            eprintln!(
                "rac-bench freshness: {}, run {run}/{}, {} ticks",
                mode.label, config.runs, config.ticks
            );
            let summary = one_run(&config, mode, period, run, &bins, stop)?;
            rows.push(FreshnessRow {
                mode: mode.label.into(),
                timing: mode.timing.into(),
                spin_us: mode.spin_us,
                plant_core: mode.plant_core,
                summary,
            });
        }
    }
    Ok(FreshnessReport {
        machine,
        config,
        rows,
    })
}

fn one_run(
    config: &FreshnessConfig,
    mode: &Mode,
    period: f64,
    run: u32,
    (plant_bin, controller_bin): &(PathBuf, PathBuf),
    stop: &AtomicBool,
) -> Result<DaemonSummary, BenchError> {
    let (timing, label) = (mode.timing, mode.label);
    let prefix = unique_prefix();
    let scenario = config.scenario.display().to_string();
    let tolerance = tolerance_periods(config.stall_tolerance_ms, period);
    let mut plant_args = vec!["--scenario".into(), scenario.clone(), "--prefix".into()];
    plant_args.push(prefix.clone());
    plant_args.extend(config.rt.flags(mode.plant_core, 10, false));
    let mut ctl_args = vec!["--scenario".into(), scenario, "--prefix".into(), prefix];
    ctl_args.extend(["--timing".into(), timing.into(), "--summary-json".into()]);
    // --duration counts ticks from 0: N ticks end after (N − 1) periods.
    let seconds = (config.ticks.saturating_sub(1)) as f64 * period;
    ctl_args.extend(["--duration".into(), format!("{seconds}")]);
    ctl_args.extend(config.rt.flags(config.core, 0, true));
    if mode.spin_us > 0 {
        ctl_args.extend(["--spin-us".into(), mode.spin_us.to_string()]);
    }
    if let Some(p) = tolerance {
        plant_args.extend(["--command-timeout-periods".into(), p.to_string()]);
        ctl_args.extend(["--max-state-age-periods".into(), p.to_string()]);
    }
    let log = |who: &str| {
        config
            .out
            .join(format!("freshness-{label}-{run}-{who}.log"))
    };
    let mut plant = Proc::spawn(
        "rac-plant",
        plant_bin,
        &plant_args,
        &log("plant"),
        Stdio::null(),
    )?;
    let mut controller = Proc::spawn(
        "rac-controller",
        controller_bin,
        &ctl_args,
        &log("controller"),
        Stdio::piped(),
    )?;
    let limit = Instant::now() + Duration::from_secs_f64(seconds + 30.0);
    let exit = loop {
        if let Some(e) = controller.poll() {
            break Some(e);
        }
        if stop.load(Ordering::Relaxed) || Instant::now() > limit {
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    controller.terminate();
    plant.terminate();
    check(stop)?;
    let stdout = controller.stdout();
    let failed = |why: String| {
        BenchError::Child(format!(
            "{label} run {run}: {why}\n{}\n{}",
            controller.log_tail(4),
            plant.log_tail(4)
        ))
    };
    match exit {
        Some(e) if e.success() => {}
        Some(e) => {
            return Err(failed(format!(
                "the controller exited with {}",
                e.describe()
            )));
        }
        None => return Err(failed("the controller did not finish".into())),
    }
    daemon_summary(&stdout).ok_or_else(|| failed("no summary line".into()))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

impl FreshnessReport {
    /// The human-readable report: every run, then the medians per mode.
    #[must_use]
    pub fn human(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "rac-bench freshness: does each tick step on the newest state?\n{}\n",
            self.machine.header()
        );
        let _ = writeln!(
            s,
            "settings: {} ticks per run, {} runs per mode (alternating); rac-controller on core {}, rac-plant\n          (real time) on core {}, {} (plant priority − 10); figures from the controller's --summary-json\n",
            c.ticks,
            c.runs,
            c.core,
            c.plant_core,
            c.rt.describe()
        );
        if let Some(r) = self.rows.iter().find(|r| r.spin_us > 0) {
            let _ = writeln!(
                s,
                "controller-spin: controller-clocked with --spin-us {}, rac-plant on core {}\n",
                r.spin_us, r.plant_core
            );
        }
        let _ = writeln!(
            s,
            "{:<20} {:>6} {:>5} {:>6} {:>7} {:>8} {:>6}   {:>28}   {:>18}",
            "timing",
            "ticks",
            "late",
            "reused",
            "skipped",
            "overruns",
            "stalls",
            "state→torque p50/p99/p99.9 µs",
            "state age p50/p99 µs"
        );
        let line = |label: &str, d: &DaemonSummary| {
            format!(
                "{label:<20} {:>6} {:>5} {:>6} {:>7} {:>8} {:>6}   {:>9.1} {:>8.1} {:>9.1}   {:>9.1} {:>8.1}\n",
                d.ticks,
                d.late_states,
                d.reused_states,
                d.skipped_states,
                d.overruns,
                d.host_stalls,
                d.state_to_torque_us.p50,
                d.state_to_torque_us.p99,
                d.state_to_torque_us.p999,
                d.state_age_us.p50,
                d.state_age_us.p99
            )
        };
        let mut modes: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !modes.contains(&r.mode.as_str()) {
                modes.push(&r.mode);
            }
        }
        for (i, r) in self.rows.iter().enumerate() {
            let run = i / modes.len() + 1;
            s.push_str(&line(&format!("{} #{run}", r.mode), &r.summary));
        }
        s.push_str("\nmedians over the runs\n");
        for mode in modes {
            let runs: Vec<&DaemonSummary> = self
                .rows
                .iter()
                .filter(|r| r.mode == mode)
                .map(|r| &r.summary)
                .collect();
            let m = |f: fn(&DaemonSummary) -> f64| median(runs.iter().map(|d| f(d)).collect());
            let _ = writeln!(
                s,
                "{:<20} {:>6.0} {:>5.0} {:>6.0} {:>7.0} {:>8.0} {:>6.0}   {:>9.1} {:>8.1} {:>9.1}   {:>9.1} {:>8.1}",
                mode,
                m(|d| d.ticks as f64),
                m(|d| d.late_states as f64),
                m(|d| d.reused_states as f64),
                m(|d| d.skipped_states as f64),
                m(|d| d.overruns as f64),
                m(|d| d.host_stalls as f64),
                m(|d| d.state_to_torque_us.p50),
                m(|d| d.state_to_torque_us.p99),
                m(|d| d.state_to_torque_us.p999),
                m(|d| d.state_age_us.p50),
                m(|d| d.state_age_us.p99),
            );
        }
        s
    }
}
