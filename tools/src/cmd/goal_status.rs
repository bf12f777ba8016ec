//! `rac goal-status`: print the goal statuses a controller publishes (every client's) for
//! `--duration` seconds (`protocol/RUNTIME.md`, section 11). It sends nothing. The last
//! 16 statuses sent before it started come too, but only with the controller's next
//! status (iceoryx2 hands a new subscriber the history when the publisher next sends):
//! while no goal is moving, a short `--duration` prints nothing.
//!
//! Exit statuses: 0 done; 2 bad arguments; 4 no controller; 1 other failures.

use crate::goal_client::{GoalError, Target, describe, seconds, to_json};
use protocol::ipc::{ClientPorts, Namespace, OpenError};
use protocol::service::ServiceNames;
use std::time::{Duration, Instant};

/// `rac goal-status` options.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
Exit status: 0 done, 1 runtime failure, 2 bad arguments, 4 no controller on the prefix.")]
pub struct GoalStatusArgs {
    /// Seconds to listen for statuses after the history.
    #[arg(long, default_value_t = 0.2, value_parser = seconds)]
    pub duration: f64,
    /// Only the statuses of this goal id.
    #[arg(long)]
    pub goal: Option<u64>,
    /// The controller addressed.
    #[command(flatten)]
    pub target: Target,
}

/// Runs `rac goal-status`.
///
/// # Errors
/// [`GoalError`].
pub fn run(args: &GoalStatusArgs) -> Result<(), GoalError> {
    let names = ServiceNames::new(&args.target.prefix)?;
    let namespace = Namespace::open(args.target.ipc_root.as_deref())?;
    let ports = ClientPorts::open(&names, &namespace).map_err(|cause| match cause {
        OpenError::Missing { .. } => GoalError::NoController {
            prefix: args.target.prefix.clone(),
            waited: 0.0,
            cause: Box::new(cause),
        },
        e => GoalError::Open(Box::new(e)),
    })?;
    let end = Instant::now() + Duration::from_secs_f64(args.duration);
    loop {
        while let Some(s) = ports.next_status()? {
            if args.goal.is_some_and(|g| g != s.goal_id) {
                continue;
            }
            if args.target.json {
                println!("{}", to_json(&s));
            } else {
                println!(
                    "t = {:.3} s  client {:#x}  goal {}  {}",
                    s.time_s,
                    s.client_instance,
                    s.goal_id,
                    describe(&s)
                );
            }
        }
        let now = Instant::now();
        if now >= end {
            return Ok(());
        }
        ports.wait_for_status((end - now).min(Duration::from_millis(20)))?;
    }
}
