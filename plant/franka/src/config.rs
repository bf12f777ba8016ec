//! The bridge's settings file (`configs/bridges/franka*.toml`): where the robot is, the
//! real-time policy, the watchdog, the torque shaping libfranka applies (rate limiter,
//! low-pass filter), the collision thresholds set at start, and the start-up checks.

use scenario::check::{Invalid, Origin, Range};
use serde::Deserialize;
use std::path::Path;

/// Joints of a Franka arm.
pub const JOINTS: usize = 7;

/// The robot's collision thresholds (`SetCollisionBehavior`, set once at start): a joint
/// torque or a Cartesian force beyond the upper threshold stops the robot with a reflex
/// (`joint_reflex`, `cartesian_reflex`); beyond the lower one it reports a contact. The same
/// values are used while accelerating and at nominal speed.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Collision {
    /// Lower joint torque thresholds [N·m], joints 1 … 7.
    pub lower_torque_nm: [f64; JOINTS],
    /// Upper joint torque thresholds [N·m].
    pub upper_torque_nm: [f64; JOINTS],
    /// Lower Cartesian force thresholds (x, y, z [N], roll, pitch, yaw [N·m]).
    pub lower_force: [f64; 6],
    /// Upper Cartesian force thresholds.
    pub upper_force: [f64; 6],
}

impl Default for Collision {
    /// libfranka's examples (`examples_common.cpp`, `setDefaultBehavior`) use 20 N·m / 20 N
    /// and up; the upper values here are those of its `generate_joint_position_motion`.
    fn default() -> Self {
        Self {
            lower_torque_nm: [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0],
            upper_torque_nm: [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0],
            lower_force: [20.0, 20.0, 20.0, 25.0, 25.0, 25.0],
            upper_force: [20.0, 20.0, 20.0, 25.0, 25.0, 25.0],
        }
    }
}

/// How the bridge shapes each torque before it goes to the robot, as libfranka's
/// `Robot::control(torque callback, limit_rate, cutoff_frequency)` does.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shaping {
    /// First-order low-pass on τ against the robot's last `tau_J_d` [Hz]; 1000 (libfranka's
    /// `kMaxCutoffFrequency`) switches it off. libfranka's default is 100.
    pub cutoff_frequency_hz: f64,
    /// Limit dτ/dt to `franka::MAX_TORQUE_RATE` (1000 N·m/s less a float32 margin), against
    /// the robot's last `tau_J_d`: a faster change makes the robot stop with
    /// `controller_torque_discontinuity`.
    pub limit_rate: bool,
}

impl Default for Shaping {
    fn default() -> Self {
        Self {
            cutoff_frequency_hz: franka::DEFAULT_CUTOFF_FREQUENCY,
            limit_rate: true,
        }
    }
}

/// The settings file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeFile {
    /// The robot's FCI address, `host` or `host:port` (the arm's control network,
    /// e.g. `172.16.0.2`; franky-sim: a loopback address).
    pub robot: String,
    /// The controller's period [s] (`--timing plant`: the robot's 1 ms; a controller on its
    /// own clock at 200 Hz: 0.005), for the watchdog; default 0.001.
    #[serde(default)]
    pub control_period_s: Option<f64>,
    /// Watchdog: control periods without a fresh command before the safe state. Until
    /// then every FCI cycle without a fresh command gets the last one again (held).
    #[serde(default = "default_timeout_periods")]
    pub command_timeout_periods: u32,
    /// Torque mode is refused unless every joint is within this of the scenario's q₀
    /// [rad]; 0 switches the check off.
    #[serde(default = "default_start_tolerance")]
    pub start_tolerance_rad: f64,
    /// `--move-to-start`: peak joint speed of the robot's joint-position motion [rad/s].
    #[serde(default = "default_move_speed")]
    pub move_speed_rad_s: f64,
    /// The longest the bridge waits for the robot's answer to the connection or to a
    /// command (franka-rs bounds none of them) [s]; during the move to the start pose, for
    /// the motion's next state. Then the bridge closes the connection and says which answer
    /// did not come (exit status 4).
    #[serde(default = "default_response_timeout")]
    pub response_timeout_s: f64,
    /// Torque shaping.
    #[serde(default)]
    pub shaping: Shaping,
    /// Collision thresholds.
    #[serde(default)]
    pub collision: Collision,
}

