//! Goals in the control loop ([`GoalLoop`]): before the step, the [`Desk`] reads and
//! checks the requests waiting and hands over the accepted; the loop then takes at most
//! [`OPS_PER_TICK`] goals and the newest stream setpoint, in the desk's order, and applies
//! them to the controller's trajectory ([`Executor`]); after the step it notes the tick
//! (and the trajectory when it changed) for the desk; after the command, the desk
//! publishes the statuses. No allocation, no lock, no log.

use super::desk::{Context, Desk, GoalSummary};
use super::link::{self, FromLoop, LoopLink, OPS_PER_TICK, Running, Shape, Tick};
use crate::goal::{Executor, Op, Report, Why};
use crate::step::{Command, Controller};
use nalgebra::SVector;
use protocol::ipc::{OpenError, PortError};
use record::{Applied, GoalRecording};

/// Goals in the control loop.
pub struct GoalLoop<const N: usize> {
    executor: Executor,
    link: LoopLink,
    desk: Desk<N>,
    /// The desk's first request-port error: it reads no more requests after one (the loop
    /// goes on).
    desk_error: Option<PortError>,
    /// The tick's state as published (its fields updated in place).
    tick: Tick,
    /// `order` of the newest stream setpoint applied.
    last_setpoint: u64,
    /// The previous tick's wake-up [ns] (0 before the first tick).
    last_wake_ns: u64,
    recording: Option<GoalRecording>,
}

/// Where a report goes: the link's queue (a full one drops and counts it).
fn send(link: &mut LoopLink, what: FromLoop) {
    if link.reports.push(what).is_err() {
        link.dropped += 1;
    }
}

impl<const N: usize> GoalLoop<N> {
    /// Goals for a controller whose trajectory starts as `trajectory`, applied with
    /// `executor`, taken by the desk of `desk` (its ports opened now: call it on the
    /// control thread), what it applied recorded into `recording` if given.
    ///
    /// # Errors
    /// [`OpenError`] if the goal services cannot be opened.
    pub fn open(
        executor: Executor,
        trajectory: &crate::trajectory::Trajectory,
        desk: Context<N>,
        recording: Option<GoalRecording>,
    ) -> Result<Self, OpenError> {
        let (link, desk_link) = link::link(trajectory);
        let desk = Desk::open(desk, desk_link)?;
        let tick = *link.tick.input_buffer();
        Ok(Self {
            executor,
            link,
            desk,
            desk_error: None,
            tick,
            last_setpoint: 0,
            last_wake_ns: 0,
            recording,
        })
    }

    /// Runs `f` on the desk unless its port failed before; keeps the first error.
    fn serve(&mut self, f: impl FnOnce(&mut Desk<N>) -> Result<(), PortError>) {
        if self.desk_error.is_none()
            && let Err(e) = f(&mut self.desk)
        {
            self.desk_error = Some(e);
        }
    }

    /// While the controller waits for its plant: requests are refused `NotRunning`.
    pub fn idle(&mut self) {
        self.serve(|d| d.take_requests(0.0));
        self.desk.answer();
    }

    /// After the tick's command went out: the desk hands the tick's statuses to the status
    /// thread.
    pub fn after_command(&mut self) {
        self.desk.answer();
    }

    /// What the desk counted over the run (logged), and its port error if it had one.
    pub fn summary(&mut self) -> (GoalSummary, Option<&PortError>) {
        let mut summary = self.desk.summary();
        summary.reports_dropped = self.link.dropped;
        (summary, self.desk_error.as_ref())
    }

    /// Tells the desk which controller this is and its control period [s], before
    /// the first tick.
    pub fn introduce(&mut self, controller_instance: u64, period: f64) {
        self.tick.controller_instance = controller_instance;
        self.tick.period = period;
        self.link.tick.write(self.tick);
    }

