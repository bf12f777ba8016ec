//! The exceptions: `UdqRacError` and, below it, one per kind of failure `rac` tells apart
//! by its exit status. The message is what `rac` prints after `error: `.

use pyo3::exceptions::PyException;
use pyo3::prelude::*;

pyo3::create_exception!(
    udq_rac,
    UdqRacError,
    PyException,
    "Any failure of udq_rac's native calls."
);
pyo3::create_exception!(
    udq_rac,
    ConfigError,
    UdqRacError,
    "A file, key or argument that cannot be used (rac's exit status 2): the message names the file and the key."
);
pyo3::create_exception!(
    udq_rac,
    RunError,
    UdqRacError,
    "A run that failed: a simulation, an I/O or IPC failure (rac's exit status 1)."
);
pyo3::create_exception!(
    udq_rac,
    FaultError,
    UdqRacError,
    "A control fault latched in the controller (rac's exit status 5); the controller returns it on every step until clear_fault()."
);
pyo3::create_exception!(
    udq_rac,
    MonitorError,
    UdqRacError,
    "No controller to watch, or its services failed (rac monitor's exit statuses 1 and 4)."
);

pyo3::create_exception!(
    udq_rac,
    GoalError,
    UdqRacError,
    "A goal that ended without being reached; its final status in the attributes goal_id, state, code (the reason code), reason (its name), value, lower, upper, index, reason_message (the controller's words) and status (the dict)."
);
pyo3::create_exception!(
    udq_rac,
    RejectedError,
    GoalError,
    "The controller refused the goal before the arm moved (rac's exit status 8)."
);
pyo3::create_exception!(
    udq_rac,
    SupersededError,
    GoalError,
    "Another request preempted or canceled the goal before it was reached (rac's exit status 7)."
);
pyo3::create_exception!(
    udq_rac,
    AbortedError,
    GoalError,
    "The goal ended without being reached: a fault, the controller's end, a stream's timeout (rac's exit status 9)."
);
pyo3::create_exception!(
    udq_rac,
    PeerLostError,
    UdqRacError,
    "No controller takes goals on the prefix (rac's exit status 4)."
);

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("UdqRacError", py.get_type::<UdqRacError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("FaultError", py.get_type::<FaultError>())?;
    m.add("MonitorError", py.get_type::<MonitorError>())?;
    m.add("GoalError", py.get_type::<GoalError>())?;
    m.add("RejectedError", py.get_type::<RejectedError>())?;
    m.add("SupersededError", py.get_type::<SupersededError>())?;
    m.add("AbortedError", py.get_type::<AbortedError>())?;
    m.add("PeerLostError", py.get_type::<PeerLostError>())?;
    Ok(())
}

/// A `ConfigError` with `e`'s message.
pub fn config(e: impl std::fmt::Display) -> PyErr {
    ConfigError::new_err(e.to_string())
}

/// A `RunError` with `e`'s message.
pub fn run(e: impl std::fmt::Display) -> PyErr {
    RunError::new_err(e.to_string())
}

/// The exception of an error that has an exit status: 2 → `ConfigError`, else `RunError`.
pub fn by_status(e: &(impl rt::HasExitStatus + std::fmt::Display)) -> PyErr {
    match e.exit_status() {
        rt::ExitStatus::Config => config(e),
        _ => run(e),
    }
}
