//! The control law from Python: `Controller`, the pure step of `controller::step` on a
//! scenario's chain and settings; `simulate`, the in-process closed loop `rac sim` runs
//! (`tools::closed_loop`), returning its time series as arrays and its figures as `rac sim`
//! prints them.

use crate::array::{Input, ndarray, shaped_states};
use crate::errors::{self, FaultError};
use crate::recording;
use controller::fault::Fault;
use controller::step::Controller as Step;
use model::ArmState;
use nalgebra::SVector;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use record::{Columns, Row};
use scenario::Scenario;
use scenario::{Gain, LawKind};
use std::path::PathBuf;
use tools::closed_loop;

/// What a scenario's run may be changed in from Python; each is checked like the file's key.
#[derive(Default)]
struct Overrides {
    physics_rate_hz: Option<f64>,
    integrator: Option<String>,
    law: Option<String>,
    kp: Option<f64>,
    kv: Option<f64>,
    duration: Option<f64>,
}

const OVERRIDES: &str = "physics_rate_hz, integrator, law, kp, kv, duration";

impl Overrides {
    fn from_kwargs(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut o = Self::default();
        let Some(kwargs) = kwargs else { return Ok(o) };
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            let bad = |e: PyErr| PyTypeError::new_err(format!("{key}: {e}"));
            match key.as_str() {
                "physics_rate_hz" => o.physics_rate_hz = value.extract().map_err(bad)?,
                "integrator" => o.integrator = value.extract().map_err(bad)?,
                "law" => o.law = value.extract().map_err(bad)?,
                "kp" => o.kp = value.extract().map_err(bad)?,
                "kv" => o.kv = value.extract().map_err(bad)?,
                "duration" => o.duration = value.extract().map_err(bad)?,
                _ => {
                    return Err(PyTypeError::new_err(format!(
                        "unknown override '{key}'; expected one of {OVERRIDES}"
                    )));
                }
            }
        }
        Ok(o)
    }

    /// The scenario file with these overrides, every section checked.
    fn load(&self, file: &std::path::Path) -> PyResult<Scenario> {
        let mut s = Scenario::load(file).map_err(errors::config)?;
        let arg = |key: &str, e: String| errors::config(format!("{key}: {e}"));
        if let Some(rate) = self.physics_rate_hz {
            s.plant.physics_rate_hz = rate;
        }
        if let Some(i) = &self.integrator {
            s.plant.integrator =
                tools::accuracy::parse_integrator(i).map_err(|e| arg("integrator", e))?;
        }
        if let Some(law) = &self.law {
            s.control.law = match law.as_str() {
                "coupled" => LawKind::Coupled,
                "decoupled" => LawKind::Decoupled,
                _ => {
                    return Err(arg(
                        "law",
                        format!("expected 'coupled' or 'decoupled', got '{law}'"),
                    ));
                }
            };
        }
        if let Some(kp) = self.kp {
            s.control.kp = Gain::Uniform(kp);
        }
        if let Some(kv) = self.kv {
            s.control.kv = Gain::Uniform(kv);
        }
        if let Some(d) = self.duration {
            s.run.duration = Some(d);
        }
        s.check().map_err(errors::config)?;
        Ok(s)
    }
}

/// The step for any joint count.
trait Stepper: Send + Sync {
    fn step(&mut self, q: &[f64], qd: &[f64], t: f64) -> Result<Row, Fault>;
    fn fault(&self) -> Option<Fault>;
    fn clear_fault(&mut self);
}

impl<const N: usize> Stepper for Step<N> {
    fn step(&mut self, q: &[f64], qd: &[f64], t: f64) -> Result<Row, Fault> {
        let state = ArmState {
            q: SVector::from_column_slice(q),
            qd: SVector::from_column_slice(qd),
        };
        Step::step(self, &state, t).map(|c| c.to_row(t, 0, &state))
    }

    fn fault(&self) -> Option<Fault> {
        Step::fault(self)
    }

    fn clear_fault(&mut self) {
        Step::clear_fault(self);
    }
}

fn stepper<const N: usize>(s: &Scenario) -> PyResult<Box<dyn Stepper>> {
    let chain = s.chain::<N>().map_err(errors::config)?;
    let settings = controller::scenario::settings(s, &chain).map_err(errors::config)?;
    Ok(Box::new(Step::new(chain, settings)))
}

/// The controller of a scenario: its chain, law, gains, trajectory and reflexes, stepped
/// from Python. Not thread-safe to share: one caller steps it.
#[pyclass(module = "udq_rac")]
pub struct Controller {
    inner: Box<dyn Stepper>,
    n: usize,
}

