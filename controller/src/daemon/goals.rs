//! Goals while the controller runs (`protocol/RUNTIME.md`, section 11): a thread of their
//! own, not the real-time one, takes the clients' requests, checks them, and hands the
//! accepted ones to the control loop; the loop applies them at its tick and says what
//! became of them; the thread publishes every status.
//!
//! - [`link`]: what the two threads share, wait-free: goals to the loop (a bounded queue,
//!   and the newest stream setpoint in a triple buffer), what happened back (a queue), and
//!   the loop's tick and trajectory as the goal thread checks against (triple buffers);
//! - [`hook`]: the loop's side, called around `Controller::step` in the tick;
//! - [`check`]: a request resolved (frames, default limits) and checked (values,
//!   workspace, maxima, the plan it makes, differential IK from the arm's joint state);
//! - [`status`]: statuses from refusals and from the loop's reports;
//! - [`remembered`]: the goal ids and client sequences seen, in memory allocated once;
//! - [`thread`]: the goal thread itself.

pub mod check;
pub mod hook;
pub mod link;
pub mod remembered;
pub mod status;
pub mod thread;
