//! Waiting for a listener's wake-up in one system call. iceoryx2's `Listener::timed_wait`
//! switches its socket to blocking mode, sets a receive timeout and receives, then switches
//! back to drain: about eight system calls per wake-up (`strace -c` of the controller). Here
//! the socket stays non-blocking: `ppoll` on its file descriptor waits, then the listener's
//! `try_wait` drains it (one receive per event and one that finds none).

use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::FileDescriptorBased;
use iceoryx2::service::ipc;

/// Spins (without system calls) until `ready` says yes, for at most `spin`; true if it
/// did. A peer that answers within the spin costs no wake-up; one that does not costs
/// `spin` of busy CPU, then the caller blocks.
#[inline]
pub(super) fn spin_until(spin: Duration, mut ready: impl FnMut() -> bool) -> bool {
    if spin.is_zero() {
        return false;
    }
    let end = rt::monotonic_ns().saturating_add(spin.as_nanos() as u64);
    loop {
        if ready() {
            return true;
        }
        if rt::monotonic_ns() >= end {
            return false;
        }
        core::hint::spin_loop();
    }
}

/// Waits until `listener` has a wake-up to take or `timeout` has passed (a signal ends
/// the wait early). Returns without waiting when one is already there.
pub(super) fn readable(listener: &Listener<ipc::Service>, timeout: Duration) {
    // SAFETY: the descriptor is only polled, never closed; it lives as long as `listener`.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask. The result (ready,
    // timed out, interrupted or failed) needs no handling: the caller's `try_wait` looks.
    unsafe { libc::ppoll(&mut pfd, 1, &ts, core::ptr::null()) };
}
