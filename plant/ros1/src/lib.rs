//! A small ROS 1 client: enough of the protocol for a hardware bridge that speaks ROS 1
//! topics (the Baxter bridge and its fake robot), on the standard library alone (and
//! `tracing` for its log).
//!
//! - [`xmlrpc`]: the master and slave APIs' transport (XML-RPC over HTTP/1.1);
//! - [`tcpros`]: the topic transport (connection headers, length-prefixed messages) and
//!   the ROS 1 serialization;
//! - [`msg`]: the [`Message`](msg::Message) trait, genmsg's md5 sums, and the standard
//!   messages, from the definitions vendored under `plant/ros1/msg/`;
//! - [`node`]: a node: its slave API server, publishers, subscribers, registration with
//!   the master;
//! - [`deadline`]: the bound on every network wait (a total time, and a stop test such as
//!   SIGINT/SIGTERM), which socket timeouts alone do not give.
//!
//! What it does not do: services, parameters, latching, UDPROS, `/rosout` logging, `/clock`
//! (simulated time). Why a client of our own rather than `rosrust`: `plant/baxter/BAXTER.md`.
//!
//! Every socket is served by a thread of its own; a subscriber's callback runs on the
//! thread of the connection it came in on. Nothing here runs in a real-time loop: the
//! bridge hands samples and commands across with newest-value slots (the `baxter` crate).

#![warn(missing_docs)]

pub mod deadline;
pub mod msg;
pub mod node;
pub mod tcpros;
pub mod xmlrpc;

pub use node::{NodeOptions, Publisher, RosNode, Subscriber};

/// A failure of the ROS client.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// A socket operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Malformed XML-RPC, or an unexpected answer.
    #[error("XML-RPC: {0}")]
    XmlRpc(String),
    /// The XML-RPC server answered with a fault.
    #[error("XML-RPC fault: {0}")]
    Fault(String),
    /// A TCPROS or ROS API violation (bad header, md5 mismatch, error code from a peer).
    #[error("ROS: {0}")]
    Protocol(String),
    /// The environment does not say how to reach ROS (e.g. no `ROS_MASTER_URI`).
    #[error("ROS settings: {0}")]
    Config(String),
    /// The ROS master does not answer.
    #[error(
        "the ROS master at {uri} does not answer ({reason}); is roscore running, and ROS_MASTER_URI right?"
    )]
    NoMaster {
        /// The master's URI.
        uri: String,
        /// Why the call failed.
        reason: String,
    },
    /// A wait ended by a stop (a signal, the node's shutdown) before its answer came.
    #[error("stopped while waiting for {what}")]
    Stopped {
        /// What was waited for.
        what: String,
    },
    /// A URI that is not `http://host:port/`.
    #[error("expected http://host:port/, got {0:?}")]
    BadUri(String),
}

impl RosError {
    /// Maps an I/O error, saying what was being done.
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Self {
        let what = what.into();
        move |source| Self::Io { what, source }
    }
}

/// Splits `http://host:port/...` into host and port.
///
/// # Errors
/// [`RosError::BadUri`] for anything else.
pub fn parse_http_uri(uri: &str) -> Result<(String, u16), RosError> {
    let bad = || RosError::BadUri(uri.into());
    let rest = uri.strip_prefix("http://").ok_or_else(bad)?;
    let authority = rest.split('/').next().unwrap_or("");
    let (host, port) = authority.rsplit_once(':').ok_or_else(bad)?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(bad());
    }
    Ok((host.to_string(), port.parse().map_err(|_| bad())?))
}

#[cfg(test)]
mod tests {
    use super::parse_http_uri;

    #[test]
    fn uris_split_into_host_and_port() {
        assert_eq!(
            parse_http_uri("http://localhost:11311/").unwrap(),
            ("localhost".into(), 11311)
        );
        assert_eq!(
            parse_http_uri("http://10.0.0.2:42").unwrap(),
            ("10.0.0.2".into(), 42)
        );
        for bad in ["localhost:11311", "http://:1/", "http://h/", "http://h:x/"] {
            assert!(parse_http_uri(bad).is_err(), "{bad}");
        }
    }
}
