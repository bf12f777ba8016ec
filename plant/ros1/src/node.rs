//! A ROS 1 node: registers publishers and subscribers with the master (master API over
//! XML-RPC), serves the slave API (`requestTopic`, `publisherUpdate`, …) and TCPROS, and
//! connects to the publishers of the topics it subscribes to.
//!
//! Threads: one accepting slave-API calls (each call on a short-lived thread), one
//! accepting TCPROS subscribers (each handshake on a short-lived thread), one per
//! connection to a publisher (reading its messages and calling the callback). Publishing
//! writes to every connected subscriber from the caller's thread, with a write timeout
//! after which a subscriber that stopped reading is dropped.
//!
//! Every network wait is bounded ([`Deadline`]): an XML-RPC call (either side) and a
//! TCPROS handshake within [`CALL_TIMEOUT`] in all, a message to a subscriber within
//! [`WRITE_TIMEOUT`], unregistering at shutdown within [`SHUTDOWN_TIMEOUT`] for all the
//! node's topics; the stop flag given to [`RosNode::start`] (SIGINT/SIGTERM) ends the
//! node's own waits within a slice ([`crate::deadline::SLICE`]). Only a connection to a
//! publisher, once its handshake is done, waits for messages without a bound: a publisher
//! may be quiet; its reader thread ends when the node shuts down.

use super::deadline::Deadline;
use super::msg::Message;
use super::tcpros::{Encoder, Header, read_frame};
use super::xmlrpc::{self, Value};
use super::{RosError, parse_http_uri};
use std::collections::HashSet;
use std::io::Write;
use std::marker::PhantomData;
use std::net::{IpAddr, Ipv4Addr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

/// Bound of an XML-RPC call (resolution, connection, request and answer) and of a TCPROS
/// handshake.
pub const CALL_TIMEOUT: Duration = Duration::from_secs(5);
/// A subscriber that does not take a whole message within this is dropped.
pub const WRITE_TIMEOUT: Duration = Duration::from_millis(200);
/// Bound of unregistering all the node's topics from the master at shutdown.
pub const SHUTDOWN_TIMEOUT: Duration = Duration::from_secs(2);

/// How to reach the master and how others reach this node.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeOptions {
    /// The node's name (caller id), absolute: `/rac_baxter_bridge`.
    pub name: String,
    /// The master's URI: `http://host:11311/`.
    pub master_uri: String,
    /// The host name or address put in this node's URIs (others connect to it).
    pub host: String,
    /// The address the node's servers listen on.
    pub bind: IpAddr,
}

impl NodeOptions {
    /// The ROS 1 conventions: `ROS_MASTER_URI` (required unless `master_uri` is given),
    /// then the advertised host from `ROS_IP`, else `ROS_HOSTNAME`, else the machine's
    /// host name; the servers listen on `ROS_IP` if set, on all interfaces otherwise.
    ///
    /// # Errors
    /// [`RosError::Config`] without a master URI, or with a bad `ROS_IP`.
    pub fn from_env(name: &str, master_uri: Option<&str>) -> Result<Self, RosError> {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
        let master_uri_given = master_uri.is_some();
        let master_uri = match master_uri {
            Some(m) => m.to_string(),
            None => var("ROS_MASTER_URI").ok_or_else(|| {
                RosError::Config(
                    "ROS_MASTER_URI is not set (e.g. export ROS_MASTER_URI=http://baxter.local:11311)"
                        .into(),
                )
            })?,
        };
        let source = if master_uri_given {
            "master URI"
        } else {
            "ROS_MASTER_URI"
        };
        parse_http_uri(&master_uri).map_err(|e| RosError::Config(format!("{source}: {e}")))?;
        let ros_ip = var("ROS_IP");
        let bind = match &ros_ip {
            Some(ip) => ip
                .trim()
                .parse()
                .map_err(|_| RosError::Config(format!("ROS_IP={ip:?} is not an IP address")))?,
            None => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        };
        let host = ros_ip
            .or_else(|| var("ROS_HOSTNAME"))
            .or_else(|| {
                std::fs::read_to_string("/proc/sys/kernel/hostname")
                    .ok()
                    .map(|h| h.trim().to_string())
                    .filter(|h| !h.is_empty())
            })
            .unwrap_or_else(|| "localhost".into());
        let name = if name.starts_with('/') {
            name.to_string()
        } else {
            format!("/{name}")
        };
        Ok(Self {
            name,
            master_uri,
            host: host.trim().to_string(),
            bind,
        })
    }
}

