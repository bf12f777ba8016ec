//! What the goal desk and the loop's side of goals pass each other, both on the control
//! thread, all wait-free and allocated once in [`link`] (queues and triple buffers, so
//! that either side could move to a thread of its own without a change here).
//!
//! | from → to | what | how |
//! |---|---|---|
//! | desk → loop | goals ([`Op`]) | a bounded queue of [`OP_QUEUE`] (rtrb) |
//! | desk → loop | the newest stream setpoint | a triple buffer (newest wins) |
//! | loop → desk | what became of goals, latencies ([`FromLoop`]) | a queue of [`REPORT_QUEUE`] |
//! | loop → desk | the tick's state ([`Tick`]), every tick | a triple buffer |
//! | loop → desk | the trajectory at its last change ([`Shape`]) | a triple buffer |

use crate::goal::{Op, Report};
use crate::trajectory::{Reference, Trajectory};
use model::screw::Motion;
use model::udq::Pose;
use protocol::MAX_JOINTS;
use protocol::client_to_controller::GoalRequest;

/// Goals waiting for the loop at most (the desk hands over [`OPS_PER_TICK`] a tick at most,
/// all taken in that tick).
pub const OP_QUEUE: usize = 32;
/// Reports waiting for the goal desk at most (a full queue drops and counts them).
pub const REPORT_QUEUE: usize = 1024;
/// Goals the loop applies per tick at most (and the newest stream setpoint).
pub const OPS_PER_TICK: usize = 4;

/// Where the control loop is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Running {
    /// No tick yet.
    NotYet,
    /// Ticking.
    Running,
    /// A fault latched (`FaultCode` as `u32`).
    Faulted(u32),
    /// The loop ended.
    Stopped,
}

/// The loop's state at its last tick, as the goal desk checks against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    /// The controller's instance id.
    pub controller_instance: u64,
    /// The control period [s].
    pub period: f64,
    /// Ticks so far.
    pub ticks: u64,
    /// The tick's time on the run clock [s].
    pub t: f64,
    /// The measured joint positions [rad or m] (the first N).
    pub q: [f64; MAX_JOINTS],
    /// The reference the tick stepped with.
    pub reference: Reference,
    /// Where the loop is.
    pub running: Running,
    /// True while a stream drives the reference.
    pub streaming: bool,
    /// `order` of the newest goal the loop has taken (applied, or refused).
    pub taken: u64,
}

impl Tick {
    /// Before the first tick (instance and period not known yet: 0).
    #[must_use]
    pub fn none() -> Self {
        Self {
            controller_instance: 0,
            period: 0.0,
            ticks: 0,
            t: 0.0,
            q: [0.0; MAX_JOINTS],
            reference: Reference {
                pose: Pose::identity(),
                twist: Motion::ZERO,
                accel: Motion::ZERO,
            },
            running: Running::NotYet,
            streaming: false,
            taken: 0,
        }
    }
}

/// The trajectory as of its last change (written before the tick that saw the change, so
/// a [`Tick::taken`] read first is covered by the [`Shape`] read after it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    /// The trajectory.
    pub trajectory: Trajectory,
}

/// What the loop tells the goal desk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FromLoop {
    /// Something happened to a goal.
    Report(Report),
    /// A goal was taken at the tick woken `latency_ns` after the request's stamp.
    Applied {
        /// Its order.
        order: u64,
        /// Request stamp → the tick's wake-up [ns].
        latency_ns: u64,
        /// The tick's wake-up, `CLOCK_MONOTONIC` [ns].
        wake_ns: u64,
        /// No tick woke between the request's stamp and this one: it is the first tick to
        /// start after the stamp (or it started before the stamp and still took the goal).
        first_tick: bool,
    },
}

/// The loop's ends of the link.
pub struct LoopLink {
    pub(super) ops: rtrb::Consumer<Op>,
    pub(super) setpoints: triple_buffer::Output<Op>,
    pub(super) reports: rtrb::Producer<FromLoop>,
    pub(super) tick: triple_buffer::Input<Tick>,
    pub(super) shape: triple_buffer::Input<Shape>,
    /// Reports dropped because the queue was full.
    pub(super) dropped: u64,
}

/// The goal desk's ends of the link.
pub struct DeskLink {
    pub(super) ops: rtrb::Producer<Op>,
    pub(super) setpoints: triple_buffer::Input<Op>,
    pub(super) reports: rtrb::Consumer<FromLoop>,
    pub(super) tick: triple_buffer::Output<Tick>,
    pub(super) shape: triple_buffer::Output<Shape>,
}

/// A new link for a controller whose trajectory starts as `trajectory` (allocates its
/// queues and buffers, once).
#[must_use]
pub fn link(trajectory: &Trajectory) -> (LoopLink, DeskLink) {
    let (ops_in, ops_out) = rtrb::RingBuffer::new(OP_QUEUE);
    let none = Op {
        order: 0,
        request: GoalRequest::zeroed(),
    };
    let (sp_in, sp_out) = triple_buffer::triple_buffer(&none);
    let (rep_in, rep_out) = rtrb::RingBuffer::new(REPORT_QUEUE);
    let (tick_in, tick_out) = triple_buffer::triple_buffer(&Tick::none());
    let (shape_in, shape_out) = triple_buffer::triple_buffer(&Shape {
        trajectory: *trajectory,
    });
    (
        LoopLink {
            ops: ops_out,
            setpoints: sp_out,
            reports: rep_in,
            tick: tick_in,
            shape: shape_in,
            dropped: 0,
        },
        DeskLink {
            ops: ops_in,
            setpoints: sp_in,
            reports: rep_out,
            tick: tick_out,
            shape: shape_out,
        },
    )
}
