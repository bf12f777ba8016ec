//! What the monitor keeps: the newest telemetry, the measured loop rate, and the HDR
//! histograms rebuilt from the controller's [`HistogramSnapshot`]s (since attach and over
//! the last second), reduced to the [`Summary`] of `--json`.

use std::collections::VecDeque;

use hdrhistogram::Histogram;
use protocol::controller_to_monitor::{
    HistogramSnapshot, LatencyStats, METRIC_COUNT, Metric, SnapshotError, Telemetry,
};
use serde::Serialize;

/// How long the "last window" of the live view is, ns (of the controller's clock).
pub const RECENT_WINDOW_NS: u64 = 1_000_000_000;

/// The configuration of an HDR histogram, as a [`HistogramSnapshot`] carries it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HistogramConfig {
    /// Lowest discernible value, ns.
    pub lowest_ns: u64,
    /// Highest trackable value, ns.
    pub highest_ns: u64,
    /// Significant figures.
    pub significant_figures: u8,
}

impl HistogramConfig {
    /// The configuration of a validated snapshot.
    #[must_use]
    pub fn of(snapshot: &HistogramSnapshot) -> Self {
        Self {
            lowest_ns: snapshot.lowest_discernible_ns,
            highest_ns: snapshot.highest_trackable_ns,
            // `validate` keeps it in 0..=5.
            significant_figures: u8::try_from(snapshot.significant_figures).unwrap_or(5),
        }
    }

    /// An empty histogram of this configuration.
    ///
    /// # Panics
    /// Never for the configuration of a validated snapshot (what `hdrhistogram` accepts is
    /// what [`HistogramSnapshot::validate`] checks).
    #[must_use]
    pub fn histogram(&self) -> Histogram<u64> {
        Histogram::new_with_bounds(self.lowest_ns, self.highest_ns, self.significant_figures)
            .expect("validated histogram configuration")
    }
}

/// Records the entries of one sparse metric histogram into `into`: with the sender's
/// configuration this reproduces the sender's counts exactly (every value maps back to its
/// bucket); with another one values are re-bucketed, saturating at its highest value.
pub fn record_sparse(into: &mut Histogram<u64>, entries: impl IntoIterator<Item = (u64, u64)>) {
    for (value, count) in entries {
        into.saturating_record_n(value, count);
    }
}

/// Percentiles of one latency, µs, as `--json` prints them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// 99.9th percentile, µs.
    pub p999: f64,
    /// Largest value, µs.
    pub max: f64,
}

/// ns → µs, the one conversion every figure goes through.
#[must_use]
pub fn ns_to_us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

impl Percentiles {
    /// Of an HDR histogram holding ns (`value_at_quantile`, `max`); all 0 if it is empty.
    #[must_use]
    pub fn of_histogram(histogram: &Histogram<u64>) -> Self {
        if histogram.is_empty() {
            return Self::of_stats(&LatencyStats::zeroed());
        }
        Self {
            p50: ns_to_us(histogram.value_at_quantile(0.5)),
            p99: ns_to_us(histogram.value_at_quantile(0.99)),
            p999: ns_to_us(histogram.value_at_quantile(0.999)),
            max: ns_to_us(histogram.max()),
        }
    }

    /// Of the controller's cumulative [`LatencyStats`] (ns).
    #[must_use]
    pub fn of_stats(stats: &LatencyStats) -> Self {
        Self {
            p50: ns_to_us(stats.p50_ns),
            p99: ns_to_us(stats.p99_ns),
            p999: ns_to_us(stats.p999_ns),
            max: ns_to_us(stats.max_ns),
        }
    }
}

/// Where the latency figures of a [`Summary`] come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LatencySource {
    /// The histograms the monitor accumulated from the snapshots of its window.
    Snapshots,
    /// No snapshot arrived: the controller's cumulative percentiles from [`Telemetry`]
    /// (since the controller started, not just the window).
    Telemetry,
}

