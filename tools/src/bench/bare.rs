//! The bare iceoryx2 round trip, the anchor of `roundtrip`'s figures: two threads of this
//! process, one publishing a [`JointState`] and timing until the other's [`TorqueCommand`]
//! comes back, with nothing of the project between them (no session, no checks, no
//! control step). Waiting either on iceoryx2's events (`Listener::timed_wait`, each side
//! woken by the other's notification) or by busy-polling the subscriber (no system call;
//! cross-core only, since two spinning threads of one CPU wait for each other).

use super::*;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{Node, ServiceName, ZeroCopySend, ipc};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::fmt::Debug;

/// How each side waits for the other's sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BareWait {
    /// On the event service's listener (iceoryx2's `timed_wait`).
    Events,
    /// Polling the subscriber in a loop.
    BusyPoll,
}

/// One bare placement's round trips.
#[derive(Clone, Debug, Serialize)]
pub struct BareRun {
    /// How both sides waited.
    pub wait: BareWait,
    /// `plant_side_core`: the timing thread's CPU; `controller_core`: the answering one's.
    pub placement: Placement,
    /// t1 − t0 per iteration.
    pub round_trip: Stats,
}

/// What each bare run measures: events on every placement, busy-polling across cores.
pub(super) fn bare_runs(placements: &[Placement]) -> Vec<(BareWait, Placement)> {
    let mut runs: Vec<_> = placements.iter().map(|p| (BareWait::Events, *p)).collect();
    runs.extend(
        placements
            .iter()
            .filter(|p| p.plant_side_core != p.controller_core)
            .map(|p| (BareWait::BusyPoll, *p)),
    );
    runs
}

/// One side's ports: it publishes `Out` and subscribes to `In`, each with an event service.
struct Side<Out: Debug + ZeroCopySend + 'static, In: Debug + ZeroCopySend + 'static> {
    _node: Node<ipc::Service>,
    tx: Publisher<ipc::Service, Out, ()>,
    rx: Subscriber<ipc::Service, In, ()>,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
}

/// The error of a bare iceoryx2 call: what failed and iceoryx2's reason.
fn failed(what: &str, e: impl Debug) -> BenchError {
    BenchError::Setup(format!("bare iceoryx2 {what}: {e:?}"))
}

fn service(name: &str) -> Result<ServiceName, BenchError> {
    ServiceName::new(name).map_err(|e| failed(&format!("service {name}"), e))
}

/// The publish-subscribe service `name` of `T`, opened or created.
fn pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<PubSubFactory<ipc::Service, T, ()>, BenchError> {
    node.service_builder(&service(name)?)
        .publish_subscribe::<T>()
        .open_or_create()
        .map_err(|e| failed("publish-subscribe", e))
}

impl<Out, In> Side<Out, In>
where
    Out: Debug + ZeroCopySend + Copy + 'static,
    In: Debug + ZeroCopySend + Copy + 'static,
{
    /// Opens the two topics `<base>/<out>` (publisher, notifier) and `<base>/<inp>`
    /// (subscriber, listener), each created by whichever side comes first.
    fn open(base: &str, out: &str, inp: &str) -> Result<Self, BenchError> {
        let node = protocol::ipc::node("rac-bench-bare", &namespace()?)
            .map_err(|e| BenchError::Setup(e.to_string()))?;
        let tx = pubsub::<Out>(&node, &format!("{base}/{out}"))?
            .publisher_builder()
            .create()
            .map_err(|e| failed("publisher", e))?;
        let rx = pubsub::<In>(&node, &format!("{base}/{inp}"))?
            .subscriber_builder()
            .create()
            .map_err(|e| failed("subscriber", e))?;
        let event = |topic: &str| -> Result<_, BenchError> {
            node.service_builder(&service(&format!("{base}/{topic}/event"))?)
                .event()
                .open_or_create()
                .map_err(|e| failed("event", e))
        };
        let notifier = event(out)?
            .notifier_builder()
            .create()
            .map_err(|e| failed("notifier", e))?;
        let listener = event(inp)?
            .listener_builder()
            .create()
            .map_err(|e| failed("listener", e))?;
        Ok(Self {
            _node: node,
            tx,
            rx,
            notifier,
            listener,
        })
    }

    fn send(&self, x: Out) -> Result<(), BenchError> {
        self.tx.send_copy(x).map_err(|e| failed("send", e))?;
        self.notifier.notify().map_err(|e| failed("notify", e))?;
        Ok(())
    }

    /// The next sample, waiting as `wait` says until `give_up` or `abort`.
    fn receive(&self, wait: BareWait, abort: &AtomicBool) -> Result<Option<In>, BenchError> {
        let give_up = monotonic_ns() + 1_000_000_000;
        loop {
            if let Some(s) = self.rx.receive().map_err(|e| failed("receive", e))? {
                return Ok(Some(*s));
            }
            if abort.load(Ordering::Relaxed) || monotonic_ns() > give_up {
                return Ok(None);
            }
            match wait {
                BareWait::BusyPoll => core::hint::spin_loop(),
                BareWait::Events => {
                    self.listener
                        .timed_wait(|_| {}, Duration::from_millis(100))
                        .map_err(|e| failed("wait", e))?;
                }
            }
        }
    }
}

