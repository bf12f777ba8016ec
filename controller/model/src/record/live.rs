//! A live recording: the loop's wait-free queue ([`Recording`]) and the writer thread
//! that encodes what it pops ([`RecordWriter`]), in the format the file's extension
//! names (`super::is_mcap`).

use super::{Header, RecordError, Row};
use protocol::controller_to_monitor::Telemetry;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// How long the writer thread sleeps when the queue is empty.
const WRITER_PERIOD: Duration = Duration::from_millis(10);

/// Bytes of an [`Event`]'s text (longer texts are cut at a character boundary).
pub const EVENT_TEXT: usize = 120;

/// What an [`Event`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    /// The controller's lifecycle with its plant changed (or the plant's safe state).
    Lifecycle,
    /// A fault latched.
    Fault,
    /// The run ended (why).
    Stop,
}

impl EventKind {
    /// Its name in a recording.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Lifecycle => "lifecycle",
            Self::Fault => "fault",
            Self::Stop => "stop",
        }
    }
}

/// A fault or lifecycle event: fixed size, its text formatted without allocating.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    /// Time [s] on the rows' clock.
    pub t: f64,
    /// What it is about.
    pub kind: EventKind,
    text: [u8; EVENT_TEXT],
    len: usize,
}

impl Event {
    /// An event at `t` [s] with the text `args` (cut at [`EVENT_TEXT`] bytes).
    #[must_use]
    pub fn new(t: f64, kind: EventKind, args: core::fmt::Arguments<'_>) -> Self {
        let mut e = Self {
            t,
            kind,
            text: [0; EVENT_TEXT],
            len: 0,
        };
        let _ = core::fmt::write(&mut e, args);
        e
    }

    /// Its text.
    #[must_use]
    pub fn text(&self) -> &str {
        // Only whole characters are ever copied in.
        core::str::from_utf8(&self.text[..self.len]).unwrap_or("")
    }
}

impl core::fmt::Write for Event {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            let n = c.len_utf8();
            if self.len + n > EVENT_TEXT {
                return Err(core::fmt::Error);
            }
            c.encode_utf8(&mut self.text[self.len..self.len + n]);
            self.len += n;
        }
        Ok(())
    }
}

/// One thing the loop records.
#[derive(Clone, Copy, Debug)]
// Fixed size by design: boxing the row would allocate in the loop.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Entry {
    /// A tick (or a plant's published state).
    Tick(Row),
    /// A fault or lifecycle event.
    Event(Event),
    /// The telemetry sample just published.
    Telemetry(Telemetry),
}

/// An encoder of entries into a file.
pub(crate) trait Sink: Send {
    /// Encodes one entry.
    fn put(&mut self, entry: &Entry) -> std::io::Result<()>;
    /// A batch of entries ended: what the format can make durable now goes to the file.
    fn batch(&mut self) -> std::io::Result<()>;
    /// Completes the file (MCAP: its summary) and syncs it.
    fn finish(self: Box<Self>) -> std::io::Result<()>;
}

/// CSV: the rows, one line each; events and telemetry have no column and are left out.
struct CsvSink {
    out: BufWriter<std::fs::File>,
    header: Header,
    line: String,
}

impl Sink for CsvSink {
    fn put(&mut self, entry: &Entry) -> std::io::Result<()> {
        if let Entry::Tick(row) = entry {
            self.line.clear();
            self.header.encode(row, &mut self.line);
            self.out.write_all(self.line.as_bytes())?;
        }
        Ok(())
    }

    fn batch(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    fn finish(mut self: Box<Self>) -> std::io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_data()
    }
}

struct Shared {
    done: AtomicBool,
    failed: AtomicBool,
    dropped: AtomicU64,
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
    header.check()?;
    let io = |e: std::io::Error| RecordError::Io {
        file: file.to_owned(),
        reason: e.to_string(),
    };
    let out = BufWriter::new(std::fs::File::create(file).map_err(io)?);
    let sink: Box<dyn Sink> = if super::is_mcap(file) {
        Box::new(super::mcap::McapSink::new(out, header).map_err(io)?)
    } else {
        let mut out = out;
        writeln!(out, "{}", header.line()).map_err(io)?;
        Box::new(CsvSink {
            out,
            header,
            line: String::with_capacity(4096),
        })
    };
    let (producer, consumer) = rtrb::RingBuffer::new(capacity.max(1));
    let shared = Arc::new(Shared {
        done: AtomicBool::new(false),
        failed: AtomicBool::new(false),
        dropped: AtomicU64::new(0),
    });
    let writer_shared = Arc::clone(&shared);
    let path = file.to_owned();
    let thread = std::thread::Builder::new()
        .name("rac-record".into())
        .spawn(move || {
            let mut rows = 0;
            write_all(sink, consumer, &writer_shared, &mut rows).map(|()| rows).map_err(|e| {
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
        RecordWriter { thread, shared },
    ))
}

/// The writer thread's loop: pops and encodes until the loop is done and the queue empty.
fn write_all(
    mut sink: Box<dyn Sink>,
    mut consumer: rtrb::Consumer<Entry>,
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
        // Each batch reaches the file at once (MCAP: its chunks, at most every
        // `mcap::CHUNK_PERIOD`), so a full disk shows within a writer period, not at the
        // end of the run.
        if wrote {
            sink.batch()?;
        }
        if done && consumer.is_empty() {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_event_text_is_cut_at_a_character_boundary_not_lost() {
        let e = Event::new(
            1.5,
            EventKind::Fault,
            format_args!("joint {} {}", 3, "é".repeat(200)),
        );
        assert!(e.text().starts_with("joint 3 é"));
        assert!(e.text().len() <= EVENT_TEXT && e.text().len() >= EVENT_TEXT - 1);
        assert_eq!(
            e.text().chars().filter(|c| *c == 'é').count(),
            (e.text().len() - 8) / 2
        );
    }
}
