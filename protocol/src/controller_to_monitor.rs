//! Controller → monitor: [`Telemetry`], about 10 Hz, and with each telemetry sample the
//! [`HistogramSnapshot`] of the loop timings recorded since the previous one. The controller
//! publishes both without blocking its loop; a monitor attaches and detaches at any time
//! (telemetry history 1, histograms history 0: a monitor sees the intervals that end after
//! it attached).
//!
//! Services: [`Topic::Telemetry`](crate::service::Topic::Telemetry) and
//! [`Topic::Histograms`](crate::service::Topic::Histograms).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use core::fmt;

use crate::UnknownValue;

/// How the control loop is clocked ([`Telemetry::timing_mode`]).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TimingMode {
    /// The controller sleeps to absolute deadlines at its control rate.
    ControllerClocked = 1,
    /// The controller wakes on each new joint state (hardware dictates the rate).
    PlantClocked = 2,
    /// The plant steps once per command; simulated time, faster than real time.
    Lockstep = 3,
}

impl TryFrom<u32> for TimingMode {
    type Error = UnknownValue;

    fn try_from(value: u32) -> Result<Self, UnknownValue> {
        match value {
            1 => Ok(Self::ControllerClocked),
            2 => Ok(Self::PlantClocked),
            3 => Ok(Self::Lockstep),
            _ => Err(UnknownValue {
                what: "Telemetry timing_mode",
                value,
            }),
        }
    }
}

impl From<TimingMode> for u32 {
    fn from(mode: TimingMode) -> u32 {
        mode as u32
    }
}

/// Why the controller faulted ([`Telemetry::fault_code`]; 0 = no fault). One value per
/// reflex of the controller's `Fault`; 6 (v4's `PlantLost`) is retired: a lost plant ends
/// the run with exit status 4, never as a fault.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultCode {
    /// A measured joint position or velocity is not finite.
    NonFiniteState = 1,
    /// A value computed in the control step is not finite.
    NonFinite = 2,
    /// A joint moved faster than its limit allows (`control.limits.velocity_scale`).
    JointVelocityLimit = 3,
    /// A joint left its position limits (`control.limits.position_margin`).
    JointPositionLimit = 4,
    /// The newest joint state was older than `--max-state-age-periods` allows.
    StaleState = 5,
    /// The plant flagged a fault, fell back into its safe state, or never left it for us.
    PlantFault = 7,
    /// The plant obeys another controller.
    ForeignSession = 8,
    /// A state stamped in the future.
    FutureState = 9,
    /// A measured value far beyond what the joint can do.
    ImplausibleState = 10,
    /// A state's sequence did not grow.
    StateSequence = 11,
    /// Another controller's claim of the same offer was admitted.
    ClaimLost = 12,
    /// The plant reported a contact force above `control.contact.max_force`.
    ContactForce = 13,
    /// The arm stayed in contact with every tick's torque saturated for longer than
    /// `control.contact.max_saturated_s`: it pushes against something it cannot move.
    ContactSaturated = 14,
    /// After the run's first contact, a joint moved faster than
    /// `control.contact.max_speed_scale` × its URDF velocity limit.
    ContactSpeed = 15,
}

impl FaultCode {
    /// Every code, in value order.
    pub const ALL: [Self; 14] = [
        Self::NonFiniteState,
        Self::NonFinite,
        Self::JointVelocityLimit,
        Self::JointPositionLimit,
        Self::StaleState,
        Self::PlantFault,
        Self::ForeignSession,
        Self::FutureState,
        Self::ImplausibleState,
        Self::StateSequence,
        Self::ClaimLost,
        Self::ContactForce,
        Self::ContactSaturated,
        Self::ContactSpeed,
    ];

    /// Its name, as the controller's `Fault` variant is called.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::NonFiniteState => "NonFiniteState",
            Self::NonFinite => "NonFinite",
            Self::JointVelocityLimit => "JointVelocityLimit",
            Self::JointPositionLimit => "JointPositionLimit",
            Self::StaleState => "StaleState",
            Self::PlantFault => "PlantFault",
            Self::ForeignSession => "ForeignSession",
            Self::FutureState => "FutureState",
            Self::ImplausibleState => "ImplausibleState",
            Self::StateSequence => "StateSequence",
            Self::ClaimLost => "ClaimLost",
            Self::ContactForce => "ContactForce",
            Self::ContactSaturated => "ContactSaturated",
            Self::ContactSpeed => "ContactSpeed",
        }
    }
}

