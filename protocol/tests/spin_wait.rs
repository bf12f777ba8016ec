//! The role ports' waits over real iceoryx2 services, plant and controller ports in one
//! process (each on its own thread: ports are not `Send`).
//!
//! A sample seen by the spin leaves its wake-up pending (so that the peer's next notify
//! costs no system call); what must not follow is a wait that returns at once on that stale
//! wake-up, or one that misses a sample published while it blocks, with or without a spin.
//! The durations asserted are the waits' own timeouts, with wide margins, not speeds.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use core::time::Duration;
use std::sync::mpsc;
use std::time::Instant;

use protocol::controller_to_plant::TorqueCommand;
use protocol::ipc::{ControllerPorts, Namespace, PlantPorts};
use protocol::plant_to_controller::JointState;
use protocol::service::ServiceNames;

const SPIN: Duration = Duration::from_millis(2);
const BLOCK: Duration = Duration::from_millis(300);

fn names(test: &str) -> ServiceNames {
    ServiceNames::new(&format!("rac/test/{}/{test}", std::process::id())).unwrap()
}

/// What the peer thread is asked to do; it answers every ask once it is done.
enum Ask {
    Send,
    SendAfter(Duration),
    /// Commands back to back for this long.
    Burst(Duration),
    Quit,
}

/// The plant's line to the controller thread.
struct Peer {
    ask: mpsc::Sender<Ask>,
    done: mpsc::Receiver<()>,
}

impl Peer {
    /// Asks and waits until the peer has done it (its notify returned).
    fn run(&self, a: Ask) {
        self.ask.send(a).unwrap();
        self.done.recv().unwrap();
    }
}

/// Opens the plant's ports on this thread and the controller's on another, connects both,
/// and hands `body` the plant's ports and a line to the controller thread.
fn with_plant(test: &str, body: impl FnOnce(&PlantPorts, &Peer)) {
    let names = names(test);
    let ns = Namespace::open(None).unwrap();
    let plant = PlantPorts::open(&names, &ns).unwrap();
    let (ask, asks) = mpsc::channel();
    let (done_tx, done) = mpsc::channel();
    let peer = std::thread::spawn(move || {
        let ctl = ControllerPorts::open(&names, &Namespace::open(None).unwrap()).unwrap();
        ctl.connect().unwrap();
        done_tx.send(()).unwrap();
        let send = || ctl.send_command(&TorqueCommand::zeroed()).unwrap();
        for a in asks {
            match a {
                Ask::Send => send(),
                Ask::SendAfter(d) => {
                    std::thread::sleep(d);
                    send();
                }
                Ask::Burst(d) => {
                    let t = Instant::now();
                    while t.elapsed() < d {
                        send();
                    }
                }
                Ask::Quit => break,
            }
            ctl.connect().unwrap();
            done_tx.send(()).unwrap();
        }
    });
    let peer_line = Peer { ask, done };
    peer_line.done.recv().unwrap();
    plant.connect().unwrap();
    body(&plant, &peer_line);
    peer_line.ask.send(Ask::Quit).unwrap();
    peer.join().unwrap();
}

fn commands(plant: &PlantPorts) -> usize {
    let mut n = 0;
    plant.receive_commands(|_, _| n += 1).unwrap();
    n
}

/// Waits (spinning up to `spin`, then blocking) until a command has come; false if none
/// came within `within`.
fn await_command(plant: &PlantPorts, spin: Duration, within: Duration) -> bool {
    let t = Instant::now();
    while commands(plant) == 0 {
        if t.elapsed() >= within {
            return false;
        }
        plant.wait_command_event(within, spin).unwrap();
    }
    true
}

/// Asks for a command `after` from now and asserts that a wait (spinning up to `spin`)
/// returns with it well within `within`.
fn sent_later_wakes(
    plant: &PlantPorts,
    peer: &Peer,
    spin: Duration,
    after: Duration,
    within: Duration,
    what: &str,
) {
    peer.ask.send(Ask::SendAfter(after)).unwrap();
    let t = Instant::now();
    assert!(
        await_command(plant, spin, within),
        "{what}, spin {spin:?}: the command was missed"
    );
    assert!(
        t.elapsed() < within / 2,
        "{what}, spin {spin:?}: the command took {:?}: the wait slept through its wake-up",
        t.elapsed()
    );
    peer.done.recv().unwrap();
}

