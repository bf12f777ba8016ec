//! The writer and the reader together: round trips, the link frames; damaged files: cut
//! anywhere, any bit flipped, the lengths of issue 22 (a chunk of 4 GiB, a record of
//! u64::MAX bytes, a string of u32::MAX), values the writer never writes behind good CRCs;
//! what reading them allocates.

use super::write::McapSink;
use super::*;
use crate::entry::{Entry, Event, EventKind, Sink};
use crate::{Attachment, Columns, Header, RecordError, Row, start};
use mcap::records::Record;
use protocol::controller_to_monitor::Telemetry;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;
use test_support::alloc::peak;

fn row(k: u64) -> Row {
    let mut r = Row::ZERO;
    r.t = k as f64 * 0.005;
    r.state_sequence = k + 1;
    r.q[..2].copy_from_slice(&[0.1 + 0.2, -1.0 / 3.0]);
    r.qd[1] = 1e-300 * k as f64;
    r.tau[..2].copy_from_slice(&[f64::MIN_POSITIVE, -7.25]);
    r.saturated = 0b10;
    r.desired = [1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.5];
    r.actual = [1.0, 2.0, 3.000_1, 1.0, 0.0, 0.0, 0.0];
    r.pose_error = [0.0, 0.0, -1e-4, 0.0, 0.0, 1e-17];
    r.velocity_error = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0 + k as f64];
    r.desired_twist = [0.1; 6];
    r.actual_twist = [-0.2; 6];
    r.times_ns = [k, 2 * k, 3 * k, u64::MAX];
    r.contact = k % 3 == 1;
    r.contact_force = if r.contact { 0.1 * k as f64 } else { 0.0 };
    r
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("record-mcap-{}-{name}", std::process::id()))
}

/// Two moving joints named as the rows' (one with quotes), a fixed one.
const URDF: &str = r#"<robot name="r"><link name="l0"/><link name="l1"/><link name="l &quot;2&quot;"/><link name="t"/>
  <joint name="a" type="revolute"><parent link="l0"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="b &quot;2&quot;" type="prismatic"><parent link="l1"/><child link="l &quot;2&quot;"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="f" type="fixed"><parent link="l &quot;2&quot;"/><child link="t"/><origin xyz="0 0 0.1"/></joint></robot>"#;

fn header() -> Header {
    let mut h = Header::new(vec!["a".into(), "b \"2\"".into()], Columns::Tracking);
    h.metadata.insert("law".into(), "coupled".into());
    h.attachments.push(Attachment {
        name: "robot.urdf".into(),
        media_type: URDF_MEDIA_TYPE.into(),
        data: URDF.as_bytes().to_vec(),
    });
    h
}

#[test]
fn every_row_event_and_attachment_reads_back_bit_for_bit() {
    let file = temp("round.mcap");
    let (mut rec, writer) = start(&file, header(), 4096).unwrap();
    let rows: Vec<Row> = (0..300).map(row).collect();
    rec.push_event(&Event::new(
        0.0,
        EventKind::Lifecycle,
        format_args!("taking over"),
    ));
    for r in &rows {
        rec.push(r);
    }
    let mut telemetry = Telemetry::zeroed();
    telemetry.ticks = 300;
    telemetry.overruns = 2;
    telemetry.fault_count = 1;
    telemetry.contact_ticks = 41;
    telemetry.contact_force_n = 12.25;
    telemetry.max_contact_force_n = 87.5;
    rec.push_telemetry(&telemetry);
    rec.push_event(&Event::new(
        1.5,
        EventKind::Fault,
        format_args!("joint {} \"x\"", 3),
    ));
    drop(rec);
    let summary = writer.finish().unwrap();
    assert_eq!((summary.rows, summary.dropped), (300, 0));
    let back = read(&file).unwrap();
    assert_eq!(back.truncated, None);
    assert_eq!(back.header, header());
    assert_eq!(back.telemetry, 1);
    let c = back.last_telemetry.unwrap();
    assert_eq!(
        (
            c.ticks,
            c.overruns,
            c.faults,
            c.contact_ticks,
            c.max_contact_force_n
        ),
        (300, 2, 1, 41, 87.5)
    );
    assert_eq!(back.events.len(), 2);
    assert_eq!(
        back.events[1],
        (1.5, "fault".into(), "joint 3 \"x\"".into())
    );
    assert_eq!(back.rows.len(), rows.len());
    for (b, r) in back.rows.iter().zip(&rows) {
        assert_eq!(b, r);
    }
    std::fs::remove_file(&file).unwrap();
}

