//! Table 1's measures: RMSE and standard deviation of the position-error norm and of the
//! orientation-error angle over a time window, and a few more figures of a run.

use crate::closed_loop::RunLog;
use serde::Serialize;

/// The figures of one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// RMSE of ‖p_d − p_c‖ over the window [m].
    pub rmse_pos_m: f64,
    /// Standard deviation of ‖p_d − p_c‖ over the window [m].
    pub std_pos_m: f64,
    /// RMSE of the orientation error angle 2·acos|⟨q_d, q_c⟩| over the window [rad].
    pub rmse_orient_rad: f64,
    /// Its standard deviation [rad].
    pub std_orient_rad: f64,
    /// Position error at the last tick [m].
    pub final_pos_err_m: f64,
    /// Orientation error at the last tick [rad].
    pub final_orient_err_rad: f64,
    /// Largest |τᵢ| commanded over the run [N·m].
    pub max_torque_nm: f64,
    /// Ticks in which at least one joint torque was saturated.
    pub saturated_ticks: usize,
    /// Ticks in which at least one joint was outside its URDF position limits (the
    /// simulated plant has no joint stops).
    pub position_limit_ticks: usize,
    /// Ticks in which at least one joint moved faster than its URDF velocity limit.
    pub velocity_limit_ticks: usize,
}

/// RMSE and (population) standard deviation of a series.
fn rmse_std(x: &[f64]) -> (f64, f64) {
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let ms = x.iter().map(|v| v * v).sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (ms.sqrt(), var.sqrt())
}

impl Summary {
    /// The figures of `log` with Table 1's measures over t ∈ (from, to] [s].
    #[must_use]
    pub fn of(log: &RunLog, (from, to): (f64, f64)) -> Self {
        let window: Vec<_> = log
            .samples
            .iter()
            .filter(|s| s.t > from + 1e-9 && s.t <= to + 1e-9)
            .collect();
        let pos: Vec<f64> = window.iter().map(|s| s.tracking.position_norm()).collect();
        let ori: Vec<f64> = window
            .iter()
            .map(|s| s.tracking.orientation_angle())
            .collect();
        let (rmse_pos_m, std_pos_m) = rmse_std(&pos);
        let (rmse_orient_rad, std_orient_rad) = rmse_std(&ori);
        let last = log.samples.last();
        let n = log.joints.len();
        Self {
            rmse_pos_m,
            std_pos_m,
            rmse_orient_rad,
            std_orient_rad,
            final_pos_err_m: last.map_or(f64::NAN, |s| s.tracking.position_norm()),
            final_orient_err_rad: last.map_or(f64::NAN, |s| s.tracking.orientation_angle()),
            max_torque_nm: log
                .samples
                .iter()
                .flat_map(|s| s.tau[..n].iter().map(|t| t.abs()))
                .fold(0.0, f64::max),
            saturated_ticks: log.samples.iter().filter(|s| s.saturated != 0).count(),
            position_limit_ticks: log
                .samples
                .iter()
                .filter(|s| {
                    log.limits
                        .iter()
                        .zip(&s.q)
                        .any(|(l, q)| *q < l.lower || *q > l.upper)
                })
                .count(),
            velocity_limit_ticks: log
                .samples
                .iter()
                .filter(|s| {
                    log.limits
                        .iter()
                        .zip(&s.qd)
                        .any(|(l, v)| l.velocity > 0.0 && v.abs() > l.velocity)
                })
                .count(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_and_std_of_a_known_series() {
        let (r, s) = rmse_std(&[1.0, 3.0]);
        assert!((r - 5f64.sqrt()).abs() < 1e-15 && (s - 1.0).abs() < 1e-15);
    }
}
