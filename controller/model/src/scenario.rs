//! Scenario files (TOML, std): one file describes one run, and every process reads the
//! same file. This module owns the sections all of them share — the robot and its chain,
//! the initial state, the run and the control rate — and each process parses and checks
//! its own sections itself (`[control]` and `[trajectory]` in the controller crate,
//! `[plant]` in the plant crate) through [`Scenario::view`]. Unknown keys are refused, and
//! every error names the file and the key.
//!
//! ```toml
//! name = "paper"                 # optional, for reports
//! [robot]                        # shared: the chain between two links of a URDF
//! urdf = "../robots/baxter/baxter.urdf"   # relative to the scenario file
//! base = "base"
//! tip = "right_hand"
//! gravity = [0.0, 0.0, -9.81]    # optional, base frame [m/s²]
//! [initial]                      # shared: the joint state at t = 0
//! q = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0]
//! [control]                      # the controller's, except rate_hz, which both sides use
//! rate_hz = 200.0
//! [trajectory]                   # the controller's
//! [plant]                        # the plant's
//! [mujoco]                       # the MuJoCo plant's, optional
//! [run]                          # shared, optional
//! duration = 20.0
//! ```

use crate::ArmState;
use crate::chain::Chain;
use crate::check::{Invalid, Origin, Range};
use crate::urdf::{ChainDescription, UrdfError};
use nalgebra::{SVector, Vector3};
use serde::Deserialize;
use serde::de::{DeserializeOwned, IgnoredAny};
use std::path::{Path, PathBuf};

/// A scenario file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read, or is not a regular file.
    #[error("{file}: {reason}")]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// The file is not valid TOML or does not fit the schema.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message (line, column, key).
        message: String,
    },
    /// A value is out of range.
    #[error(transparent)]
    Invalid(#[from] Invalid),
    /// The robot's URDF does not give the chain.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
}

/// The control rate when `[control]` gives none [Hz] (the paper's).
pub const DEFAULT_CONTROL_RATE_HZ: f64 = 200.0;

/// `control.rate_hz`: the rate both the controller and a lockstep plant tick at.
pub const CONTROL_RATE: Range = Range::closed(1.0, 10_000.0, "Hz");
/// `run.duration` [s].
pub const RUN_DURATION: Range = Range::above(0.0, 3600.0, "s");
/// The length of `robot.gravity` [m/s²].
pub const GRAVITY: Range = Range::closed(0.0, 100.0, "m/s²");

/// The shared sections of a scenario file, as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SharedSections {
    #[serde(default)]
    name: Option<String>,
    robot: RobotConfig,
    initial: InitialConfig,
    #[serde(default)]
    run: RunConfig,
    control: ControlRate,
    // Required (the controller's) and allowed (the plant's): their contents are read by
    // the processes that own them.
    #[serde(rename = "trajectory")]
    _trajectory: IgnoredAny,
    #[serde(default, rename = "plant")]
    _plant: Option<IgnoredAny>,
    // The MuJoCo plant's (`plant/mujoco`), read by it alone.
    #[serde(default, rename = "mujoco")]
    _mujoco: Option<IgnoredAny>,
}

/// The one key of `[control]` that is not the controller's alone.
#[derive(Clone, Copy, Debug, Deserialize)]
struct ControlRate {
    #[serde(default = "default_rate")]
    rate_hz: f64,
}

fn default_rate() -> f64 {
    DEFAULT_CONTROL_RATE_HZ
}

/// `[robot]`: the chain between two links of a URDF file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// URDF file, relative to the scenario file.
    pub urdf: PathBuf,
    /// Base link.
    pub base: String,
    /// Tip link.
    pub tip: String,
    /// Gravity in the base frame [m/s²]; (0, 0, −9.81) when absent.
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
}

/// `[initial]`: the joint state at t = 0.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// Joint positions, base → tip [rad or m].
    pub q: Vec<f64>,
    /// Joint velocities; zero when absent.
    #[serde(default)]
    pub qd: Option<Vec<f64>>,
    /// Allow `q` outside the URDF's position limits and `qd` beyond its velocity limits
    /// (a recovery scenario); refused otherwise.
    #[serde(default)]
    pub allow_outside_limits: bool,
}

/// `[run]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Simulated duration [s]; the trajectory's when absent.
    #[serde(default)]
    pub duration: Option<f64>,
}

/// A scenario file read and its shared sections checked, with the robot's chain.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The file it came from.
    pub file: PathBuf,
    /// A short name for reports.
    pub name: Option<String>,
    /// `[robot]`.
    pub robot: RobotConfig,
    /// `[initial]`.
    pub initial: InitialConfig,
    /// `[run]`.
    pub run: RunConfig,
    /// `control.rate_hz` [Hz].
    pub control_rate_hz: f64,
    /// The robot's chain.
    pub chain: ChainDescription,
    text: String,
}

/// Reads `file` (a regular file of bounded size) and parses it as TOML into `T`.
///
/// # Errors
/// [`ConfigError::Read`] or [`ConfigError::Parse`], naming the file.
pub fn read_toml<T: DeserializeOwned>(file: &Path) -> Result<T, ConfigError> {
    from_toml(&read_file(file)?, file)
}

/// Parses `text` as TOML into `T`; `file` names it in errors.
///
/// # Errors
/// [`ConfigError::Parse`] with the parser's line, column and key.
pub fn from_toml<T: DeserializeOwned>(text: &str, file: &Path) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        file: file.to_owned(),
        message: e.to_string(),
    })
}

fn read_file(file: &Path) -> Result<String, ConfigError> {
    crate::check::read_text(file).map_err(|e| ConfigError::Read {
        file: file.to_owned(),
        reason: e.to_string(),
    })
}

