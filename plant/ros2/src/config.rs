//! The bridge's settings file (`configs/bridges/ros2*.toml`): the ROS 2 domain, node and
//! topics, the robot's joint-state rate, who compensates gravity, the watchdog, the safe
//! behaviour and the start-up checks. Every value is checked; a refusal names the file,
//! the key and what was expected.

use plant::driver::SafeMode;
use ros2_client::{Name, NodeName};
use scenario::check::{Invalid, Origin, Range};
use serde::Deserialize;
use std::path::Path;

/// Who compensates gravity in torque mode; the controller's τ includes G(q) of its model,
/// so gravity is compensated once either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Gravity {
    /// The robot adds nothing (most ros2_control hardware and simulators in effort mode):
    /// the controller's τ goes out as it is.
    Controller,
    /// The robot adds its own gravity compensation to the commanded effort (e.g. a Franka
    /// arm under franka_ros2): the bridge sends τ − G_model(q), G_model from the
    /// scenario's chain at the state's q.
    Robot,
}

/// What the bridge sends in its safe state (the watchdog, a fault, a `SafeStop`). The
/// efforts are totals at the joint; with [`Gravity::Robot`] the robot's own G(q) is
/// taken out of what goes on the topic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeKind {
    /// τ = G(q) − D(q)·q̇ with D(q) = (a/T)·H(q): gravity compensated, every direction of
    /// motion damped to rest alike ([`Safe::decay_per_period`], [`crate::gains`]).
    /// Reported as `SAFE_DAMP`.
    Damp,
    /// Zero effort on the topic: the robot's own gravity compensation holds the arm up.
    /// Only with [`Gravity::Robot`] (with the controller's gravity the arm would fall).
    /// Reported as `SAFE_DAMP` with D = 0.
    Zero,
    /// τ = G(q) + H(q)·(ω²·(q_entry − q) − 2ζω·q̇): hold the pose of entry ([`Hold`]'s
    /// gains). Reported as `SAFE_HOLD`.
    Hold,
}

/// `[safe]`: the safe behaviour.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safe {
    /// Which behaviour.
    pub behaviour: SafeKind,
    /// `damp`: the fraction a of each mode's velocity removed per joint-state period,
    /// D(q) = (a/T)·H(q) [N·m·s/rad].
    #[serde(default = "default_decay")]
    pub decay_per_period: f64,
}

/// `[hold]`: the hold (a controller's `Hold` at the end of a run, and the `hold` safe
/// behaviour), τ = G + H(q)·(ω²·(q_entry − q) − 2ζω·q̇) ([`crate::gains`]).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hold {
    /// ω·T, T the joint-state period.
    #[serde(default = "default_omega")]
    pub omega_per_period: f64,
    /// ζ.
    #[serde(default = "default_damping_ratio")]
    pub damping_ratio: f64,
}

impl Safe {
    /// The protocol side's safe mode for the behaviour (`zero` is a damp with D = 0).
    #[must_use]
    pub fn mode(&self) -> SafeMode {
        match self.behaviour {
            SafeKind::Hold => SafeMode::Hold,
            SafeKind::Damp | SafeKind::Zero => SafeMode::Damp,
        }
    }
}

impl Default for Hold {
    fn default() -> Self {
        Self {
            omega_per_period: default_omega(),
            damping_ratio: default_damping_ratio(),
        }
    }
}

