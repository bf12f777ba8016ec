//! `rac goto X Y Z`: send one `MoveTo` goal (a tip pose) to the running controller and,
//! with `--wait`, wait until it is reached (`protocol/RUNTIME.md`, section 11).
//!
//! The position is in metres and the orientation a unit quaternion (w, x, y, z) or URDF
//! roll, pitch, yaw [rad]: in the base frame B by default; with `--relative` an offset from
//! the current reference pose in B's axes (no orientation: keep it); with `--tool` in the
//! reference tip's own frame.
//!
//! Exit statuses: 0 reached (`--wait`) or accepted; 2 bad arguments; 4 no controller;
//! 7 preempted or canceled by another request; 8 rejected before the arm moved (the
//! reason code, value and message printed); 9 aborted; 1 other failures.

use crate::goal_client::{GoalClient, GoalError, Target, describe, seconds};
use core::time::Duration;
use nalgebra::UnitQuaternion;
use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest};

/// `rac goto` options.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
Exit status: 0 reached (with --wait) or accepted, 1 runtime failure or no final status \
within --timeout, 2 bad arguments, 4 no controller on the prefix, 7 preempted or canceled \
by another request, 8 rejected before the arm moved, 9 aborted (a fault, the controller's \
end).")]
pub struct GotoArgs {
    /// The tip's position [m] (x y z), in the frame the flags choose.
    #[arg(num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true, required = true)]
    pub position: Vec<f64>,
    /// The tip's orientation as a unit quaternion.
    #[arg(long, num_args = 4, value_names = ["W", "X", "Y", "Z"], allow_negative_numbers = true, conflicts_with = "rpy")]
    pub quat: Option<Vec<f64>>,
    /// The tip's orientation as URDF roll, pitch, yaw [rad].
    #[arg(long, num_args = 3, value_names = ["R", "P", "Y"], allow_negative_numbers = true)]
    pub rpy: Option<Vec<f64>>,
    /// The pose is an offset from the current reference pose (position in the base
    /// frame's axes, rotation applied in them).
    #[arg(long, conflicts_with = "tool")]
    pub relative: bool,
    /// The pose is in the current reference tip's frame.
    #[arg(long)]
    pub tool: bool,
    /// How long the motion takes [s] (within the limits; default: as fast as they allow).
    #[arg(long, value_parser = seconds, conflicts_with_all = ["max_vel", "max_acc", "max_jerk"])]
    pub duration: Option<f64>,
    /// Largest tip velocity: TRANSLATION or TRANSLATION,ROTATION [m/s, rad/s] (0: the scenario's default).
    #[arg(long, value_parser = pair)]
    pub max_vel: Option<[f64; 2]>,
    /// Largest tip acceleration [m/s², rad/s²], likewise.
    #[arg(long, value_parser = pair)]
    pub max_acc: Option<[f64; 2]>,
    /// Largest tip jerk [m/s³, rad/s³], likewise.
    #[arg(long, value_parser = pair)]
    pub max_jerk: Option<[f64; 2]>,
    /// Wait until the goal is reached (or ends otherwise), not only accepted.
    #[arg(long)]
    pub wait: bool,
    /// With `--wait`: seconds to wait for the goal's end.
    #[arg(long, default_value_t = 60.0, value_parser = seconds)]
    pub timeout: f64,
    /// The controller addressed.
    #[command(flatten)]
    pub target: Target,
}

/// `A` or `A,B`: a translation limit and an optional rotation limit (0 when absent).
pub fn pair(s: &str) -> Result<[f64; 2], String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|p| p.trim().parse::<f64>()).collect();
    match v.as_deref() {
        Ok([a]) => Ok([*a, 0.0]),
        Ok([a, b]) => Ok([*a, *b]),
        _ => Err(format!(
            "expected TRANSLATION or TRANSLATION,ROTATION (numbers), got '{s}'"
        )),
    }
}

/// The request `args` make (ids and sequence are the client's).
///
/// # Errors
/// [`GoalError::Argument`] for a base-frame pose without an orientation.
pub fn request(args: &GotoArgs) -> Result<GoalRequest, GoalError> {
    let frame = match (args.relative, args.tool) {
        (true, _) => Frame::Relative,
        (_, true) => Frame::Tool,
        _ => Frame::Base,
    };
    let orientation = match (&args.quat, &args.rpy) {
        (Some(q), _) => [q[0], q[1], q[2], q[3]],
        (_, Some(r)) => {
            // URDF's convention: R = Rz(yaw)·Ry(pitch)·Rx(roll).
            model::udq::wxyz(&UnitQuaternion::from_euler_angles(r[0], r[1], r[2]))
        }
        (None, None) if frame == Frame::Base => {
            return Err(GoalError::Argument(
                "a goal in the base frame needs its orientation: give --quat W X Y Z or \
                 --rpy R P Y (or use --relative, which keeps the orientation)"
                    .into(),
            ));
        }
        (None, None) => [1.0, 0.0, 0.0, 0.0],
    };
    let mut r = GoalRequest::zeroed();
    r.kind = GoalKind::MoveTo.into();
    r.frame = frame.into();
    r.pose_count = 1;
    r.poses[0] = GoalPose {
        position: [args.position[0], args.position[1], args.position[2]],
        orientation,
    };
    r.durations[0] = args.duration.unwrap_or(0.0);
    r.max_velocity = args.max_vel.unwrap_or_default();
    r.max_acceleration = args.max_acc.unwrap_or_default();
    r.max_jerk = args.max_jerk.unwrap_or_default();
    Ok(r)
}

/// Runs `rac goto`: prints the goal's outcome on standard output.
///
/// # Errors
/// [`GoalError`]: rejected, superseded, aborted, no controller, others.
pub fn run(args: &GotoArgs) -> Result<(), GoalError> {
    let request = request(args)?;
    let mut client = GoalClient::open(&args.target)?;
    let s = client.run(request, args.wait, Duration::from_secs_f64(args.timeout))?;
    if !args.target.json {
        println!(
            "goal {} {} at t = {:.3} s (planned {:.3} s)",
            s.goal_id,
            describe(&s),
            s.time_s,
            s.duration_s
        );
    }
    Ok(())
}
