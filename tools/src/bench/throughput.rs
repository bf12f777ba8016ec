//! `throughput`: simulated seconds per wall-clock second of a lockstep run.

use super::*;

/// `rac-bench throughput` settings.
#[derive(Clone, Debug, Serialize)]
pub struct ThroughputConfig {
    /// Scenario file (absolute).
    pub scenario: PathBuf,
    /// Simulated seconds of the short run; the long one is twice as long.
    pub duration: f64,
    /// Runs of each length per placement.
    pub runs: u32,
    /// Placements (plant core, controller core).
    pub placements: Vec<Placement>,
    /// Real-time settings of both processes.
    pub rt: RtSettings,
    /// `--max-state-age-periods` passed to the controller (None: its default).
    pub max_state_age_periods: Option<u32>,
    /// Logs go here.
    pub out: PathBuf,
}

/// One lockstep run.
#[derive(Clone, Debug, Serialize)]
pub struct LockstepRun {
    /// Simulated seconds asked for.
    pub duration: f64,
    /// Ticks the controller made.
    pub ticks: u64,
    /// Ticks per wall second between the first and last telemetry seen (start-up excluded).
    pub tick_rate_hz: Option<f64>,
    /// Telemetry window [s].
    pub window_s: f64,
    /// Spawn of the plant → both exited [s].
    pub wall_s: f64,
    /// The plant's end and resource usage.
    pub plant: Exit,
    /// The controller's end and resource usage.
    pub controller: Exit,
}

/// One placement's throughput.
#[derive(Clone, Debug, Serialize)]
pub struct ThroughputPlacement {
    /// Where the two processes ran.
    pub placement: Placement,
    /// Every run, short and long alternating.
    pub runs: Vec<LockstepRun>,
    /// Median over the runs of simulated seconds per wall second (telemetry window).
    pub sim_per_wall: f64,
    /// From the difference of the long and short runs' medians (start-up cancels).
    pub difference: Difference,
}

/// Long run minus short run, per tick of the difference.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Difference {
    /// Simulated seconds per wall second.
    pub sim_per_wall: f64,
    /// Wall time per tick [µs].
    pub wall_us_per_tick: f64,
    /// Controller CPU (user + sys) per tick [µs].
    pub controller_cpu_us_per_tick: f64,
    /// Of which system [µs].
    pub controller_sys_us_per_tick: f64,
    /// Plant CPU (user + sys) per tick [µs].
    pub plant_cpu_us_per_tick: f64,
    /// Of which system [µs].
    pub plant_sys_us_per_tick: f64,
    /// Voluntary context switches per tick, both processes.
    pub switches_per_tick: f64,
}

/// The same closed loop in this process, no IPC.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct InProcessSpeed {
    /// `tools::closed_loop::run` (what `rac sim` runs): simulated s per wall s.
    pub closed_loop_sim_per_wall: f64,
    /// `Controller::step` per tick.
    pub controller_step: Stats,
    /// `SimulatedArm::advance` by one control period per tick.
    pub plant_advance: Stats,
    /// `SimulatedArm::measure` per tick.
    pub plant_measure: Stats,
    /// Simulated s per wall s if a tick cost only the mean of the three (no IPC at all).
    pub compute_bound_sim_per_wall: f64,
    /// Mean of step + advance + measure [µs].
    pub compute_us_per_tick: f64,
}

/// `rac-bench throughput` result.
#[derive(Clone, Debug, Serialize)]
pub struct ThroughputReport {
    /// The machine.
    pub machine: Machine,
    /// The settings.
    pub config: ThroughputConfig,
    /// Control period [s].
    pub period_s: f64,
    /// One per placement.
    pub placements: Vec<ThroughputPlacement>,
    /// The in-process comparison.
    pub in_process: InProcessSpeed,
}

