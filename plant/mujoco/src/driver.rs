//! [`MujocoDriver`]: a [`Robot`] in MuJoCo behind the [`Driver`] boundary
//! ([`Clocking::Stepped`] at MuJoCo's time step), so the shared protocol side runs it in
//! real time, plant-clocked and lockstep exactly as it runs the simulator.
//!
//! # Stepping
//! Torque mode is a zero-order hold, as in the simulator: the written τ is MuJoCo's
//! `qfrc_applied` (a generalized force, not clamped by MuJoCo) for every `mj_step` of a
//! [`Driver::step`], which takes ⌈duration / timestep⌉ equal sub-steps (five 1 ms steps
//! per 200 Hz control period). Safe modes recompute their torque every sub-step, like
//! the simulator's: hold τ = K_p·(q_entry − q) − K_d·q̇ + G(q), damp τ = G(q) − K_d·q̇,
//! clamped to the effort limits ([`SafeBehaviour`]), with G(q) and the gains of
//! [`SafeGains::scaled`] on the scenario's chain (the same bodies; `check` measures the agreement).
//!
//! # Failures
//! MuJoCo resets its state to the model's reference on a non-finite or huge
//! acceleration, position or velocity (and counts a warning); the driver checks those
//! counters and the state after every sub-step, puts back the state before the failed
//! sub-step, and returns [`SimError::Diverged`].
//!
//! # Joint stops and contact
//! Every entry of a chain joint with a MuJoCo range into its stop (q at or beyond a
//! limit) is counted per joint with the plant time of the first one, with the stops on
//! (`mujoco.limits`: MuJoCo holds the joint there, a soft constraint) or off (the joint
//! passes through, as in the simulator). With `mujoco.contact` on, after every sub-step
//! each contact involving the arm (a geom of a body other than the world's) is weighed by
//! its normal force, `mj_contactForce`'s first component in the contact frame [N], as
//! MuJoCo's solver found it in that sub-step (RK4: at its last stage): the strongest
//! over the sub-steps since the last [`Driver::take_contact`] is that period's
//! [`Contact`] (its pair as geom ids into [`Driver::contact_names`]: an arm geom's body
//! name, a scene geom's own name), and the run's first and strongest contacts and the
//! sub-steps in contact are kept. Nothing is logged in the loop:
//! [`MujocoDriver::events`] gives them after the run.

use crate::robot::{JointIndex, Robot};
use model::{ArmState, Chain, Limits};
use mujoco_rs::prelude::*;
use nalgebra::SVector;
use plant::driver::{
    Clocking, Contact, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode,
};
use plant::safe::{EffortLimits, SafeBehaviour, SafeGains};
use plant::sim::integrator::SimError;
use scenario::Scenario;

/// One joint's stop entries.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StopHits {
    /// Entries into a stop (sub-steps at which the joint came to its range's end).
    pub entries: u32,
    /// Plant time of the first entry [ns].
    pub first_ns: Option<u64>,
    /// Which end the first entry was at: true for the upper limit.
    pub first_upper: bool,
    /// Largest excursion past a limit [rad or m] (the stop is a soft constraint).
    pub max_excursion: f64,
}

/// One contact of the arm: when, how strong, between which geoms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactAt {
    /// Plant time at the end of the sub-step [ns].
    pub t_ns: u64,
    /// Its normal force [N].
    pub force: f64,
    /// The arm's geom (id).
    pub arm: usize,
    /// The other geom (id): the scene's, or another of the arm's.
    pub other: usize,
}

/// Contact between the arm and the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactLog {
    /// Sub-steps with at least one contact involving the arm.
    pub steps_in_contact: u64,
    /// The strongest contact of the first sub-step in contact.
    pub first: Option<ContactAt>,
    /// The strongest contact of the run.
    pub strongest: Option<ContactAt>,
    /// Most contacts involving the arm at once.
    pub max_contacts: usize,
}

