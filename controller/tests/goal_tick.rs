//! A goal is taken by the control tick itself: one published before a tick is checked,
//! accepted and applied by that very tick, not by a later one (the goal latency of
//! `protocol/RUNTIME.md`, "Batches and floods"). The loop's goal side is driven tick by
//! tick here, with the real iceoryx2 goal services and a real client on them; the step
//! between is the real controller's.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use controller::daemon::config::{DaemonArgs, DaemonConfig};
use controller::daemon::goals::{desk, hook::GoalLoop, statuses};
use controller::goal::Executor;
use controller::scenario as sc;
use controller::step::Controller;
use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest};
use protocol::controller_to_client::{GoalState, GoalStatus, ReasonCode};
use protocol::ipc::{ClientPorts, Namespace};
use scenario::Scenario;
use std::time::Duration;
use test_support::{prefix, repo};

/// The goal side and the controller of `paper_idle.toml`, a client on the same prefix.
struct Bench {
    goals: GoalLoop<7>,
    controller: Controller<7>,
    client: ClientPorts,
    period: f64,
    ticks: u32,
    names: protocol::service::ServiceNames,
}

impl Bench {
    fn new(test: &str) -> Self {
        let file = repo("configs/scenarios/paper_idle.toml");
        let cfg = DaemonConfig::resolve(&DaemonArgs {
            scenario: file.clone(),
            prefix: Some(prefix(test)),
            ..DaemonArgs::default()
        })
        .unwrap();
        let s = Scenario::load(&file).unwrap();
        let chain = s.chain::<7>().unwrap();
        let controller = Controller::new(chain.clone(), sc::settings(&s, &chain).unwrap());
        let namespace = Namespace::open(None).unwrap();
        // The status thread runs until the test's process ends.
        let (sender, _thread) = statuses::spawn(
            cfg.names,
            namespace.clone(),
            None,
            std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
        )
        .unwrap();
        let mut goals = GoalLoop::open(
            Executor::new(sc::goal_settings(&s), sc::idle(&s)),
            &controller.settings().trajectory,
            desk::Context::of_scenario(&s, &chain, cfg.names, namespace.clone(), sender),
            None,
        )
        .unwrap();
        goals.introduce(0x7e57, s.control_period());
        let client = ClientPorts::open(&cfg.names, &namespace).unwrap();
        Self {
            goals,
            controller,
            client,
            period: s.control_period(),
            ticks: 0,
            names: cfg.names,
        }
    }

    /// One tick at rest at the scenario's initial state; its time [s].
    fn tick(&mut self) -> f64 {
        let state = Scenario::load(&repo("configs/scenarios/paper_idle.toml"))
            .unwrap()
            .initial_state::<7>();
        let t = f64::from(self.ticks) * self.period;
        let wake_ns = rt::monotonic_ns();
        self.goals
            .before_step(&mut self.controller, t, &state.q, wake_ns);
        let command = self.controller.step(&state, t);
        assert!(command.is_ok(), "{command:?}");
        self.goals
            .after_step(&self.controller, t, &state.q, &command);
        self.goals.after_command();
        self.ticks += 1;
        t
    }

    /// A `MoveTo` 1 cm up from the reference pose, over 1 s, as goal `id`.
    fn send_move(&self, id: u64) {
        let mut r = GoalRequest::zeroed();
        r.sequence = id;
        r.client_instance = 0xc1;
        r.goal_id = id;
        r.timestamp_ns = rt::monotonic_ns();
        r.kind = GoalKind::MoveTo.into();
        r.frame = Frame::Relative.into();
        r.pose_count = 1;
        r.poses[0] = GoalPose {
            position: [0.0, 0.0, 0.01],
            orientation: [1.0, 0.0, 0.0, 0.0],
        };
        r.durations[0] = 1.0;
        self.client.send(&r).unwrap();
    }

    /// Every status published so far (the status thread publishes them within a
    /// millisecond of the tick: none new for 100 ms ends the wait).
    fn statuses(&self) -> Vec<GoalStatus> {
        let mut all = Vec::new();
        loop {
            let _ = self.client.wait_for_status(Duration::from_millis(100));
            let before = all.len();
            all.extend(std::iter::from_fn(|| self.client.next_status().unwrap()));
            if all.len() == before {
                return all;
            }
        }
    }
}

