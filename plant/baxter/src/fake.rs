//! A fake Baxter for tests and rehearsals (`rac-fake-baxter`): the scenario's simulated arm
//! ([`SimulatedArm`], the project's plant model) behind Baxter's ROS interface as the
//! firmware presents it to a user:
//!
//! - `/robot/joint_states` at 100 Hz with every joint name of the robot (both arms, head,
//!   torso, in Baxter's alphabetical order), the simulated arm's joints among them;
//! - `/robot/limb/<side>/joint_command`: torque mode (3) applies τ plus the firmware's
//!   gravity compensation G(q) (on the plant's own chain) unless suppressed; position
//!   modes (1, 4) hold the commanded positions with a joint PD plus gravity compensation;
//!   velocity mode (2) is not simulated (the arm holds);
//! - `/robot/limb/<side>/suppress_gravity_compensation`: each message suppresses the
//!   gravity compensation for [`FakeSettings::suppress_timeout`];
//! - no command for [`FakeSettings::command_timeout`] (Baxter: 0.2 s): the arm leaves
//!   torque mode and holds its current position.
//!
//! The physics runs at the scenario's rate (1 kHz) on its own thread, in real time.

use crate::msg::{JointCommand, mode};
use nalgebra::SVector;
use plant::safe::{EffortLimits, SafeGains};
use plant::sim::arm::SimulatedArm;
use ros1::msg::JointState as RosJointState;
use scenario::{ConfigError, Scenario};

/// Every joint in Baxter's `/robot/joint_states`, in the order the robot sends them.
pub const BAXTER_JOINTS: [&str; 17] = [
    "head_nod", "head_pan", "left_e0", "left_e1", "left_s0", "left_s1", "left_w0", "left_w1",
    "left_w2", "right_e0", "right_e1", "right_s0", "right_s1", "right_w0", "right_w1", "right_w2",
    "torso_t0",
];

/// How the fake behaves.
#[derive(Clone, Debug, PartialEq)]
pub struct FakeSettings {
    /// Joint names left out of the joint states (a robot that lacks them).
    pub omit: Vec<String>,
    /// Simulated time from which `omit` applies [s] (0: from the start; later: a robot
    /// that loses joints mid-run).
    pub omit_after: f64,
    /// No joint command for this long [s]: hold position.
    pub command_timeout: f64,
    /// Each suppress message suppresses the gravity compensation for this long [s].
    pub suppress_timeout: f64,
    /// Added to the scenario's q₀ at start [rad], every arm joint.
    pub start_offset: f64,
    /// Position-mode stiffness per unit of effort limit [1/rad] (see [`SafeGains`]).
    pub stiffness: f64,
    /// Apply the URDF's joint damping and friction (a real arm has them; the paper
    /// scenario's plant does not).
    pub joint_losses: bool,
}

impl Default for FakeSettings {
    fn default() -> Self {
        Self {
            omit: Vec::new(),
            omit_after: 0.0,
            command_timeout: 0.2,
            suppress_timeout: 0.2,
            start_offset: 0.0,
            stiffness: 2.0,
            joint_losses: false,
        }
    }
}

/// What the arm is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FakeMode<const N: usize> {
    /// Joint torques [N·m], plus gravity compensation unless suppressed.
    Torque([f64; N]),
    /// Hold these joint positions [rad].
    Position([f64; N]),
}

impl<const N: usize> FakeMode<N> {
    /// The JointCommand mode number.
    #[must_use]
    pub fn number(&self) -> i32 {
        match self {
            Self::Torque(_) => mode::TORQUE_MODE,
            Self::Position(_) => mode::POSITION_MODE,
        }
    }
}