impl TryFrom<u32> for FaultCode {
    type Error = UnknownValue;

    fn try_from(value: u32) -> Result<Self, UnknownValue> {
        Self::ALL
            .into_iter()
            .find(|c| *c as u32 == value)
            .ok_or(UnknownValue {
                what: "Telemetry fault_code",
                value,
            })
    }
}

impl From<FaultCode> for u32 {
    fn from(code: FaultCode) -> u32 {
        code as u32
    }
}

/// The resolved-acceleration law in use ([`Telemetry::law`]).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlLaw {
    /// Coupled: the dual-quaternion error drives translation and rotation together.
    Coupled = 1,
    /// Decoupled: position and orientation errors handled separately.
    Decoupled = 2,
}

impl TryFrom<u32> for ControlLaw {
    type Error = UnknownValue;

    fn try_from(value: u32) -> Result<Self, UnknownValue> {
        match value {
            1 => Ok(Self::Coupled),
            2 => Ok(Self::Decoupled),
            _ => Err(UnknownValue {
                what: "Telemetry law",
                value,
            }),
        }
    }
}

impl From<ControlLaw> for u32 {
    fn from(law: ControlLaw) -> u32 {
        law as u32
    }
}

/// Percentiles of one latency, in integer nanoseconds (what an HDR histogram records; no
/// rounding on the wire), cumulative since the controller started. All 0 while `count` is 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, ZeroCopySend)]
#[type_name("rac::protocol::v6::LatencyStats")]
pub struct LatencyStats {
    /// Number of values recorded.
    pub count: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// Largest value recorded, ns.
    pub max_ns: u64,
}

impl LatencyStats {
    /// All 0 (nothing recorded).
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            count: 0,
            p50_ns: 0,
            p99_ns: 0,
            p999_ns: 0,
            max_ns: 0,
        }
    }
}

