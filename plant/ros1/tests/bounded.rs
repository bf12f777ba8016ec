//! The ROS 1 client's waits against peers that do not behave, over real sockets: a master
//! that accepts and never answers (the node's start fails within `CALL_TIMEOUT`, 5 s,
//! saying so), one that answers a byte at a time (cut at the same bound: socket timeouts
//! alone restart with every byte), a stop flag during the wait (ends it within a slice),
//! and a publisher whose TCPROS handshake drips (its connection is dropped within the
//! bound). The binaries that use the client (`rac-baxter-bridge`, `rac-fake-baxter`) are
//! tested against the same master in `plant/baxter/tests/bounded_waits.rs`.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use ros1::msg::JointState;
use ros1::node::CALL_TIMEOUT;
use ros1::xmlrpc::{self, Value};
use ros1::{NodeOptions, RosError, RosNode};
use std::io::Write;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A listener that accepts and never sends a byte (`drip`: sends `bytes`, one every
/// `every`, then nothing).
fn server(bytes: &'static [u8], every: Duration) -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let held = Arc::new(Mutex::new(Vec::new()));
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let held = Arc::clone(&held);
            std::thread::spawn(move || {
                let mut s = stream;
                for b in bytes {
                    std::thread::sleep(every);
                    if s.write_all(&[*b]).is_err() {
                        return;
                    }
                }
                held.lock().unwrap().push(s);
            });
        }
    });
    addr
}

fn options(master: SocketAddr) -> NodeOptions {
    NodeOptions {
        name: "/test_bounded".into(),
        master_uri: format!("http://{master}/"),
        host: "127.0.0.1".into(),
        bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
    }
}

fn start_fails(master: SocketAddr, stop: Arc<AtomicBool>) -> (RosError, Duration) {
    let begun = Instant::now();
    let result = std::thread::spawn(move || RosNode::start(options(master), stop).map(drop));
    let until = Instant::now() + Duration::from_secs(15);
    while !result.is_finished() {
        assert!(
            Instant::now() < until,
            "the node's start still waits after 15 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let e = result.join().unwrap().expect_err("no master, no node");
    (e, begun.elapsed())
}

/// Accepted, never answered: the node's start fails after the call's bound, naming the
/// master, the wait and what to check.
#[test]
fn a_master_that_never_answers_fails_the_start_within_the_bound() {
    let master = server(b"", Duration::ZERO);
    let (e, took) = start_fails(master, Arc::default());
    let text = e.to_string();
    println!("{took:?}: {text}");
    assert!(matches!(e, RosError::NoMaster { .. }), "{e:?}");
    assert!(took >= CALL_TIMEOUT && took < CALL_TIMEOUT + Duration::from_secs(2));
    for words in [
        format!("the ROS master at http://{master}/ does not answer"),
        "XML-RPC getPid".into(),
        "no answer within 5 s".into(),
        "is roscore running".into(),
    ] {
        assert!(text.contains(&words), "{words:?} not in {text}");
    }
}

/// A master that sends a byte every 400 ms (an HTTP status line that never ends): under
/// every socket timeout, cut at the call's bound all the same.
#[test]
fn a_master_that_answers_a_byte_at_a_time_is_cut_at_the_bound() {
    let master = server(
        b"HTTP/1.1 200 OK and so on, forever",
        Duration::from_millis(400),
    );
    let (e, took) = start_fails(master, Arc::default());
    println!("{took:?}: {e}");
    assert!(e.to_string().contains("no answer within 5 s"), "{e}");
    assert!(took >= CALL_TIMEOUT && took < CALL_TIMEOUT + Duration::from_secs(2));
}

/// The stop flag (SIGINT/SIGTERM in the binaries) ends the wait for the master within a
/// slice.
#[test]
fn a_stop_ends_the_wait_for_the_master() {
    let master = server(b"", Duration::ZERO);
    let stop = Arc::new(AtomicBool::new(false));
    let setter = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            stop.store(true, Ordering::Relaxed);
        })
    };
    let (e, took) = start_fails(master, stop);
    setter.join().unwrap();
    println!("{took:?}: {e}");
    assert!(matches!(e, RosError::Stopped { .. }), "{e:?}");
    assert!(took < Duration::from_millis(800), "{took:?}");
}

/// An XML-RPC server answering the master's and a publisher's slave API for one topic:
/// the publisher's TCPROS endpoint is `tcpros`.
fn master_and_publisher(tcpros: SocketAddr) -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let me = format!("http://{addr}/");
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let me = me.clone();
            std::thread::spawn(move || answer(stream, &me, tcpros));
        }
    });
    addr
}

fn answer(mut stream: TcpStream, me: &str, tcpros: SocketAddr) {
    let Ok((_, body)) = xmlrpc::read_http(&mut stream) else {
        return;
    };
    let Ok((method, _)) = xmlrpc::parse_call(&body) else {
        return;
    };
    let ok = |v: Value| Value::Array(vec![Value::Int(1), Value::str(""), v]);
    let value = match method.as_str() {
        "getPid" => ok(Value::Int(1)),
        "registerSubscriber" => ok(Value::Array(vec![Value::str(me)])),
        "requestTopic" => ok(Value::Array(vec![
            Value::str("TCPROS"),
            Value::str(tcpros.ip().to_string()),
            Value::Int(i32::from(tcpros.port())),
        ])),
        _ => ok(Value::Int(1)),
    };
    let _ = xmlrpc::write_http_response(&mut stream, &xmlrpc::encode_response(&value));
}

/// A publisher whose TCPROS handshake comes a byte every 400 ms (a header announced as
/// 1000 bytes): the subscriber's connection gives up within the handshake's bound and the
/// publisher is forgotten (it would be connected again on the next `publisherUpdate`).
#[test]
fn a_publisher_whose_handshake_drips_is_dropped_within_the_bound() {
    let tcpros = server(
        &[
            0xe8, 0x03, 0, 0, b'a', b'b', b'c', b'd', b'e', b'f', b'g', b'h', b'i', b'j', b'k',
            b'l', b'm', b'n', b'o', b'p',
        ],
        Duration::from_millis(400),
    );
    let master = master_and_publisher(tcpros);
    let node = RosNode::new(options(master)).unwrap();
    let begun = Instant::now();
    let sub = node
        .subscribe::<JointState>("/robot/joint_states", |_| {})
        .unwrap();
    assert_eq!(sub.publishers(), 1, "connecting to the publisher");
    let until = Instant::now() + Duration::from_secs(15);
    while sub.publishers() > 0 {
        assert!(
            Instant::now() < until,
            "the dripping publisher still held after 15 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let took = begun.elapsed();
    println!("dropped after {took:?}");
    assert!(
        took >= CALL_TIMEOUT && took < CALL_TIMEOUT + Duration::from_secs(2),
        "{took:?}"
    );
    assert_eq!(sub.messages(), 0);
}
