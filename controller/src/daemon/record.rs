//! The daemon's time series of a run, kept in a buffer sized before the loop starts and
//! written (CSV) after it ends.

use crate::step::{Command, JointState};
use nalgebra::SVector;
use std::io::Write;
use std::path::Path;

/// One tick as the controller saw it (measured state).
#[derive(Clone, Copy, Debug)]
struct Row<const N: usize> {
    t: f64,
    state_sequence: u64,
    pos_err: f64,
    orient_err: f64,
    desired: [f64; 3],
    actual: [f64; 3],
    q: SVector<f64, N>,
    qd: SVector<f64, N>,
    tau: SVector<f64, N>,
}

/// A preallocated time series; ticks beyond its capacity are counted, not stored.
#[derive(Debug)]
pub struct Recorder<const N: usize> {
    rows: Vec<Row<N>>,
    dropped: u64,
}

impl<const N: usize> Recorder<N> {
    /// Room for `ticks` ticks (allocates now, never in the loop).
    #[must_use]
    pub fn with_capacity(ticks: usize) -> Self {
        Self {
            rows: Vec::with_capacity(ticks),
            dropped: 0,
        }
    }

    /// Stores one tick, if there is room.
    #[inline]
    pub fn push(&mut self, t: f64, state_sequence: u64, state: &JointState<N>, c: &Command<N>) {
        if self.rows.len() == self.rows.capacity() {
            self.dropped += 1;
            return;
        }
        let (pd, pc) = (
            crate::udq::position(&c.reference.pose),
            crate::udq::position(&c.pose),
        );
        self.rows.push(Row {
            t,
            state_sequence,
            pos_err: c.tracking.position_norm(),
            orient_err: c.tracking.orientation_angle(),
            desired: [pd.x, pd.y, pd.z],
            actual: [pc.x, pc.y, pc.z],
            q: state.q,
            qd: state.qd,
            tau: c.tau,
        });
    }

    /// Ticks that did not fit.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes the series as CSV with a header naming the joints.
    pub fn write(&self, file: &Path, joints: &[String]) -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(file)?);
        let mut header = String::from(
            "t,state_sequence,pos_err_m,orient_err_rad,desired_px,desired_py,desired_pz,actual_px,actual_py,actual_pz",
        );
        for prefix in ["q", "qd", "tau"] {
            for j in joints {
                header.push_str(&format!(",{prefix}_{j}"));
            }
        }
        writeln!(w, "{header}")?;
        for r in &self.rows {
            write!(
                w,
                "{:e},{},{:e},{:e}",
                r.t, r.state_sequence, r.pos_err, r.orient_err
            )?;
            for v in r
                .desired
                .iter()
                .chain(&r.actual)
                .chain(r.q.iter())
                .chain(r.qd.iter())
                .chain(r.tau.iter())
            {
                write!(w, ",{v:e}")?;
            }
            writeln!(w)?;
        }
        w.flush()
    }
}
