//! A ros2_control arm in effort mode as a [`Driver`]: the robot side of
//! `rac-ros2-bridge`. The protocol side (iceoryx2, handshake, session, watchdog, the
//! robot-clocked loop) is [`plant::endpoint`], the same as every plant's.
//!
//! ```text
//!  joint_states ──receiver thread──▶ newest sample ──▶ wait_sample / read ─┐ endpoint loop
//!  (sensor_msgs/JointState)  (take, map names)  (triple buffer, unpark)    │ (iceoryx2 to
//!                                                                          │ the controller)
//!  /<controller>/commands ◀──writer thread◀── newest effort ◀── write / safe effort ┘
//!  (std_msgs/Float64MultiArray)           (triple buffer, unpark)
//! ```
//!
//! - **State in** ([`crate::link`]): the receiver thread takes each `JointState`, picks
//!   the chain's joints by name (any order; other joints ignored; a message with none of
//!   them is another publisher's and ignored, one with some but not all is a fault) and
//!   hands the newest sample to the loop through a triple buffer, waking it. Each fresh
//!   sample is one state ([`Clocking::Robot`]): the robot's rate is the loop's.
//! - **Efforts out**: [`Driver::write`] posts the controller's τ (or τ − G_model(q) with
//!   [`Gravity::Robot`]), clamped to the chain's effort limits, to the writer thread,
//!   which publishes it once. The robot's `forward_command_controller` applies it until
//!   the next one, so a state the controller did not answer in time runs on the previous
//!   effort (the protocol side flags it `COMMAND_HELD`).
//! - **Safe state**: the configured behaviour ([`SafeKind`]: damp, zero or hold) is
//!   computed by the bridge from each fresh sample and published like a command, so the
//!   arm is damped (or held) by the bridge as long as joint states come. With no fresh
//!   sample (the robot silent) the bridge sends the effort that needs no state: zero with
//!   [`Gravity::Robot`], G(q) at the last pose with [`Gravity::Controller`] (never a
//!   damping term on a stale velocity).
//! - **Robot lost**: joint states silent for `state_timeout_s` (default ten sensor
//!   periods, the shared loop's rule) is a fault (the protocol side's
//!   [`DriverFault::NoSample`]: the safe state, published to the controller); silent for
//!   `lost_timeout_s`, the driver sets the stop flag and the bridge exits (status 4,
//!   `PeerLost`). [`Driver::wait_sample`] therefore waits up to the larger of the loop's
//!   timeout and `state_timeout_s`.
//! - **At exit** (drop) the last effort sent is the stateless one above, so the
//!   forward_command_controller, which holds it, does not keep a controller torque.
//!
//! Nothing in the loop's calls allocates, logs or blocks: they copy fixed-size samples
//! and commands through the triple buffers; decoding, name mapping and serialization run
//! on the two threads.

use crate::config::{BridgeFile, Gravity, SafeKind};
use crate::gains::{Gains, finite};
use crate::joints::{Sample, code};
use crate::link::{Command, Link, LinkError};
use core::time::Duration;
use model::{ArmState, Chain};
use nalgebra::SMatrix;
use nalgebra::SVector;
use plant::driver::{Clocking, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode};
use plant::safe::EffortLimits;
use rt::monotonic_ns;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// What the arm is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Behaviour<const N: usize> {
    /// The controller's τ.
    Torque,
    /// Holding the pose of entry [rad or m].
    Hold { target: SVector<f64, N> },
    /// The configured damp (or zero) behaviour.
    Damp,
}

/// The safe modes' parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
struct SafeParams<const N: usize> {
    kind: SafeKind,
    gains: Gains,
    effort: EffortLimits<N>,
}

/// A ros2_control arm over ROS 2 ([`Clocking::Robot`]: its joint states set the rate).
pub struct Ros2Driver<const N: usize> {
    info: DriverInfo<N>,
    link: Link<N>,
    chain: Chain<N>,
    gravity: Gravity,
    safe: SafeParams<N>,
    behaviour: Behaviour<N>,
    /// The newest good sample read.
    last: Sample<N>,
    /// When the loop read it [ns].
    read_ns: u64,
    /// G_model(q) at `last` [N·m or N].
    g: SVector<f64, N>,
    /// H_model(q) at `last` (in the safe modes) [kg·m² or kg].
    h: SMatrix<f64, N, N>,
    /// The controller's last τ.
    tau: SVector<f64, N>,
    /// The total safe effort last computed (for [`Driver::applied_torque`]).
    safe_tau: SVector<f64, N>,
    /// `seq` of the sample the last safe effort was computed from (0: the stateless one).
    safe_seq: u64,
    /// No fresh sample since the last `wait_sample` timed out.
    stale: bool,
    q0: SVector<f64, N>,
    start_tolerance: f64,
    /// Silence before the safe state, and before the robot is lost [ns].
    state_timeout_ns: u64,
    lost_after_ns: u64,
    /// When the newest sample (good or faulty) came [ns].
    heard_ns: u64,
    lost: bool,
    stop_on_loss: Option<Arc<AtomicBool>>,
    refusals: u64,
}

