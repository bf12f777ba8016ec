//! The gain sweep (`tools::sweep`, `rac sweep`) from Python: whole on this machine's
//! threads, or shard by shard (`tools::sweep::shard`) for Ray tasks and merged back into
//! the files one local run writes, byte for byte. `udq_rac.sweep` (Python) drives these.

use crate::errors;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::PathBuf;
use tools::cmd::sweep::{self as cmd, SweepArgs, SweepError};
use tools::sweep::runner::Sweep;
use tools::sweep::shard::{self, ShardSpec};

const OVERRIDES: &str = "draws, grid_points, duration, seed";

fn args(
    config: PathBuf,
    out: PathBuf,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<SweepArgs> {
    let mut a = SweepArgs {
        config,
        threads: None,
        draws: None,
        grid_points: None,
        duration: None,
        seed: None,
        out,
        quiet: true,
        shard: None,
        merge: Vec::new(),
    };
    if let Some(kwargs) = overrides {
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            let bad = |e: PyErr| PyTypeError::new_err(format!("{key}: {e}"));
            match key.as_str() {
                "draws" => a.draws = value.extract().map_err(bad)?,
                "grid_points" => a.grid_points = value.extract().map_err(bad)?,
                "duration" => a.duration = value.extract().map_err(bad)?,
                "seed" => a.seed = value.extract().map_err(bad)?,
                _ => {
                    return Err(PyTypeError::new_err(format!(
                        "unknown override '{key}'; expected one of {OVERRIDES}"
                    )));
                }
            }
        }
    }
    Ok(a)
}

fn error(e: SweepError) -> PyErr {
    errors::by_status(&e)
}

fn load(a: &SweepArgs) -> PyResult<Sweep> {
    cmd::sweep(a).map_err(error)
}

fn threads(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Runs of the sweep `config` with `overrides` (draws, grid_points, duration, seed).
#[pyfunction]
#[pyo3(signature = (config, **overrides))]
fn sweep_runs(config: PathBuf, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<usize> {
    Ok(load(&args(config, PathBuf::new(), overrides)?)?.runs())
}

/// The whole sweep on `threads` threads (default: every core): `runs.csv`,
/// `summary.json`, `pareto.png` under `out`, as `rac sweep`; returns its report.
#[pyfunction]
#[pyo3(signature = (config, out, threads = None, **overrides))]
fn sweep_local(
    py: Python<'_>,
    config: PathBuf,
    out: PathBuf,
    threads: Option<usize>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let a = args(config, out, overrides)?;
    let sweep = load(&a)?;
    let threads = self::threads(threads);
    py.detach(|| {
        let runs = sweep.run_all(threads, false);
        cmd::write_results(&sweep, &runs, &a.out)
    })
    .map_err(error)
}

/// Shard `index` of `count` of the sweep, on `threads` threads: the shard file's bytes
/// (`rac sweep --shard`'s `shard-K-of-N.csv`).
#[pyfunction]
#[pyo3(signature = (config, index, count, threads = 1, **overrides))]
fn sweep_shard<'py>(
    py: Python<'py>,
    config: PathBuf,
    index: usize,
    count: usize,
    threads: usize,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyBytes>> {
    if index >= count {
        return Err(errors::config(format!(
            "shard: expected K/N with 0 <= K < N, got {index}/{count}"
        )));
    }
    let spec = ShardSpec { index, count };
    let sweep = load(&args(config, PathBuf::new(), overrides)?)?;
    let bytes = py
        .detach(|| {
            let runs = shard::run(&sweep, spec, threads.max(1), false);
            shard::to_csv(&sweep, spec, &runs)
        })
        .map_err(errors::run)?;
    Ok(PyBytes::new(py, &bytes))
}

/// Merges shard files (`(name, bytes)` pairs, any order) of the sweep into `runs.csv`,
/// `summary.json` and `pareto.png` under `out`, byte for byte what one local run writes;
/// returns the report.
///
/// Raises ConfigError naming the shard when they do not make up this sweep.
#[pyfunction]
#[pyo3(signature = (config, shards, out, **overrides))]
fn sweep_merge(
    py: Python<'_>,
    config: PathBuf,
    shards: Vec<(String, Vec<u8>)>,
    out: PathBuf,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let a = args(config, out, overrides)?;
    let sweep = load(&a)?;
    py.detach(|| {
        let runs = shard::merge(&sweep, &shards)?;
        cmd::write_results(&sweep, &runs, &a.out)
    })
    .map_err(error)
}

/// Adds the sweep's functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(sweep_runs, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_local, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_shard, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_merge, m)?)?;
    Ok(())
}
