//! Scenario files (TOML): one file describes one run, and every process reads the same
//! file. This crate owns the whole file format — every section's keys, defaults and
//! accepted ranges — and [`Scenario::load`] parses and checks all of it, so every binary
//! (the controller, each plant, the tools) judges a file the same way, whichever sections
//! it uses. Unknown keys are refused, and every error names the file, the key, the value
//! and what was expected. What a section means to a process (the control law's settings,
//! the simulator's arm) is built by that process's crate from these plain values.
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
//! [control]                      # the law (`control`); rate_hz both sides use
//! law = "coupled"
//! kp = 190.0
//! kv = 6.0
//! rate_hz = 200.0
//! [trajectory]                   # the desired tip motion (`trajectory`)
//! kind = "hold"
//! [goals]                        # what goals at run time may ask (`goals`), optional
//! [plant]                        # the simulator's (`plant`), optional
//! [mujoco]                       # the MuJoCo plant's (`mujoco`), optional
//! [run]                          # optional
//! duration = 20.0
//! ```

pub mod check;
pub mod control;
pub mod goals;
pub mod mujoco;
pub mod plant;
pub mod trajectory;

pub use control::{ControlConfig, Gain, LawKind, LimitsConfig, NullSpaceConfig};
pub use goals::{GoalsConfig, GoalsSection};
pub use mujoco::{MujocoConfig, MujocoSection};
pub use plant::{IntegratorKind, MismatchConfig, PlantConfig};
pub use trajectory::{TrajectoryConfig, WaypointConfig};

use check::{Invalid, Origin, Range};
use model::number::Number;
use model::urdf::{ChainDescription, UrdfError};
use model::{ArmState, Chain};
use nalgebra::{SVector, Vector3};
use serde::Deserialize;
use serde::de::DeserializeOwned;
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
    /// `[robot]` does not give a usable chain: the URDF is missing or refused, a link is
    /// not in it, or its chain's dynamics are singular.
    #[error("{file}: {key}: {source}{hint}")]
    Robot {
        /// The scenario file.
        file: PathBuf,
        /// The key at fault: `robot.urdf`, `robot.base` or `robot.tip`.
        key: &'static str,
        /// The loader's refusal, naming the URDF file and its element (boxed: it is large).
        source: Box<UrdfError>,
        /// What to do, when the message alone does not say: for a relative path to no
        /// file, how `robot.urdf` is resolved. Empty otherwise.
        hint: String,
    },
    /// The chain does not fit the caller (its joint count).
    #[error(transparent)]
    Urdf(#[from] UrdfError),
}

/// `run.duration` [s].
pub const RUN_DURATION: Range = Range::above(0.0, 3600.0, "s");
/// The length of `robot.gravity` [m/s²].
pub const GRAVITY: Range = Range::closed(0.0, 100.0, "m/s²");

/// Every section of a scenario file, as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Sections {
    #[serde(default)]
    name: Option<String>,
    robot: RobotConfig,
    initial: InitialConfig,
    #[serde(default)]
    run: RunConfig,
    control: ControlConfig,
    trajectory: TrajectoryConfig,
    #[serde(default)]
    goals: GoalsSection,
    #[serde(default)]
    plant: PlantConfig,
    #[serde(default)]
    mujoco: Option<MujocoSection>,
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

/// A scenario file read and every section checked, with the robot's chain.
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
    /// `[control]`.
    pub control: ControlConfig,
    /// `[trajectory]`.
    pub trajectory: TrajectoryConfig,
    /// `[goals]` (its defaults when absent).
    pub goals: GoalsSection,
    /// `[plant]` (its defaults when absent).
    pub plant: PlantConfig,
    /// `[mujoco]`, if given.
    pub mujoco: Option<MujocoSection>,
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
    model::file::read_text(file).map_err(|e| ConfigError::Read {
        file: file.to_owned(),
        reason: e.to_string(),
    })
}

impl Scenario {
    /// Reads and checks every section of a scenario file and loads its chain.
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
        let sections: Sections = from_toml(&text, file)?;
        let chain = Self::load_chain(&sections.robot, file)?;
        let scenario = Self {
            file: file.to_owned(),
            name: sections.name,
            robot: sections.robot,
            initial: sections.initial,
            run: sections.run,
            control: sections.control,
            trajectory: sections.trajectory.resolve(file)?,
            goals: sections.goals,
            plant: sections.plant,
            mujoco: sections.mujoco,
            chain,
            text,
        };
        scenario.check()?;
        Ok(scenario)
    }

    /// The chain `[robot]` names, its URDF resolved against the scenario's folder, and
    /// checked to have dynamics (a mass matrix that is not singular at every pose).
    fn load_chain(robot: &RobotConfig, file: &Path) -> Result<ChainDescription, ConfigError> {
        let urdf = file.parent().unwrap_or(Path::new(".")).join(&robot.urdf);
        let chain = ChainDescription::from_file(&urdf, &robot.base, &robot.tip)
            .and_then(|c| c.check_dynamics().map(|()| c));
        chain.map_err(|source| {
            let key = match &source {
                UrdfError::MissingLink { link, context, .. } if context.contains("chain's") => {
                    if *link == robot.tip {
                        "robot.tip"
                    } else {
                        "robot.base"
                    }
                }
                UrdfError::NotAncestor { .. } | UrdfError::NoJoints { .. } => "robot.base",
                _ => "robot.urdf",
            };
            let hint = if robot.urdf.is_relative() && !urdf.exists() {
                format!(
                    " (robot.urdf = {:?} is resolved against the scenario file's folder: give the path from there, or an absolute one)",
                    robot.urdf.display().to_string()
                )
            } else {
                String::new()
            };
            ConfigError::Robot {
                file: file.to_owned(),
                key,
                source: Box::new(source),
                hint,
            }
        })
    }

    /// The file's text, as read (a recording attaches it).
    #[must_use]
    pub fn text(&self) -> &str {
        &self.text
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

    /// Checks every value of every section (after a change, too).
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
        if let Some(d) = self.run.duration {
            self.range("run.duration", d, RUN_DURATION)?;
        }
        self.control.check(self)?;
        self.trajectory.check(self)?;
        self.goals.check(self)?;
        self.plant.check(self)?;
        if self.mujoco.is_some() {
            MujocoConfig::resolve(self)?;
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
                    "joint {} ({name}) = {} is outside its limits [{}, {}]; set initial.allow_outside_limits = true to start there",
                    i + 1,
                    Number(q),
                    Number(l.lower),
                    Number(l.upper)
                )))?;
            }
            if let Some(&v) = qd.get(i)
                && l.velocity > 0.0
                && v.abs() > l.velocity
            {
                return Err(self.key("initial.qd").invalid(format!(
                    "joint {} ({name}) = {} exceeds its velocity limit {}; set initial.allow_outside_limits = true to start so",
                    i + 1,
                    Number(v),
                    Number(l.velocity)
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
        1.0 / self.control.rate_hz
    }

    /// Simulated duration of a run [s]: `run.duration`, else the trajectory's.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.run
            .duration
            .unwrap_or_else(|| self.trajectory.duration())
    }
}