impl<const N: usize> Ros2Driver<N> {
    /// Joins the ROS 2 domain, waits for the robot (joint states with every joint of
    /// `joint_names` at the configured rate, a subscriber on the command topic: see
    /// [`Link::start`]) and starts in the configured safe behaviour.
    ///
    /// `chain` is the controller's model (limits, G(q)); `q0` the scenario's start
    /// configuration; `gains` those of the safe behaviours ([`Gains::of`]).
    ///
    /// # Errors
    /// [`LinkError`]: ROS 2 could not be joined, no robot, missing joints, another rate,
    /// nobody listening to the efforts.
    pub fn connect(
        cfg: &BridgeFile,
        chain: Chain<N>,
        joint_names: &[String],
        q0: SVector<f64, N>,
        gains: Gains,
    ) -> Result<Self, LinkError> {
        let link = Link::start(cfg, joint_names)?;
        let limits = chain.limits();
        let effort = EffortLimits::from_limits(&limits);
        let info = DriverInfo {
            kind: DriverKind::HardwareBridge,
            clocking: Clocking::Robot {
                sensor_rate_hz: cfg.sensor_rate_hz,
                driver_rate_hz: cfg.sensor_rate_hz,
            },
            joint_names: joint_names.to_vec(),
            limits,
            safe_modes: vec![SafeMode::Hold, SafeMode::Damp],
            measures_torque: link.first().has_effort,
        };
        let last = link.first();
        let mut driver = Self {
            info,
            link,
            chain,
            gravity: cfg.gravity,
            safe: SafeParams {
                kind: cfg.safe.behaviour,
                gains,
                effort,
            },
            behaviour: Behaviour::Damp,
            last,
            read_ns: 0,
            g: SVector::zeros(),
            h: SMatrix::zeros(),
            tau: SVector::zeros(),
            safe_tau: SVector::zeros(),
            safe_seq: 0,
            stale: false,
            q0,
            start_tolerance: cfg.start_tolerance_rad,
            state_timeout_ns: (cfg.state_timeout() * 1e9) as u64,
            lost_after_ns: (cfg.lost_timeout_s * 1e9) as u64,
            heard_ns: last.rx_ns,
            lost: false,
            stop_on_loss: None,
            refusals: 0,
        };
        driver.model_at_last(true);
        driver.enter(cfg.safe.mode());
        Ok(driver)
    }

    /// Sets `stop` once the robot is lost, so that the loop ends and the process says so.
    pub fn stop_when_lost(&mut self, stop: Arc<AtomicBool>) {
        self.stop_on_loss = Some(stop);
    }

    /// True once the joint states were silent for `lost_timeout_s`.
    #[must_use]
    pub fn lost(&self) -> bool {
        self.lost
    }

    /// The ROS 2 side: latency, counts.
    #[must_use]
    pub fn link(&self) -> &Link<N> {
        &self.link
    }

    /// G_model(q) at the newest sample, and H_model(q) if `inertia` (the safe behaviours
    /// need it, torque mode does not).
    fn model_at_last(&mut self, inertia: bool) {
        let kin = self.chain.kinematics(&SVector::from(self.last.q));
        let dynamics = self.chain.dynamics(&kin);
        self.g = dynamics.gravity_torques();
        if inertia {
            self.h = dynamics.mass_matrix();
        }
    }

    /// The robot's own part of the joint's effort, which is not sent: G_model(q) with
    /// [`Gravity::Robot`], else 0.
    fn robot_part(&self) -> SVector<f64, N> {
        match self.gravity {
            Gravity::Robot => self.g,
            Gravity::Controller => SVector::zeros(),
        }
    }

    /// Publishes `total` (the effort at the joints) less the robot's own part, clamped.
    fn send(&mut self, kind: Command, total: &SVector<f64, N>) {
        let out = self.safe.effort.clamp(&(total - self.robot_part()));
        let out = if kind == Command::Stateless && self.gravity == Gravity::Robot {
            SVector::zeros()
        } else {
            out
        };
        self.link
            .post(kind, out.into(), self.last.rx_ns, self.read_ns);
    }

    /// The safe behaviour's total effort from the newest sample, sent once per sample;
    /// without a fresh sample the stateless effort (module docs).
    fn send_safe(&mut self) {
        if self.stale {
            if self.safe_seq != 0 {
                self.safe_seq = 0;
                self.safe_tau = finite(&self.g);
                let tau = self.safe_tau;
                self.send(Command::Stateless, &tau);
            }
            return;
        }
        if self.last.seq == self.safe_seq {
            return;
        }
        self.safe_seq = self.last.seq;
        let (q, qd) = (SVector::from(self.last.q), SVector::from(self.last.qd));
        let gains = &self.safe.gains;
        self.safe_tau = match self.behaviour {
            Behaviour::Torque => return,
            Behaviour::Hold { target } => gains.hold(&target, &q, &qd, &self.g, &self.h),
            Behaviour::Damp => gains.damp(&qd, &self.g, &self.h),
        };
        let tau = self.safe_tau;
        let kind = if self.safe.kind == SafeKind::Zero && self.behaviour == Behaviour::Damp {
            Command::Stateless
        } else {
            Command::Safe
        };
        self.send(kind, &tau);
    }