impl Scenario {
    /// Reads and checks the shared sections of a scenario file and loads its chain.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn load(file: &Path) -> Result<Self, ConfigError> {
        Self::parse(read_file(file)?, file)
    }

    /// As [`load`](Self::load), from `text`; `file` names it in errors and anchors the URDF.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn parse(text: String, file: &Path) -> Result<Self, ConfigError> {
        let shared: SharedSections = from_toml(&text, file)?;
        let urdf = file
            .parent()
            .unwrap_or(Path::new("."))
            .join(&shared.robot.urdf);
        let chain = ChainDescription::from_file(&urdf, &shared.robot.base, &shared.robot.tip)?;
        let scenario = Self {
            file: file.to_owned(),
            name: shared.name,
            robot: shared.robot,
            initial: shared.initial,
            run: shared.run,
            control_rate_hz: shared.control.rate_hz,
            chain,
            text,
        };
        scenario.check()?;
        Ok(scenario)
    }

    /// Parses the sections a process owns: `T` names them as fields (and is not
    /// `deny_unknown_fields` itself: the other sections are someone else's), each section
    /// type refuses unknown keys.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] with the parser's line, column and key.
    pub fn view<T: DeserializeOwned>(&self) -> Result<T, ConfigError> {
        from_toml(&self.text, &self.file)
    }

    /// Where `key` of this file is, for errors.
    #[must_use]
    pub fn key(&self, key: &str) -> Origin {
        Origin::key(&self.file, key)
    }

    /// `v` of `key` if inside `range`.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the file and key.
    pub fn range(&self, key: &str, v: f64, range: Range) -> Result<f64, ConfigError> {
        Ok(self.key(key).check(v, range)?)
    }

    /// Requires one finite value per joint of the chain.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key, the joints and what was found.
    pub fn joints(&self, key: &str, v: &[f64]) -> Result<(), ConfigError> {
        let n = self.chain.dof();
        if v.len() != n {
            return Err(self.key(key).invalid(format!(
                "expected {n} values (joints {}), got {}",
                self.chain.joint_names.join(", "),
                v.len()
            )))?;
        }
        self.finite(key, v)
    }

    /// Requires every value inside `range`.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key and the value's index.
    pub fn each(&self, key: &str, v: &[f64], range: Range) -> Result<(), ConfigError> {
        match v.iter().position(|x| !range.contains(*x)) {
            Some(k) => Err(self
                .key(key)
                .invalid(format!("value {k}: {}", range.refusal(v[k]))))?,
            None => Ok(()),
        }
    }

    /// Requires every value finite.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key and the value's index.
    pub fn finite(&self, key: &str, v: &[f64]) -> Result<(), ConfigError> {
        match v.iter().position(|x| !x.is_finite()) {
            Some(k) => Err(self.key(key).invalid(format!("value {k} is not finite")))?,
            None => Ok(()),
        }
    }

    /// Checks every shared value (after a change, too).
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self) -> Result<(), ConfigError> {
        if let Some(g) = &self.robot.gravity {
            self.finite("robot.gravity", g)?;
            self.range("robot.gravity", Vector3::from(*g).norm(), GRAVITY)?;
        }
        self.joints("initial.q", &self.initial.q)?;
        if let Some(qd) = &self.initial.qd {
            self.joints("initial.qd", qd)?;
        }
        if !self.initial.allow_outside_limits {
            self.within_limits()?;
        }
        self.range("control.rate_hz", self.control_rate_hz, CONTROL_RATE)?;
        if let Some(d) = self.run.duration {
            self.range("run.duration", d, RUN_DURATION)?;
        }
        Ok(())
    }

    /// `initial.q` inside the position limits and `initial.qd` inside the velocity limits
    /// (where the URDF gives one, > 0).
    fn within_limits(&self) -> Result<(), ConfigError> {
        let qd = self.initial.qd.as_deref().unwrap_or(&[]);
        for (i, (joint, name)) in self
            .chain
            .joints
            .iter()
            .zip(&self.chain.joint_names)
            .enumerate()
        {
            let l = &joint.limits;
            let q = self.initial.q[i];
            if !(l.lower..=l.upper).contains(&q) {
                return Err(self.key("initial.q").invalid(format!(
                    "joint {i} ({name}) = {q} is outside its limits [{}, {}]; set initial.allow_outside_limits = true to start there",
                    l.lower, l.upper
                )))?;
            }
            if let Some(&v) = qd.get(i)
                && l.velocity > 0.0
                && v.abs() > l.velocity
            {
                return Err(self.key("initial.qd").invalid(format!(
                    "joint {i} ({name}) = {v} exceeds its velocity limit {}; set initial.allow_outside_limits = true to start so",
                    l.velocity
                )))?;
            }
        }
        Ok(())
    }

    /// The model of the chain, under the scenario's gravity.
    ///
    /// # Errors
    /// [`ConfigError::Urdf`] if the chain does not have N joints or cannot be built.
    pub fn chain<const N: usize>(&self) -> Result<Chain<N>, ConfigError> {
        let chain = self.chain.chain::<N>()?;
        Ok(match self.robot.gravity {
            Some(g) => chain.with_gravity(Vector3::from(g)),
            None => chain,
        })
    }

    /// The joint state at t = 0 (checked to have the chain's joint count).
    #[must_use]
    pub fn initial_state<const N: usize>(&self) -> ArmState<N> {
        ArmState {
            q: SVector::from_column_slice(&self.initial.q),
            qd: self
                .initial
                .qd
                .as_deref()
                .map_or_else(SVector::zeros, SVector::from_column_slice),
        }
    }

    /// Control period T [s].
    #[must_use]
    pub fn control_period(&self) -> f64 {
        1.0 / self.control_rate_hz
    }
}
