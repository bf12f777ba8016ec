//! The structure of an MCAP file (<https://mcap.dev/spec>, format version 0), read as
//! untrusted bytes. Every length the file states is checked against the bytes that remain
//! (of the file, the record, the chunk) before anything is sliced, and nothing is
//! allocated from a stated length; every CRC the file carries is checked (each chunk's
//! before any of its records is used, each attachment's, the data section's, the summary
//! section's); the summary's indexes and statistics are checked against the records they
//! describe, the message indexes against the chunks' messages. Each problem is a
//! [`Damage`] naming the byte offset of the record or field where it is.
//!
//! The project's files are what the `mcap` crate writes with uncompressed chunks
//! ([`super::write`]); compressed chunks, unknown opcodes and fields after a record's last
//! field are refused as not the project's.

use super::bytes::{FOOTER_LEN, HEAD, MAGIC, Record, frame, op, op_name};
use crate::Damage;
use std::collections::{BTreeMap, BTreeSet};

/// What the data section holds, handed to the reader in file order (a chunk's records
/// only after the chunk's CRC matched).
#[derive(Debug)]
pub(super) enum Item<'a> {
    /// A schema: its id, name, encoding and text.
    Schema {
        id: u16,
        name: &'a str,
        encoding: &'a str,
    },
    /// A channel: its id, schema, topic and message encoding.
    Channel {
        id: u16,
        schema_id: u16,
        topic: &'a str,
        message_encoding: &'a str,
    },
    /// A message on a declared channel.
    Message {
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &'a [u8],
    },
    /// An attachment whose CRC matched.
    Attachment {
        name: &'a str,
        media_type: &'a str,
        data: &'a [u8],
    },
    /// A metadata record.
    Metadata {
        name: &'a str,
        entries: Vec<(&'a str, &'a str)>,
    },
}

/// Why [`walk`] stopped.
#[derive(Debug)]
pub(super) enum Stop {
    /// At a damage: everything visited before it is whole (a cut file, a chunk whose CRC
    /// does not match, a record that does not parse, an inconsistent index).
    At(Damage),
    /// The data section's CRC does not match although every chunk's and attachment's did:
    /// a byte outside them (the metadata, a schema, a channel) is damaged, which one cannot
    /// be told, so nothing read is trusted.
    Unlocated(Damage),
}

/// A chunk as the data section held it, for its index and its message indexes.
#[derive(Debug, Default)]
pub(super) struct ChunkSeen {
    pub(super) offset: u64,
    pub(super) len: u64,
    pub(super) start_time: u64,
    pub(super) end_time: u64,
    pub(super) size: u64,
    /// Its messages: offset in its records → (channel, log time).
    pub(super) messages: BTreeMap<u64, (u16, u64)>,
    /// The message index records after it: channel → offset.
    pub(super) indexes: BTreeMap<u16, u64>,
    /// Their bytes.
    pub(super) index_len: u64,
}

/// An attachment as the data section held it, for its index.
#[derive(Debug, PartialEq, Eq)]
pub(super) struct AttachmentSeen<'a> {
    pub(super) offset: u64,
    pub(super) len: u64,
    pub(super) log_time: u64,
    pub(super) create_time: u64,
    pub(super) data_size: u64,
    pub(super) name: &'a str,
    pub(super) media_type: &'a str,
}

/// What the data section held, for the summary's checks.
#[derive(Default)]
pub(super) struct Seen<'a> {
    pub(super) schemas: BTreeMap<u16, &'a [u8]>,
    pub(super) channels: BTreeMap<u16, &'a [u8]>,
    pub(super) chunks: Vec<ChunkSeen>,
    pub(super) attachments: Vec<AttachmentSeen<'a>>,
    /// offset, length, name.
    pub(super) metadata: Vec<(u64, u64, &'a str)>,
    pub(super) messages: u64,
    pub(super) per_channel: BTreeMap<u16, u64>,
    pub(super) times: Option<(u64, u64)>,
}

/// The reader's part: what it does with each item, given the offset of its record (an
/// `Err` names what is wrong).
pub(super) type Visit<'v> = dyn FnMut(u64, Item<'_>) -> Result<(), String> + 'v;

/// Walks `bytes`, a whole MCAP file, handing each item of its data section to `visit`,
/// then checks the summary and the footer. `Ok` for a complete and consistent file.
pub(super) fn walk(bytes: &[u8], visit: &mut Visit<'_>) -> Result<(), Stop> {
    let mut w = Walker {
        bytes,
        seen: Seen::default(),
        visit,
        tail: has_tail(bytes),
    };
    w.run()
}

