//! Goals while the controller runs (`protocol/RUNTIME.md`, section 11), on the control
//! thread: at each tick, before the step, the goal desk reads the clients' requests,
//! checks them and hands the accepted ones over; the loop applies them in that same tick
//! and says what became of them; after the tick's command the desk hands every status
//! to the status thread, which publishes them.
//!
//! - [`desk`]: the requests read, admitted (sequence, ids, state), checked and handed
//!   over; statuses from refusals and from the loop's reports, published;
//! - [`hook`]: the loop's side, called around `Controller::step` in the tick;
//! - [`link`]: what the two sides pass each other, wait-free: goals to the loop (a
//!   bounded queue, and the newest stream setpoint in a triple buffer), what happened back
//!   (a queue), and the loop's tick and trajectory as the desk checks against;
//! - [`check`]: a request resolved (frames, default limits) and checked (values,
//!   workspace, maxima, the plan it makes, differential IK from the arm's joint state);
//! - [`status`]: statuses from refusals and from the loop's reports;
//! - [`statuses`]: the status thread, which publishes and records them;
//! - [`remembered`]: the goal ids and client sequences seen, in memory allocated once.

pub mod check;
pub mod desk;
pub mod hook;
pub mod link;
pub mod remembered;
pub mod status;
pub mod statuses;
