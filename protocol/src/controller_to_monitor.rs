//! Controller → monitor: [`Telemetry`], about 10 Hz. The controller publishes it without
//! blocking its loop; a monitor attaches and detaches at any time (history 1).
//!
//! Service: [`Topic::Telemetry`](crate::service::Topic::Telemetry).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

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
#[type_name("rac::protocol::v1::LatencyStats")]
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
#[type_name("rac::protocol::v1::Telemetry")]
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
    /// Ticks that missed their deadline (woke or finished after the next deadline).
    pub overruns: u64,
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
    /// Wake-up lateness: controller-clocked, wake time − deadline; plant-clocked and
    /// lockstep, wake time − `timestamp_ns` of the state that woke the loop.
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
            fault_count: 0,
            last_state_sequence: 0,
            last_command_sequence: 0,
            control_rate_hz: 0.0,
            position_error_m: 0.0,
            orientation_error_rad: 0.0,
            tip_position_desired_m: [0.0; 3],
            tip_position_actual_m: [0.0; 3],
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
