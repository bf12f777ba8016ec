//! `roundtrip`: the state → torque → state round trip against the real controller in
//! lockstep, and in the same run the bare iceoryx2 round trip it stands on (`bare`).

use super::bare::{bare_run, bare_runs};
use super::*;

/// `rac-bench roundtrip` settings.
#[derive(Clone, Debug, Serialize)]
pub struct RoundtripConfig {
    /// Scenario file (absolute).
    pub scenario: PathBuf,
    /// Measured round trips per placement.
    pub iterations: u64,
    /// Round trips before measuring (discarded).
    pub warmup: u64,
    /// Placements to measure.
    pub placements: Vec<Placement>,
    /// Real-time settings of this process's thread and the controller.
    pub rt: RtSettings,
    /// `--max-state-age-periods` passed to the controller (None: its default).
    pub max_state_age_periods: Option<u32>,
    /// Logs go here.
    pub out: PathBuf,
}

/// One placement's round trips.
#[derive(Clone, Debug, Serialize)]
pub struct RoundtripRun {
    /// Where the two threads ran.
    pub placement: Placement,
    /// t1 − t0 per iteration.
    pub round_trip: Stats,
    /// The controller's own view of the same run (compute and state → torque).
    pub controller: Option<DaemonSummary>,
    /// Real-time settings this process could not apply.
    pub shortfalls: Vec<String>,
    /// How the controller ended.
    pub controller_exit: Exit,
}

/// `rac-bench roundtrip` result.
#[derive(Clone, Debug, Serialize)]
pub struct RoundtripReport {
    /// The machine.
    pub machine: Machine,
    /// The settings.
    pub config: RoundtripConfig,
    /// One per placement.
    pub runs: Vec<RoundtripRun>,
    /// The bare iceoryx2 round trips of the same placements, measured after them.
    pub bare: Vec<BareRun>,
}

/// Builds the roundtrip configuration from the command-line values.
///
/// # Errors
/// [`BenchError::Setup`] for a bad scenario or output directory.
#[expect(
    clippy::too_many_arguments,
    reason = "one argument per flag of the bench's command line"
)]
pub fn roundtrip_config(
    machine: &Machine,
    scenario: &Path,
    iterations: u64,
    warmup: u64,
    same_core: bool,
    cores: Option<(usize, usize)>,
    rt: RtSettings,
    stall_tolerance_ms: f64,
    out: &Path,
) -> Result<(RoundtripConfig, Scenario), BenchError> {
    let (path, s) = load_scenario(scenario)?;
    Ok((
        RoundtripConfig {
            scenario: path,
            iterations,
            warmup,
            placements: Placement::choose(machine, same_core, cores),
            rt,
            max_state_age_periods: tolerance_periods(stall_tolerance_ms, s.control_period()),
            out: out_dir(out)?,
        },
        s,
    ))
}

/// Lockstep ping-pong against the real controller, once per placement.
///
/// # Errors
/// [`BenchError`] if the controller cannot be started, refuses the handshake, faults or
/// stops answering.
pub fn roundtrip(
    machine: Machine,
    config: RoundtripConfig,
    scenario: &Scenario,
    stop: &Arc<AtomicBool>,
) -> Result<RoundtripReport, BenchError> {
    let controller_bin = sibling("rac-controller")?;
    let mut runs = Vec::new();
    for placement in &config.placements {
        check(stop)?;
        runs.push(roundtrip_run(
            &config,
            scenario,
            *placement,
            &controller_bin,
            stop,
        )?);
    }
    let mut bare = Vec::new();
    for (wait, placement) in bare_runs(&config.placements) {
        check(stop)?;
        bare.push(bare_run(&config, wait, placement, stop)?);
    }
    Ok(RoundtripReport {
        machine,
        config,
        runs,
        bare,
    })
}