#[test]
fn a_goal_sent_before_a_tick_is_applied_by_that_tick() {
    let mut b = Bench::new("goal_tick_applied");
    // Before the loop's first tick has stepped, a goal is refused: the loop is not running.
    b.send_move(1);
    b.tick();
    let first = b.statuses();
    assert_eq!(first.len(), 1, "{first:?}");
    assert_eq!(first[0].state(), Ok(GoalState::Rejected));
    assert_eq!(
        first[0].reason(),
        Ok(Some(ReasonCode::NotRunning)),
        "{}",
        first[0].message()
    );

    // Running: the goal sent now is accepted and active in the very next tick.
    b.tick();
    b.send_move(2);
    let t = b.tick();
    let statuses = b.statuses();
    let states: Vec<_> = statuses.iter().map(|s| (s.goal_id, s.state())).collect();
    // (More `Active` ones may follow: the progress report, every 100 ms of wall time.)
    assert_eq!(
        states[..2],
        [(2, Ok(GoalState::Accepted)), (2, Ok(GoalState::Active))],
        "{statuses:?}"
    );
    assert!(
        states[2..].iter().all(|s| s.1 == Ok(GoalState::Active)),
        "{states:?}"
    );
    let active = &statuses[1];
    assert_eq!(active.time_s, t, "active from the tick after the send");
    assert!(
        (active.duration_s - 1.0).abs() < 1e-9,
        "{}",
        active.duration_s
    );

    // Five goals at once: a tick takes four, the fifth is refused `Busy` unplanned.
    let base = 3;
    for id in base..base + 5 {
        let mut r = GoalRequest::zeroed();
        r.sequence = id;
        r.client_instance = 0xc1;
        r.goal_id = id;
        r.timestamp_ns = rt::monotonic_ns();
        r.kind = GoalKind::Hold.into();
        b.client.send(&r).unwrap();
    }
    b.tick();
    let holds = b.statuses();
    let answers: Vec<_> = holds
        .iter()
        .filter(|s| matches!(s.state(), Ok(GoalState::Accepted | GoalState::Rejected)))
        .map(|s| (s.goal_id, s.state(), s.reason()))
        .collect();
    assert_eq!(answers.len(), 5, "{holds:?}");
    assert!(
        answers[..4].iter().all(|a| a.1 == Ok(GoalState::Accepted)),
        "{answers:?}"
    );
    assert_eq!(
        answers[4],
        (
            base + 4,
            Ok(GoalState::Rejected),
            Ok(Some(ReasonCode::Busy))
        ),
        "{holds:?}"
    );
}

#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

/// What a tick pays for goals: nothing, but once per new client. Its first request makes
/// iceoryx2 map the client's memory in the tick that reads it (RUNTIME.md, "Batches and
/// floods"); the statuses are the status thread's to publish. The count and the tick's
/// time are printed (`cargo test --release -p controller --test goal_tick -- --nocapture`).
#[test]
fn only_a_new_clients_first_request_allocates_in_the_tick() {
    let mut b = Bench::new("goal_tick_alloc");
    b.tick();
    b.tick();
    let state = Scenario::load(&repo("configs/scenarios/paper_idle.toml"))
        .unwrap()
        .initial_state::<7>();
    let counted_tick = |b: &mut Bench| {
        let t = f64::from(b.ticks) * b.period;
        let started = std::time::Instant::now();
        let ((), before) = test_support::alloc::count(|| {
            b.goals
                .before_step(&mut b.controller, t, &state.q, rt::monotonic_ns());
        });
        let took = started.elapsed();
        let command = b.controller.step(&state, t);
        let ((), after) = test_support::alloc::count(|| {
            b.goals.after_step(&b.controller, t, &state.q, &command);
            b.goals.after_command();
        });
        b.ticks += 1;
        (before + after, took)
    };
    // The first client's goals, each preempting the last: nothing allocated.
    for id in 1..=5 {
        b.send_move(id);
        let (allocations, took) = counted_tick(&mut b);
        assert_eq!(allocations, 0, "goal {id} of a connected client ({took:?})");
    }
    // A new client's first request: iceoryx2 connects to it in this tick, and only then.
    let namespace = Namespace::open(None).unwrap();
    let second = ClientPorts::open(&b.names, &namespace).unwrap();
    let mut r = GoalRequest::zeroed();
    (r.sequence, r.client_instance, r.goal_id) = (1, 0xc2, 1);
    r.timestamp_ns = rt::monotonic_ns();
    r.kind = GoalKind::Hold.into();
    second.send(&r).unwrap();
    let (first, took_first) = counted_tick(&mut b);
    r.sequence = 2;
    r.goal_id = 2;
    r.timestamp_ns = rt::monotonic_ns();
    second.send(&r).unwrap();
    let (next, took_next) = counted_tick(&mut b);
    eprintln!(
        "a new client's first request: {first} allocations, the desk's part of the tick \
         {took_first:?}; its second: {next}, {took_next:?}"
    );
    assert!(
        first > 0,
        "iceoryx2 connects to a new client when it first reads from it"
    );
    assert_eq!(next, 0, "and only then");
}
