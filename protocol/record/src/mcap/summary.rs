//! The summary section and the footer of an MCAP file, checked against what the data
//! section held ([`Seen`]): the schemas and channels repeated as they were, one chunk
//! index per chunk, one attachment index per attachment and one metadata index per
//! metadata record (each pointing at its record, with its sizes, times and names), the
//! statistics' counts and times, the summary offsets' groups, the footer's offsets and
//! the summary's CRC, then the closing magic and nothing after it.

use super::bytes::{Body, FOOTER_LEN, MAGIC, frame, op, op_name};
use super::file::{AttachmentSeen, Seen};
use crate::Damage;
use std::collections::BTreeMap;

/// Checks the records from `start` (right after the data end record) to the end of the
/// file; `tail`: the file ends with a footer and the magic (so a length that overruns it
/// is damaged, not cut off).
pub(super) fn check(bytes: &[u8], start: usize, tail: bool, seen: &Seen<'_>) -> Result<(), Damage> {
    let mut s = Summary {
        seen,
        chunks: vec![false; seen.chunks.len()],
        attachments: vec![false; seen.attachments.len()],
        metadata: vec![false; seen.metadata.len()],
        statistics: false,
        records: Vec::new(),
        groups: Vec::new(),
    };
    let mut at = start;
    loop {
        if at == bytes.len() {
            return Err(Damage::cut(
                at as u64,
                "the file ends in its summary section, without the footer: it is cut off".into(),
            ));
        }
        let r = frame(bytes, at, 0).map_err(|(offset, what)| {
            if tail {
                Damage::corrupt(
                    offset,
                    format!(
                        "{what}: the file ends as a finished file does, so this length is damaged"
                    ),
                )
            } else {
                Damage::cut(
                    offset,
                    format!("{what}: the file ends without MCAP's footer: it is cut off"),
                )
            }
        })?;
        at += r.len as usize;
        if r.op == op::FOOTER {
            s.footer(bytes, start, r.offset, r.body)?;
            return end_magic(bytes, at);
        }
        if !s.groups.is_empty() && r.op != op::SUMMARY_OFFSET {
            return Err(Damage::corrupt(
                r.offset,
                format!(
                    "a {} record after the summary offsets (they come last)",
                    op_name(r.op)
                ),
            ));
        }
        s.record(r.op, r.offset, r.body)?;
        s.records.push((r.offset, r.op, r.len));
    }
}

/// After the footer: the magic, then the end of the file.
fn end_magic(bytes: &[u8], at: usize) -> Result<(), Damage> {
    let rest = &bytes[at..];
    if rest.len() < MAGIC.len() && MAGIC.starts_with(rest) {
        return Err(Damage::cut(
            at as u64,
            "the file ends inside its closing magic: it is cut off".into(),
        ));
    }
    if rest.len() < MAGIC.len() || rest[..MAGIC.len()] != MAGIC {
        return Err(Damage::corrupt(
            at as u64,
            "the footer is not followed by MCAP's magic".into(),
        ));
    }
    if rest.len() > MAGIC.len() {
        return Err(Damage::corrupt(
            (at + MAGIC.len()) as u64,
            format!("{} bytes after the closing magic", rest.len() - MAGIC.len()),
        ));
    }
    Ok(())
}

struct Summary<'s, 'a> {
    seen: &'s Seen<'a>,
    /// Which of the data section's chunks, attachments and metadata records have their
    /// index.
    chunks: Vec<bool>,
    attachments: Vec<bool>,
    metadata: Vec<bool>,
    statistics: bool,
    /// The summary's records: offset, opcode, length.
    records: Vec<(u64, u8, u64)>,
    /// The summary offsets: (offset, group opcode, group start, group length).
    groups: Vec<(u64, u8, u64, u64)>,
}

