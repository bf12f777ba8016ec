//! `rac-bench`: benchmarks of the controller daemon and the plant as separate processes on
//! this machine. Thin: parse the command line, run `tools::bench`, print the report (a table,
//! or one JSON object with `--json`). Benchmarks measure; they assert nothing.
//!
//! Every benchmark but `model` needs `rac-controller` and `rac-plant` next to this executable
//! (`cargo build --release --workspace`). Exit status: 0 done, 1 a run failed, 2 bad input,
//! 130 interrupted.

use clap::Parser;
use std::process::ExitCode;
use tools::bench::BenchError;
use tools::bench::cli::{BenchCli, run};

fn main() -> ExitCode {
    let cli = BenchCli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(BenchError::Interrupted) => {
            eprintln!("rac-bench: interrupted; children stopped");
            ExitCode::from(130)
        }
        Err(e @ BenchError::Setup(_)) => {
            eprintln!("rac-bench: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("rac-bench: {e}");
            ExitCode::FAILURE
        }
    }
}
