//! A goal client of the controller (`protocol/RUNTIME.md`, section 11), as the goal
//! commands (`rac goto`, `rac stop`, `rac hold`, `rac goal-status`) use it: it opens the
//! goal services of a prefix, picks its instance id, numbers its requests, and reads the
//! statuses of its own goals until the one it waits for is final.
//!
//! Exit statuses (the project's one table, `rt::exit`): 0 reached (or, without waiting,
//! accepted), 1 runtime failure or no final status in time, 2 bad arguments or namespace,
//! 4 no controller on the prefix, 7 preempted or canceled by another request, 8 rejected
//! before the arm moved, 9 aborted (a fault, the controller's end, a stream's timeout).

use core::time::Duration;
use protocol::client_to_controller::GoalRequest;
use protocol::controller_to_client::{GoalState, GoalStatus};
use protocol::ipc::{ClientPorts, Namespace, NamespaceError, OpenError, PortError};
use protocol::service::{PrefixError, ServiceNames};
use rt::{ExitStatus, HasExitStatus};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// How often opening the goal services is tried again while `--connect` lasts.
const RETRY: Duration = Duration::from_millis(50);

/// Where the controller is: what every goal command takes.
#[derive(Debug, Clone, clap::Args)]
pub struct Target {
    /// Service-name prefix of the controller.
    #[arg(long, default_value = protocol::service::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The iceoryx2 root directory of the controller (default: under the user's runtime
    /// directory; see `protocol/RUNTIME.md`, "Namespace").
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
    /// Seconds to wait for a controller's goal services to appear.
    #[arg(long, default_value_t = 2.0, value_name = "SECONDS", value_parser = seconds)]
    pub connect: f64,
    /// The controller instance addressed (hex or decimal, as in its statuses and
    /// telemetry); 0 = whichever runs.
    #[arg(long, default_value = "0", value_parser = instance)]
    pub controller: u64,
    /// Print every status of the goal as one JSON object a line on standard output.
    #[arg(long)]
    pub json: bool,
}

/// A number of seconds, finite and not negative.
///
/// # Errors
/// A message naming the value.
pub fn seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "expected a finite number of seconds ≥ 0, got '{s}'"
        )),
    }
}

fn instance(s: &str) -> Result<u64, String> {
    let parsed = match s.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => s.parse(),
    };
    parsed.map_err(|_| format!("expected an instance id (decimal or 0x…), got '{s}'"))
}

/// Why a goal command did not end with its goal reached.
#[derive(Debug, thiserror::Error)]
pub enum GoalError {
    /// The prefix is not a service-name prefix.
    #[error(transparent)]
    Prefix(#[from] PrefixError),
    /// The namespace is not this user's (or cannot be made).
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// A bad argument (named).
    #[error("{0}")]
    Argument(String),
    /// No controller's goal services on the prefix.
    #[error("no controller takes goals on prefix '{prefix}' (waited {waited} s): {cause}")]
    NoController {
        /// The prefix.
        prefix: String,
        /// How long [s].
        waited: f64,
        /// What opening said.
        cause: Box<OpenError>,
    },
    /// Opening failed otherwise.
    #[error(transparent)]
    Open(Box<OpenError>),
    /// Sending or receiving failed.
    #[error(transparent)]
    Port(#[from] PortError),
    /// The controller refused the goal before the arm moved.
    #[error("goal {goal} rejected: {}", reason(.status))]
    Rejected {
        /// The goal's id.
        goal: u64,
        /// Its final status.
        status: Box<GoalStatus>,
    },
    /// Another request preempted or canceled it.
    #[error("goal {goal} {}", describe(.status))]
    Superseded {
        /// The goal's id.
        goal: u64,
        /// Its final status.
        status: Box<GoalStatus>,
    },
    /// It ended without being reached.
    #[error("goal {goal} aborted: {}", reason(.status))]
    Aborted {
        /// The goal's id.
        goal: u64,
        /// Its final status.
        status: Box<GoalStatus>,
    },
    /// No status said how it ended in time.
    #[error("goal {goal}: no {waited_for} status within {seconds} s")]
    Timeout {
        /// The goal's id.
        goal: u64,
        /// What was waited for.
        waited_for: &'static str,
        /// How long [s].
        seconds: f64,
    },
}

impl HasExitStatus for GoalError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Prefix(_) | Self::Namespace(_) | Self::Argument(_) => ExitStatus::Config,
            Self::NoController { .. } => ExitStatus::PeerLost,
            Self::Open(_) | Self::Port(_) | Self::Timeout { .. } => ExitStatus::Runtime,
            Self::Rejected { .. } => ExitStatus::Rejected,
            Self::Superseded { .. } => ExitStatus::Superseded,
            Self::Aborted { .. } => ExitStatus::Aborted,
        }
    }
}

