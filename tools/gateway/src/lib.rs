//! Monitoring from another host. A gateway process on the robot's PC subscribes, as
//! `rac monitor` does, to the controller's telemetry and histogram snapshots over iceoryx2
//! (`protocol::ipc::MonitorPorts`, an observer: it never creates a service and never makes
//! the controller wait) and publishes them on zenoh; the remote monitor on a workstation
//! subscribes and feeds `rac monitor`'s own loop, state and view
//! (`tools::cmd::monitor::follow`), so it shows exactly what `rac monitor` shows on the
//! robot's PC. Neither is a real-time process: zenoh (and its tokio runtime) stays out of
//! `rac-controller`, `rac-plant` and `rac`, and out of the default build (feature
//! `zenoh`, off by default).
//!
//! What crosses the network: three JSON keys per controller, `rac/<prefix>/telemetry`,
//! `…/tracking` and `…/histograms` ([`wire`]); nothing goes the other way (the remote side
//! cannot command anything). Links are TCP only, to explicit `tcp/<address>:<port>`
//! endpoints ([`Endpoint`]); zenoh's multicast and gossip scouting are off, so nothing is
//! announced on the network. Everything received is untrusted ([`inbox`]).

pub mod inbox;
#[cfg(feature = "zenoh")]
pub mod link;
pub mod wire;

/// A zenoh TCP endpoint, `tcp/<address>:<port>`, checked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint(String);

impl Endpoint {
    /// Parses `tcp/<address>:<port>` (IPv4 or a bracketed IPv6 address, port 1–65535).
    ///
    /// # Errors
    /// What is wrong, naming the text.
    pub fn parse(s: &str) -> Result<Self, String> {
        let expected =
            || format!("expected tcp/<address>:<port>, e.g. tcp/10.0.0.1:7447, got {s:?}");
        let rest = s.strip_prefix("tcp/").ok_or_else(expected)?;
        let addr: std::net::SocketAddr = rest.parse().map_err(|_| expected())?;
        if addr.port() == 0 {
            return Err(expected());
        }
        Ok(Self(s.to_owned()))
    }

    /// As zenoh writes it.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_explicit_tcp_endpoints_are_accepted() {
        assert!(Endpoint::parse("tcp/10.0.0.1:7447").is_ok());
        assert!(Endpoint::parse("tcp/[::1]:7447").is_ok());
        for bad in [
            "udp/10.0.0.1:7447",
            "tcp/10.0.0.1",
            "tcp/host.example:7447",
            "tcp/10.0.0.1:0",
            "10.0.0.1:7447",
        ] {
            let e = Endpoint::parse(bad).unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
    }
}
