//! `rac-ros2-gateway`: the running controller as a ROS 2 node (`ros2_gateway::node` does
//! the work; `plant/ros2/ROS2.md` lists its topics).

use clap::Parser;
use ros2_gateway::node::{self, GatewayArgs};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    version,
    about = "The running controller as a ROS 2 node: PoseStamped/PoseArray goals in, goal statuses, /tf, the tip's poses, the tracking error and /diagnostics out"
)]
struct Cli {
    #[command(flatten)]
    args: GatewayArgs,
}

fn main() -> ExitCode {
    let args = Cli::parse().args;
    ros2_bridge::bridge::init_logging(args.log_format);
    let stop = match rt::signal::stop_flag() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("rac-ros2-gateway: cannot handle SIGINT/SIGTERM: {e}");
            return ExitCode::from(1);
        }
    };
    let result = node::run(&args, &stop);
    if let (Ok(counts), true) = (&result, args.summary_json) {
        println!("{}", serde_json::to_string(counts).unwrap_or_default());
    }
    rt::exit::exit(result.map(|_| ()))
}
