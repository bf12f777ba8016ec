//! `rac`: inspect a robot model, reproduce the paper's experiment, watch a running
//! controller.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use tools::{cli, inspect, report};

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
    Model {
        /// URDF file.
        #[arg(long)]
        urdf: PathBuf,
        /// Base link (frame of every output).
        #[arg(long)]
        base: String,
        /// Tip link.
        #[arg(long)]
        tip: String,
        /// JSON file {"states":[{"q":[..],"qd":[..],"qdd":[..],"tau":[..]}]}.
        #[arg(long)]
        states: PathBuf,
        /// Gravity in the base frame [m/s²].
        #[arg(long, value_parser = cli::parse_vector3, default_value = "0,0,-9.81", allow_hyphen_values = true)]
        gravity: nalgebra::Vector3<f64>,
    },
    /// Run one scenario in-process (plant and controller, no IPC) and print its figures as JSON.
    Sim {
        /// Scenario file.
        #[arg(long)]
        scenario: PathBuf,
        /// Start of the measuring window [s]; it ends with the run.
        #[arg(long, default_value_t = 2.0)]
        from: f64,
        /// Write the time series here (CSV).
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// Run the system: plant and controller processes in real time, the monitor attached,
    /// then the tracking table and the latency summary.
    Demo(tools::demo::DemoArgs),
    /// Reproduce the paper's Table 1 in simulation, with time series (CSV) and figures (PNG).
    Report {
        /// Report file: scenario, runs (law, gains, the paper's figures), mismatch sets.
        #[arg(long, default_value = "configs/report/table1.toml")]
        config: PathBuf,
        /// Also run every run under every declared model mismatch.
        #[arg(long)]
        mismatch: bool,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        /// Directory for the CSV time series and PNG figures.
        #[arg(long, default_value = "out/report")]
        out: PathBuf,
        /// Write neither CSV nor figures.
        #[arg(long)]
        no_files: bool,
    },
    /// Watch a running controller: loop rate, faults, timing percentiles, tracking errors.
    Monitor(tools::monitor::MonitorArgs),
}

/// Exit status of bad input (files, arguments, configuration).
const EXIT_INPUT: u8 = 2;

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Model {
            urdf,
            base,
            tip,
            states,
            gravity,
        } => {
            let result = controller::urdf::ChainDescription::from_file(&urdf, &base, &tip)
                .map_err(inspect::InspectError::from)
                .and_then(|desc| {
                    let input = inspect::read_states(&states)?;
                    inspect::evaluate(&desc, &input, gravity, &states)
                });
            match result {
                Ok(out) => {
                    println!(
                        "{}",
                        serde_json::to_string(&out).expect("model output serialises")
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(EXIT_INPUT)
                }
            }
        }
        Command::Demo(args) => tools::demo::main(&args),
        Command::Sim {
            scenario,
            from,
            csv,
        } => {
            let result = controller::scenario::Scenario::load(&scenario)
                .map_err(report::ReportError::from)
                .and_then(|s| {
                    let log =
                        tools::closed_loop::run(&s).map_err(|source| report::ReportError::Run {
                            name: scenario.display().to_string(),
                            source: Box::new(source),
                        })?;
                    if let Some(file) = &csv {
                        report::write_csv(&log, file)?;
                    }
                    let summary = tools::metrics::Summary::of(&log, (from, s.duration()));
                    let fault = log.fault.map(|(t, f)| format!("t = {t:.3} s: {f}"));
                    println!(
                        "{}",
                        serde_json::json!({ "summary": summary, "fault": fault })
                    );
                    Ok(())
                });
            exit(result)
        }
        Command::Report {
            config,
            mismatch,
            json,
            out,
            no_files,
        } => {
            let result = report::ReportConfig::load(&config)
                .map_err(report::ReportError::from)
                .and_then(|(cfg, scenario)| {
                    let results = report::run_all(&cfg, &scenario, mismatch)?;
                    let files = if no_files {
                        Vec::new()
                    } else {
                        report::write_outputs(&results, &out)?
                    };
                    if json {
                        println!("{}", report::to_json(&results));
                    } else {
                        print!("{}", report::to_table(&results, cfg.window));
                        if !files.is_empty() {
                            println!("\nwrote {} files under {}", files.len(), out.display());
                        }
                    }
                    Ok(())
                });
            exit(result)
        }
        Command::Monitor(args) => tools::monitor::main(&args),
    }
}

/// The exit status of a report or simulation: 0, 2 for bad input, 1 for a failed run.
fn exit(result: Result<(), report::ReportError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e @ report::ReportError::Config(_)) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_INPUT)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