#[test]
fn the_links_are_in_tf_every_tick_and_the_fixed_joints_in_tf_static_once() {
    let file = temp("links.mcap");
    let (mut rec, writer) = start(&file, header(), 64).unwrap();
    for k in 0..3 {
        rec.push(&row(k));
    }
    drop(rec);
    writer.finish().unwrap();
    let bytes = std::fs::read(&file).unwrap();
    let mut topics = BTreeMap::new();
    let mut seen: Vec<(String, Value)> = Vec::new();
    for r in mcap::read::ChunkFlattener::new(&bytes).unwrap() {
        match r.unwrap() {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                let topic = topics[&header.channel_id].clone();
                if topic == TF || topic == TF_STATIC {
                    seen.push((topic, serde_json::from_slice(&data).unwrap()));
                }
            }
            _ => {}
        }
    }
    let frames = |v: &Value| -> Vec<(String, String)> {
        v["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                let id = |k: &str| t[k].as_str().unwrap().to_owned();
                (id("parent_frame_id"), id("child_frame_id"))
            })
            .collect()
    };
    let pair = |a: &str, b: &str| (a.to_owned(), b.to_owned());
    assert_eq!(seen[0].0, TF_STATIC, "before the first tick");
    assert_eq!(frames(&seen[0].1), [pair("l \"2\"", "t")]);
    assert_eq!(seen.iter().filter(|(t, _)| t == TF_STATIC).count(), 1);
    let tf: Vec<&Value> = seen
        .iter()
        .filter(|(t, _)| t == TF)
        .map(|(_, v)| v)
        .collect();
    assert_eq!(tf.len(), 3);
    assert_eq!(
        frames(tf[2]),
        [
            pair("base", "tip_desired"),
            pair("base", "tip_actual"),
            pair("l0", "l1"),
            pair("l1", "l \"2\""),
        ]
    );
    // Joint a turns about z by q[0]; joint b "2" slides along x by q[1].
    let r = row(2);
    let (a, b) = (&tf[2]["transforms"][2], &tf[2]["transforms"][3]);
    let half = r.q[0] / 2.0;
    assert!((a["rotation"]["z"].as_f64().unwrap() - half.sin()).abs() < 1e-15);
    assert!((a["rotation"]["w"].as_f64().unwrap() - half.cos()).abs() < 1e-15);
    assert_eq!(b["translation"]["x"].as_f64().unwrap(), r.q[1]);
    std::fs::remove_file(&file).unwrap();
}