/// What the controller reports to a monitor, about 10 Hz. Counters are since the
/// controller started; latencies are [`LatencyStats`] in ns.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rac::protocol::v6::Telemetry")]
pub struct Telemetry {
    /// Sequence number of this telemetry sample: 1, 2, … per controller instance.
    pub sequence: u64,
    /// When the sample was published: the controller's `CLOCK_MONOTONIC`, ns.
    pub timestamp_ns: u64,
    /// Instance id of the controller process (nonzero, new on every start).
    pub controller_instance: u64,
    /// When the controller started: its `CLOCK_MONOTONIC`, ns (uptime = `timestamp_ns` −
    /// this).
    pub controller_start_ns: u64,
    /// Instance id of the plant the controller is connected to (from its
    /// [`RobotDescription`](crate::plant_to_controller::RobotDescription)); 0 = none.
    pub plant_instance: u64,
    /// Control ticks executed.
    pub ticks: u64,
    /// Ticks that missed their deadline: controller-clocked, control periods a tick ran
    /// past (its end after the next period's deadline); otherwise ticks longer than a
    /// period.
    pub overruns: u64,
    /// Controller-clocked ticks that stepped at their deadline because their period's
    /// state had not come (they step on the newest state there is).
    pub late_states: u64,
    /// Ticks that stepped on the same state as the tick before.
    pub reused_states: u64,
    /// States no tick stepped on (sequence gaps beyond the plant's states per control
    /// period).
    pub skipped_states: u64,
    /// Host stalls: ticks the controller itself began more than a control period after it
    /// could have, or ran longer than a period (the machine did not run it: on a guest
    /// both processes stall together). A state made old by such a stall does not fault,
    /// up to a bound (`protocol/RUNTIME.md` section 7). Not counted in lockstep.
    pub host_stalls: u64,
    /// Faults raised since start (each latch counts once).
    pub fault_count: u64,
    /// `JointState::sequence` of the newest state the controller used; 0 = none.
    pub last_state_sequence: u64,
    /// `TorqueCommand::sequence` of the newest command sent; 0 = none.
    pub last_command_sequence: u64,
    /// Nominal control rate, Hz (in lockstep: per simulated second).
    pub control_rate_hz: f64,
    /// Tip position error norm `‖p_d − p‖` at the last tick, m.
    pub position_error_m: f64,
    /// Tip orientation error at the last tick: angle of the rotation from actual to desired
    /// orientation, rad, in [0, π].
    pub orientation_error_rad: f64,
    /// Desired tip position at the last tick, base frame of the chain, m (x, y, z).
    pub tip_position_desired_m: [f64; 3],
    /// Actual tip position (forward kinematics of the measured q) at the last tick, base
    /// frame, m (x, y, z).
    pub tip_position_actual_m: [f64; 3],
    /// Desired tip orientation at the last tick, base frame of the chain: a unit quaternion
    /// (w, x, y, z) with w ≥ 0, the convention of
    /// [`GoalPose::orientation`](crate::client_to_controller::GoalPose::orientation). All 0
    /// before the first tick.
    pub tip_orientation_desired: [f64; 4],
    /// Actual tip orientation (forward kinematics of the measured q) at the last tick, base
    /// frame: a unit quaternion (w, x, y, z) with w ≥ 0. All 0 before the first tick.
    pub tip_orientation_actual: [f64; 4],
    /// Ticks that stepped on a state in contact (`StatusFlags::CONTACT`) since start.
    pub contact_ticks: u64,
    /// The newest stepped-on state's contact force, N (`JointState::contact_force`; 0
    /// without contact, or when the plant's value is not a finite number ≥ 0).
    pub contact_force_n: f64,
    /// The largest contact force of a stepped-on state since start, N (0: none).
    pub max_contact_force_n: f64,
    /// Wake-up lateness: wake time − the time the tick was due. The tick is due at the
    /// `timestamp_ns` of the state it steps on; a controller-clocked tick whose state did
    /// not come is due at its period's expected sensor instant (and woke at the deadline,
    /// half a period later).
    pub wake_lateness: LatencyStats,
    /// Compute time of the control step (state in → torque out, excluding IPC).
    pub compute_time: LatencyStats,
    /// State age when the step starts: now − `JointState::timestamp_ns`.
    pub state_age: LatencyStats,
    /// State to torque: `TorqueCommand::timestamp_ns` − `timestamp_ns` of the state it
    /// answers.
    pub state_to_torque: LatencyStats,
    /// Code of the latched fault while `faulted`, else of the most recent fault; 0 = no
    /// fault since start. The numbering is the controller's fault enum (`controller` crate).
    pub fault_code: u32,
    /// 1 while a fault is latched (the controller sends `Mode::SafeStop`), else 0; read it
    /// with [`is_faulted`](Self::is_faulted).
    pub faulted: u32,
    /// [`TimingMode`] as `u32`; read it with [`timing_mode`](Self::timing_mode).
    pub timing_mode: u32,
    /// [`ControlLaw`] as `u32`; read it with [`law`](Self::law).
    pub law: u32,
}

impl Telemetry {
    /// All fields 0.
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            sequence: 0,
            timestamp_ns: 0,
            controller_instance: 0,
            controller_start_ns: 0,
            plant_instance: 0,
            ticks: 0,
            overruns: 0,
            late_states: 0,
            reused_states: 0,
            skipped_states: 0,
            host_stalls: 0,
            fault_count: 0,
            last_state_sequence: 0,
            last_command_sequence: 0,
            control_rate_hz: 0.0,
            position_error_m: 0.0,
            orientation_error_rad: 0.0,
            tip_position_desired_m: [0.0; 3],
            tip_position_actual_m: [0.0; 3],
            tip_orientation_desired: [0.0; 4],
            tip_orientation_actual: [0.0; 4],
            contact_ticks: 0,
            contact_force_n: 0.0,
            max_contact_force_n: 0.0,
            wake_lateness: LatencyStats::zeroed(),
            compute_time: LatencyStats::zeroed(),
            state_age: LatencyStats::zeroed(),
            state_to_torque: LatencyStats::zeroed(),
            fault_code: 0,
            faulted: 0,
            timing_mode: 0,
            law: 0,
        }
    }

    /// True if a fault is latched (`faulted != 0`).
    #[must_use]
    pub const fn is_faulted(&self) -> bool {
        self.faulted != 0
    }

    /// The [`TimingMode`].
    ///
    /// # Errors
    /// [`UnknownValue`] if `timing_mode` names none.
    pub fn timing_mode(&self) -> Result<TimingMode, UnknownValue> {
        TimingMode::try_from(self.timing_mode)
    }

    /// The [`ControlLaw`].
    ///
    /// # Errors
    /// [`UnknownValue`] if `law` names none.
    pub fn law(&self) -> Result<ControlLaw, UnknownValue> {
        ControlLaw::try_from(self.law)
    }
}

