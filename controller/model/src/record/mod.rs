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

mod live;
pub mod mcap;
mod tf;

pub use live::{Event, EventKind, RecordSummary, RecordWriter, Recording, start};

use protocol::MAX_JOINTS;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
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

const POSE: [&str; 7] = ["px", "py", "pz", "qw", "qx", "qy", "qz"];
const POSE_ERROR: [&str; 6] = [
    "pos_err_x",
    "pos_err_y",
    "pos_err_z",
    "orient_err_x",
    "orient_err_y",
    "orient_err_z",
];
const VELOCITY_ERROR: [&str; 6] = ["wx", "wy", "wz", "vx", "vy", "vz"];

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

    /// The CSV header line (without the newline).
    #[must_use]
    pub fn line(&self) -> String {
        let mut names = vec!["t".to_owned(), "state_sequence".to_owned()];
        if self.columns == Columns::Tracking {
            for pose in ["desired", "actual"] {
                names.extend(POSE.iter().map(|c| format!("{pose}_{c}")));
            }
            names.extend(POSE_ERROR.iter().map(|c| (*c).to_owned()));
            names.extend(VELOCITY_ERROR.iter().map(|c| format!("vel_err_{c}")));
        }
        for prefix in ["q", "qd", "tau"] {
            names.extend(self.joints.iter().map(|j| format!("{prefix}_{j}")));
        }
        names.push("saturated".into());
        names.join(",")
    }

    /// Appends one row as a CSV line (with the newline) to `out`.
    pub fn encode(&self, row: &Row, out: &mut String) {
        let n = self.joints.len();
        let _ = write!(out, "{:e},{}", row.t, row.state_sequence);
        let mut put = |values: &[f64]| {
            for v in values {
                let _ = write!(out, ",{v:e}");
            }
        };
        if self.columns == Columns::Tracking {
            put(&row.desired);
            put(&row.actual);
            put(&row.pose_error);
            put(&row.velocity_error);
        }
        put(&row.q[..n]);
        put(&row.qd[..n]);
        put(&row.tau[..n]);
        let _ = writeln!(out, ",{}", row.saturated);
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

/// Writes `rows` to `file` at once (an in-process run's series).
///
/// # Errors
/// [`RecordError::Io`] naming the file.
pub fn write_csv(file: &Path, header: &Header, rows: &[Row]) -> Result<(), RecordError> {
    header.check()?;
    let io = |e: std::io::Error| RecordError::Io {
        file: file.to_owned(),
        reason: e.to_string(),
    };
    let mut out = BufWriter::new(std::fs::File::create(file).map_err(io)?);
    let mut line = header.line();
    line.push('\n');
    for row in rows {
        out.write_all(line.as_bytes()).map_err(io)?;
        line.clear();
        header.encode(row, &mut line);
    }
    out.write_all(line.as_bytes()).map_err(io)?;
    out.flush().map_err(io)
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

/// Reads a CSV time series this module wrote.
///
/// # Errors
/// [`RecordError`] naming the file and the line.
pub fn read_csv(file: &Path) -> Result<(Header, Vec<Row>), RecordError> {
    let text = crate::check::read_text(file).map_err(|e| RecordError::Io {
        file: file.to_owned(),
        reason: e.to_string(),
    })?;
    let bad = |line: usize, reason: String| RecordError::Format {
        file: file.to_owned(),
        line,
        reason,
    };
    let mut lines = text.lines();
    let first = lines
        .next()
        .ok_or_else(|| bad(1, "empty file, expected a header".into()))?;
    let names: Vec<&str> = first.split(',').collect();
    let columns = if names.contains(&"desired_px") {
        Columns::Tracking
    } else {
        Columns::Joints
    };
    let joints: Vec<String> = names
        .iter()
        .filter_map(|n| n.strip_prefix("q_"))
        .map(str::to_owned)
        .collect();
    let header = Header::new(joints, columns);
    if header.line() != first {
        return Err(bad(1, format!("expected the header {:?}", header.line())));
    }
    header.check().map_err(|e| bad(1, e.to_string()))?;
    let n = header.joints.len();
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let number = i + 2;
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != names.len() {
            return Err(bad(
                number,
                format!("expected {} fields, got {}", names.len(), fields.len()),
            ));
        }
        let float = |k: usize| {
            fields[k].parse::<f64>().map_err(|_| {
                bad(
                    number,
                    format!("{}: not a number: {:?}", names[k], fields[k]),
                )
            })
        };
        let mut row = Row::ZERO;
        row.t = float(0)?;
        row.state_sequence = fields[1]
            .parse()
            .map_err(|_| bad(number, format!("state_sequence: {:?}", fields[1])))?;
        let mut k = 2;
        let mut take = |dst: &mut [f64]| -> Result<(), RecordError> {
            for v in dst {
                *v = float(k)?;
                k += 1;
            }
            Ok(())
        };
        if columns == Columns::Tracking {
            take(&mut row.desired)?;
            take(&mut row.actual)?;
            take(&mut row.pose_error)?;
            take(&mut row.velocity_error)?;
        }
        take(&mut row.q[..n])?;
        take(&mut row.qd[..n])?;
        take(&mut row.tau[..n])?;
        row.saturated = fields[fields.len() - 1]
            .parse()
            .map_err(|_| bad(number, format!("saturated: {:?}", fields[fields.len() - 1])))?;
        rows.push(row);
    }
    Ok((header, rows))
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
        std::env::temp_dir().join(format!("model-record-{}-{name}", std::process::id()))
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