/// Builds the throughput configuration.
///
/// # Errors
/// [`BenchError::Setup`] for a bad scenario or output directory.
#[expect(
    clippy::too_many_arguments,
    reason = "one argument per flag of the bench's command line"
)]
pub fn throughput_config(
    machine: &Machine,
    scenario: &Path,
    duration: f64,
    runs: u32,
    same_core: bool,
    cores: Option<(usize, usize)>,
    spin_us: u32,
    rt: RtSettings,
    stall_tolerance_ms: f64,
    out: &Path,
) -> Result<(ThroughputConfig, Scenario), BenchError> {
    let (path, s) = load_scenario(scenario)?;
    let mut placements = Placement::choose(machine, same_core, cores);
    // The spinning placement: each cross-core one again, both sides spinning.
    let spinning: Vec<Placement> = placements
        .iter()
        .filter(|p| spin_us > 0 && p.plant_side_core != p.controller_core)
        .map(|p| Placement { spin_us, ..*p })
        .collect();
    placements.extend(spinning);
    Ok((
        ThroughputConfig {
            scenario: path,
            duration,
            runs: runs.max(1),
            placements,
            rt,
            max_state_age_periods: tolerance_periods(stall_tolerance_ms, s.control_period()),
            out: out_dir(out)?,
        },
        s,
    ))
}

