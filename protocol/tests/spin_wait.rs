//! The role ports' spin-then-block waits over real iceoryx2 services, plant and controller
//! ports in one process (each on its own thread: ports are not `Send`).
//!
//! A sample seen by the spin leaves its wake-up pending (so that the peer's next notify
//! costs no system call); what must not follow is a wait that returns at once on that stale
//! wake-up, or one that misses a sample published while it blocks. The durations asserted
//! are the waits' own timeouts, with wide margins, not speeds.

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

/// What the peer thread is asked to do.
enum Ask {
    Send,
    SendAfter(Duration),
    Quit,
}

/// Opens the plant's ports on this thread and the controller's on another, connects both,
/// and hands `body` the plant's ports and a line to the controller thread, which sends
/// one command per `Ask::Send`.
fn with_plant(test: &str, body: impl FnOnce(&PlantPorts, &mpsc::Sender<Ask>)) {
    let names = names(test);
    let ns = Namespace::open(None).unwrap();
    let plant = PlantPorts::open(&names, &ns).unwrap();
    let (ask, asks) = mpsc::channel();
    let (ready, is_ready) = mpsc::channel();
    let peer = std::thread::spawn(move || {
        let ctl = ControllerPorts::open(&names, &Namespace::open(None).unwrap()).unwrap();
        ctl.connect().unwrap();
        ready.send(()).unwrap();
        for a in asks {
            match a {
                Ask::Send => ctl.send_command(&TorqueCommand::zeroed()).unwrap(),
                Ask::SendAfter(d) => {
                    std::thread::sleep(d);
                    ctl.send_command(&TorqueCommand::zeroed()).unwrap();
                }
                Ask::Quit => break,
            }
            ctl.connect().unwrap();
        }
    });
    is_ready.recv().unwrap();
    plant.connect().unwrap();
    body(&plant, &ask);
    ask.send(Ask::Quit).unwrap();
    peer.join().unwrap();
}

fn commands(plant: &PlantPorts) -> usize {
    let mut n = 0;
    plant.receive_commands(|_, _| n += 1).unwrap();
    n
}

/// Waits for a command the spin should see, then measures a wait with nothing to come.
fn spun_then_idle(plant: &PlantPorts, ask: &mpsc::Sender<Ask>) -> Duration {
    ask.send(Ask::Send).unwrap();
    // The command may take a moment to land: wait (spinning, then blocking) until it has.
    let t = Instant::now();
    while commands(plant) == 0 {
        assert!(t.elapsed() < Duration::from_secs(5), "no command arrived");
        plant.wait_command_event(BLOCK, SPIN).unwrap();
    }
    let t = Instant::now();
    plant.wait_command_event(BLOCK, SPIN).unwrap();
    t.elapsed()
}

#[test]
fn after_a_spun_command_the_next_wait_blocks_until_its_timeout() {
    with_plant("spin_then_block", |plant, ask| {
        for round in 0..3 {
            let waited = spun_then_idle(plant, ask);
            assert!(
                waited >= BLOCK * 8 / 10,
                "round {round}: a wait with no command returned after {waited:?} (timeout \
                 {BLOCK:?}): it woke on the wake-up the spin left pending"
            );
            assert_eq!(commands(plant), 0, "round {round}: no command was sent");
        }
    });
}

#[test]
fn a_command_sent_while_the_plant_blocks_wakes_it() {
    with_plant("spin_then_wake", |plant, ask| {
        // Leave a wake-up pending first, as a spinning lockstep loop does.
        let _ = spun_then_idle(plant, ask);
        let long = Duration::from_secs(10);
        ask.send(Ask::SendAfter(Duration::from_millis(50))).unwrap();
        let t = Instant::now();
        while commands(plant) == 0 {
            assert!(
                t.elapsed() < long,
                "the command sent during the block was missed"
            );
            plant.wait_command_event(long, SPIN).unwrap();
        }
        assert!(
            t.elapsed() < long / 2,
            "the command took {:?}: the wait slept through its wake-up",
            t.elapsed()
        );
    });
}

#[test]
fn after_a_spun_state_the_controllers_next_wait_blocks_and_reports_its_wake_ups() {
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
            "round {round}: a wait that ends without a state takes the wake-ups: {idle:?}"
        );
        assert!(
            waited >= BLOCK * 8 / 10,
            "round {round}: a wait with no state returned after {waited:?} (timeout {BLOCK:?})"
        );
        assert!(ctl.newest_state().unwrap().is_none(), "round {round}");
    }
}
