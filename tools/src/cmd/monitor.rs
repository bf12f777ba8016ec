//! `rac monitor`: watch a running controller daemon without disturbing it.
//!
//! The monitor is a plain subscriber of the controller's `telemetry` and `histograms`
//! services (see `protocol/RUNTIME.md`): it opens them (never creates them, never publishes
//! on them), so it can attach and detach at any time, and since both services have safe
//! overflow a slow or killed monitor never blocks the controller. Telemetry has no wake-up
//! event, so the monitor polls every [`POLL_PERIOD`].
//!
//! It rebuilds the controller's loop-timing HDR histograms exactly from the sparse
//! [`HistogramSnapshot`]s (one per
//! telemetry interval), follows the goal statuses ([`goal`]: the active goal and the last
//! result, also read-only), and shows, without `--json`, a live view ([`render`]) redrawn
//! about twice a second on a terminal, or one plain line a refresh when standard output is
//! not a terminal (a pipe, a file: no cursor-control codes); with `--json` it prints one
//! [`Summary`] on exit; with `--hlog FILE` it writes an HdrHistogram interval log
//! ([`hlog`], values in ns).
//!
//! The loop ([`follow`]) takes its samples from a [`Feed`]: here the controller's iceoryx2
//! services; `rac-gateway monitor` feeds the same loop, state and view from zenoh, so a
//! remote user sees exactly this view and this `--json`.
//!
//! # Exit statuses (the project's one table, `rt::exit`)
//! | status | meaning |
//! |---|---|
//! | 0 | `--duration` reached, or SIGINT/SIGTERM after the first telemetry (`--json`: the summary was printed) |
//! | 1 | IPC or other runtime failure (e.g. the interval log could not be written) |
//! | 2 | bad arguments (prefix, `--hlog` file cannot be created) |
//! | 4 | no controller answered: no telemetry within `--wait` (also when interrupted before), or none for `--exit-after-silence` after the first |

pub mod goal;
pub mod hlog;
pub mod render;
pub mod stats;

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use protocol::controller_to_client::GoalStatus;
use protocol::controller_to_monitor::{HistogramSnapshot, Telemetry};
use protocol::ipc::{MonitorPorts, Namespace, NamespaceError, OpenError, PortError};
use protocol::service::{PrefixError, ServiceNames, Topic};
use rt::{ExitStatus, HasExitStatus};

pub use hlog::HlogWriter;
pub use stats::{LatencySource, MonitorState, Percentiles, Summary};

/// How often the monitor looks for new samples.
pub const POLL_PERIOD: Duration = Duration::from_millis(20);
/// How often the live view is redrawn.
pub const REFRESH_PERIOD: Duration = Duration::from_millis(500);
/// How often a service that could not be opened yet is tried again.
const RETRY_PERIOD: Duration = Duration::from_millis(100);

/// `rac monitor` options.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
Exit status: 0 --duration reached or Ctrl-C (with --json the summary was printed), \
1 runtime failure, 2 bad arguments, 4 no controller answered within --wait (or fell \
silent for --exit-after-silence).

--json prints one object: {\"ticks\",\"rate_hz\",\"overruns\",\"late_states\",\
\"reused_states\",\"skipped_states\",\"host_stalls\",\"faults\",\
\"wake_latency_us\":{\"p50\",\"p99\",\"p999\",\"max\"},\"compute_us\":{..},\
\"state_to_torque_us\":{..},\"pos_err_m\",\"orient_err_rad\",\"contact_ticks\",\
\"max_contact_force_n\",\"counts\":{\"wake_lateness\",\
\"compute_time\",\"state_age\",\"state_to_torque\"},\"snapshots\":{\"received\",\"lost\",\
\"invalid\",\"truncated\"}} (counts: the samples each latency's figures come from). Latencies come from the \
controller's interval histograms received during the run, or, if none arrived, from its \
cumulative telemetry percentiles (a note on stderr says so); rate_hz is Δticks/Δtime over \
the run from the controller's telemetry timestamps, null with fewer than two samples.")]
pub struct MonitorArgs {
    /// Service-name prefix of the controller to watch.
    #[arg(long, default_value = protocol::service::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The iceoryx2 root directory of the controller (default: under the user's runtime
    /// directory; see `protocol/RUNTIME.md`, "Namespace").
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
    /// Print one JSON summary on exit instead of the live view.
    #[arg(long)]
    pub json: bool,
    /// Draw the live view's whole frames (without clearing) even when standard output is
    /// not a terminal, instead of one plain line a refresh: a log of the whole view.
    #[arg(long, conflicts_with = "json")]
    pub frames: bool,
    /// Stop this many seconds after the first telemetry sample (default: run until Ctrl-C).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub duration: Option<Duration>,
    /// Give up with exit status 4 if no telemetry arrives within this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds, default_value = "3")]
    pub wait: Duration,
    /// Write an HdrHistogram interval log to FILE: tags wake_latency, compute, state_age,
    /// state_to_torque; values in ns.
    #[arg(long, value_name = "FILE")]
    pub hlog: Option<PathBuf>,
    /// Exit with status 4 if no telemetry arrives for this many seconds after the first
    /// (default: keep waiting, the view marks its figures stale after a second).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub exit_after_silence: Option<Duration>,
}