/// The `--json` summary: one object of exactly these fields.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Control ticks executed (the controller's newest counter).
    pub ticks: u64,
    /// Loop rate measured over the monitoring window, Hz: Δticks / Δtime between the first
    /// and the newest telemetry of one controller instance (timestamps of the controller's
    /// `CLOCK_MONOTONIC`); `null` with fewer than two samples.
    pub rate_hz: Option<f64>,
    /// Overruns (the controller's newest counter).
    pub overruns: u64,
    /// Late, reused and skipped states (the controller's newest counters).
    pub late_states: u64,
    /// See `late_states`.
    pub reused_states: u64,
    /// See `late_states`.
    pub skipped_states: u64,
    /// Host stalls: ticks the controller began or ran a control period late (the
    /// controller's newest counter).
    pub host_stalls: u64,
    /// Faults raised since the controller started (its newest `fault_count`).
    pub faults: u64,
    /// Wake-up lateness, µs.
    pub wake_latency_us: Percentiles,
    /// Compute time of the control step, µs.
    pub compute_us: Percentiles,
    /// State to torque, µs.
    pub state_to_torque_us: Percentiles,
    /// Tip position error at the newest telemetry, m.
    pub pos_err_m: f64,
    /// Tip orientation error at the newest telemetry, rad.
    pub orient_err_rad: f64,
    /// Ticks that stepped on a state in contact (the controller's newest counter).
    pub contact_ticks: u64,
    /// The largest contact force since the controller started, N.
    pub max_contact_force_n: f64,
    /// Samples each latency's figures come from, by [`Metric::as_str`] name.
    pub counts: Counts,
    /// The histogram snapshots taken (all 0 when the figures come from telemetry).
    pub snapshots: SnapshotCounts,
    /// Where the latency figures come from (not printed).
    #[serde(skip)]
    pub latency_source: LatencySource,
}

/// Samples per metric (`--json`'s `counts`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Wake-up lateness.
    pub wake_lateness: u64,
    /// Compute time.
    pub compute_time: u64,
    /// State age.
    pub state_age: u64,
    /// State to torque.
    pub state_to_torque: u64,
}

/// What became of the histogram snapshots (`--json`'s `snapshots`; see [`Accumulator`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SnapshotCounts {
    /// Accepted.
    pub received: u64,
    /// Missing between accepted ones.
    pub lost: u64,
    /// Refused.
    pub invalid: u64,
    /// Samples the controller could not fit into them.
    pub truncated: u64,
}

/// The loop rate from the controller's own counters: Δticks / Δ`timestamp_ns`.
#[derive(Debug, Clone, Default)]
pub struct RateMeter {
    /// First sample of the window: (instance, ticks, timestamp ns).
    first: Option<(u64, u64, u64)>,
    /// Samples of the last [`RECENT_WINDOW_NS`] and one before: (timestamp ns, ticks).
    recent: VecDeque<(u64, u64)>,
    /// Controller restarts seen (instance changes).
    pub restarts: u64,
}

impl RateMeter {
    /// Takes a telemetry sample; a new controller instance restarts the window.
    pub fn push(&mut self, t: &Telemetry) {
        match self.first {
            Some((instance, _, _)) if instance == t.controller_instance => {}
            previous => {
                if previous.is_some() {
                    self.restarts += 1;
                }
                self.first = Some((t.controller_instance, t.ticks, t.timestamp_ns));
                self.recent.clear();
            }
        }
        self.recent.push_back((t.timestamp_ns, t.ticks));
        while self.recent.len() > 2
            && self.recent[1].0.saturating_add(RECENT_WINDOW_NS) <= t.timestamp_ns
        {
            self.recent.pop_front();
        }
    }

    /// Over the whole window (of the current instance).
    #[must_use]
    pub fn window_rate(&self, newest: &Telemetry) -> Option<f64> {
        let (_, ticks, timestamp) = self.first?;
        rate(ticks, timestamp, newest.ticks, newest.timestamp_ns)
    }

    /// Over about the last second.
    #[must_use]
    pub fn recent_rate(&self) -> Option<f64> {
        let (&(t0, k0), &(t1, k1)) = (self.recent.front()?, self.recent.back()?);
        rate(k0, t0, k1, t1)
    }
}

fn rate(ticks0: u64, t0_ns: u64, ticks1: u64, t1_ns: u64) -> Option<f64> {
    if t1_ns <= t0_ns || ticks1 < ticks0 {
        return None;
    }
    Some((ticks1 - ticks0) as f64 / ((t1_ns - t0_ns) as f64 * 1e-9))
}

/// One snapshot's entries, kept for the "last window".
#[derive(Debug, Clone)]
struct Interval {
    end_ns: u64,
    entries: [Vec<(u64, u64)>; METRIC_COUNT],
}

/// The histograms rebuilt from the snapshots received since attach, and over the last
/// [`RECENT_WINDOW_NS`].
#[derive(Debug, Default)]
pub struct Accumulator {
    config: Option<HistogramConfig>,
    total: Option<[Histogram<u64>; METRIC_COUNT]>,
    recent: VecDeque<Interval>,
    last: Option<(u64, u64)>,
    /// Snapshots accepted.
    pub received: u64,
    /// Snapshots missing between accepted ones (gaps in `sequence`).
    pub lost: u64,
    /// Snapshots refused by [`HistogramSnapshot::validate`].
    pub invalid: u64,
    /// Samples the controller could not fit into its snapshots (`truncated`), summed.
    pub truncated: u64,
}

