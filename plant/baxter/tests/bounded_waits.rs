//! The real `rac-baxter-bridge` and `rac-fake-baxter` against a ROS master that accepts
//! and never answers (a `TcpListener` of the test): each ends within the ROS client's call
//! bound (5 s, exit status 4) naming the master, the wait and what to check; a SIGTERM or
//! SIGINT during that wait ends it within half a second, as a clean stop. With a real
//! master (`rosmaster`) and no robot, the bridge says it waits for the robot's joint states,
//! and a signal ends that wait too. The ROS client's own bounds (a master that drips, a
//! publisher whose handshake drips) are tested in `plant/ros1/tests/bounded.rs`.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use test_support::ros::{Master, have_ros};
use test_support::{Proc, bin, prefix, repo, scratch};

/// A master on a free loopback port that accepts every connection and never sends a byte.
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

    fn uri(&self) -> String {
        format!("http://{}/", self.addr)
    }

    fn connections(&self) -> usize {
        self.held.lock().unwrap().len()
    }
}

/// `rac-baxter-bridge` or `rac-fake-baxter` on the paper scenario with ROS_MASTER_URI
/// `master`.
fn start(binary: &str, test: &str, master: &str) -> Proc {
    let scenario = repo("configs/scenarios/paper.toml").display().to_string();
    let config = repo("configs/bridges/baxter.toml").display().to_string();
    let prefix = prefix(test);
    let args: Vec<&str> = if binary == "rac-baxter-bridge" {
        vec![
            "--scenario",
            &scenario,
            "--config",
            &config,
            "--prefix",
            &prefix,
        ]
    } else {
        vec!["--scenario", &scenario]
    };
    let dir = scratch(test);
    let home = dir.join("ros_home").display().to_string();
    Proc::start(
        &bin(binary),
        &args,
        &dir,
        &[
            ("ROS_MASTER_URI", master),
            ("ROS_IP", "127.0.0.1"),
            ("ROS_HOME", &home),
        ],
    )
}

/// A master that never answers: both binaries end after the call's 5 s bound, exit status
/// 4, with the master, the wait and what to check in their last words.
#[test]
fn a_master_that_never_answers_ends_the_bridge_and_the_fake_within_the_bound() {
    for binary in ["rac-baxter-bridge", "rac-fake-baxter"] {
        let test = format!("silent_master_{binary}");
        let master = Silent::start();
        let started = Instant::now();
        let mut p = start(binary, &test, &master.uri());
        let status = p.wait(Duration::from_secs(20));
        let took = started.elapsed();
        let log = p.log();
        println!("{binary}: {status} after {took:?}:\n{log}");
        assert_eq!(status.code(), Some(4), "{log}");
        assert!(master.connections() >= 1, "never connected: {log}");
        assert!(
            took >= Duration::from_secs(5) && took < Duration::from_secs(8),
            "{took:?}"
        );
        let last = log.lines().last().unwrap_or_default();
        for words in [
            format!("the ROS master at {} does not answer", master.uri()),
            "no answer within 5 s".into(),
            "is roscore running, and ROS_MASTER_URI right?".into(),
        ] {
            assert!(
                last.contains(&words),
                "{words:?} not in the last line: {last}"
            );
        }
        assert!(log.contains("contacting the ROS master"), "{log}");
    }
}

/// SIGTERM or SIGINT while waiting for the master ends either binary within half a second,
/// exit status 0.
#[test]
fn a_stop_signal_during_the_wait_for_the_master_ends_it_promptly() {
    for binary in ["rac-baxter-bridge", "rac-fake-baxter"] {
        for (signal, name) in [(libc::SIGTERM, "term"), (libc::SIGINT, "int")] {
            let test = format!("silent_master_{binary}_{name}");
            let master = Silent::start();
            let mut p = start(binary, &test, &master.uri());
            let until = Instant::now() + Duration::from_secs(10);
            while master.connections() == 0 {
                assert!(Instant::now() < until, "no connection: {}", p.log());
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(Duration::from_secs(1));
            assert!(
                p.try_wait().is_none(),
                "ended before the signal: {}",
                p.log()
            );
            let sent = Instant::now();
            p.signal(signal);
            let status = p.wait(Duration::from_secs(10));
            let took = sent.elapsed();
            let log = p.log();
            println!("{binary} {name}: {status} {took:?} after the signal");
            assert_eq!(status.code(), Some(0), "{log}");
            assert!(took < Duration::from_millis(500), "{took:?}: {log}");
            assert!(
                log.contains("stopped by a signal while waiting for XML-RPC getPid"),
                "{log}"
            );
        }
    }
}

/// A real master and no robot: the bridge says it waits for the robot's joint states (up
/// to `robot_timeout_s`, 5 s), and SIGTERM ends that wait within half a second.
#[test]
fn a_stop_signal_during_the_wait_for_the_robot_ends_the_bridge_promptly() {
    if !have_ros() {
        return;
    }
    let test = "no_robot_term";
    let master = Master::start(&scratch(test));
    let mut p = start("rac-baxter-bridge", test, &master.uri);
    // Registering takes well under a second; the robot wait lasts 5 s.
    std::thread::sleep(Duration::from_millis(2500));
    assert!(
        p.try_wait().is_none(),
        "ended before the signal: {}",
        p.log()
    );
    let sent = Instant::now();
    p.signal(libc::SIGTERM);
    let status = p.wait(Duration::from_secs(10));
    let took = sent.elapsed();
    let log = p.log();
    println!("{status} {took:?} after the signal:\n{log}");
    assert_eq!(status.code(), Some(0), "{log}");
    assert!(took < Duration::from_millis(500), "{took:?}");
    assert!(
        log.contains("waiting for the robot's joint states"),
        "{log}"
    );
    assert!(
        log.contains(
            "stopped by a signal while waiting for the robot's joint states on /robot/joint_states"
        ),
        "{log}"
    );
}
