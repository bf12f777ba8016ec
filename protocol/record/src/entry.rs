//! What the real-time loop hands to a recording: fixed-size entries (a row, an event, a
//! telemetry sample), and the trait of the encoders that write them.

use crate::Row;
use protocol::controller_to_monitor::Telemetry;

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
    /// Contact of the arm began or ended (the parts that touch, the force), or a contact
    /// policy's warning.
    Contact,
}

impl EventKind {
    /// Its name in a recording.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Lifecycle => "lifecycle",
            Self::Fault => "fault",
            Self::Stop => "stop",
            Self::Contact => "contact",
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
#[expect(
    clippy::large_enum_variant,
    reason = "fixed size: boxing the row would allocate in the loop"
)]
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
    /// Encodes one goal entry (a format without goal channels ignores it).
    fn goal(&mut self, _entry: &crate::goals::GoalEntry) -> std::io::Result<()> {
        Ok(())
    }
    /// A batch of entries ended: what the format can make durable now goes to the file.
    fn batch(&mut self) -> std::io::Result<()>;
    /// Completes the file (MCAP: its summary) and syncs it.
    fn finish(self: Box<Self>) -> std::io::Result<()>;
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
