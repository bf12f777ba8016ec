//! The real `rac-franka-bridge` against robots that do not behave: a server that accepts
//! the FCI connection and never answers (the bridge ends within `response_timeout_s`,
//! 5 s, naming the address and what to check), the same server and a stop signal (the
//! bridge ends within half a second of it), and an address where nothing listens (said so,
//! with what to check). No simulator needed: the server is a `TcpListener` of the test.
//! A robot that stops answering commands in the middle of a run is in `franky_sim.rs`.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use test_support::{Proc, bin, prefix, repo, scratch};

/// A server on a free loopback port that accepts every connection and never sends a byte
/// (it holds the connections open until the test ends).
struct Silent {
    addr: SocketAddr,
    held: Arc<Mutex<Vec<TcpStream>>>,
}

impl Silent {
    fn start() -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let held = Arc::new(Mutex::new(Vec::new()));
        let keep = Arc::clone(&held);
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                keep.lock().unwrap().push(stream);
            }
        });
        Self { addr, held }
    }

    fn connections(&self) -> usize {
        self.held.lock().unwrap().len()
    }
}

/// The shipped settings with the robot at `robot`.
fn settings(test: &str, robot: &str) -> PathBuf {
    let file = scratch(test).join("franka.toml");
    let text = std::fs::read_to_string(repo("configs/bridges/franka.toml"))
        .unwrap()
        .replace("robot = \"172.16.0.2\"", &format!("robot = \"{robot}\""));
    assert!(text.contains(robot));
    std::fs::write(&file, text).unwrap();
    file
}

fn bridge(test: &str, robot: &str) -> Proc {
    bridge_with(test, robot, &[])
}

fn bridge_with(test: &str, robot: &str, extra: &[&str]) -> Proc {
    let (scenario, settings) = (
        repo("configs/scenarios/fr3_hold.toml"),
        settings(test, robot),
    );
    let prefix = prefix(test);
    Proc::start(
        &bin("rac-franka-bridge"),
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "--config",
            settings.to_str().unwrap(),
            "--prefix",
            &prefix,
            "--realtime-ignore",
        ]
        .into_iter()
        .chain(extra.iter().copied())
        .collect::<Vec<_>>(),
        &scratch(test),
        &[],
    )
}

/// Connected, never answered: the bridge gives up after `response_timeout_s` (5 s), exit
/// status 4, with the address, the wait and what to check in its last words, and it said
/// what it was waiting for meanwhile.
#[test]
fn a_server_that_accepts_and_never_answers_ends_the_bridge_within_its_bound() {
    let test = "franka_silent";
    let server = Silent::start();
    let robot = server.addr.to_string();
    let started = Instant::now();
    let mut b = bridge(test, &robot);
    let status = b.wait(Duration::from_secs(20));
    let took = started.elapsed();
    let log = b.log();
    println!("{test}: exit {status} after {took:?}:\n{log}");
    assert_eq!(status.code(), Some(4), "{log}");
    assert!(server.connections() >= 1, "the bridge never connected");
    // The bound is 5 s from the start of the connection, plus the watcher's 10 ms look and
    // the process's start and end.
    assert!(
        took >= Duration::from_secs(5) && took < Duration::from_secs(8),
        "{took:?}"
    );
    assert!(
        log.contains("connecting to the robot") && log.contains(&robot),
        "{log}"
    );
    assert!(
        log.contains("still waiting for the robot's answer: the FCI handshake"),
        "{log}"
    );
    let last = log.lines().last().unwrap_or_default();
    for words in [
        robot.as_str(),
        "did not answer the FCI handshake",
        "within 5 s",
        "check that a Franka robot with FCI activated in Desk",
    ] {
        assert!(
            last.contains(words),
            "{words:?} not in the last line: {last}"
        );
    }
}

/// SIGTERM or SIGINT during that wait ends the bridge within half a second of the signal
/// (its grace for a call to return by itself) and a poll, as a clean stop.
#[test]
fn a_stop_signal_during_the_wait_ends_the_bridge_promptly() {
    for (signal, name) in [(libc::SIGTERM, "term"), (libc::SIGINT, "int")] {
        let test = format!("franka_silent_{name}");
        let server = Silent::start();
        let mut b = bridge(&test, &server.addr.to_string());
        // Into the wait: connected, no answer (the bound is 5 s).
        let until = Instant::now() + Duration::from_secs(10);
        while server.connections() == 0 {
            assert!(Instant::now() < until, "no connection: {}", b.log());
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(Duration::from_secs(1));
        assert!(
            b.try_wait().is_none(),
            "ended before the signal: {}",
            b.log()
        );
        let sent = Instant::now();
        b.signal(signal);
        let status = b.wait(Duration::from_secs(10));
        let took = sent.elapsed();
        let log = b.log();
        println!("{test}: exit {status} {took:?} after the signal");
        assert_eq!(status.code(), Some(0), "{log}");
        assert!(took < Duration::from_millis(1500), "{took:?}: {log}");
        assert!(
            log.contains("stopped by a signal while waiting for the FCI handshake"),
            "{log}"
        );
    }
}

/// Nothing listening at the address: said so, with what to check (not libfranka's "Please
/// install FCI feature"), exit status 4, at once.
#[test]
fn nothing_listening_at_the_address_is_said_so() {
    let test = "franka_nothing";
    let addr = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    // The listener is gone: the port refuses connections.
    let robot = addr.to_string();
    let started = Instant::now();
    let mut b = bridge(test, &robot);
    let status = b.wait(Duration::from_secs(10));
    let log = b.log();
    println!(
        "{test}: exit {status} after {:?}:\n{log}",
        started.elapsed()
    );
    assert_eq!(status.code(), Some(4), "{log}");
    assert!(started.elapsed() < Duration::from_secs(3));
    let last = log.lines().last().unwrap_or_default();
    assert!(
        last.contains(&format!("nothing listens at {robot}")),
        "{last}"
    );
    assert!(last.contains("check the address"), "{last}");
    assert!(!log.contains("install FCI feature"), "{log}");
}

/// `--wait-for-robot 2`: nothing listening is tried again every 0.5 s (said once), and
/// after 2 s the bridge ends as without it.
#[test]
fn wait_for_robot_tries_again_within_its_bound() {
    let test = "franka_wait_for_robot";
    let robot = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .to_string();
    let started = Instant::now();
    let mut b = bridge_with(test, &robot, &["--wait-for-robot", "2"]);
    let status = b.wait(Duration::from_secs(10));
    let took = started.elapsed();
    let log = b.log();
    println!("{test}: exit {status} after {took:?}");
    assert_eq!(status.code(), Some(4), "{log}");
    assert!(
        took >= Duration::from_secs(2) && took < Duration::from_secs(4),
        "{took:?}"
    );
    assert_eq!(log.matches("trying again every 0.5 s").count(), 1, "{log}");
    let last = log.lines().last().unwrap_or_default();
    assert!(
        last.contains(&format!("nothing listens at {robot}")),
        "{last}"
    );
}
