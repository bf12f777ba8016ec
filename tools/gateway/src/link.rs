//! The zenoh side (feature `zenoh`): sessions with TCP links to explicit endpoints only
//! and scouting off, the gateway's loop and the remote monitor's.

use crate::{Endpoint, Remote, decode, telemetry_json, telemetry_key};
use protocol::ipc::{MonitorPorts, Namespace};
use protocol::service::ServiceNames;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How often the gateway looks for new samples (telemetry comes at 10 Hz: this adds at
/// most a millisecond to its delay).
const POLL: Duration = Duration::from_millis(1);

/// Why the gateway or the remote monitor stopped.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// zenoh failed (a session, a publisher, a subscriber).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The iceoryx2 side failed.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// Nothing arrived in time.
    #[error("no telemetry within {0:.1} s")]
    Silent(f64),
}

fn z(e: impl std::fmt::Display) -> LinkError {
    LinkError::Zenoh(e.to_string())
}

/// A peer session that listens on `listen` or connects to `connect`, TCP only, with
/// multicast and gossip scouting off: it talks to the endpoints named, nothing else.
///
/// # Errors
/// [`LinkError::Zenoh`].
pub fn session(
    listen: Option<&Endpoint>,
    connect: Option<&Endpoint>,
) -> Result<zenoh::Session, LinkError> {
    let mut c = zenoh::Config::default();
    let list = |e: Option<&Endpoint>| {
        serde_json::to_string(&e.map(|e| vec![e.as_str()]).unwrap_or_default()).unwrap_or_default()
    };
    for (key, value) in [
        ("mode", "\"peer\"".to_owned()),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("scouting/multicast/enabled", "false".to_owned()),
        ("scouting/gossip/enabled", "false".to_owned()),
    ] {
        c.insert_json5(key, &value)
            .map_err(|e| LinkError::Zenoh(format!("{key}: {e}")))?;
    }
    zenoh::open(c).wait().map_err(z)
}

/// The gateway: forwards every telemetry sample of the controller on `prefix` to zenoh
/// until `stop` (or `duration`); the samples forwarded.
///
/// # Errors
/// [`LinkError`].
pub fn serve(
    prefix: &str,
    namespace: &Namespace,
    listen: &Endpoint,
    duration: Option<Duration>,
    stop: &AtomicBool,
) -> Result<u64, LinkError> {
    let names = ServiceNames::new(prefix).map_err(|e| LinkError::Ipc(e.to_string()))?;
    let mut ports =
        MonitorPorts::new(&names, namespace).map_err(|e| LinkError::Ipc(e.to_string()))?;
    let session = session(Some(listen), None)?;
    let publisher = session
        .declare_publisher(telemetry_key(prefix))
        .wait()
        .map_err(z)?;
    let (start, mut next_open, mut sent) = (Instant::now(), Instant::now(), 0);
    while !stop.load(Ordering::Relaxed) && duration.is_none_or(|d| start.elapsed() < d) {
        if !ports.has_telemetry() && Instant::now() >= next_open {
            let _ = ports.open_missing();
            next_open = Instant::now() + Duration::from_millis(200);
        }
        while let Some(t) = ports
            .telemetry()
            .map_err(|e| LinkError::Ipc(e.to_string()))?
        {
            publisher
                .put(telemetry_json(&t, rt::monotonic_ns()))
                .wait()
                .map_err(z)?;
            sent += 1;
        }
        std::thread::sleep(POLL);
    }
    Ok(sent)
}

/// The remote monitor: calls `each` for every sample received from `connect` for the
/// controller on `prefix`, until `samples` arrived, `stop`, or `timeout` without one.
///
/// # Errors
/// [`LinkError`]; a sample that does not decode is skipped and counted (returned).
pub fn monitor(
    prefix: &str,
    connect: &Endpoint,
    samples: Option<u64>,
    timeout: Duration,
    stop: &AtomicBool,
    mut each: impl FnMut(&Remote),
) -> Result<(u64, u64), LinkError> {
    let session = session(None, Some(connect))?;
    let subscriber = session
        .declare_subscriber(telemetry_key(prefix))
        .wait()
        .map_err(z)?;
    let (mut received, mut refused, mut last) = (0, 0, Instant::now());
    while !stop.load(Ordering::Relaxed) && samples.is_none_or(|n| received < n) {
        match subscriber.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(sample)) => {
                last = Instant::now();
                match decode(&sample.payload().to_bytes(), rt::monotonic_ns()) {
                    Ok(r) => {
                        received += 1;
                        each(&r);
                    }
                    Err(_) => refused += 1,
                }
            }
            Ok(None) if last.elapsed() < timeout => {}
            Ok(None) => return Err(LinkError::Silent(timeout.as_secs_f64())),
            Err(e) => return Err(z(e)),
        }
    }
    Ok((received, refused))
}
