//! `rac stop` and `rac hold`: bring the arm to rest smoothly along its current path
//! (`Stop`: every moving segment decelerates along its own screw, what is queued is
//! dropped; `Hold`: the same motion, then hold there) (`protocol/RUNTIME.md`, section 11).
//!
//! Exit statuses: 0 at rest (`--wait`) or accepted; 2 bad arguments; 4 no controller;
//! 7 preempted by another request; 8 rejected; 9 aborted; 1 other failures.

use crate::goal_client::{GoalClient, GoalError, Target, describe, seconds};
use core::time::Duration;
use protocol::client_to_controller::{GoalKind, GoalRequest};

/// `rac stop` / `rac hold` options.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
Exit status: 0 at rest (with --wait) or accepted, 1 runtime failure or no final status \
within --timeout, 2 bad arguments, 4 no controller on the prefix, 7 preempted by another \
request, 8 rejected, 9 aborted.")]
pub struct StopArgs {
    /// Wait until the arm's reference is at rest, not only until the request is accepted.
    #[arg(long)]
    pub wait: bool,
    /// With `--wait`: seconds to wait.
    #[arg(long, default_value_t = 30.0, value_parser = seconds)]
    pub timeout: f64,
    /// The controller addressed.
    #[command(flatten)]
    pub target: Target,
}

/// Sends a request of `kind` (`Stop` or `Hold`) as `args` say.
///
/// # Errors
/// [`GoalError`].
pub fn run(kind: GoalKind, args: &StopArgs) -> Result<(), GoalError> {
    let mut request = GoalRequest::zeroed();
    request.kind = kind.into();
    let mut client = GoalClient::open(&args.target)?;
    let s = client.run(request, args.wait, Duration::from_secs_f64(args.timeout))?;
    if !args.target.json {
        println!(
            "{} {} {} at t = {:.3} s",
            kind.name().to_lowercase(),
            s.goal_id,
            describe(&s),
            s.time_s
        );
    }
    Ok(())
}
