//! The bridge's settings file (`configs/bridges/baxter*.toml`): which limb, how gravity
//! is handled, the ROS topics and the rates, the start-up checks.

use scenario::check::{Invalid, Origin, Range};
use serde::Deserialize;
use std::path::Path;

/// Who compensates gravity in torque mode; the controller's G(q) is applied once either
/// way (the README ("Running on a real Baxter"), "Gravity").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Gravity {
    /// Baxter's firmware keeps adding its own gravity (and S1 spring) compensation; the
    /// bridge forwards τ − G_model(q), i.e. it takes the controller's G(q) back out (the
    /// paper's set-up: its controller computed τ with gravity set to zero).
    Firmware,
    /// The bridge publishes `suppress_gravity_compensation` with every torque command, so
    /// the firmware adds nothing and the controller's τ (with its G(q)) goes through as is.
    Suppress,
}

/// The settings file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeFile {
    /// The limb: `right` or `left` (its topics are `/robot/limb/<side>/…`, its joints
    /// `<side>_s0` … `<side>_w2`).
    pub side: String,
    /// Gravity compensation in torque mode.
    pub gravity: Gravity,
    /// The ROS node name.
    #[serde(default = "default_node_name")]
    pub node_name: String,
    /// The joint states topic.
    #[serde(default = "default_joint_states")]
    pub joint_states_topic: String,
    /// The ROS master; default `ROS_MASTER_URI`.
    #[serde(default)]
    pub master_uri: Option<String>,
    /// Rate of the robot's joint states [Hz] (Baxter: 100), the rate of the loop.
    #[serde(default = "default_sensor_rate")]
    pub sensor_rate_hz: f64,
    /// Rate of the robot's joint controllers [Hz] (Baxter: 1000), for the description.
    #[serde(default = "default_driver_rate")]
    pub driver_rate_hz: f64,
    /// Rate at which the position hold is re-published in the safe state [Hz].
    #[serde(default = "default_sensor_rate")]
    pub hold_rate_hz: f64,
    /// The controller's period [s] (`--timing plant`: the sensor period), for the watchdog.
    #[serde(default)]
    pub control_period_s: Option<f64>,
    /// Watchdog: control periods without a fresh command before the safe state.
    #[serde(default = "default_timeout_periods")]
    pub command_timeout_periods: u32,
    /// Bounded wait at start for joint states that carry every configured joint [s].
    #[serde(default = "default_robot_timeout")]
    pub robot_timeout_s: f64,
    /// Torque mode is refused unless every joint is within this of the scenario's q₀
    /// [rad]; 0 switches the check off.
    #[serde(default = "default_start_tolerance")]
    pub start_tolerance_rad: f64,
    /// `--move-to-start`: joint speed of the interpolated position target [rad/s].
    #[serde(default = "default_move_speed")]
    pub move_speed_rad_s: f64,
}

fn default_node_name() -> String {
    "rac_baxter_bridge".into()
}
fn default_joint_states() -> String {
    "/robot/joint_states".into()
}
fn default_sensor_rate() -> f64 {
    100.0
}
fn default_driver_rate() -> f64 {
    1000.0
}
fn default_timeout_periods() -> u32 {
    10
}
fn default_robot_timeout() -> f64 {
    5.0
}
fn default_start_tolerance() -> f64 {
    0.1
}
fn default_move_speed() -> f64 {
    0.2
}

/// Baxter leaves torque mode after this long without a command [s].
const BAXTER_COMMAND_TIMEOUT_S: f64 = 0.2;

/// `sensor_rate_hz` [Hz].
pub const SENSOR_RATE: Range = Range::above(0.0, 10_000.0, "Hz");
/// `driver_rate_hz` [Hz].
pub const DRIVER_RATE: Range = Range::above(0.0, 100_000.0, "Hz");
/// `hold_rate_hz` [Hz]: Baxter leaves a mode when commands come slower than 5 Hz.
pub const HOLD_RATE: Range = Range::closed(5.0, 10_000.0, "Hz");
/// `robot_timeout_s` [s].
pub const ROBOT_TIMEOUT: Range = Range::above(0.0, 3600.0, "s");
/// `move_speed_rad_s` [rad/s].
pub const MOVE_SPEED: Range = Range::above(0.0, 2.0, "rad/s");
/// `control_period_s` [s].
pub const CONTROL_PERIOD: Range = Range::above(0.0, 1.0, "s");
/// `start_tolerance_rad` [rad]; 0 switches the check off.
pub const START_TOLERANCE: Range = Range::closed(0.0, core::f64::consts::PI, "rad");