/// One topic this node publishes.
struct PubTopic {
    topic: String,
    ty: &'static str,
    md5: &'static str,
    definition: &'static str,
    subscribers: Mutex<Vec<(String, TcpStream)>>,
}

type Callback = Box<dyn FnMut(&[u8]) + Send>;

/// One topic this node subscribes to.
struct SubTopic {
    topic: String,
    ty: &'static str,
    md5: &'static str,
    definition: &'static str,
    callback: Mutex<Callback>,
    /// Publisher URIs connected or being connected.
    publishers: Mutex<HashSet<String>>,
    /// Streams to publishers (clones, to shut them down).
    streams: Mutex<Vec<TcpStream>>,
    messages: AtomicU64,
}

struct Inner {
    options: NodeOptions,
    master: (String, u16),
    api_uri: String,
    api_addr: SocketAddr,
    tcpros_addr: SocketAddr,
    pubs: Mutex<Vec<Arc<PubTopic>>>,
    subs: Mutex<Vec<Arc<SubTopic>>>,
    shutdown: AtomicBool,
    /// The process's stop flag (SIGINT, SIGTERM): ends the node's waits.
    stop: Arc<AtomicBool>,
    /// Set when the master told the node to shut down (e.g. another node took its name),
    /// with the reason.
    kicked: AtomicBool,
    kicked_reason: Mutex<String>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Inner {
    /// Whether the node's waits are to end: a stop signal, or the node shutting down.
    fn ending(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || self.shutdown.load(Ordering::SeqCst)
    }
}

/// A ROS 1 node; [`shutdown`](Self::shutdown) (or drop) unregisters it.
pub struct RosNode {
    inner: Arc<Inner>,
}

/// A publisher of messages `M` on one topic.
pub struct Publisher<M: Message> {
    topic: Arc<PubTopic>,
    _message: PhantomData<fn(&M)>,
}

/// A subscription; messages go to the callback given to [`RosNode::subscribe`].
pub struct Subscriber {
    topic: Arc<SubTopic>,
}

impl RosNode {
    /// Starts the node's servers and checks that the master answers; nothing but the
    /// bounds ends its waits ([`RosNode::start`] with a stop flag).
    ///
    /// # Errors
    /// [`RosError`] if a port cannot be opened or the master does not answer.
    pub fn new(options: NodeOptions) -> Result<Self, RosError> {
        Self::start(options, Arc::default())
    }

    /// Starts the node's servers and checks that the master answers; `stop` (the
    /// process's SIGINT/SIGTERM flag) ends every wait of the node within a slice, with
    /// [`RosError::Stopped`].
    ///
    /// # Errors
    /// [`RosError`] if a port cannot be opened, the master does not answer within
    /// [`CALL_TIMEOUT`], or `stop` is set first.
    pub fn start(options: NodeOptions, stop: Arc<AtomicBool>) -> Result<Self, RosError> {
        let master = parse_http_uri(&options.master_uri)?;
        let api = TcpListener::bind((options.bind, 0)).map_err(RosError::io(format!(
            "listen for XML-RPC on {}",
            options.bind
        )))?;
        let tcpros = TcpListener::bind((options.bind, 0)).map_err(RosError::io(format!(
            "listen for TCPROS on {}",
            options.bind
        )))?;
        let local = |l: &TcpListener| l.local_addr().map_err(RosError::io("local address"));
        let (api_addr, tcpros_addr) = (local(&api)?, local(&tcpros)?);
        let inner = Arc::new(Inner {
            api_uri: format!("http://{}:{}/", options.host, api_addr.port()),
            options,
            master,
            api_addr,
            tcpros_addr,
            pubs: Mutex::new(Vec::new()),
            subs: Mutex::new(Vec::new()),
            shutdown: AtomicBool::new(false),
            stop,
            kicked: AtomicBool::new(false),
            kicked_reason: Mutex::new(String::new()),
        });
        let spawn = |name: &str, f: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new()
                .name(name.into())
                .spawn(f)
                .map(drop)
                .map_err(RosError::io(format!("spawn {name}")))
        };
        {
            let inner = Arc::clone(&inner);
            spawn("ros-xmlrpc", Box::new(move || serve_api(&inner, &api)))?;
        }
        {
            let inner = Arc::clone(&inner);
            spawn(
                "ros-tcpros",
                Box::new(move || serve_tcpros(&inner, &tcpros)),
            )?;
        }
        let node = Self { inner };
        tracing::info!(
            master = %node.inner.options.master_uri,
            timeout_s = CALL_TIMEOUT.as_secs_f64(),
            "contacting the ROS master"
        );
        node.master_call("getPid", vec![]).map_err(|e| match e {
            RosError::Stopped { .. } => e,
            e => RosError::NoMaster {
                uri: node.inner.options.master_uri.clone(),
                reason: e.to_string(),
            },
        })?;
        tracing::info!(
            node = %node.inner.options.name,
            master = %node.inner.options.master_uri,
            api = %node.inner.api_uri,
            "ROS node up"
        );
        Ok(node)
    }