/// A status in one line: its state, and its reason (code, name, value, message) if any.
#[must_use]
pub fn describe(s: &GoalStatus) -> String {
    let mut out = s
        .state()
        .map_or_else(|e| e.to_string(), |st| st.name().to_lowercase());
    if s.reason != 0 {
        let _ = write!(out, " ({})", reason(s));
    }
    out
}

/// A status's reason: `reason CODE NAME, value V: MESSAGE` (`no reason` without one).
#[must_use]
pub fn reason(s: &GoalStatus) -> String {
    match s.reason() {
        Ok(Some(r)) => format!(
            "reason {} {}, value {}: {}",
            r as u32,
            r.name(),
            s.value,
            s.message()
        ),
        Ok(None) => "no reason".into(),
        Err(e) => e.to_string(),
    }
}

/// A status as one JSON object.
#[must_use]
pub fn to_json(s: &GoalStatus) -> serde_json::Value {
    let state = s.state().map_or("unknown", |st| st.name());
    let reason = match s.reason() {
        Ok(Some(r)) => serde_json::json!(r.name()),
        _ => serde_json::Value::Null,
    };
    serde_json::json!({
        "sequence": s.sequence, "controller_instance": format!("{:#x}", s.controller_instance),
        "client_instance": format!("{:#x}", s.client_instance), "goal_id": s.goal_id,
        "request_sequence": s.request_sequence, "time_s": s.time_s, "state": state,
        "reason_code": s.reason, "reason": reason, "value": s.value, "lower": s.lower,
        "upper": s.upper, "index": s.index, "progress": s.progress,
        "remaining_s": s.remaining_s, "duration_s": s.duration_s, "waypoint": s.waypoint,
        "message": s.message(),
    })
}

/// An open goal client.
pub struct GoalClient {
    ports: ClientPorts,
    instance: u64,
    sequence: u64,
    next_goal: u64,
    controller: u64,
    json: bool,
}

impl GoalClient {
    /// Opens the goal services of `target`, trying again for `target.connect` seconds.
    ///
    /// # Errors
    /// [`GoalError::Prefix`], [`GoalError::Namespace`], [`GoalError::NoController`],
    /// [`GoalError::Open`].
    pub fn open(target: &Target) -> Result<Self, GoalError> {
        let names = ServiceNames::new(&target.prefix)?;
        let namespace = Namespace::open(target.ipc_root.as_deref())?;
        let start = Instant::now();
        let ports = loop {
            match ClientPorts::open(&names, &namespace) {
                Ok(p) => break p,
                Err(cause @ OpenError::Missing { .. }) => {
                    if start.elapsed().as_secs_f64() >= target.connect {
                        return Err(GoalError::NoController {
                            prefix: target.prefix.clone(),
                            waited: target.connect,
                            cause: Box::new(cause),
                        });
                    }
                    std::thread::sleep(RETRY);
                }
                Err(e) => return Err(GoalError::Open(Box::new(e))),
            }
        };
        let instance = (rt::monotonic_ns() ^ (u64::from(std::process::id()) << 32)) | 1;
        Ok(Self {
            ports,
            instance,
            sequence: 0,
            next_goal: 1,
            controller: target.controller,
            json: target.json,
        })
    }

    /// This client's instance id.
    #[must_use]
    pub fn instance(&self) -> u64 {
        self.instance
    }

    /// Sends `request` as a new goal (its ids, sequence, stamp and the controller
    /// addressed filled in); returns its goal id.
    ///
    /// # Errors
    /// [`GoalError::Port`].
    pub fn send(&mut self, mut request: GoalRequest) -> Result<u64, GoalError> {
        let goal = self.next_goal;
        self.next_goal += 1;
        request.goal_id = goal;
        self.send_as(request)?;
        Ok(goal)
    }