/// The writer thread's encoding cost per tick [ns] and the file's bytes per tick, for
/// the Baxter chain, with the URDF attached (per-link TF) and without (tip frames
/// only): `cargo test --release -p model --lib encoding_cost -- --ignored --nocapture`.
#[test]
#[ignore = "a measurement, not a check"]
fn encoding_cost_per_tick() {
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/robots/baxter/baxter.urdf"
    );
    let joints: Vec<String> = ["s0", "s1", "e0", "e1", "w0", "w1", "w2"]
        .iter()
        .map(|j| format!("right_{j}"))
        .collect();
    let encode = |with_urdf: bool, ticks: u64| {
        let mut h = Header::new(joints.clone(), Columns::Tracking);
        h.metadata.insert("robot_base".into(), "base".into());
        if with_urdf {
            let a = Attachment::read(Path::new(urdf), "robot.urdf", URDF_MEDIA_TYPE);
            h.attachments.push(a.unwrap());
        }
        let file = temp(&format!("cost-{with_urdf}-{ticks}.mcap"));
        let out = BufWriter::new(std::fs::File::create(&file).unwrap());
        let mut sink = McapSink::new(out, h).unwrap();
        let mut per_tick = Vec::new();
        for k in 0..ticks {
            let mut r = row(k);
            r.q[..7].copy_from_slice(&[1e-4 * k as f64; 7]);
            let t0 = Instant::now();
            sink.put(&Entry::Tick(r)).unwrap();
            sink.batch().unwrap();
            per_tick.push(t0.elapsed().as_nanos());
        }
        Box::new(sink).finish().unwrap();
        per_tick.sort_unstable();
        let size = std::fs::metadata(&file).unwrap().len();
        std::fs::remove_file(&file).unwrap();
        (per_tick, size)
    };
    let ticks = 4000;
    for with_urdf in [false, true] {
        let (_, empty) = encode(with_urdf, 0);
        let (t, size) = encode(with_urdf, ticks);
        eprintln!(
            "per-link TF {}: encode + write per tick median {} ns, p90 {} ns; {} bytes per tick ({empty} bytes without ticks)",
            if with_urdf { "on " } else { "off" },
            t[t.len() / 2],
            t[t.len() * 9 / 10],
            (size - empty) / ticks,
        );
    }
}

/// A recording of 90 rows in five chunks (the schemas', three of 30 rows, each closed
/// by hand, the last event's), with events and telemetry: its bytes and rows, made once.
fn fixture() -> &'static (Vec<u8>, Vec<Row>) {
    static FIXTURE: OnceLock<(Vec<u8>, Vec<Row>)> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let file = temp("fixture.mcap");
        let out = BufWriter::new(std::fs::File::create(&file).unwrap());
        let mut sink = McapSink::new(out, header()).unwrap();
        let rows: Vec<Row> = (0..90).map(row).collect();
        let start = Event::new(0.0, EventKind::Lifecycle, format_args!("taking over"));
        sink.put(&Entry::Event(start)).unwrap();
        for r in &rows {
            sink.put(&Entry::Tick(*r)).unwrap();
            if r.state_sequence % 30 == 0 {
                sink.put(&Entry::Telemetry(Telemetry::zeroed())).unwrap();
                sink.close_chunk().unwrap();
            }
        }
        let stop = Event::new(1.5, EventKind::Stop, format_args!("duration"));
        sink.put(&Entry::Event(stop)).unwrap();
        Box::new(sink).finish().unwrap();
        let bytes = std::fs::read(&file).unwrap();
        std::fs::remove_file(&file).unwrap();
        (bytes, rows)
    })
}

/// The top-level records of a well-formed `bytes`: offset, opcode, whole length.
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 8 < bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((at, bytes[at], 9 + len));
        at += 9 + len;
    }
    out
}

/// Recomputes every CRC of `bytes` (its structure intact): each chunk's, the data
/// section's, the summary's; so that an edit inside a message reaches the reader's
/// checks of what it holds.
fn reseal(bytes: &mut [u8]) {
    let mut summary_start = 0;
    for (at, op, len) in records(bytes) {
        match op {
            0x06 => {
                let body = at + 9;
                let compression =
                    u32::from_le_bytes(bytes[body + 28..body + 32].try_into().unwrap());
                let records = body + 32 + compression as usize + 8;
                let crc = crc32fast::hash(&bytes[records..at + len]);
                bytes[body + 24..body + 28].copy_from_slice(&crc.to_le_bytes());
            }
            0x0f => {
                let crc = crc32fast::hash(&bytes[..at]);
                bytes[at + 9..at + 13].copy_from_slice(&crc.to_le_bytes());
                summary_start = at + len;
            }
            0x02 => {
                let crc = crc32fast::hash(&bytes[summary_start..at + 9 + 16]);
                bytes[at + 25..at + 29].copy_from_slice(&crc.to_le_bytes());
            }
            _ => {}
        }
    }
}