    fn enter(&mut self, mode: SafeMode) {
        if self.behaviour == Behaviour::Torque {
            self.model_at_last(true);
        }
        self.behaviour = match mode {
            SafeMode::Hold => Behaviour::Hold {
                target: SVector::from(self.last.q),
            },
            SafeMode::Damp => Behaviour::Damp,
        };
        // A new behaviour: its effort for the newest sample goes out at once.
        self.safe_seq = u64::MAX;
        self.send_safe();
    }

    /// Counts a refusal of torque mode; true if it is to be logged.
    fn refused(&mut self) -> bool {
        self.refusals += 1;
        self.refusals % 1000 == 1
    }
}

impl<const N: usize> Drop for Ros2Driver<N> {
    fn drop(&mut self) {
        // The forward_command_controller holds the last effort: leave it the stateless
        // one, never a controller torque or a damping term.
        self.stale = true;
        self.safe_seq = u64::MAX;
        self.behaviour = Behaviour::Damp;
        self.send_safe();
        self.link.flush(Duration::from_millis(200));
    }
}

impl<const N: usize> Driver<N> for Ros2Driver<N> {
    fn info(&self) -> &DriverInfo<N> {
        &self.info
    }

    fn read(&mut self) -> Reading<N> {
        if let Some(s) = self.link.newest()
            && s.seq > self.last.seq
            && s.fault == 0
        {
            self.last = s;
            self.stale = false;
            self.model_at_last(self.behaviour != Behaviour::Torque);
        }
        self.read_ns = monotonic_ns();
        if self.behaviour != Behaviour::Torque {
            self.send_safe();
        }
        let s = &self.last;
        let state = ArmState {
            q: SVector::from(s.q),
            qd: SVector::from(s.qd),
        };
        Reading {
            measured: state,
            actual: state,
            tau_measured: s.has_effort.then(|| SVector::from(s.effort)),
            time_ns: if s.stamp_ns > 0 { s.stamp_ns } else { s.rx_ns },
        }
    }

    fn write(&mut self, tau: &SVector<f64, N>) -> Result<(), DriverFault> {
        if self.behaviour != Behaviour::Torque {
            return Err(DriverFault::Unsupported);
        }
        self.tau = *tau;
        self.send(Command::Torque, tau);
        Ok(())
    }

    fn enter_safe_mode(&mut self, mode: SafeMode) -> Result<(), DriverFault> {
        self.enter(mode);
        Ok(())
    }

    fn leave_safe_mode(&mut self) -> Result<(), DriverFault> {
        if self.stale {
            return Err(DriverFault::NoSample);
        }
        if self.start_tolerance > 0.0 {
            let error = (SVector::from(self.last.q) - self.q0).amax();
            if error > self.start_tolerance {
                if self.refused() {
                    tracing::error!(
                        error_rad = error,
                        tolerance_rad = self.start_tolerance,
                        refusals = self.refusals,
                        "torque mode refused: the arm is not at the scenario's start pose (bring it there with the robot's own controllers first)"
                    );
                }
                return Err(DriverFault::Hardware {
                    code: code::START_POSE,
                });
            }
        }
        self.behaviour = Behaviour::Torque;
        Ok(())
    }

    fn applied_torque(&self) -> Option<SVector<f64, N>> {
        Some(match self.behaviour {
            Behaviour::Torque => self.tau,
            _ => self.safe_tau,
        })
    }

    /// Waits up to the larger of `timeout` (the loop's ten sensor periods) and the
    /// configured `state_timeout_s` (module docs).
    fn wait_sample(&mut self, timeout: Duration) -> Result<bool, DriverFault> {
        let wait = (timeout.as_nanos() as u64).max(self.state_timeout_ns);
        let deadline = monotonic_ns().saturating_add(wait);
        loop {
            if let Some(s) = self.link.newest()
                && s.seq > self.last.seq
            {
                self.heard_ns = s.rx_ns;
                if s.fault != 0 {
                    // Reported once; the pose stays the last good one, too old for a
                    // damping term.
                    self.last.seq = s.seq;
                    self.stale = true;
                    return Err(DriverFault::Hardware { code: s.fault });
                }
                return Ok(true);
            }
            let now = monotonic_ns();
            if now.saturating_sub(self.heard_ns) >= self.lost_after_ns {
                self.stale = true;
                if !self.lost {
                    self.lost = true;
                    if let Some(stop) = &self.stop_on_loss {
                        stop.store(true, Ordering::Relaxed);
                    }
                }
                return Err(DriverFault::Hardware {
                    code: code::ROBOT_LOST,
                });
            }
            if now >= deadline {
                self.stale = true;
                return Ok(false);
            }
            self.link.park(Duration::from_nanos(deadline - now));
        }
    }
}