impl Default for Telemetry {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// The loop timings a [`HistogramSnapshot`] carries, in the order of
/// [`HistogramSnapshot::metrics`] (the discriminant is the index). All in ns; each is the
/// same quantity as the [`LatencyStats`] field of [`Telemetry`] named alongside.
///
/// The index is not sent as a value, so unlike the wire enums it starts at 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Metric {
    /// Wake-up lateness ([`Telemetry::wake_lateness`]).
    WakeLateness = 0,
    /// Compute time of the control step ([`Telemetry::compute_time`]).
    ComputeTime = 1,
    /// State age when the step starts ([`Telemetry::state_age`]).
    StateAge = 2,
    /// State to torque ([`Telemetry::state_to_torque`]).
    StateToTorque = 3,
}

impl Metric {
    /// Every metric, in index order.
    pub const ALL: [Metric; METRIC_COUNT] = [
        Metric::WakeLateness,
        Metric::ComputeTime,
        Metric::StateAge,
        Metric::StateToTorque,
    ];

    /// Index into [`HistogramSnapshot::metrics`].
    #[must_use]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The name of the matching [`Telemetry`] field, e.g. `"wake_lateness"`.
    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Metric::WakeLateness => "wake_lateness",
            Metric::ComputeTime => "compute_time",
            Metric::StateAge => "state_age",
            Metric::StateToTorque => "state_to_torque",
        }
    }
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Number of metrics in a [`HistogramSnapshot`].
pub const METRIC_COUNT: usize = 4;

/// Distinct histogram buckets a [`SparseHistogram`] holds.
///
/// An interval holds at most as many distinct buckets as samples: a 200 Hz loop records 20
/// samples per 100 ms telemetry interval, a 1 kHz loop 100, so at the default telemetry
/// period nothing is ever truncated, whatever the histogram precision. Only much longer
/// intervals could exceed it: 512 contiguous buckets at 2 significant figures (each 0.4 to
/// 0.8 % wide) span four octaves, e.g. 10 µs to 160 µs, a spread loop timings of one
/// interval seldom fill. Samples that do not fit are counted in
/// [`SparseHistogram::truncated`], never lost silently. Cost: 8 KiB per metric.
pub const SPARSE_CAPACITY: usize = 512;

/// The recorded buckets of one HDR histogram over one interval, sparse: entry `i < len` says
/// `counts[i]` samples fell into the bucket holding `values[i]` (ns). Entries from `len` on
/// are 0.
///
/// Fill it from an `hdrhistogram::Histogram<u64>` with `iter_recorded()`, pushing
/// `(v.value_iterated_to(), v.count_since_last_iteration())`, without allocation:
///
/// ```
/// use protocol::controller_to_monitor::SparseHistogram;
/// let mut sparse = SparseHistogram::zeroed();
/// assert!(sparse.push(52_000, 3));
/// assert!(sparse.push(61_000, 1));
/// assert_eq!(sparse.entries().collect::<Vec<_>>(), [(52_000, 3), (61_000, 1)]);
/// assert_eq!(sparse.recorded(), 4);
/// sparse.clear();
/// assert!(sparse.is_empty());
/// ```
///
/// The receiver rebuilds the sender's histogram exactly by creating one with the same
/// configuration ([`HistogramSnapshot::lowest_discernible_ns`], `highest_trackable_ns`,
/// `significant_figures`) and calling `record_n(value, count)` for every entry: any value
/// of a bucket maps back to that bucket.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, Hash, ZeroCopySend)]
#[type_name("rac::protocol::v6::SparseHistogram")]
pub struct SparseHistogram {
    /// Entries used, `0..=SPARSE_CAPACITY`; read it with [`len`](Self::len).
    pub len: u32,
    /// Samples that did not fit (their buckets came after the first [`SPARSE_CAPACITY`]),
    /// saturating; 0 when the histogram is complete.
    pub truncated: u32,
    /// A value inside each recorded bucket (ns), ascending when filled from
    /// `iter_recorded()`.
    pub values: [u64; SPARSE_CAPACITY],
    /// Samples in each bucket (nonzero for entries below `len`).
    pub counts: [u64; SPARSE_CAPACITY],
}