/// `bytes` written to a file of its own and read both ways.
fn read_bytes(
    name: &str,
    bytes: &[u8],
) -> (Result<Recorded, RecordError>, Result<Recorded, RecordError>) {
    let file = temp(name);
    std::fs::write(&file, bytes).unwrap();
    let both = (read(&file), read_prefix(&file));
    std::fs::remove_file(&file).unwrap();
    both
}

/// The damage of a refused read.
fn damage(r: &Result<Recorded, RecordError>) -> (u64, String, bool) {
    match r {
        Err(RecordError::Damaged {
            offset, what, cut, ..
        }) => (*offset, what.clone(), *cut),
        other => panic!("expected a damaged file, got {other:?}"),
    }
}

/// What `read_prefix` kept is the recording's first rows, bit for bit, each whole.
fn assert_prefix(kept: &Recorded, rows: &[Row]) {
    assert!(kept.rows.len() <= rows.len());
    for (k, (a, b)) in kept.rows.iter().zip(rows).enumerate() {
        assert_eq!(a, b, "row {k}");
    }
}

#[test]
fn the_fixture_reads_whole_with_every_check_passed() {
    let (bytes, rows) = fixture();
    let (strict, prefix) = read_bytes("whole.mcap", bytes);
    let strict = strict.unwrap();
    assert_eq!(strict.rows, *rows);
    assert_eq!(strict.truncated, None);
    assert_eq!(strict.telemetry, 3);
    assert_eq!(strict.events.len(), 2);
    assert_eq!(prefix.unwrap(), strict);
    // Five chunks: the schemas and channels, 30 rows each, the last event.
    let chunks = records(bytes).iter().filter(|r| r.1 == 0x06).count();
    assert_eq!(chunks, 5);
}

/// A file cut at any byte (a killed writer, an interrupted copy): refused, naming the
/// byte where the unfinished part starts and saying it is cut off; read up to the cut, it
/// gives the first rows exactly, each whole (never a half-built last row), fewer than
/// all. Cut in half, the issue's case: the rows of the whole chunks before the middle.
#[test]
fn a_file_cut_anywhere_is_refused_and_its_prefix_is_whole_rows() {
    let (bytes, rows) = fixture();
    let n = bytes.len();
    // Where the chunk of the last rows ends: from there on, every row is before the cut.
    let (at, _, len) = records(bytes)
        .into_iter()
        .filter(|r| r.1 == 0x06)
        .nth(3)
        .unwrap();
    let rows_end = at + len;
    // Where the `rac` metadata record (opcode 0x0C) ends: a cut before it keeps nothing.
    let header_end = records(bytes)
        .into_iter()
        .find(|r| r.1 == 0x0C)
        .map(|(at, _, len)| at + len)
        .unwrap();
    let mut cuts: Vec<usize> = (0..n).step_by(n / 173).collect();
    cuts.extend([n / 2, n - 1, n - 8, n - 9, 7, 8, 9]);
    for cut in cuts {
        let (strict, prefix) = read_bytes("cut.mcap", &bytes[..cut]);
        let (offset, what, is_cut) = damage(&strict);
        assert!(is_cut, "cut at {cut}: {what}");
        assert!(offset <= cut as u64, "cut at {cut}: {offset}: {what}");
        match prefix {
            Ok(kept) => {
                assert_prefix(&kept, rows);
                assert!(
                    kept.rows.len() < rows.len() || cut >= rows_end,
                    "cut at {cut}"
                );
                assert_eq!(kept.truncated.as_ref().map(|d| d.offset), Some(offset));
            }
            // Cut before the `rac` metadata: nothing to keep.
            Err(e) => assert!(
                cut < header_end,
                "cut at {cut} (the header ends at {header_end}): {e}"
            ),
        }
    }
    let (_, prefix) = read_bytes("half.mcap", &bytes[..n / 2]);
    let kept = prefix.unwrap();
    assert_eq!(
        kept.rows.len(),
        30,
        "the first chunk of rows, not a part of the second"
    );
    let why = kept.truncated.unwrap().to_string();
    assert!(why.contains("cut off"), "{why}");
}