/// The answering side: every state back as a command, until `abort`.
fn answer(base: &str, wait: BareWait, rt: &RtOptions, ready: &AtomicBool, abort: &AtomicBool) {
    let Ok(side) = Side::<TorqueCommand, JointState>::open(base, "pong", "ping") else {
        abort.store(true, Ordering::Relaxed);
        return;
    };
    let (_guard, _) = rt::thread::apply(rt);
    ready.store(true, Ordering::Release);
    let mut command = TorqueCommand::zeroed();
    while !abort.load(Ordering::Relaxed) {
        match side.receive(wait, abort) {
            Ok(Some(state)) => {
                command.state_sequence = state.sequence;
                if side.send(command).is_err() {
                    break;
                }
            }
            Ok(None) => {}
            Err(_) => break,
        }
    }
}

/// One bare placement: `iterations` timed round trips after `warmup` ones.
pub(super) fn bare_run(
    config: &RoundtripConfig,
    wait: BareWait,
    placement: Placement,
    stop: &AtomicBool,
) -> Result<BareRun, BenchError> {
    let base = format!("{}/bare", unique_prefix());
    let (ready, abort) = (AtomicBool::new(false), AtomicBool::new(false));
    let answer_rt = config.rt.options(Some(placement.controller_core));
    let timing_rt = config.rt.options(Some(placement.plant_side_core));
    // Both sides on threads of their own: a thread's pinning is inherited and limits the
    // CPUs `core_affinity` offers it, so this (unpinned) thread pins neither.
    std::thread::scope(|scope| {
        scope.spawn(|| answer(&base, wait, &answer_rt, &ready, &abort));
        let timing = scope.spawn(|| {
            let side = Side::<JointState, TorqueCommand>::open(&base, "ping", "pong")?;
            let (_guard, _) = rt::thread::apply(&timing_rt);
            while !ready.load(Ordering::Acquire) {
                if abort.load(Ordering::Relaxed) || stop.load(Ordering::Relaxed) {
                    return Err(BenchError::Setup(
                        "the answering thread did not start".into(),
                    ));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            let mut h = histogram();
            let mut state = JointState::zeroed();
            for i in 0..config.warmup + config.iterations {
                state.sequence = i + 1;
                let t0 = monotonic_ns();
                side.send(state)?;
                let answered = loop {
                    match side.receive(wait, &abort)? {
                        Some(c) if c.state_sequence == state.sequence => break true,
                        Some(_) => {}
                        None => break false,
                    }
                };
                let t1 = monotonic_ns();
                if !answered || stop.load(Ordering::Relaxed) {
                    return Err(BenchError::Child(format!(
                        "bare iceoryx2 ({wait:?}): no answer to round trip {i}"
                    )));
                }
                if i >= config.warmup {
                    h.saturating_record(t1 - t0);
                }
            }
            Ok(Stats::of(&h))
        });
        let result = timing
            .join()
            .unwrap_or_else(|_| Err(BenchError::Setup("the timing thread panicked".into())));
        abort.store(true, Ordering::Relaxed);
        result.map(|round_trip| BareRun {
            wait,
            placement,
            round_trip,
        })
    })
}