    /// Before the step of the tick at `t` [s] on `q`, woken at `wake_ns`: the first tick
    /// starts an idle trajectory at the measured tip pose; the desk takes the requests
    /// waiting, the goals it accepted are applied in its order, then time-driven events
    /// happen.
    pub fn before_step(
        &mut self,
        controller: &mut Controller<N>,
        t: f64,
        q: &SVector<f64, N>,
        wake_ns: u64,
    ) {
        if self.tick.ticks == 0 {
            let tip = controller.chain().forward_kinematics(q);
            self.executor.start(controller.trajectory_mut(), t, &tip);
        }
        self.serve(|d| d.take_requests(t));
        let newest = *self.link.setpoints.read();
        let mut setpoint = (newest.order > self.last_setpoint).then_some(newest);
        let mut taken = 0;
        loop {
            let next = self.link.ops.peek().ok().map(|op| op.order);
            let op = match (next, setpoint) {
                // The setpoint came first: it goes before the next goal.
                (Some(order), Some(s)) if s.order < order => setpoint.take().map(|_| s),
                (Some(_), _) if taken < OPS_PER_TICK => {
                    taken += 1;
                    self.link.ops.pop().ok()
                }
                // Goals before the setpoint wait for the next tick: so does the setpoint.
                (Some(_), _) => None,
                (None, Some(s)) => setpoint.take().map(|_| s),
                (None, None) => None,
            };
            let Some(op) = op else { break };
            self.apply(controller, t, &op, wake_ns);
        }
        self.last_wake_ns = wake_ns;
        let link = &mut self.link;
        self.executor
            .advance(controller.trajectory_mut(), t, &mut |r: Report| {
                send(link, FromLoop::Report(r));
            });
    }

    fn apply(&mut self, controller: &mut Controller<N>, t: f64, op: &Op, wake_ns: u64) {
        let link = &mut self.link;
        self.executor
            .apply(controller.trajectory_mut(), t, op, &mut |r: Report| {
                send(link, FromLoop::Report(r));
            });
        let latency_ns = wake_ns.saturating_sub(op.request.timestamp_ns);
        send(
            link,
            FromLoop::Applied {
                order: op.order,
                latency_ns,
                wake_ns,
                first_tick: self.last_wake_ns <= op.request.timestamp_ns,
            },
        );
        if let Some(r) = &mut self.recording {
            r.push_applied(&Applied {
                t,
                latency_ns,
                request: op.request,
            });
        }
        if op.request.kind == protocol::client_to_controller::GoalKind::Stream as u32 {
            self.last_setpoint = self.last_setpoint.max(op.order);
        }
        self.tick.taken = self.tick.taken.max(op.order);
    }

    /// After the step of the tick at `t` [s] on `q`: publishes the trajectory if it
    /// changed, then the tick.
    pub fn after_step(
        &mut self,
        controller: &Controller<N>,
        t: f64,
        q: &SVector<f64, N>,
        step: &Result<Command<N>, crate::fault::Fault>,
    ) {
        if self.executor.take_changed() {
            self.link.shape.write(Shape {
                trajectory: controller.settings().trajectory,
            });
        }
        let tick = &mut self.tick;
        tick.ticks += 1;
        tick.t = t;
        tick.q[..N].copy_from_slice(q.as_slice());
        tick.streaming = self.executor.streaming();
        match step {
            Ok(c) => {
                tick.reference = c.reference;
                tick.running = Running::Running;
                self.executor
                    .observe(c.tracking.position_norm(), c.tracking.orientation_angle());
            }
            Err(f) => tick.running = Running::Faulted(f.code().into()),
        }
        self.link.tick.write(*tick);
    }

    /// The loop ended at `t` [s] (a fault's code, or `None`): every live goal is aborted,
    /// the desk publishes the last statuses and refuses what still waits.
    pub fn finish(&mut self, t: f64, fault: Option<u32>) {
        let why = fault.map_or(Why::Stopped, Why::Fault);
        let link = &mut self.link;
        self.executor.abort_all(t, why, &mut |r: Report| {
            send(link, FromLoop::Report(r));
        });
        self.tick.running = match fault {
            Some(code) => Running::Faulted(code),
            None => Running::Stopped,
        };
        self.link.tick.write(self.tick);
        // The last statuses; a request still waiting is refused (the loop runs no more).
        self.serve(|d| d.take_requests(t));
        self.desk.answer();
    }
}