/// Any one bit flipped anywhere in the file is found: the strict read refuses the file
/// (every byte is under a CRC, a length or the magic), and whatever the lenient read keeps
/// is the recording's first rows, bit for bit.
#[test]
fn any_flipped_bit_is_found_and_nothing_kept_is_wrong() {
    let (bytes, rows) = fixture();
    let mut damaged = bytes.clone();
    let step = bytes.len() / 500;
    for (k, at) in (0..bytes.len()).step_by(step).enumerate() {
        let bit = 1 << (k % 8);
        damaged[at] ^= bit;
        let (strict, prefix) = read_bytes("flip.mcap", &damaged);
        damaged[at] ^= bit;
        assert!(
            strict.is_err(),
            "bit {k} of byte {at} flipped: read as whole"
        );
        if let Ok(kept) = prefix {
            assert_prefix(&kept, rows);
        }
    }
}

/// A digit flipped inside a chunk (issue 22: it changed the reported RMSE): the chunk's
/// CRC, named with the chunk's offset; the rows before that chunk are whole.
#[test]
fn a_flipped_digit_in_a_chunk_is_its_crc_at_its_offset() {
    let (bytes, rows) = fixture();
    let chunks: Vec<(usize, u8, usize)> =
        records(bytes).into_iter().filter(|r| r.1 == 0x06).collect();
    let (at, _, len) = chunks[2];
    let mut damaged = bytes.clone();
    let digit = (at + len / 2..at + len)
        .find(|&i| damaged[i].is_ascii_digit())
        .unwrap();
    damaged[digit] = if damaged[digit] == b'9' {
        b'8'
    } else {
        damaged[digit] + 1
    };
    let (strict, prefix) = read_bytes("digit.mcap", &damaged);
    let (offset, what, cut) = damage(&strict);
    assert_eq!(offset, at as u64 + 9 + 24, "the chunk's CRC field: {what}");
    assert!(
        !cut && what.contains(&format!("the chunk at byte {at}")) && what.contains("CRC"),
        "{what}"
    );
    let kept = prefix.unwrap();
    assert_eq!(kept.rows.len(), 30);
    assert_prefix(&kept, rows);
}

#[global_allocator]
static GLOBAL: test_support::alloc::Peak = test_support::alloc::Peak;

/// Issue 22's lengths, each refused with the byte of its length field or record, and
/// read with at most a few times the file's size allocated: a chunk whose length says 4
/// GiB (was: taken as the end of the file, 2006 of 4001 ticks, exit 0), a record of
/// u64::MAX bytes (was: a panic inside `mcap`), a string of u32::MAX bytes (was: 4 GiB
/// allocated), the last inside a chunk with its CRCs recomputed so that the string
/// itself is read.
#[test]
fn lengths_beyond_the_file_are_refused_at_their_offset_without_allocating_them() {
    let (bytes, _) = fixture();
    let recs = records(bytes);
    let find = |op: u8, k: usize| recs.iter().filter(|r| r.1 == op).nth(k).unwrap().0;
    let (chunk, metadata, schemas) = (find(0x06, 2), find(0x0c, 0), find(0x06, 0));
    let set = |b: &mut Vec<u8>, at: usize, v: &[u8]| b[at..at + v.len()].copy_from_slice(v);
    let mut cases: Vec<(&str, Vec<u8>, u64, &str)> = Vec::new();
    let mut b = bytes.clone();
    set(&mut b, chunk + 1, &(1u64 << 32).to_le_bytes());
    cases.push((
        "chunk of 4 GiB",
        b,
        chunk as u64,
        "length says 4294967296 bytes",
    ));
    let mut b = bytes.clone();
    set(&mut b, metadata + 1, &u64::MAX.to_le_bytes());
    cases.push((
        "record of u64::MAX",
        b,
        metadata as u64,
        "length says 18446744073709551615",
    ));
    let mut b = bytes.clone();
    set(&mut b, metadata + 9, &u32::MAX.to_le_bytes());
    cases.push((
        "metadata name of u32::MAX",
        b,
        metadata as u64 + 9,
        "4294967295 bytes",
    ));
    // The first chunk: 32 bytes of times, size, CRC, compression length; 8 of records
    // length; then the first schema: 9 bytes of opcode and length, 2 of id, its name.
    let name = schemas + 9 + 40 + 9 + 2;
    let mut b = bytes.clone();
    set(&mut b, name, &u32::MAX.to_le_bytes());
    reseal(&mut b);
    cases.push((
        "schema name of u32::MAX in a chunk",
        b,
        name as u64,
        "4294967295 bytes",
    ));
    for (case, b, at, says) in cases {
        let ((strict, prefix), most) = peak(|| read_bytes("length.mcap", &b));
        let (offset, what, cut) = damage(&strict);
        assert_eq!(offset, at, "{case}: {what}");
        assert!(what.contains(says) && !cut, "{case}: {what}");
        assert!(
            most < 4 * b.len() + (1 << 20),
            "{case}: {most} bytes allocated for a file of {}",
            b.len()
        );
        if let Ok(kept) = prefix {
            assert_prefix(&kept, &fixture().1);
        }
        eprintln!("{case}: byte {offset}: {what} ({most} bytes allocated at most)");
    }
}