    /// The node's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.inner.options.name
    }

    /// Whether the master told the node to shut down (lock- and allocation-free).
    #[must_use]
    pub fn is_kicked(&self) -> bool {
        self.inner.kicked.load(Ordering::Acquire)
    }

    /// Why the master told the node to shut down, if it did.
    #[must_use]
    pub fn kicked(&self) -> Option<String> {
        self.is_kicked()
            .then(|| lock(&self.inner.kicked_reason).clone())
    }

    fn master_call(&self, method: &str, params: Vec<Value>) -> Result<Value, RosError> {
        let ending = || self.inner.ending();
        self.master_call_within(method, params, &Deadline::after(CALL_TIMEOUT, &ending))
    }

    fn master_call_within(
        &self,
        method: &str,
        mut params: Vec<Value>,
        deadline: &Deadline<'_>,
    ) -> Result<Value, RosError> {
        params.insert(0, Value::str(&self.inner.options.name));
        ros_call(
            &self.inner.master.0,
            self.inner.master.1,
            method,
            &params,
            deadline,
        )
    }

    /// Advertises `topic` with the master.
    ///
    /// # Errors
    /// [`RosError`] if the master refuses or does not answer.
    pub fn advertise<M: Message>(&self, topic: &str) -> Result<Publisher<M>, RosError> {
        let t = Arc::new(PubTopic {
            topic: topic.to_string(),
            ty: M::TYPE,
            md5: M::MD5,
            definition: M::DEFINITION,
            subscribers: Mutex::new(Vec::new()),
        });
        lock(&self.inner.pubs).push(Arc::clone(&t));
        self.master_call(
            "registerPublisher",
            vec![
                Value::str(topic),
                Value::str(M::TYPE),
                Value::str(&self.inner.api_uri),
            ],
        )?;
        tracing::debug!(topic, ty = M::TYPE, "advertised");
        Ok(Publisher {
            topic: t,
            _message: PhantomData,
        })
    }

    /// Subscribes to `topic`; `callback` gets each message's bytes (decode them with the
    /// message type's `decode_into`), on the thread of the publisher connection.
    ///
    /// # Errors
    /// [`RosError`] if the master refuses or does not answer.
    pub fn subscribe<M: Message>(
        &self,
        topic: &str,
        callback: impl FnMut(&[u8]) + Send + 'static,
    ) -> Result<Subscriber, RosError> {
        let t = Arc::new(SubTopic {
            topic: topic.to_string(),
            ty: M::TYPE,
            md5: M::MD5,
            definition: M::DEFINITION,
            callback: Mutex::new(Box::new(callback)),
            publishers: Mutex::new(HashSet::new()),
            streams: Mutex::new(Vec::new()),
            messages: AtomicU64::new(0),
        });
        lock(&self.inner.subs).push(Arc::clone(&t));
        let answer = self.master_call(
            "registerSubscriber",
            vec![
                Value::str(topic),
                Value::str(M::TYPE),
                Value::str(&self.inner.api_uri),
            ],
        )?;
        tracing::debug!(topic, ty = M::TYPE, publishers = ?answer, "subscribed");
        connect_publishers(&self.inner, &t, uris(&answer));
        Ok(Subscriber { topic: t })
    }

    /// Unregisters everything from the master (best effort) and closes every connection.
    /// Idempotent.
    pub fn shutdown(&self) {
        if self.inner.shutdown.swap(true, Ordering::SeqCst) {
            return;
        }
        let api = Value::str(&self.inner.api_uri);
        // One budget for all: a master gone silent costs SHUTDOWN_TIMEOUT, not 5 s a topic.
        let budget = Deadline::only(SHUTDOWN_TIMEOUT);
        for t in lock(&self.inner.pubs).iter() {
            let _ = self.master_call_within(
                "unregisterPublisher",
                vec![Value::str(&t.topic), api.clone()],
                &budget,
            );
            for (_, s) in lock(&t.subscribers).drain(..) {
                let _ = s.shutdown(Shutdown::Both);
            }
        }
        for t in lock(&self.inner.subs).iter() {
            let _ = self.master_call_within(
                "unregisterSubscriber",
                vec![Value::str(&t.topic), api.clone()],
                &budget,
            );
            for s in lock(&t.streams).drain(..) {
                let _ = s.shutdown(Shutdown::Both);
            }
        }
        // Wake the accepting threads so they see the flag.
        for addr in [self.inner.api_addr, self.inner.tcpros_addr] {
            let addr = wake_address(addr);
            let _ = TcpStream::connect_timeout(&addr, Duration::from_millis(200));
        }
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Where to connect to reach a listener bound to `addr` (the unspecified address is
/// reached through the loopback one).
fn wake_address(addr: SocketAddr) -> SocketAddr {
    if addr.ip().is_unspecified() {
        SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), addr.port())
    } else {
        addr
    }
}

