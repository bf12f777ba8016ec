//! `GoalClient`: the write side of a running system, what `rac goto`, `rac waypoints`,
//! `rac stop`, `rac hold` and `rac goal-status` do (`protocol/RUNTIME.md`, section 11), on
//! [`tools::goal_client::GoalClient`]: the same services, ids, sequence and authority (any
//! process of the robot's user; the controller checks every goal against its scenario's
//! `[goals]`, whoever sends it). It keeps the newest status of each of its own goals, so
//! several can be followed at once (of the finished ones, the newest `keep_finished` by
//! goal id: a long-running script's client stays bounded); a final one raises the exception of `rac`'s exit
//! status (`RejectedError` 8, `SupersededError` 7, `AbortedError` 9).
//!
//! Frames and units: positions [m] and unit quaternions (w, x, y, z) of the chain's tip in
//! the controller's base frame B ("base"), as an offset from the current reference pose in
//! B's axes ("relative"), or in the current reference tip's own frame ("tip"); limits
//! [translation, rotation] in m/s, rad/s and their derivatives; durations [s].

use crate::array::{Input, ndarray, tuple};
use crate::errors::{self, AbortedError, PeerLostError, RejectedError, SupersededError};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use numpy::{PyArrayMethods, PyUntypedArrayMethods};
use protocol::client_to_controller::{
    Frame, GoalKind, GoalPose, GoalRequest, MAX_WAYPOINTS, RequestFlags,
};
use protocol::controller_to_client::{GoalState, GoalStatus};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::{BTreeSet, HashMap};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tools::goal_client::{self, GoalError, Target};

/// How long a wait sleeps between looks at the statuses (the GIL released).
const POLL: Duration = Duration::from_millis(2);
/// How often opening the goal services is tried again while `connect` lasts (as `rac`).
const RETRY: Duration = Duration::from_millis(50);

/// Finished goals whose final status a client keeps by default (the newest, by goal id).
const KEEP_FINISHED: usize = 4096;

/// A goal client of the controller on one service prefix.
#[pyclass(module = "udq_rac", unsendable)]
pub struct GoalClient {
    client: goal_client::GoalClient,
    /// The newest status of each of this client's goals, by goal id: every unfinished
    /// goal's, and the final ones of the newest `keep_finished` finished goals.
    statuses: HashMap<u64, GoalStatus>,
    /// The ids of the finished goals in `statuses`.
    finished: BTreeSet<u64>,
    /// How many finished goals' statuses are kept.
    keep_finished: usize,
    /// The highest id of a finished goal forgotten (0: none).
    forgotten: u64,
    /// The highest goal id sent (ids are 1, 2, … per client).
    last_goal: u64,
    /// The live stream: its goal id and frame.
    stream: Option<(u64, Frame)>,
}

/// A status's state in snake case ("setpoint_refused"), "unknown" for a value that names
/// none.
fn state_name(s: &GoalStatus) -> String {
    let Ok(state) = s.state() else {
        return "unknown".into();
    };
    let mut out = String::new();
    for (k, c) in state.name().chars().enumerate() {
        if c.is_ascii_uppercase() && k > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// A status as a dict (the fields of `GoalStatus`, `rac goal-status --json`'s keys).
fn status_dict<'py>(py: Python<'py>, s: &GoalStatus) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("goal_id", s.goal_id)?;
    d.set_item("state", state_name(s))?;
    d.set_item("reason_code", s.reason)?;
    d.set_item(
        "reason",
        s.reason().ok().flatten().map(|r| r.name().to_owned()),
    )?;
    d.set_item("value", s.value)?;
    d.set_item("lower", s.lower)?;
    d.set_item("upper", s.upper)?;
    d.set_item("index", s.index)?;
    d.set_item("message", s.message())?;
    d.set_item("time_s", s.time_s)?;
    d.set_item("progress", s.progress)?;
    d.set_item("remaining_s", s.remaining_s)?;
    d.set_item("duration_s", s.duration_s)?;
    d.set_item("waypoint", s.waypoint)?;
    d.set_item("sequence", s.sequence)?;
    d.set_item("request_sequence", s.request_sequence)?;
    d.set_item("controller_instance", s.controller_instance)?;
    d.set_item("client_instance", s.client_instance)?;
    Ok(d)
}

