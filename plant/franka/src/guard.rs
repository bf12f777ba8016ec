//! Bounded waits on the robot. franka-rs waits for the robot's TCP answers without a
//! deadline (`TcpSession::blocking_receive_response` reads until the answer comes, as
//! libfranka does), so a server that accepts the connection and never answers would hold the
//! bridge forever, deaf to SIGINT and SIGTERM. Every franka-rs call that waits for such an
//! answer (the connection and its handshake, the start-up commands, error recovery, the
//! move to the start pose, starting and finishing torque control) runs under the
//! [`Guard`]:
//!
//! - its watcher thread (started before the connection, so at the process's normal
//!   priority) logs what the call waits for once a second after its expected time, and when
//!   the call's bound passes, or a stop signal has been pending for [`SIGNAL_GRACE`], it
//!   **shuts down the process's TCP connections to the robot's FCI port** (the bridge has no
//!   other TCP connection to that port): franka-rs' pending read then fails ("server closed
//!   connection"), the call returns, and [`Guard::call`] reports which call got no answer
//!   within which bound, or that a signal ended it;
//! - if the call has still not returned [`EXIT_GRACE`] after that (nothing to shut down yet,
//!   e.g. the host name still resolving), the watcher logs why and ends the process itself:
//!   exit status 4 (peer lost) for a bound, 0 for a signal.
//!
//! The 1 kHz cycle's UDP reads are bounded by franka-rs itself (its fixed 1 s timeout) and
//! are not guarded; a guarded call costs a clock read and a few atomic stores.

use core::time::Duration;
use rt::{ExitStatus, monotonic_ns};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};

/// How long a stop signal may wait for a guarded call to return by itself (the move to
/// the start pose finishes its motion on a signal) before the watcher ends the wait.
pub const SIGNAL_GRACE: Duration = Duration::from_millis(500);
/// How long after shutting the connection down the watcher waits for the call to return
/// before it ends the process.
pub const EXIT_GRACE: Duration = Duration::from_secs(1);
/// How often the watcher looks.
const POLL: Duration = Duration::from_millis(10);

/// A franka-rs call that waits for the robot's answer over TCP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Call {
    /// `Robot::new`: TCP connect, the `Connect` handshake, the first state, the robot's
    /// model (`GetRobotModel`).
    Connect = 1,
    /// `SetCollisionBehavior`.
    Collision,
    /// `AutomaticErrorRecovery`.
    Recovery,
    /// `--move-to-start`: a joint-position motion and its `Move` answers.
    MoveToStart,
    /// Starting torque control (`Move`, up to the robot's first state in it).
    StartTorque,
    /// A state in torque control (UDP, bounded by franka-rs at 1 s) and, after a motion
    /// error, the robot's `Move` answer (TCP).
    TorqueState,
    /// Finishing torque control (the last torque, up to the robot's final `Move` answer).
    FinishTorque,
}

impl Call {
    const ALL: [Self; 7] = [
        Self::Connect,
        Self::Collision,
        Self::Recovery,
        Self::MoveToStart,
        Self::StartTorque,
        Self::TorqueState,
        Self::FinishTorque,
    ];

    /// What is waited for, for messages.
    #[must_use]
    pub fn what(self) -> &'static str {
        match self {
            Self::Connect => "the FCI handshake (Connect, first state, robot model)",
            Self::Collision => "setting the collision thresholds",
            Self::Recovery => "automatic error recovery",
            Self::MoveToStart => "the move to the start pose",
            Self::StartTorque => "starting torque control",
            Self::TorqueState => "a state in torque control",
            Self::FinishTorque => "finishing torque control",
        }
    }

    fn from_u8(v: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|c| *c as u8 == v)
    }
}

/// Why a guarded call ended without the robot's answer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cut {
    /// Its bound passed [s].
    Timeout {
        /// The bound [s].
        bound_s: f64,
    },
    /// A stop signal came during it.
    Signal,
}

struct Shared {
    /// The robot's address as given (host or host:port), for messages.
    robot: String,
    /// Its FCI TCP port.
    port: u16,
    stop: Arc<AtomicBool>,
    /// Generation of the call in progress; 0: none.
    active: AtomicU64,
    /// The last generation handed out.
    generation: AtomicU64,
    call: AtomicU8,
    started_ns: AtomicU64,
    /// Until when the call is expected to take [ns]; after it the watcher logs.
    expected_ns: AtomicU64,
    deadline_ns: AtomicU64,
    /// The call's bound and expected time [ns], for [`Guard::alive`].
    bound_ns: AtomicU64,
    quiet_ns: AtomicU64,
    /// Generation of the call the watcher cut, and how ([`CUT_TIMEOUT`] or [`CUT_SIGNAL`]).
    cut: AtomicU64,
    cut_kind: AtomicU8,
}