/// The settings file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeFile {
    /// The ROS 2 domain (`ROS_DOMAIN_ID`), 0…232.
    #[serde(default)]
    pub domain_id: u16,
    /// The bridge's node name.
    #[serde(default = "default_node_name")]
    pub node_name: String,
    /// The node's namespace (absolute).
    #[serde(default = "default_namespace")]
    pub node_namespace: String,
    /// The joint states (absolute topic name): `sensor_msgs/msg/JointState`.
    #[serde(default = "default_joint_states")]
    pub joint_states_topic: String,
    /// The effort command topic (absolute): `std_msgs/msg/Float64MultiArray`, the
    /// `forward_command_controller`'s `/<controller>/commands`.
    #[serde(default = "default_command_topic")]
    pub command_topic: String,
    /// Rate of the robot's joint states [Hz] (the `joint_state_broadcaster`'s): the rate
    /// of the loop, and the controller's with `--timing plant`.
    pub sensor_rate_hz: f64,
    /// At start the measured joint-state rate must be within this fraction of
    /// `sensor_rate_hz`.
    #[serde(default = "default_rate_tolerance")]
    pub rate_tolerance: f64,
    /// Who compensates gravity.
    pub gravity: Gravity,
    /// The controller's period [s], for the watchdog; default the sensor period.
    #[serde(default)]
    pub control_period_s: Option<f64>,
    /// Watchdog: control periods without a fresh command before the safe state.
    #[serde(default = "default_timeout_periods")]
    pub command_timeout_periods: u32,
    /// Bounded wait at start for joint states with every joint, and for the command
    /// topic's subscriber [s].
    #[serde(default = "default_robot_timeout")]
    pub robot_timeout_s: f64,
    /// Joint states silent this long: a fault, the safe state (with the stateless
    /// effort) [s]; default ten sensor periods, the shared robot-clocked loop's rule, and
    /// never less. A DDS link over a network (or a loaded host) can pause longer than ten
    /// periods of a fast robot without the robot being gone.
    #[serde(default)]
    pub state_timeout_s: Option<f64>,
    /// Joint states silent this long: the robot is lost and the bridge exits (status 4)
    /// [s].
    #[serde(default = "default_lost_timeout")]
    pub lost_timeout_s: f64,
    /// Torque mode is refused unless every joint is within this of the scenario's q₀
    /// [rad]; 0 switches the check off.
    #[serde(default = "default_start_tolerance")]
    pub start_tolerance_rad: f64,
    /// The safe behaviour.
    pub safe: Safe,
    /// The hold's gains.
    #[serde(default)]
    pub hold: Hold,
}

fn default_node_name() -> String {
    "rac_ros2_bridge".into()
}
fn default_namespace() -> String {
    "/".into()
}
fn default_joint_states() -> String {
    "/joint_states".into()
}
fn default_command_topic() -> String {
    "/effort_controller/commands".into()
}
fn default_rate_tolerance() -> f64 {
    0.2
}
fn default_timeout_periods() -> u32 {
    10
}
fn default_robot_timeout() -> f64 {
    5.0
}
fn default_lost_timeout() -> f64 {
    1.0
}
fn default_start_tolerance() -> f64 {
    0.1
}
fn default_decay() -> f64 {
    0.25
}
fn default_omega() -> f64 {
    0.1
}
fn default_damping_ratio() -> f64 {
    1.0
}

/// The largest ROS 2 domain id (RTPS's port arithmetic: 7400 + 250 × domain stays below
/// 65536 with every participant's ports).
pub const MAX_DOMAIN_ID: u16 = 232;
/// `sensor_rate_hz` [Hz].
pub const SENSOR_RATE: Range = Range::closed(1.0, 10_000.0, "Hz");
/// `rate_tolerance` (a fraction).
pub const RATE_TOLERANCE: Range = Range::closed(0.01, 1.0, "");
/// `control_period_s` [s].
pub const CONTROL_PERIOD: Range = Range::above(0.0, 1.0, "s");
/// The watchdog, `command_timeout_periods` × the control period [s]: a
/// `forward_command_controller` applies its last command until a new one comes, so the
/// bridge's watchdog is the only one.
pub const WATCHDOG: Range = Range::above(0.0, 0.5, "s");
/// `robot_timeout_s` [s].
pub const ROBOT_TIMEOUT: Range = Range::above(0.0, 600.0, "s");
/// `lost_timeout_s` [s].
pub const LOST_TIMEOUT: Range = Range::above(0.0, 60.0, "s");
/// `start_tolerance_rad` [rad]; 0 switches the check off.
pub const START_TOLERANCE: Range = Range::closed(0.0, core::f64::consts::PI, "rad");
/// `safe.decay_per_period`: beyond 0.5 the damp is not stable with two periods of delay.
pub const DECAY_PER_PERIOD: Range = Range::above(0.0, 0.5, "");
/// `hold.omega_per_period`: beyond 0.2 the hold is not stable with three periods of delay.
pub const OMEGA_PER_PERIOD: Range = Range::above(0.0, 0.2, "");
/// `hold.damping_ratio`.
pub const DAMPING_RATIO: Range = Range::closed(0.1, 1.0, "");