/// The exception of `e`: a final status's (`RejectedError`, `SupersededError`,
/// `AbortedError`, carrying `goal_id`, `state`, `code`, `reason`, `value`, `lower`,
/// `upper`, `index`, `reason_message` and `status`), `PeerLostError` for no controller,
/// else `ConfigError` or `RunError` by its exit status.
fn goal_error(py: Python<'_>, e: &GoalError) -> PyErr {
    let (err, status) = match e {
        GoalError::Rejected { status, .. } => (RejectedError::new_err(e.to_string()), status),
        GoalError::Superseded { status, .. } => (SupersededError::new_err(e.to_string()), status),
        GoalError::Aborted { status, .. } => (AbortedError::new_err(e.to_string()), status),
        GoalError::NoController { .. } => return PeerLostError::new_err(e.to_string()),
        _ => return errors::by_status(e),
    };
    if let Err(failed) = annotate(py, &err, status) {
        return failed;
    }
    err
}

/// Sets the attributes of a final status's exception.
fn annotate(py: Python<'_>, err: &PyErr, s: &GoalStatus) -> PyResult<()> {
    let v = err.value(py);
    v.setattr("goal_id", s.goal_id)?;
    v.setattr("state", state_name(s))?;
    v.setattr("code", s.reason)?;
    v.setattr(
        "reason",
        s.reason().ok().flatten().map(|r| r.name().to_owned()),
    )?;
    v.setattr("value", s.value)?;
    v.setattr("lower", s.lower)?;
    v.setattr("upper", s.upper)?;
    v.setattr("index", s.index)?;
    v.setattr("reason_message", s.message())?;
    v.setattr("status", status_dict(py, s)?)?;
    Ok(())
}

/// A frame's name: "base", "relative", "tip".
fn frame(name: &str) -> PyResult<Frame> {
    match name {
        "base" => Ok(Frame::Base),
        "relative" => Ok(Frame::Relative),
        "tip" => Ok(Frame::Tool),
        _ => Err(PyValueError::new_err(format!(
            "frame: expected 'base', 'relative' or 'tip', got '{name}'"
        ))),
    }
}

/// The values of an f64 array argument and its shape.
fn values(name: &str, arg: &Input<'_>) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let a = ndarray(name, arg)?;
    let shape = a.shape().to_vec();
    // A copy in C order (`as_array` iterates in logical order, whatever the layout).
    let v = a.readonly().as_array().iter().copied().collect();
    Ok((v, shape))
}

/// The quaternion (w, x, y, z) of a 4×4 homogeneous transform's rotation, stored row after
/// row in `m`.
fn rotation_of(name: &str, m: &[f64]) -> PyResult<[f64; 4]> {
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let off = (r.transpose() * r - Matrix3::identity()).norm();
    let bottom = [m[12], m[13], m[14], m[15]];
    if !(off < 1e-6 && r.determinant() > 0.0 && bottom == [0.0, 0.0, 0.0, 1.0]) {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a homogeneous transform (rotation with ‖RᵀR − I‖ < 1e-6 and \
             det R > 0, last row [0, 0, 0, 1]); got ‖RᵀR − I‖ = {off:.3e}, det R = {:.6}, \
             last row {bottom:?}",
            r.determinant()
        )));
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(model::udq::wxyz(&q))
}

/// One pose from `v[at..]` of a (7,) [x, y, z, qw, qx, qy, qz] row or a 4×4 matrix.
fn pose_at(name: &str, v: &[f64], matrix: bool) -> PyResult<GoalPose> {
    if matrix {
        Ok(GoalPose {
            position: [v[3], v[7], v[11]],
            orientation: rotation_of(name, v)?,
        })
    } else {
        Ok(GoalPose {
            position: [v[0], v[1], v[2]],
            orientation: [v[3], v[4], v[5], v[6]],
        })
    }
}

/// The poses of an argument: one pose (`batch` false: (7,) or (4, 4)) or several (`batch`:
/// (N, 7) or (N, 4, 4)).
fn poses(name: &str, arg: &Input<'_>, batch: bool) -> PyResult<Vec<GoalPose>> {
    let (v, shape) = values(name, arg)?;
    let (count, matrix) = match (batch, shape.as_slice()) {
        (false, [7]) => (1, false),
        (false, [4, 4]) => (1, true),
        (true, [n, 7]) => (*n, false),
        (true, [n, 4, 4]) => (*n, true),
        _ => {
            let expected = if batch {
                "(N, 7) [x, y, z, qw, qx, qy, qz] or (N, 4, 4)"
            } else {
                "(7,) [x, y, z, qw, qx, qy, qz] or (4, 4)"
            };
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape {expected}, got {}",
                tuple(&shape)
            )));
        }
    };
    let width = if matrix { 16 } else { 7 };
    (0..count)
        .map(|k| {
            let label = if batch {
                format!("{name}[{k}]")
            } else {
                name.to_owned()
            };
            pose_at(&label, &v[k * width..(k + 1) * width], matrix)
        })
        .collect()
}

