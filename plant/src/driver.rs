//! The driver boundary: the ROBOT side of a plant process, behind one trait, so that the
//! protocol side ([`crate::endpoint`]: iceoryx2, handshake, watchdog, safe-state rules, lockstep)
//! is shared by the simulator and by any hardware bridge.
//!
//! ```text
//!   controller ──iceoryx2── protocol side (node.rs) ──Driver──▶ SimDriver (this crate)
//!                            watchdog, flags, lockstep           or a hardware bridge
//! ```
//!
//! # Contract
//! Units are SI and joint space throughout, in chain order (index 0 = the joint nearest the
//! base): q in rad (revolute) or m (prismatic), q̇ in rad/s or m/s, τ in N·m or N. Every
//! method is called from the one thread that runs the plant loop (iceoryx2 ports are not
//! `Send`, and a driver need not be either). Inside the loop no method may allocate, log or
//! block, except the designed waits: [`Driver::step`] of a stepped driver and
//! [`Driver::wait_sample`] of a robot-clocked one.
//!
//! Who calls what when, per loop iteration:
//! 1. [`Clocking::Stepped`] (the simulator): the protocol side owns the clock. In real time it
//!    sleeps to the next absolute deadline at the physics rate; in lockstep it waits for the
//!    command that answers the last state. Robot-clocked ([`Clocking::Robot`], hardware): it
//!    calls [`Driver::wait_sample`], which returns when the robot has a new sample.
//! 2. When a sensor sample is due: [`Driver::read`], exactly once per published state (a
//!    simulated sensor draws its noise there, and its delay counts these calls).
//! 3. After deciding on the newest command: [`Driver::write`] (torque mode) or
//!    [`Driver::enter_safe_mode`] / [`Driver::leave_safe_mode`] on a transition.
//! 4. Stepped drivers only: [`Driver::step`] advances the robot under the torque of the
//!    current mode, for one physics step (real time) or one control period (lockstep).
//!
//! The driver starts in [`SafeMode::Hold`] at its initial state (the protocol side enters
//! its configured safe mode before the first iteration anyway). Faults are returned as
//! [`DriverFault`]s from the call that meets them; the protocol side latches them, enters
//! its safe state and reports them on the wire.

use core::time::Duration;
use model::ArmState;
use model::Limits;
use nalgebra::SVector;

/// What is behind the driver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriverKind {
    /// A simulation: the protocol side sets its time.
    Simulator,
    /// A real robot, through its own interface (e.g. ROS).
    HardwareBridge,
}

/// Who sets the rate of the plant loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Clocking {
    /// The protocol side steps the robot with [`Driver::step`]: in real time one physics
    /// step per deadline at `physics_rate_hz`, in lockstep one control period per command.
    /// The sensor rate is the protocol side's choice.
    Stepped {
        /// Rate of the physics steps in real time [Hz] (the integrator's step is at most
        /// its inverse in every mode).
        physics_rate_hz: f64,
    },
    /// The robot sets the rate: [`Driver::wait_sample`] returns once per robot sample, e.g.
    /// Baxter's joint states over ROS at 100 Hz. No lockstep.
    Robot {
        /// Rate of the robot's samples [Hz].
        sensor_rate_hz: f64,
        /// Rate at which the robot's own controller runs [Hz] (Baxter's joint controllers:
        /// 1 kHz), reported as the description's physics rate.
        driver_rate_hz: f64,
    },
}

/// A behaviour the robot side runs by itself, without torque commands: the plant's safe
/// state, and `Mode::Hold` commands (which hold without a fault).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafeMode {
    /// Hold the position at which the mode was entered (simulator: joint PD plus gravity
    /// compensation; Baxter: position mode at the current pose).
    Hold,
    /// Come to rest: gravity compensation plus joint damping, no position target.
    Damp,
}

/// What the driver tells about itself at set-up (the robot description of the handshake).
#[derive(Clone, Debug, PartialEq)]
pub struct DriverInfo<const N: usize> {
    /// Simulator or hardware bridge.
    pub kind: DriverKind,
    /// Who sets the rate.
    pub clocking: Clocking,
    /// Joint names, base → tip (N of them), as the robot names them.
    pub joint_names: Vec<String>,
    /// Position, velocity and effort limits per joint (a velocity or effort limit of 0
    /// means none; continuous joints have infinite position limits).
    pub limits: [Limits; N],
    /// The safe modes [`Driver::enter_safe_mode`] accepts.
    pub safe_modes: Vec<SafeMode>,
    /// True if [`Reading::tau_measured`] is ever `Some`.
    pub measures_torque: bool,
}

/// One sensor sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading<const N: usize> {
    /// What the sensors report (with the simulated sensor's delay and noise): what the
    /// controller gets.
    pub measured: ArmState<N>,
    /// The best knowledge of the actual state: the simulator's true state, a hardware
    /// bridge's measurement. For recording, never sent.
    pub actual: ArmState<N>,
    /// Measured joint torques [N·m or N], if the robot has torque sensing.
    pub tau_measured: Option<SVector<f64, N>>,
    /// When the sample was taken, on the plant's time base [ns]: simulated time since the
    /// start for a simulator (whole steps, so k control periods are exactly k·T), the
    /// robot's measurement time for a bridge (`CLOCK_MONOTONIC` if it gives none).
    pub time_ns: u64,
}