    /// Sends `request` under its own `goal_id` (a stream's setpoints).
    ///
    /// # Errors
    /// [`GoalError::Port`].
    pub fn send_as(&mut self, mut request: GoalRequest) -> Result<(), GoalError> {
        self.sequence += 1;
        request.sequence = self.sequence;
        request.client_instance = self.instance;
        request.controller_instance = self.controller;
        request.timestamp_ns = rt::monotonic_ns();
        self.ports.send(&request)?;
        Ok(())
    }

    /// The next status waiting of any of this client's goals (the other clients' are
    /// skipped), or `None`; never blocks. For a caller that follows several goals at once
    /// (the Python client), where [`wait`](Self::wait) follows one.
    ///
    /// # Errors
    /// [`GoalError::Port`].
    pub fn next_status(&mut self) -> Result<Option<GoalStatus>, GoalError> {
        while let Some(s) = self.ports.next_status()? {
            if s.client_instance == self.instance {
                return Ok(Some(s));
            }
        }
        Ok(None)
    }

    /// The statuses of goal `goal` until one satisfying `done` (or a final one), for at
    /// most `timeout`; each printed as JSON with `--json`.
    ///
    /// # Errors
    /// [`GoalError::Port`]; [`GoalError::Timeout`] naming `waited_for`.
    pub fn wait(
        &mut self,
        goal: u64,
        timeout: Duration,
        waited_for: &'static str,
        done: impl Fn(GoalState) -> bool,
    ) -> Result<GoalStatus, GoalError> {
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(s) = self.ports.next_status()? {
                if s.client_instance != self.instance || s.goal_id != goal {
                    continue;
                }
                if self.json {
                    println!("{}", to_json(&s));
                }
                if let Ok(state) = s.state()
                    && (done(state) || state.is_final())
                {
                    return Ok(s);
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(GoalError::Timeout {
                    goal,
                    waited_for,
                    seconds: timeout.as_secs_f64(),
                });
            }
            self.ports
                .wait_for_status((deadline - now).min(Duration::from_millis(20)))?;
        }
    }

    /// The next status of goal `goal` waiting, if any, without blocking (printed as JSON
    /// with `--json`); other goals' statuses are passed over.
    ///
    /// # Errors
    /// [`GoalError::Port`].
    pub fn poll(&mut self, goal: u64) -> Result<Option<GoalStatus>, GoalError> {
        while let Some(s) = self.ports.next_status()? {
            if s.client_instance != self.instance || s.goal_id != goal {
                continue;
            }
            if self.json {
                println!("{}", to_json(&s));
            }
            return Ok(Some(s));
        }
        Ok(None)
    }

    /// Sends `request` and waits for its outcome: with `wait` its final status (up to
    /// `timeout`), else its acceptance. `Ok` is reached, or accepted without `wait`.
    ///
    /// # Errors
    /// [`GoalError::Rejected`], [`GoalError::Superseded`], [`GoalError::Aborted`] after
    /// their statuses; the others of [`send`](Self::send) and [`wait`](Self::wait).
    pub fn run(
        &mut self,
        request: GoalRequest,
        wait: bool,
        timeout: Duration,
    ) -> Result<GoalStatus, GoalError> {
        let goal = self.send(request)?;
        let accepted = self.wait(goal, Duration::from_secs(2), "first", |_| true)?;
        let last = match (wait, accepted.state()) {
            (true, Ok(s)) if !s.is_final() => {
                self.wait(goal, timeout, "final", GoalState::is_final)?
            }
            _ => accepted,
        };
        outcome(goal, last)
    }
}

/// `Ok(status)` for a status that is not a failure, else its [`GoalError`].
///
/// # Errors
/// As [`GoalClient::run`].
pub fn outcome(goal: u64, status: GoalStatus) -> Result<GoalStatus, GoalError> {
    let boxed = || Box::new(status);
    match status.state() {
        Ok(GoalState::Rejected) => Err(GoalError::Rejected {
            goal,
            status: boxed(),
        }),
        Ok(GoalState::Preempted | GoalState::Canceled) => Err(GoalError::Superseded {
            goal,
            status: boxed(),
        }),
        Ok(GoalState::Aborted) => Err(GoalError::Aborted {
            goal,
            status: boxed(),
        }),
        _ => Ok(status),
    }
}