/// Lockstep runs of `duration` and 2·`duration` per placement, then the in-process loop.
///
/// # Errors
/// [`BenchError`] if a process cannot be started or a run fails.
pub fn throughput(
    machine: Machine,
    config: ThroughputConfig,
    scenario: &Scenario,
    stop: &Arc<AtomicBool>,
) -> Result<ThroughputReport, BenchError> {
    let bins = (sibling("rac-plant")?, sibling("rac-controller")?);
    let period = scenario.control_period();
    let helper = machine.cores().1;
    let mut placements = Vec::new();
    for &placement in &config.placements {
        let mut runs = Vec::new();
        for i in 0..config.runs {
            for d in [config.duration, 2.0 * config.duration] {
                check(stop)?;
                eprintln!(
                    "rac-bench throughput: {}, {d} s lockstep, run {}",
                    placement.label(),
                    i + 1
                );
                runs.push(lockstep_run(&config, placement, d, &bins, helper, stop)?);
            }
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let sim_per_wall = median(
            runs.iter()
                .filter_map(|r| r.tick_rate_hz.map(|h| h * period))
                .collect(),
        );
        let of_len = |long: bool, f: &dyn Fn(&LockstepRun) -> f64| {
            median(
                runs.iter()
                    .filter(|r| (r.duration > config.duration * 1.5) == long)
                    .map(f)
                    .collect(),
            )
        };
        let diff = |f: &dyn Fn(&LockstepRun) -> f64| of_len(true, f) - of_len(false, f);
        let ticks = diff(&|r| r.ticks as f64);
        let wall = diff(&|r| r.controller.wall_s.max(r.plant.wall_s));
        let per_tick = |x: f64| x / ticks * 1e6;
        let difference = Difference {
            sim_per_wall: ticks * period / wall,
            wall_us_per_tick: per_tick(wall),
            controller_cpu_us_per_tick: per_tick(diff(&|r| r.controller.cpu_s())),
            controller_sys_us_per_tick: per_tick(diff(&|r| r.controller.sys_s)),
            plant_cpu_us_per_tick: per_tick(diff(&|r| r.plant.cpu_s())),
            plant_sys_us_per_tick: per_tick(diff(&|r| r.plant.sys_s)),
            switches_per_tick: diff(&|r| {
                (r.controller.voluntary_switches + r.plant.voluntary_switches) as f64
            }) / ticks,
        };
        placements.push(ThroughputPlacement {
            placement,
            runs,
            sim_per_wall,
            difference,
        });
    }
    check(stop)?;
    eprintln!("rac-bench throughput: in-process closed loop");
    let core = config.placements.first().map(|p| p.controller_core);
    let in_process = {
        let (scenario, duration, runs) = (scenario.clone(), config.duration, config.runs);
        std::thread::Builder::new()
            .name("rac-bench-inproc".into())
            .spawn(move || {
                let _pin = pin_helper(core);
                in_process(&scenario, duration, runs)
            })
            .map_err(|e| BenchError::Setup(format!("thread: {e}")))?
            .join()
            .map_err(|_| BenchError::Setup("the in-process run panicked".into()))??
    };
    Ok(ThroughputReport {
        machine,
        config,
        period_s: period,
        placements,
        in_process,
    })
}

fn lockstep_run(
    config: &ThroughputConfig,
    placement: Placement,
    duration: f64,
    (plant_bin, controller_bin): &(PathBuf, PathBuf),
    helper: Option<usize>,
    stop: &Arc<AtomicBool>,
) -> Result<LockstepRun, BenchError> {
    let prefix = unique_prefix();
    let common = vec![
        "--scenario".to_owned(),
        config.scenario.display().to_string(),
        "--prefix".into(),
        prefix.clone(),
        "--duration".into(),
        duration.to_string(),
    ];
    let mut plant_args = common.clone();
    plant_args.push("--lockstep".into());
    if placement.spin_us > 0 {
        plant_args.extend(["--spin-us".into(), placement.spin_us.to_string()]);
    }
    plant_args.extend(config.rt.flags(placement.plant_side_core, 0, false));
    let mut ctl_args = common;
    ctl_args.extend([
        "--timing".into(),
        "lockstep".into(),
        "--summary-json".into(),
    ]);
    ctl_args.extend(config.rt.flags(placement.controller_core, 0, true));
    if placement.spin_us > 0 {
        ctl_args.extend(["--spin-us".into(), placement.spin_us.to_string()]);
    }
    if let Some(p) = config.max_state_age_periods {
        ctl_args.extend(["--max-state-age-periods".into(), p.to_string()]);
    }
    let tag = format!(
        "{}-{}-{duration}s",
        placement.plant_side_core, placement.controller_core
    );
    let tag = format!("{tag}-spin{}", placement.spin_us);
    let spawned = Instant::now();
    let mut plant = Proc::spawn(
        "rac-plant",
        plant_bin,
        &plant_args,
        &config.out.join(format!("throughput-plant-{tag}.log")),
        Stdio::null(),
    )?;
    let mut controller = Proc::spawn(
        "rac-controller",
        controller_bin,
        &ctl_args,
        &config.out.join(format!("throughput-controller-{tag}.log")),
        Stdio::piped(),
    )?;
    let done = Arc::new(AtomicBool::new(false));
    let watcher = {
        let (done, prefix) = (Arc::clone(&done), prefix.clone());
        std::thread::Builder::new()
            .name("rac-bench-telemetry".into())
            .spawn(move || {
                let _pin = pin_helper(helper);
                telemetry_span(&prefix, &done)
            })
            .map_err(|e| BenchError::Setup(format!("thread: {e}")))?
    };
    let timeout = Duration::from_secs_f64(60.0 + duration * 10.0);
    let (ctl_exit, plant_exit) = loop {
        check(stop)?;
        if spawned.elapsed() > timeout {
            return Err(BenchError::Child(format!(
                "the lockstep run did not end within {} s\n{}",
                timeout.as_secs(),
                controller.log_tail(4)
            )));
        }
        match (controller.poll(), plant.poll()) {
            (Some(c), Some(p)) => break (c, p),
            (Some(c), None) if c.code != Some(0) => break (c, plant.terminate()),
            (None, Some(p)) if p.code != Some(0) => break (controller.terminate(), p),
            _ => {}
        }
        std::thread::sleep(Duration::from_micros(500));
    };
    let wall_s = spawned.elapsed().as_secs_f64();
    done.store(true, Ordering::Relaxed);
    let span = watcher
        .join()
        .map_err(|_| BenchError::Setup("the telemetry thread panicked".into()))??;
    if ctl_exit.code != Some(0) || plant_exit.code != Some(0) {
        return Err(BenchError::Child(format!(
            "lockstep run failed: controller {}, plant {}\n{}\n{}",
            ctl_exit.describe(),
            plant_exit.describe(),
            controller.log_tail(4),
            plant.log_tail(4)
        )));
    }
    let ticks = daemon_summary(&controller.stdout()).map_or(0, |s| s.ticks);
    let (tick_rate_hz, window_s) = match span {
        Some(((k0, t0), (k1, t1))) if t1 > t0 && k1 > k0 => {
            let w = (t1 - t0) as f64 * 1e-9;
            (Some((k1 - k0) as f64 / w), w)
        }
        _ => (None, 0.0),
    };
    Ok(LockstepRun {
        duration,
        ticks,
        tick_rate_hz,
        window_s,
        wall_s,
        plant: plant_exit,
        controller: ctl_exit,
    })
}

type Span = Option<((u64, u64), (u64, u64))>;

/// The first and last (ticks, timestamp) of the controller's telemetry until `done`.
fn telemetry_span(prefix: &str, done: &AtomicBool) -> Result<Span, BenchError> {
    let names = ServiceNames::new(prefix).map_err(|e| BenchError::Setup(e.to_string()))?;
    let mut ports = MonitorPorts::new(&names, &namespace()?)?;
    let (mut first, mut last) = (None, None);
    while !done.load(Ordering::Relaxed) {
        let _ = ports.open_missing();
        while let Some(t) = ports.telemetry()? {
            if t.ticks > 0 {
                first.get_or_insert((t.ticks, t.timestamp_ns));
                last = Some((t.ticks, t.timestamp_ns));
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(first.zip(last))
}

/// `runs` runs of `tools::closed_loop::run` (median speed), then `runs` timed loops.
fn in_process(s: &Scenario, duration: f64, runs: u32) -> Result<InProcessSpeed, BenchError> {
    let mut scenario = s.clone();
    scenario.run.duration = Some(duration);
    let mut speeds = Vec::new();
    for _ in 0..runs.max(1) {
        let t0 = Instant::now();
        let log =
            crate::closed_loop::run(&scenario).map_err(|e| BenchError::Setup(e.to_string()))?;
        let wall = t0.elapsed().as_secs_f64();
        speeds.push(log.rows.len() as f64 * scenario.control_period() / wall);
    }
    speeds.sort_by(f64::total_cmp);
    let closed_loop_sim_per_wall = speeds[speeds.len() / 2];
    model::with_dof!(
        scenario.chain.dof(),
        timed_loop(&scenario, duration, runs.max(1), closed_loop_sim_per_wall),
        otherwise Err(BenchError::Setup("joint count".into()))
    )
}

/// The closed loop with each phase timed: step, advance, measure.
fn timed_loop<const N: usize>(
    s: &Scenario,
    duration: f64,
    runs: u32,
    closed_loop_sim_per_wall: f64,
) -> Result<InProcessSpeed, BenchError> {
    let period = s.control_period();
    let ticks = (duration / period).round() as u64 + 1;
    let (mut step, mut advance, mut measure) = (histogram(), histogram(), histogram());
    let mut total_ns = 0u64;
    let setup = |e: scenario::ConfigError| BenchError::Setup(e.to_string());
    for _ in 0..runs {
        let chain = s.chain::<N>().map_err(setup)?;
        let settings = controller::scenario::settings(s, &chain).map_err(setup)?;
        let mut arm = SimulatedArm::<N>::from_scenario(s).map_err(setup)?;
        let mut ctl = Controller::new(chain, settings);
        timed_run(
            &mut ctl,
            &mut arm,
            period,
            ticks,
            [&mut measure, &mut step, &mut advance],
            &mut total_ns,
        )?;
    }
    let mean_us = total_ns as f64 / (ticks * u64::from(runs)) as f64 / 1e3;
    Ok(InProcessSpeed {
        closed_loop_sim_per_wall,
        controller_step: Stats::of(&step),
        plant_advance: Stats::of(&advance),
        plant_measure: Stats::of(&measure),
        compute_bound_sim_per_wall: period / (mean_us * 1e-6),
        compute_us_per_tick: mean_us,
    })
}

fn timed_run<const N: usize>(
    ctl: &mut Controller<N>,
    arm: &mut SimulatedArm<N>,
    period: f64,
    ticks: u64,
    [measure, step, advance]: [&mut Histogram<u64>; 3],
    total_ns: &mut u64,
) -> Result<(), BenchError> {
    for k in 0..ticks {
        let a = monotonic_ns();
        let state = arm.measure();
        let b = monotonic_ns();
        let command = ctl
            .step(&state, k as f64 * period)
            .map_err(|f| BenchError::Setup(format!("control fault in-process: {f}")))?;
        let c = monotonic_ns();
        arm.advance(&command.tau, period)
            .map_err(|e| BenchError::Setup(format!("simulation failed: {e}")))?;
        let d = monotonic_ns();
        measure.saturating_record((b - a).max(1));
        step.saturating_record((c - b).max(1));
        advance.saturating_record((d - c).max(1));
        *total_ns += d - a;
    }
    Ok(())
}

impl ThroughputReport {
    /// The human-readable report.
    #[must_use]
    pub fn human(&self) -> String {
        let mut s = self.human_settings();
        self.human_placements(&mut s);
        self.human_in_process(&mut s);
        self.human_breakdown(&mut s);
        self.human_bound(&mut s);
        s
    }

    fn human_settings(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "rac-bench throughput: lockstep plant + controller, simulated seconds per wall-clock second\n{}\n",
            self.machine.header()
        );
        let _ = writeln!(
            s,
            "settings: rac-plant --lockstep + rac-controller --timing lockstep on {} (T = {} ms),\n          {} runs each of {} s and {} s simulated per placement; {}{}\n          rate = Δticks/Δt between the first and last telemetry seen (controller's clock: start-up excluded);\n          difference = (long − short) medians of wall time, CPU time (wait4 rusage: user + sys exact,\n          the sys share tick-sampled, so noisy on runs this short) and ticks",
            c.scenario.display(),
            self.period_s * 1e3,
            c.runs,
            c.duration,
            2.0 * c.duration,
            c.rt.describe(),
            c.max_state_age_periods
                .map_or_else(String::new, |p| format!(
                    "; controller --max-state-age-periods {p}"
                )),
        );
        s
    }

    /// Width of the placement column: its longest label.
    fn label_width(&self) -> usize {
        self.placements
            .iter()
            .map(|p| p.placement.label().chars().count() + 2)
            .fold(22, usize::max)
    }

    fn human_placements(&self, s: &mut String) {
        let w = self.label_width();
        let _ = writeln!(
            *s,
            "\n{:<w$}{:>14}{:>14}{:>14}{:>18}{:>20}{:>15}",
            "placement [plant, ctl]",
            "sim-s/wall-s",
            "(difference)",
            "wall µs/tick",
            "ctl CPU µs (sys)",
            "plant CPU µs (sys)",
            "switches/tick"
        );
        for p in &self.placements {
            let d = &p.difference;
            let cpu = |all: f64, sys: f64| format!("{all:.1} ({sys:.1})");
            let _ = writeln!(
                *s,
                "{:<w$}{:>14.1}{:>14.1}{:>14.1}{:>18}{:>20}{:>15.2}",
                p.placement.label(),
                p.sim_per_wall,
                d.sim_per_wall,
                d.wall_us_per_tick,
                cpu(d.controller_cpu_us_per_tick, d.controller_sys_us_per_tick),
                cpu(d.plant_cpu_us_per_tick, d.plant_sys_us_per_tick),
                d.switches_per_tick
            );
        }
        let _ = writeln!(
            *s,
            "\nruns (sim-s/wall-s from telemetry; spawn → both exited wall time)"
        );
        for p in &self.placements {
            let list: Vec<String> = p
                .runs
                .iter()
                .map(|r| {
                    format!(
                        "{}s: {} ({:.2} s)",
                        r.duration,
                        r.tick_rate_hz
                            .map_or_else(|| "—".into(), |h| format!("{:.1}", h * self.period_s)),
                        r.wall_s
                    )
                })
                .collect();
            let _ = writeln!(*s, "  {:<w$} {}", p.placement.label(), list.join(", "));
        }
    }

    fn human_in_process(&self, s: &mut String) {
        let c = &self.config;
        let ip = &self.in_process;
        let _ = writeln!(
            *s,
            "\nin process (no IPC, pinned to core {}):\n  tools::closed_loop::run (rac sim)   {:.1} sim-s/wall-s",
            c.placements.first().map_or(0, |p| p.controller_core),
            ip.closed_loop_sim_per_wall
        );
        s.push_str(&table_header("  per tick (µs)", "count", "     mean"));
        let mean = |x: &Stats| format!("{:>9.1}", x.mean_us);
        s.push_str(&row(
            "  Controller::step",
            &ip.controller_step,
            &mean(&ip.controller_step),
        ));
        s.push_str(&row(
            "  SimulatedArm::advance (T)",
            &ip.plant_advance,
            &mean(&ip.plant_advance),
        ));
        s.push_str(&row(
            "  SimulatedArm::measure",
            &ip.plant_measure,
            &mean(&ip.plant_measure),
        ));
        let _ = writeln!(
            *s,
            "  compute alone: {:.1} µs/tick mean → at most {:.1} sim-s/wall-s without any IPC",
            ip.compute_us_per_tick, ip.compute_bound_sim_per_wall
        );
    }

    fn human_breakdown(&self, s: &mut String) {
        let ip = &self.in_process;
        let w = self.label_width();
        let _ = writeln!(
            *s,
            "\nwhere a lockstep tick's wall time goes (µs, from the differences; in-process means beside)"
        );
        for p in &self.placements {
            let d = &p.difference;
            let _ = writeln!(
                *s,
                "  {:<w$} {:.1} = plant {:.1} (physics {:.1} + protocol/IPC {:.1}) + controller {:.1} (step {:.1} + daemon/IPC {:.1}) {}",
                p.placement.label(),
                d.wall_us_per_tick,
                d.plant_cpu_us_per_tick,
                ip.plant_advance.mean_us + ip.plant_measure.mean_us,
                d.plant_cpu_us_per_tick - ip.plant_advance.mean_us - ip.plant_measure.mean_us,
                d.controller_cpu_us_per_tick,
                ip.controller_step.mean_us,
                d.controller_cpu_us_per_tick - ip.controller_step.mean_us,
                idle_or_overlap(
                    d.wall_us_per_tick - d.plant_cpu_us_per_tick - d.controller_cpu_us_per_tick
                )
            );
        }
    }

    /// The best placement beside the in-process loop, its bound without IPC.
    fn human_bound(&self, s: &mut String) {
        let ip = &self.in_process;
        let Some(best) = self
            .placements
            .iter()
            .max_by(|a, b| a.sim_per_wall.total_cmp(&b.sim_per_wall))
        else {
            return;
        };
        let _ = writeln!(
            *s,
            "\nbest lockstep placement: {} at {:.1} sim-s/wall-s, {:.0} % of the in-process loop's {:.1} \
             (the same loop without IPC);\nthe plant's physics alone ({:.1} µs/tick in process) caps \
             even that at about {:.0}",
            best.placement.label(),
            best.sim_per_wall,
            100.0 * best.sim_per_wall / ip.closed_loop_sim_per_wall,
            ip.closed_loop_sim_per_wall,
            ip.plant_advance.mean_us,
            self.period_s / (ip.plant_advance.mean_us * 1e-6)
        );
    }
}

/// The rest of a tick's wall time beyond both processes' CPU time [µs]: time neither ran
/// (waking each other), or, negative, time both ran at once (both spinning).
fn idle_or_overlap(rest_us: f64) -> String {
    if rest_us >= 0.0 {
        format!("+ neither running {rest_us:.1}")
    } else {
        format!("− both running at once {:.1}", -rest_us)
    }
}
