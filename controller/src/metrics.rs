//! Table 1's measures, one implementation for the live daemon (streaming, tick by tick)
//! and for recorded or in-process runs (the same accumulator fed sample by sample): RMSE
//! and standard deviation of the position-error norm and of the orientation-error angle
//! over t ∈ (from, to], and a few more figures of a run. Allocation-free.

/// What one tick contributes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickFigures {
    /// Time of the tick [s].
    pub t: f64,
    /// ‖p_d − p_c‖ [m].
    pub position_error: f64,
    /// The orientation error angle 2·acos|⟨q_d, q_c⟩| [rad].
    pub orientation_error: f64,
    /// Largest |τᵢ| commanded [N·m or N].
    pub max_abs_torque: f64,
    /// Some joint torque was saturated.
    pub saturated: bool,
    /// Some joint was outside its position limits.
    pub beyond_position_limit: bool,
    /// Some joint moved faster than its velocity limit.
    pub beyond_velocity_limit: bool,
}

/// Whether some joint is outside its position limits, and whether some joint moves faster
/// than its velocity limit (a velocity limit of 0: none), for the joints' URDF `limits` and
/// the measured `q` [rad or m], `qd` [rad/s or m/s], joint by joint (the shortest sets the
/// count). What [`TickFigures::beyond_position_limit`] and
/// [`TickFigures::beyond_velocity_limit`] are, for the live daemon and a recorded run alike.
#[must_use]
pub fn beyond_limits<'a>(
    limits: impl IntoIterator<Item = &'a model::Limits>,
    q: &[f64],
    qd: &[f64],
) -> (bool, bool) {
    let (mut position, mut velocity) = (false, false);
    for ((l, q), v) in limits.into_iter().zip(q).zip(qd) {
        position |= *q < l.lower || *q > l.upper;
        velocity |= l.velocity > 0.0 && v.abs() > l.velocity;
    }
    (position, velocity)
}

/// Running mean and second moment (Welford), exact for any length and order of magnitude.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Moments {
    n: u64,
    mean: f64,
    m2: f64,
    mean_square: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        self.n += 1;
        let k = self.n as f64;
        let delta = x - self.mean;
        self.mean += delta / k;
        self.m2 += delta * (x - self.mean);
        self.mean_square += (x * x - self.mean_square) / k;
    }

    /// (RMSE, population standard deviation); NaN for none.
    fn rmse_std(&self) -> (f64, f64) {
        if self.n == 0 {
            return (f64::NAN, f64::NAN);
        }
        (
            libm::sqrt(self.mean_square),
            libm::sqrt(self.m2 / self.n as f64),
        )
    }
}

/// Table 1's accumulator over the window t ∈ (from, to], and whole-run counts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingStats {
    window: (f64, f64),
    position: Moments,
    orientation: Moments,
    last: Option<TickFigures>,
    max_torque: f64,
    ticks: u64,
    saturated_ticks: u64,
    position_limit_ticks: u64,
    velocity_limit_ticks: u64,
}

/// The figures of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub struct TrackingSummary {
    /// RMSE of ‖p_d − p_c‖ over the window [m].
    pub rmse_pos_m: f64,
    /// Its standard deviation [m].
    pub std_pos_m: f64,
    /// RMSE of the orientation error angle over the window [rad].
    pub rmse_orient_rad: f64,
    /// Its standard deviation [rad].
    pub std_orient_rad: f64,
    /// Position error at the last tick [m].
    pub final_pos_err_m: f64,
    /// Orientation error at the last tick [rad].
    pub final_orient_err_rad: f64,
    /// Largest |τᵢ| commanded over the run [N·m or N].
    pub max_torque_nm: f64,
    /// Ticks of the run.
    pub ticks: u64,
    /// Ticks with some joint torque saturated.
    pub saturated_ticks: u64,
    /// Ticks with some joint outside its URDF position limits (the simulated plant has
    /// no joint stops).
    pub position_limit_ticks: u64,
    /// Ticks with some joint faster than its URDF velocity limit.
    pub velocity_limit_ticks: u64,
}

impl TrackingStats {
    /// Table 1's window t ∈ (`from`, `to`] [s]; whole-run counts cover every tick.
    ///
    /// The tick at t = 1 s counts towards the run's figures but not the window's RMSE;
    /// a window without a tick has none (NaN):
    ///
    /// ```
    /// # use controller::metrics::{TickFigures, TrackingStats};
    /// let mut stats = TrackingStats::new(2.0, 4.0);
    /// for (t, e) in [(1.0, 1.0), (3.0, 0.3), (4.0, 0.4)] {
    ///     stats.add(&TickFigures { t, position_error: e, ..TickFigures::default() });
    /// }
    /// let s = stats.summary();
    /// assert!((s.rmse_pos_m - ((0.09 + 0.16) / 2.0_f64).sqrt()).abs() < 1e-15);
    /// assert_eq!((s.ticks, s.final_pos_err_m), (3, 0.4));
    /// assert!(TrackingStats::new(5.0, 6.0).summary().rmse_pos_m.is_nan());
    /// ```
    #[must_use]
    pub fn new(from: f64, to: f64) -> Self {
        Self {
            window: (from, to),
            position: Moments::default(),
            orientation: Moments::default(),
            last: None,
            max_torque: 0.0,
            ticks: 0,
            saturated_ticks: 0,
            position_limit_ticks: 0,
            velocity_limit_ticks: 0,
        }
    }