fn roundtrip_run(
    config: &RoundtripConfig,
    scenario: &Scenario,
    placement: Placement,
    controller_bin: &Path,
    stop: &Arc<AtomicBool>,
) -> Result<RoundtripRun, BenchError> {
    let prefix = unique_prefix();
    let mut args = vec![
        "--scenario".to_owned(),
        config.scenario.display().to_string(),
        "--prefix".into(),
        prefix.clone(),
        "--timing".into(),
        "lockstep".into(),
        "--summary-json".into(),
    ];
    args.extend(config.rt.flags(placement.controller_core, 0, true));
    if let Some(p) = config.max_state_age_periods {
        args.extend(["--max-state-age-periods".into(), p.to_string()]);
    }
    let log = config.out.join(format!(
        "roundtrip-controller-{}-{}.log",
        placement.plant_side_core, placement.controller_core
    ));
    let mut controller = Proc::spawn(
        "rac-controller",
        controller_bin,
        &args,
        &log,
        Stdio::piped(),
    )?;

    // The ping-pong thread: its own ports (not `Send`), pinned, SCHED_FIFO. It hands its
    // result over and keeps its ports (the controller's peer) until the controller is
    // stopped, so that the controller ends on the signal, not on a vanished plant.
    let (abort, release) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicBool::new(false)),
    );
    let (done, result) = std::sync::mpsc::channel();
    let thread = {
        let (scenario, abort, stop) = (scenario.clone(), Arc::clone(&abort), Arc::clone(stop));
        let release = Arc::clone(&release);
        let (iterations, warmup) = (config.iterations, config.warmup);
        let rt = config.rt.options(Some(placement.plant_side_core));
        std::thread::Builder::new()
            .name("rac-bench-rtt".into())
            .spawn(move || {
                let ctx = PingPong {
                    scenario: &scenario,
                    prefix: &prefix,
                    iterations,
                    warmup,
                    rt,
                    abort: &abort,
                    stop: &stop,
                };
                ping_pong(&ctx, &done, &release);
            })
            .map_err(|e| BenchError::Setup(format!("thread: {e}")))?
    };
    // Watch the controller while the thread works: if it ends, the thread gives up.
    let result = loop {
        match result.recv_timeout(Duration::from_millis(10)) {
            Ok(r) => break r,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if controller.poll().is_some() || stop.load(Ordering::Relaxed) {
                    abort.store(true, Ordering::Relaxed);
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                break Err(BenchError::Setup("the ping-pong thread panicked".into()));
            }
        }
    };
    let exited_early = controller.poll();
    let controller_exit = controller.terminate();
    release.store(true, Ordering::Relaxed);
    let _ = thread.join();
    check(stop)?;
    let (round_trip, shortfalls) = result.map_err(|e| match exited_early {
        Some(x) => BenchError::Child(format!(
            "{e}; the controller stopped with {}: {}",
            x.describe(),
            controller.log_tail(4)
        )),
        None => e,
    })?;
    Ok(RoundtripRun {
        placement,
        round_trip,
        controller: daemon_summary(&controller.stdout()),
        shortfalls,
        controller_exit,
    })
}

struct PingPong<'a> {
    scenario: &'a Scenario,
    prefix: &'a str,
    iterations: u64,
    warmup: u64,
    rt: RtOptions,
    abort: &'a AtomicBool,
    stop: &'a AtomicBool,
}

type PingPongResult = Result<(Stats, Vec<String>), BenchError>;

/// The plant side of the ping-pong, on its own thread: sends the result to `done`, then
/// keeps the ports open until `release`.
fn ping_pong(
    ctx: &PingPong<'_>,
    done: &std::sync::mpsc::Sender<PingPongResult>,
    release: &AtomicBool,
) {
    let mut ports = None;
    let dof = ctx.scenario.chain.dof();
    let result = model::with_dof!(
        dof,
        ping_pong_n(ctx, &mut ports),
        otherwise Err(BenchError::Setup(format!("{dof} joints")))
    );
    let _ = done.send(result);
    while !release.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(ports);
}

/// Handshake, warm-up, measurement; the ports are left in `slot`.
fn ping_pong_n<const N: usize>(
    ctx: &PingPong<'_>,
    slot: &mut Option<PlantPorts>,
) -> PingPongResult {
    let s = ctx.scenario;
    let driver = SimDriver::<N>::from_scenario(s, DEFAULT_STIFFNESS, DEFAULT_DAMPING_RATIO)
        .map_err(|e| BenchError::Setup(e.to_string()))?;
    let instance = (monotonic_ns() ^ (u64::from(std::process::id()) << 40)).max(1);
    let description = plant::endpoint::describe(
        plant::driver::Driver::info(&driver),
        s.control.rate_hz,
        instance,
    )
    .map_err(|e| BenchError::Setup(e.to_string()))?;
    let names = ServiceNames::new(ctx.prefix).map_err(|e| BenchError::Setup(e.to_string()))?;
    let ports = slot.insert(PlantPorts::open(&names, &namespace()?)?);
    ports.publish_description(&description)?;

    let period_ns = (s.control_period() * 1e9).round() as u64;
    let mut state = JointState::zeroed();
    state.plant_instance = instance;
    state.joint_count = N as u32;
    state.q[..N].copy_from_slice(&s.initial.q[..N]);
    state.status = StatusFlags::SIMULATED | StatusFlags::LOCKSTEP;
    // The session protocol (RUNTIME.md, section 5) as an honest plant plays it: the first
    // command claiming the offered token opens the session in the next state, which names
    // the claim's publisher as the holder.
    state.session_offer = instance.rotate_left(17) | 1;
    let gone = || ctx.abort.load(Ordering::Relaxed) || ctx.stop.load(Ordering::Relaxed);

    // Handshake: state 1 every 10 ms (and the description's connections) until answered.
    state.sequence = 1;
    let give_up = monotonic_ns() + 10_000_000_000;
    loop {
        if gone() || monotonic_ns() > give_up {
            return Err(BenchError::Child(
                "the controller did not answer the first state within 10 s".into(),
            ));
        }
        state.timestamp_ns = monotonic_ns();
        ports.send_state(&state)?;
        if answer_of(ports, 1, monotonic_ns() + 10_000_000)?.is_some() {
            break;
        }
    }

    // Set up the real-time treatment only now (mlockall locks what the set-up allocated).
    let (_guard, shortfalls) = rt::thread::apply(&ctx.rt);
    let mut h = histogram();
    let total = ctx.warmup + ctx.iterations;
    for i in 0..total {
        if gone() {
            return Err(BenchError::Child(format!(
                "stopped after {i} of {total} round trips"
            )));
        }
        let k = i + 2;
        state.sequence = k;
        state.plant_time_ns = (k - 1) * period_ns;
        let t0 = monotonic_ns();
        state.timestamp_ns = t0;
        ports.send_state(&state)?;
        let mut answer = None;
        while answer.is_none() && !gone() {
            answer = answer_of(ports, k, monotonic_ns() + 100_000_000)?;
        }
        let t1 = monotonic_ns();
        let Some((command, publisher)) = answer else {
            continue;
        };
        if state.session == 0
            && command.session == state.session_offer
            && command.requests_leave_safe_state()
        {
            // The session opens for the claim's publisher, echoed in every state.
            (state.session, state.session_offer) = (command.session, 0);
            state.set_session_holder(publisher);
        }
        state.last_command_sequence = command.sequence;
        if command.mode() != Ok(Mode::Torque) {
            return Err(BenchError::Child(format!(
                "the controller answered state {k} with mode {:?} (a control fault)",
                command.mode()
            )));
        }
        if i >= ctx.warmup {
            h.saturating_record(t1 - t0);
        }
    }
    Ok((
        Stats::of(&h),
        shortfalls.iter().map(ToString::to_string).collect(),
    ))
}

