//! `stream`: how closely a streamed setpoint is followed. `rac-plant` and an idle
//! `rac-controller` in real time, recording MCAP; the real `rac teleop --circle` streams a
//! circle at `--rate` with `--jitter` of random sender delay. From the recording: the
//! setpoint → first tick that uses it (each applied setpoint's sender stamp to the tick's
//! wake-up, as the loop records it), and the tracking lag of the reference and of the
//! measured tip (how long ago the stream was where they are: the nearest point of the
//! applied setpoints' path, on their senders' stamps), over the ticks after the first
//! second. `tools/tests/teleop.rs` checks the behaviour; this measures it.

use super::*;
use nalgebra::Vector3;
use record::mcap::Recorded;

/// `rac-bench stream` settings.
#[derive(Clone, Debug, Serialize)]
pub struct StreamConfig {
    /// Scenario file (absolute): one that starts idle and accepts goals.
    pub scenario: PathBuf,
    /// Seconds streamed.
    pub seconds: f64,
    /// Setpoint rate [Hz].
    pub rate_hz: f64,
    /// Largest random delay of a send [s].
    pub jitter_s: f64,
    /// The circle's radius [m] and period [s].
    pub circle: [f64; 2],
    /// The stream's limits as `rac teleop` takes them (`--max-vel`, `--max-acc`,
    /// `--max-jerk`).
    pub limits: [String; 3],
    /// Stall tolerance [ms] (0: the daemon's and the plant's defaults).
    pub stall_tolerance_ms: f64,
    /// Logs and the recording go here.
    pub out: PathBuf,
}

/// `rac-bench stream` result.
#[derive(Clone, Debug, Serialize)]
pub struct StreamReport {
    /// The machine.
    pub machine: Machine,
    /// The settings.
    pub config: StreamConfig,
    /// Setpoints `rac teleop` sent (from its summary line) and the loop applied.
    pub sent: Option<u64>,
    /// Setpoints the loop applied (a tick applies the newest of those that reached it).
    pub applied: u64,
    /// Setpoint → first tick that uses it [µs].
    pub latency: Stats,
    /// Reference lag [µs] (negative values, a reference ahead, count as 0).
    pub reference_lag: Stats,
    /// Measured tip lag [µs], likewise.
    pub tip_lag: Stats,
    /// The control period [µs], for scale.
    pub period_us: f64,
}

/// Builds the configuration.
///
/// # Errors
/// [`BenchError::Setup`] for a bad scenario, output directory or numbers.
#[expect(
    clippy::too_many_arguments,
    reason = "one per flag of `rac-bench stream`"
)]
pub fn stream_config(
    scenario: &Path,
    seconds: f64,
    rate_hz: f64,
    jitter_s: f64,
    circle: [f64; 2],
    limits: [String; 3],
    stall_tolerance_ms: f64,
    out: &Path,
) -> Result<(StreamConfig, Scenario), BenchError> {
    let (path, s) = load_scenario(scenario)?;
    if !(seconds.is_finite() && seconds > 1.0) {
        return Err(BenchError::Setup(format!(
            "--seconds: expected more than 1 s (the first second is not measured), got {seconds}"
        )));
    }
    Ok((
        StreamConfig {
            scenario: path,
            seconds,
            rate_hz,
            jitter_s,
            circle,
            limits,
            stall_tolerance_ms,
            out: out_dir(out)?,
        },
        s,
    ))
}