/// True if the file ends as a finished file does: a footer record, then the magic. A
/// record that overruns such a file has a damaged length; in a file without it, the file
/// was cut off.
fn has_tail(bytes: &[u8]) -> bool {
    let n = bytes.len();
    n >= MAGIC.len() * 2 + FOOTER_LEN
        && bytes[n - MAGIC.len()..] == MAGIC
        && bytes[n - MAGIC.len() - FOOTER_LEN] == op::FOOTER
        && bytes[n - MAGIC.len() - FOOTER_LEN + 1..n - MAGIC.len() - FOOTER_LEN + HEAD]
            == 20u64.to_le_bytes()
}

struct Walker<'a, 'v, 'w> {
    bytes: &'a [u8],
    seen: Seen<'a>,
    visit: &'w mut Visit<'v>,
    tail: bool,
}

impl<'a> Walker<'a, '_, '_> {
    fn cut_or_corrupt(&self, offset: u64, what: String) -> Damage {
        if self.tail {
            Damage::corrupt(
                offset,
                format!("{what}: the file ends as a finished file does, so this length is damaged"),
            )
        } else {
            Damage::cut(
                offset,
                format!(
                    "{what}: the file ends at byte {} without MCAP's footer: it is cut off",
                    self.bytes.len()
                ),
            )
        }
    }

    fn visit(&mut self, offset: u64, record: &str, item: Item<'_>) -> Result<(), Damage> {
        (self.visit)(offset, item).map_err(|e| Damage::corrupt(offset, format!("{record}: {e}")))
    }

