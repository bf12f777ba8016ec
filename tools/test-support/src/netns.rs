//! A network namespace of a test's own, for the DDS tests (the ROS 2 bridge's and the
//! gateway's): DDS discovery by multicast stays inside it, on its loopback, so nothing
//! leaves the machine and parallel tests do not discover each other.

use std::path::Path;
use std::process::Command;

use crate::on_ci;

/// A network namespace of a test's own: loopback up, multicast routed to it.
pub struct Netns {
    name: String,
}

impl Netns {
    /// `None` (a note, or a failure on CI) without root or `ip`.
    ///
    /// # Panics
    /// If `ip` fails to make it.
    #[must_use]
    pub fn make(test: &str) -> Option<Self> {
        // SAFETY: geteuid has no preconditions.
        let root = unsafe { libc::geteuid() } == 0;
        let ip = Command::new("ip").arg("-V").output().is_ok();
        if !(root && ip) {
            assert!(
                !on_ci(),
                "{test}: needs root and iproute2's ip for a network namespace on CI"
            );
            eprintln!("skipped {test}: needs root and `ip` (a network namespace for DDS)");
            return None;
        }
        let name = format!("rac-{}-{test}", std::process::id());
        let run = |args: &[&str]| {
            let out = Command::new("ip").args(args).output().expect("ip");
            assert!(
                out.status.success(),
                "ip {args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        };
        run(&["netns", "add", &name]);
        let ns = Self { name };
        for cmd in [
            &["link", "set", "lo", "up"][..],
            &["link", "set", "lo", "multicast", "on"],
            &["route", "add", "224.0.0.0/4", "dev", "lo"],
        ] {
            let mut args = vec!["netns", "exec", &ns.name, "ip"];
            args.extend_from_slice(cmd);
            run(&args);
        }
        Some(ns)
    }

    /// Moves the calling thread into the namespace (threads it starts afterwards inherit
    /// it): for the driver in this process.
    ///
    /// # Panics
    /// If the namespace cannot be entered.
    pub fn enter_this_thread(&self) {
        let file = std::fs::File::open(format!("/var/run/netns/{}", self.name)).expect("netns");
        // SAFETY: setns(2) on an open namespace file; it affects this thread only.
        let r = unsafe { libc::setns(std::os::fd::AsRawFd::as_raw_fd(&file), libc::CLONE_NEWNET) };
        assert_eq!(r, 0, "setns: {}", std::io::Error::last_os_error());
    }

    /// `program args` inside the namespace.
    #[must_use]
    pub fn command(&self, program: &Path, args: &[&str]) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.name])
            .arg(program)
            .args(args);
        c
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "delete", &self.name])
            .output();
    }
}
