//! Waiting for a listener's wake-up in one system call. iceoryx2's `Listener::timed_wait`
//! switches its socket to blocking mode, sets a receive timeout and receives, then switches
//! back to drain: about eight system calls per wake-up (`strace -c` of the controller). Here
//! the socket stays non-blocking: `ppoll` on its file descriptor waits, then the listener's
//! `try_wait` takes the wake-up (one or two receives).
//!
//! The descriptor alone does not say whether a wake-up is pending. iceoryx2 0.10 keeps a
//! listener's state in shared memory and sends a datagram only to a listener whose state
//! is idle (it took its last wake-up); a `notify` that finds it notified is a
//! compare-and-swap only. A `try_wait` that races with a `notify` can read that notify's
//! datagram and leave the state notified, the socket empty: a `ppoll` then would sleep
//! through every later notify. So every block is `take, look, block`: take the wake-ups,
//! look at the subscriber (the racing notify's sample is there: samples are published
//! before their notify), and only then `ppoll`; the take leaves the state idle or the
//! look finds the sample.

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

/// The module's `take, look, block`: `take` the listener's pending wake-ups; if `ready`
/// says yes of what was taken (a sample is there, say), return that; otherwise wait up to
/// `timeout` for the socket (a signal ends the wait early) and `take` again. The only
/// way the ports block on a listener.
pub(super) fn take_look_block<T, E>(
    listener: &Listener<ipc::Service>,
    timeout: Duration,
    mut take: impl FnMut() -> Result<T, E>,
    ready: impl FnOnce(&T) -> bool,
) -> Result<T, E> {
    let taken = take()?;
    if ready(&taken) {
        return Ok(taken);
    }
    readable(listener, timeout);
    take()
}

/// Waits until `listener`'s socket has a wake-up to take or `timeout` has passed (a
/// signal ends the wait early).
fn readable(listener: &Listener<ipc::Service>, timeout: Duration) {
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