impl SparseHistogram {
    /// Empty.
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            len: 0,
            truncated: 0,
            values: [0; SPARSE_CAPACITY],
            counts: [0; SPARSE_CAPACITY],
        }
    }

    /// Entries used (at most [`SPARSE_CAPACITY`], even if `len` on the wire says more).
    #[must_use]
    pub const fn len(&self) -> usize {
        let len = self.len as usize;
        if len > SPARSE_CAPACITY {
            SPARSE_CAPACITY
        } else {
            len
        }
    }

    /// True if no entry is used.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends `count` samples of the bucket holding `value` (ns). Returns false, and adds
    /// `count` to [`truncated`](Self::truncated) (saturating), if all [`SPARSE_CAPACITY`]
    /// entries are used. A `count` of 0 stores nothing and returns true. Constant time, no
    /// allocation.
    pub fn push(&mut self, value: u64, count: u64) -> bool {
        if count == 0 {
            return true;
        }
        let len = self.len();
        if len == SPARSE_CAPACITY {
            let added = u32::try_from(count).unwrap_or(u32::MAX);
            self.truncated = self.truncated.saturating_add(added);
            return false;
        }
        self.values[len] = value;
        self.counts[len] = count;
        self.len = (len + 1) as u32;
        true
    }

    /// Empties it for the next interval (zeroes the used entries only, so entries from
    /// `len` on stay 0). No allocation.
    pub fn clear(&mut self) {
        let len = self.len();
        self.values[..len].fill(0);
        self.counts[..len].fill(0);
        self.len = 0;
        self.truncated = 0;
    }

    /// The entries `(value_ns, count)` below `len`.
    pub fn entries(&self) -> impl ExactSizeIterator<Item = (u64, u64)> + '_ {
        let len = self.len();
        self.values[..len]
            .iter()
            .copied()
            .zip(self.counts[..len].iter().copied())
    }

    /// Samples held in the entries (excluding [`truncated`](Self::truncated)), saturating.
    #[must_use]
    pub fn recorded(&self) -> u64 {
        self.counts[..self.len()]
            .iter()
            .fold(0u64, |sum, &c| sum.saturating_add(c))
    }
}

impl Default for SparseHistogram {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// Shows the used entries only.
impl fmt::Debug for SparseHistogram {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        struct Entries<'a>(&'a SparseHistogram);
        impl fmt::Debug for Entries<'_> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.debug_map().entries(self.0.entries()).finish()
            }
        }
        f.debug_struct("SparseHistogram")
            .field("len", &self.len)
            .field("truncated", &self.truncated)
            .field("entries", &Entries(self))
            .finish()
    }
}

/// A [`HistogramSnapshot`] refused by [`HistogramSnapshot::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SnapshotError {
    /// The histogram configuration is not one `hdrhistogram` accepts.
    #[error(
        "histogram configuration lowest {lowest_ns} ns, highest {highest_ns} ns, {significant_figures} significant figures is invalid (need lowest >= 1, highest >= 2 x lowest, figures <= 5)"
    )]
    Config {
        /// [`HistogramSnapshot::lowest_discernible_ns`].
        lowest_ns: u64,
        /// [`HistogramSnapshot::highest_trackable_ns`].
        highest_ns: u64,
        /// [`HistogramSnapshot::significant_figures`].
        significant_figures: u32,
    },
    /// The interval ends before it starts.
    #[error("interval ends at {end_ns} ns, before its start {start_ns} ns")]
    Interval {
        /// [`HistogramSnapshot::interval_start_ns`].
        start_ns: u64,
        /// [`HistogramSnapshot::interval_end_ns`].
        end_ns: u64,
    },
    /// A metric's `len` exceeds [`SPARSE_CAPACITY`].
    #[error("{metric}: len {len} exceeds the capacity {SPARSE_CAPACITY}")]
    Len {
        /// The metric.
        metric: Metric,
        /// Its `len`.
        len: u32,
    },
}

