//! The time series of a run (std): one [`Row`] per control tick (or per published state,
//! for a plant), with the run's events and telemetry; one writer and one reader per
//! format, so that what the daemon, a plant or the in-process simulation records,
//! `rac report` and `rac replay` read.
//!
//! Live, nothing of it is in the hot path: the loop hands each fixed-size entry (a
//! [`Row`], an [`Event`], a telemetry sample) to a [`Recording`], a preallocated
//! wait-free single-producer queue, and never waits; a writer thread ([`RecordWriter`])
//! encodes and writes them. A full queue drops the entry and counts it (never silently);
//! a write failure (a full disk) is kept and reported by [`RecordWriter::finish`], so a
//! run cannot end as a success with a truncated file. The file is created at start, so a
//! path that cannot be written is refused before the run begins.
//!
//! Two formats, chosen by the file's extension: `.mcap` ([`mcap`], every channel: what
//! Foxglove and PlotJuggler open), anything else CSV (the rows only). CSV: a header
//! naming every column, then one line per row; numbers as Rust's `{:e}` (the shortest
//! text that parses back to the same `f64`). Columns, in order:
//!
//! | group | columns |
//! |---|---|
//! | always | `t` [s], `state_sequence` |
//! | [`Columns::Tracking`] | `desired_px…pz` [m], `desired_qw…qz`, `actual_…` likewise, `pos_err_x…z` [m], `orient_err_x…z` [rad, rotation vector], `vel_err_wx…wz` [rad/s], `vel_err_vx…vz` [m/s] |
//! | always | `q_<joint>`…, `qd_<joint>`…, `tau_<joint>`… (rad or m, rad/s or m/s, N·m or N), `saturated` (bit i: joint i's torque clamped) |

mod csv;
mod entry;
pub mod goals;
mod json;
mod live;
pub mod mcap;
mod tf;

pub use csv::{read_csv, write_csv};
pub use entry::{EVENT_TEXT, Event, EventKind};
pub use goals::{Applied, GoalRecording};
pub use live::{RecordSummary, RecordWriter, Recording, start, start_with_goals};

use protocol::MAX_JOINTS;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One tick of a run. Joint arrays hold `joint_count` valid entries (then 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Time [s].
    pub t: f64,
    /// `sequence` of the joint state this row is about (0 in-process).
    pub state_sequence: u64,
    /// Desired tip pose: position [m] and orientation quaternion (w, x, y, z), base frame.
    pub desired: [f64; 7],
    /// Actual tip pose, likewise.
    pub actual: [f64; 7],
    /// Pose error: p_d − p_c [m], then the rotation vector of q_d·q_c* [rad].
    pub pose_error: [f64; 6],
    /// Velocity error at the tip point: ω_d − ω_c [rad/s], then ṗ_d − ṗ_c [m/s].
    pub velocity_error: [f64; 6],
    /// Joint positions [rad or m].
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities [rad/s or m/s].
    pub qd: [f64; MAX_JOINTS],
    /// Joint torques [N·m or N]: commanded (controller) or applied (plant).
    pub tau: [f64; MAX_JOINTS],
    /// Bit i set when joint i's torque was saturated.
    pub saturated: u32,
    /// Desired tip-point twist: ω_d [rad/s], then ṗ_d [m/s], base frame (MCAP only).
    pub desired_twist: [f64; 6],
    /// Measured tip-point twist, likewise: ω_c, ṗ_c (MCAP only).
    pub actual_twist: [f64; 6],
    /// The tick's loop timings [ns] in `protocol::controller_to_monitor::Metric::ALL`'s
    /// order: wake-up lateness, compute, state age, state → torque (MCAP only; 0 where
    /// not measured).
    pub times_ns: [u64; 4],
    /// The arm touched something during the period the row's state ends (the state's
    /// `StatusFlags::CONTACT`; MCAP only).
    pub contact: bool,
    /// With `contact`: the largest contact force on the arm over that period [N] (the
    /// state's `contact_force`), else 0 (MCAP only).
    pub contact_force: f64,
}

impl Row {
    /// All zero.
    pub const ZERO: Self = Self {
        t: 0.0,
        state_sequence: 0,
        desired: [0.0; 7],
        actual: [0.0; 7],
        pose_error: [0.0; 6],
        velocity_error: [0.0; 6],
        q: [0.0; MAX_JOINTS],
        qd: [0.0; MAX_JOINTS],
        tau: [0.0; MAX_JOINTS],
        saturated: 0,
        desired_twist: [0.0; 6],
        actual_twist: [0.0; 6],
        times_ns: [0; 4],
        contact: false,
        contact_force: 0.0,
    };

    /// ‖p_d − p_c‖ [m].
    #[must_use]
    pub fn position_error(&self) -> f64 {
        let [x, y, z, ..] = self.pose_error;
        (x * x + y * y + z * z).sqrt()
    }

    /// The orientation error angle [rad] (the rotation vector's norm).
    #[must_use]
    pub fn orientation_error(&self) -> f64 {
        let [.., x, y, z] = self.pose_error;
        (x * x + y * y + z * z).sqrt()
    }
}