impl BridgeFile {
    /// Reads and checks `file`.
    ///
    /// # Errors
    /// [`Invalid`] naming the file and key.
    pub fn load(file: &Path) -> Result<Self, Invalid> {
        let key = |k: &str| Origin::key(file, k);
        let text = model::file::read_text(file).map_err(|e| key("file").invalid(e.to_string()))?;
        let c: Self = toml::from_str(&text).map_err(|e| key("file").invalid(e.to_string()))?;
        if c.domain_id > MAX_DOMAIN_ID {
            return Err(key("domain_id").invalid(format!(
                "expected a ROS 2 domain id 0…{MAX_DOMAIN_ID}, got {}",
                c.domain_id
            )));
        }
        NodeName::new(&c.node_namespace, &c.node_name).map_err(|e| {
            key("node_name").invalid(format!(
                "expected a ROS 2 node name and an absolute namespace, got {:?} in {:?}: {e}",
                c.node_name, c.node_namespace
            ))
        })?;
        for (k, topic) in [
            ("joint_states_topic", &c.joint_states_topic),
            ("command_topic", &c.command_topic),
        ] {
            topic_name(topic).map_err(|reason| key(k).invalid(reason))?;
        }
        if c.joint_states_topic == c.command_topic {
            return Err(key("command_topic").invalid(format!(
                "expected a topic other than joint_states_topic, got {:?} for both",
                c.command_topic
            )));
        }
        key("sensor_rate_hz").check(c.sensor_rate_hz, SENSOR_RATE)?;
        key("rate_tolerance").check(c.rate_tolerance, RATE_TOLERANCE)?;
        if let Some(p) = c.control_period_s {
            key("control_period_s").check(p, CONTROL_PERIOD)?;
        }
        if c.command_timeout_periods == 0 {
            return Err(key("command_timeout_periods").invalid("expected at least 1, got 0"));
        }
        let watchdog = c.watchdog_s();
        if !WATCHDOG.contains(watchdog) {
            return Err(key("command_timeout_periods").invalid(format!(
                "the watchdog ({} × {} s = {watchdog} s) must act within {} s: the robot's forward_command_controller applies the last effort until a new one comes",
                c.command_timeout_periods,
                c.control_period(),
                WATCHDOG.max
            )));
        }
        key("robot_timeout_s").check(c.robot_timeout_s, ROBOT_TIMEOUT)?;
        key("lost_timeout_s").check(c.lost_timeout_s, LOST_TIMEOUT)?;
        let ten_periods = 10.0 / c.sensor_rate_hz;
        if let Some(t) = c.state_timeout_s
            && !(t.is_finite() && t >= ten_periods && t <= 1.0)
        {
            return Err(key("state_timeout_s").invalid(format!(
                "expected at least ten sensor periods ({ten_periods} s) and at most 1 s, got {t}"
            )));
        }
        if c.lost_timeout_s <= c.state_timeout() {
            return Err(key("lost_timeout_s").invalid(format!(
                "expected more than the state timeout ({} s: the safe state comes first), got {}",
                c.state_timeout(),
                c.lost_timeout_s
            )));
        }
        key("start_tolerance_rad").check(c.start_tolerance_rad, START_TOLERANCE)?;
        if c.safe.behaviour == SafeKind::Zero && c.gravity == Gravity::Controller {
            return Err(key("safe.behaviour").invalid(
                "zero effort drops an arm whose gravity the controller compensates (gravity = \"controller\"): expected \"damp\" or \"hold\", or gravity = \"robot\" for a robot that compensates its own",
            ));
        }
        key("safe.decay_per_period").check(c.safe.decay_per_period, DECAY_PER_PERIOD)?;
        key("hold.omega_per_period").check(c.hold.omega_per_period, OMEGA_PER_PERIOD)?;
        key("hold.damping_ratio").check(c.hold.damping_ratio, DAMPING_RATIO)?;
        Ok(c)
    }

    /// The controller's period [s]: `control_period_s`, or the sensor period.
    #[must_use]
    pub fn control_period(&self) -> f64 {
        self.control_period_s.unwrap_or(1.0 / self.sensor_rate_hz)
    }

    /// Joint-state silence before the safe state [s]: `state_timeout_s`, or ten sensor
    /// periods.
    #[must_use]
    pub fn state_timeout(&self) -> f64 {
        self.state_timeout_s.unwrap_or(10.0 / self.sensor_rate_hz)
    }

