//! `Monitor`: the read side of a running system, what `rac monitor` reads: the
//! controller's telemetry and histogram snapshots (rebuilt into the same HDR histograms and
//! the same `--json` summary, `tools::cmd::monitor::stats`) and, on request, the plant's
//! joint states. A plain iceoryx2 subscriber: it opens the services, never creates them,
//! never publishes, so it attaches and detaches at any time without disturbing the loop.
//! Every sample is untrusted: snapshots are validated before they count, a joint state's
//! joint count is checked before its arrays are read.

use crate::array::shaped;
use crate::errors::{self, MonitorError};
use protocol::controller_to_monitor::{LatencyStats, Metric, Telemetry};
use protocol::ipc::{MonitorPorts, Namespace};
use protocol::plant_to_controller::JointState;
use protocol::service::ServiceNames;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tools::cmd::monitor::{MonitorState, POLL_PERIOD};

/// A monitor of the controller on one service prefix.
#[pyclass(module = "udq_rac", unsendable)]
pub struct Monitor {
    prefix: String,
    ports: MonitorPorts,
    state: MonitorState,
    joint_state: Option<JointState>,
    states_received: u64,
    /// Whether to read the plant's joint states.
    states: bool,
    /// When to try again to open services not open yet.
    next_try: Instant,
}

/// How often a service that could not be opened yet is tried again (as `rac monitor`).
const RETRY_PERIOD: Duration = Duration::from_millis(100);

fn latency<'py>(py: Python<'py>, s: &LatencyStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("count", s.count)?;
    d.set_item("p50_ns", s.p50_ns)?;
    d.set_item("p99_ns", s.p99_ns)?;
    d.set_item("p999_ns", s.p999_ns)?;
    d.set_item("max_ns", s.max_ns)?;
    Ok(d)
}

fn telemetry<'py>(py: Python<'py>, t: &Telemetry) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("sequence", t.sequence)?;
    d.set_item("timestamp_ns", t.timestamp_ns)?;
    d.set_item("controller_instance", t.controller_instance)?;
    d.set_item("controller_start_ns", t.controller_start_ns)?;
    d.set_item("plant_instance", t.plant_instance)?;
    d.set_item("ticks", t.ticks)?;
    d.set_item("overruns", t.overruns)?;
    d.set_item("late_states", t.late_states)?;
    d.set_item("reused_states", t.reused_states)?;
    d.set_item("skipped_states", t.skipped_states)?;
    d.set_item("fault_count", t.fault_count)?;
    d.set_item("last_state_sequence", t.last_state_sequence)?;
    d.set_item("last_command_sequence", t.last_command_sequence)?;
    d.set_item("control_rate_hz", t.control_rate_hz)?;
    d.set_item("position_error_m", t.position_error_m)?;
    d.set_item("orientation_error_rad", t.orientation_error_rad)?;
    d.set_item(
        "tip_position_desired_m",
        shaped(py, &[3], t.tip_position_desired_m.to_vec()),
    )?;
    d.set_item(
        "tip_position_actual_m",
        shaped(py, &[3], t.tip_position_actual_m.to_vec()),
    )?;
    d.set_item(
        "tip_orientation_desired",
        shaped(py, &[4], t.tip_orientation_desired.to_vec()),
    )?;
    d.set_item(
        "tip_orientation_actual",
        shaped(py, &[4], t.tip_orientation_actual.to_vec()),
    )?;
    d.set_item("contact_ticks", t.contact_ticks)?;
    d.set_item("contact_force_n", t.contact_force_n)?;
    d.set_item("max_contact_force_n", t.max_contact_force_n)?;
    for m in Metric::ALL {
        let s = match m {
            Metric::WakeLateness => &t.wake_lateness,
            Metric::ComputeTime => &t.compute_time,
            Metric::StateAge => &t.state_age,
            Metric::StateToTorque => &t.state_to_torque,
        };
        d.set_item(m.as_str(), latency(py, s)?)?;
    }
    d.set_item("fault_code", t.fault_code)?;
    d.set_item("faulted", t.is_faulted())?;
    d.set_item(
        "timing_mode",
        t.timing_mode()
            .map(|m| format!("{m:?}").to_lowercase())
            .ok(),
    )?;
    d.set_item("law", t.law().map(|l| format!("{l:?}").to_lowercase()).ok())?;
    Ok(d)
}

fn metric(name: &str) -> PyResult<Metric> {
    Metric::ALL
        .into_iter()
        .find(|m| m.as_str() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = Metric::ALL.iter().map(|m| m.as_str()).collect();
            PyValueError::new_err(format!(
                "metric: expected one of {}, got '{name}'",
                names.join(", ")
            ))
        })
}

impl Monitor {
    /// Takes every sample waiting; the number taken.
    fn drain(&mut self) -> PyResult<usize> {
        let now = Instant::now();
        if now >= self.next_try {
            self.next_try = now + RETRY_PERIOD;
            // A service that does not exist yet is not an error: it is tried again.
            let _ = self.ports.open_missing();
            if self.states {
                let _ = self.ports.watch_states();
            }
        }
        let mut taken = 0;
        while let Some(t) = self.ports.telemetry().map_err(errors::run)? {
            self.state.on_telemetry(&t);
            taken += 1;
        }
        while let Some(s) = self.ports.histograms().map_err(errors::run)? {
            // A refused snapshot is counted in the summary's `snapshots.invalid`.
            let _ = self.state.on_snapshot(&s);
            taken += 1;
        }
        while let Some(s) = self.ports.state().map_err(errors::run)? {
            if s.checked_joint_count().is_ok() {
                self.joint_state = Some(s);
                self.states_received += 1;
            }
            taken += 1;
        }
        Ok(taken)
    }
}