/// Which column groups a file has (the module docs list them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Columns {
    /// Time, sequence and the joints: what a plant knows.
    Joints,
    /// Everything: what a controller knows.
    Tracking,
}

/// What a file holds besides its rows.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    /// Joint names, base → tip (at most [`MAX_JOINTS`]).
    pub joints: Vec<String>,
    /// The column groups.
    pub columns: Columns,
    /// About the run (MCAP: the `rac` metadata record), e.g. `scenario` (its path),
    /// `law`, `timing`, `period_s`, `source`.
    pub metadata: BTreeMap<String, String>,
    /// Files kept with the run (MCAP attachments): the robot's URDF, the scenario.
    pub attachments: Vec<Attachment>,
}

/// A file kept with a recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// Its name (the file's name, or a role such as `scenario.toml`).
    pub name: String,
    /// Its media type (`application/xml`, `application/toml`).
    pub media_type: String,
    /// Its bytes.
    pub data: Vec<u8>,
}

impl Attachment {
    /// Reads `file` as the attachment `name`.
    ///
    /// # Errors
    /// [`RecordError::Io`] naming the file.
    pub fn read(file: &Path, name: &str, media_type: &str) -> Result<Self, RecordError> {
        let data = std::fs::read(file).map_err(|e| RecordError::Io {
            file: file.to_owned(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data,
        })
    }
}

/// Where and why a recording could not be read to its end.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Damage {
    /// The byte offset in the file of the record or field that is wrong (of a cut file:
    /// where the unfinished record, or the missing one, starts).
    pub offset: u64,
    /// What is wrong.
    pub what: String,
    /// True if the file ends early (a killed process, an interrupted copy); false if it
    /// holds bytes the writer did not write.
    pub cut: bool,
}

impl Damage {
    pub(crate) fn cut(offset: u64, what: String) -> Self {
        Self {
            offset,
            what,
            cut: true,
        }
    }

    pub(crate) fn corrupt(offset: u64, what: String) -> Self {
        Self {
            offset,
            what,
            cut: false,
        }
    }
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "byte {}: {}", self.offset, self.what)
    }
}

/// A time series that cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file cannot be created or written (a missing folder, no permission, a full
    /// disk).
    #[error("{file}: {reason}")]
    Io {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// The file is not a time series of this format.
    #[error("{file}: line {line}: {reason}")]
    Format {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// What was expected.
        reason: String,
    },
    /// The file is not an MCAP recording of this project, or a message is not what its
    /// topic holds.
    #[error("{file}: {reason}")]
    Mcap {
        /// The file.
        file: PathBuf,
        /// What is wrong, naming the topic, the message and the field.
        reason: String,
    },
    /// The recording is cut off or damaged at `offset` (MCAP: every length, CRC, index and
    /// message checked; CSV: a last line without its newline).
    #[error("{file}: byte {offset}: {what}{}", whole_hint(*whole_rows))]
    Damaged {
        /// The file.
        file: PathBuf,
        /// Where: the byte offset of the record or field that is wrong.
        offset: u64,
        /// What is wrong.
        what: String,
        /// True if the file ends early rather than holding damaged bytes.
        cut: bool,
        /// The whole rows before it (what reading up to the damage would give).
        whole_rows: usize,
    },
    /// More joint names than a row holds.
    #[error("{count} joints: a row holds at most {MAX_JOINTS}")]
    TooManyJoints {
        /// Joints given.
        count: usize,
    },
    /// The writer thread could not be started or panicked.
    #[error("the record writer thread failed")]
    Thread,
}

/// What a damaged file still gives, for its error message.
fn whole_hint(rows: usize) -> String {
    if rows == 0 {
        String::new()
    } else {
        format!(
            "; the {rows} whole rows before it can be read on their own (`rac report --from` and `rac replay` with `--allow-truncated`)"
        )
    }
}

impl Header {
    /// A header without metadata or attachments.
    #[must_use]
    pub fn new(joints: Vec<String>, columns: Columns) -> Self {
        Self {
            joints,
            columns,
            metadata: BTreeMap::new(),
            attachments: Vec::new(),
        }
    }

    pub(crate) fn check(&self) -> Result<(), RecordError> {
        if self.joints.len() > MAX_JOINTS {
            return Err(RecordError::TooManyJoints {
                count: self.joints.len(),
            });
        }
        Ok(())
    }
}

