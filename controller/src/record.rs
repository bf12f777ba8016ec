//! A control tick as a row of the run's time series (std; `record` writes and
//! reads them).

use crate::step::Command;
use model::ArmState;
use model::udq::{self, Pose};
use record::Row;

/// Position [m] and orientation (w, x, y, z) of `x`, with w ≥ 0.
///
/// `x` and `−x` are one pose; the row is the same for both:
///
/// ```
/// # use controller::record::pose_row;
/// # use model::udq;
/// # use nalgebra::{UnitQuaternion, Vector3};
/// let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
/// let x = udq::from_position_rotation(Vector3::new(0.1, 0.2, 0.3), r);
/// let minus = model::udq::Pose::new_unchecked(-x.into_inner());
/// let row = pose_row(&x);
/// assert_eq!(row, pose_row(&minus));
/// assert!(row[..3].iter().zip([0.1, 0.2, 0.3]).all(|(a, b)| (a - b).abs() < 1e-15));
/// assert!(row[3] > 0.0 && (row[6] - (0.25_f64).sin()).abs() < 1e-15);
/// ```
#[must_use]
pub fn pose_row(x: &Pose) -> [f64; 7] {
    let x = udq::canonical(x);
    let (p, r) = (udq::position(&x), x.rotation());
    [p.x, p.y, p.z, r.w, r.i, r.j, r.k]
}

impl<const N: usize> Command<N> {
    /// This command as the row of the tick at `t` [s] that answered state
    /// `state_sequence`, with the joint state `state` it is recorded with (the loop
    /// timings left 0: the loop adds them).
    #[must_use]
    pub fn to_row(&self, t: f64, state_sequence: u64, state: &ArmState<N>) -> Row {
        let mut row = Row::ZERO;
        row.t = t;
        row.state_sequence = state_sequence;
        row.desired = pose_row(&self.reference.pose);
        row.actual = pose_row(&self.pose);
        let e = &self.tracking;
        row.pose_error = [
            e.position.x,
            e.position.y,
            e.position.z,
            e.orientation.x,
            e.orientation.y,
            e.orientation.z,
        ];
        let v = &e.velocity;
        row.velocity_error = [v.ang.x, v.ang.y, v.ang.z, v.lin.x, v.lin.y, v.lin.z];
        // The tip point's twists: the desired one, and the measured one as desired − error.
        let d = self.reference.point();
        let (w, p) = (d.angular_velocity, d.velocity);
        row.desired_twist = [w.x, w.y, w.z, p.x, p.y, p.z];
        for (a, (d, e)) in row
            .actual_twist
            .iter_mut()
            .zip(row.desired_twist.iter().zip(&row.velocity_error))
        {
            *a = d - e;
        }
        row.q[..N].copy_from_slice(state.q.as_slice());
        row.qd[..N].copy_from_slice(state.qd.as_slice());
        row.tau[..N].copy_from_slice(self.tau.as_slice());
        row.saturated = self.saturated;
        row
    }
}