#[pymethods]
impl Monitor {
    /// Attaches to the controller publishing on service prefix `prefix` (`rac monitor
    /// --prefix`), under the iceoryx2 root `ipc_root` (default: the user's runtime
    /// directory, as every process of the project). With `states`, the plant's joint
    /// states are read too. Nothing needs to run yet: services are opened as they appear.
    ///
    /// Raises ConfigError for a bad prefix or a namespace that is not the user's, RunError
    /// when iceoryx2 fails.
    #[new]
    #[pyo3(signature = (prefix = protocol::service::DEFAULT_PREFIX.to_owned(), ipc_root = None, states = false))]
    fn new(prefix: String, ipc_root: Option<PathBuf>, states: bool) -> PyResult<Self> {
        let names =
            ServiceNames::new(&prefix).map_err(|e| errors::config(format!("prefix: {e}")))?;
        let namespace = Namespace::open(ipc_root.as_deref()).map_err(errors::config)?;
        let ports = MonitorPorts::new(&names, &namespace).map_err(errors::run)?;
        Ok(Self {
            prefix,
            ports,
            state: MonitorState::default(),
            joint_state: None,
            states_received: 0,
            states,
            next_try: Instant::now(),
        })
    }

    /// Takes every sample waiting (telemetry, histogram snapshots, joint states) and
    /// returns how many; never blocks.
    fn poll(&mut self) -> PyResult<usize> {
        self.drain()
    }

    /// Polls every 20 ms until a telemetry sample has arrived, at most `timeout` [s].
    ///
    /// Raises MonitorError with `rac monitor`'s message when none came.
    #[pyo3(signature = (timeout = 3.0))]
    fn wait(&mut self, py: Python<'_>, timeout: f64) -> PyResult<()> {
        let start = Instant::now();
        let limit = Duration::try_from_secs_f64(timeout).map_err(|_| {
            PyValueError::new_err(format!("timeout: expected seconds ≥ 0, got {timeout}"))
        })?;
        loop {
            self.drain()?;
            if self.state.latest.is_some() {
                return Ok(());
            }
            if start.elapsed() >= limit {
                return Err(MonitorError::new_err(format!(
                    "no controller answered on prefix '{}' within {:.1} s",
                    self.prefix,
                    start.elapsed().as_secs_f64()
                )));
            }
            py.check_signals()?;
            py.detach(|| std::thread::sleep(POLL_PERIOD));
        }
    }

    /// The newest telemetry sample as a dict (counters since the controller started,
    /// tracking errors [m, rad], tip positions [m], cumulative latency percentiles [ns]),
    /// or None before the first.
    #[getter]
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.state
            .latest
            .as_ref()
            .map(|t| telemetry(py, t))
            .transpose()
    }

    /// Telemetry samples received since attach.
    #[getter]
    fn telemetry_received(&self) -> u64 {
        self.state.telemetry_received
    }

    /// `rac monitor --json`'s summary of what was received so far (latencies in µs from the
    /// rebuilt histograms, or the telemetry's percentiles before any snapshot), or None
    /// before the first telemetry sample.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(s) = self.state.summary() else {
            return Ok(None);
        };
        let json = serde_json::to_string(&s).map_err(errors::run)?;
        Ok(Some(py.import("json")?.call_method1("loads", (json,))?))
    }

    /// The HDR histogram of `metric` ("wake_lateness", "compute_time", "state_age",
    /// "state_to_torque") rebuilt from every snapshot received: (values [ns], counts), one
    /// entry per recorded bucket (a value inside it), ascending; None before the first.
    fn histogram<'py>(
        &self,
        py: Python<'py>,
        metric: &str,
    ) -> PyResult<Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>> {
        let m = self::metric(metric)?;
        Ok(self.state.histograms.total(m).map(|h| {
            let (values, counts): (Vec<u64>, Vec<u64>) = h
                .iter_recorded()
                .map(|v| (v.value_iterated_to(), v.count_at_value()))
                .unzip();
            (
                shaped(py, &[values.len()], values),
                shaped(py, &[counts.len()], counts),
            )
        }))
    }

    /// The newest joint state of the plant (with `states=True`): `sequence`,
    /// `timestamp_ns`, `plant_time_ns`, `q`, `qd`, `tau_measured` (n,) [rad or m, rad/s or
    /// m/s, N·m or N], `status` bits, `foreign_commands`; None before the first.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(s) = &self.joint_state else {
            return Ok(None);
        };
        let n = s.checked_joint_count().unwrap_or(0);
        let d = PyDict::new(py);
        d.set_item("sequence", s.sequence)?;
        d.set_item("timestamp_ns", s.timestamp_ns)?;
        d.set_item("plant_time_ns", s.plant_time_ns)?;
        d.set_item("plant_instance", s.plant_instance)?;
        d.set_item("q", shaped(py, &[n], s.q[..n].to_vec()))?;
        d.set_item("qd", shaped(py, &[n], s.qd[..n].to_vec()))?;
        d.set_item(
            "tau_measured",
            shaped(py, &[n], s.tau_measured[..n].to_vec()),
        )?;
        d.set_item("status", s.status.bits())?;
        d.set_item("foreign_commands", s.foreign_commands)?;
        Ok(Some(d))
    }

    /// Joint states received since attach.
    #[getter]
    fn states_received(&self) -> u64 {
        self.states_received
    }
}
