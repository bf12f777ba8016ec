//! The exit statuses of every binary of the project: one table, so that a supervisor
//! (systemd, a test, a script) reads the same number the same way whatever the process.
//!
//! | status | meaning | e.g. |
//! |---|---|---|
//! | 0 | clean stop | a signal, `--duration` reached, `--check-config` passed |
//! | 1 | runtime failure | iceoryx2, ROS or I/O failed |
//! | 2 | configuration error | a file, key or flag named in the message |
//! | 3 | peer mismatch | the plant is not the robot the controller's chain describes; the robot lacks configured joints |
//! | 4 | peer lost or absent | no plant answered or it went silent; no robot; no controller for the monitor |
//! | 5 | fault | a control fault latched; the robot refused or faulted (e.g. `--move-to-start` failed) |
//! | 6 | real time | `--require-rt` and a real-time setting could not be applied |
//! | 7 | superseded | a goal command's goal was preempted or canceled by another request before it was reached |
//! | 8 | rejected | the controller refused a goal command's goal before the arm moved (the reason code and value printed) |
//! | 9 | aborted | a goal command's goal ended without being reached: a fault, the controller's end, a stream's timeout |

use std::process::ExitCode;

/// A process's exit status (the module docs have the table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ExitStatus {
    /// 0: clean stop.
    Clean = 0,
    /// 1: IPC, ROS, I/O or other runtime failure.
    Runtime = 1,
    /// 2: a configuration error (file and key, or flag, named).
    Config = 2,
    /// 3: the peer is not what the configuration describes.
    PeerMismatch = 3,
    /// 4: the peer is gone, or never answered.
    PeerLost = 4,
    /// 5: a fault stopped the run.
    Fault = 5,
    /// 6: a required real-time setting could not be applied.
    RealTime = 6,
    /// 7: a goal was preempted or canceled by another request before it was reached.
    Superseded = 7,
    /// 8: the controller refused a goal before the arm moved.
    Rejected = 8,
    /// 9: a goal ended without being reached (a fault, the controller's end, a timeout).
    Aborted = 9,
}

impl ExitStatus {
    /// Every status, in table order.
    pub const ALL: [Self; 10] = [
        Self::Clean,
        Self::Runtime,
        Self::Config,
        Self::PeerMismatch,
        Self::PeerLost,
        Self::Fault,
        Self::RealTime,
        Self::Superseded,
        Self::Rejected,
        Self::Aborted,
    ];

    /// The number the process exits with.
    #[must_use]
    pub const fn code(self) -> u8 {
        self as u8
    }
}

impl From<ExitStatus> for ExitCode {
    fn from(status: ExitStatus) -> Self {
        ExitCode::from(status.code())
    }
}

/// An outcome that has its exit status: every binary's `main` maps its library call's
/// result through this.
pub trait HasExitStatus {
    /// The status a process ending with this should exit with.
    fn exit_status(&self) -> ExitStatus;
}

/// Reports the error of `result` (to the log once it is set up, to stderr before) and
/// returns its exit code: the one ending of every `main`.
pub fn exit<E: HasExitStatus + std::fmt::Display>(result: Result<(), E>) -> ExitCode {
    match result {
        Ok(()) => ExitStatus::Clean.into(),
        Err(e) => {
            if tracing::dispatcher::has_been_set() {
                tracing::error!("{e}");
            } else {
                eprintln!("error: {e}");
            }
            e.exit_status().into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_codes_are_the_table_s_rows_in_order() {
        for (i, s) in ExitStatus::ALL.iter().enumerate() {
            assert_eq!(usize::from(s.code()), i);
        }
    }
}
