//! [`Percentiles`]: a latency histogram of ns summarised in µs, as the bridges' and the
//! benchmarks' reports give it.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Percentiles of one latency [µs] (JSON: `count`, `p50_us`, `p99_us`, `p999_us`,
/// `max_us`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Percentiles {
    /// Of `h`, a histogram of ns; all 0 when it is empty.
    #[must_use]
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let us = |ns: u64| ns as f64 / 1e3;
        Self {
            count: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_1_to_1000_us() {
        let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).unwrap();
        assert_eq!(Percentiles::of(&h), Percentiles::default());
        for us in 1..=1000u64 {
            h.record(us * 1000).unwrap();
        }
        let p = Percentiles::of(&h);
        assert_eq!(p.count, 1000);
        // 3 significant figures: within 0.1 % of the exact order statistics.
        for (got, exact) in [
            (p.p50_us, 500.0),
            (p.p99_us, 990.0),
            (p.p999_us, 999.0),
            (p.max_us, 1000.0),
        ] {
            assert!((got - exact).abs() <= exact * 1e-3, "{got} vs {exact}");
        }
        let json = serde_json::to_value(p).unwrap();
        assert_eq!(json["count"], 1000);
        assert_eq!(json["max_us"].as_f64(), Some(p.max_us));
    }
}
