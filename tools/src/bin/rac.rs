//! `rac`: inspect a robot model, reproduce the paper's experiment, watch a running
//! controller.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use tools::{cli, inspect};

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
}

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
                    ExitCode::from(2)
                }
            }
        }
    }
}