impl Summary<'_, '_> {
    fn record(&mut self, opcode: u8, offset: u64, body: Body<'_>) -> Result<(), Damage> {
        let bad = |what: String| {
            Damage::corrupt(
                offset,
                format!("the summary's {} record: {what}", op_name(opcode)),
            )
        };
        let mut b = body;
        match opcode {
            op::SCHEMA | op::CHANNEL => {
                let id = b.u16("id")?;
                let data = if opcode == op::SCHEMA {
                    &self.seen.schemas
                } else {
                    &self.seen.channels
                };
                if data.get(&id) != Some(&body.all()) {
                    return Err(bad(format!(
                        "{id} is not the data section's record of that id"
                    )));
                }
            }
            op::CHUNK_INDEX => {
                let start_time = b.u64("message_start_time")?;
                let end_time = b.u64("message_end_time")?;
                let chunk_offset = b.u64("chunk_start_offset")?;
                let chunk_len = b.u64("chunk_length")?;
                let indexes = b.int_map("message_index_offsets")?;
                let index_len = b.u64("message_index_length")?;
                let compression = b.string("compression")?;
                let compressed = b.u64("compressed_size")?;
                let uncompressed = b.u64("uncompressed_size")?;
                b.done()?;
                let Some(k) = self
                    .seen
                    .chunks
                    .iter()
                    .position(|c| c.offset == chunk_offset)
                else {
                    return Err(bad(format!("no chunk starts at byte {chunk_offset}")));
                };
                let c = &self.seen.chunks[k];
                let is = (
                    start_time,
                    end_time,
                    chunk_len,
                    &indexes,
                    index_len,
                    compression,
                    compressed,
                    uncompressed,
                );
                let was = (
                    c.start_time,
                    c.end_time,
                    c.len,
                    &c.indexes,
                    c.index_len,
                    "",
                    c.size,
                    c.size,
                );
                if is != was || std::mem::replace(&mut self.chunks[k], true) {
                    return Err(bad(format!(
                        "the chunk at byte {chunk_offset}: (times, length, message indexes, their length, compression, sizes) {is:?}, the chunk's {was:?} (or a second index of it)"
                    )));
                }
            }
            op::ATTACHMENT_INDEX => {
                let a = AttachmentSeen {
                    offset: b.u64("offset")?,
                    len: b.u64("length")?,
                    log_time: b.u64("log_time")?,
                    create_time: b.u64("create_time")?,
                    data_size: b.u64("data_size")?,
                    name: b.string("name")?,
                    media_type: b.string("media_type")?,
                };
                b.done()?;
                let k = self.seen.attachments.iter().position(|s| *s == a);
                match k {
                    Some(k) if !std::mem::replace(&mut self.attachments[k], true) => {}
                    _ => {
                        return Err(bad(format!(
                            "{a:?}: no such attachment in the data section (or a second index of it)"
                        )));
                    }
                }
            }
            op::METADATA_INDEX => {
                let m = (b.u64("offset")?, b.u64("length")?, b.string("name")?);
                b.done()?;
                match self.seen.metadata.iter().position(|s| *s == m) {
                    Some(k) if !std::mem::replace(&mut self.metadata[k], true) => {}
                    _ => {
                        return Err(bad(format!(
                            "{m:?}: no such metadata record in the data section (or a second index of it)"
                        )));
                    }
                }
            }
            op::STATISTICS => self.statistics(b, &bad)?,
            op::SUMMARY_OFFSET => {
                let group = (
                    offset,
                    b.u8("group_opcode")?,
                    b.u64("group_start")?,
                    b.u64("group_length")?,
                );
                b.done()?;
                self.groups.push(group);
            }
            other => {
                return Err(bad(format!(
                    "a {} record has no place in the summary",
                    op_name(other)
                )));
            }
        }
        Ok(())
    }

