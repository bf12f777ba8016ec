//! MCAP's building blocks, read from untrusted bytes: records framed by their opcode and
//! length ([`frame`]), and their fields ([`Body`]): integers, strings, byte arrays, maps,
//! each length checked against what is left of the record before anything is sliced,
//! each problem a [`Damage`] at the byte offset of the field.

use crate::Damage;
use std::collections::BTreeMap;

/// MCAP's magic, at both ends of the file.
pub(super) const MAGIC: [u8; 8] = *b"\x89MCAP0\r\n";
/// A record's opcode and content length.
pub(super) const HEAD: usize = 9;
/// The footer record, opcode and length included.
pub(super) const FOOTER_LEN: usize = HEAD + 20;

/// MCAP's opcodes.
pub(super) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0a;
    pub const STATISTICS: u8 = 0x0b;
    pub const METADATA: u8 = 0x0c;
    pub const METADATA_INDEX: u8 = 0x0d;
    pub const SUMMARY_OFFSET: u8 = 0x0e;
    pub const DATA_END: u8 = 0x0f;
}

pub(super) fn op_name(op: u8) -> String {
    let name = match op {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        other => return format!("unknown (opcode {other:#04x})"),
    };
    name.into()
}

/// A cursor over a record's content (or a field of it), `start` its offset in the file.
#[derive(Clone, Copy)]
pub(super) struct Body<'a> {
    b: &'a [u8],
    at: usize,
    start: u64,
    record: &'static str,
}

impl<'a> Body<'a> {
    pub(super) fn offset(&self) -> u64 {
        self.start + self.at as u64
    }

    pub(super) fn left(&self) -> usize {
        self.b.len() - self.at
    }

    pub(super) fn bad_at(&self, offset: u64, what: String) -> Damage {
        Damage::corrupt(offset, format!("{} record: {what}", self.record))
    }