impl RoundtripReport {
    /// The human-readable report.
    #[must_use]
    pub fn human(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "rac-bench roundtrip: state → torque → next state, lockstep ping-pong over iceoryx2\n{}\n",
            self.machine.header()
        );
        let _ = writeln!(
            s,
            "settings: {} measured round trips after {} warm-up ones per placement; {}\n          this process plays the plant (Baxter's q0 held still, description handshake) against\n          rac-controller --timing lockstep --scenario {}{}\n          wait: ppoll on the torque_command/event listener, then its try_wait; t0 before send+notify of state k,\n          t1 after receiving the command answering k\n          bare: two threads of this process, JointState out and TorqueCommand back over iceoryx2 alone, waiting\n          on iceoryx2's Listener::timed_wait (events) or polling the subscriber (busy-poll)",
            c.iterations,
            c.warmup,
            c.rt.describe(),
            c.scenario.display(),
            c.max_state_age_periods.map_or_else(String::new, |p| format!(
                " --max-state-age-periods {p}\n          (so a host stall is measured instead of ending the run with StaleState)"
            ))
        );
        s.push('\n');
        s.push_str(&table_header("round trip (µs)", "count", ""));
        for r in &self.runs {
            let label = format!("{} [bench, ctl]", r.placement.label());
            s.push_str(&row(&label, &r.round_trip, ""));
        }
        for b in &self.bare {
            let wait = match b.wait {
                BareWait::Events => "events",
                BareWait::BusyPoll => "busy-poll",
            };
            let label = format!("bare {wait}, {}", b.placement.label());
            s.push_str(&row(&label, &b.round_trip, ""));
        }
        let ratios: Vec<String> = self
            .runs
            .iter()
            .filter_map(|r| {
                let b = self
                    .bare
                    .iter()
                    .find(|b| b.wait == BareWait::Events && b.placement == r.placement)?;
                Some(format!(
                    "{} {:.2}",
                    r.placement.label(),
                    r.round_trip.p50_us / b.round_trip.p50_us
                ))
            })
            .collect();
        if !ratios.is_empty() {
            let _ = writeln!(
                s,
                "p50 of the project's round trip over the bare one with events: {}",
                ratios.join(", ")
            );
        }
        let _ = writeln!(
            s,
            "\nthe controller's view of the same runs (its histograms, µs: p50 / p99 / max)"
        );
        for r in &self.runs {
            match &r.controller {
                Some(d) => {
                    let _ = writeln!(
                        s,
                        "  {:<26} compute {:.1} / {:.1} / {:.1}; state → torque {:.1} / {:.1} / {:.1}; ticks {}; stop {}",
                        r.placement.label(),
                        d.compute_us.p50,
                        d.compute_us.p99,
                        d.compute_us.max,
                        d.state_to_torque_us.p50,
                        d.state_to_torque_us.p99,
                        d.state_to_torque_us.max,
                        d.ticks,
                        d.stop
                    );
                }
                None => {
                    let _ = writeln!(
                        s,
                        "  {:<26} no summary ({})",
                        r.placement.label(),
                        r.controller_exit.describe()
                    );
                }
            }
            for f in &r.shortfalls {
                let _ = writeln!(s, "  warning: real-time setting not applied: {f}");
            }
        }
        s
    }
}

// ---------------------------------------------------------------------------------------
// wakeup
// ---------------------------------------------------------------------------------------
