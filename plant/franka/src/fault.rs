//! The bridge's [`DriverFault::Hardware`] codes and their names: the robot's own 41 error
//! flags (libfranka's `Errors`, in its order, `franka::ERROR_NAMES`) as codes 1 … 41, and
//! the bridge's own faults from [`code::ROBOT_LOST`] on. The controller sees
//! `DRIVER_ERROR` on the wire; the names are in the bridge's log (and in `FRANKA.md`).
//!
//! [`DriverFault::Hardware`]: plant::driver::DriverFault::Hardware

use franka::{ERROR_NAMES, Errors, FrankaError};

/// The bridge's own codes (the robot's flags are 1 … 41).
pub mod code {
    /// The FCI connection is gone: no state within libfranka's 1 s UDP timeout, or the
    /// TCP connection closed (the robot, its network or the simulator died).
    pub const ROBOT_LOST: u32 = 100;
    /// Torque mode was requested with the arm away from the scenario's q₀.
    pub const START_POSE: u32 = 101;
    /// The robot refused to start torque control (e.g. it is in `Reflex` or `UserStopped`
    /// mode and error recovery was not requested).
    pub const REFUSED: u32 = 102;
    /// The motion was aborted without an error flag (preempted, emergency stop, a
    /// protocol error).
    pub const ABORTED: u32 = 103;
    /// The robot's state carried a non-finite joint position or velocity.
    pub const NON_FINITE_STATE: u32 = 104;
}

/// The name of a [`DriverFault::Hardware`](plant::driver::DriverFault::Hardware) code.
#[must_use]
pub fn name(code: u32) -> &'static str {
    match code {
        1..=41 => ERROR_NAMES[code as usize - 1],
        code::ROBOT_LOST => "robot_lost",
        code::START_POSE => "not_at_start_pose",
        code::REFUSED => "torque_control_refused",
        code::ABORTED => "motion_aborted",
        code::NON_FINITE_STATE => "non_finite_state",
        _ => "unknown",
    }
}

/// The code of the first flag set in `errors` (libfranka's order), if any.
#[must_use]
pub fn first_flag(errors: &Errors) -> Option<u32> {
    errors.0.iter().position(|&e| e).map(|i| i as u32 + 1)
}

/// The code for an error of the FCI client while controlling: the robot's first error
/// flag if it named one, else the kind of failure.
#[must_use]
pub fn of(error: &FrankaError) -> u32 {
    match error {
        FrankaError::Control(e) => first_flag(&e.last_motion_errors).unwrap_or(code::ABORTED),
        FrankaError::Network(_) => code::ROBOT_LOST,
        FrankaError::Command(_) => code::REFUSED,
        _ => code::ABORTED,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_name_libfrankas_flags_and_the_bridges_own_faults() {
        // Independent reference: libfranka's `research_interface::robot::Error` order
        // (errors.h), spot-checked by name.
        assert_eq!(name(1), "joint_position_limits_violation");
        assert_eq!(name(7), "joint_reflex");
        assert_eq!(name(8), "cartesian_reflex");
        assert_eq!(name(26), "communication_constraints_violation");
        assert_eq!(name(35), "tau_J_range_violation");
        assert_eq!(name(41), "base_acceleration_invalid_reading");
        assert_eq!(name(code::ROBOT_LOST), "robot_lost");
        assert_eq!(name(0), "unknown");
        assert_eq!(name(42), "unknown");
        let mut e = Errors([false; 41]);
        assert_eq!(first_flag(&e), None);
        e.0[34] = true;
        e.0[6] = true;
        assert_eq!(first_flag(&e), Some(7));
        let lost = FrankaError::Network("libfranka: UDP receive: Timeout".into());
        assert_eq!(of(&lost), code::ROBOT_LOST);
    }
}
