//! numpy in and out: states of one configuration, shape (n,), or a batch, shape (N, n),
//! read as f64 (lists and integer arrays are converted); results written straight into new
//! arrays, shape `item` or (N, *item).
//!
//! One state is read in place, with the GIL held throughout (no Python code runs while the
//! values are read, so nothing can change them); a batch is copied first, so that the GIL
//! can be released while it is evaluated, on every core for a large one (each state alone,
//! so the same bits on any number of threads).

use numpy::{AllowTypeChange, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::borrow::Cow;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError};

/// An array argument: one state or a batch, anything numpy converts to f64.
pub type Input<'py> = Bound<'py, PyAny>;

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

/// `arg` as an f64 ndarray (itself, or numpy's conversion of it).
///
/// # Errors
/// numpy's, when it cannot be converted.
pub fn ndarray<'py>(name: &str, arg: &Input<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = arg.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    let converted: PyArrayLikeDyn<'py, f64, AllowTypeChange> = arg
        .extract()
        .map_err(|e| PyValueError::new_err(format!("{name}: expected an array of numbers: {e}")))?;
    Ok((**converted).clone())
}

/// A states argument read: its values, row after row, and the batch size (`None` for a
/// single state).
pub struct States<'a> {
    /// The values, C order.
    pub data: Cow<'a, [f64]>,
    /// N of an (N, n) batch.
    pub batch: Option<usize>,
}

/// The values of `a`: borrowed when `borrow` and C-contiguous, else copied.
fn values<'a>(a: &'a Bound<'_, PyArrayDyn<f64>>, borrow: bool) -> Cow<'a, [f64]> {
    // SAFETY: read with the GIL held, by the caller's contract (a borrowed slice is used
    // only while the GIL is held; a copy is taken otherwise), so no Python code mutates
    // the array meanwhile.
    // (`as_slice` also takes a Fortran-ordered array, in its memory order: only C order
    // is read as it lies.)
    unsafe {
        match a.as_slice() {
            Ok(s) if borrow && a.is_c_contiguous() => Cow::Borrowed(s),
            Ok(s) if a.is_c_contiguous() => Cow::Owned(s.to_vec()),
            _ => Cow::Owned(a.as_array().iter().copied().collect()),
        }
    }
}

/// Reads `a` (named `name` in errors) as states of width `n`: (n,) or (N, n), finite. One
/// state is borrowed (use it with the GIL held), a batch copied.
///
/// # Errors
/// `ValueError` naming the argument, the shape expected and what was given, or the first
/// value that is not finite.
pub fn states<'a>(name: &str, a: &'a Bound<'_, PyArrayDyn<f64>>, n: usize) -> PyResult<States<'a>> {
    let s = shaped_states(name, a, n)?;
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
pub fn shaped_states<'a>(
    name: &str,
    a: &'a Bound<'_, PyArrayDyn<f64>>,
    n: usize,
) -> PyResult<States<'a>> {
    let batch = match a.shape() {
        [w] if *w == n => None,
        [b, w] if *w == n => Some(*b),
        shape => {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({n},) or (N, {n}), got {}",
                tuple(shape)
            )));
        }
    };
    Ok(States {
        data: values(a, batch.is_none()),
        batch,
    })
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

/// A new array of shape `shape`, filled by `fill` (C order).
pub fn filled<'py, T: numpy::Element, E>(
    py: Python<'py>,
    shape: &[usize],
    fill: impl FnOnce(&mut [T]) -> Result<(), E>,
) -> Result<Bound<'py, PyAny>, E> {
    // SAFETY: a new C-ordered array that no one else holds yet; every element is written
    // by `fill`, or the array is dropped unread.
    unsafe {
        let a = PyArrayDyn::<T>::new(py, shape, false);
        let s = a
            .as_slice_mut()
            .unwrap_or_else(|e| unreachable!("a new array is contiguous: {e}"));
        fill(s)?;
        Ok(a.into_any())
    }
}

/// A new array of shape `shape` from `data` in C order (of any element type).
pub fn shaped<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> Bound<'py, PyAny> {
    filled::<T, std::convert::Infallible>(py, shape, |s| {
        s.copy_from_slice(&data);
        Ok(())
    })
    .unwrap_or_else(|e| match e {})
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
    shaped(py, &shape, data)
}

/// Evaluates `f` on each state of `inputs` (each of width `n`), writing `item`'s values per
/// state into the result, the GIL released for a batch. `f` gets the state's rows and its
/// output slice; an error stops the loop and is raised with the state's index.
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
    let [out] = map_states_into(py, n, inputs, [item], |a, [o]| f(a, o), on_error)?;
    Ok(out)
}

