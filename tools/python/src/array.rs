//! numpy in and out: states of one configuration, shape (n,), or a batch, shape (N, n),
//! read as contiguous f64 (lists and integer arrays are converted); results as new arrays,
//! shape `item` or (N, *item).

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::borrow::Cow;

/// An array argument: one state or a batch.
pub type Input<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// A states argument read: its values, row after row, and the batch size (`None` for a
/// single state).
pub struct States<'a> {
    /// The values, C order.
    pub data: Cow<'a, [f64]>,
    /// N of an (N, n) batch.
    pub batch: Option<usize>,
}

/// A shape as Python writes it: `(3,)`, `(2, 3)`.
#[must_use]
pub fn tuple(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Reads `arg` (named `name` in errors) as states of width `n`: (n,) or (N, n), finite.
///
/// # Errors
/// `ValueError` naming the argument, the shape expected and what was given.
pub fn states<'a>(name: &str, arg: &'a Input<'_>, n: usize) -> PyResult<States<'a>> {
    let s = shaped_states(name, arg, n)?;
    if let Some(k) = s.data.iter().position(|x| !x.is_finite()) {
        let at = s
            .batch
            .map_or(format!("[{k}]"), |_| format!("[{}, {}]", k / n, k % n));
        return Err(PyValueError::new_err(format!(
            "{name}{at}: expected a finite number, got {}",
            s.data[k]
        )));
    }
    Ok(s)
}

/// [`states`] without the finiteness check (a measured state, which the controller's own
/// reflexes judge).
///
/// # Errors
/// `ValueError` naming the argument, the shape expected and what was given.
pub fn shaped_states<'a>(name: &str, arg: &'a Input<'_>, n: usize) -> PyResult<States<'a>> {
    let shape = arg.shape();
    let batch = match shape {
        [w] if *w == n => None,
        [b, w] if *w == n => Some(*b),
        _ => {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({n},) or (N, {n}), got {}",
                tuple(shape)
            )));
        }
    };
    let view = arg.as_array();
    let data = match view.to_slice() {
        Some(s) => Cow::Borrowed(s),
        None => Cow::Owned(view.iter().copied().collect()),
    };
    Ok(States { data, batch })
}

/// The batch size shared by several states arguments.
///
/// # Errors
/// `ValueError` when one is a batch and another not, or the batches differ in size.
pub fn same_batch(args: &[(&str, &States<'_>)]) -> PyResult<Option<usize>> {
    let (first, a) = args[0];
    for (name, s) in &args[1..] {
        if s.batch != a.batch {
            let show =
                |b: Option<usize>| b.map_or("one state".to_owned(), |n| format!("{n} states"));
            return Err(PyValueError::new_err(format!(
                "{name}: {} given with {} of {first}; expected the same",
                show(s.batch),
                show(a.batch)
            )));
        }
    }
    Ok(a.batch)
}

/// A new array of shape `item` (no batch) or (N, *item) from `data` in C order.
pub fn output<'py>(
    py: Python<'py>,
    batch: Option<usize>,
    item: &[usize],
    data: Vec<f64>,
) -> Bound<'py, PyAny> {
    let mut shape: Vec<usize> = batch.into_iter().collect();
    shape.extend_from_slice(item);
    ArrayD::from_shape_vec(IxDyn(&shape), data)
        .unwrap_or_else(|e| unreachable!("the output holds its shape's values: {e}"))
        .into_pyarray(py)
        .into_any()
}

/// A new array of shape `shape` from `data` in C order (of any element type).
pub fn shaped<'py, T: numpy::Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> Bound<'py, PyAny> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .unwrap_or_else(|e| unreachable!("the output holds its shape's values: {e}"))
        .into_pyarray(py)
        .into_any()
}

/// Evaluates `f` on each state of `inputs` (each of width `n`), writing `item`'s values per
/// state, the GIL released for a batch. `f` gets the state's rows and its output slice; an
/// error stops the loop and is raised with the state's index.
///
/// # Errors
/// `ValueError` for a bad argument; `on_error`'s exception for `f`'s first error.
pub fn map_states<'py, F>(
    py: Python<'py>,
    n: usize,
    inputs: &[(&str, &Input<'py>)],
    item: &[usize],
    f: F,
    on_error: fn(String) -> PyErr,
) -> PyResult<Bound<'py, PyAny>>
where
    F: Fn(&[&[f64]], &mut [f64]) -> Result<(), String> + Sync,
{
    let read = inputs
        .iter()
        .map(|(name, arg)| states(name, arg, n))
        .collect::<PyResult<Vec<_>>>()?;
    let named: Vec<(&str, &States<'_>)> = inputs.iter().map(|(n, _)| *n).zip(&read).collect();
    let batch = same_batch(&named)?;
    let width: usize = item.iter().product();
    let rows = batch.unwrap_or(1);
    let mut out = vec![0.0; rows * width];
    let run = |out: &mut [f64]| -> Result<(), String> {
        let mut args: Vec<&[f64]> = Vec::with_capacity(read.len());
        for (k, chunk) in out.chunks_exact_mut(width.max(1)).enumerate().take(rows) {
            args.clear();
            args.extend(read.iter().map(|s| &s.data[k * n..(k + 1) * n]));
            f(&args, chunk).map_err(|e| match batch {
                Some(_) => format!("state {k}: {e}"),
                None => e,
            })?;
        }
        Ok(())
    };
    let result = if batch.is_some() {
        py.detach(|| run(&mut out))
    } else {
        run(&mut out)
    };
    result.map_err(on_error)?;
    Ok(output(py, batch, item, out))
}