const CUT_TIMEOUT: u8 = 1;
const CUT_SIGNAL: u8 = 2;

/// The bounded-wait guard of one robot connection (module docs).
pub struct Guard {
    shared: Arc<Shared>,
}

impl Guard {
    /// Starts the watcher for the robot at `robot` (`host` or `host:port`; FCI's port 1337
    /// without one); `stop` is the process's stop flag (SIGINT, SIGTERM).
    ///
    /// # Errors
    /// The operating system's error if the thread cannot be started.
    pub fn start(robot: &str, stop: Arc<AtomicBool>) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            robot: robot.to_owned(),
            port: fci_port(robot),
            stop,
            active: AtomicU64::new(0),
            generation: AtomicU64::new(0),
            call: AtomicU8::new(0),
            started_ns: AtomicU64::new(0),
            expected_ns: AtomicU64::new(0),
            deadline_ns: AtomicU64::new(0),
            bound_ns: AtomicU64::new(0),
            quiet_ns: AtomicU64::new(0),
            cut: AtomicU64::new(0),
            cut_kind: AtomicU8::new(0),
        });
        let watched = Arc::clone(&shared);
        std::thread::Builder::new()
            .name("franka-guard".into())
            .spawn(move || watch(&watched))?;
        Ok(Self { shared })
    }

    /// The robot's FCI TCP port.
    #[must_use]
    pub fn port(&self) -> u16 {
        self.shared.port
    }

    /// Runs `f`, a franka-rs call that waits for the robot, expected to take up to
    /// `expected` and cut at `bound` (or by a stop signal): `Ok` with `f`'s result, or
    /// `Err` with why it was cut (its own error is then the cut's consequence).
    ///
    /// # Errors
    /// [`Cut`] if the watcher cut the call.
    pub fn call<T>(
        &self,
        call: Call,
        expected: Duration,
        bound: Duration,
        f: impl FnOnce() -> T,
    ) -> Result<T, Cut> {
        let s = &self.shared;
        let generation = s.generation.fetch_add(1, Ordering::SeqCst) + 1;
        let now = monotonic_ns();
        s.call.store(call as u8, Ordering::SeqCst);
        s.started_ns.store(now, Ordering::SeqCst);
        s.expected_ns
            .store(now.saturating_add(nanos(expected)), Ordering::SeqCst);
        s.deadline_ns
            .store(now.saturating_add(nanos(bound)), Ordering::SeqCst);
        s.bound_ns.store(nanos(bound), Ordering::SeqCst);
        s.quiet_ns.store(nanos(expected), Ordering::SeqCst);
        s.active.store(generation, Ordering::SeqCst);
        let result = f();
        s.active.store(0, Ordering::SeqCst);
        if s.cut.load(Ordering::SeqCst) != generation {
            return Ok(result);
        }
        Err(match s.cut_kind.load(Ordering::SeqCst) {
            CUT_SIGNAL => Cut::Signal,
            _ => Cut::Timeout {
                bound_s: bound.as_secs_f64(),
            },
        })
    }
}

impl Guard {
    /// The call in progress made progress (a long call that answers as it goes, e.g. a
    /// motion's states): its bound and expected time count again from now. Lock-free.
    pub fn alive(&self) {
        let s = &self.shared;
        let now = monotonic_ns();
        s.expected_ns.store(
            now.saturating_add(s.quiet_ns.load(Ordering::Relaxed)),
            Ordering::SeqCst,
        );
        s.deadline_ns.store(
            now.saturating_add(s.bound_ns.load(Ordering::Relaxed)),
            Ordering::SeqCst,
        );
    }
}

fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// FCI's TCP port of `robot`: an explicit `host:port` (or `[v6]:port`) one, else 1337
/// (franka-rs' resolution: the port in the string first).
#[must_use]
pub fn fci_port(robot: &str) -> u16 {
    if let Ok(addr) = robot.parse::<std::net::SocketAddr>() {
        return addr.port();
    }
    match robot.rsplit_once(':') {
        Some((host, port)) if !host.contains(':') => {
            port.parse().unwrap_or(franka::wire::ROBOT_COMMAND_PORT)
        }
        _ => franka::wire::ROBOT_COMMAND_PORT,
    }
}