impl<M: Message> Publisher<M> {
    /// Sends `msg` to every connected subscriber; returns how many took it. A subscriber
    /// whose connection fails (or stays blocked past the write timeout) is dropped.
    pub fn publish(&self, msg: &M) -> usize {
        let mut e = Encoder::framed();
        msg.encode(&mut e);
        let frame = e.frame();
        let mut subs = lock(&self.topic.subscribers);
        subs.retain_mut(|(who, s)| match write_within(s, &frame, WRITE_TIMEOUT) {
            Ok(()) => true,
            Err(err) => {
                tracing::info!(topic = %self.topic.topic, subscriber = %who, %err, "subscriber dropped");
                let _ = s.shutdown(Shutdown::Both);
                false
            }
        });
        subs.len()
    }

    /// Subscribers connected now.
    #[must_use]
    pub fn subscribers(&self) -> usize {
        lock(&self.topic.subscribers).len()
    }
}

impl Subscriber {
    /// Messages received so far.
    #[must_use]
    pub fn messages(&self) -> u64 {
        self.topic.messages.load(Ordering::Relaxed)
    }

    /// Publishers connected (or being connected) now.
    #[must_use]
    pub fn publishers(&self) -> usize {
        lock(&self.topic.publishers).len()
    }
}

/// Writes all of `frame` within `bound` (the socket's write timeout bounds each write; a
/// subscriber taking a byte at a time is cut here).
fn write_within(stream: &mut TcpStream, frame: &[u8], bound: Duration) -> std::io::Result<()> {
    let start = std::time::Instant::now();
    let mut rest = frame;
    while !rest.is_empty() {
        if start.elapsed() > bound {
            return Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                format!("took no message within {} s", bound.as_secs_f64()),
            ));
        }
        match stream.write(rest) {
            Ok(0) => return Err(std::io::ErrorKind::WriteZero.into()),
            Ok(n) => rest = &rest[n..],
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// A ROS API call: `[code, status, value]`, `value` if code is 1.
fn ros_call(
    host: &str,
    port: u16,
    method: &str,
    params: &[Value],
    deadline: &Deadline<'_>,
) -> Result<Value, RosError> {
    let answer = xmlrpc::call_within(host, port, method, params, deadline)?;
    match answer.as_array() {
        Some([Value::Int(1), _, value]) => Ok(value.clone()),
        Some([Value::Int(code), status, _]) => Err(RosError::Protocol(format!(
            "{method} on {host}:{port}: code {code}: {}",
            status.as_str().unwrap_or("")
        ))),
        _ => Err(RosError::XmlRpc(format!(
            "{method} on {host}:{port}: unexpected answer {answer:?}"
        ))),
    }
}

fn uris(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or(&[])
        .iter()
        .filter_map(|u| u.as_str().map(str::to_string))
        .collect()
}

/// Connects to each publisher in `uris` not connected yet.
fn connect_publishers(inner: &Arc<Inner>, topic: &Arc<SubTopic>, uris: Vec<String>) {
    for uri in uris {
        if inner.shutdown.load(Ordering::SeqCst) || !lock(&topic.publishers).insert(uri.clone()) {
            continue;
        }
        let (inner, topic) = (Arc::clone(inner), Arc::clone(topic));
        let spawned = std::thread::Builder::new()
            .name("ros-sub".into())
            .spawn(move || {
                match subscribe_connection(&inner, &topic, &uri) {
                    Ok(()) => tracing::info!(topic = %topic.topic, publisher = %uri, "publisher closed"),
                    Err(e) if inner.shutdown.load(Ordering::SeqCst) => {
                        tracing::debug!(topic = %topic.topic, publisher = %uri, "closed at shutdown: {e}");
                    }
                    Err(e) => tracing::warn!(topic = %topic.topic, publisher = %uri, "connection failed: {e}"),
                }
                lock(&topic.publishers).remove(&uri);
            });
        if let Err(e) = spawned {
            tracing::error!("cannot spawn a subscriber thread: {e}");
        }
    }
}

/// `requestTopic` to the publisher at `uri`, the TCPROS handshake, then messages to the
/// callback until the connection ends.
fn subscribe_connection(inner: &Inner, topic: &SubTopic, uri: &str) -> Result<(), RosError> {
    let (host, port) = parse_http_uri(uri)?;
    let protocols = Value::Array(vec![Value::Array(vec![Value::str("TCPROS")])]);
    let ending = || inner.ending();
    let mut attempt = 0;
    let answer = loop {
        let params = [
            Value::str(&inner.options.name),
            Value::str(&topic.topic),
            protocols.clone(),
        ];
        let deadline = Deadline::after(CALL_TIMEOUT, &ending);
        match ros_call(&host, port, "requestTopic", &params, &deadline) {
            Ok(a) => break a,
            Err(e) if attempt < 3 && !inner.ending() => {
                attempt += 1;
                tracing::debug!(%uri, "requestTopic failed ({e}), retrying");
                std::thread::sleep(Duration::from_millis(200 * attempt));
            }
            Err(e) => return Err(e),
        }
    };
    let (tcp_host, tcp_port) = match answer.as_array() {
        Some([Value::Str(p), Value::Str(h), Value::Int(port)]) if p == "TCPROS" => {
            (h.clone(), *port as u16)
        }
        _ => {
            return Err(RosError::Protocol(format!(
                "{uri} offers no TCPROS for {}: {answer:?}",
                topic.topic
            )));
        }
    };
    // The connection and the handshake within one bound.
    let deadline = Deadline::after(CALL_TIMEOUT, &ending);
    let peer = format!("TCPROS {tcp_host}:{tcp_port}");
    let addr = deadline
        .resolve(&tcp_host, tcp_port)
        .map_err(RosError::io(format!("resolve {tcp_host}")))?;
    let mut stream = deadline
        .connect(&addr)
        .map_err(RosError::io(format!("connect to {peer}")))?;
    stream
        .set_nodelay(true)
        .map_err(RosError::io("set socket options"))?;
    let mut bounded = deadline.on(&stream);
    Header::of(&[
        ("callerid", &inner.options.name),
        ("topic", &topic.topic),
        ("md5sum", topic.md5),
        ("type", topic.ty),
        ("message_definition", topic.definition),
        ("tcp_nodelay", "1"),
    ])
    .write(&mut bounded)
    .map_err(|e| within(e, &peer))?;
    let reply = Header::read(&mut bounded).map_err(|e| within(e, &peer))?;
    if let Some(error) = reply.get("error") {
        return Err(RosError::Protocol(format!(
            "{uri} refused the connection to {}: {error}",
            topic.topic
        )));
    }
    match reply.get("md5sum") {
        Some(m) if m == topic.md5 || m == "*" => {}
        other => {
            return Err(RosError::Protocol(format!(
                "{uri} publishes {} with md5sum {other:?} (type {:?}), expected {} ({})",
                topic.topic,
                reply.get("type"),
                topic.md5,
                topic.ty
            )));
        }
    }
    stream
        .set_read_timeout(None)
        .map_err(RosError::io("set socket options"))?;
    if let Ok(clone) = stream.try_clone() {
        lock(&topic.streams).push(clone);
    }
    if inner.shutdown.load(Ordering::SeqCst) {
        return Ok(());
    }
    tracing::info!(topic = %topic.topic, publisher = %reply.get("callerid").unwrap_or(uri), "connected to publisher");
    let mut buf = Vec::with_capacity(1024);
    loop {
        match read_frame(&mut stream, &mut buf) {
            Ok(()) => {}
            Err(RosError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::UnexpectedEof =>
            {
                return Ok(());
            }
            Err(e) => return Err(e),
        }
        topic.messages.fetch_add(1, Ordering::Relaxed);
        (lock(&topic.callback))(&buf);
    }
}

/// The slave API server.
fn serve_api(inner: &Arc<Inner>, listener: &TcpListener) {
    for stream in listener.incoming() {
        if inner.shutdown.load(Ordering::SeqCst) {
            return;
        }
        let Ok(stream) = stream else { continue };
        let inner = Arc::clone(inner);
        let _ = std::thread::Builder::new()
            .name("ros-xmlrpc-call".into())
            .spawn(move || {
                // The whole call within one bound: a caller that drips or stalls costs a
                // thread for at most CALL_TIMEOUT.
                let ending = || inner.shutdown.load(Ordering::SeqCst);
                let deadline = Deadline::after(CALL_TIMEOUT, &ending);
                let mut bounded = deadline.on(&stream);
                let reply = match xmlrpc::read_http(&mut bounded)
                    .and_then(|(_, body)| xmlrpc::parse_call(&body))
                {
                    Ok((method, params)) => {
                        xmlrpc::encode_response(&slave_api(&inner, &method, &params))
                    }
                    Err(e) => xmlrpc::encode_fault(1, &e.to_string()),
                };
                let _ = xmlrpc::write_http_response(&mut bounded, &reply);
            });
    }
}

/// One slave-API call: `[code, status, value]`.
fn slave_api(inner: &Arc<Inner>, method: &str, params: &[Value]) -> Value {
    let ok = |v: Value| Value::Array(vec![Value::Int(1), Value::str(""), v]);
    let fail = |why: String| Value::Array(vec![Value::Int(-1), Value::Str(why), Value::Int(0)]);
    let topic_list = |list: Vec<(String, &str)>| {
        Value::Array(
            list.into_iter()
                .map(|(t, ty)| Value::Array(vec![Value::Str(t), Value::str(ty)]))
                .collect(),
        )
    };
    match method {
        "getPid" => ok(Value::Int(std::process::id() as i32)),
        "getMasterUri" => ok(Value::str(&inner.options.master_uri)),
        "getBusStats" => ok(Value::Array(vec![
            Value::Array(vec![]),
            Value::Array(vec![]),
            Value::Array(vec![]),
        ])),
        "getBusInfo" => ok(Value::Array(vec![])),
        "getPublications" => ok(topic_list(
            lock(&inner.pubs)
                .iter()
                .map(|t| (t.topic.clone(), t.ty))
                .collect(),
        )),
        "getSubscriptions" => ok(topic_list(
            lock(&inner.subs)
                .iter()
                .map(|t| (t.topic.clone(), t.ty))
                .collect(),
        )),
        "paramUpdate" => ok(Value::Int(0)),
        "shutdown" => {
            let why = params
                .get(1)
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string();
            tracing::error!(reason = %why, "the ROS master told this node to shut down");
            *lock(&inner.kicked_reason) = why;
            inner.kicked.store(true, Ordering::Release);
            ok(Value::Int(0))
        }
        "publisherUpdate" => {
            let (Some(topic), Some(list)) = (params.get(1).and_then(Value::as_str), params.get(2))
            else {
                return fail("publisherUpdate(caller_id, topic, publishers)".into());
            };
            let sub = lock(&inner.subs).iter().find(|t| t.topic == topic).cloned();
            if let Some(sub) = sub {
                connect_publishers(inner, &sub, uris(list));
            }
            ok(Value::Int(0))
        }
        "requestTopic" => {
            let (Some(topic), Some(protocols)) =
                (params.get(1).and_then(Value::as_str), params.get(2))
            else {
                return fail("requestTopic(caller_id, topic, protocols)".into());
            };
            if !lock(&inner.pubs).iter().any(|t| t.topic == topic) {
                return fail(format!("{} does not publish {topic}", inner.options.name));
            }
            let tcpros = protocols.as_array().unwrap_or(&[]).iter().any(|p| {
                p.as_array().and_then(|p| p.first()).and_then(Value::as_str) == Some("TCPROS")
            });
            if !tcpros {
                return Value::Array(vec![
                    Value::Int(0),
                    Value::str("only TCPROS is supported"),
                    Value::Array(vec![]),
                ]);
            }
            Value::Array(vec![
                Value::Int(1),
                Value::str(format!(
                    "ready on {}:{}",
                    inner.options.host,
                    inner.tcpros_addr.port()
                )),
                Value::Array(vec![
                    Value::str("TCPROS"),
                    Value::str(&inner.options.host),
                    Value::Int(i32::from(inner.tcpros_addr.port())),
                ]),
            ])
        }
        other => fail(format!("method {other} is not supported")),
    }
}

/// The TCPROS server: handshakes with subscribers of our topics.
fn serve_tcpros(inner: &Arc<Inner>, listener: &TcpListener) {
    for stream in listener.incoming() {
        if inner.shutdown.load(Ordering::SeqCst) {
            return;
        }
        let Ok(stream) = stream else { continue };
        let inner = Arc::clone(inner);
        let _ = std::thread::Builder::new()
            .name("ros-tcpros-accept".into())
            .spawn(move || {
                if let Err(e) = accept_subscriber(&inner, stream) {
                    tracing::warn!("subscriber handshake failed: {e}");
                }
            });
    }
}

fn accept_subscriber(inner: &Inner, socket: TcpStream) -> Result<(), RosError> {
    socket
        .set_nodelay(true)
        .map_err(RosError::io("set socket options"))?;
    // The handshake within one bound.
    let ending = || inner.shutdown.load(Ordering::SeqCst);
    let deadline = Deadline::after(CALL_TIMEOUT, &ending);
    let mut handshake = deadline.on(&socket);
    let header = Header::read(&mut handshake).map_err(|e| within(e, "a TCPROS subscriber"))?;
    let refuse = |stream: &mut crate::deadline::Bounded<'_>, why: String| {
        let _ = Header::of(&[("error", &why)]).write(stream);
        Err(RosError::Protocol(why))
    };
    if header.get("service").is_some() {
        return refuse(&mut handshake, "services are not supported".into());
    }
    let Some(name) = header.get("topic") else {
        return refuse(&mut handshake, "header without topic".into());
    };
    let Some(topic) = lock(&inner.pubs).iter().find(|t| t.topic == name).cloned() else {
        return refuse(
            &mut handshake,
            format!("{} does not publish {name}", inner.options.name),
        );
    };
    let md5 = header.get("md5sum").unwrap_or("");
    if md5 != topic.md5 && md5 != "*" {
        return refuse(
            &mut handshake,
            format!(
                "md5sum mismatch on {name}: subscriber has {md5} ({}), publisher has {} ({})",
                header.get("type").unwrap_or("?"),
                topic.md5,
                topic.ty
            ),
        );
    }
    Header::of(&[
        ("callerid", &inner.options.name),
        ("topic", &topic.topic),
        ("md5sum", topic.md5),
        ("type", topic.ty),
        ("message_definition", topic.definition),
        ("latching", "0"),
    ])
    .write(&mut handshake)?;
    handshake.flush().map_err(RosError::io("flush header"))?;
    socket
        .set_read_timeout(None)
        .and_then(|()| socket.set_write_timeout(Some(WRITE_TIMEOUT)))
        .map_err(RosError::io("set socket options"))?;
    let who = header.get("callerid").unwrap_or("?").to_string();
    tracing::info!(topic = %topic.topic, subscriber = %who, "subscriber connected");
    lock(&topic.subscribers).push((who, socket));
    Ok(())
}

/// Names the peer in a bounded exchange's I/O error ("no answer within 5 s" alone does not
/// say from whom).
fn within(e: RosError, peer: &str) -> RosError {
    match e {
        RosError::Io { what, source } => RosError::Io {
            what: format!("{what} from {peer}"),
            source,
        },
        other => other,
    }
}
