//! A live recording: the loop's wait-free queue ([`Recording`]) and the writer thread
//! that encodes what it pops ([`RecordWriter`]), in the format the file's extension
//! names (`super::is_mcap`).

use crate::csv::CsvSink;
use crate::entry::{Entry, Event, Sink};
use crate::goals::{GoalEntry, GoalRecording};
use crate::{Header, RecordError, Row};
use protocol::controller_to_monitor::Telemetry;
use std::io::BufWriter;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// How long the writer thread sleeps when the queue is empty.
const WRITER_PERIOD: Duration = Duration::from_millis(10);

pub(crate) struct Shared {
    done: AtomicBool,
    failed: AtomicBool,
    pub(crate) dropped: AtomicU64,
}

/// The loop's side of a live recording: a wait-free push of fixed-size entries.
pub struct Recording {
    producer: rtrb::Producer<Entry>,
    shared: Arc<Shared>,
}

impl Recording {
    /// Hands `row` to the writer; never waits, never allocates. A full queue drops the
    /// row and counts it.
    #[inline]
    pub fn push(&mut self, row: &Row) {
        self.put(Entry::Tick(*row));
    }

    /// Hands `event` to the writer, likewise.
    #[inline]
    pub fn push_event(&mut self, event: &Event) {
        self.put(Entry::Event(*event));
    }

    /// Hands the telemetry sample `t` to the writer, likewise.
    #[inline]
    pub fn push_telemetry(&mut self, t: &Telemetry) {
        self.put(Entry::Telemetry(*t));
    }

    #[inline]
    fn put(&mut self, entry: Entry) {
        if self.producer.push(entry).is_err() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Entries dropped so far because the queue was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// True once the writer failed (the entries after it are lost): the run must not end
    /// as a success.
    #[must_use]
    pub fn failed(&self) -> bool {
        self.shared.failed.load(Ordering::Relaxed)
    }
}

/// The writer thread of a live recording.
pub struct RecordWriter {
    thread: JoinHandle<Result<u64, RecordError>>,
    shared: Arc<Shared>,
}

/// What a finished recording kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordSummary {
    /// Rows written.
    pub rows: u64,
    /// Entries (rows, events, telemetry samples) dropped because the queue was full.
    pub dropped: u64,
}

/// Creates `file` in the format its extension names (now: a path that cannot be written
/// is refused before the run), writes what comes before the entries (the CSV header; the
/// MCAP schemas, channels, metadata and attachments) and starts the writer thread with a
/// queue of `capacity` entries. Start it from a thread without real-time settings: the
/// writer inherits them.
///
/// # Errors
/// [`RecordError`] if the file cannot be created or the thread started.
pub fn start(
    file: &Path,
    header: Header,
    capacity: usize,
) -> Result<(Recording, RecordWriter), RecordError> {
    let (recording, _, writer) = start_queues(file, header, capacity, 0)?;
    Ok((recording, writer))
}

/// As [`start`], with two goal queues of `goal_capacity` entries each: one for the
/// control loop (the goals it applied), one for the goal status thread (the statuses it
/// published); `crate::goals`.
///
/// # Errors
/// As [`start`].
pub fn start_with_goals(
    file: &Path,
    header: Header,
    capacity: usize,
    goal_capacity: usize,
) -> Result<(Recording, [GoalRecording; 2], RecordWriter), RecordError> {
    let (recording, goals, writer) = start_queues(file, header, capacity, goal_capacity.max(1))?;
    let [applied, statuses] = goals.ok_or(RecordError::Thread)?;
    Ok((recording, [applied, statuses], writer))
}

type Queues = (Recording, Option<[GoalRecording; 2]>, RecordWriter);

fn start_queues(
    file: &Path,
    header: Header,
    capacity: usize,
    goal_capacity: usize,
) -> Result<Queues, RecordError> {
    header.check()?;
    let io = |e: std::io::Error| RecordError::Io {
        file: file.to_owned(),
        reason: e.to_string(),
    };
    let out = BufWriter::new(std::fs::File::create(file).map_err(io)?);
    let sink: Box<dyn Sink> = if super::is_mcap(file) {
        Box::new(super::mcap::McapSink::new(out, header).map_err(io)?)
    } else {
        Box::new(CsvSink::new(out, header).map_err(io)?)
    };
    let (producer, consumer) = rtrb::RingBuffer::new(capacity.max(1));
    let shared = Arc::new(Shared {
        done: AtomicBool::new(false),
        failed: AtomicBool::new(false),
        dropped: AtomicU64::new(0),
    });
    let mut goal_consumers = Vec::new();
    let goals = (goal_capacity > 0).then(|| {
        [(); 2].map(|()| {
            let (producer, consumer) = rtrb::RingBuffer::new(goal_capacity);
            goal_consumers.push(consumer);
            GoalRecording {
                producer,
                shared: Arc::clone(&shared),
            }
        })
    });
    let writer_shared = Arc::clone(&shared);
    let path = file.to_owned();
    let thread = std::thread::Builder::new()
        .name("rac-record".into())
        .spawn(move || {
            let mut rows = 0;
            write_all(sink, consumer, goal_consumers, &writer_shared, &mut rows).map(|()| rows).map_err(|e| {
                writer_shared.failed.store(true, Ordering::Relaxed);
                let e = RecordError::Io { file: path, reason: e.to_string() };
                tracing::error!(
                    rows_written = rows,
                    "recording failed: {e}; the entries from now on are lost and the run will end with a non-zero exit status"
                );
                e
            })
        })
        .map_err(|_| RecordError::Thread)?;
    Ok((
        Recording {
            producer,
            shared: Arc::clone(&shared),
        },
        goals,
        RecordWriter { thread, shared },
    ))
}

/// The writer thread's loop: pops and encodes until the loop is done and the queue empty.
fn write_all(
    mut sink: Box<dyn Sink>,
    mut consumer: rtrb::Consumer<Entry>,
    mut goals: Vec<rtrb::Consumer<GoalEntry>>,
    shared: &Shared,
    rows: &mut u64,
) -> std::io::Result<()> {
    loop {
        let done = shared.done.load(Ordering::Acquire);
        let mut wrote = false;
        while let Ok(entry) = consumer.pop() {
            sink.put(&entry)?;
            *rows += u64::from(matches!(entry, Entry::Tick(_)));
            wrote = true;
        }
        for queue in &mut goals {
            while let Ok(entry) = queue.pop() {
                sink.goal(&entry)?;
                wrote = true;
            }
        }
        // Each batch reaches the file at once (MCAP: its chunks, at most every
        // `mcap::CHUNK_PERIOD`), so a full disk shows within a writer period, not at the
        // end of the run.
        if wrote {
            sink.batch()?;
        }
        if done && consumer.is_empty() && goals.iter().all(rtrb::Consumer::is_empty) {
            return sink.finish();
        }
        if !wrote {
            std::thread::sleep(WRITER_PERIOD);
        }
    }
}

impl RecordWriter {
    /// Ends the recording, once the loop has stopped pushing: writes what is queued,
    /// completes, flushes and syncs the file.
    ///
    /// # Errors
    /// [`RecordError::Io`] if any write failed (the file is then incomplete).
    pub fn finish(self) -> Result<RecordSummary, RecordError> {
        self.shared.done.store(true, Ordering::Release);
        let rows = self.thread.join().map_err(|_| RecordError::Thread)??;
        Ok(RecordSummary {
            rows,
            dropped: self.shared.dropped.load(Ordering::Relaxed),
        })
    }
}
