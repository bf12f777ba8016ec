//! The goal desk (`protocol/RUNTIME.md`, "Goals"), on the control thread: at each tick,
//! before the step, it reads every request waiting (up to [`BATCH`]), checks them in
//! order and hands the accepted ones to the loop's executor, which applies them in the
//! same tick; after the tick's command it turns what the loop reported into statuses
//! (with an `Active` status of each moving goal every 100 ms) and hands them all to the
//! status thread ([`super::statuses`]), which publishes them. No request waits for a
//! thread to wake: one published before a tick's wake-up is applied by that tick.
//! Allocation-free after [`Desk::open`] (but for iceoryx2's mapping of a new client's
//! memory, once per client), no lock, no log; its work per tick is bounded (at most
//! [`BATCH`] requests read, [`OPS_PER_TICK`] handed over, the rest refused `Busy`).

#![expect(
    clippy::result_large_err,
    reason = "a Rejection holds its message in place, without allocating: 200 bytes, moved only when a request is refused"
)]

use super::check::Checker;
use super::link::{DeskLink, FromLoop, OPS_PER_TICK, Running, Tick};
use super::remembered::Remembered;
use super::status::{Rejection, set_reason, status};
use super::statuses::StatusSender;
use crate::goal::{self, GoalKey, Op, Report, What};
use crate::plan::limits::MotionLimits;
use crate::trajectory::Trajectory;
use model::udq::Pose;
use protocol::client_to_controller::{GoalKind, GoalRequest, MAX_WAYPOINTS, RequestFlags};
use protocol::controller_to_client::{GoalState, GoalStatus, ReasonCode};
use protocol::ipc::{GoalRequestPort, Namespace, OpenError, PortError};
use protocol::service::ServiceNames;
use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};
use tracing::info;

/// How often an `Active` status of each moving goal is published.
pub const PROGRESS_PERIOD: Duration = Duration::from_millis(100);
/// Goal ids remembered per controller run (to refuse one used again), and clients (their
/// last sequence): at least this many of the newest, at most twice as many.
const REMEMBERED: usize = 16_384;
/// Requests read at one tick at most (the rest wait in the service's buffer for the next).
pub const BATCH: usize = 64;
/// A tick's time per path check it may make: the check follows a path by differential IK
/// (40-200 µs measured), so a tick checks at most one path per 1.25 ms of its period, at
/// least one, at most [`OPS_PER_TICK`] (4 at 200 Hz, 1 at 1 kHz: 20 % of a period at most).
const PATH_CHECK_BUDGET_S: f64 = 1.25e-3;

/// The paths a tick of `period` [s] checks at most ([`PATH_CHECK_BUDGET_S`]).
fn path_checks_per_tick(period: f64) -> usize {
    ((period / PATH_CHECK_BUDGET_S) as usize).clamp(1, OPS_PER_TICK)
}

/// Goals tracked at most: live in the loop, or handed over and not started yet (with room
/// to spare, so that the table's churn never reallocates it).
const TRACKED: usize = 4 * (goal::LIVE_CAPACITY + super::link::OP_QUEUE);

/// What the goal desk works with.
pub struct Context<const N: usize> {
    /// The service names (the prefix).
    pub names: ServiceNames,
    /// The iceoryx2 namespace.
    pub namespace: Namespace,
    /// The checks.
    pub checker: Checker<N>,
    /// `goals.accept`.
    pub accept: bool,
    /// The status thread's queue.
    pub statuses: StatusSender,
}

