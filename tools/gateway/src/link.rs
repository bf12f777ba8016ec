//! The zenoh side (feature `zenoh`): sessions with TCP links to explicit endpoints only
//! and scouting off, the gateway's loop, and the remote monitor's [`Feed`].

use crate::Endpoint;
use crate::inbox::{Inbox, Stamps};
use crate::wire::{Kind, histograms_json, telemetry_json, tracking_json};
use protocol::ipc::{MonitorPorts, Namespace};
use protocol::service::ServiceNames;
use std::io::Write as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};
use tools::cmd::monitor::{Feed, MonitorError, Sample};
use zenoh::Wait;

/// How often the gateway looks for new samples (telemetry comes at 10 Hz: this adds at
/// most a millisecond to its delay).
const POLL: Duration = Duration::from_millis(1);

/// Messages the remote monitor holds between two of its polls (20 ms); more are dropped
/// and counted (a flood must not grow its memory).
const INBOX_CAPACITY: usize = 1024;

/// Why the gateway stopped.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// zenoh failed (a session, a publisher, a subscriber).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The iceoryx2 side failed.
    #[error("iceoryx2: {0}")]
    Ipc(String),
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

/// What the gateway forwarded.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Forwarded {
    /// Telemetry samples (each with its tracking message).
    pub telemetry: u64,
    /// Histogram snapshots.
    pub histograms: u64,
    /// Snapshots not forwarded: refused by `HistogramSnapshot::validate`.
    pub invalid: u64,
}

/// The gateway: forwards every telemetry sample (as its tracking and telemetry messages)
/// and every histogram snapshot of the controller on `prefix` to zenoh until `stop` (or
/// `duration`).
///
/// # Errors
/// [`LinkError`].
pub fn serve(
    prefix: &str,
    namespace: &Namespace,
    listen: &Endpoint,
    duration: Option<Duration>,
    stop: &AtomicBool,
) -> Result<Forwarded, LinkError> {
    let names = ServiceNames::new(prefix).map_err(|e| LinkError::Ipc(e.to_string()))?;
    let mut ports =
        MonitorPorts::new(&names, namespace).map_err(|e| LinkError::Ipc(e.to_string()))?;
    let session = session(Some(listen), None)?;
    let publisher = |kind: Kind| {
        session
            .declare_publisher(kind.key(prefix))
            .wait()
            .map_err(z)
    };
    let (telemetry, tracking, histograms) = (
        publisher(Kind::Telemetry)?,
        publisher(Kind::Tracking)?,
        publisher(Kind::Histograms)?,
    );
    let ipc = |e: protocol::ipc::PortError| LinkError::Ipc(e.to_string());
    let (start, mut next_open, mut all_open) = (Instant::now(), Instant::now(), false);
    let mut sent = Forwarded::default();
    while !stop.load(Ordering::Relaxed) && duration.is_none_or(|d| start.elapsed() < d) {
        if !all_open && Instant::now() >= next_open {
            all_open = ports.open_missing().unwrap_or(false);
            next_open = Instant::now() + Duration::from_millis(100);
        }
        while let Some(s) = ports.histograms().map_err(ipc)? {
            if s.validate().is_err() {
                sent.invalid += 1;
                continue;
            }
            histograms
                .put(histograms_json(&s, rt::monotonic_ns()))
                .wait()
                .map_err(z)?;
            sent.histograms += 1;
        }
        while let Some(t) = ports.telemetry().map_err(ipc)? {
            // Tracking first: the remote side joins it to the telemetry that follows.
            tracking
                .put(tracking_json(&t, rt::monotonic_ns()))
                .wait()
                .map_err(z)?;
            telemetry
                .put(telemetry_json(&t, rt::monotonic_ns()))
                .wait()
                .map_err(z)?;
            sent.telemetry += 1;
        }
        std::thread::sleep(POLL);
    }
    Ok(sent)
}

/// A message as the subscriber's callback hands it over: key, payload (empty if longer
/// than any key accepts), its length, receive time.
type Incoming = (String, Vec<u8>, usize, u64);

/// The remote monitor's feed: a zenoh subscriber of `rac/<prefix>/*` on a session
/// connected to the gateway, its messages through an [`Inbox`].
pub struct RemoteFeed {
    _session: zenoh::Session,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    incoming: Receiver<Incoming>,
    dropped: Arc<AtomicU64>,
    /// The decoder and its counts.
    pub inbox: Inbox,
    endpoint: Endpoint,
    stamps: Box<dyn FnMut(&Stamps)>,
}

impl RemoteFeed {
    /// Connects to the gateway at `connect` and subscribes to the keys of the controller
    /// on `prefix`; `stamps` gets each accepted message's stamps (for its delay).
    ///
    /// # Errors
    /// [`LinkError::Zenoh`].
    pub fn connect(
        prefix: &str,
        connect: &Endpoint,
        stamps: Box<dyn FnMut(&Stamps)>,
    ) -> Result<Self, LinkError> {
        let session = session(None, Some(connect))?;
        let (tx, incoming): (SyncSender<Incoming>, _) = sync_channel(INBOX_CAPACITY);
        let dropped = Arc::new(AtomicU64::new(0));
        let counter = Arc::clone(&dropped);
        let subscriber = session
            .declare_subscriber(format!("rac/{prefix}/*"))
            .callback(move |sample| {
                let received_ns = rt::monotonic_ns();
                let key = sample.key_expr().as_str().to_owned();
                // Copied only up to what any key accepts: a longer message is refused by
                // its length, unread.
                let payload = sample.payload();
                let len = payload.len();
                let bytes = if len > Kind::Histograms.max_bytes() {
                    Vec::new()
                } else {
                    payload.to_bytes().into_owned()
                };
                if let Err(TrySendError::Full(_)) = tx.try_send((key, bytes, len, received_ns)) {
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(z)?;
        Ok(Self {
            _session: session,
            _subscriber: subscriber,
            incoming,
            dropped,
            inbox: Inbox::new(prefix),
            endpoint: connect.clone(),
            stamps,
        })
    }

    /// Messages dropped because the monitor's inbox was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl Feed for RemoteFeed {
    fn next(&mut self, _now: Instant) -> Result<Option<Sample>, MonitorError> {
        let mut log = std::io::stderr().lock();
        while let Ok((key, bytes, len, received_ns)) = self.incoming.try_recv() {
            let (sample, stamps) = self.inbox.take(&key, &bytes, len, received_ns, &mut log);
            if let Some(s) = &stamps {
                (self.stamps)(s);
            }
            if sample.is_some() {
                let _ = log.flush();
                return Ok(sample);
            }
        }
        Ok(None)
    }

    fn detail(&self) -> String {
        format!(
            " (no telemetry from the gateway at {})",
            self.endpoint.as_str()
        )
    }

    fn origin(&self) -> String {
        self.endpoint.as_str().to_owned()
    }

    fn status(&self) -> Option<String> {
        Some(format!(
            "{}; dropped (inbox full) {}",
            self.inbox.status(),
            self.dropped()
        ))
    }
}
