//! Bounds on network waits. A [`Deadline`] is the instant after which an exchange fails
//! ("no answer within … s") and a test that ends it sooner (a stop signal, the node's
//! shutdown). Name resolution, connecting, reading and writing wait in slices of at most
//! [`SLICE`] between looks at both, so a peer that accepts and never answers, or answers
//! a byte at a time, costs at most the bound, and a signal ends the wait within a slice.
//! A socket's own timeouts alone would not do: they restart with every byte.

use std::io::{self, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

/// The longest single wait between looks at the deadline and the stop test.
pub const SLICE: Duration = Duration::from_millis(100);

/// What an exchange may take (module docs).
pub struct Deadline<'a> {
    at: Instant,
    bound: Duration,
    stopped: &'a dyn Fn() -> bool,
}

fn never() -> bool {
    false
}

impl<'a> Deadline<'a> {
    /// `bound` from now, ended sooner once `stopped()` is true.
    #[must_use]
    pub fn after(bound: Duration, stopped: &'a dyn Fn() -> bool) -> Self {
        Self {
            at: Instant::now() + bound,
            bound,
            stopped,
        }
    }

    /// `bound` from now, nothing to end it sooner.
    #[must_use]
    pub fn only(bound: Duration) -> Deadline<'static> {
        Deadline::after(bound, &never)
    }

    /// Whether the stop test ended (or would end) the exchange.
    #[must_use]
    pub fn stopped(&self) -> bool {
        (self.stopped)()
    }

    /// The next slice to wait, or the error that ends the exchange: `Other` ("stopped
    /// while waiting"; not `Interrupted`, which `read_exact`, `write_all` and `BufRead`
    /// retry) once stopped, `TimedOut` ("no answer within … s") once the bound has passed.
    ///
    /// # Errors
    /// As above.
    pub fn slice(&self) -> io::Result<Duration> {
        if self.stopped() {
            return Err(io::Error::other("stopped while waiting"));
        }
        let left = self.at.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(io::Error::new(
                io::ErrorKind::TimedOut,
                format!("no answer within {} s", self.bound.as_secs_f64()),
            ));
        }
        Ok(left.min(SLICE))
    }

    /// `host:port` as an address; a name is resolved on a thread of its own, so that a
    /// resolver that hangs is bounded too (the thread is left to finish by itself).
    ///
    /// # Errors
    /// The resolver's error, "has no address", or [`Deadline::slice`]'s.
    pub fn resolve(&self, host: &str, port: u16) -> io::Result<SocketAddr> {
        if let Ok(ip) = host.parse::<IpAddr>() {
            return Ok(SocketAddr::new(ip, port));
        }
        let (tx, rx) = std::sync::mpsc::channel();
        let name = host.to_owned();
        std::thread::Builder::new()
            .name("ros-resolve".into())
            .spawn(move || {
                let _ = tx.send(
                    (name.as_str(), port)
                        .to_socket_addrs()
                        .map(|mut a| a.next()),
                );
            })?;
        loop {
            match rx.recv_timeout(self.slice()?) {
                Ok(Ok(Some(addr))) => return Ok(addr),
                Ok(Ok(None)) => {
                    return Err(io::Error::new(
                        io::ErrorKind::NotFound,
                        format!("{host} has no address"),
                    ));
                }
                Ok(Err(e)) => return Err(e),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(io::Error::other(format!("resolving {host} failed")));
                }
            }
        }
    }

    /// Connects to `addr`, one attempt per slice (a refusal ends it at once).
    ///
    /// # Errors
    /// The connection's error, or [`Deadline::slice`]'s.
    pub fn connect(&self, addr: &SocketAddr) -> io::Result<TcpStream> {
        loop {
            match TcpStream::connect_timeout(addr, self.slice()?) {
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
                other => return other,
            }
        }
    }

    /// `stream` read and written within this deadline.
    #[must_use]
    pub fn on<'s>(&'s self, stream: &'s TcpStream) -> Bounded<'s> {
        Bounded {
            stream,
            deadline: self,
        }
    }
}

/// A stream whose reads and writes end at a [`Deadline`] (they set the socket's timeouts to
/// each slice).
pub struct Bounded<'a> {
    stream: &'a TcpStream,
    deadline: &'a Deadline<'a>,
}

fn waits(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

impl Read for Bounded<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            self.stream.set_read_timeout(Some(self.deadline.slice()?))?;
            match (&mut &*self.stream).read(buf) {
                Err(e) if waits(&e) => {}
                other => return other,
            }
        }
    }
}

impl Write for Bounded<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        loop {
            self.stream
                .set_write_timeout(Some(self.deadline.slice()?))?;
            match (&mut &*self.stream).write(buf) {
                Err(e) if waits(&e) => {}
                other => return other,
            }
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        (&mut &*self.stream).flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// A peer that sends a byte every 50 ms never lets a socket timeout of 100 ms expire;
    /// the deadline ends the read all the same.
    #[test]
    fn a_peer_that_drips_is_cut_at_the_bound() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let drip = std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            for _ in 0..40 {
                if s.write_all(b"x").is_err() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        });
        let deadline = Deadline::only(Duration::from_millis(500));
        let stream = deadline.connect(&addr).unwrap();
        let begun = Instant::now();
        let mut all = Vec::new();
        let e = deadline.on(&stream).read_to_end(&mut all).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::TimedOut, "{e}");
        assert_eq!(e.to_string(), "no answer within 0.5 s");
        assert!(!all.is_empty(), "the drip got through until the bound");
        assert!(
            begun.elapsed() < Duration::from_secs(1),
            "{:?}",
            begun.elapsed()
        );
        drop(stream);
        drip.join().unwrap();
    }

    /// The stop test ends a wait on a silent peer within a slice.
    #[test]
    fn a_stop_ends_the_wait_within_a_slice() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        static STOP: AtomicBool = AtomicBool::new(false);
        let stopped = || STOP.load(Ordering::Relaxed);
        let deadline = Deadline::after(Duration::from_secs(60), &stopped);
        let stream = deadline.connect(&addr).unwrap();
        let _peer = listener.accept().unwrap();
        let setter = std::thread::spawn(|| {
            std::thread::sleep(Duration::from_millis(200));
            STOP.store(true, Ordering::Relaxed);
        });
        let begun = Instant::now();
        let e = deadline.on(&stream).read(&mut [0; 4]).unwrap_err();
        setter.join().unwrap();
        assert_eq!(e.to_string(), "stopped while waiting");
        assert!(
            begun.elapsed() < Duration::from_millis(200) + 2 * SLICE,
            "{:?}",
            begun.elapsed()
        );
    }

    #[test]
    fn names_resolve_within_the_bound() {
        let d = Deadline::only(Duration::from_secs(5));
        assert_eq!(
            d.resolve("127.0.0.1", 11311).unwrap(),
            "127.0.0.1:11311".parse().unwrap()
        );
        assert_eq!(d.resolve("localhost", 7).unwrap().port(), 7);
    }
}