    pub(super) fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], Damage> {
        if n > self.left() {
            return Err(self.bad_at(
                self.offset(),
                format!(
                    "{field}: {n} bytes, but only {} are left in the record",
                    self.left()
                ),
            ));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    pub(super) fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], Damage> {
        let mut a = [0; N];
        a.copy_from_slice(self.take(N, field)?);
        Ok(a)
    }

    pub(super) fn u8(&mut self, field: &str) -> Result<u8, Damage> {
        Ok(self.array::<1>(field)?[0])
    }

    pub(super) fn u16(&mut self, field: &str) -> Result<u16, Damage> {
        Ok(u16::from_le_bytes(self.array(field)?))
    }

    pub(super) fn u32(&mut self, field: &str) -> Result<u32, Damage> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    pub(super) fn u64(&mut self, field: &str) -> Result<u64, Damage> {
        Ok(u64::from_le_bytes(self.array(field)?))
    }

    /// A field of `len` bytes, its length field at `at`: checked against what is left.
    pub(super) fn sized(&mut self, at: u64, len: u64, field: &str) -> Result<&'a [u8], Damage> {
        match usize::try_from(len) {
            Ok(n) if n <= self.left() => self.take(n, field),
            _ => Err(self.bad_at(
                at,
                format!(
                    "{field}: its length says {len} bytes, but only {} are left in the record",
                    self.left()
                ),
            )),
        }
    }

    /// Bytes with a u32 length.
    pub(super) fn bytes32(&mut self, field: &str) -> Result<&'a [u8], Damage> {
        let at = self.offset();
        let len = self.u32(field)?;
        self.sized(at, u64::from(len), field)
    }

    /// Bytes with a u64 length.
    pub(super) fn bytes64(&mut self, field: &str) -> Result<&'a [u8], Damage> {
        let at = self.offset();
        let len = self.u64(field)?;
        self.sized(at, len, field)
    }

    /// A UTF-8 string with a u32 length.
    pub(super) fn string(&mut self, field: &str) -> Result<&'a str, Damage> {
        let at = self.offset();
        let bytes = self.bytes32(field)?;
        std::str::from_utf8(bytes).map_err(|e| self.bad_at(at, format!("{field}: not UTF-8: {e}")))
    }

    /// A map or array with a u32 length in bytes, as a cursor of its own.
    pub(super) fn nested(&mut self, field: &'static str) -> Result<Body<'a>, Damage> {
        let at = self.offset();
        let len = self.u32(field)?;
        let start = self.offset();
        let b = self.sized(at, u64::from(len), field)?;
        Ok(Body {
            b,
            at: 0,
            start,
            record: self.record,
        })
    }

    /// A map of strings to strings (duplicate keys refused).
    pub(super) fn string_map(
        &mut self,
        field: &'static str,
    ) -> Result<Vec<(&'a str, &'a str)>, Damage> {
        let mut m = self.nested(field)?;
        let mut out: Vec<(&str, &str)> = Vec::new();
        while m.left() > 0 {
            let at = m.offset();
            let (k, v) = (m.string(field)?, m.string(field)?);
            if out.iter().any(|(key, _)| *key == k) {
                return Err(m.bad_at(at, format!("{field}: the key {k:?} twice")));
            }
            out.push((k, v));
        }
        Ok(out)
    }

    /// A map of u16 to u64.
    pub(super) fn int_map(&mut self, field: &'static str) -> Result<BTreeMap<u16, u64>, Damage> {
        let mut m = self.nested(field)?;
        let mut out = BTreeMap::new();
        while m.left() > 0 {
            let at = m.offset();
            let (k, v) = (m.u16(field)?, m.u64(field)?);
            if out.insert(k, v).is_some() {
                return Err(m.bad_at(at, format!("{field}: the key {k} twice")));
            }
        }
        Ok(out)
    }

    /// All of its bytes.
    pub(super) fn all(&self) -> &'a [u8] {
        self.b
    }

    /// The bytes read so far.
    pub(super) fn read_so_far(&self) -> &'a [u8] {
        &self.b[..self.at]
    }

    pub(super) fn rest(&mut self) -> &'a [u8] {
        let s = &self.b[self.at..];
        self.at = self.b.len();
        s
    }

    /// Nothing may follow the record's last field.
    pub(super) fn done(&self) -> Result<(), Damage> {
        if self.left() > 0 {
            return Err(self.bad_at(
                self.offset(),
                format!("{} bytes after its last field", self.left()),
            ));
        }
        Ok(())
    }
}

/// One record: where it starts, its opcode, its whole length (opcode and length field
/// included), its content.
pub(super) struct Record<'a> {
    pub(super) offset: u64,
    pub(super) op: u8,
    pub(super) len: u64,
    pub(super) body: Body<'a>,
}

/// Frames the records of `region` (whose first byte is at `base` in the file).
/// `Err(offset, what)` for a record that does not fit in what is left.
pub(super) fn frame(region: &[u8], at: usize, base: u64) -> Result<Record<'_>, (u64, String)> {
    let offset = base + at as u64;
    let left = region.len() - at;
    if left < HEAD {
        return Err((
            offset,
            format!("{left} bytes, not a whole record's opcode and length (9 bytes)"),
        ));
    }
    let op = region[at];
    let mut len = [0; 8];
    len.copy_from_slice(&region[at + 1..at + HEAD]);
    let len = u64::from_le_bytes(len);
    match usize::try_from(len) {
        Ok(n) if n <= left - HEAD => Ok(Record {
            offset,
            op,
            len: len + HEAD as u64,
            body: Body {
                b: &region[at + HEAD..at + HEAD + n],
                at: 0,
                start: offset + HEAD as u64,
                record: static_name(op),
            },
        }),
        _ => Err((
            offset,
            format!(
                "a {} record whose length says {len} bytes, but only {} bytes follow",
                op_name(op),
                left - HEAD
            ),
        )),
    }
}

fn static_name(op: u8) -> &'static str {
    match op {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => "unknown",
    }
}