    fn statistics(
        &mut self,
        mut b: Body<'_>,
        bad: &dyn Fn(String) -> Damage,
    ) -> Result<(), Damage> {
        let counts = (
            b.u64("message_count")?,
            u64::from(b.u16("schema_count")?),
            u64::from(b.u32("channel_count")?),
            u64::from(b.u32("attachment_count")?),
            u64::from(b.u32("metadata_count")?),
            u64::from(b.u32("chunk_count")?),
        );
        let times = (b.u64("message_start_time")?, b.u64("message_end_time")?);
        let per_channel = b.int_map("channel_message_counts")?;
        b.done()?;
        let s = self.seen;
        let seen = (
            s.messages,
            s.schemas.len() as u64,
            s.channels.len() as u64,
            s.attachments.len() as u64,
            s.metadata.len() as u64,
            s.chunks.len() as u64,
        );
        if counts != seen {
            return Err(bad(format!(
                "(messages, schemas, channels, attachments, metadata, chunks) {counts:?}, the data section holds {seen:?}"
            )));
        }
        if times != s.times.unwrap_or((0, 0)) {
            return Err(bad(format!(
                "messages from {} to {} ns, the data section's are from {:?}",
                times.0, times.1, s.times
            )));
        }
        let nonzero: BTreeMap<u16, u64> = per_channel.into_iter().filter(|(_, n)| *n > 0).collect();
        if nonzero != s.per_channel {
            return Err(bad(format!(
                "messages per channel {nonzero:?}, the data section holds {:?}",
                s.per_channel
            )));
        }
        if std::mem::replace(&mut self.statistics, true) {
            return Err(bad("a second statistics record".into()));
        }
        Ok(())
    }

    /// The footer at `offset`: its offsets agree with the summary's records, its CRC with
    /// the summary's bytes; every chunk, attachment and metadata record was indexed, the
    /// statistics were there, each summary offset names one whole group of records.
    fn footer(
        &self,
        bytes: &[u8],
        start: usize,
        offset: u64,
        mut b: Body<'_>,
    ) -> Result<(), Damage> {
        let bad = |what: String| Damage::corrupt(offset, format!("the footer: {what}"));
        let summary_start = b.u64("summary_start")?;
        let offsets_start = b.u64("summary_offset_start")?;
        let crc_at = b.offset();
        let crc = b.u32("summary_crc")?;
        b.done()?;
        let expected = if self.records.is_empty() {
            0
        } else {
            start as u64
        };
        let first_offset = self.groups.first().map_or(0, |g| g.0);
        if (summary_start, offsets_start) != (expected, first_offset) {
            return Err(bad(format!(
                "the summary starts at byte {summary_start}, its offsets at {offsets_start}; they are at {expected} and {first_offset}"
            )));
        }
        let covered = &bytes[start..offset as usize + FOOTER_LEN - 4];
        let computed = crc32fast::hash(covered);
        if crc != 0 && crc != computed {
            return Err(Damage::corrupt(
                crc_at,
                format!(
                    "the summary section's CRC {crc:#010x} in the file, {computed:#010x} computed over bytes {start} to {}: the summary is damaged",
                    offset as usize + FOOTER_LEN - 4
                ),
            ));
        }
        if let Some(k) = self.chunks.iter().position(|x| !x) {
            return Err(bad(format!(
                "the chunk at byte {} has no chunk index",
                self.seen.chunks[k].offset
            )));
        }
        if let Some(k) = self.attachments.iter().position(|x| !x) {
            return Err(bad(format!(
                "the attachment at byte {} has no index",
                self.seen.attachments[k].offset
            )));
        }
        if let Some(k) = self.metadata.iter().position(|x| !x) {
            return Err(bad(format!(
                "the metadata record at byte {} has no index",
                self.seen.metadata[k].0
            )));
        }
        if !self.statistics {
            return Err(bad("the summary has no statistics record".into()));
        }
        self.check_groups().map_err(bad)
    }

    /// The summary offsets name exactly the runs of records of one opcode that precede
    /// them.
    fn check_groups(&self) -> Result<(), String> {
        let mut runs: Vec<(u8, u64, u64)> = Vec::new();
        for &(offset, opcode, len) in self.records.iter().filter(|r| r.1 != op::SUMMARY_OFFSET) {
            match runs.last_mut() {
                Some(run) if run.0 == opcode && run.1 + run.2 == offset => run.2 += len,
                _ => runs.push((opcode, offset, len)),
            }
        }
        let groups: Vec<(u8, u64, u64)> = self.groups.iter().map(|g| (g.1, g.2, g.3)).collect();
        if !self.groups.is_empty() && groups != runs {
            return Err(format!(
                "the summary offsets name the groups (opcode, start, length) {groups:?}, the summary's records form {runs:?}"
            ));
        }
        Ok(())
    }
}
