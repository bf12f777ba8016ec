//! `rac-ros2-bridge`: a ros2_control arm over ROS 2 as a plant process (`ros2_bridge::bridge`
//! does the work; `plant/ros2/ROS2.md` is the how-to).

use clap::Parser;
use ros2_bridge::bridge::{self, BridgeArgs};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    version,
    about = "A ros2_control arm in effort mode as a plant process (iceoryx2): joint_states in, a forward_command_controller's efforts out, over ROS 2 (DDS)"
)]
struct Cli {
    #[command(flatten)]
    args: BridgeArgs,
}

fn main() -> ExitCode {
    rt::exit::exit(bridge::run(&Cli::parse().args))
}