/// A change worth logging.
#[derive(Clone, Debug, PartialEq)]
pub enum FakeEvent {
    /// The mode changed (new JointCommand mode number, and why).
    Mode(i32, &'static str),
    /// Gravity compensation suppressed (true) or back (false).
    Suppressed(bool),
    /// A command was ignored.
    Ignored(String),
}

/// The fake robot's state (shared by the physics thread and the ROS callbacks).
pub struct FakeBaxter<const N: usize> {
    arm: SimulatedArm<N>,
    gains: SafeGains<N>,
    effort: EffortLimits<N>,
    arm_names: Vec<String>,
    /// Every published joint: its name, and the arm joint or its fixed position.
    full: Vec<(String, Result<usize, f64>)>,
    /// The same without the omitted joints (published from `omit_after` on).
    omitted: Vec<(String, Result<usize, f64>)>,
    settings: FakeSettings,
    mode: FakeMode<N>,
    last_command_s: f64,
    suppressed_until_s: f64,
    was_suppressed: bool,
    applied: SVector<f64, N>,
    seq: u32,
    commands: u64,
}

impl<const N: usize> FakeBaxter<N> {
    /// The arm of `scenario` (with its `[plant]` section) at q₀ (+ the start offset),
    /// enabled and holding in position mode.
    ///
    /// # Errors
    /// [`ConfigError`] if the scenario's arm cannot be built.
    pub fn new(scenario: &Scenario, settings: FakeSettings) -> Result<Self, ConfigError> {
        let mut s = scenario.clone();
        for q in &mut s.initial.q {
            *q += settings.start_offset;
        }
        s.plant.mismatch.joint_losses |= settings.joint_losses;
        let arm = SimulatedArm::<N>::from_scenario(&s)?;
        let gains = SafeGains::scaled(arm.plant_chain(), &arm.truth().q, settings.stiffness, 1.0);
        let effort = EffortLimits::from_limits(&arm.plant_chain().limits());
        let arm_names = scenario.chain.joint_names.clone();
        let mut all: Vec<String> = BAXTER_JOINTS.iter().map(|s| (*s).to_string()).collect();
        for n in &arm_names {
            if !all.contains(n) {
                all.push(n.clone());
            }
        }
        let slot = |n: &String| match arm_names.iter().position(|a| a == n) {
            Some(i) => Ok(i),
            // The other arm mirrors Baxter's usual untucked pose; head and torso at 0.
            None => Err(match n.as_str() {
                "left_s1" | "right_s1" => -0.55,
                "left_e1" | "right_e1" => 0.75,
                "left_w1" | "right_w1" => 1.26,
                _ => 0.0,
            }),
        };
        let full = all.iter().map(|n| (n.clone(), slot(n))).collect();
        let omitted = all
            .iter()
            .filter(|n| !settings.omit.contains(n))
            .map(|n| (n.clone(), slot(n)))
            .collect();
        let q = arm.truth().q;
        Ok(Self {
            arm,
            gains,
            effort,
            arm_names,
            full,
            omitted,
            settings,
            mode: FakeMode::Position(q.into()),
            last_command_s: 0.0,
            suppressed_until_s: f64::NEG_INFINITY,
            was_suppressed: false,
            applied: SVector::zeros(),
            seq: 0,
            commands: 0,
        })
    }

    /// The current mode.
    #[must_use]
    pub fn mode(&self) -> FakeMode<N> {
        self.mode
    }

    /// Joint commands taken.
    #[must_use]
    pub fn commands(&self) -> u64 {
        self.commands
    }

    /// Simulated time [s].
    #[must_use]
    pub fn time(&self) -> f64 {
        self.arm.time()
    }

    /// The arm's true joint positions [rad].
    #[must_use]
    pub fn q(&self) -> SVector<f64, N> {
        self.arm.truth().q
    }

    /// Takes a JointCommand at simulated time `now` [s].
    pub fn on_command(&mut self, c: &JointCommand, now: f64) -> Option<FakeEvent> {
        if c.command.len() != c.names.len() {
            return Some(FakeEvent::Ignored(format!(
                "{} values for {} names",
                c.command.len(),
                c.names.len()
            )));
        }
        let mut values = match self.mode {
            FakeMode::Position(p) => p,
            FakeMode::Torque(_) => self.arm.truth().q.into(),
        };
        let mut given = 0;
        for (name, v) in c.names.iter().zip(&c.command) {
            if let Some(i) = self.arm_names.iter().position(|a| a == name) {
                values[i] = *v;
                given += 1;
            }
        }
        if given == 0 {
            return Some(FakeEvent::Ignored(format!(
                "no joint of this limb in {:?}",
                c.names
            )));
        }
        if c.command.iter().any(|v| !v.is_finite()) {
            return Some(FakeEvent::Ignored("non-finite command".into()));
        }
        let next = match c.mode {
            mode::TORQUE_MODE if given == N => FakeMode::Torque(values),
            mode::TORQUE_MODE => {
                return Some(FakeEvent::Ignored(format!(
                    "torque mode needs all {N} joints, got {given}"
                )));
            }
            mode::POSITION_MODE | mode::RAW_POSITION_MODE => FakeMode::Position(values),
            mode::VELOCITY_MODE => {
                return Some(FakeEvent::Ignored("velocity mode is not simulated".into()));
            }
            m => return Some(FakeEvent::Ignored(format!("unknown mode {m}"))),
        };
        self.commands += 1;
        self.last_command_s = now;
        let changed = next.number() != self.mode.number();
        self.mode = next;
        changed.then_some(FakeEvent::Mode(next.number(), "command"))
    }

    /// Takes a suppress_gravity_compensation message at simulated time `now` [s].
    pub fn on_suppress(&mut self, now: f64) {
        self.suppressed_until_s = now + self.settings.suppress_timeout;
    }

    /// Whether gravity compensation is suppressed at `now` [s].
    #[must_use]
    pub fn suppressed(&self, now: f64) -> bool {
        now < self.suppressed_until_s
    }

    /// The torque the firmware applies now: the command's (clamped), or the position
    /// hold's, plus gravity compensation unless suppressed.
    fn torque(&self, now: f64) -> SVector<f64, N> {
        let state = self.arm.truth();
        let chain = self.arm.plant_chain();
        let mut tau = match self.mode {
            FakeMode::Torque(t) => SVector::from(t),
            FakeMode::Position(p) => self.gains.pd(&SVector::from(p), &state.q, &state.qd),
        };
        if !self.suppressed(now) {
            tau += chain
                .dynamics(&chain.kinematics(&state.q))
                .gravity_torques();
        }
        self.effort.clamp(&tau)
    }