/// Contact between the arm and its surroundings over the period a [`Reading`] ends (the
/// steps since the previous [`Driver::take_contact`]): what the protocol side puts in the
/// state's `StatusFlags::CONTACT` and `contact_force`, and what a plant's recording names.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Contact {
    /// The arm touched something during the period.
    pub in_contact: bool,
    /// The largest normal force of a contact on the arm over the period [N] (0 without
    /// contact).
    pub force: f64,
    /// The two parts of that contact, as indices into [`Driver::contact_names`], the arm's
    /// first; `None` if the driver does not say.
    pub pair: Option<[u16; 2]>,
}

impl Contact {
    /// No contact over the period (what a driver without contact sensing reports).
    pub const NONE: Self = Self {
        in_contact: false,
        force: 0.0,
        pair: None,
    };
}

/// A fault on the robot side. Small and `Copy`: it is returned from inside the loop.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum DriverFault {
    /// The simulation cannot go on (diverged, singular dynamics, non-finite torque); its
    /// state is left as it was before the failed step.
    #[error("simulation: {0}")]
    Simulation(#[from] crate::sim::integrator::SimError),
    /// A joint left its position limits.
    #[error("joint {joint} left its position limits")]
    JointLimit {
        /// Joint index.
        joint: usize,
    },
    /// A joint exceeded its velocity limit.
    #[error("joint {joint} exceeded its velocity limit")]
    VelocityLimit {
        /// Joint index.
        joint: usize,
    },
    /// A robot-clocked driver had no sample within ten sensor periods (a silent robot).
    #[error("no sample from the robot within ten sensor periods")]
    NoSample,
    /// The hardware reported an error (e-stop, lost connection, mode refused); `code` is
    /// the bridge's own.
    #[error("hardware error {code}")]
    Hardware {
        /// Bridge-specific code.
        code: u32,
    },
    /// The call does not apply to this driver (e.g. `step` on a robot-clocked one, or an
    /// unsupported safe mode).
    #[error("not supported by this driver")]
    Unsupported,
}

/// The robot side of a plant process. See the [module docs](self) for the calling order.
pub trait Driver<const N: usize> {
    /// What the robot is: names, limits, kind, clocking, safe modes. Called at set-up; the
    /// answer must not change afterwards.
    fn info(&self) -> &DriverInfo<N>;

    /// Takes one sensor sample of the current state. Called exactly once per published
    /// state, after the iteration's wait and before its command is applied (so the sample
    /// shows the effect of every command applied before it).
    fn read(&mut self) -> Reading<N>;

    /// Torque mode: applies τ [N·m or N] from now until the next `write`, zero-order hold
    /// (a simulator: during the following [`step`](Self::step)s; a bridge: sends it to the
    /// robot at once). Called only in torque mode, i.e. after
    /// [`leave_safe_mode`](Self::leave_safe_mode); τ is finite and has been checked.
    ///
    /// # Errors
    /// A [`DriverFault`] if the robot refuses it.
    fn write(&mut self, tau: &SVector<f64, N>) -> Result<(), DriverFault>;

    /// Switches to a behaviour the robot side runs by itself until
    /// [`leave_safe_mode`](Self::leave_safe_mode): [`SafeMode::Hold`] latches the position
    /// at this call. Called on the transition only (not every iteration); entering the mode
    /// it is already in re-latches the hold position.
    ///
    /// # Errors
    /// [`DriverFault::Unsupported`] for a mode not in [`DriverInfo::safe_modes`], or what
    /// the robot reports.
    fn enter_safe_mode(&mut self, mode: SafeMode) -> Result<(), DriverFault>;

    /// Back to torque mode; the protocol side calls [`write`](Self::write) right after.
    ///
    /// # Errors
    /// A [`DriverFault`] if the robot refuses (it then stays in its safe mode).
    fn leave_safe_mode(&mut self) -> Result<(), DriverFault>;

    /// The torque applied at the start of the most recent step or cycle [N·m or N]: the
    /// commanded τ in torque mode, the safe behaviour's torque (its first sub-step's) in a
    /// safe mode; `None` if the robot does not say (e.g. in position mode). For recording.
    fn applied_torque(&self) -> Option<SVector<f64, N>>;

    /// The contact over the steps since the previous call (which starts the next
    /// period's), taken right after each [`read`](Self::read) of a published state.
    /// [`Contact::NONE`] by default: a driver that senses no contact.
    fn take_contact(&mut self) -> Contact {
        Contact::NONE
    }

    /// The names [`Contact::pair`] indexes (the MuJoCo plant: per geom, the arm's body or
    /// the scene's geom); empty by default.
    fn contact_names(&self) -> &[String] {
        &[]
    }

    /// [`Clocking::Stepped`] only: advances the robot by `duration` [s] under the current
    /// mode: in torque mode the written τ held for the whole duration in one integration
    /// call (sub-steps of at most the physics step inside); in a safe mode the safe torque
    /// recomputed every physics step. Advances [`Reading::time_ns`] by `duration` rounded
    /// to whole ns. On error the state is that of the last sub-step that succeeded and
    /// the time does not advance.
    ///
    /// # Errors
    /// A [`DriverFault`] if the step fails; [`DriverFault::Unsupported`] by default.
    fn step(&mut self, duration: f64) -> Result<(), DriverFault> {
        let _ = duration;
        Err(DriverFault::Unsupported)
    }

    /// [`Clocking::Robot`] only: blocks until the robot has a sample newer than the last
    /// [`read`](Self::read) (`Ok(true)`), or `timeout` passed (`Ok(false)`).
    ///
    /// # Errors
    /// A [`DriverFault`] from the robot; [`DriverFault::Unsupported`] by default.
    fn wait_sample(&mut self, timeout: Duration) -> Result<bool, DriverFault> {
        let _ = timeout;
        Err(DriverFault::Unsupported)
    }
}
