//! `rac accuracy`: the simulator's integrator and physics rate against the reference
//! (RK4 at 1 kHz) on one scenario: speed, Table 1's figures and their deviation, the
//! largest tip deviation (`crate::accuracy`).

use crate::accuracy::{self, Choice};
use crate::closed_loop::RunError;
use rt::{ExitStatus, HasExitStatus};
use scenario::ConfigError;
use scenario::Scenario;
use std::path::PathBuf;

/// `rac accuracy` options.
#[derive(Debug, Clone, clap::Args)]
pub struct AccuracyArgs {
    /// Scenario file.
    #[arg(long, default_value = "configs/scenarios/paper.toml")]
    pub scenario: PathBuf,
    /// INTEGRATOR@RATE_HZ, comma-separated; the first is the reference.
    #[arg(long, default_value = accuracy::DEFAULT_CHOICES, value_parser = accuracy::parse_choices)]
    pub choices: std::vec::Vec<Choice>,
    /// Timed runs per choice (the fastest counts).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub repeats: u32,
    /// Start of Table 1's window [s]; it ends with the run.
    #[arg(long, default_value_t = 2.0)]
    pub from: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Why the comparison cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum AccuracyError {
    /// The scenario (2).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A run (1, or 2 for a scenario that does not work).
    #[error(transparent)]
    Run(#[from] RunError),
}

impl HasExitStatus for AccuracyError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Config(_) | Self::Run(RunError::Config(_) | RunError::Dof { .. }) => {
                ExitStatus::Config
            }
            Self::Run(_) => ExitStatus::Runtime,
        }
    }
}

/// Measures every choice and prints the comparison.
///
/// # Errors
/// [`AccuracyError`].
pub fn run(args: &AccuracyArgs) -> Result<(), AccuracyError> {
    let base = Scenario::load(&args.scenario)?;
    let measured = accuracy::measure(&base, &args.choices, args.from, args.repeats)?;
    if args.json {
        println!("{}", serde_json::json!({ "choices": measured }));
    } else {
        print!("{}", accuracy::to_table(&measured));
        println!(
            "reference {}; Δ % = deviation of Table 1's figures over t ∈ ({}, end] s; one thread",
            args.choices[0], args.from
        );
    }
    Ok(())
}