/// True if `file` names an MCAP recording (its extension is `mcap`), else CSV.
#[must_use]
pub fn is_mcap(file: &Path) -> bool {
    file.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// Reads a recording of either format (by [`is_mcap`]): its header and rows.
///
/// # Errors
/// [`RecordError`] naming the file.
pub fn read(file: &Path) -> Result<(Header, Vec<Row>), RecordError> {
    if is_mcap(file) {
        let r = mcap::read(file)?;
        Ok((r.header, r.rows))
    } else {
        read_csv(file)
    }
}

/// Reads a recording of either format up to its first damage: its header, the whole rows
/// before the damage, and where and why reading stopped (`None`: the file is whole). See
/// [`mcap::read_prefix`]; a CSV whose last line has no newline (cut off) loses that line.
///
/// # Errors
/// [`RecordError`] naming the file, for what leaves nothing to read.
pub fn read_prefix(file: &Path) -> Result<(Header, Vec<Row>, Option<Damage>), RecordError> {
    if is_mcap(file) {
        let r = mcap::read_prefix(file)?;
        Ok((r.header, r.rows, r.truncated))
    } else {
        csv::read_csv_prefix(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn header(columns: Columns) -> Header {
        Header::new(vec!["a".into(), "b".into()], columns)
    }

    fn row(k: u64) -> Row {
        let mut r = Row::ZERO;
        r.t = k as f64 * 0.005;
        r.state_sequence = k + 1;
        r.q[0] = 0.1 + 0.2;
        r.qd[1] = -1.0 / 3.0;
        r.tau[0] = f64::from(k as u32) * 1e-300;
        r.desired = [1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0];
        r.pose_error[5] = 1e-17;
        r.saturated = 0b10;
        r
    }

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("record-{}-{name}", std::process::id()))
    }

    #[test]
    fn both_column_sets_round_trip_exactly() {
        for columns in [Columns::Joints, Columns::Tracking] {
            let file = temp(&format!("{columns:?}.csv"));
            let rows: Vec<Row> = (0..5).map(row).collect();
            write_csv(&file, &header(columns), &rows).unwrap();
            let (h, back) = read_csv(&file).unwrap();
            assert_eq!(h, header(columns));
            if columns == Columns::Tracking {
                assert_eq!(back, rows);
            } else {
                for (b, r) in back.iter().zip(&rows) {
                    assert_eq!(
                        (b.t, b.q, b.qd, b.tau, b.saturated),
                        (r.t, r.q, r.qd, r.tau, r.saturated)
                    );
                }
            }
            std::fs::remove_file(&file).unwrap();
        }
    }

    #[test]
    fn a_live_recording_writes_every_row_in_order_and_counts_what_it_drops() {
        let file = temp("live.csv");
        let (mut rec, writer) = start(&file, header(Columns::Tracking), 4).unwrap();
        for k in 0..1000 {
            rec.push(&row(k));
            if k % 3 == 0 {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        drop(rec);
        let summary = writer.finish().unwrap();
        let (_, back) = read_csv(&file).unwrap();
        assert_eq!(back.len() as u64, summary.rows);
        assert_eq!(summary.rows + summary.dropped, 1000);
        assert!(
            back.windows(2)
                .all(|w| w[0].state_sequence < w[1].state_sequence)
        );
        std::fs::remove_file(&file).unwrap();
    }

    #[test]
    fn a_full_disk_and_a_missing_folder_are_errors_not_silence() {
        let missing = temp("no/such/folder.csv");
        assert!(matches!(
            start(&missing, header(Columns::Joints), 4),
            Err(RecordError::Io { .. })
        ));
        let (mut rec, writer) = start(Path::new("/dev/full"), header(Columns::Joints), 64).unwrap();
        for k in 0..10_000 {
            rec.push(&row(k));
        }
        std::thread::sleep(Duration::from_millis(50));
        drop(rec);
        assert!(writer.finish().is_err(), "writing to /dev/full must fail");
    }

    /// A CSV cut inside its last line (a killed writer) is refused, naming the line and
    /// its byte; read up to the cut, that line is left out, never half-read as a row.
    #[test]
    fn a_csv_cut_inside_a_line_is_refused_and_its_prefix_is_whole_lines() {
        let file = temp("cut.csv");
        let rows: Vec<Row> = (0..5).map(row).collect();
        write_csv(&file, &header(Columns::Tracking), &rows).unwrap();
        let text = std::fs::read(&file).unwrap();
        let last = text[..text.len() - 1]
            .iter()
            .rposition(|&b| b == b'\n')
            .unwrap()
            + 1;
        std::fs::write(&file, &text[..text.len() - 5]).unwrap();
        match read(&file) {
            Err(RecordError::Damaged {
                offset,
                cut: true,
                whole_rows: 4,
                what,
                ..
            }) => {
                assert_eq!(offset, last as u64);
                assert!(what.contains("line 6"), "{what}");
            }
            other => panic!("{other:?}"),
        }
        let (_, kept, cut) = read_prefix(&file).unwrap();
        assert_eq!(kept, rows[..4]);
        assert!(cut.unwrap().cut);
        std::fs::remove_file(&file).unwrap();
    }

    #[test]
    fn a_file_of_another_format_is_refused_with_its_line() {
        let file = temp("bad.csv");
        std::fs::write(&file, "t,x\n1,2\n").unwrap();
        let e = read_csv(&file).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        write_csv(&file, &header(Columns::Joints), &[row(0)]).unwrap();
        let mut text = std::fs::read_to_string(&file).unwrap();
        text.push_str("1,2,3\n");
        std::fs::write(&file, text).unwrap();
        let e = read_csv(&file).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("fields"), "{e}");
        std::fs::remove_file(&file).unwrap();
    }
}