/// The watcher's loop (module docs).
fn watch(s: &Shared) {
    let mut logged_ns = 0;
    let mut stop_seen_ns = None;
    loop {
        std::thread::sleep(POLL);
        let generation = s.active.load(Ordering::SeqCst);
        let now = monotonic_ns();
        if generation == 0 {
            stop_seen_ns = None;
            continue;
        }
        let (Some(call), started, expected, deadline) = (
            Call::from_u8(s.call.load(Ordering::SeqCst)),
            s.started_ns.load(Ordering::SeqCst),
            s.expected_ns.load(Ordering::SeqCst),
            s.deadline_ns.load(Ordering::SeqCst),
        ) else {
            continue;
        };
        if s.active.load(Ordering::SeqCst) != generation {
            continue; // the call changed while we read it
        }
        let waited_s = now.saturating_sub(started) as f64 * 1e-9;
        let bound_s = s.bound_ns.load(Ordering::SeqCst) as f64 * 1e-9;
        if now > expected && now.saturating_sub(logged_ns) >= 1_000_000_000 {
            logged_ns = now;
            tracing::warn!(
                robot = %s.robot,
                port = s.port,
                waited_s,
                bound_s,
                "still waiting for the robot's answer: {}",
                call.what()
            );
        }
        let stopping = s.stop.load(Ordering::Relaxed);
        let signal_cut = match (stopping, stop_seen_ns) {
            (true, None) => {
                stop_seen_ns = Some(now);
                false
            }
            (true, Some(seen)) => now.saturating_sub(seen) >= nanos(SIGNAL_GRACE),
            (false, _) => false,
        };
        if now <= deadline && !signal_cut {
            continue;
        }
        let kind = if signal_cut { CUT_SIGNAL } else { CUT_TIMEOUT };
        s.cut_kind.store(kind, Ordering::SeqCst);
        s.cut.store(generation, Ordering::SeqCst);
        let closed = shut_down_connections(s.port);
        tracing::warn!(
            robot = %s.robot,
            port = s.port,
            waited_s,
            bound_s,
            connections_closed = closed,
            "{}: {} ended by closing the FCI connection",
            if signal_cut {
                "stop signal"
            } else {
                "no answer within the bound"
            },
            call.what()
        );
        let cut_at = monotonic_ns();
        while s.active.load(Ordering::SeqCst) == generation {
            if monotonic_ns().saturating_sub(cut_at) > nanos(EXIT_GRACE) {
                let status = if signal_cut {
                    ExitStatus::Clean
                } else {
                    ExitStatus::PeerLost
                };
                tracing::error!(
                    robot = %s.robot,
                    waited_s = monotonic_ns().saturating_sub(started) as f64 * 1e-9,
                    "{} did not return after its connection was closed; ending the process (exit status {})",
                    call.what(),
                    status.code()
                );
                std::process::exit(i32::from(status.code()));
            }
            std::thread::sleep(POLL);
        }
        stop_seen_ns = None;
    }
}

/// Shuts down (both directions) every TCP socket of this process whose peer port is
/// `port`; returns how many.
fn shut_down_connections(port: u16) -> usize {
    let Ok(fds) = std::fs::read_dir("/proc/self/fd") else {
        return 0;
    };
    let mut closed = 0;
    for fd in fds.flatten() {
        let Some(fd) = fd.file_name().to_str().and_then(|n| n.parse::<i32>().ok()) else {
            continue;
        };
        if is_stream(fd) && peer_port(fd) == Some(port) {
            // SAFETY: shutdown(2) on a descriptor of this process; it closes nothing, it
            // only ends the connection (a pending read returns 0).
            if unsafe { libc::shutdown(fd, libc::SHUT_RDWR) } == 0 {
                closed += 1;
            }
        }
    }
    closed
}

fn is_stream(fd: i32) -> bool {
    let mut kind: libc::c_int = 0;
    let mut len = core::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: getsockopt(2) writes at most `len` bytes into `kind`; a descriptor that is
    // not a socket fails with ENOTSOCK.
    let rc = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_TYPE,
            (&raw mut kind).cast(),
            &raw mut len,
        )
    };
    rc == 0 && kind == libc::SOCK_STREAM
}