#[pymethods]
impl Controller {
    /// The controller of `scenario` (its `[robot]`, `[control]`, `[trajectory]`), with
    /// overrides `law` ("coupled" or "decoupled"), `kp` [1/s²], `kv` [1/s] (every axis).
    ///
    /// Raises ConfigError naming the file and the key.
    #[staticmethod]
    #[pyo3(signature = (scenario, **overrides))]
    fn from_scenario(scenario: PathBuf, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let s = Overrides::from_kwargs(overrides)?.load(&scenario)?;
        let n = s.chain.dof();
        let inner = model::with_dof!(n, stepper(&s), otherwise Err(errors::config(format!(
            "{}: {n} joints: only 1 to {} are supported", scenario.display(), protocol::MAX_JOINTS))))?;
        Ok(Self { inner, n })
    }

    /// Joint count n.
    #[getter]
    fn dof(&self) -> usize {
        self.n
    }

    /// One control step at time `t` [s] since the trajectory's start, on the measured joint
    /// positions `q` [rad or m] and velocities `qd`, shape (n,). Returns a dict: `tau` (n,)
    /// [N·m or N] after saturation, `saturated` (bit i: joint i clamped), `desired` and
    /// `actual` tip poses (7,) (position [m], quaternion w x y z, base frame), `pose_error`
    /// (6,) (p_d − p_c [m], rotation vector of q_d·q_c* [rad]), `velocity_error` (6,)
    /// ([ω_d − ω_c; ṗ_d − ṗ_c] at the tip point), `desired_twist` and `actual_twist` (6,)
    /// ([ω; ṗ] of the tip point).
    ///
    /// Raises FaultError when a reflex fires or a value is not finite; the fault latches
    /// (every later step raises it) until clear_fault().
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        q: Input<'py>,
        qd: Input<'py>,
        t: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (qa, qda) = (ndarray("q", &q)?, ndarray("qd", &qd)?);
        let (qs, qds) = (
            shaped_states("q", &qa, self.n)?,
            shaped_states("qd", &qda, self.n)?,
        );
        if qs.batch.is_some() || qds.batch.is_some() {
            return Err(PyTypeError::new_err(format!(
                "q, qd: one state of shape ({},) per step",
                self.n
            )));
        }
        let row = self
            .inner
            .step(&qs.data, &qds.data, t)
            .map_err(|f| FaultError::new_err(f.to_string()))?;
        recording::row_dict(py, &row, self.n)
    }

    /// The latched fault's message, or None.
    #[getter]
    fn fault(&self) -> Option<String> {
        self.inner.fault().map(|f| f.to_string())
    }

    /// Clears the latched fault: the explicit request to resume.
    fn clear_fault(&mut self) {
        self.inner.clear_fault();
    }
}

/// Runs `scenario` in-process as `rac sim` does (the plant's simulated arm and the
/// controller's step at the control rate, no IPC) and returns its time series and figures.
///
/// Overrides: `physics_rate_hz` [Hz] and `integrator` (`rac sim`'s flags), `law`, `kp`,
/// `kv`, `duration` [s] (`run.duration`); `window_from` [s] starts Table 1's window
/// (`rac sim --from`, 2 s).
///
/// Returns a dict: `joints` (names), `period` [s], one array per column of the run's CSV
/// (`t` (T,), `state_sequence`, `desired`, `actual` (T, 7), `pose_error`,
/// `velocity_error`, `desired_twist`, `actual_twist` (T, 6), `q`, `qd`, `tau` (T, n),
/// `saturated` (T,)), of the TRUE state and tip; `summary`, `fault` and `beyond_limits`
/// (the joints that left their URDF limits), what `rac sim` prints, parsed; `json`, that
/// text itself.
///
/// Raises ConfigError (a file, key or override), RunError (the simulation failed).
#[pyfunction]
#[pyo3(signature = (scenario, window_from = 2.0, **overrides))]
pub fn simulate<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    window_from: f64,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = Overrides::from_kwargs(overrides)?.load(&scenario)?;
    let log = py
        .detach(|| closed_loop::run(&s))
        .map_err(|e| errors::by_status(&tools::cmd::sim::SimError::from(e)))?;
    let json = tools::cmd::sim::outcome(&s, &log, window_from).to_string();
    let d = recording::rows_dict(py, &log.rows, log.joints.len(), Columns::Tracking)?;
    d.set_item("joints", log.joints.clone())?;
    d.set_item("period", log.period)?;
    let parsed = py.import("json")?.call_method1("loads", (&json,))?;
    d.set_item("summary", parsed.get_item("summary")?)?;
    d.set_item("fault", parsed.get_item("fault")?)?;
    d.set_item("beyond_limits", parsed.get_item("beyond_limits")?)?;
    d.set_item("json", json)?;
    Ok(d)
}
