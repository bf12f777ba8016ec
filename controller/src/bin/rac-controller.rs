//! `rac-controller`: the real-time controller daemon. Everything is in
//! `controller::daemon`; see `protocol/RUNTIME.md` for how it talks to the plant.

use clap::Parser;
use controller::daemon::{self, config::DaemonArgs};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    version,
    about = "Dual-quaternion resolved-acceleration controller daemon (iceoryx2)"
)]
struct Cli {
    #[command(flatten)]
    args: DaemonArgs,
}

fn main() -> ExitCode {
    ExitCode::from(daemon::main(&Cli::parse().args) as u8)
}