/// The loop timings the controller recorded during one telemetry interval, from
/// [`interval_start_ns`](Self::interval_start_ns) to
/// [`interval_end_ns`](Self::interval_end_ns) (its `CLOCK_MONOTONIC`), one [`SparseHistogram`] per [`Metric`], all values in ns. The
/// controller publishes one with each [`Telemetry`] sample and then clears its interval
/// histograms; consecutive snapshots cover consecutive intervals, so a monitor that adds
/// them up gets every sample recorded while it listened (a gap in
/// [`sequence`](Self::sequence) is a lost interval).
///
/// About 32 KiB: loan it (`loan_uninit().write_payload(HistogramSnapshot::zeroed())` or
/// `loan()`) and fill it in place, never build it on the stack of the loop thread.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, ZeroCopySend)]
#[type_name("rac::protocol::v6::HistogramSnapshot")]
pub struct HistogramSnapshot {
    /// Sequence number of this snapshot: 1, 2, … per controller instance.
    pub sequence: u64,
    /// Instance id of the controller process (as [`Telemetry::controller_instance`]).
    pub controller_instance: u64,
    /// Start of the interval: the controller's `CLOCK_MONOTONIC`, ns (the end of the previous
    /// interval, or the first tick).
    pub interval_start_ns: u64,
    /// End of the interval: the controller's `CLOCK_MONOTONIC` when it took the snapshot, ns.
    pub interval_end_ns: u64,
    /// Histogram configuration the controller records with: lowest discernible value, ns
    /// (`Histogram::new_with_bounds(low, high, sigfig)`; ≥ 1).
    pub lowest_discernible_ns: u64,
    /// Histogram configuration: highest trackable value, ns (≥ 2 × lowest; larger values are
    /// recorded saturated to it).
    pub highest_trackable_ns: u64,
    /// Histogram configuration: significant figures, 0..=5.
    pub significant_figures: u32,
    /// Always 0.
    pub reserved: u32,
    /// One histogram per metric, indexed by [`Metric::index`]: wake-up lateness, compute
    /// time, state age, state to torque.
    pub metrics: [SparseHistogram; METRIC_COUNT],
}

impl HistogramSnapshot {
    /// All fields 0, every histogram empty.
    #[must_use]
    pub const fn zeroed() -> Self {
        Self {
            sequence: 0,
            controller_instance: 0,
            interval_start_ns: 0,
            interval_end_ns: 0,
            lowest_discernible_ns: 0,
            highest_trackable_ns: 0,
            significant_figures: 0,
            reserved: 0,
            metrics: [SparseHistogram::zeroed(); METRIC_COUNT],
        }
    }

    /// The histogram of `metric`.
    #[must_use]
    pub const fn metric(&self, metric: Metric) -> &SparseHistogram {
        &self.metrics[metric.index()]
    }

    /// The histogram of `metric`, to fill.
    pub const fn metric_mut(&mut self, metric: Metric) -> &mut SparseHistogram {
        &mut self.metrics[metric.index()]
    }

    /// Empties every histogram (see [`SparseHistogram::clear`]); header fields stay.
    pub fn clear(&mut self) {
        for histogram in &mut self.metrics {
            histogram.clear();
        }
    }

    /// Checks the configuration (what `hdrhistogram` accepts), the interval, and every `len`.
    ///
    /// # Errors
    /// The first [`SnapshotError`] found.
    pub fn validate(&self) -> Result<(), SnapshotError> {
        let (low, high, figures) = (
            self.lowest_discernible_ns,
            self.highest_trackable_ns,
            self.significant_figures,
        );
        if low < 1 || high < low.saturating_mul(2) || figures > 5 {
            return Err(SnapshotError::Config {
                lowest_ns: low,
                highest_ns: high,
                significant_figures: figures,
            });
        }
        if self.interval_end_ns < self.interval_start_ns {
            return Err(SnapshotError::Interval {
                start_ns: self.interval_start_ns,
                end_ns: self.interval_end_ns,
            });
        }
        for metric in Metric::ALL {
            let len = self.metric(metric).len;
            if len as usize > SPARSE_CAPACITY {
                return Err(SnapshotError::Len { metric, len });
            }
        }
        Ok(())
    }
}

impl Default for HistogramSnapshot {
    fn default() -> Self {
        Self::zeroed()
    }
}