impl BridgeFile {
    /// Reads and checks `file`.
    ///
    /// # Errors
    /// [`Invalid`] naming the file and key.
    pub fn load(file: &Path) -> Result<Self, Invalid> {
        let key = |k: &str| Origin::key(file, k);
        let text = model::file::read_text(file).map_err(|e| key("file").invalid(e.to_string()))?;
        let c: Self = toml::from_str(&text).map_err(|e| key("file").invalid(e.to_string()))?;
        if c.side != "right" && c.side != "left" {
            return Err(
                key("side").invalid(format!("expected \"right\" or \"left\", got {:?}", c.side))
            );
        }
        key("sensor_rate_hz").check(c.sensor_rate_hz, SENSOR_RATE)?;
        key("driver_rate_hz").check(c.driver_rate_hz, DRIVER_RATE)?;
        key("hold_rate_hz").check(c.hold_rate_hz, HOLD_RATE)?;
        key("robot_timeout_s").check(c.robot_timeout_s, ROBOT_TIMEOUT)?;
        key("move_speed_rad_s").check(c.move_speed_rad_s, MOVE_SPEED)?;
        if let Some(p) = c.control_period_s {
            key("control_period_s").check(p, CONTROL_PERIOD)?;
        }
        key("start_tolerance_rad").check(c.start_tolerance_rad, START_TOLERANCE)?;
        if c.command_timeout_periods == 0 {
            return Err(key("command_timeout_periods").invalid("expected at least 1"));
        }
        let watchdog = f64::from(c.command_timeout_periods) * c.control_period();
        if watchdog > BAXTER_COMMAND_TIMEOUT_S {
            return Err(key("command_timeout_periods").invalid(format!(
                "the watchdog ({} × {} s = {watchdog} s) must act before Baxter's own {BAXTER_COMMAND_TIMEOUT_S} s command timeout",
                c.command_timeout_periods,
                c.control_period()
            )));
        }
        if let Some(uri) = &c.master_uri {
            ros1::parse_http_uri(uri).map_err(|e| key("master_uri").invalid(e.to_string()))?;
        }
        if !c.joint_states_topic.starts_with('/') {
            return Err(key("joint_states_topic").invalid(format!(
                "expected an absolute topic, got {:?}",
                c.joint_states_topic
            )));
        }
        Ok(c)
    }

    /// `/robot/limb/<side>/joint_command`.
    #[must_use]
    pub fn command_topic(&self) -> String {
        format!("/robot/limb/{}/joint_command", self.side)
    }

    /// `/robot/limb/<side>/suppress_gravity_compensation`.
    #[must_use]
    pub fn suppress_topic(&self) -> String {
        format!("/robot/limb/{}/suppress_gravity_compensation", self.side)
    }

    /// The controller's period [s]: `control_period_s`, or the sensor period.
    #[must_use]
    pub fn control_period(&self) -> f64 {
        self.control_period_s.unwrap_or(1.0 / self.sensor_rate_hz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key_of(e: Invalid) -> String {
        match e.origin {
            Origin::Key { key, .. } => key,
            Origin::Flag(flag) => panic!("a file key, not {flag}"),
        }
    }

    #[test]
    fn the_shipped_configs_load_and_bad_keys_are_named() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/bridges");
        let firmware = BridgeFile::load(&dir.join("baxter.toml")).unwrap();
        assert_eq!(firmware.gravity, Gravity::Firmware);
        assert_eq!(firmware.command_topic(), "/robot/limb/right/joint_command");
        assert_eq!(firmware.control_period(), 0.01);
        let suppress = BridgeFile::load(&dir.join("baxter_suppress.toml")).unwrap();
        assert_eq!(suppress.gravity, Gravity::Suppress);
        assert_eq!(
            suppress.suppress_topic(),
            "/robot/limb/right/suppress_gravity_compensation"
        );

        let bad = std::env::temp_dir().join(format!("rac-bridge-{}.toml", std::process::id()));
        std::fs::write(&bad, "side = \"up\"\ngravity = \"firmware\"\n").unwrap();
        assert_eq!(key_of(BridgeFile::load(&bad).unwrap_err()), "side");
        std::fs::write(
            &bad,
            "side = \"left\"\ngravity = \"firmware\"\nhold_rate_hz = 2.0\n",
        )
        .unwrap();
        assert_eq!(key_of(BridgeFile::load(&bad).unwrap_err()), "hold_rate_hz");
        std::fs::write(&bad, "side = \"left\"\ngravity = \"both\"\n").unwrap();
        assert!(BridgeFile::load(&bad).unwrap_err().reason.contains("both"));
        for (extra, field) in [
            ("master_uri = \"localhost:11311\"", "master_uri"),
            ("control_period_s = 1e9", "control_period_s"),
            ("command_timeout_periods = 21", "command_timeout_periods"),
            ("sensor_rate_hz = 1e9", "sensor_rate_hz"),
        ] {
            let text = format!("side = \"left\"\ngravity = \"firmware\"\n{extra}\n");
            std::fs::write(&bad, text).unwrap();
            assert_eq!(
                key_of(BridgeFile::load(&bad).unwrap_err()),
                field,
                "{extra}"
            );
        }
        std::fs::write(
            &bad,
            "side = \"left\"\ngravity = \"firmware\"\nmaster_uri = \"http://baxter.local:11311/\"\ncommand_timeout_periods = 20\n",
        )
        .unwrap();
        assert!(
            BridgeFile::load(&bad).is_ok(),
            "20 × 10 ms is Baxter's own 0.2 s"
        );
        let _ = std::fs::remove_file(&bad);
    }
}
