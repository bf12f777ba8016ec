//! The screw-motion planner for goals given at run time: where the tip should go, planned
//! as screw motions with jerk-limited time-optimal timing, and evaluated by the control
//! step without allocation.
//!
//! Everything is in the base frame B unless said; poses are unit dual quaternions, twists
//! and accelerations motion vectors [ω; v₀] about B's origin with ẋ = ½·ω·x (as
//! [`crate::trajectory::Reference`]); times are on the controller's run clock [s].
//!
//! - [`screw`]: the screw interpolation x(s) = x₀ ⊗ (x₀* ⊗ x₁)^s, with exact ω and ω̇ for
//!   any time scaling s(t);
//! - [`limits`]: what the velocity, acceleration and jerk limits bound, and their image
//!   on s;
//! - [`scaling`], [`profile`]: s(t) as constant-jerk phases, from rsruckig's time-optimal
//!   jerk-limited profiles (to a target, stretched to a duration, or to rest);
//! - [`compose`]: one motion on top of another (stops, preemption, blending);
//! - [`queue`]: the [`Plan`]: segments queued, appended, replaced, stopped, preempted;
//! - [`stream`]: streamed setpoints (teleoperation) followed by a jerk-limited filter;
//! - [`check`], [`feasible`], [`refusal`]: refusing a goal before the arm moves: input
//!   checks, following the path with the law's damped least squares from a joint state,
//!   and the reason codes.

pub mod check;
pub mod compose;
pub mod feasible;
pub mod limits;
pub mod profile;
pub mod queue;
pub mod refusal;
pub mod scaling;
pub mod screw;
pub mod stream;

pub use limits::{Bound, MotionLimits, PathLimits};
pub use profile::Profiler;
pub use queue::{CAPACITY, Goal, Plan, SegmentTimes};
pub use refusal::Refusal;
pub use screw::ScrewPath;
