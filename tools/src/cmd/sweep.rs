//! `rac sweep`: tune and compare both laws fairly (`crate::sweep`): a gain grid per law,
//! every point under the same mismatch draws, in parallel; the best gains, Table 1 there,
//! `runs.csv`, `summary.json`, `pareto.png` and `gains.png` under `--out`, the report on
//! stdout. With `--shard K/N` only that shard's runs, into `--out`/`shard-K-of-N.csv`; with
//! `--merge` the shards' files, into the same four files as one run (`crate::sweep::shard`).

use crate::sweep::config::SweepConfig;
use crate::sweep::runner::{RunRecord, Sweep};
use crate::sweep::shard::{self, ShardError, ShardSpec};
use crate::sweep::{gains, pareto, report};
use rt::{ExitStatus, HasExitStatus};
use scenario::ConfigError;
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
    /// Run only shard K of N (from 0: runs K·R/N up to (K+1)·R/N of the R runs) and write
    /// its runs to `--out`/shard-K-of-N.csv, for `--merge`.
    #[arg(long, value_name = "K/N", conflicts_with = "merge")]
    pub shard: Option<ShardSpec>,
    /// Merge shard files (of this sweep: the same config and overrides) into the files
    /// one run writes, byte for byte; nothing is run.
    #[arg(long, value_name = "SHARD_CSV", num_args = 1..)]
    pub merge: Vec<PathBuf>,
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
    /// Shard files that do not make up this sweep (2).
    #[error(transparent)]
    Shard(#[from] ShardError),
}

impl HasExitStatus for SweepError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Config(_) | Self::Shard(_) => ExitStatus::Config,
            Self::Write(_) => ExitStatus::Runtime,
        }
    }
}

fn write(file: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    std::fs::write(file, bytes).map_err(|e| SweepError::Write(format!("{}: {e}", file.display())))
}

/// The sweep of `args`: its file with the command line's overrides, checked.
///
/// # Errors
/// [`SweepError::Config`] naming the file and the key.
pub fn sweep(args: &SweepArgs) -> Result<Sweep, SweepError> {
    let (mut config, base) = SweepConfig::load(&args.config)?;
    config.draws = args.draws.unwrap_or(config.draws);
    config.duration = args.duration.unwrap_or(config.duration);
    config.seed = args.seed.unwrap_or(config.seed);
    if let Some(n) = args.grid_points {
        config.grid.kp.points = n;
        config.grid.kv.points = n;
    }
    config.check(&args.config)?;
    Ok(Sweep::new(config, base))
}

/// Writes `runs.csv`, `summary.json` and `pareto.png` of `runs` (every run, in index order)
/// under `out` and returns the human report.
///
/// # Errors
/// [`SweepError::Write`] naming the file.
pub fn write_results(sweep: &Sweep, runs: &[RunRecord], out: &Path) -> Result<String, SweepError> {
    let summary = report::report(sweep, runs);
    std::fs::create_dir_all(out)
        .map_err(|e| SweepError::Write(format!("{}: {e}", out.display())))?;
    let csv = report::to_csv(sweep, runs)
        .map_err(|e| SweepError::Write(format!("{}: {e}", out.join("runs.csv").display())))?;
    write(&out.join("runs.csv"), &csv)?;
    write(
        &out.join("summary.json"),
        report::to_json(sweep, &summary).as_bytes(),
    )?;
    pareto::write(
        &summary,
        &sweep.config.criterion,
        sweep.draws.len(),
        &out.join("pareto.png"),
    )
    .map_err(SweepError::Write)?;
    gains::write(&summary, sweep.draws.len(), &out.join("gains.png")).map_err(SweepError::Write)?;
    Ok(report::to_text(sweep, &summary))
}

/// Runs the sweep (or a shard of it, or merges shards), writes its files and prints the
/// report.
///
/// # Errors
/// [`SweepError`].
pub fn run(args: &SweepArgs) -> Result<(), SweepError> {
    let sweep = sweep(args)?;
    if !args.merge.is_empty() {
        let mut shards = Vec::with_capacity(args.merge.len());
        for file in &args.merge {
            let bytes = std::fs::read(file).map_err(|e| {
                SweepError::Config(ConfigError::Read {
                    file: file.clone(),
                    reason: e.to_string(),
                })
            })?;
            shards.push((file.display().to_string(), bytes));
        }
        let runs = shard::merge(&sweep, &shards)?;
        print!("{}", write_results(&sweep, &runs, &args.out)?);
        println!(
            "\n{} runs merged from {} shards; files in {}",
            runs.len(),
            shards.len(),
            args.out.display()
        );
        return Ok(());
    }
    let threads = args.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        usize::from,
    );
    let range = args
        .shard
        .map_or(0..sweep.runs(), |spec| spec.range(sweep.runs()));
    eprintln!(
        "rac sweep: {} runs ({} laws × {}×{} gains × {} draws, {} s each){} on {threads} threads, {}",
        range.len(),
        sweep.config.laws.len(),
        sweep.config.grid.kp.points,
        sweep.config.grid.kv.points,
        sweep.draws.len(),
        sweep.config.duration,
        args.shard
            .map(|s| format!(", shard {s}: runs {range:?} of {}", sweep.runs()))
            .unwrap_or_default(),
        crate::accuracy::Choice {
            integrator: sweep.config.plant.integrator,
            physics_rate_hz: sweep.config.plant.physics_rate_hz
        }
    );
    let t0 = Instant::now();
    let runs = sweep.run_range(range.clone(), threads, !args.quiet);
    let wall = t0.elapsed().as_secs_f64();
    let simulated = runs.len() as f64 * sweep.config.duration;
    if let Some(spec) = args.shard {
        let file = args.out.join(spec.file_name());
        std::fs::create_dir_all(&args.out)
            .map_err(|e| SweepError::Write(format!("{}: {e}", args.out.display())))?;
        let bytes = shard::to_csv(&sweep, spec, &runs)
            .map_err(|e| SweepError::Write(format!("{}: {e}", file.display())))?;
        write(&file, &bytes)?;
        println!(
            "shard {spec}: {} runs in {wall:.1} s wall on {threads} threads ({:.0} simulated s per wall s); {}",
            runs.len(),
            simulated / wall,
            file.display()
        );
        return Ok(());
    }
    print!("{}", write_results(&sweep, &runs, &args.out)?);
    println!(
        "\n{} runs in {wall:.1} s wall on {threads} threads ({:.0} simulated s per wall s); files in {}",
        sweep.runs(),
        simulated / wall,
        args.out.display()
    );
    Ok(())
}
