//! The status thread: publishes the goal statuses the desk decided in the control ticks,
//! and records them. The control thread only pushes each status into a wait-free queue
//! and wakes this thread once a tick; this thread owns the status port, so a client's
//! subscribing (iceoryx2 maps the client's memory and allocates on the publisher's next
//! send) never costs a tick. It is not a real-time thread: a status reaches the clients
//! within its wake-up (1 ms at most) of the tick's command.

use protocol::controller_to_client::GoalStatus;
use protocol::ipc::{GoalStatusPort, Namespace, OpenError, PortError};
use protocol::service::ServiceNames;
use record::GoalRecording;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Statuses waiting for the status thread at most (a full queue drops and counts them).
pub const STATUS_QUEUE: usize = 4096;
/// The longest the thread sleeps without looking at its queue.
const POLL: Duration = Duration::from_millis(1);

/// The control thread's end: statuses in, and the wake-up.
pub struct StatusSender {
    queue: rtrb::Producer<GoalStatus>,
    thread: std::thread::Thread,
    /// Statuses queued since the last wake-up.
    queued: bool,
    /// Statuses dropped because the queue was full.
    dropped: u64,
}

impl StatusSender {
    /// Queues `s` for publishing (never waits, never allocates); a full queue drops it.
    pub fn push(&mut self, s: &GoalStatus) {
        if self.queue.push(*s).is_err() {
            self.dropped += 1;
        } else {
            self.queued = true;
        }
    }

    /// Wakes the status thread to publish what waits, if anything was queued since the
    /// last wake-up (a tick without statuses makes no system call).
    pub fn wake(&mut self) {
        if std::mem::take(&mut self.queued) {
            self.thread.unpark();
        }
    }

    /// Statuses dropped so far (never expected: the thread drains every millisecond).
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// Starts the status thread on the goal status services under `names`, recording into
/// `recording` if given, until `done` is set and its queue is empty; returns once its port
/// is open. The thread returns the statuses it published.
///
/// # Errors
/// [`OpenError`] if the status services cannot be opened (another controller publishes
/// statuses on this prefix, say); the thread has ended then.
pub fn spawn(
    names: ServiceNames,
    namespace: Namespace,
    mut recording: Option<GoalRecording>,
    done: Arc<AtomicBool>,
) -> Result<
    (
        StatusSender,
        std::thread::JoinHandle<Result<u64, PortError>>,
    ),
    OpenError,
> {
    let (producer, mut queue) = rtrb::RingBuffer::new(STATUS_QUEUE);
    let (opened, wait) = std::sync::mpsc::sync_channel(1);
    let handle = std::thread::Builder::new()
        .name("rac-goal-status".into())
        .spawn(move || {
            let port = match GoalStatusPort::open(&names, &namespace) {
                Ok(p) => {
                    let _ = opened.send(Ok(()));
                    p
                }
                Err(e) => {
                    let _ = opened.send(Err(e));
                    return Ok(0);
                }
            };
            let mut published = 0;
            loop {
                let finishing = done.load(Ordering::Acquire);
                while let Ok(s) = queue.pop() {
                    if let Some(r) = &mut recording {
                        r.push_status(&s);
                    }
                    port.publish(&s)?;
                    published += 1;
                }
                if finishing {
                    return Ok(published);
                }
                std::thread::park_timeout(POLL);
            }
        })
        .map_err(|_| OpenError::Missing {
            service: "the goal status thread".into(),
        })?;
    match wait.recv() {
        Ok(Ok(())) => Ok((
            StatusSender {
                queue: producer,
                thread: handle.thread().clone(),
                queued: false,
                dropped: 0,
            },
            handle,
        )),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(OpenError::Missing {
            service: "the goal status thread".into(),
        }),
    }
}