fn default_timeout_periods() -> u32 {
    20
}
fn default_start_tolerance() -> f64 {
    0.05
}
fn default_move_speed() -> f64 {
    0.3
}
fn default_response_timeout() -> f64 {
    5.0
}

/// The FCI's cycle [s].
pub const FCI_PERIOD_S: f64 = 1e-3;
/// Longest watchdog the bridge accepts [s]: a held torque is the torque of another pose.
pub const MAX_WATCHDOG_S: f64 = 0.1;

/// `control_period_s` [s]: the FCI cycle up to 100 ms.
pub const CONTROL_PERIOD: Range = Range::closed(FCI_PERIOD_S, 0.1, "s");
/// `start_tolerance_rad` [rad]; 0 switches the check off.
pub const START_TOLERANCE: Range = Range::closed(0.0, core::f64::consts::PI, "rad");
/// `move_speed_rad_s` [rad/s]: at most the FR3's slowest joint limit (2.62 rad/s) / 2.
pub const MOVE_SPEED: Range = Range::above(0.0, 1.3, "rad/s");
/// `response_timeout_s` [s]: above franka-rs' own 1 s TCP connect and UDP timeouts.
pub const RESPONSE_TIMEOUT: Range = Range::closed(1.0, 60.0, "s");
/// `shaping.cutoff_frequency_hz` [Hz].
pub const CUTOFF: Range = Range::above(0.0, franka::MAX_CUTOFF_FREQUENCY, "Hz");
/// A collision threshold [N·m or N].
pub const THRESHOLD: Range = Range::above(0.0, 1000.0, "N·m or N");

impl BridgeFile {
    /// Reads and checks `file`.
    ///
    /// # Errors
    /// [`Invalid`] naming the file and key.
    pub fn load(file: &Path) -> Result<Self, Invalid> {
        let key = |k: &str| Origin::key(file, k);
        let text = model::file::read_text(file).map_err(|e| key("file").invalid(e.to_string()))?;
        let c: Self = toml::from_str(&text).map_err(|e| key("file").invalid(e.to_string()))?;
        c.check(file)?;
        Ok(c)
    }

    /// Checks every value; `file` names them in errors.
    ///
    /// # Errors
    /// [`Invalid`] naming the file and key.
    pub fn check(&self, file: &Path) -> Result<(), Invalid> {
        let key = |k: &str| Origin::key(file, k);
        if self.robot.is_empty() || self.robot.chars().any(char::is_whitespace) {
            return Err(key("robot").invalid(format!(
                "expected the robot's FCI address (host or host:port), got {:?}",
                self.robot
            )));
        }
        if let Some(p) = self.control_period_s {
            key("control_period_s").check(p, CONTROL_PERIOD)?;
        }
        key("start_tolerance_rad").check(self.start_tolerance_rad, START_TOLERANCE)?;
        key("move_speed_rad_s").check(self.move_speed_rad_s, MOVE_SPEED)?;
        key("response_timeout_s").check(self.response_timeout_s, RESPONSE_TIMEOUT)?;
        key("shaping.cutoff_frequency_hz").check(self.shaping.cutoff_frequency_hz, CUTOFF)?;
        if self.command_timeout_periods == 0 {
            return Err(key("command_timeout_periods").invalid("expected at least 1"));
        }
        let watchdog = self.watchdog_s();
        if watchdog > MAX_WATCHDOG_S {
            return Err(key("command_timeout_periods").invalid(format!(
                "the watchdog ({} × {} s = {watchdog} s) must act within {MAX_WATCHDOG_S} s",
                self.command_timeout_periods,
                self.control_period()
            )));
        }
        let c = &self.collision;
        for (name, values) in [
            ("collision.lower_torque_nm", &c.lower_torque_nm[..]),
            ("collision.upper_torque_nm", &c.upper_torque_nm[..]),
            ("collision.lower_force", &c.lower_force[..]),
            ("collision.upper_force", &c.upper_force[..]),
        ] {
            for v in values {
                key(name).check(*v, THRESHOLD)?;
            }
        }
        let below = |lo: &[f64], hi: &[f64]| lo.iter().zip(hi).all(|(l, h)| l <= h);
        if !below(&c.lower_torque_nm, &c.upper_torque_nm) || !below(&c.lower_force, &c.upper_force)
        {
            return Err(key("collision")
                .invalid("expected every lower threshold at most its upper threshold"));
        }
        Ok(())
    }

