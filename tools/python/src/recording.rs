//! Rows of a run's time series (`record::Row`) as numpy arrays, one per column
//! group, and recordings (`rac-controller --record`, `rac sim --csv`, plants) read back.

use crate::array::shaped;
use crate::errors;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use record::{self, Columns, Row};
use std::path::PathBuf;

/// Which of the MCAP-only columns to give.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Extra {
    /// None (a CSV file holds none).
    None,
    /// The tip-point twists (what the in-process loop computes).
    Twists,
    /// The twists and the loop timings (an MCAP recording).
    All,
}

fn column<'py, const W: usize>(
    py: Python<'py>,
    rows: &[Row],
    width: usize,
    f: impl Fn(&Row) -> &[f64; W],
) -> Bound<'py, PyAny> {
    let data = rows
        .iter()
        .flat_map(|r| f(r)[..width].iter().copied())
        .collect();
    shaped(py, &[rows.len(), width], data)
}

fn fill<'py>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    rows: &[Row],
    n: usize,
    columns: Columns,
    extra: Extra,
) -> PyResult<()> {
    let len = rows.len();
    d.set_item("t", shaped(py, &[len], rows.iter().map(|r| r.t).collect()))?;
    d.set_item(
        "state_sequence",
        shaped(py, &[len], rows.iter().map(|r| r.state_sequence).collect()),
    )?;
    if columns == Columns::Tracking {
        d.set_item("desired", column(py, rows, 7, |r| &r.desired))?;
        d.set_item("actual", column(py, rows, 7, |r| &r.actual))?;
        d.set_item("pose_error", column(py, rows, 6, |r| &r.pose_error))?;
        d.set_item("velocity_error", column(py, rows, 6, |r| &r.velocity_error))?;
        if extra != Extra::None {
            d.set_item("desired_twist", column(py, rows, 6, |r| &r.desired_twist))?;
            d.set_item("actual_twist", column(py, rows, 6, |r| &r.actual_twist))?;
        }
    }
    d.set_item("q", column(py, rows, n, |r| &r.q))?;
    d.set_item("qd", column(py, rows, n, |r| &r.qd))?;
    d.set_item("tau", column(py, rows, n, |r| &r.tau))?;
    d.set_item(
        "saturated",
        shaped(py, &[len], rows.iter().map(|r| r.saturated).collect()),
    )?;
    if extra == Extra::All {
        let times = rows.iter().flat_map(|r| r.times_ns).collect();
        d.set_item("times_ns", shaped(py, &[len, 4], times))?;
    }
    Ok(())
}

/// The rows as a dict of arrays (the tip-point twists included, as the loop computes them).
pub fn rows_dict<'py>(
    py: Python<'py>,
    rows: &[Row],
    n: usize,
    columns: Columns,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    fill(py, &d, rows, n, columns, Extra::Twists)?;
    Ok(d)
}

/// One row as a dict of arrays without the time axis (a control step's command).
pub fn row_dict<'py>(py: Python<'py>, row: &Row, n: usize) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let put = |key: &str, v: &[f64]| d.set_item(key, shaped(py, &[v.len()], v.to_vec()));
    put("tau", &row.tau[..n])?;
    d.set_item("saturated", row.saturated)?;
    put("desired", &row.desired)?;
    put("actual", &row.actual)?;
    put("pose_error", &row.pose_error)?;
    put("velocity_error", &row.velocity_error)?;
    put("desired_twist", &row.desired_twist)?;
    put("actual_twist", &row.actual_twist)?;
    Ok(d)
}

/// Reads a recording: MCAP (by its `.mcap` extension; what `--record FILE.mcap` writes)
/// or CSV (`rac sim --csv`, `--record FILE.csv`). Returns a dict: `joints` (names),
/// `columns` ("tracking" for a controller's, "joints" for a plant's), `metadata` (MCAP:
/// the `rac` record, e.g. `scenario`, `law`, `period_s`), one array per column as
/// `simulate` gives them (MCAP also `desired_twist`, `actual_twist` (T, 6) and `times_ns`
/// (T, 4): wake-up lateness, compute, state age, state → torque [ns]), and for MCAP
/// `events` (a list of (t [s], kind, text)), `telemetry` (messages counted) and
/// `truncated` (None, or why the file ends early).
///
/// Raises RunError naming the file and what is wrong.
#[pyfunction]
pub fn read_recording<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let header = if record::is_mcap(&path) {
        let r = py
            .detach(|| record::mcap::read(&path))
            .map_err(errors::run)?;
        fill(
            py,
            &d,
            &r.rows,
            r.header.joints.len(),
            r.header.columns,
            Extra::All,
        )?;
        d.set_item("events", r.events)?;
        d.set_item("telemetry", r.telemetry)?;
        d.set_item("truncated", r.truncated.map(|d| d.to_string()))?;
        r.header
    } else {
        let (header, rows) = py.detach(|| record::read_csv(&path)).map_err(errors::run)?;
        fill(
            py,
            &d,
            &rows,
            header.joints.len(),
            header.columns,
            Extra::None,
        )?;
        header
    };
    d.set_item(
        "columns",
        match header.columns {
            Columns::Tracking => "tracking",
            Columns::Joints => "joints",
        },
    )?;
    d.set_item("metadata", header.metadata)?;
    d.set_item("joints", header.joints)?;
    Ok(d)
}