/// A fixed-length vector argument.
fn vector<const N: usize>(name: &str, arg: &Input<'_>) -> PyResult<[f64; N]> {
    let (v, shape) = values(name, arg)?;
    v.try_into().map_err(|_| {
        PyValueError::new_err(format!(
            "{name}: expected shape ({N},), got {}",
            tuple(&shape)
        ))
    })
}

/// `limits` into `r`: a dict with any of `velocity`, `acceleration`, `jerk`, each a number
/// (translation only; rotation the default) or a pair [translation, rotation].
fn set_limits(r: &mut GoalRequest, limits: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
    let Some(limits) = limits else {
        return Ok(());
    };
    for (key, value) in limits.iter() {
        let key: String = key.extract().map_err(|_| {
            PyValueError::new_err("limits: expected string keys (velocity, acceleration, jerk)")
        })?;
        let slot = match key.as_str() {
            "velocity" => &mut r.max_velocity,
            "acceleration" => &mut r.max_acceleration,
            "jerk" => &mut r.max_jerk,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "limits: unknown key '{key}', expected velocity, acceleration or jerk"
                )));
            }
        };
        *slot = if let Ok(x) = value.extract::<f64>() {
            [x, 0.0]
        } else {
            match value.extract::<Vec<f64>>().as_deref() {
                Ok([t]) => [*t, 0.0],
                Ok([t, w]) => [*t, *w],
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "limits['{key}']: expected a number or [translation, rotation], got {}",
                        value.repr()?
                    )));
                }
            }
        };
    }
    Ok(())
}

impl GoalClient {
    /// Takes every status waiting for this client's goals.
    fn drain(&mut self) -> PyResult<()> {
        while let Some(s) = self
            .client
            .next_status()
            .map_err(|e| errors::by_status(&e))?
        {
            self.keep(s);
        }
        Ok(())
    }

    /// Keeps `s` as its goal's newest status; past `keep_finished` finished goals, the
    /// oldest one's final status is forgotten.
    fn keep(&mut self, s: GoalStatus) {
        self.statuses.insert(s.goal_id, s);
        if s.state().is_ok_and(GoalState::is_final) {
            self.finished.insert(s.goal_id);
            while self.finished.len() > self.keep_finished {
                if let Some(old) = self.finished.pop_first() {
                    self.statuses.remove(&old);
                    self.forgotten = self.forgotten.max(old);
                }
            }
        }
    }

    /// The newest status of `goal`: `None` while none came, a `ValueError` once it
    /// finished and was forgotten.
    fn kept(&self, goal: u64) -> PyResult<Option<&GoalStatus>> {
        match self.statuses.get(&goal) {
            None if goal <= self.forgotten => Err(PyValueError::new_err(format!(
                "goal id {goal}: finished and forgotten (this client keeps the final status \
                 of its newest {} finished goals: GoalClient(keep_finished=...))",
                self.keep_finished
            ))),
            s => Ok(s),
        }
    }

    /// Sends `r` as a new goal; its id. A goal that replaces what moves ends a stream.
    fn send(&mut self, r: GoalRequest) -> PyResult<u64> {
        let id = self.client.send(r).map_err(|e| errors::by_status(&e))?;
        self.last_goal = id;
        self.stream = None;
        Ok(id)
    }

    /// A `ValueError` unless `goal` is one this client sent.
    fn check_id(&self, goal: u64) -> PyResult<()> {
        if goal == 0 || goal > self.last_goal {
            return Err(PyValueError::new_err(format!(
                "goal id {goal}: not a goal of this client (it sent 1 to {})",
                self.last_goal
            )));
        }
        Ok(())
    }