    /// The controller's period [s]: `control_period_s`, or the FCI cycle.
    #[must_use]
    pub fn control_period(&self) -> f64 {
        self.control_period_s.unwrap_or(FCI_PERIOD_S)
    }

    /// How long a command is held before the safe state [s].
    #[must_use]
    pub fn watchdog_s(&self) -> f64 {
        f64::from(self.command_timeout_periods) * self.control_period()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key_of(e: &Invalid) -> String {
        match &e.origin {
            Origin::Key { key, .. } => key.clone(),
            Origin::Flag(flag) => panic!("a file key, not {flag}"),
        }
    }

    #[test]
    fn the_shipped_config_loads_and_bad_keys_are_named() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/bridges");
        let c = BridgeFile::load(&dir.join("franka.toml")).unwrap();
        assert_eq!(c.robot, "172.16.0.2");
        assert_eq!(c.control_period(), 0.001);
        assert!(c.shaping.limit_rate);
        assert!((c.watchdog_s() - 0.02).abs() < 1e-12);
        assert_eq!(c.response_timeout_s, 5.0);

        let bad = std::env::temp_dir().join(format!("rac-franka-{}.toml", std::process::id()));
        for (extra, field) in [
            ("robot = \"\"", "robot"),
            ("robot = \"a\"\ncontrol_period_s = 1e-4", "control_period_s"),
            (
                "robot = \"a\"\ncommand_timeout_periods = 0",
                "command_timeout_periods",
            ),
            (
                "robot = \"a\"\ncommand_timeout_periods = 101",
                "command_timeout_periods",
            ),
            ("robot = \"a\"\nmove_speed_rad_s = 5.0", "move_speed_rad_s"),
            (
                "robot = \"a\"\nresponse_timeout_s = 0.1",
                "response_timeout_s",
            ),
            (
                "robot = \"a\"\n[shaping]\ncutoff_frequency_hz = 2000.0\nlimit_rate = true",
                "shaping.cutoff_frequency_hz",
            ),
            (
                "robot = \"a\"\n[collision]\nlower_torque_nm = [30.0,1,1,1,1,1,1]\nupper_torque_nm = [20.0,1,1,1,1,1,1]\nlower_force = [1.0,1,1,1,1,1]\nupper_force = [1.0,1,1,1,1,1]",
                "collision",
            ),
        ] {
            std::fs::write(&bad, extra).unwrap();
            assert_eq!(
                key_of(&BridgeFile::load(&bad).unwrap_err()),
                field,
                "{extra}"
            );
        }
        std::fs::write(&bad, "robot = \"a\"\nspeed = 1\n").unwrap();
        assert!(BridgeFile::load(&bad).unwrap_err().reason.contains("speed"));
        std::fs::write(
            &bad,
            "robot = \"127.0.0.2\"\ncontrol_period_s = 0.005\ncommand_timeout_periods = 4\n",
        )
        .unwrap();
        let ok = BridgeFile::load(&bad).unwrap();
        assert!((ok.watchdog_s() - 0.02).abs() < 1e-12);
        let _ = std::fs::remove_file(&bad);
    }
}
