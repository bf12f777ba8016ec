//! `rac-gateway`: `serve` on the robot's PC carries the controller's telemetry, tracking and
//! histogram snapshots from iceoryx2 to zenoh; `monitor` on a workstation shows them as
//! `rac monitor` does (`rac_gateway`).

use clap::{Parser, Subcommand};
use protocol::ipc::Namespace;
use rac_gateway::{Endpoint, link};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use tools::cmd::monitor::{self, MonitorArgs, parse_seconds};

#[derive(Parser)]
#[command(
    version,
    about = "Monitoring a controller from another host over zenoh (TCP, explicit endpoints)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// On the robot's PC: forward the controller's telemetry, tracking and histograms.
    Serve {
        /// The controller's service-name prefix.
        #[arg(long, default_value = "rac")]
        prefix: String,
        /// The iceoryx2 root directory (as the controller's).
        #[arg(long)]
        ipc_root: Option<PathBuf>,
        /// Where to listen: tcp/<address>:<port>.
        #[arg(long, value_parser = Endpoint::parse)]
        listen: Endpoint,
        /// Stop after this many seconds (default: at SIGINT/SIGTERM).
        #[arg(long)]
        duration: Option<f64>,
    },
    /// On a workstation: `rac monitor`'s view (or `--json` summary) of what a gateway
    /// forwards. Exit statuses as `rac monitor`'s (4: nothing within --wait, or silent for
    /// --exit-after-silence).
    Monitor {
        /// The gateway: tcp/<address>:<port>.
        #[arg(long, value_parser = Endpoint::parse)]
        remote: Endpoint,
        /// The controller's service-name prefix.
        #[arg(long, default_value = "rac")]
        prefix: String,
        /// Print `rac monitor --json`'s summary on exit instead of the live view.
        #[arg(long)]
        json: bool,
        /// Whole frames even when standard output is not a terminal (`rac monitor --frames`).
        #[arg(long, conflicts_with = "json")]
        frames: bool,
        /// Stop this many seconds after the first telemetry (default: until Ctrl-C).
        #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
        duration: Option<Duration>,
        /// Give up (status 4) if no telemetry arrives within this many seconds.
        #[arg(long, value_name = "SECONDS", value_parser = parse_seconds, default_value = "10")]
        wait: Duration,
        /// Exit with status 4 after this many seconds without telemetry.
        #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
        exit_after_silence: Option<Duration>,
        /// Write an HdrHistogram interval log, as `rac monitor --hlog`.
        #[arg(long, value_name = "FILE")]
        hlog: Option<PathBuf>,
        /// Write one CSV line per message accepted: key,sequence,controller_ns,gateway_ns,
        /// received_ns (CLOCK_MONOTONIC of each host: the delays mean something on one host).
        #[arg(long, value_name = "FILE")]
        delays: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let Ok(stop) = rt::signal::stop_flag() else {
        eprintln!("rac-gateway: cannot handle SIGINT/SIGTERM");
        return ExitCode::from(1);
    };
    match Cli::parse().command {
        Command::Serve {
            prefix,
            ipc_root,
            listen,
            duration,
        } => {
            let ns = match Namespace::open(ipc_root.as_deref()) {
                Ok(ns) => ns,
                Err(e) => {
                    eprintln!("rac-gateway: {e}");
                    return ExitCode::from(2);
                }
            };
            let d = duration.map(Duration::from_secs_f64);
            match link::serve(&prefix, &ns, &listen, d, &stop) {
                Ok(n) => {
                    eprintln!(
                        "rac-gateway: forwarded {} telemetry samples (with their tracking), {} histogram snapshots; {} invalid snapshots not forwarded",
                        n.telemetry, n.histograms, n.invalid
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("rac-gateway: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Monitor {
            remote,
            prefix,
            json,
            frames,
            duration,
            wait,
            exit_after_silence,
            hlog,
            delays,
        } => {
            let args = MonitorArgs {
                prefix,
                ipc_root: None,
                json,
                frames,
                duration,
                wait,
                hlog,
                exit_after_silence,
            };
            remote_monitor(&args, &remote, delays, &stop)
        }
    }
}

fn remote_monitor(
    args: &MonitorArgs,
    remote: &Endpoint,
    delays: Option<PathBuf>,
    stop: &std::sync::atomic::AtomicBool,
) -> ExitCode {
    let mut delays = match delays.map(|p| std::fs::File::create(&p).map(|f| (p, f))) {
        None => None,
        Some(Ok((_, f))) => Some(std::io::BufWriter::new(f)),
        Some(Err(e)) => {
            eprintln!("rac-gateway: --delays: {e}");
            return ExitCode::from(2);
        }
    };
    let stamps = Box::new(move |s: &rac_gateway::inbox::Stamps| {
        if let Some(out) = delays.as_mut() {
            let _ = writeln!(
                out,
                "{},{},{},{},{}",
                s.kind.as_str(),
                s.sequence,
                s.controller_ns,
                s.gateway_ns,
                s.received_ns
            );
            let _ = out.flush();
        }
    });
    let mut feed = match link::RemoteFeed::connect(&args.prefix, remote, stamps) {
        Ok(feed) => feed,
        Err(e) => {
            eprintln!("rac-gateway: {e}");
            return ExitCode::from(1);
        }
    };
    let result = monitor::follow(args, &mut feed, stop, &mut std::io::stdout());
    eprintln!(
        "rac-gateway: {}; dropped (inbox full) {}",
        feed.inbox.status(),
        feed.dropped()
    );
    monitor::finish(args, result)
}
