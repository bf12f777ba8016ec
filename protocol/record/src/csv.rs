//! The CSV format: a header naming every column, then one line per row (events and
//! telemetry have no column). The columns are listed in the crate's documentation.

use crate::entry::{Entry, Sink};
use crate::{Columns, Damage, Header, RecordError, Row};
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::Path;

/// CSV: the rows, one line each; events and telemetry have no column and are left out.
pub(crate) struct CsvSink {
    out: BufWriter<std::fs::File>,
    header: Header,
    line: String,
}

impl CsvSink {
    /// A sink writing `header`'s line first.
    pub(crate) fn new(mut out: BufWriter<std::fs::File>, header: Header) -> std::io::Result<Self> {
        writeln!(out, "{}", header.line())?;
        Ok(Self {
            out,
            header,
            line: String::with_capacity(4096),
        })
    }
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

/// Reads a CSV time series this module wrote, whole.
///
/// # Errors
/// [`RecordError::Format`] naming the file and the line; [`RecordError::Damaged`] if the
/// last line has no newline (the file is cut off: the writer ends every line).
pub fn read_csv(file: &Path) -> Result<(Header, Vec<Row>), RecordError> {
    let (header, rows, cut) = read_csv_prefix(file)?;
    match cut {
        None => Ok((header, rows)),
        Some(d) => Err(RecordError::Damaged {
            file: file.to_owned(),
            offset: d.offset,
            what: d.what,
            cut: d.cut,
            whole_rows: rows.len(),
        }),
    }
}

/// Reads a CSV time series up to a last line without its newline (cut off), which is left
/// out and named.
///
/// # Errors
/// [`RecordError::Format`] naming the file and the line.
pub(crate) fn read_csv_prefix(
    file: &Path,
) -> Result<(Header, Vec<Row>, Option<Damage>), RecordError> {
    let text = model::file::read_text(file).map_err(|e| RecordError::Io {
        file: file.to_owned(),
        reason: e.to_string(),
    })?;
    let bad = |line: usize, reason: String| RecordError::Format {
        file: file.to_owned(),
        line,
        reason,
    };
    let (text, cut) = match text.rfind('\n') {
        Some(end) if end + 1 < text.len() => {
            let line = text[..end].lines().count() + 1;
            let d = Damage::cut(
                end as u64 + 1,
                format!("line {line} ends without its newline: the file is cut off"),
            );
            (&text[..=end], Some(d))
        }
        None if !text.is_empty() => {
            return Err(RecordError::Damaged {
                file: file.to_owned(),
                offset: 0,
                what: "line 1 (the header) ends without its newline: the file is cut off".into(),
                cut: true,
                whole_rows: 0,
            });
        }
        _ => (text.as_str(), None),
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
    Ok((header, rows, cut))
}