/// Parses a non-negative, finite number of seconds.
///
/// # Errors
/// A message if it is not one.
pub fn parse_seconds(s: &str) -> Result<Duration, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(Duration::from_secs_f64(v)),
        _ => Err(format!(
            "expected a non-negative number of seconds, got '{s}'"
        )),
    }
}

/// Why the monitor stopped without a result.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// The prefix is not a valid service prefix.
    #[error("--prefix: {0}")]
    Prefix(#[from] PrefixError),
    /// The interval log could not be created.
    #[error("--hlog: {0}")]
    HlogCreate(hlog::HlogError),
    /// The interval log could not be written.
    #[error(transparent)]
    Hlog(#[from] hlog::HlogError),
    /// The iceoryx2 namespace is not the user's.
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// The node could not be created.
    #[error("iceoryx2: {0}")]
    Open(#[from] OpenError),
    /// A sample could not be received.
    #[error("iceoryx2: {0}")]
    Port(#[from] PortError),
    /// Another feed (`rac-gateway monitor`'s zenoh subscriber) failed.
    #[error("{0}")]
    Feed(String),
    /// No telemetry for `--exit-after-silence` after the first.
    #[error("no samples for {seconds:.1} s from {origin}")]
    Silent {
        /// How long nothing came, s.
        seconds: f64,
        /// Where the samples came from ([`Feed::origin`]).
        origin: String,
    },
    /// No telemetry within the wait.
    #[error("no controller answered on prefix '{prefix}' within {waited:.1} s{detail}")]
    NoController {
        /// The prefix.
        prefix: String,
        /// How long the monitor waited, s.
        waited: f64,
        /// What was found, e.g. why a service could not be opened.
        detail: String,
    },
}

impl HasExitStatus for MonitorError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Prefix(_) | Self::HlogCreate(_) | Self::Namespace(_) => ExitStatus::Config,
            Self::Hlog(_) | Self::Open(_) | Self::Port(_) | Self::Feed(_) => ExitStatus::Runtime,
            Self::NoController { .. } | Self::Silent { .. } => ExitStatus::PeerLost,
        }
    }
}

/// `rac monitor`: runs [`run`], prints the JSON summary or the error, returns the exit status.
#[must_use]
pub fn main(args: &MonitorArgs) -> ExitCode {
    // The first SIGINT/SIGTERM asks the loop to stop; a second one ends the process at once
    // (status 1), should the first go unheard.
    let stop = match rt::signal::stop_flag_or_exit(ExitStatus::Runtime) {
        Ok(stop) => stop,
        Err(e) => {
            eprintln!("rac monitor: cannot handle SIGINT/SIGTERM: {e}");
            return ExitStatus::Runtime.into();
        }
    };
    finish(args, run(args, &stop, &mut std::io::stdout()))
}

/// Prints the result of [`run`] or [`follow`] (the `--json` summary or the error) and
/// returns the exit status.
#[must_use]
pub fn finish(args: &MonitorArgs, result: Result<Summary, MonitorError>) -> ExitCode {
    let mut stdout = std::io::stdout();
    match result {
        Ok(summary) => {
            if args.json {
                if summary.latency_source == LatencySource::Telemetry {
                    eprintln!(
                        "rac monitor: no histogram snapshot arrived; latencies are the controller's cumulative percentiles"
                    );
                }
                let json = serde_json::to_string(&summary).expect("summary serialises");
                let _ = writeln!(stdout, "{json}");
            }
            ExitStatus::Clean.into()
        }
        Err(e) => {
            eprintln!("rac monitor: {e}");
            e.exit_status().into()
        }
    }
}