    /// The newest status of `goal` once final, within `timeout`.
    fn final_status(&mut self, py: Python<'_>, goal: u64, timeout: f64) -> PyResult<GoalStatus> {
        let limit = Duration::try_from_secs_f64(timeout).map_err(|_| {
            PyValueError::new_err(format!("timeout: expected seconds ≥ 0, got {timeout}"))
        })?;
        let start = Instant::now();
        loop {
            self.drain()?;
            if let Some(s) = self.kept(goal)?
                && s.state().is_ok_and(GoalState::is_final)
            {
                return Ok(*s);
            }
            if start.elapsed() >= limit {
                return Err(goal_error(
                    py,
                    &GoalError::Timeout {
                        goal,
                        waited_for: "final",
                        seconds: timeout,
                    },
                ));
            }
            py.check_signals()?;
            py.detach(|| std::thread::sleep(POLL));
        }
    }
}

#[pymethods]
impl GoalClient {
    /// Opens the goal services of the controller on service prefix `prefix` (`rac goto
    /// --prefix`) under the iceoryx2 root `ipc_root` (default: the user's runtime
    /// directory), trying for `connect` [s]; `controller` the instance addressed (its
    /// telemetry's `controller_instance`; 0 = whichever runs: a goal for a controller that
    /// has since restarted is refused with `OtherController`).
    ///
    /// Raises ConfigError for a bad prefix or a namespace that is not the user's,
    /// PeerLostError when no controller takes goals on the prefix within `connect`,
    /// RunError when iceoryx2 fails. Of the finished goals, the final statuses of the
    /// newest `keep_finished` (by goal id, at least 1) are kept; an older one's `status`
    /// or `wait` raises ValueError.
    #[new]
    #[pyo3(signature = (prefix = protocol::service::DEFAULT_PREFIX.to_owned(), ipc_root = None, connect = 2.0, controller = 0, keep_finished = KEEP_FINISHED))]
    fn new(
        py: Python<'_>,
        prefix: String,
        ipc_root: Option<PathBuf>,
        connect: f64,
        controller: u64,
        keep_finished: usize,
    ) -> PyResult<Self> {
        if keep_finished == 0 {
            return Err(PyValueError::new_err(
                "keep_finished: expected at least 1 finished goal kept, got 0",
            ));
        }
        goal_client::seconds(&connect.to_string())
            .map_err(|e| PyValueError::new_err(format!("connect: {e}")))?;
        let target = Target {
            prefix,
            ipc_root,
            connect: 0.0,
            controller,
            json: false,
        };
        let start = Instant::now();
        let client = loop {
            match goal_client::GoalClient::open(&target) {
                Ok(c) => break c,
                Err(GoalError::NoController { .. }) if start.elapsed().as_secs_f64() < connect => {
                    py.check_signals()?;
                    py.detach(|| std::thread::sleep(RETRY));
                }
                Err(GoalError::NoController { cause, .. }) => {
                    return Err(goal_error(
                        py,
                        &GoalError::NoController {
                            prefix: target.prefix,
                            waited: connect,
                            cause,
                        },
                    ));
                }
                Err(e) => return Err(goal_error(py, &e)),
            }
        };
        Ok(Self {
            client,
            statuses: HashMap::new(),
            finished: BTreeSet::new(),
            keep_finished,
            forgotten: 0,
            last_goal: 0,
            stream: None,
        })
    }

    /// This client's instance id (every status of its goals names it).
    #[getter]
    fn instance(&self) -> u64 {
        self.client.instance()
    }

    /// Sends a `MoveTo` goal and returns its id at once (`wait(id)` for its end): the tip
    /// to `pose` ((7,) [x, y, z, qw, qx, qy, qz] or a (4, 4) homogeneous transform), or to
    /// `position` (3,) [m] with `quaternion` (4,) (w, x, y, z), in `frame`: "base" (B),
    /// "relative" (an offset from the current reference pose in B's axes, the rotation
    /// applied in them; no quaternion keeps the orientation) or "tip" (in the reference
    /// tip's frame). `duration` [s] stretches the motion (default: as fast as the limits
    /// allow); `limits` a dict of `velocity`, `acceleration`, `jerk`, each a number
    /// (translation: m/s, m/s², m/s³) or [translation, rotation (rad/s, …)]; 0 or absent:
    /// the scenario's default. It preempts whatever moves or is queued.
    ///
    /// The controller checks the numbers (a refusal is the `RejectedError` of `wait`);
    /// raises ValueError for arguments of the wrong shape, ConfigError for a base-frame
    /// position without a quaternion (as `rac goto`).
    #[pyo3(signature = (pose = None, *, position = None, quaternion = None, frame = "base", duration = None, limits = None))]
    fn goto(
        &mut self,
        pose: Option<Input<'_>>,
        position: Option<Input<'_>>,
        quaternion: Option<Input<'_>>,
        frame: &str,
        duration: Option<f64>,
        limits: Option<Bound<'_, PyDict>>,
    ) -> PyResult<u64> {
        let frame = self::frame(frame)?;
        let pose = match (pose, position) {
            (Some(p), None) if quaternion.is_none() => poses("pose", &p, false)?[0],
            (None, Some(p)) => {
                let position = vector::<3>("position", &p)?;
                let orientation = match quaternion {
                    Some(q) => vector::<4>("quaternion", &q)?,
                    None if frame == Frame::Base => {
                        return Err(errors::config(
                            "a goal in the base frame needs its orientation: give quaternion \
                             (w, x, y, z) or a pose (or use frame='relative', which keeps the \
                             orientation)",
                        ));
                    }
                    None => [1.0, 0.0, 0.0, 0.0],
                };
                GoalPose {
                    position,
                    orientation,
                }
            }
            _ => {
                return Err(PyValueError::new_err(
                    "goto: expected pose, or position (with quaternion), not both",
                ));
            }
        };
        let mut r = GoalRequest::zeroed();
        r.kind = GoalKind::MoveTo.into();
        r.frame = frame.into();
        r.pose_count = 1;
        r.poses[0] = pose;
        r.durations[0] = duration.unwrap_or(0.0);
        set_limits(&mut r, limits.as_ref())?;
        self.send(r)
    }

