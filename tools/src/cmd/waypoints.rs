//! `rac waypoints FILE`: send a `Waypoints` goal, the poses of a file (a TOML list as the
//! scenario's `[trajectory] waypoints`, with `blend`, or a CSV of timed poses
//! `t,x,y,z,qw,qx,qy,qz`; `scenario::trajectory::read_waypoints`), in the base frame, at
//! most 16; replacing what moves and is queued, or with `--append` queued behind it
//! (`protocol/RUNTIME.md`, section 11).
//!
//! Exit statuses: 0 reached (`--wait`) or accepted; 2 bad arguments or file; 4 no
//! controller; 7 preempted or canceled; 8 rejected (the waypoint named in the message);
//! 9 aborted; 1 other failures.

use crate::goal_client::{GoalClient, GoalError, Target, describe, seconds};
use core::time::Duration;
use nalgebra::UnitQuaternion;
use protocol::client_to_controller::{
    Frame, GoalKind, GoalPose, GoalRequest, MAX_WAYPOINTS, RequestFlags,
};
use std::path::PathBuf;

/// `rac waypoints` options.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
Exit status: 0 reached (with --wait) or accepted, 1 runtime failure or no final status \
within --timeout, 2 bad arguments or file, 4 no controller on the prefix, 7 preempted or \
canceled by another request, 8 rejected before the arm moved, 9 aborted.")]
pub struct WaypointsArgs {
    /// The poses: TOML (`blend = …`, `[[waypoints]]` with `position`, `rpy` or
    /// `quaternion`, `duration`) or CSV (`t,x,y,z,qw,qx,qy,qz`).
    pub file: PathBuf,
    /// Queue behind what moves and is queued instead of replacing it.
    #[arg(long)]
    pub append: bool,
    /// Wait until the last waypoint is reached, not only accepted.
    #[arg(long)]
    pub wait: bool,
    /// With `--wait`: seconds to wait.
    #[arg(long, default_value_t = 120.0, value_parser = seconds)]
    pub timeout: f64,
    /// The controller addressed.
    #[command(flatten)]
    pub target: Target,
}

/// The request the file of `args` makes.
///
/// # Errors
/// [`GoalError::Argument`] naming the file: unreadable, no poses, more than 16.
pub fn request(args: &WaypointsArgs) -> Result<GoalRequest, GoalError> {
    let (poses, blend) = scenario::trajectory::read_waypoints(&args.file)
        .map_err(|e| GoalError::Argument(e.to_string()))?;
    if poses.is_empty() || poses.len() > MAX_WAYPOINTS {
        return Err(GoalError::Argument(format!(
            "{}: {} waypoints, expected 1 to {MAX_WAYPOINTS}",
            args.file.display(),
            poses.len()
        )));
    }
    let mut r = GoalRequest::zeroed();
    r.kind = GoalKind::Waypoints.into();
    r.frame = Frame::Base.into();
    r.pose_count = poses.len() as u32;
    if blend {
        r.flags = r.flags.union(RequestFlags::BLEND);
    }
    if args.append {
        r.flags = r.flags.union(RequestFlags::APPEND);
    }
    for (i, w) in poses.iter().enumerate() {
        let orientation = match (w.quaternion, w.rpy) {
            (Some(q), _) => q,
            (None, Some(e)) => {
                model::udq::wxyz(&UnitQuaternion::from_euler_angles(e[0], e[1], e[2]))
            }
            (None, None) => {
                return Err(GoalError::Argument(format!(
                    "{}: waypoint {} has no orientation (rpy or quaternion)",
                    args.file.display(),
                    i + 1
                )));
            }
        };
        r.poses[i] = GoalPose {
            position: w.position,
            orientation,
        };
        r.durations[i] = w.duration.unwrap_or(0.0);
    }
    Ok(r)
}

/// Runs `rac waypoints`: prints the goal's outcome on standard output.
///
/// # Errors
/// [`GoalError`].
pub fn run(args: &WaypointsArgs) -> Result<(), GoalError> {
    let request = request(args)?;
    let mut client = GoalClient::open(&args.target)?;
    let s = client.run(request, args.wait, Duration::from_secs_f64(args.timeout))?;
    if !args.target.json {
        println!(
            "waypoints {} {} at t = {:.3} s (planned {:.3} s)",
            s.goal_id,
            describe(&s),
            s.time_s,
            s.duration_s
        );
    }
    Ok(())
}
