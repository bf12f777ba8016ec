//! The loop's time as types, so that an instant and a span cannot be swapped (as
//! copper-rs's `CuTime`/`CuDuration`): an [`Instant`] on `CLOCK_MONOTONIC` (the clock of
//! every timestamp on the wire) and a [`Nanos`] span, both whole nanoseconds. All
//! arithmetic saturates: an instant before another gives a zero span, never a wrap.

use core::fmt;
use core::ops::{Add, Div, Mul, Sub};

/// A point on `CLOCK_MONOTONIC` [ns since the clock's origin, usually boot].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Instant(u64);

/// A span of time [ns], never negative.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Nanos(u64);

impl Instant {
    /// The clock's origin.
    pub const ZERO: Self = Self(0);

    /// Now (one `clock_gettime`, about 20 ns: not for the control step).
    #[must_use]
    #[inline]
    pub fn now() -> Self {
        Self(rt::monotonic_ns())
    }

    /// The instant of a wire timestamp [ns, `CLOCK_MONOTONIC`].
    #[must_use]
    pub const fn from_ns(ns: u64) -> Self {
        Self(ns)
    }

    /// As a wire timestamp [ns, `CLOCK_MONOTONIC`].
    #[must_use]
    pub const fn as_ns(self) -> u64 {
        self.0
    }

    /// The span from `earlier` to this instant; zero if `earlier` is later.
    ///
    /// ```
    /// # use controller::daemon::time::{Instant, Nanos};
    /// let (a, b) = (Instant::from_ns(1_000), Instant::from_ns(4_500));
    /// assert_eq!(b.since(a), Nanos::from_ns(3_500));
    /// assert_eq!(a.since(b), Nanos::ZERO, "saturates, never wraps");
    /// ```
    #[must_use]
    pub const fn since(self, earlier: Self) -> Nanos {
        Nanos(self.0.saturating_sub(earlier.0))
    }

    /// This instant moved by `ns` [ns] (later if positive), saturating at either end.
    #[must_use]
    pub const fn shifted(self, ns: i64) -> Self {
        Self(self.0.saturating_add_signed(ns))
    }
}

impl Nanos {
    /// No time.
    pub const ZERO: Self = Self(0);
    /// The longest span (an instant plus it saturates at the clock's end).
    pub const MAX: Self = Self(u64::MAX);

    /// `ns` nanoseconds.
    #[must_use]
    pub const fn from_ns(ns: u64) -> Self {
        Self(ns)
    }

    /// `s` seconds, rounded to the nanosecond (negative or NaN: zero; beyond about 584
    /// years: [`Nanos::MAX`]).
    #[must_use]
    pub fn from_secs_f64(s: f64) -> Self {
        // `as` saturates and takes NaN to 0.
        Self((s * 1e9).round() as u64)
    }

    /// In nanoseconds.
    #[must_use]
    pub const fn as_ns(self) -> u64 {
        self.0
    }

    /// In whole microseconds (rounded down).
    #[must_use]
    pub const fn as_us(self) -> u64 {
        self.0 / 1_000
    }

    /// In whole milliseconds (rounded down).
    #[must_use]
    pub const fn as_ms(self) -> u64 {
        self.0 / 1_000_000
    }

    /// In seconds.
    #[must_use]
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// This span minus `other`; zero if `other` is longer.
    #[must_use]
    pub const fn saturating_sub(self, other: Self) -> Self {
        Self(self.0.saturating_sub(other.0))
    }

    /// The whole number of `unit`s in this span (`unit` zero: [`u64::MAX`]).
    #[must_use]
    pub const fn div_floor(self, unit: Self) -> u64 {
        match self.0.checked_div(unit.0) {
            Some(n) => n,
            None => u64::MAX,
        }
    }
}

impl Add<Nanos> for Instant {
    type Output = Instant;
    /// Saturates at the clock's end.
    fn add(self, d: Nanos) -> Instant {
        Instant(self.0.saturating_add(d.0))
    }
}

impl Sub<Nanos> for Instant {
    type Output = Instant;
    /// Saturates at the clock's origin.
    fn sub(self, d: Nanos) -> Instant {
        Instant(self.0.saturating_sub(d.0))
    }
}

impl Add for Nanos {
    type Output = Nanos;
    fn add(self, d: Nanos) -> Nanos {
        Nanos(self.0.saturating_add(d.0))
    }
}

impl Mul<u64> for Nanos {
    type Output = Nanos;
    fn mul(self, n: u64) -> Nanos {
        Nanos(self.0.saturating_mul(n))
    }
}

impl Div<u64> for Nanos {
    type Output = Nanos;
    /// Rounded down; by zero: [`Nanos::MAX`].
    fn div(self, n: u64) -> Nanos {
        Nanos(self.0.checked_div(n).unwrap_or(u64::MAX))
    }
}

impl From<Nanos> for core::time::Duration {
    fn from(d: Nanos) -> Self {
        core::time::Duration::from_nanos(d.0)
    }
}

impl From<core::time::Duration> for Nanos {
    /// Saturates at [`Nanos::MAX`].
    fn from(d: core::time::Duration) -> Self {
        Nanos(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
    }
}

impl fmt::Display for Nanos {
    /// In milliseconds with three decimals, e.g. `17.630 ms`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{:03} ms", self.0 / 1_000_000, self.0 / 1_000 % 1_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_saturates_instead_of_wrapping() {
        let (a, b) = (Instant::from_ns(10), Instant::from_ns(25));
        assert_eq!(b.since(a), Nanos::from_ns(15));
        assert_eq!(a.since(b), Nanos::ZERO, "an earlier instant: no time");
        assert_eq!(a - Nanos::from_ns(11), Instant::ZERO);
        assert_eq!(
            Instant::from_ns(u64::MAX - 1) + Nanos::from_ns(5),
            Instant::from_ns(u64::MAX)
        );
        assert_eq!(Nanos::MAX + Nanos::from_ns(1), Nanos::MAX);
        assert_eq!(
            Nanos::from_ns(3).saturating_sub(Nanos::from_ns(4)),
            Nanos::ZERO
        );
        assert_eq!(Nanos::MAX * 2, Nanos::MAX);
        assert_eq!(Nanos::from_ns(10).div_floor(Nanos::from_ns(3)), 3);
        assert_eq!(Nanos::from_ns(10).div_floor(Nanos::ZERO), u64::MAX);
        assert_eq!(Nanos::from_ns(10) / 4, Nanos::from_ns(2));
        assert_eq!(Nanos::from_ns(10) / 0, Nanos::MAX);
        assert_eq!(Instant::from_ns(10).shifted(-3), Instant::from_ns(7));
        assert_eq!(Instant::from_ns(10).shifted(-30), Instant::ZERO);
    }

    #[test]
    fn conversions_round_and_clamp() {
        assert_eq!(Nanos::from_secs_f64(0.005), Nanos::from_ns(5_000_000));
        assert_eq!(Nanos::from_secs_f64(1.5e-9), Nanos::from_ns(2));
        assert_eq!(Nanos::from_secs_f64(-1.0), Nanos::ZERO);
        assert_eq!(Nanos::from_secs_f64(f64::NAN), Nanos::ZERO);
        assert_eq!(Nanos::from_secs_f64(1e300), Nanos::MAX);
        let d = core::time::Duration::from_micros(200);
        assert_eq!(core::time::Duration::from(Nanos::from(d)), d);
        assert_eq!(Nanos::from_ns(17_630_512).to_string(), "17.630 ms");
        assert_eq!(Nanos::from_ns(17_630_512).as_us(), 17_630);
    }
}