fn peer_port(fd: i32) -> Option<u16> {
    // SAFETY: an all-zero sockaddr_storage is a valid value of the plain C struct.
    let mut addr: libc::sockaddr_storage = unsafe { core::mem::zeroed() };
    let mut len = core::mem::size_of::<libc::sockaddr_storage>() as libc::socklen_t;
    // SAFETY: getpeername(2) writes at most `len` bytes into `addr`.
    let rc = unsafe { libc::getpeername(fd, (&raw mut addr).cast(), &raw mut len) };
    if rc != 0 {
        return None;
    }
    match i32::from(addr.ss_family) {
        libc::AF_INET => {
            // SAFETY: the family says the storage holds a sockaddr_in.
            let a: &libc::sockaddr_in = unsafe { &*(&raw const addr).cast() };
            Some(u16::from_be(a.sin_port))
        }
        libc::AF_INET6 => {
            // SAFETY: the family says the storage holds a sockaddr_in6.
            let a: &libc::sockaddr_in6 = unsafe { &*(&raw const addr).cast() };
            Some(u16::from_be(a.sin6_port))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;
    use std::net::{TcpListener, TcpStream};

    #[test]
    fn the_fci_port_is_the_addresses_or_1337() {
        assert_eq!(fci_port("172.16.0.2"), 1337);
        assert_eq!(fci_port("robot.local"), 1337);
        assert_eq!(fci_port("127.0.0.1:4000"), 4000);
        assert_eq!(fci_port("robot.local:4001"), 4001);
        assert_eq!(fci_port("[::1]:4002"), 4002);
        assert_eq!(fci_port("::1"), 1337);
    }

    /// A read blocked on a peer that never answers (what franka-rs does in
    /// `blocking_receive_response`) returns once its bound passes, with the cut reported;
    /// a call that returns in time is not cut.
    #[test]
    fn a_blocked_read_is_cut_at_its_bound() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let guard = Guard::start(&addr.to_string(), Arc::default()).unwrap();
        let mut stream = TcpStream::connect(addr).unwrap();
        let (_server, _) = listener.accept().unwrap();
        let quick = guard.call(
            Call::Collision,
            Duration::ZERO,
            Duration::from_secs(5),
            || 7,
        );
        assert_eq!(quick, Ok(7));
        let begun = std::time::Instant::now();
        let cut = guard.call(
            Call::Connect,
            Duration::ZERO,
            Duration::from_millis(300),
            || stream.read(&mut [0u8; 8]).map_err(|e| e.kind()),
        );
        let took = begun.elapsed();
        assert_eq!(cut, Err(Cut::Timeout { bound_s: 0.3 }));
        assert!(
            took >= Duration::from_millis(300) && took < Duration::from_secs(2),
            "{took:?}"
        );
    }

    /// A call that keeps making progress (`alive`) is not cut at its bound; once it stops,
    /// it is, a bound after its last progress.
    #[test]
    fn progress_keeps_a_long_call_alive() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let guard = Guard::start(&addr.to_string(), Arc::default()).unwrap();
        let mut stream = TcpStream::connect(addr).unwrap();
        let (_server, _) = listener.accept().unwrap();
        let begun = std::time::Instant::now();
        let cut = guard.call(
            Call::MoveToStart,
            Duration::ZERO,
            Duration::from_millis(200),
            || {
                for _ in 0..10 {
                    std::thread::sleep(Duration::from_millis(50));
                    guard.alive();
                }
                stream.read(&mut [0u8; 8]).map_err(|e| e.kind())
            },
        );
        let took = begun.elapsed();
        assert_eq!(cut, Err(Cut::Timeout { bound_s: 0.2 }));
        assert!(
            took >= Duration::from_millis(700) && took < Duration::from_secs(2),
            "{took:?}"
        );
    }

    /// A stop signal during a blocked read ends it after the signal grace.
    #[test]
    fn a_stop_signal_cuts_a_blocked_read() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let guard = Guard::start(&addr.to_string(), Arc::clone(&stop)).unwrap();
        let mut stream = TcpStream::connect(addr).unwrap();
        let (_server, _) = listener.accept().unwrap();
        let signal = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(200));
                stop.store(true, Ordering::Relaxed);
            })
        };
        let begun = std::time::Instant::now();
        let cut = guard.call(
            Call::Connect,
            Duration::ZERO,
            Duration::from_secs(60),
            || stream.read(&mut [0u8; 8]).map_err(|e| e.kind()),
        );
        signal.join().unwrap();
        assert_eq!(cut, Err(Cut::Signal));
        assert!(
            begun.elapsed() < Duration::from_secs(3),
            "{:?}",
            begun.elapsed()
        );
    }
}
