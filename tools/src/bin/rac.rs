//! `rac`: inspect a robot model, reproduce the paper's experiment, watch a running
//! controller, run the whole system (`tools::cmd`, one module per verb).

use clap::{Parser, Subcommand};
use protocol::client_to_controller::GoalKind;
use std::process::ExitCode;
use tools::cmd::{
    accuracy, demo, goal_status, goto, model, monitor, replay, report, sim, stop, sweep, teleop,
    waypoints,
};

#[derive(Parser)]
#[command(
    version,
    about = "Dual-quaternion resolved-acceleration control: tools"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print FK, Jacobians, J̇q̇, H, Cq̇, G, RNEA and ABA of a URDF chain at given states as JSON.
    Model(model::ModelArgs),
    /// Run one scenario in-process (plant and controller, no IPC) and print its figures as JSON.
    Sim(sim::SimArgs),
    /// Compare the simulator's integrators and physics rates with the reference (RK4 at
    /// 1 kHz): speed, Table 1's deviation, tip deviation.
    Accuracy(accuracy::AccuracyArgs),
    /// Tune and compare both laws: gain grids under the same seeded mismatch draws, in
    /// parallel; best gains, Table 1 with its spread, Pareto figure, CSV and JSON.
    Sweep(sweep::SweepArgs),
    /// Run the system: plant and controller processes in real time, the monitor attached,
    /// then the tracking table and the latency summary.
    Demo(demo::DemoArgs),
    /// Reproduce the paper's Table 1 in simulation, with time series (CSV) and figures
    /// (PNG); or report on a recorded run (`--from`).
    Report(report::ReportArgs),
    /// Replay a controller's MCAP recording through a fresh control step, open loop, and
    /// compare its torques with the recorded ones bit for bit.
    Replay(replay::ReplayArgs),
    /// Watch a running controller: loop rate, faults, timing percentiles, tracking errors.
    Monitor(monitor::MonitorArgs),
    /// Send the running controller a goal: move the tip to a pose (base frame, relative to
    /// the reference, or in the tool frame), optionally waiting until it is reached.
    Goto(goto::GotoArgs),
    /// Send the running controller a list of waypoints (a TOML or CSV file), replacing
    /// what moves or appended behind it.
    Waypoints(waypoints::WaypointsArgs),
    /// Stop the arm smoothly along its current path (what is queued is dropped).
    Stop(stop::StopArgs),
    /// Bring the arm to rest smoothly along its current path and hold there.
    Hold(stop::StopArgs),
    /// Print the goal statuses the running controller publishes.
    GoalStatus(goal_status::GoalStatusArgs),
    /// Stream setpoints to the running controller (teleoperation): a scripted circle, or
    /// poses from standard input; when they stop, the arm holds after the stream timeout.
    Teleop(teleop::TeleopArgs),
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Model(args) => rt::exit::exit(model::run(&args)),
        Command::Sim(args) => rt::exit::exit(sim::run(&args)),
        Command::Accuracy(args) => rt::exit::exit(accuracy::run(&args)),
        Command::Sweep(args) => rt::exit::exit(sweep::run(&args)),
        Command::Report(args) => rt::exit::exit(report::run(&args)),
        Command::Replay(args) => rt::exit::exit(replay::run(&args)),
        Command::Demo(args) => demo::main(&args),
        Command::Monitor(args) => monitor::main(&args),
        Command::Goto(args) => rt::exit::exit(goto::run(&args)),
        Command::Waypoints(args) => rt::exit::exit(waypoints::run(&args)),
        Command::Stop(args) => rt::exit::exit(stop::run(GoalKind::Stop, &args)),
        Command::Hold(args) => rt::exit::exit(stop::run(GoalKind::Hold, &args)),
        Command::GoalStatus(args) => rt::exit::exit(goal_status::run(&args)),
        Command::Teleop(args) => rt::exit::exit(teleop::run(&args)),
    }
}