/// What happened at the stops and in contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Events<const N: usize> {
    /// Whether the stops were on (MuJoCo's joint limits enabled).
    pub stops_on: bool,
    /// Per joint.
    pub stops: [StopHits; N],
    /// Contact with the scene.
    pub contact: ContactLog,
}

/// The MuJoCo arm as a [`Driver`].
#[derive(Debug)]
pub struct MujocoDriver<const N: usize> {
    data: MjData<Box<MjModel>>,
    index: [JointIndex; N],
    limited: [bool; N],
    range: [[f64; 2]; N],
    chain: Chain<N>,
    info: DriverInfo<N>,
    safe: SafeBehaviour<N>,
    tau: SVector<f64, N>,
    applied: SVector<f64, N>,
    time_ns: u64,
    at_stop: [bool; N],
    events: Events<N>,
    warnings: i32,
    timestep: f64,
    /// Per geom: it belongs to the arm (a body other than the world).
    arm_geom: Vec<bool>,
    /// Per geom: what a contact names it by ([`part_name`]).
    contact_names: Vec<String>,
    /// The contact since the last [`Driver::take_contact`].
    period: Contact,
}

/// Position, velocity and acceleration warnings: MuJoCo reset the state.
const RESET_WARNINGS: [MjtWarning; 3] = [
    MjtWarning::mjWARN_BADQPOS,
    MjtWarning::mjWARN_BADQVEL,
    MjtWarning::mjWARN_BADQACC,
];

impl<const N: usize> MujocoDriver<N> {
    /// The robot at the scenario's initial state, holding it, with
    /// [`SafeGains::scaled`] of the given stiffness and damping ratio. The description's
    /// names, position and effort limits are MuJoCo's (a joint without a MuJoCo range
    /// has infinite limits, without a force range no effort limit); velocity limits are
    /// the URDF's (MuJoCo has none).
    ///
    /// # Panics
    /// If `robot` is not the scenario's chain of N joints (as [`Robot::build`] makes it).
    #[must_use]
    pub fn new(
        robot: Robot,
        scenario: &Scenario,
        chain: Chain<N>,
        stiffness: f64,
        damping_ratio: f64,
    ) -> Self {
        let index: [JointIndex; N] = robot.joints.clone().try_into().expect("N chain joints");
        let m = &robot.model;
        let limited = index.map(|j| m.jnt_limited()[j.joint]);
        let range = index.map(|j| m.jnt_range()[j.joint]);
        let limits: [Limits; N] = core::array::from_fn(|i| {
            let j = index[i].joint;
            let (lower, upper) = if limited[i] {
                (range[i][0], range[i][1])
            } else {
                (f64::NEG_INFINITY, f64::INFINITY)
            };
            let effort = if m.jnt_actfrclimited()[j] {
                m.jnt_actfrcrange()[j][1].abs()
            } else {
                0.0
            };
            Limits {
                lower,
                upper,
                velocity: chain.joints()[i].limits.velocity,
                effort,
            }
        });
        let info = DriverInfo {
            kind: DriverKind::Simulator,
            clocking: Clocking::Stepped {
                physics_rate_hz: 1.0 / m.opt().timestep,
            },
            joint_names: robot.joint_names(),
            limits,
            safe_modes: vec![SafeMode::Hold, SafeMode::Damp],
            measures_torque: false,
        };
        let arm_geom: Vec<bool> = m.geom_bodyid().iter().map(|&b| b != 0).collect();
        let contact_names = arm_geom
            .iter()
            .enumerate()
            .map(|(g, &arm)| part_name(m, g, arm))
            .collect();
        let timestep = m.opt().timestep;
        let stops_on = m.opt().disableflags & MjtDisableBit::mjDSBL_LIMIT as i32 == 0;
        let initial = scenario.initial_state::<N>();
        let gains = SafeGains::scaled(&chain, &initial.q, stiffness, damping_ratio);
        let safe = SafeBehaviour::holding(gains, EffortLimits::from_limits(&limits), &initial.q);
        let mut driver = Self {
            data: MjData::new(Box::new(robot.model)),
            index,
            limited,
            range,
            chain,
            info,
            safe,
            tau: SVector::zeros(),
            applied: SVector::zeros(),
            time_ns: 0,
            at_stop: [false; N],
            events: Events {
                stops_on,
                stops: [StopHits::default(); N],
                contact: ContactLog::default(),
            },
            warnings: 0,
            timestep,
            arm_geom,
            contact_names,
            period: Contact::NONE,
        };
        driver.set_state(&initial);
        driver
    }