    /// Sends a `Waypoints` goal and returns its id: the tip through `poses` in order,
    /// (N, 7) [x, y, z, qw, qx, qy, qz] or (N, 4, 4), 1 ≤ N ≤ 16, in `frame` (as `goto`).
    /// `durations` [s]: one for every segment, or (N,) (0: as fast as the limits allow);
    /// `limits` as `goto`'s. `blend`: blend the segments instead of stopping at each
    /// waypoint; `append`: queue behind what moves and is queued instead of replacing it.
    ///
    /// Raises ValueError for arguments of the wrong shape, ConfigError for more than 16
    /// poses (as `rac waypoints`).
    #[pyo3(signature = (poses, *, frame = "base", durations = None, limits = None, blend = false, append = false))]
    fn waypoints(
        &mut self,
        poses: Input<'_>,
        frame: &str,
        durations: Option<Input<'_>>,
        limits: Option<Bound<'_, PyDict>>,
        blend: bool,
        append: bool,
    ) -> PyResult<u64> {
        let frame = self::frame(frame)?;
        let list = self::poses("poses", &poses, true)?;
        if list.is_empty() || list.len() > MAX_WAYPOINTS {
            return Err(errors::config(format!(
                "poses: {} waypoints, expected 1 to {MAX_WAYPOINTS}",
                list.len()
            )));
        }
        let mut r = GoalRequest::zeroed();
        r.kind = GoalKind::Waypoints.into();
        r.frame = frame.into();
        r.pose_count = list.len() as u32;
        r.poses[..list.len()].copy_from_slice(&list);
        if let Some(d) = durations {
            let (v, shape) = values("durations", &d)?;
            match (shape.as_slice(), v.as_slice()) {
                ([], [one]) => r.durations[..list.len()].fill(*one),
                ([n], _) if *n == list.len() => r.durations[..list.len()].copy_from_slice(&v),
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "durations: expected a number or shape ({},), got {}",
                        list.len(),
                        tuple(&shape)
                    )));
                }
            }
        }
        if blend {
            r.flags = r.flags.union(RequestFlags::BLEND);
        }
        if append {
            r.flags = r.flags.union(RequestFlags::APPEND);
        }
        set_limits(&mut r, limits.as_ref())?;
        self.send(r)
    }

    /// Sends one setpoint of a stream and returns the stream's goal id: `pose` as `goto`'s
    /// in `frame` (the stream's anchor, for "relative" and "tip", is the reference pose at
    /// its first setpoint), with the setpoint's `twist` (6,) [ω rad/s; ṗ m/s] and `accel`
    /// (6,) [ω̇ rad/s²; p̈ m/s²] if given, in the frame's axes (B for "base" and
    /// "relative"). The first call, or the first after the stream ended (its timeout,
    /// `goals.stream_timeout`, without a setpoint; another goal of this client; a new
    /// `frame`), starts a new stream; `limits` (as `goto`'s) are read at its start only. The
    /// controller follows the newest setpoint at up to its control rate; a refused setpoint
    /// is a `setpoint_refused` status and the stream goes on. A stream ends `aborted`
    /// (`StreamTimeout`) once no setpoint comes, the arm holding the last one.
    #[pyo3(signature = (pose, twist = None, accel = None, *, frame = "base", limits = None))]
    fn stream(
        &mut self,
        pose: Input<'_>,
        twist: Option<Input<'_>>,
        accel: Option<Input<'_>>,
        frame: &str,
        limits: Option<Bound<'_, PyDict>>,
    ) -> PyResult<u64> {
        let frame = self::frame(frame)?;
        let mut r = GoalRequest::zeroed();
        r.kind = GoalKind::Stream.into();
        r.frame = frame.into();
        r.pose_count = 1;
        r.poses[0] = poses("pose", &pose, false)?[0];
        if let Some(t) = twist {
            r.twist = vector::<6>("twist", &t)?;
            r.flags = r.flags.union(RequestFlags::HAS_TWIST);
        }
        if let Some(a) = accel {
            r.accel = vector::<6>("accel", &a)?;
            r.flags = r.flags.union(RequestFlags::HAS_ACCEL);
        }
        set_limits(&mut r, limits.as_ref())?;
        self.drain()?;
        // (A forgotten stream goal is a finished one.)
        let live = self.stream.filter(|(id, f)| {
            *f == frame
                && self
                    .kept(*id)
                    .is_ok_and(|s| !s.is_some_and(|s| s.state().is_ok_and(GoalState::is_final)))
        });
        match live {
            Some((id, _)) => {
                r.goal_id = id;
                self.client.send_as(r).map_err(|e| errors::by_status(&e))?;
                Ok(id)
            }
            None => {
                let id = self.send(r)?;
                self.stream = Some((id, frame));
                Ok(id)
            }
        }
    }

    /// Sends a `Stop`: what moves comes to rest smoothly along its own path, what is
    /// queued is dropped (those goals end `canceled`); returns the stop's own goal id
    /// (`reached` at rest).
    fn stop(&mut self) -> PyResult<u64> {
        let mut r = GoalRequest::zeroed();
        r.kind = GoalKind::Stop.into();
        self.send(r)
    }

    /// Sends a `Hold`: the motion of `stop`, then hold there; returns its goal id.
    fn hold(&mut self) -> PyResult<u64> {
        let mut r = GoalRequest::zeroed();
        r.kind = GoalKind::Hold.into();
        self.send(r)
    }

    /// Sends a `Cancel` of this client's goal `goal`: if it moves or is queued it stops as
    /// `stop` does (and ends `canceled`); returns the cancel's own goal id (`rejected` with
    /// `UnknownGoal` when there was nothing to cancel).
    fn cancel(&mut self, goal: u64) -> PyResult<u64> {
        self.check_id(goal)?;
        let mut r = GoalRequest::zeroed();
        r.kind = GoalKind::Cancel.into();
        r.target_goal = goal;
        self.send(r)
    }

    /// The newest status of goal `goal` as a dict (`state`: "accepted", "active",
    /// "reached", "rejected", "preempted", "canceled", "aborted", "setpoint_refused";
    /// `reason`, `reason_code`, `value`, `lower`, `upper`, `index`, `message` as in
    /// RUNTIME.md's reason table; `time_s` the controller's run clock [s], `progress`
    /// 0..1, `remaining_s`, `duration_s` [s], `waypoint` 1-based), or None while none came.
    /// Never blocks.
    fn status<'py>(&mut self, py: Python<'py>, goal: u64) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.check_id(goal)?;
        self.drain()?;
        self.kept(goal)?.map(|s| status_dict(py, s)).transpose()
    }

    /// Waits at most `timeout` [s] for goal `goal`'s final status and returns it (a dict
    /// as `status`'s) when `reached`.
    ///
    /// Raises RejectedError (refused before the arm moved; rac's exit status 8),
    /// SupersededError (preempted or canceled by another request; 7), AbortedError (a
    /// fault, the controller's end, a stream's timeout; 9), each with `code`, `reason`,
    /// `value`, `lower`, `upper`, `index`, `reason_message` and `status`; RunError when no
    /// final status came in time.
    #[pyo3(signature = (goal, timeout = 60.0))]
    fn wait<'py>(
        &mut self,
        py: Python<'py>,
        goal: u64,
        timeout: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.check_id(goal)?;
        let s = self.final_status(py, goal, timeout)?;
        match goal_client::outcome(goal, s) {
            Ok(s) => status_dict(py, &s),
            Err(e) => Err(goal_error(py, &e)),
        }
    }
}