    /// The watchdog [s].
    #[must_use]
    pub fn watchdog_s(&self) -> f64 {
        f64::from(self.command_timeout_periods) * self.control_period()
    }
}

/// `topic` as a ROS 2 name if it is an absolute, valid one.
///
/// # Errors
/// What was expected.
pub fn topic_name(topic: &str) -> Result<Name, String> {
    if !topic.starts_with('/') {
        return Err(format!("expected an absolute topic name, got {topic:?}"));
    }
    Name::parse(topic).map_err(|e| format!("expected a ROS 2 topic name, got {topic:?}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str =
        "sensor_rate_hz = 500.0\ngravity = \"controller\"\n[safe]\nbehaviour = \"damp\"\n";

    /// MINIMAL with `extra` at the top level (before `[safe]`).
    fn with(extra: &str) -> String {
        MINIMAL.replace("[safe]", &format!("{extra}\n[safe]"))
    }

    fn load(text: &str) -> Result<BridgeFile, Invalid> {
        let file = std::env::temp_dir().join(format!(
            "rac-ros2-config-{}-{:x}.toml",
            std::process::id(),
            text.len() as u64 ^ text.bytes().map(u64::from).sum::<u64>() << 8
        ));
        std::fs::write(&file, text).unwrap();
        let c = BridgeFile::load(&file);
        let _ = std::fs::remove_file(&file);
        c
    }

    fn key_of(text: &str) -> String {
        match load(text).unwrap_err().origin {
            Origin::Key { key, .. } => key,
            Origin::Flag(flag) => panic!("a file key, not {flag}"),
        }
    }

    #[test]
    fn the_shipped_config_loads_and_defaults_apply() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/bridges");
        let c = BridgeFile::load(&dir.join("ros2.toml")).unwrap();
        assert_eq!(c.command_topic, "/effort_controller/commands");
        let m = load(MINIMAL).unwrap();
        assert_eq!(m.domain_id, 0);
        assert_eq!(m.joint_states_topic, "/joint_states");
        assert_eq!(m.control_period(), 0.002);
        assert_eq!(m.watchdog_s(), 0.02);
        assert_eq!(m.hold, Hold::default());
    }

    #[test]
    fn bad_values_are_refused_naming_their_key() {
        for (extra, field) in [
            ("domain_id = 233", "domain_id"),
            (
                "joint_states_topic = \"joint_states\"",
                "joint_states_topic",
            ),
            ("command_topic = \"/a b\"", "command_topic"),
            ("command_topic = \"/joint_states\"", "command_topic"),
            ("node_name = \"9lives\"", "node_name"),
            ("rate_tolerance = 0.0", "rate_tolerance"),
            ("command_timeout_periods = 0", "command_timeout_periods"),
            ("command_timeout_periods = 400", "command_timeout_periods"),
            ("control_period_s = -1.0", "control_period_s"),
            ("lost_timeout_s = 0.01", "lost_timeout_s"),
            ("state_timeout_s = 0.01", "state_timeout_s"),
            (
                "state_timeout_s = 0.5\nlost_timeout_s = 0.4",
                "lost_timeout_s",
            ),
            ("robot_timeout_s = inf", "robot_timeout_s"),
            ("start_tolerance_rad = 4.0", "start_tolerance_rad"),
            ("[hold]\nomega_per_period = 0.3", "hold.omega_per_period"),
            ("[hold]\ndamping_ratio = 2.0", "hold.damping_ratio"),
        ] {
            assert_eq!(key_of(&with(extra)), field, "{extra}");
        }
        let sensor = MINIMAL.replace("500.0", "0.5");
        assert_eq!(key_of(&sensor), "sensor_rate_hz");
        let zero = MINIMAL.replace("\"damp\"", "\"zero\"");
        assert!(load(&zero).unwrap_err().reason.contains("drops an arm"));
        let robot = zero.replace("\"controller\"", "\"robot\"");
        assert_eq!(load(&robot).unwrap().safe.behaviour, SafeKind::Zero);
        let d = format!("{MINIMAL}decay_per_period = 0.6\n");
        assert_eq!(key_of(&d), "safe.decay_per_period");
        let unknown = format!("{MINIMAL}damping = [1.0]\n");
        assert!(load(&unknown).unwrap_err().reason.contains("damping"));
        assert!(load("gravity = \"controller\"\n").is_err(), "required keys");
    }
}