    /// The safe-mode gains.
    #[must_use]
    pub fn gains(&self) -> &SafeGains<N> {
        self.safe.gains()
    }

    /// Stop entries and contact so far.
    #[must_use]
    pub fn events(&self) -> &Events<N> {
        &self.events
    }

    /// MuJoCo's data (model and state), for rendering and checks.
    #[must_use]
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// The true joint state, in chain order.
    #[must_use]
    pub fn state(&self) -> ArmState<N> {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        ArmState {
            q: SVector::from_fn(|i, _| qpos[self.index[i].qpos]),
            qd: SVector::from_fn(|i, _| qvel[self.index[i].dof]),
        }
    }

    /// Puts the arm at `s` (and runs `mj_forward`).
    pub fn set_state(&mut self, s: &ArmState<N>) {
        for (i, j) in self.index.iter().enumerate() {
            self.data.qpos_mut()[j.qpos] = s.q[i];
            self.data.qvel_mut()[j.dof] = s.qd[i];
        }
        self.data.forward();
        self.warnings = self.reset_warnings();
    }

    fn reset_warnings(&self) -> i32 {
        let w = &self.data.ffi().warning;
        RESET_WARNINGS.iter().map(|&k| w[k as usize].number).sum()
    }

    /// The torque of the current safe behaviour at the true state; `None` in torque mode.
    #[must_use]
    pub fn safe_torque(&self) -> Option<SVector<f64, N>> {
        let ArmState { q, qd } = self.state();
        self.safe.torque(&q, &qd, || {
            self.chain
                .dynamics(&self.chain.kinematics(&q))
                .gravity_torques()
        })
    }

    /// One `mj_step` of `h` [s] under τ; on failure the state before it is put back.
    fn sub_step(&mut self, tau: &SVector<f64, N>, h: f64, t_ns: u64) -> Result<(), SimError> {
        if let Some(joint) = tau.iter().position(|t| !t.is_finite()) {
            return Err(SimError::NonFiniteTorque { joint });
        }
        let before = self.state();
        for (i, j) in self.index.iter().enumerate() {
            self.data.qfrc_applied_mut()[j.dof] = tau[i];
        }
        if self.data.model().opt().timestep != h {
            self.data.model_opt_mut().timestep = h;
        }
        self.data.step();
        let after = self.state();
        let warnings = self.reset_warnings();
        let finite = after.q.iter().chain(after.qd.iter()).all(|x| x.is_finite());
        if warnings != self.warnings || !finite {
            self.set_state(&before);
            return Err(SimError::Diverged);
        }
        self.note_events(&after, t_ns);
        Ok(())
    }

    fn note_events(&mut self, s: &ArmState<N>, t_ns: u64) {
        for i in 0..N {
            if !self.limited[i] {
                continue;
            }
            let [lo, hi] = self.range[i];
            let excursion = (lo - s.q[i]).max(s.q[i] - hi);
            let at = excursion >= 0.0;
            let hits = &mut self.events.stops[i];
            if at {
                hits.max_excursion = hits.max_excursion.max(excursion);
                if !self.at_stop[i] {
                    hits.entries += 1;
                    if hits.first_ns.is_none() {
                        hits.first_ns = Some(t_ns);
                        hits.first_upper = s.q[i] >= hi;
                    }
                }
            }
            self.at_stop[i] = at;
        }
        self.note_contacts(t_ns);
    }