impl<const N: usize> Context<N> {
    /// The desk of a daemon running `scenario` on `chain`: the scenario's bounds, limits,
    /// follow and goal settings for the checks, its `goals.accept`; statuses to `statuses`.
    #[must_use]
    pub fn of_scenario(
        scenario: &scenario::Scenario,
        chain: &model::Chain<N>,
        names: ServiceNames,
        namespace: Namespace,
        statuses: StatusSender,
    ) -> Self {
        use crate::scenario as sc;
        Self {
            names,
            namespace,
            checker: Checker::new(
                chain.clone(),
                scenario.chain.joint_names.clone(),
                sc::bounds(scenario),
                sc::default_limits(scenario),
                sc::follow_settings(scenario),
                sc::goal_settings(scenario),
            ),
            accept: scenario.goals.resolve().accept,
            statuses,
        }
    }
}

/// Percentiles of the goal latency [µs].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Latency {
    /// Goals measured.
    pub count: u64,
    /// Median [µs].
    pub p50: f64,
    /// 99th percentile [µs].
    pub p99: f64,
    /// Largest [µs].
    pub max: f64,
}

/// What the goal desk counted over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct GoalSummary {
    /// Requests read.
    pub requests: u64,
    /// Goals accepted (a stream once).
    pub accepted: u64,
    /// Requests rejected.
    pub rejected: u64,
    /// Stream setpoints handed to the loop.
    pub setpoints: u64,
    /// Requests lost before they were read (gaps in the clients' sequences).
    pub lost: u64,
    /// Statuses published (queued for the status thread).
    pub statuses: u64,
    /// Statuses dropped: the status thread's queue was full.
    pub statuses_dropped: u64,
    /// The loop's reports dropped: more in one tick than the link's queue holds.
    pub reports_dropped: u64,
    /// From a request's stamp to the wake-up of the tick that applied it.
    pub latency_us: Latency,
    /// The same latency in its parts.
    pub parts: LatencyParts,
}

/// The goal latency in its parts, for every goal and setpoint the loop applied: the
/// request's stamp (the client's `CLOCK_MONOTONIC`) → read by the goal desk → checked
/// and handed over to the loop → the wake-up of the tick that applied it. The tick that
/// reads a request woke before it read, so [`GoalSummary::latency_us`] (stamp → that
/// wake-up) is below the read's part, and the last part is 0 for a goal the reading
/// tick applied.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LatencyParts {
    /// Stamp → read by the goal desk (the client's publish, the wait for the next tick,
    /// the requests before it in the tick) [µs].
    pub to_read_us: Latency,
    /// Read → checked and handed over (the checks, the plan, the path followed) [µs].
    pub check_us: Latency,
    /// Handed over → the wake-up of the tick that applied it [µs] (0 when the tick that
    /// read it applied it).
    pub to_tick_us: Latency,
    /// Applied by the first tick to start after the stamp.
    pub first_tick: u64,
    /// Applied by a later tick (it came during the tick's read, or waited for a tick
    /// that took fewer goals).
    pub later_tick: u64,
}

/// When the goal desk had a goal it handed over [ns, `CLOCK_MONOTONIC`].
#[derive(Clone, Copy, Debug)]
struct Handed {
    order: u64,
    stamp_ns: u64,
    read_ns: u64,
    handed_ns: u64,
}

/// The histograms of [`LatencyParts`] [ns].
struct PartHistograms {
    to_read: hdrhistogram::Histogram<u64>,
    check: hdrhistogram::Histogram<u64>,
    to_tick: hdrhistogram::Histogram<u64>,
    first_tick: u64,
    later_tick: u64,
}

fn histogram() -> hdrhistogram::Histogram<u64> {
    hdrhistogram::Histogram::new_with_bounds(
        super::super::stats::LOWEST_NS,
        super::super::stats::HIGHEST_NS,
        3,
    )
    .expect("valid histogram bounds")
}

