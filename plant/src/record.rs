//! `--record`: one row per published state, the TRUE joint state at that instant and the
//! torque applied over the period that follows, kept in a buffer allocated (and touched)
//! before the loop starts and written as CSV after it ends. The loop never allocates or
//! writes a file: when the buffer is full, further rows are counted and dropped.
//!
//! CSV columns: `t,q_<joint>…,qd_<joint>…,tau_<joint>…`, numbers formatted with `{:e}` (the
//! shortest text that parses back to the same `f64`).

use nalgebra::SVector;
use std::io::Write;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Row<const N: usize> {
    t: f64,
    q: SVector<f64, N>,
    qd: SVector<f64, N>,
    tau: SVector<f64, N>,
}

/// A preallocated time series of published states.
#[derive(Clone, Debug)]
pub struct Recorder<const N: usize> {
    rows: Vec<Row<N>>,
    open: bool,
    dropped: u64,
}

impl<const N: usize> Recorder<N> {
    /// Room for `capacity` rows, allocated and written once now (so the loop does not
    /// page-fault on first touch either).
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        let zero = Row {
            t: 0.0,
            q: SVector::zeros(),
            qd: SVector::zeros(),
            tau: SVector::zeros(),
        };
        let mut rows = Vec::with_capacity(capacity);
        rows.resize(capacity, zero);
        rows.clear();
        Self {
            rows,
            open: false,
            dropped: 0,
        }
    }

    /// A new row: time [s] and true state of a published sample. Its torque follows with
    /// [`torque`](Self::torque).
    pub fn state(&mut self, t: f64, q: &SVector<f64, N>, qd: &SVector<f64, N>) {
        if self.rows.len() == self.rows.capacity() {
            self.dropped += 1;
            self.open = false;
            return;
        }
        self.rows.push(Row {
            t,
            q: *q,
            qd: *qd,
            tau: SVector::zeros(),
        });
        self.open = true;
    }

    /// The torque applied after the newest row's state; only the first call per row counts.
    pub fn torque(&mut self, tau: &SVector<f64, N>) {
        if self.open {
            if let Some(row) = self.rows.last_mut() {
                row.tau = *tau;
            }
            self.open = false;
        }
    }

    /// Rows kept.
    #[must_use]
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True if no row was kept.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Rows dropped because the buffer was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes the CSV (header from `joint_names`, N of them) to `path`.
    ///
    /// # Errors
    /// The I/O error.
    pub fn write_csv(&self, path: &Path, joint_names: &[String]) -> std::io::Result<()> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        let mut header = String::from("t");
        for prefix in ["q", "qd", "tau"] {
            for name in joint_names {
                header.push(',');
                header.push_str(prefix);
                header.push('_');
                header.push_str(name);
            }
        }
        writeln!(out, "{header}")?;
        for row in &self.rows {
            write!(out, "{:e}", row.t)?;
            for v in row.q.iter().chain(row.qd.iter()).chain(row.tau.iter()) {
                write!(out, ",{v:e}")?;
            }
            writeln!(out)?;
        }
        out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_exactly_and_overflow_is_counted() {
        let mut r = Recorder::<2>::with_capacity(2);
        let v = SVector::<f64, 2>::new(0.1 + 0.2, -1.0 / 3.0);
        r.state(0.005, &v, &(v * 3.0));
        r.torque(&(v * 7.0));
        r.torque(&SVector::zeros());
        r.state(0.01, &v, &v);
        r.state(0.015, &v, &v);
        r.torque(&v);
        assert_eq!((r.len(), r.dropped()), (2, 1));
        let path = std::env::temp_dir().join(format!("plant-record-{}.csv", std::process::id()));
        r.write_csv(&path, &["a".into(), "b".into()]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,q_a,q_b,qd_a,qd_b,tau_a,tau_b"));
        let first: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(first[0], 0.005);
        assert_eq!(&first[1..3], v.as_slice());
        assert_eq!(&first[5..7], (v * 7.0).as_slice());
        assert_eq!(lines.count(), 1);
    }
}