impl Accumulator {
    /// Adds a snapshot: validates it, counts gaps, records its entries.
    ///
    /// # Errors
    /// The [`SnapshotError`] if it is refused (then nothing is recorded).
    pub fn add(&mut self, snapshot: &HistogramSnapshot) -> Result<(), SnapshotError> {
        if let Err(e) = snapshot.validate() {
            self.invalid += 1;
            return Err(e);
        }
        let config = *self.config.get_or_insert(HistogramConfig::of(snapshot));
        let total = self
            .total
            .get_or_insert_with(|| core::array::from_fn(|_| config.histogram()));
        for metric in Metric::ALL {
            let sparse = snapshot.metric(metric);
            record_sparse(&mut total[metric.index()], sparse.entries());
            self.truncated += u64::from(sparse.truncated);
        }
        if let Some((instance, sequence)) = self.last
            && instance == snapshot.controller_instance
            && snapshot.sequence > sequence
        {
            self.lost += snapshot.sequence - sequence - 1;
        }
        self.last = Some((snapshot.controller_instance, snapshot.sequence));
        self.received += 1;

        self.recent.push_back(Interval {
            end_ns: snapshot.interval_end_ns,
            entries: core::array::from_fn(|i| snapshot.metrics[i].entries().collect()),
        });
        let newest = snapshot.interval_end_ns;
        while self
            .recent
            .front()
            .is_some_and(|i| i.end_ns.saturating_add(RECENT_WINDOW_NS) <= newest)
        {
            self.recent.pop_front();
        }
        Ok(())
    }

    /// The configuration of the first snapshot (what the histograms use).
    #[must_use]
    pub fn config(&self) -> Option<HistogramConfig> {
        self.config
    }

    /// Everything received since attach, for `metric`; `None` before the first snapshot.
    #[must_use]
    pub fn total(&self, metric: Metric) -> Option<&Histogram<u64>> {
        self.total.as_ref().map(|t| &t[metric.index()])
    }

    /// The snapshots of the last [`RECENT_WINDOW_NS`] (by their end), for `metric`.
    #[must_use]
    pub fn recent(&self, metric: Metric) -> Option<Histogram<u64>> {
        let mut histogram = self.config?.histogram();
        for interval in &self.recent {
            record_sparse(
                &mut histogram,
                interval.entries[metric.index()].iter().copied(),
            );
        }
        Some(histogram)
    }
}

/// What the monitor has seen so far.
#[derive(Debug, Default)]
pub struct MonitorState {
    /// The newest telemetry sample.
    pub latest: Option<Telemetry>,
    /// Telemetry samples received.
    pub telemetry_received: u64,
    /// The measured loop rate.
    pub rate: RateMeter,
    /// The rebuilt histograms.
    pub histograms: Accumulator,
    /// The goals, from the goal statuses.
    pub goal: super::goal::GoalView,
}

impl MonitorState {
    /// Takes a telemetry sample.
    pub fn on_telemetry(&mut self, telemetry: &Telemetry) {
        self.rate.push(telemetry);
        self.latest = Some(*telemetry);
        self.telemetry_received += 1;
    }

    /// Takes a histogram snapshot (see [`Accumulator::add`]).
    ///
    /// # Errors
    /// The [`SnapshotError`] if it is refused.
    pub fn on_snapshot(&mut self, snapshot: &HistogramSnapshot) -> Result<(), SnapshotError> {
        self.histograms.add(snapshot)
    }