    fn run(&mut self) -> Result<(), Stop> {
        let bytes = self.bytes;
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            let what = if MAGIC.starts_with(bytes) {
                Damage::cut(0, "the file ends inside MCAP's magic".into())
            } else {
                Damage::corrupt(
                    0,
                    "not an MCAP file (its first 8 bytes are not MCAP's magic)".into(),
                )
            };
            return Err(Stop::At(what));
        }
        let mut at = MAGIC.len();
        let mut first = true;
        loop {
            if at == bytes.len() {
                return Err(Stop::At(Damage::cut(
                    at as u64,
                    "the file ends after a whole record, without its data end record and summary: it is cut off"
                        .into(),
                )));
            }
            let r = frame(bytes, at, 0).map_err(|(o, w)| Stop::At(self.cut_or_corrupt(o, w)))?;
            at += r.len as usize;
            if first && r.op != op::HEADER {
                return Err(Stop::At(Damage::corrupt(
                    r.offset,
                    format!("a {} record where the header record must be", op_name(r.op)),
                )));
            }
            if r.op != op::MESSAGE_INDEX {
                self.indexes_complete().map_err(Stop::At)?;
            }
            if r.op == op::DATA_END {
                return self.data_end(r, at);
            }
            self.data_record(r, first).map_err(Stop::At)?;
            first = false;
        }
    }

    /// One record of the data section (not the data end).
    fn data_record(&mut self, r: Record<'a>, first: bool) -> Result<(), Damage> {
        let mut b = r.body;
        match r.op {
            op::HEADER if first => {
                b.string("profile")?;
                b.string("library")?;
                b.done()
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE => self.chunk_record(r, None),
            op::CHUNK => self.chunk(r),
            op::MESSAGE_INDEX => self.message_index(r),
            op::ATTACHMENT => {
                let log_time = b.u64("log_time")?;
                let create_time = b.u64("create_time")?;
                let name = b.string("name")?;
                let media_type = b.string("media_type")?;
                let data = b.bytes64("data")?;
                let computed = crc32fast::hash(b.read_so_far());
                let crc_at = b.offset();
                let crc = b.u32("crc")?;
                b.done()?;
                if crc != 0 && crc != computed {
                    return Err(Damage::corrupt(
                        crc_at,
                        format!(
                            "the attachment {name:?}: CRC {crc:#010x} in the file, {computed:#010x} computed: its bytes are damaged"
                        ),
                    ));
                }
                self.seen.attachments.push(AttachmentSeen {
                    offset: r.offset,
                    len: r.len,
                    log_time,
                    create_time,
                    data_size: data.len() as u64,
                    name,
                    media_type,
                });
                self.visit(
                    r.offset,
                    "attachment",
                    Item::Attachment {
                        name,
                        media_type,
                        data,
                    },
                )
            }
            op::METADATA => {
                let name = b.string("name")?;
                let entries = b.string_map("metadata")?;
                b.done()?;
                self.seen.metadata.push((r.offset, r.len, name));
                self.visit(r.offset, "metadata", Item::Metadata { name, entries })
            }
            other => Err(Damage::corrupt(
                r.offset,
                format!("a {} record in the data section", op_name(other)),
            )),
        }
    }

    /// A schema, channel or message record, at the top level (`chunk` `None`) or in the
    /// chunk `chunk` (its index in `seen.chunks`, and the file offset of its records).
    fn chunk_record(&mut self, r: Record<'a>, chunk: Option<(usize, u64)>) -> Result<(), Damage> {
        let mut b = r.body;
        match r.op {
            op::SCHEMA => {
                let id = b.u16("id")?;
                let name = b.string("name")?;
                let encoding = b.string("encoding")?;
                b.bytes32("data")?;
                b.done()?;
                if id == 0 {
                    return Err(Damage::corrupt(
                        r.offset,
                        "a schema with the id 0 (reserved: no schema)".into(),
                    ));
                }
                if !same(&mut self.seen.schemas, id, r.body.all()) {
                    return Err(Damage::corrupt(
                        r.offset,
                        format!(
                            "the schema {id} ({name:?}) again, different from its first record"
                        ),
                    ));
                }
                self.visit(r.offset, "schema", Item::Schema { id, name, encoding })
            }
            op::CHANNEL => {
                let id = b.u16("id")?;
                let schema_id = b.u16("schema_id")?;
                let topic = b.string("topic")?;
                let message_encoding = b.string("message_encoding")?;
                b.string_map("metadata")?;
                b.done()?;
                if schema_id != 0 && !self.seen.schemas.contains_key(&schema_id) {
                    return Err(Damage::corrupt(
                        r.offset,
                        format!(
                            "the channel {id} ({topic}) names the schema {schema_id}, which no record before it declares"
                        ),
                    ));
                }
                if !same(&mut self.seen.channels, id, r.body.all()) {
                    return Err(Damage::corrupt(
                        r.offset,
                        format!(
                            "the channel {id} ({topic}) again, different from its first record"
                        ),
                    ));
                }
                self.visit(
                    r.offset,
                    "channel",
                    Item::Channel {
                        id,
                        schema_id,
                        topic,
                        message_encoding,
                    },
                )
            }
            _ => {
                let channel_id = b.u16("channel_id")?;
                let sequence = b.u32("sequence")?;
                let log_time = b.u64("log_time")?;
                let publish_time = b.u64("publish_time")?;
                let data = b.rest();
                if !self.seen.channels.contains_key(&channel_id) {
                    return Err(Damage::corrupt(
                        r.offset,
                        format!(
                            "a message on the channel {channel_id}, which no record before it declares"
                        ),
                    ));
                }
                let s = &mut self.seen;
                s.messages += 1;
                *s.per_channel.entry(channel_id).or_default() += 1;
                s.times = Some(s.times.map_or((log_time, log_time), |(a, b)| {
                    (a.min(log_time), b.max(log_time))
                }));
                if let Some((k, records)) = chunk {
                    let c = &mut s.chunks[k];
                    if log_time < c.start_time || log_time > c.end_time {
                        return Err(Damage::corrupt(
                            r.offset,
                            format!(
                                "a message logged at {log_time} ns in the chunk at byte {} that says its messages are from {} to {} ns",
                                c.offset, c.start_time, c.end_time
                            ),
                        ));
                    }
                    c.messages
                        .insert(r.offset - records, (channel_id, log_time));
                }
                self.visit(
                    r.offset,
                    "message",
                    Item::Message {
                        channel_id,
                        sequence,
                        log_time,
                        publish_time,
                        data,
                    },
                )
            }
        }
    }

    fn chunk(&mut self, r: Record<'a>) -> Result<(), Damage> {
        let mut b = r.body;
        let start_time = b.u64("message_start_time")?;
        let end_time = b.u64("message_end_time")?;
        let size_at = b.offset();
        let size = b.u64("uncompressed_size")?;
        let crc_at = b.offset();
        let crc = b.u32("uncompressed_crc")?;
        let compression_at = b.offset();
        let compression = b.string("compression")?;
        let records_at = b.offset() + 8;
        let records = b.bytes64("records")?;
        b.done()?;
        if !compression.is_empty() {
            return Err(Damage::corrupt(
                compression_at,
                format!(
                    "a chunk compressed with {compression:?}: the project writes uncompressed chunks"
                ),
            ));
        }
        if size != records.len() as u64 {
            return Err(Damage::corrupt(
                size_at,
                format!(
                    "the chunk's uncompressed size says {size} bytes, its records hold {}",
                    records.len()
                ),
            ));
        }
        let computed = crc32fast::hash(records);
        if crc != 0 && crc != computed {
            return Err(Damage::corrupt(
                crc_at,
                format!(
                    "the chunk at byte {}: CRC {crc:#010x} in the file, {computed:#010x} computed over its {} bytes of records: they are damaged",
                    r.offset,
                    records.len()
                ),
            ));
        }
        self.seen.chunks.push(ChunkSeen {
            offset: r.offset,
            len: r.len,
            start_time,
            end_time,
            size,
            ..ChunkSeen::default()
        });
        let k = self.seen.chunks.len() - 1;
        let mut at = 0;
        let mut times: Option<(u64, u64)> = None;
        while at < records.len() {
            let inner = frame(records, at, records_at).map_err(|(o, w)| {
                Damage::corrupt(o, format!("in the chunk at byte {}: {w}", r.offset))
            })?;
            at += inner.len as usize;
            if !matches!(inner.op, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                return Err(Damage::corrupt(
                    inner.offset,
                    format!(
                        "a {} record inside the chunk at byte {}",
                        op_name(inner.op),
                        r.offset
                    ),
                ));
            }
            if inner.op == op::MESSAGE {
                let mut h = inner.body;
                h.u16("channel_id")?;
                h.u32("sequence")?;
                let t = h.u64("log_time")?;
                times = Some(times.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            }
            self.chunk_record(inner, Some((k, records_at)))?;
        }
        if let Some((first, last)) = times
            && (first, last) != (start_time, end_time)
        {
            return Err(Damage::corrupt(
                r.offset,
                format!(
                    "the chunk says its messages are from {start_time} to {end_time} ns, they are from {first} to {last} ns"
                ),
            ));
        }
        Ok(())
    }

    /// A message index: after the chunk it indexes, one per channel of it, each entry a
    /// message of that channel in that chunk.
    fn message_index(&mut self, r: Record<'a>) -> Result<(), Damage> {
        let mut b = r.body;
        let channel = b.u16("channel_id")?;
        let mut entries = b.nested("records")?;
        b.done()?;
        let Some(c) = self
            .seen
            .chunks
            .last_mut()
            .filter(|c| c.offset + c.len + c.index_len == r.offset)
        else {
            return Err(Damage::corrupt(
                r.offset,
                "a message index record that does not follow a chunk".into(),
            ));
        };
        let mut count = 0;
        while entries.left() > 0 {
            let at = entries.offset();
            let (time, offset) = (entries.u64("records")?, entries.u64("records")?);
            if c.messages.get(&offset) != Some(&(channel, time)) {
                return Err(Damage::corrupt(
                    at,
                    format!(
                        "the message index of the channel {channel} lists a message at {time} ns at offset {offset} of the chunk at byte {}, which holds no such message",
                        c.offset
                    ),
                ));
            }
            count += 1;
        }
        let held = c.messages.values().filter(|(ch, _)| *ch == channel).count();
        if count != held || c.indexes.insert(channel, r.offset).is_some() {
            return Err(Damage::corrupt(
                r.offset,
                format!(
                    "the message index of the channel {channel} lists {count} messages of the chunk at byte {}, which holds {held} (or the channel has two indexes)",
                    c.offset
                ),
            ));
        }
        c.index_len += r.len;
        Ok(())
    }

    /// Once the records after a chunk are no longer message indexes: every channel with a
    /// message in the chunk had one, or none did (a writer may leave them out).
    fn indexes_complete(&self) -> Result<(), Damage> {
        let Some(c) = self.seen.chunks.last() else {
            return Ok(());
        };
        let channels: BTreeSet<u16> = c.messages.values().map(|(ch, _)| *ch).collect();
        if !c.indexes.is_empty() && c.indexes.keys().copied().collect::<BTreeSet<_>>() != channels {
            return Err(Damage::corrupt(
                c.offset,
                format!(
                    "the chunk at byte {} holds messages of the channels {channels:?}, its message indexes are of {:?}",
                    c.offset,
                    c.indexes.keys().collect::<Vec<_>>()
                ),
            ));
        }
        Ok(())
    }

    /// The data end record at `r`; the summary and the footer after it.
    fn data_end(&mut self, r: Record<'a>, end: usize) -> Result<(), Stop> {
        let mut b = r.body;
        let crc = b.u32("data_section_crc").map_err(Stop::At)?;
        b.done().map_err(Stop::At)?;
        let computed = crc32fast::hash(&self.bytes[..r.offset as usize]);
        if crc != 0 && crc != computed {
            return Err(Stop::Unlocated(Damage::corrupt(
                r.offset,
                format!(
                    "the data section's CRC {crc:#010x} in the file, {computed:#010x} computed over bytes 0 to {}: a byte outside the chunks and attachments (which all passed their own CRCs) is damaged: the metadata, a schema or a channel",
                    r.offset
                ),
            )));
        }
        super::summary::check(self.bytes, end, self.tail, &self.seen).map_err(Stop::At)
    }
}

/// Inserts `body` as the record of `id`, or checks it is the same as the one before.
fn same<'a>(map: &mut BTreeMap<u16, &'a [u8]>, id: u16, body: &'a [u8]) -> bool {
    *map.entry(id).or_insert(body) == body
}