/// Attaches to the controller on `args.prefix` over iceoryx2 and [`follow`]s it.
///
/// # Errors
/// [`MonitorError`]: bad prefix or interval log file, iceoryx2 failure, or
/// [`MonitorError::NoController`] if no telemetry arrived within `args.wait` (or before
/// `stop`).
pub fn run(
    args: &MonitorArgs,
    stop: &AtomicBool,
    view: &mut impl Write,
) -> Result<Summary, MonitorError> {
    let names = ServiceNames::new(&args.prefix)?;
    let namespace = Namespace::open(args.ipc_root.as_deref())?;
    let mut attachment = Attachment::new(names, &namespace)?;
    follow(args, &mut attachment, stop, view)
}

/// A sample for the monitor.
#[derive(Debug)]
pub enum Sample {
    /// A telemetry sample.
    Telemetry(Telemetry),
    /// A histogram snapshot (boxed: 32 KiB).
    Snapshot(Box<HistogramSnapshot>),
    /// A goal status.
    Goal(GoalStatus),
}

/// Where the monitor's samples come from.
pub trait Feed {
    /// The next sample waiting, if any; also (re)attaches what is not attached yet.
    ///
    /// # Errors
    /// A failure of the transport ([`MonitorError::Port`], [`MonitorError::Feed`]).
    fn next(&mut self, now: Instant) -> Result<Option<Sample>, MonitorError>;
    /// Why nothing arrived, appended to the "no controller" message.
    fn detail(&self) -> String;
    /// Where the samples come from, for "no samples for N s from …".
    fn origin(&self) -> String;
    /// A line the view shows under its figures (e.g. messages refused), if any.
    fn status(&self) -> Option<String> {
        None
    }
}

/// Follows the controller `feed` delivers until `args.duration` after the first telemetry
/// has passed or `stop` is set, and returns the summary. Without `args.json` the live view
/// is drawn to `view`: each frame ([`render::render`]) after an ANSI clear if stdout is a
/// terminal, else one plain line ([`render::line`]) a refresh (or, with `args.frames`, each
/// frame without the clear). Histogram snapshots are validated
/// ([`MonitorState::on_snapshot`]) before they reach the state or the interval log.
///
/// # Errors
/// [`MonitorError`]: the interval log, the feed, [`MonitorError::NoController`] if no
/// telemetry arrived within `args.wait` (or before `stop`), [`MonitorError::Silent`] if
/// none came for `args.exit_after_silence` after the first.
pub fn follow(
    args: &MonitorArgs,
    feed: &mut impl Feed,
    stop: &AtomicBool,
    view: &mut impl Write,
) -> Result<Summary, MonitorError> {
    let mut hlog = match &args.hlog {
        Some(path) => {
            Some(HlogWriter::create(path, &args.prefix).map_err(MonitorError::HlogCreate)?)
        }
        None => None,
    };
    let live = !args.json;
    let clear = live && std::io::stdout().is_terminal();
    let frames = clear || (live && args.frames);
    let origin = feed.origin();
    let frame = |state: &MonitorState, silent: Option<f64>, feed: &dyn Feed| {
        if !frames {
            let mut text = render::line(&args.prefix, state, silent);
            if let Some(line) = feed.status() {
                text.push_str("  | ");
                text.push_str(&line);
            }
            return text;
        }
        let mut text = render::render(&args.prefix, state, silent, &origin);
        if let Some(line) = feed.status() {
            text.push_str(&line);
            text.push('\n');
        }
        text
    };

    let attached_at = Instant::now();
    let mut state = MonitorState::default();
    let mut first_telemetry: Option<Instant> = None;
    let mut last_telemetry: Option<Instant> = None;
    let mut next_render = attached_at;
    let mut warned_invalid = false;

    loop {
        let now = Instant::now();
        let before = state.telemetry_received;
        while let Some(sample) = feed.next(now)? {
            take(&mut state, sample, hlog.as_mut(), &mut warned_invalid)?;
        }
        if state.telemetry_received > before {
            last_telemetry = Some(now);
            first_telemetry.get_or_insert(now);
        }

        let interrupted = stop.load(Ordering::Relaxed);
        let Some(first) = first_telemetry else {
            if interrupted || now.duration_since(attached_at) >= args.wait {
                return Err(MonitorError::NoController {
                    prefix: args.prefix.clone(),
                    waited: now.duration_since(attached_at).as_secs_f64(),
                    detail: feed.detail(),
                });
            }
            if live && now >= next_render {
                draw(view, clear, &frame(&state, None, &*feed));
                next_render = now + REFRESH_PERIOD;
            }
            std::thread::sleep(POLL_PERIOD);
            continue;
        };
        let silent = last_telemetry.map_or(Duration::ZERO, |t| now.duration_since(t));
        let lost = args.exit_after_silence.is_some_and(|d| silent >= d);
        let done = args
            .duration
            .is_some_and(|d| now.duration_since(first) >= d);
        if live && (now >= next_render || done || interrupted || lost) {
            draw(
                view,
                clear,
                &frame(&state, Some(silent.as_secs_f64()), &*feed),
            );
            next_render = now + REFRESH_PERIOD;
        }
        if lost {
            return Err(MonitorError::Silent {
                seconds: silent.as_secs_f64(),
                origin: origin.clone(),
            });
        }
        if done || interrupted {
            break;
        }
        std::thread::sleep(POLL_PERIOD);
    }
    if let Some(hlog) = hlog {
        hlog.finish()?;
    }
    Ok(state
        .summary()
        .unwrap_or_else(|| unreachable!("telemetry was received")))
}