    /// One physics step of `h` [s]; returns the events of this step.
    ///
    /// # Errors
    /// The simulation's error if it diverged.
    pub fn step(
        &mut self,
        h: f64,
        events: &mut Vec<FakeEvent>,
    ) -> Result<(), plant::sim::integrator::SimError> {
        let now = self.arm.time();
        if matches!(self.mode, FakeMode::Torque(_))
            && now - self.last_command_s > self.settings.command_timeout
        {
            self.mode = FakeMode::Position(self.arm.truth().q.into());
            events.push(FakeEvent::Mode(mode::POSITION_MODE, "command timeout"));
        }
        let suppressed = self.suppressed(now);
        if suppressed != self.was_suppressed {
            self.was_suppressed = suppressed;
            events.push(FakeEvent::Suppressed(suppressed));
        }
        let tau = self.torque(now);
        self.applied = tau;
        self.arm.advance(&tau, h)
    }

    /// The joint states to publish now (a sensor sample: the scenario's sensor model).
    pub fn joint_state(&mut self, stamp: (u32, u32), msg: &mut RosJointState) {
        let measured = self.arm.measure();
        self.seq = self.seq.wrapping_add(1);
        msg.seq = self.seq;
        msg.stamp = stamp;
        msg.frame_id.clear();
        let joints = if self.arm.time() >= self.settings.omit_after {
            &self.omitted
        } else {
            &self.full
        };
        msg.name.clear();
        msg.position.clear();
        msg.velocity.clear();
        msg.effort.clear();
        for (name, slot) in joints {
            msg.name.push(name.clone());
            match slot {
                Ok(i) => {
                    msg.position.push(measured.q[*i]);
                    msg.velocity.push(measured.qd[*i]);
                    msg.effort.push(self.applied[*i]);
                }
                Err(fixed) => {
                    msg.position.push(*fixed);
                    msg.velocity.push(0.0);
                    msg.effort.push(0.0);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const N: usize = 7;

    fn fake(settings: FakeSettings) -> FakeBaxter<N> {
        let s = Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/scenarios/paper.toml"),
        )
        .unwrap();
        FakeBaxter::new(&s, settings).unwrap()
    }

    fn run(f: &mut FakeBaxter<N>, seconds: f64) -> Vec<FakeEvent> {
        let mut events = Vec::new();
        for _ in 0..(seconds * 1000.0).round() as usize {
            f.step(0.001, &mut events).unwrap();
        }
        events
    }

    fn torque(f: &FakeBaxter<N>, tau: [f64; N]) -> JointCommand {
        JointCommand {
            mode: mode::TORQUE_MODE,
            command: tau.to_vec(),
            names: f.arm_names.clone(),
        }
    }

    #[test]
    fn it_holds_in_position_mode_and_publishes_every_joint() {
        let mut f = fake(FakeSettings {
            omit: vec!["right_w2".into()],
            ..FakeSettings::default()
        });
        let q0 = f.q();
        assert!(run(&mut f, 1.0).is_empty());
        assert!((f.q() - q0).amax() < 1e-3, "{}", (f.q() - q0).amax());
        let mut msg = RosJointState::default();
        f.joint_state((1, 2), &mut msg);
        assert_eq!(msg.name.len(), 16);
        assert!(!msg.name.iter().any(|n| n == "right_w2"));
        let s0 = msg.name.iter().position(|n| n == "right_s0").unwrap();
        assert_eq!(msg.position[s0], f.arm.truth().q[0]);
    }

    #[test]
    fn torque_mode_adds_gravity_unless_suppressed_and_times_out_to_a_hold() {
        let mut f = fake(FakeSettings::default());
        let q0 = f.q();
        // Zero torque with the firmware's compensation: the arm floats (stays near q0).
        assert_eq!(
            f.on_command(&torque(&f, [0.0; N]), 0.0),
            Some(FakeEvent::Mode(mode::TORQUE_MODE, "command"))
        );
        let mut events = Vec::new();
        for _ in 0..100 {
            f.on_command(&torque(&f, [0.0; N]), f.time());
            f.step(0.001, &mut events).unwrap();
        }
        assert!(events.is_empty(), "{events:?}");
        assert!((f.q() - q0).amax() < 1e-3);
        // Suppressed: zero torque lets it fall.
        for _ in 0..100 {
            let now = f.time();
            f.on_suppress(now);
            f.on_command(&torque(&f, [0.0; N]), now);
            f.step(0.001, &mut events).unwrap();
        }
        assert_eq!(events, vec![FakeEvent::Suppressed(true)]);
        assert!((f.q() - q0).amax() > 5e-3, "{}", (f.q() - q0).amax());
        // Silence: gravity compensation back, then the hold.
        let events = run(&mut f, 0.5);
        assert_eq!(events.len(), 2, "{events:?}");
        assert!(events.contains(&FakeEvent::Suppressed(false)));
        assert!(events.contains(&FakeEvent::Mode(mode::POSITION_MODE, "command timeout")));
        assert_eq!(f.mode().number(), mode::POSITION_MODE);
    }
}