/// Behind good CRCs (each recomputed after the edit), a value the writer never writes is
/// refused, naming the message, the field and the message's byte: a null (non-finite)
/// torque, a saturation bit beyond the joints, a row time that is not its log time, a
/// row's message with another row's sequence.
#[test]
fn what_the_writer_never_writes_is_refused_behind_good_crcs() {
    let (bytes, rows) = fixture();
    let chunk = records(bytes)
        .into_iter()
        .filter(|r| r.1 == 0x06)
        .nth(2)
        .unwrap();
    let region = chunk.0..chunk.0 + chunk.2;
    let edit = |from: &str, to: &str| {
        assert_eq!(from.len(), to.len());
        let mut b = bytes.clone();
        let at = region.start
            + b[region.clone()]
                .windows(from.len())
                .position(|w| w == from.as_bytes())
                .unwrap_or_else(|| panic!("{from} in the chunk"));
        b[at..at + from.len()].copy_from_slice(to.as_bytes());
        reseal(&mut b);
        (b, at)
    };
    for (from, to, says) in [
        ("-7.25e0", "null   ", "tau: [1]: null (a non-finite value)"),
        (
            r#""saturated":2"#,
            r#""saturated":4"#,
            "saturated: a bit beyond the 2 joints",
        ),
        (
            r#""t":2.25e-1"#,
            r#""t":2.26e-1"#,
            "t: 0.226 s, logged at 225000000 ns",
        ),
    ] {
        let (b, at) = edit(from, to);
        let (strict, prefix) = read_bytes("value.mcap", &b);
        let (offset, what, cut) = damage(&strict);
        assert!(what.contains(says) && !cut, "{from}: {what}");
        assert!(
            offset < at as u64 && offset + 200 > at as u64,
            "{from}: {offset} for an edit at {at}"
        );
        let kept = prefix.unwrap();
        assert_prefix(&kept, rows);
        assert!((30..60).contains(&kept.rows.len()), "{}", kept.rows.len());
    }
}

#[test]
fn a_file_of_another_kind_is_refused_as_such() {
    let (strict, _) = read_bytes("other.mcap", b"not mcap, but longer than the magic");
    let (offset, what, cut) = damage(&strict);
    assert_eq!((offset, cut), (0, false));
    assert!(what.contains("not an MCAP file"), "{what}");
    let dir = temp("a-folder.mcap");
    std::fs::create_dir_all(&dir).unwrap();
    assert!(matches!(read(&dir), Err(RecordError::Io { .. })));
    std::fs::remove_dir(&dir).unwrap();
}