/// [`map_states`] with `K` results per state, each of its own shape.
///
/// # Errors
/// As [`map_states`].
pub fn map_states_into<'py, const K: usize, F>(
    py: Python<'py>,
    n: usize,
    inputs: &[(&str, &Input<'py>)],
    items: [&[usize]; K],
    f: F,
    on_error: fn(String) -> PyErr,
) -> PyResult<[Bound<'py, PyAny>; K]>
where
    F: Fn(&[&[f64]], [&mut [f64]; K]) -> Result<(), String> + Sync,
{
    let arrays = inputs
        .iter()
        .map(|(name, arg)| ndarray(name, arg))
        .collect::<PyResult<Vec<_>>>()?;
    let read = inputs
        .iter()
        .zip(&arrays)
        .map(|((name, _), a)| states(name, a, n))
        .collect::<PyResult<Vec<_>>>()?;
    let batch = if read.len() == 1 {
        read[0].batch
    } else {
        let named: Vec<(&str, &States<'_>)> = inputs.iter().map(|(n, _)| *n).zip(&read).collect();
        same_batch(&named)?
    };
    let widths: [usize; K] = items.map(|item| item.iter().product());
    // SAFETY: new C-ordered arrays that no one else holds yet; `run` writes every element
    // (or fails, and they are dropped unread).
    let outputs: [Bound<'py, PyArrayDyn<f64>>; K] = items.map(|item| {
        let mut shape: Vec<usize> = batch.into_iter().collect();
        shape.extend_from_slice(item);
        unsafe { PyArrayDyn::<f64>::new(py, shape, false) }
    });
    let slices: [&mut [f64]; K] = core::array::from_fn(|i| unsafe {
        outputs[i]
            .as_slice_mut()
            .unwrap_or_else(|e| unreachable!("a new array is contiguous: {e}"))
    });
    let rows = batch.unwrap_or(1);
    // Rows `range` into `slices`, which hold those rows' results.
    let run = |range: Range<usize>, mut slices: [&mut [f64]; K]| -> Result<(), String> {
        let mut args: [&[f64]; 4] = [&[]; 4];
        for (i, k) in range.enumerate() {
            for (arg, s) in args.iter_mut().zip(&read) {
                *arg = &s.data[k * n..(k + 1) * n];
            }
            let chunks: [&mut [f64]; K] = {
                let mut it = slices.iter_mut().zip(widths);
                core::array::from_fn(|_| {
                    let (s, w) = it.next().unwrap_or_else(|| unreachable!("K slices"));
                    &mut s[i * w..(i + 1) * w]
                })
            };
            f(&args[..read.len()], chunks).map_err(|e| match batch {
                Some(_) => format!("state {k}: {e}"),
                None => e,
            })?;
        }
        Ok(())
    };
    match batch {
        None => run(0..1, slices),
        Some(_) => py.detach(|| in_parallel(rows, widths, slices, run)),
    }
    .map_err(on_error)?;
    Ok(outputs.map(Bound::into_any))
}

/// Fewest rows of a batch worth a thread of their own.
const ROWS_PER_THREAD: usize = 512;

/// Rows a thread takes at a time: few enough that a thread slowed by other work on its
/// core leaves the rest of the batch to the others, enough that taking the next block (a
/// lock) costs nothing beside the block's arithmetic (0.1 ms and more).
const BLOCK_ROWS: usize = 256;

/// A block of a batch: its rows and their results (`K` slices).
type Block<'a, const K: usize> = (Range<usize>, [&'a mut [f64]; K]);

/// `run` over rows `0..rows` whose results `slices` hold (`widths` values a row each), in
/// blocks of [`BLOCK_ROWS`] taken in order by up to every core (the calling thread one of
/// them) for a large batch, so a core shared with other work does less of it; the error
/// of the lowest row that failed. Each row is computed alone, so the split changes no bit.
fn in_parallel<const K: usize, F>(
    rows: usize,
    widths: [usize; K],
    slices: [&mut [f64]; K],
    run: F,
) -> Result<(), String>
where
    F: Fn(Range<usize>, [&mut [f64]; K]) -> Result<(), String> + Sync,
{
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let threads = cores.min(rows / ROWS_PER_THREAD).max(1);
    if threads == 1 {
        return run(0..rows, slices);
    }
    let blocks = blocks(rows, widths, slices);
    let next = Mutex::new(blocks.into_iter());
    let failed = AtomicBool::new(false);
    // Runs blocks until none is left or one failed, and returns that block's first row
    // and error. Blocks are taken in row order, so every block below a failed one was
    // taken before it and still runs to its end (or its own error): the lowest failing
    // row's error is among those returned.
    let worker = || -> Option<(usize, String)> {
        while !failed.load(Ordering::Relaxed) {
            // (The lock is held only to take a block, never while one runs: nothing
            // panics holding it.)
            let (range, mine) = next.lock().unwrap_or_else(PoisonError::into_inner).next()?;
            let start = range.start;
            if let Err(e) = run(range, mine) {
                failed.store(true, Ordering::Relaxed);
                return Some((start, e));
            }
        }
        None
    };
    let first = std::thread::scope(|scope| {
        let handles: Vec<_> = (1..threads).map(|_| scope.spawn(worker)).collect();
        let mut first = worker();
        for h in handles {
            let e = h
                .join()
                .unwrap_or_else(|_| Some((0, "a worker thread panicked".to_owned())));
            first = match (first, e) {
                (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
                (a, b) => a.or(b),
            };
        }
        first
    });
    first.map_or(Ok(()), |(_, e)| Err(e))
}

/// Rows `0..rows` in blocks of [`BLOCK_ROWS`], each with its rows' part of `slices`.
fn blocks<const K: usize>(
    rows: usize,
    widths: [usize; K],
    mut rest: [&mut [f64]; K],
) -> Vec<Block<'_, K>> {
    let mut blocks = Vec::with_capacity(rows.div_ceil(BLOCK_ROWS));
    let mut start = 0;
    while start < rows {
        let end = (start + BLOCK_ROWS).min(rows);
        let mine: [&mut [f64]; K] = core::array::from_fn(|i| {
            let (a, b) = core::mem::take(&mut rest[i]).split_at_mut((end - start) * widths[i]);
            rest[i] = b;
            a
        });
        blocks.push((start..end, mine));
        start = end;
    }
    blocks
}