impl Latency {
    fn of(h: &hdrhistogram::Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let us = |ns: u64| ns as f64 / 1e3;
        Self {
            count: h.len(),
            p50: us(h.value_at_quantile(0.5)),
            p99: us(h.value_at_quantile(0.99)),
            max: us(h.max()),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Tracked {
    kind: u32,
    active: bool,
    start: f64,
    end: f64,
    segments: usize,
    ends: [f64; MAX_WAYPOINTS],
}

#[derive(Clone, Copy, Debug)]
struct Stream {
    key: GoalKey,
    anchor: Pose,
    limits: MotionLimits,
    ended: bool,
}

/// The goal desk (see the module).
pub struct Desk<const N: usize> {
    requests: GoalRequestPort,
    statuses: StatusSender,
    link: DeskLink,
    checker: Checker<N>,
    accept: bool,
    /// `order` of the last goal or setpoint handed to the loop.
    order: u64,
    /// The trajectory as predicted after the last goal handed over, while the loop has not
    /// taken it yet.
    mirror: Option<Trajectory>,
    stream: Option<Stream>,
    tracked: HashMap<GoalKey, Tracked>,
    seen: Remembered<GoalKey, ()>,
    clients: Remembered<u64, u64>,
    /// The requests of one wake-up, each with the time it was read [ns] (kept for its
    /// memory).
    batch: Vec<(GoalRequest, u64)>,
    /// Those of them admitted (kept for its memory).
    admitted: Vec<(GoalRequest, GoalKind, u64)>,
    /// The `Active` statuses of one progress report (kept for its memory).
    progress: Vec<GoalStatus>,
    /// Goals and setpoints handed over in this tick.
    handed_this_tick: usize,
    /// Paths followed by the check in this tick (`MoveTo`, `Waypoints`).
    paths_this_tick: usize,
    /// The time of the tick being served [s].
    now: f64,
    sequence: u64,
    latency: hdrhistogram::Histogram<u64>,
    /// Goals and setpoints handed over, not yet reported applied (oldest first).
    handed: VecDeque<Handed>,
    parts: PartHistograms,
    summary: GoalSummary,
    tick: Tick,
    last_progress: Instant,
}

impl<const N: usize> Desk<N> {
    /// The desk of `ctx`, its ports opened now, its ends of `link`: call it on the thread
    /// that uses it (iceoryx2's ports are not `Send`), the control thread.
    ///
    /// # Errors
    /// [`OpenError`] if the goal services cannot be opened.
    pub fn open(ctx: Context<N>, link: DeskLink) -> Result<Self, OpenError> {
        let requests = GoalRequestPort::open(&ctx.names, &ctx.namespace)?;
        Ok(Self::new(
            requests,
            ctx.statuses,
            link,
            ctx.checker,
            ctx.accept,
        ))
    }
}

fn replaces(request: &GoalRequest, kind: GoalKind, stream: Option<&Stream>) -> bool {
    match kind {
        GoalKind::Waypoints => !request.flags.contains(RequestFlags::APPEND),
        GoalKind::Stream => stream.is_none_or(|s| s.key != GoalKey::of(request)),
        _ => true,
    }
}

impl<const N: usize> Desk<N> {
    fn new(
        requests: GoalRequestPort,
        statuses: StatusSender,
        mut link: DeskLink,
        checker: Checker<N>,
        accept: bool,
    ) -> Self {
        let tick = *link.tick.read();
        Self {
            requests,
            statuses,
            link,
            checker,
            accept,
            order: 0,
            mirror: None,
            stream: None,
            tracked: HashMap::with_capacity(TRACKED),
            seen: Remembered::new(REMEMBERED),
            clients: Remembered::new(REMEMBERED),
            batch: Vec::with_capacity(BATCH),
            admitted: Vec::with_capacity(BATCH),
            progress: Vec::with_capacity(TRACKED),
            handed_this_tick: 0,
            paths_this_tick: 0,
            now: 0.0,
            sequence: 0,
            latency: histogram(),
            handed: VecDeque::with_capacity(4 * super::link::OP_QUEUE + 1),
            parts: PartHistograms {
                to_read: histogram(),
                check: histogram(),
                to_tick: histogram(),
                first_tick: 0,
                later_tick: 0,
            },
            summary: GoalSummary::default(),
            tick,
            last_progress: Instant::now(),
        }
    }

    /// Before the step of the tick at `now` [s] on the run clock: the loop's last tick
    /// and reports taken in, then every request waiting (up to [`BATCH`]) read, checked,
    /// and the accepted handed over for this tick; their statuses queued for the status
    /// thread, woken by [`Self::answer`].
    ///
    /// # Errors
    /// [`PortError`] from the request port.
    pub fn take_requests(&mut self, now: f64) -> Result<(), PortError> {
        self.now = now;
        self.handed_this_tick = 0;
        self.paths_this_tick = 0;
        self.tick = *self.link.tick.read();
        self.drain_reports();
        let mut batch = std::mem::take(&mut self.batch);
        batch.clear();
        let mut read = Ok(());
        while batch.len() < BATCH {
            match self.requests.next_request() {
                Ok(Some(r)) => batch.push((r, rt::monotonic_ns())),
                Ok(None) => break,
                Err(e) => {
                    read = Err(e);
                    break;
                }
            }
        }
        if !batch.is_empty() {
            self.batch(&batch);
        }
        self.batch = batch;
        read
    }

    /// After the tick's command went out: the loop's reports turned into statuses, an
    /// `Active` status of each moving goal every [`PROGRESS_PERIOD`], and the status
    /// thread woken to publish the tick's statuses, in order.
    pub fn answer(&mut self) {
        self.tick = *self.link.tick.read();
        self.drain_reports();
        if self.last_progress.elapsed() >= PROGRESS_PERIOD {
            self.last_progress = Instant::now();
            self.progress();
        }
        self.statuses.wake();
    }

    /// What it counted over the run (logged).
    #[must_use]
    pub fn summary(&mut self) -> GoalSummary {
        self.summary.statuses_dropped = self.statuses.dropped();
        self.summary.latency_us = Latency::of(&self.latency);
        let p = &self.parts;
        self.summary.parts = LatencyParts {
            to_read_us: Latency::of(&p.to_read),
            check_us: Latency::of(&p.check),
            to_tick_us: Latency::of(&p.to_tick),
            first_tick: p.first_tick,
            later_tick: p.later_tick,
        };
        let s = &self.summary;
        info!(
            requests = s.requests,
            accepted = s.accepted,
            rejected = s.rejected,
            setpoints = s.setpoints,
            lost = s.lost,
            latency_p50_us = s.latency_us.p50,
            latency_p99_us = s.latency_us.p99,
            check_p99_us = s.parts.check_us.p99,
            first_tick = s.parts.first_tick,
            later_tick = s.parts.later_tick,
            "goals"
        );
        self.summary
    }

    /// Publishes `s` at `time_s` on the run clock [s] (queued for the status thread).
    fn publish(&mut self, mut s: GoalStatus, time_s: f64) {
        self.sequence += 1;
        s.sequence = self.sequence;
        s.timestamp_ns = rt::monotonic_ns();
        s.controller_instance = self.tick.controller_instance;
        s.time_s = time_s;
        self.summary.statuses += 1;
        self.statuses.push(&s);
    }

    fn reject(&mut self, request: &GoalRequest, r: &Rejection) {
        self.summary.rejected += 1;
        let mut s = status(GoalKey::of(request), request.kind, GoalState::Rejected);
        s.kind = request.kind().map_or(0, u32::from);
        s.request_sequence = request.sequence;
        set_reason(&mut s, r);
        self.publish(s, self.tick.t)
    }

    /// The sequence, integer fields and state checks every request passes first.
    fn admit(&mut self, r: &GoalRequest) -> Option<GoalKind> {
        self.summary.requests += 1;
        if r.client_instance != 0 {
            let last = self.clients.insert(r.client_instance, r.sequence);
            match last {
                None => {}
                Some(last) if r.sequence <= last => {
                    self.clients.insert(r.client_instance, last);
                    let why = Rejection::new(
                        ReasonCode::InvalidRequest,
                        format_args!("sequence {} did not grow (the last was {last})", r.sequence),
                    )
                    .value(r.sequence as f64);
                    self.reject(r, &why);
                    return None;
                }
                Some(last) if r.sequence > last + 1 => self.lost(r, last),
                Some(_) => {}
            }
        }
        let why = match r.check() {
            Err(e) => Some(Rejection::new(
                ReasonCode::InvalidRequest,
                format_args!("{e}"),
            )),
            Ok(_)
                if r.controller_instance != 0
                    && r.controller_instance != self.tick.controller_instance =>
            {
                Some(Rejection::new(
                    ReasonCode::OtherController,
                    format_args!(
                        "the request is for controller {:#x}, this is {:#x}",
                        r.controller_instance, self.tick.controller_instance
                    ),
                ))
            }
            Ok(_) if !self.accept => Some(Rejection::new(
                ReasonCode::GoalsDisabled,
                format_args!("the scenario accepts no goals (goals.accept = false)"),
            )),
            Ok(_) if self.tick.running != Running::Running => Some(Rejection::new(
                ReasonCode::NotRunning,
                format_args!(
                    "{}",
                    match self.tick.running {
                        Running::NotYet => "the control loop has not started yet",
                        Running::Faulted(_) => "the controller faulted",
                        _ => "the controller is stopping",
                    }
                ),
            )),
            Ok(kind) => return Some(kind),
        };
        if let Some(why) = why {
            self.reject(r, &why);
        }
        None
    }

    /// Requests after `last` up to `r` were lost.
    fn lost(&mut self, r: &GoalRequest, last: u64) {
        let gap = r.sequence - last - 1;
        self.summary.lost += gap;
        let mut s = status(
            GoalKey {
                client: r.client_instance,
                goal: 0,
            },
            0,
            GoalState::Rejected,
        );
        s.request_sequence = last + 1;
        let why = Rejection::new(
            ReasonCode::RequestsLost,
            format_args!(
                "{gap} requests lost (sequence {} to {}): sent faster than the controller reads",
                last + 1,
                r.sequence - 1
            ),
        )
        .value(gap as f64);
        set_reason(&mut s, &why);
        s.index = u32::try_from(gap).unwrap_or(u32::MAX);
        self.summary.rejected += 1;
        self.publish(s, self.tick.t)
    }

    /// Checks a batch of requests, each with the time it was read [ns].
    fn batch(&mut self, batch: &[(GoalRequest, u64)]) {
        let mut admitted = std::mem::take(&mut self.admitted);
        admitted.clear();
        self.admit_and_handle(batch, &mut admitted);
        self.admitted = admitted;
    }

    /// [`Self::batch`] with `admitted` to fill.
    fn admit_and_handle(
        &mut self,
        batch: &[(GoalRequest, u64)],
        admitted: &mut Vec<(GoalRequest, GoalKind, u64)>,
    ) {
        for (r, read_ns) in batch {
            if let Some(kind) = self.admit(r) {
                admitted.push((*r, kind, *read_ns));
            }
        }
        let last_replacing = admitted
            .iter()
            .rposition(|(r, k, _)| replaces(r, *k, self.stream.as_ref()));
        for (i, (r, kind, read_ns)) in admitted.iter().enumerate() {
            let later_setpoint = *kind == GoalKind::Stream
                && admitted[i + 1..]
                    .iter()
                    .any(|(o, k, _)| *k == GoalKind::Stream && GoalKey::of(o) == GoalKey::of(r));
            if later_setpoint {
                continue; // newest wins
            }
            match last_replacing {
                Some(j) if i < j && matches!(kind, GoalKind::MoveTo | GoalKind::Waypoints) => {
                    let by = admitted[j].0.sequence;
                    let why = Rejection::new(
                        ReasonCode::Superseded,
                        format_args!(
                            "request {by} of the same batch replaced it before it was checked"
                        ),
                    )
                    .value(by as f64);
                    self.reject(r, &why);
                }
                _ => self.handle(r, *kind, *read_ns),
            }
        }
    }

    /// The trajectory a new goal applies to, and when the loop will apply it: the loop's
    /// own (or, while goals handed over are not taken yet, as predicted after them).
    fn base(&mut self) -> (Trajectory, f64) {
        if self.tick.taken >= self.order {
            self.mirror = None;
        }
        let base = match self.mirror {
            Some(m) => m,
            None if self.tick.streaming => Trajectory::Stream(self.tick.reference),
            None => self.link.shape.read().trajectory,
        };
        let mut t = self.now;
        if let Trajectory::Planned(p) = &base {
            t = t.max(p.changed());
        }
        (base, t)
    }

    /// Whether `key` is new to this run (then remembered); a used one is refused
    /// `DuplicateGoal`.
    fn first_use(&mut self, r: &GoalRequest, key: GoalKey) -> bool {
        if self.seen.insert(key, ()).is_none() {
            return true;
        }
        let why = Rejection::new(
            ReasonCode::DuplicateGoal,
            format_args!("goal id {} was used before by this client", key.goal),
        )
        .value(key.goal as f64);
        self.reject(r, &why);
        false
    }

    /// Checks and hands over `r`, read at `read_ns`.
    fn handle(&mut self, r: &GoalRequest, kind: GoalKind, read_ns: u64) {
        let key = GoalKey::of(r);
        if kind == GoalKind::Stream {
            return self.setpoint(r, key, read_ns);
        }
        if !self.first_use(r, key) {
            return;
        }
        if kind == GoalKind::Cancel {
            let target = GoalKey {
                client: match r.target_client {
                    0 => r.client_instance,
                    c => c,
                },
                goal: r.target_goal,
            };
            if !self.tracked.contains_key(&target) {
                let why = crate::goal::Why::UnknownGoal(target);
                return self.reject(r, &Rejection::of_why(&why, self.checker.names()));
            }
        }
        let resolved = match self.checker.resolve(r, &self.tick.reference.pose) {
            Ok(resolved) => resolved,
            Err(why) => return self.reject(r, &why),
        };
        let followed = matches!(kind, GoalKind::MoveTo | GoalKind::Waypoints);
        let paths = path_checks_per_tick(self.tick.period);
        if self.handed_this_tick >= OPS_PER_TICK || (followed && self.paths_this_tick >= paths) {
            let (most, what) = if self.handed_this_tick >= OPS_PER_TICK {
                (OPS_PER_TICK, "goals were taken")
            } else {
                (paths, "paths were checked")
            };
            let why = Rejection::new(
                ReasonCode::Busy,
                format_args!("{most} {what} in this tick already (the most a tick takes)"),
            )
            .value(most as f64);
            return self.reject(r, &why);
        }
        self.paths_this_tick += usize::from(followed);
        let (base, t) = self.base();
        let op = Op {
            order: self.order + 1,
            request: resolved,
        };
        let q = self.tick.q;
        let plan = match self.checker.plan(&op, &base, t, &q) {
            Ok(p) => p,
            Err(why) => return self.reject(r, &why),
        };
        if self.link.ops.push(op).is_err() {
            // Never: the loop takes every goal handed over in its tick.
            let why = Rejection::new(
                ReasonCode::Busy,
                format_args!("the control loop's goal queue is full"),
            );
            return self.reject(r, &why);
        }
        self.handed_this_tick += 1;
        self.order += 1;
        self.handed_over(r, read_ns);
        self.mirror = Some(Trajectory::Planned(plan));
        if let Some(s) = &mut self.stream {
            s.ended = true;
        }
        let end = plan.end_time();
        self.accepted(r, key, t, end)
    }

    fn accepted(&mut self, r: &GoalRequest, key: GoalKey, t: f64, end: f64) {
        self.summary.accepted += 1;
        self.tracked.insert(
            key,
            Tracked {
                kind: r.kind,
                active: false,
                start: t,
                end,
                segments: 0,
                ends: [0.0; MAX_WAYPOINTS],
            },
        );
        let mut s = status(key, r.kind, GoalState::Accepted);
        s.request_sequence = r.sequence;
        if end.is_finite() {
            s.duration_s = (end - t).max(0.0);
            s.remaining_s = s.duration_s;
        }
        self.publish(s, self.tick.t)
    }

    fn setpoint(&mut self, r: &GoalRequest, key: GoalKey, read_ns: u64) {
        let current = self.stream.filter(|s| s.key == key);
        if let Some(s) = current {
            if s.ended {
                return; // an ended stream's setpoints: its final status was sent
            }
            let checked = self.checker.resolve(r, &s.anchor).and_then(|resolved| {
                self.checker
                    .setpoint(&resolved, &s.limits)
                    .map(|()| resolved)
            });
            match checked {
                Ok(resolved) => self.hand_setpoint(resolved, read_ns),
                Err(why) => {
                    let mut st = status(key, r.kind, GoalState::SetpointRefused);
                    st.request_sequence = r.sequence;
                    set_reason(&mut st, &why);
                    self.publish(st, self.tick.t);
                }
            }
            return;
        }
        if !self.first_use(r, key) {
            return;
        }
        let anchor = self.tick.reference.pose;
        let checked = self.checker.resolve(r, &anchor).and_then(|resolved| {
            let limits = goal::limits(&resolved);
            self.checker
                .setpoint(&resolved, &limits)
                .map(|()| (resolved, limits))
        });
        let (resolved, limits) = match checked {
            Ok(x) => x,
            Err(why) => return self.reject(r, &why),
        };
        self.stream = Some(Stream {
            key,
            anchor,
            limits,
            ended: false,
        });
        self.hand_setpoint(resolved, read_ns);
        self.mirror = Some(Trajectory::Stream(self.tick.reference));
        self.accepted(r, key, self.now, f64::INFINITY)
    }

    fn hand_setpoint(&mut self, resolved: GoalRequest, read_ns: u64) {
        self.order += 1;
        self.summary.setpoints += 1;
        self.link.setpoints.write(Op {
            order: self.order,
            request: resolved,
        });
        self.handed_over(&resolved, read_ns);
    }

    /// `r` was handed over as `self.order` now, read at `read_ns`.
    fn handed_over(&mut self, r: &GoalRequest, read_ns: u64) {
        // A setpoint the loop never takes (a newer one overwrote it) is never reported:
        // bounded by the loop's op queue plus a few setpoints.
        if self.handed.len() >= 4 * super::link::OP_QUEUE {
            self.handed.pop_front();
        }
        self.handed.push_back(Handed {
            order: self.order,
            stamp_ns: r.timestamp_ns,
            read_ns,
            handed_ns: rt::monotonic_ns(),
        });
    }

    /// The loop took goal `order` at the tick woken at `wake_ns`.
    fn applied(&mut self, order: u64, wake_ns: u64, first_tick: bool) {
        while self.handed.front().is_some_and(|h| h.order < order) {
            self.handed.pop_front(); // setpoints overwritten before the loop took them
        }
        let Some(h) = self.handed.front().copied().filter(|h| h.order == order) else {
            return;
        };
        self.handed.pop_front();
        let p = &mut self.parts;
        let record = |hist: &mut hdrhistogram::Histogram<u64>, from: u64, to: u64| {
            hist.saturating_record(to.saturating_sub(from).max(1));
        };
        record(&mut p.to_read, h.stamp_ns, h.read_ns);
        record(&mut p.check, h.read_ns, h.handed_ns);
        record(&mut p.to_tick, h.handed_ns, wake_ns);
        if first_tick {
            p.first_tick += 1;
        } else {
            p.later_tick += 1;
        }
    }

    fn drain_reports(&mut self) {
        while let Ok(m) = self.link.reports.pop() {
            match m {
                FromLoop::Applied {
                    order,
                    latency_ns,
                    wake_ns,
                    first_tick,
                } => {
                    self.latency.saturating_record(latency_ns.max(1));
                    self.applied(order, wake_ns, first_tick);
                }
                FromLoop::Report(r) => self.report(&r),
            }
        }
    }

    fn report(&mut self, r: &Report) {
        let kind = r.kind as u32;
        let state = match r.what {
            What::Started { .. } => GoalState::Active,
            What::Reached => GoalState::Reached,
            What::Preempted => GoalState::Preempted,
            What::Canceled => GoalState::Canceled,
            What::Aborted(_) => GoalState::Aborted,
            What::SetpointRefused(_) => GoalState::SetpointRefused,
        };
        let mut s = status(r.key, kind, state);
        if let What::Started {
            start,
            end,
            segments,
            ends,
        } = r.what
        {
            let tracked = self.tracked.entry(r.key).or_insert(Tracked {
                kind,
                active: true,
                start,
                end,
                segments,
                ends,
            });
            (tracked.active, tracked.start, tracked.end) = (true, start, end);
            (tracked.segments, tracked.ends) = (segments, ends);
            if end.is_finite() {
                s.duration_s = end - start;
                s.remaining_s = (end - r.t).max(0.0);
            }
            s.waypoint = u32::from(segments > 0);
        }
        match r.what {
            What::Aborted(why) => {
                set_reason(&mut s, &Rejection::of_why(&why, self.checker.names()))
            }
            What::SetpointRefused(refusal) => {
                set_reason(&mut s, &Rejection::of(&refusal, self.checker.names()));
            }
            _ => {}
        }
        if state.is_final() {
            if let Some(t) = self.tracked.remove(&r.key)
                && state == GoalState::Reached
            {
                s.progress = 1.0;
                if t.end.is_finite() {
                    s.duration_s = t.end - t.start;
                }
            }
            if let Some(stream) = &mut self.stream
                && stream.key == r.key
            {
                stream.ended = true;
            }
        }
        self.publish(s, r.t)
    }

    /// An `Active` status of every moving goal, at the newest tick's time.
    fn progress(&mut self) {
        let t = self.tick.t;
        let mut statuses = std::mem::take(&mut self.progress);
        statuses.clear();
        statuses.extend(
            self.tracked
                .iter()
                .filter(|(_, g)| g.active)
                .map(|(key, g)| {
                    let mut s = status(*key, g.kind, GoalState::Active);
                    if g.end.is_finite() {
                        let span = g.end - g.start;
                        s.progress = if span > 0.0 {
                            ((t - g.start) / span).clamp(0.0, 1.0)
                        } else {
                            1.0
                        };
                        s.remaining_s = (g.end - t).max(0.0);
                        s.duration_s = span;
                    }
                    if g.segments > 0 {
                        let passed = g.ends[..g.segments].iter().filter(|&&e| e <= t).count();
                        s.waypoint = (passed + 1).min(g.segments) as u32;
                    }
                    s
                }),
        );
        for s in &statuses {
            self.publish(*s, t);
        }
        self.progress = statuses;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_checks_one_path_per_1_25_ms_of_its_period() {
        assert_eq!(path_checks_per_tick(1.0 / 200.0), 4);
        assert_eq!(path_checks_per_tick(1.0 / 400.0), 2);
        assert_eq!(path_checks_per_tick(1.0 / 1000.0), 1);
        assert_eq!(path_checks_per_tick(1.0 / 50.0), OPS_PER_TICK);
        assert_eq!(path_checks_per_tick(0.0), 1, "before the period is known");
    }
}
