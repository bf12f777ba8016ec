//! `rac-gateway`: `serve` on the robot's PC carries the controller's telemetry from
//! iceoryx2 to zenoh; `monitor` on a workstation shows it (`rac_gateway`).

use clap::{Parser, Subcommand};
use protocol::ipc::Namespace;
use rac_gateway::{Endpoint, link, render};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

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
    /// On the robot's PC: forward the controller's telemetry to zenoh.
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
    /// On a workstation: show the telemetry a gateway forwards.
    Monitor {
        /// The gateway: tcp/<address>:<port>.
        #[arg(long, value_parser = Endpoint::parse)]
        remote: Endpoint,
        /// The controller's service-name prefix.
        #[arg(long, default_value = "rac")]
        prefix: String,
        /// Stop after this many samples.
        #[arg(long)]
        samples: Option<u64>,
        /// Give up after this many seconds without a sample.
        #[arg(long, default_value_t = 10.0)]
        timeout: f64,
        /// One JSON object per sample (with `delay_us`, `gateway_delay_us`).
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let Ok(stop) = rt::signal::stop_flag() else {
        eprintln!("rac-gateway: cannot handle SIGINT/SIGTERM");
        return ExitCode::from(1);
    };
    let result = match Cli::parse().command {
        Command::Serve {
            prefix,
            ipc_root,
            listen,
            duration,
        } => match Namespace::open(ipc_root.as_deref()) {
            Ok(ns) => link::serve(
                &prefix,
                &ns,
                &listen,
                duration.map(Duration::from_secs_f64),
                &stop,
            )
            .map(|n| eprintln!("rac-gateway: {n} telemetry samples forwarded")),
            Err(e) => {
                eprintln!("rac-gateway: {e}");
                return ExitCode::from(2);
            }
        },
        Command::Monitor {
            remote,
            prefix,
            samples,
            timeout,
            json,
        } => link::monitor(
            &prefix,
            &remote,
            samples,
            Duration::from_secs_f64(timeout),
            &stop,
            |r| {
                // A closed pipe (`| head`) ends the output, not the process with a panic.
                let mut out = std::io::stdout().lock();
                let _ = if json {
                    let mut v = r.value.clone();
                    v["delay_us"] = r.delay_us.into();
                    v["gateway_delay_us"] = r.gateway_delay_us.into();
                    writeln!(out, "{v}")
                } else {
                    writeln!(out, "{}", render(r))
                };
            },
        )
        .map(|(n, refused)| eprintln!("rac-gateway: {n} samples received, {refused} refused")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rac-gateway: {e}");
            ExitCode::from(1)
        }
    }
}