/// Has a command sent and received (its wake-up left pending when `spin` saw it), then
/// measures a wait with nothing to come.
fn received_then_idle(plant: &PlantPorts, peer: &Peer, spin: Duration) -> Duration {
    peer.run(Ask::Send);
    assert!(
        await_command(plant, spin, Duration::from_secs(5)),
        "no command arrived"
    );
    let t = Instant::now();
    plant.wait_command_event(BLOCK, spin).unwrap();
    t.elapsed()
}

#[test]
fn after_a_command_the_next_wait_blocks_until_its_timeout() {
    with_plant("received_then_block", |plant, peer| {
        for spin in [SPIN, Duration::ZERO] {
            for round in 0..3 {
                let waited = received_then_idle(plant, peer, spin);
                assert!(
                    waited >= BLOCK * 8 / 10,
                    "spin {spin:?}, round {round}: a wait with no command returned after \
                     {waited:?} (timeout {BLOCK:?}): it woke on a wake-up already taken care of"
                );
                assert_eq!(commands(plant), 0, "round {round}: no command was sent");
            }
        }
    });
}

#[test]
fn a_command_sent_while_the_plant_blocks_wakes_it() {
    with_plant("block_then_wake", |plant, peer| {
        let long = Duration::from_secs(10);
        for spin in [SPIN, Duration::ZERO] {
            // A command seen by the spin, its wake-up left pending, as in spinning lockstep.
            peer.run(Ask::Send);
            assert!(await_command(plant, SPIN, long), "no command arrived");
            sent_later_wakes(
                plant,
                peer,
                spin,
                Duration::from_millis(50),
                long,
                "a block",
            );
        }
    });
}

/// A take that races with a notify can leave the listener notified with an empty socket;
/// the waits take and look before they block, so the next command still wakes the plant.
/// The race is timing-dependent: this provokes it (takes during bursts of notifies) as
/// often as it can, it cannot force it.
#[test]
fn a_command_after_a_burst_of_them_wakes_the_plant() {
    with_plant("burst_then_wake", |plant, peer| {
        let within = Duration::from_secs(2);
        for round in 0..40 {
            let spin = if round % 2 == 0 {
                Duration::ZERO
            } else {
                Duration::from_micros(20)
            };
            peer.ask.send(Ask::Burst(Duration::from_millis(5))).unwrap();
            // Take wake-ups and samples while the notifies come.
            let t = Instant::now();
            while t.elapsed() < Duration::from_millis(5) {
                plant.drain_command_events().unwrap();
                let _ = commands(plant);
            }
            peer.done.recv().unwrap();
            let _ = commands(plant);
            let what = format!("round {round}, after a burst");
            sent_later_wakes(plant, peer, spin, Duration::from_millis(2), within, &what);
        }
    });
}

#[test]
fn after_a_spun_state_the_controllers_next_wait_blocks_until_its_timeout() {
    let names = names("ctl_spin_then_block");
    let ns = Namespace::open(None).unwrap();
    let ctl = ControllerPorts::open(&names, &ns).unwrap();
    let plant = PlantPorts::open(&names, &ns).unwrap();
    ctl.connect().unwrap();
    plant.connect().unwrap();
    for round in 0..3 {
        plant.send_state(&JointState::zeroed()).unwrap();
        let first = ctl.spin_then_wait_state_events(BLOCK, SPIN).unwrap();
        assert!(
            first.is_none(),
            "round {round}: a state already published is seen by the spin, its wake-up left"
        );
        assert!(ctl.newest_state().unwrap().is_some(), "round {round}");
        let t = Instant::now();
        let idle = ctl.spin_then_wait_state_events(BLOCK, SPIN).unwrap();
        let waited = t.elapsed();
        assert!(
            idle.is_some_and(|e| !e.peer_gone),
            "round {round}: a wait that ends without a state reports the plant present: {idle:?}"
        );
        assert!(
            waited >= BLOCK * 8 / 10,
            "round {round}: a wait with no state returned after {waited:?} (timeout {BLOCK:?})"
        );
        assert!(ctl.newest_state().unwrap().is_none(), "round {round}");
        // Without a spin: a published state returns at once, then a wait blocks.
        plant.send_state(&JointState::zeroed()).unwrap();
        let t = Instant::now();
        ctl.wait_state_events(BLOCK).unwrap();
        assert!(
            t.elapsed() < BLOCK / 2,
            "round {round}: a waiting state was slept through"
        );
        assert!(ctl.newest_state().unwrap().is_some(), "round {round}");
        let t = Instant::now();
        ctl.wait_state_events(BLOCK).unwrap();
        assert!(
            t.elapsed() >= BLOCK * 8 / 10,
            "round {round}: with no spin, a wait with no state returned after {:?}",
            t.elapsed()
        );
    }
}
