//! `rac sweep`: tune and compare both laws fairly (`crate::sweep`): a gain grid per law,
//! every point under the same mismatch draws, in parallel; the best gains, Table 1 there,
//! `runs.csv`, `summary.json`, `pareto.png` and `gains.png` under `--out`, the report on
//! stdout.

use crate::sweep::config::SweepConfig;
use crate::sweep::runner::Sweep;
use crate::sweep::{gains, pareto, report};
use model::scenario::ConfigError;
use rt::{ExitStatus, HasExitStatus};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `rac sweep` options; each override is checked like the file's key.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Sweep file: scenario, step, grid, mismatch distributions, draws, seed, criterion.
    #[arg(long, default_value = "configs/sweeps/paper.toml")]
    pub config: PathBuf,
    /// Threads (default: every core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub threads: Option<u16>,
    /// Override `draws`.
    #[arg(long)]
    pub draws: Option<usize>,
    /// Override the points of both grid axes.
    #[arg(long)]
    pub grid_points: Option<usize>,
    /// Override `duration` [s].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override `seed`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Why the sweep gave no results.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep or scenario file, or an override (2).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An output file (1).
    #[error("{0}")]
    Write(String),
}

impl HasExitStatus for SweepError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Config(_) => ExitStatus::Config,
            Self::Write(_) => ExitStatus::Runtime,
        }
    }
}

fn write(file: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    std::fs::write(file, bytes).map_err(|e| SweepError::Write(format!("{}: {e}", file.display())))
}

/// Runs the sweep, writes its files and prints the report.
///
/// # Errors
/// [`SweepError`].
pub fn run(args: &SweepArgs) -> Result<(), SweepError> {
    let (mut config, base) = SweepConfig::load(&args.config)?;
    config.draws = args.draws.unwrap_or(config.draws);
    config.duration = args.duration.unwrap_or(config.duration);
    config.seed = args.seed.unwrap_or(config.seed);
    if let Some(n) = args.grid_points {
        config.grid.kp.points = n;
        config.grid.kv.points = n;
    }
    config.check(&args.config)?;
    let threads = args.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        usize::from,
    );
    let sweep = Sweep::new(config, base);
    eprintln!(
        "rac sweep: {} runs ({} laws × {}×{} gains × {} draws, {} s each) on {threads} threads, {}",
        sweep.runs(),
        sweep.config.laws.len(),
        sweep.config.grid.kp.points,
        sweep.config.grid.kv.points,
        sweep.draws.len(),
        sweep.config.duration,
        crate::accuracy::Choice {
            integrator: sweep.config.plant.integrator,
            physics_rate_hz: sweep.config.plant.physics_rate_hz
        }
    );
    let t0 = Instant::now();
    let runs = sweep.run_all(threads, !args.quiet);
    let wall = t0.elapsed().as_secs_f64();
    let summary = report::report(&sweep, &runs);
    std::fs::create_dir_all(&args.out)
        .map_err(|e| SweepError::Write(format!("{}: {e}", args.out.display())))?;
    let csv = report::to_csv(&sweep, &runs)
        .map_err(|e| SweepError::Write(format!("{}: {e}", args.out.join("runs.csv").display())))?;
    write(&args.out.join("runs.csv"), &csv)?;
    write(
        &args.out.join("summary.json"),
        report::to_json(&sweep, &summary).as_bytes(),
    )?;
    pareto::write(
        &summary,
        &sweep.config.criterion,
        sweep.draws.len(),
        &args.out.join("pareto.png"),
    )
    .map_err(SweepError::Write)?;
    gains::write(&summary, sweep.draws.len(), &args.out.join("gains.png"))
        .map_err(SweepError::Write)?;
    print!("{}", report::to_text(&sweep, &summary));
    let simulated = sweep.runs() as f64 * sweep.config.duration;
    println!(
        "\n{} runs in {wall:.1} s wall on {threads} threads ({:.0} simulated s per wall s); files in {}",
        sweep.runs(),
        simulated / wall,
        args.out.display()
    );
    Ok(())
}