    /// The contacts of the sub-step just taken, ending at `t_ns`: the strongest one
    /// involving the arm into the period's [`Contact`] and the run's [`ContactLog`].
    fn note_contacts(&mut self, t_ns: u64) {
        let mut strongest: Option<ContactAt> = None;
        let mut count = 0;
        for (i, c) in self.data.contact().iter().enumerate() {
            let geom = |k: usize| {
                usize::try_from(c.geom[k])
                    .ok()
                    .filter(|&g| g < self.arm_geom.len())
            };
            let (Some(g1), Some(g2)) = (geom(0), geom(1)) else {
                continue;
            };
            let (arm, other) = match (self.arm_geom[g1], self.arm_geom[g2]) {
                (true, _) => (g1, g2),
                (false, true) => (g2, g1),
                (false, false) => continue,
            };
            count += 1;
            let force = self.data.contact_force(i)[0].abs();
            if strongest.is_none_or(|s| force > s.force) {
                strongest = Some(ContactAt {
                    t_ns,
                    force,
                    arm,
                    other,
                });
            }
        }
        let Some(s) = strongest else {
            return;
        };
        if !self.period.in_contact || s.force > self.period.force {
            self.period = Contact {
                in_contact: true,
                force: s.force,
                pair: u16::try_from(s.arm)
                    .ok()
                    .zip(u16::try_from(s.other).ok())
                    .map(|(a, b)| [a, b]),
            };
        }
        let log = &mut self.events.contact;
        log.steps_in_contact += 1;
        log.max_contacts = log.max_contacts.max(count);
        log.first.get_or_insert(s);
        if log.strongest.is_none_or(|l| s.force > l.force) {
            log.strongest = Some(s);
        }
    }
}

impl<const N: usize> Driver<N> for MujocoDriver<N> {
    fn info(&self) -> &DriverInfo<N> {
        &self.info
    }

    fn read(&mut self) -> Reading<N> {
        let s = self.state();
        Reading {
            measured: s,
            actual: s,
            tau_measured: None,
            time_ns: self.time_ns,
        }
    }

    fn write(&mut self, tau: &SVector<f64, N>) -> Result<(), DriverFault> {
        self.safe.check_write()?;
        self.tau = *tau;
        Ok(())
    }

    fn enter_safe_mode(&mut self, mode: SafeMode) -> Result<(), DriverFault> {
        self.safe.enter(mode, &self.state().q);
        Ok(())
    }

    fn leave_safe_mode(&mut self) -> Result<(), DriverFault> {
        self.safe.leave();
        Ok(())
    }

    fn applied_torque(&self) -> Option<SVector<f64, N>> {
        Some(self.applied)
    }

    fn take_contact(&mut self) -> Contact {
        core::mem::replace(&mut self.period, Contact::NONE)
    }

    fn contact_names(&self) -> &[String] {
        &self.contact_names
    }

    fn step(&mut self, duration: f64) -> Result<(), DriverFault> {
        let steps = (duration / self.timestep - 1e-9).ceil().max(1.0) as usize;
        let h = duration / steps as f64;
        for i in 0..steps {
            let tau = self.safe_torque().unwrap_or(self.tau);
            let t_ns = self.time_ns + ((i + 1) as f64 * h * 1e9).round() as u64;
            self.sub_step(&tau, h, t_ns)?;
            if i == 0 {
                self.applied = tau;
            }
        }
        self.time_ns += (duration * 1e9).round() as u64;
        Ok(())
    }
}

/// What a contact names geom `g` by: an arm geom by its body (the URDF link), a scene
/// geom by its own name (a `[[mujoco.box]]`'s `name`), else `geom <g>`.
fn part_name(m: &MjModel, g: usize, arm: bool) -> String {
    let named = if arm {
        let body = usize::try_from(m.geom_bodyid()[g]).unwrap_or(0);
        m.id_to_name(MjtObjBase::mjOBJ_BODY, body)
    } else {
        m.id_to_name(MjtObjBase::mjOBJ_GEOM, g)
    };
    named
        .filter(|n| !n.is_empty())
        .map_or_else(|| format!("geom {g}"), str::to_owned)
}