    /// Adds one tick.
    pub fn add(&mut self, f: &TickFigures) {
        self.ticks += 1;
        self.last = Some(*f);
        self.max_torque = self.max_torque.max(f.max_abs_torque);
        self.saturated_ticks += u64::from(f.saturated);
        self.position_limit_ticks += u64::from(f.beyond_position_limit);
        self.velocity_limit_ticks += u64::from(f.beyond_velocity_limit);
        let (from, to) = self.window;
        if f.t > from + 1e-9 && f.t <= to + 1e-9 {
            self.position.add(f.position_error);
            self.orientation.add(f.orientation_error);
        }
    }

    /// The figures so far (NaN where nothing was measured).
    #[must_use]
    pub fn summary(&self) -> TrackingSummary {
        let (rmse_pos_m, std_pos_m) = self.position.rmse_std();
        let (rmse_orient_rad, std_orient_rad) = self.orientation.rmse_std();
        TrackingSummary {
            rmse_pos_m,
            std_pos_m,
            rmse_orient_rad,
            std_orient_rad,
            final_pos_err_m: self.last.map_or(f64::NAN, |l| l.position_error),
            final_orient_err_rad: self.last.map_or(f64::NAN, |l| l.orientation_error),
            max_torque_nm: self.max_torque,
            ticks: self.ticks,
            saturated_ticks: self.saturated_ticks,
            position_limit_ticks: self.position_limit_ticks,
            velocity_limit_ticks: self.velocity_limit_ticks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(t: f64, e: f64) -> TickFigures {
        TickFigures {
            t,
            position_error: e,
            orientation_error: 2.0 * e,
            max_abs_torque: e,
            ..TickFigures::default()
        }
    }

    #[test]
    fn a_limit_is_left_strictly_beyond_it_and_a_zero_velocity_limit_is_none() {
        let l = |lower, upper, velocity| model::Limits {
            lower,
            upper,
            velocity,
            effort: 1.0,
        };
        let limits = [l(-1.0, 1.0, 2.0), l(f64::NEG_INFINITY, f64::INFINITY, 0.0)];
        assert_eq!(
            beyond_limits(&limits, &[1.0, 1e9], &[-2.0, 1e9]),
            (false, false)
        );
        assert_eq!(
            beyond_limits(&limits, &[-1.000_001, 0.0], &[0.0, 0.0]),
            (true, false)
        );
        assert_eq!(
            beyond_limits(&limits, &[0.0, 0.0], &[2.000_001, 0.0]),
            (false, true)
        );
    }

    #[test]
    fn the_window_is_half_open_and_the_moments_are_the_batch_formulas() {
        let mut s = TrackingStats::new(1.0, 2.0);
        for (t, e) in [(0.5, 9.0), (1.0, 7.0), (1.5, 1.0), (2.0, 3.0), (2.5, 11.0)] {
            s.add(&tick(t, e));
        }
        let m = s.summary();
        // Inside (1, 2]: 1 and 3 → RMSE √5, std 1.
        assert!((m.rmse_pos_m - 5f64.sqrt()).abs() < 1e-15 && (m.std_pos_m - 1.0).abs() < 1e-15);
        assert!((m.rmse_orient_rad - 2.0 * 5f64.sqrt()).abs() < 1e-15);
        assert_eq!(
            (m.final_pos_err_m, m.max_torque_nm, m.ticks),
            (11.0, 11.0, 5)
        );
    }

    #[test]
    fn a_tiny_spread_on_a_large_mean_keeps_its_digits() {
        let mut s = TrackingStats::new(-1.0, 1e9);
        for k in 0..10_000 {
            let e = 1e3 + if k % 2 == 0 { 1e-6 } else { -1e-6 };
            s.add(&tick(f64::from(k), e));
        }
        let std = s.summary().std_pos_m;
        assert!((std - 1e-6).abs() < 1e-9, "{std}");
    }

    #[test]
    fn an_empty_window_is_nan_and_counts_still_count() {
        let mut s = TrackingStats::new(5.0, 6.0);
        s.add(&TickFigures {
            t: 0.0,
            saturated: true,
            beyond_position_limit: true,
            ..TickFigures::default()
        });
        let m = s.summary();
        assert!(m.rmse_pos_m.is_nan() && m.std_orient_rad.is_nan());
        assert_eq!(
            (
                m.saturated_ticks,
                m.position_limit_ticks,
                m.velocity_limit_ticks
            ),
            (1, 1, 0)
        );
    }
}
