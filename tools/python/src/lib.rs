//! `udq_rac._native`, the extension module under the Python package `udq_rac`
//! (`tools/python/python/udq_rac`): the project's model, control step, closed loop, sweep,
//! monitor read side and recordings, with numpy arrays in and out. Every call that takes
//! states takes one, shape (n,), or a batch, shape (N, n), and loops over the batch in Rust
//! with the GIL released. Frames and units as in the `model` crate: the chain's base frame
//! B, SI units; 6-vectors [angular; linear] unless a docstring says otherwise.
//!
//! - `array`: numpy in and out;
//! - `errors`: the exceptions, carrying what `rac` prints;
//! - `chain`: `Chain` (FK, Jacobians, J̇q̇, H, C·q̇, G, RNEA, ABA);
//! - `udq`: `UDQ`, unit dual quaternions (one or a batch);
//! - `control`: `Controller` (the pure step), `simulate` (what `rac sim` runs);
//! - `sweep`: the sweep, whole or by shards;
//! - `monitor`: `Monitor`, what `rac monitor` reads of a running controller;
//! - `goals`: `GoalClient`, what `rac goto`, `rac waypoints`, `rac stop`, `rac hold`
//!   send to a running controller, and the statuses of its goals;
//! - `recording`: recordings (CSV, MCAP) read back into arrays.

mod array;
mod chain;
mod control;
mod errors;
mod goals;
mod monitor;
mod recording;
mod sweep;
mod udq;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<chain::Chain>()?;
    m.add_class::<udq::Udq>()?;
    m.add_class::<control::Controller>()?;
    m.add_class::<monitor::Monitor>()?;
    m.add_class::<goals::GoalClient>()?;
    m.add_function(wrap_pyfunction!(control::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(recording::read_recording, m)?)?;
    sweep::register(m)?;
    Ok(())
}
