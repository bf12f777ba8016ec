//! `rac-franka-bridge`: a Franka arm over FCI as a plant process (`franka_bridge::bridge`
//! does the work; `plant/franka/FRANKA.md` is the how-to).

use clap::Parser;
use franka_bridge::bridge::{self, BridgeArgs};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    version,
    about = "A Franka arm (FR3) over the Franka Control Interface as a plant process (iceoryx2): joint states and torques at the robot's 1 kHz"
)]
struct Cli {
    #[command(flatten)]
    args: BridgeArgs,
}

fn main() -> ExitCode {
    rt::exit::exit(bridge::run(&Cli::parse().args))
}