    /// The `--json` summary; `None` before the first telemetry sample.
    #[must_use]
    pub fn summary(&self) -> Option<Summary> {
        let t = self.latest.as_ref()?;
        let from_snapshots = self.histograms.received > 0;
        let latency = |metric: Metric, stats: &LatencyStats| match self.histograms.total(metric) {
            Some(histogram) if from_snapshots => Percentiles::of_histogram(histogram),
            _ => Percentiles::of_stats(stats),
        };
        let count = |metric: Metric, stats: &LatencyStats| match self.histograms.total(metric) {
            Some(histogram) if from_snapshots => histogram.len(),
            _ => stats.count,
        };
        let h = &self.histograms;
        Some(Summary {
            counts: Counts {
                wake_lateness: count(Metric::WakeLateness, &t.wake_lateness),
                compute_time: count(Metric::ComputeTime, &t.compute_time),
                state_age: count(Metric::StateAge, &t.state_age),
                state_to_torque: count(Metric::StateToTorque, &t.state_to_torque),
            },
            snapshots: SnapshotCounts {
                received: h.received,
                lost: h.lost,
                invalid: h.invalid,
                truncated: h.truncated,
            },
            ticks: t.ticks,
            rate_hz: self.rate.window_rate(t),
            overruns: t.overruns,
            late_states: t.late_states,
            reused_states: t.reused_states,
            skipped_states: t.skipped_states,
            host_stalls: t.host_stalls,
            faults: t.fault_count,
            wake_latency_us: latency(Metric::WakeLateness, &t.wake_lateness),
            compute_us: latency(Metric::ComputeTime, &t.compute_time),
            state_to_torque_us: latency(Metric::StateToTorque, &t.state_to_torque),
            pos_err_m: t.position_error_m,
            orient_err_rad: t.orientation_error_rad,
            contact_ticks: t.contact_ticks,
            max_contact_force_n: t.max_contact_force_n,
            latency_source: if from_snapshots {
                LatencySource::Snapshots
            } else {
                LatencySource::Telemetry
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snapshot(sequence: u64, end_ns: u64, values: &[u64]) -> HistogramSnapshot {
        let mut s = HistogramSnapshot::zeroed();
        s.sequence = sequence;
        s.controller_instance = 7;
        s.interval_start_ns = end_ns - 100_000_000;
        s.interval_end_ns = end_ns;
        s.lowest_discernible_ns = 1;
        s.highest_trackable_ns = 10_000_000_000;
        s.significant_figures = 2;
        let mut h = HistogramConfig::of(&s).histogram();
        for &v in values {
            h.record(v).unwrap();
        }
        for metric in Metric::ALL {
            for v in h.iter_recorded() {
                s.metric_mut(metric)
                    .push(v.value_iterated_to(), v.count_since_last_iteration());
            }
        }
        s
    }

    #[test]
    fn snapshots_rebuild_the_senders_histogram_exactly() {
        let values = [31_000, 45_210, 45_300, 52_000, 1_250_000, 7, 999_999];
        let mut sender = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 2).unwrap();
        let mut acc = Accumulator::default();
        for k in 1..=3 {
            acc.add(&snapshot(k, k * 100_000_000 + 1_000_000_000, &values))
                .unwrap();
            for &v in &values {
                sender.record(v).unwrap();
            }
        }
        let total = acc.total(Metric::StateAge).unwrap();
        assert_eq!(total, &sender);
        assert_eq!(
            Percentiles::of_histogram(total),
            Percentiles::of_histogram(&sender)
        );
        assert_eq!(acc.received, 3);
        assert_eq!(acc.lost, 0);

        // A gap in the sequence is a lost interval; a refused snapshot is not recorded.
        acc.add(&snapshot(6, 2_250_000_000, &values)).unwrap();
        assert_eq!(acc.lost, 2);
        let mut bad = snapshot(7, 2_350_000_000, &values);
        bad.significant_figures = 9;
        assert!(acc.add(&bad).is_err());
        assert_eq!((acc.received, acc.invalid), (4, 1));

        // The last window holds the snapshots that ended within a second of the newest:
        // those ending at 1.3 s and 2.25 s.
        let recent = acc.recent(Metric::ComputeTime).unwrap();
        assert_eq!(recent.len(), 2 * values.len() as u64);
    }

    #[test]
    fn rate_is_delta_ticks_over_delta_time_and_restarts_with_the_instance() {
        let mut meter = RateMeter::default();
        let mut t = Telemetry::zeroed();
        t.controller_instance = 1;
        for k in 0..=20u64 {
            t.ticks = 20 * k;
            t.timestamp_ns = 5_000_000_000 + 100_000_000 * k;
            meter.push(&t);
        }
        assert!((meter.window_rate(&t).unwrap() - 200.0).abs() < 1e-9);
        assert!((meter.recent_rate().unwrap() - 200.0).abs() < 1e-9);
        t.controller_instance = 2;
        t.ticks = 3;
        meter.push(&t);
        assert_eq!(
            meter.window_rate(&t),
            None,
            "one sample of the new instance"
        );
        assert_eq!(meter.restarts, 1);
    }

    #[test]
    fn without_snapshots_the_summary_falls_back_to_telemetry() {
        let mut state = MonitorState::default();
        assert!(state.summary().is_none());
        let mut t = Telemetry::zeroed();
        t.ticks = 10;
        t.wake_lateness.count = 5;
        t.wake_lateness.p50_ns = 42_000;
        t.wake_lateness.max_ns = 99_500;
        state.on_telemetry(&t);
        let summary = state.summary().unwrap();
        assert_eq!(summary.latency_source, LatencySource::Telemetry);
        assert_eq!(summary.wake_latency_us.p50, 42.0);
        assert_eq!(summary.wake_latency_us.max, 99.5);
        assert_eq!(summary.rate_hz, None);
        let json = serde_json::to_value(&summary).unwrap();
        assert_eq!(json.as_object().unwrap().len(), 17);
        assert_eq!(json["counts"]["wake_lateness"], 5);
        assert_eq!(json["contact_ticks"], 0);
        assert_eq!(json["max_contact_force_n"], 0.0);
    }
}