/// Runs the plant, the controller and `rac teleop` once and measures the recording.
///
/// # Errors
/// [`BenchError`] if a process cannot be started or fails, or the recording is unreadable.
pub fn stream(
    machine: Machine,
    config: StreamConfig,
    scenario: &Scenario,
    stop: &Arc<AtomicBool>,
) -> Result<StreamReport, BenchError> {
    let (plant_bin, controller_bin, rac) = (
        sibling("rac-plant")?,
        sibling("rac-controller")?,
        sibling("rac")?,
    );
    let period = 1.0 / scenario.control.rate_hz;
    let prefix = unique_prefix();
    let path = config.scenario.display().to_string();
    let record = config.out.join("stream.mcap");
    let tolerance = tolerance_periods(config.stall_tolerance_ms, period);
    let mut plant_args: Vec<String> = vec!["--scenario".into(), path.clone(), "--prefix".into()];
    plant_args.push(prefix.clone());
    // The stream starts once the loop runs (`rac teleop --connect` waits for the services,
    // a goal before the first tick is refused): 3 s of hold first, 1 s after.
    let seconds = config.seconds + 4.0;
    let mut ctl_args: Vec<String> = vec!["--scenario".into(), path, "--prefix".into()];
    ctl_args.extend([prefix.clone(), "--duration".into(), seconds.to_string()]);
    ctl_args.extend(["--record".into(), record.display().to_string()]);
    if let Some(p) = tolerance {
        plant_args.extend(["--command-timeout-periods".into(), p.to_string()]);
        ctl_args.extend(["--max-state-age-periods".into(), p.to_string()]);
    }
    let log = |who: &str| config.out.join(format!("stream-{who}.log"));
    let mut plant = Proc::spawn(
        "rac-plant",
        &plant_bin,
        &plant_args,
        &log("plant"),
        Stdio::null(),
    )?;
    let mut controller = Proc::spawn(
        "rac-controller",
        &controller_bin,
        &ctl_args,
        &log("controller"),
        Stdio::null(),
    )?;
    std::thread::sleep(Duration::from_secs(3));
    check(stop)?;
    let mut teleop_args: Vec<String> = vec!["teleop".into(), "--prefix".into(), prefix];
    for (flag, v) in [
        ("--circle", config.circle[0].to_string()),
        ("--period", config.circle[1].to_string()),
        ("--rate", config.rate_hz.to_string()),
        ("--jitter", config.jitter_s.to_string()),
        ("--duration", config.seconds.to_string()),
        ("--max-vel", config.limits[0].clone()),
        ("--max-acc", config.limits[1].clone()),
        ("--max-jerk", config.limits[2].clone()),
    ] {
        teleop_args.extend([flag.into(), v]);
    }
    teleop_args.extend(["--twist".into(), "--connect".into(), "10".into()]);
    let mut teleop = Proc::spawn(
        "rac teleop",
        &rac,
        &teleop_args,
        &log("teleop"),
        Stdio::piped(),
    )?;
    let wait = |p: &mut Proc, limit: f64| {
        let limit = Instant::now() + Duration::from_secs_f64(limit);
        loop {
            if let Some(e) = p.poll() {
                break Some(e);
            }
            if stop.load(Ordering::Relaxed) || Instant::now() > limit {
                break None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let teleop_exit = wait(&mut teleop, config.seconds + 20.0);
    let controller_exit = wait(&mut controller, 30.0);
    teleop.terminate();
    controller.terminate();
    plant.terminate();
    check(stop)?;
    let failed =
        |who: &str, p: &Proc| BenchError::Child(format!("{who} failed:\n{}", p.log_tail(6)));
    if !teleop_exit.is_some_and(|e| e.success()) {
        return Err(failed("rac teleop", &teleop));
    }
    if !controller_exit.is_some_and(|e| e.success()) {
        return Err(failed("rac-controller", &controller));
    }
    let sent = teleop
        .stdout()
        .split_whitespace()
        .skip_while(|w| *w != "goal")
        .nth(2)
        .and_then(|n| n.parse().ok());
    let rec = record::mcap::read(&record)
        .map_err(|e| BenchError::Child(format!("{}: {e}", record.display())))?;
    Ok(measure(machine, config, &rec, sent, period))
}

/// The applied stream setpoints of a recording's goals: sample time on the run's clock
/// (the tick's time less the recorded latency from the sender's stamp to the tick's
/// wake-up), position in B [s, m].
#[must_use]
pub fn stream_setpoints(goals: &[record::Applied]) -> Vec<(f64, Vector3<f64>)> {
    goals
        .iter()
        .filter(|a| a.request.kind == protocol::client_to_controller::GoalKind::Stream as u32)
        .map(|a| {
            (
                a.t - a.latency_ns as f64 * 1e-9,
                Vector3::from(a.request.poses[0].position),
            )
        })
        .collect()
}

/// How long ago [s] the stream was where `p` [m] is at `t` [s]: `t` less the sample time
/// of the point of the setpoints' `path` ([`stream_setpoints`]) nearest `p` (projected on
/// the nearest segment between consecutive setpoints, among those sampled within 0.1 s
/// before `t` and 0.05 s after); NaN when none is.
#[must_use]
pub fn stream_lag(path: &[(f64, Vector3<f64>)], t: f64, p: &Vector3<f64>) -> f64 {
    let mut best = (f64::INFINITY, f64::NAN);
    for w in path.windows(2) {
        let ((ta, a), (tb, b)) = (w[0], w[1]);
        if ta < t - 0.1 || ta > t + 0.05 {
            continue;
        }
        let ab = b - a;
        let s = if ab.norm_squared() > 0.0 {
            ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (a + ab * s - p).norm();
        if d < best.0 {
            best = (d, t - (ta + s * (tb - ta)));
        }
    }
    best.1
}

fn measure(
    machine: Machine,
    config: StreamConfig,
    rec: &Recorded,
    sent: Option<u64>,
    period: f64,
) -> StreamReport {
    let path = stream_setpoints(&rec.goals);
    let mut latency = histogram();
    for a in &rec.goals {
        latency.saturating_record(a.latency_ns.max(1));
    }
    let (mut reference, mut tip) = (histogram(), histogram());
    if let (Some(first), Some(last)) = (path.first(), path.last()) {
        for r in rec
            .rows
            .iter()
            .filter(|r| r.t >= first.0 + 1.0 && r.t <= last.0)
        {
            let at = |x: &[f64; 7]| Vector3::new(x[0], x[1], x[2]);
            for (h, p) in [(&mut reference, at(&r.desired)), (&mut tip, at(&r.actual))] {
                let l = stream_lag(&path, r.t, &p);
                if l.is_finite() {
                    h.saturating_record((l.max(0.0) * 1e9) as u64 + 1);
                }
            }
        }
    }
    StreamReport {
        machine,
        config,
        sent,
        applied: path.len() as u64,
        latency: Stats::of(&latency),
        reference_lag: Stats::of(&reference),
        tip_lag: Stats::of(&tip),
        period_us: period * 1e6,
    }
}

impl StreamReport {
    /// The report as a table.
    #[must_use]
    pub fn human(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "rac-bench stream: a circle of {} m in {} s at {} Hz, jitter {} ms, {} s \
             (measured under the host's load; control period {:.0} µs)\n{} setpoints sent, {} applied\n\n",
            c.circle[0],
            c.circle[1],
            c.rate_hz,
            c.jitter_s * 1e3,
            c.seconds,
            self.period_us,
            self.sent.map_or_else(|| "?".into(), |n| n.to_string()),
            self.applied
        );
        s.push_str(&table_header("µs", "count", ""));
        s.push_str(&row("setpoint → first tick using it", &self.latency, ""));
        s.push_str(&row("reference lag", &self.reference_lag, ""));
        s.push_str(&row("tip lag", &self.tip_lag, ""));
        s
    }
}