/// Takes one sample into the state (a refused snapshot is counted there, warned about once).
fn take(
    state: &mut MonitorState,
    sample: Sample,
    hlog: Option<&mut HlogWriter>,
    warned_invalid: &mut bool,
) -> Result<(), MonitorError> {
    match sample {
        Sample::Telemetry(t) => state.on_telemetry(&t),
        Sample::Snapshot(s) => match state.on_snapshot(&s) {
            Ok(()) => {
                if let Some(hlog) = hlog {
                    hlog.write(&s)?;
                }
            }
            Err(e) if !*warned_invalid => {
                eprintln!("rac monitor: histogram snapshot refused (counted): {e}");
                *warned_invalid = true;
            }
            Err(_) => {}
        },
        Sample::Goal(s) => state.goal.on_status(&s),
    }
    Ok(())
}

fn draw(view: &mut impl Write, clear: bool, text: &str) {
    // A closed terminal or pipe must not end the monitor with a panic.
    let _ = if clear {
        write!(view, "{}{text}", render::CLEAR)
    } else {
        writeln!(view, "{text}")
    };
    let _ = view.flush();
}

/// The monitor's ports, opened as the services appear.
struct Attachment {
    names: ServiceNames,
    ports: MonitorPorts,
    next_try: Instant,
    /// Why the telemetry service could not be opened, last time.
    telemetry_error: Option<OpenError>,
}

impl Attachment {
    fn new(names: ServiceNames, namespace: &Namespace) -> Result<Self, MonitorError> {
        Ok(Self {
            names,
            ports: MonitorPorts::new(&names, namespace)?,
            next_try: Instant::now(),
            telemetry_error: None,
        })
    }

    /// Tries (again, every [`RETRY_PERIOD`]) to open the services not open yet.
    fn open_missing(&mut self, now: Instant) {
        if now < self.next_try {
            return;
        }
        self.next_try = now + RETRY_PERIOD;
        match self.ports.open_missing() {
            Ok(_) => self.telemetry_error = None,
            Err(e) => self.telemetry_error = Some(e),
        }
    }
}

impl Feed for Attachment {
    fn next(&mut self, now: Instant) -> Result<Option<Sample>, MonitorError> {
        self.open_missing(now);
        if let Some(t) = self.ports.telemetry()? {
            return Ok(Some(Sample::Telemetry(t)));
        }
        if let Some(s) = self.ports.histograms()? {
            return Ok(Some(Sample::Snapshot(Box::new(s))));
        }
        Ok(self.ports.goal_status()?.map(Sample::Goal))
    }

    fn origin(&self) -> String {
        format!(
            "the controller's service {}",
            self.names.data(Topic::Telemetry)
        )
    }

    fn detail(&self) -> String {
        let service = self.names.data(Topic::Telemetry);
        match (self.ports.has_telemetry(), &self.telemetry_error) {
            (true, _) => format!(" (service {service} exists, but nothing was published)"),
            (false, Some(OpenError::Missing { .. }) | None) => format!(" (no service {service})"),
            (false, Some(e)) => format!(" ({e})"),
        }
    }
}
