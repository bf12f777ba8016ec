//! Scenario files (TOML, std only): the robot and chain, initial state, desired motion,
//! control law and gains, rates, and the plant's model mismatch. One file describes one
//! run; the controller daemon, the plant process and the in-process simulation read the
//! same file. Unknown fields are refused, and every error names the file and the field.

use crate::law::{Gains, Law};
use crate::model::Chain;
use crate::step::{JointState, SafetyLimits, Settings};
use crate::torque::NullSpaceTask;
use crate::trajectory::{ScrewMotion, Trajectory};
use crate::udq;
use crate::urdf::{ChainDescription, UrdfError};
use nalgebra::{SVector, UnitQuaternion, Vector3, Vector6};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A scenario file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("{file}: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid TOML or does not fit the schema.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message (line, column, field).
        message: String,
    },
    /// A value is out of range.
    #[error("{file}: {field}: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The dotted path of the field.
        field: String,
        /// What was expected and what was found.
        reason: String,
    },
    /// The robot's URDF does not give the chain.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
}

/// A whole scenario file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A short name for reports.
    #[serde(default)]
    pub name: Option<String>,
    /// Which robot and chain.
    pub robot: RobotConfig,
    /// Where the arm starts.
    pub initial: InitialConfig,
    /// What the tip should do.
    pub trajectory: TrajectoryConfig,
    /// The control law, gains and rate.
    pub control: ControlConfig,
    /// The simulated plant.
    #[serde(default)]
    pub plant: PlantConfig,
    /// How long a run lasts.
    #[serde(default)]
    pub run: RunConfig,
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
}

/// `[trajectory]`: the desired tip motion, in the base frame.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectoryConfig {
    /// The paper's screw motion: x_d = exp(θ(t)/2·ŝ)·S, θ a cubic from θ_i to θ_f over T.
    Screw {
        /// T [s].
        duration: f64,
        /// θ_i [rad].
        theta_start: f64,
        /// θ_f [rad].
        theta_end: f64,
        /// A point of the line [m].
        line_point: [f64; 3],
        /// The line's direction.
        line_direction: [f64; 3],
        /// Translation along the line per radian [m/rad].
        #[serde(default)]
        pitch: f64,
        /// Position of the start pose S [m].
        start_position: [f64; 3],
        /// Orientation of S as URDF roll, pitch, yaw [rad].
        start_rpy: [f64; 3],
    },
    /// Hold a pose: the given one, or the initial tip pose when absent.
    Hold {
        /// Position [m].
        #[serde(default)]
        position: Option<[f64; 3]>,
        /// Orientation as roll, pitch, yaw [rad].
        #[serde(default)]
        rpy: Option<[f64; 3]>,
    },
}

/// Which control law.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LawKind {
    /// Eq 35.
    Coupled,
    /// Eq 39.
    Decoupled,
}

/// A gain: one number for all six axes, or six [rotation x y z, translation x y z].
#[derive(Clone, Copy, Debug, Deserialize, serde::Serialize, PartialEq)]
#[serde(
    untagged,
    expecting = "a number, or a list of 6 numbers [rot x, y, z, trans x, y, z]"
)]
pub enum Gain {
    /// The same on every axis.
    Uniform(f64),
    /// Per axis.
    Diagonal([f64; 6]),
}

impl Gain {
    fn vector(&self) -> Vector6<f64> {
        match self {
            Self::Uniform(k) => Vector6::repeat(*k),
            Self::Diagonal(k) => Vector6::from_column_slice(k),
        }
    }
}

/// `[control]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Coupled or decoupled.
    pub law: LawKind,
    /// K_p [1/s²].
    pub kp: Gain,
    /// K_v [1/s].
    pub kv: Gain,
    /// Control rate [Hz].
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// μ of the damped least-squares inverse.
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// Posture task for redundant arms; off when absent.
    #[serde(default)]
    pub null_space: Option<NullSpaceConfig>,
    /// Reflexes on the measured state.
    #[serde(default)]
    pub limits: LimitsConfig,
}

fn default_rate() -> f64 {
    200.0
}

fn default_damping() -> f64 {
    1e-3
}

/// `[control.null_space]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NullSpaceConfig {
    /// Rest posture; the initial q when absent.
    #[serde(default)]
    pub rest: Option<Vec<f64>>,
    /// Stiffness [1/s²].
    pub kp: f64,
    /// Damping [1/s].
    pub kd: f64,
}

/// `[control.limits]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    /// Fault above this multiple of the URDF velocity limit; off when absent.
    #[serde(default)]
    pub velocity_scale: Option<f64>,
    /// Fault this far [rad or m] outside the URDF position limits; off when absent.
    #[serde(default)]
    pub position_margin: Option<f64>,
}

/// How the simulated plant integrates.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Fourth-order Runge-Kutta.
    #[default]
    Rk4,
    /// Semi-implicit Euler.
    SemiImplicitEuler,
}

/// `[plant]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Physics rate [Hz]: the integrator's largest step is its inverse.
    pub physics_rate_hz: f64,
    /// Integrator.
    pub integrator: IntegratorKind,
    /// How the plant differs from the controller's model.
    pub mismatch: MismatchConfig,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            physics_rate_hz: 1000.0,
            integrator: IntegratorKind::Rk4,
            mismatch: MismatchConfig::default(),
        }
    }
}

/// `[plant.mismatch]`: all off by default.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MismatchConfig {
    /// Apply the URDF's joint damping and friction in the plant (the controller ignores them).
    pub joint_losses: bool,
    /// Factor on the plant's link masses.
    pub mass_scale: f64,
    /// Factor on the plant's link rotational inertias.
    pub inertia_scale: f64,
    /// Unmodelled payload at the tip [kg].
    pub payload_mass: f64,
    /// Its centre of mass in the tip frame [m].
    pub payload_com: [f64; 3],
    /// Standard deviation of the noise on measured q [rad or m].
    pub noise_q_std: f64,
    /// Standard deviation of the noise on measured q̇ [rad/s or m/s].
    pub noise_qd_std: f64,
    /// Seed of the noise.
    pub noise_seed: u64,
    /// Measurement delay [sensor samples] (control ticks in-process and whenever the plant's
    /// sensor runs at the control rate, its default).
    pub delay_ticks: usize,
}

impl Default for MismatchConfig {
    fn default() -> Self {
        Self {
            joint_losses: false,
            mass_scale: 1.0,
            inertia_scale: 1.0,
            payload_mass: 0.0,
            payload_com: [0.0; 3],
            noise_q_std: 0.0,
            noise_qd_std: 0.0,
            noise_seed: 1,
            delay_ticks: 0,
        }
    }
}

/// `[run]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Simulated duration [s]; the trajectory's duration when absent.
    #[serde(default)]
    pub duration: Option<f64>,
}

/// A scenario read from a file, checked, with its chain.
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    /// The file it came from.
    pub file: PathBuf,
    /// Its contents.
    pub scenario: Scenario,
    /// The robot's chain.
    pub chain: ChainDescription,
}

impl Scenario {
    /// Reads, checks and resolves a scenario file.
    pub fn load(file: &Path) -> Result<LoadedScenario, ConfigError> {
        let text = std::fs::read_to_string(file).map_err(|source| ConfigError::Read {
            file: file.to_owned(),
            source,
        })?;
        Self::parse(&text, file)
    }

    /// Parses and checks scenario text; `file` names it in errors and anchors the URDF path.
    pub fn parse(text: &str, file: &Path) -> Result<LoadedScenario, ConfigError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_owned(),
            message: e.to_string(),
        })?;
        let urdf = file
            .parent()
            .unwrap_or(Path::new("."))
            .join(&scenario.robot.urdf);
        let chain = ChainDescription::from_file(&urdf, &scenario.robot.base, &scenario.robot.tip)?;
        let loaded = LoadedScenario {
            file: file.to_owned(),
            scenario,
            chain,
        };
        loaded.check()?;
        Ok(loaded)
    }
}

impl LoadedScenario {
    fn invalid(&self, field: &str, reason: String) -> ConfigError {
        ConfigError::Invalid {
            file: self.file.clone(),
            field: field.to_owned(),
            reason,
        }
    }

    /// Requires `v` finite, above `lo` (strictly when `strict_lo`) and at most `hi`.
    fn range(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        strict_lo: bool,
    ) -> Result<(), ConfigError> {
        let ok = v.is_finite() && (if strict_lo { v > lo } else { v >= lo }) && v <= hi;
        if ok {
            return Ok(());
        }
        let op = if strict_lo { ">" } else { "≥" };
        Err(self.invalid(
            field,
            format!("expected a finite number {op} {lo} and ≤ {hi}, got {v}"),
        ))
    }

    fn joints(&self, field: &str, v: &[f64]) -> Result<(), ConfigError> {
        let n = self.chain.dof();
        if v.len() != n {
            return Err(self.invalid(
                field,
                format!(
                    "expected {n} values (joints {}), got {}",
                    self.chain.joint_names.join(", "),
                    v.len()
                ),
            ));
        }
        match v.iter().position(|x| !x.is_finite()) {
            Some(k) => Err(self.invalid(field, format!("value {k} is not finite"))),
            None => Ok(()),
        }
    }

    fn finite(&self, field: &str, v: &[f64]) -> Result<(), ConfigError> {
        match v.iter().position(|x| !x.is_finite()) {
            Some(k) => Err(self.invalid(field, format!("value {k} is not finite"))),
            None => Ok(()),
        }
    }

    /// Checks every value's range (after a change to the scenario, too).
    pub fn check(&self) -> Result<(), ConfigError> {
        let s = &self.scenario;
        if let Some(g) = &s.robot.gravity {
            self.finite("robot.gravity", g)?;
        }
        self.joints("initial.q", &s.initial.q)?;
        if let Some(qd) = &s.initial.qd {
            self.joints("initial.qd", qd)?;
        }
        match &s.trajectory {
            TrajectoryConfig::Screw {
                duration,
                theta_start,
                theta_end,
                line_point,
                line_direction,
                pitch,
                start_position,
                start_rpy,
            } => {
                self.range("trajectory.duration", *duration, 0.0, 1e6, true)?;
                self.finite("trajectory.theta_start", &[*theta_start])?;
                self.finite("trajectory.theta_end", &[*theta_end])?;
                self.finite("trajectory.line_point", line_point)?;
                self.finite("trajectory.line_direction", line_direction)?;
                if Vector3::from(*line_direction).norm() < 1e-9 {
                    return Err(self.invalid(
                        "trajectory.line_direction",
                        "expected a non-zero vector".into(),
                    ));
                }
                self.finite("trajectory.pitch", &[*pitch])?;
                self.finite("trajectory.start_position", start_position)?;
                self.finite("trajectory.start_rpy", start_rpy)?;
            }
            TrajectoryConfig::Hold { position, rpy } => {
                if let Some(p) = position {
                    self.finite("trajectory.position", p)?;
                }
                if let Some(r) = rpy {
                    self.finite("trajectory.rpy", r)?;
                }
            }
        }
        let c = &s.control;
        for (field, gain) in [("control.kp", &c.kp), ("control.kv", &c.kv)] {
            for k in gain.vector().iter() {
                self.range(field, *k, 0.0, 1e7, false)?;
            }
        }
        self.range("control.rate_hz", c.rate_hz, 0.0, 100_000.0, true)?;
        self.range("control.damping", c.damping, 0.0, 1e6, false)?;
        if let Some(ns) = &c.null_space {
            if let Some(rest) = &ns.rest {
                self.joints("control.null_space.rest", rest)?;
            }
            self.range("control.null_space.kp", ns.kp, 0.0, 1e7, false)?;
            self.range("control.null_space.kd", ns.kd, 0.0, 1e7, false)?;
        }
        if let Some(v) = c.limits.velocity_scale {
            self.range("control.limits.velocity_scale", v, 0.0, 1e3, true)?;
        }
        if let Some(m) = c.limits.position_margin {
            self.range("control.limits.position_margin", m, 0.0, 1e3, false)?;
        }
        let p = &s.plant;
        self.range("plant.physics_rate_hz", p.physics_rate_hz, 0.0, 1e6, true)?;
        let m = &p.mismatch;
        self.range("plant.mismatch.mass_scale", m.mass_scale, 0.0, 100.0, true)?;
        self.range(
            "plant.mismatch.inertia_scale",
            m.inertia_scale,
            0.0,
            100.0,
            true,
        )?;
        self.range(
            "plant.mismatch.payload_mass",
            m.payload_mass,
            0.0,
            1e4,
            false,
        )?;
        self.finite("plant.mismatch.payload_com", &m.payload_com)?;
        self.range(
            "plant.mismatch.noise_q_std",
            m.noise_q_std,
            0.0,
            10.0,
            false,
        )?;
        self.range(
            "plant.mismatch.noise_qd_std",
            m.noise_qd_std,
            0.0,
            100.0,
            false,
        )?;
        if m.delay_ticks > 16 {
            return Err(self.invalid(
                "plant.mismatch.delay_ticks",
                format!("expected at most 16 ticks, got {}", m.delay_ticks),
            ));
        }
        if let Some(d) = s.run.duration {
            self.range("run.duration", d, 0.0, 1e7, true)?;
        }
        Ok(())
    }

    /// The controller's model of the chain, under the scenario's gravity.
    pub fn chain<const N: usize>(&self) -> Result<Chain<N>, ConfigError> {
        let chain = self.chain.chain::<N>()?;
        Ok(match self.scenario.robot.gravity {
            Some(g) => chain.with_gravity(Vector3::from(g)),
            None => chain,
        })
    }

    /// The joint state at t = 0.
    #[must_use]
    pub fn initial_state<const N: usize>(&self) -> JointState<N> {
        let i = &self.scenario.initial;
        JointState {
            q: SVector::from_column_slice(&i.q),
            qd: i
                .qd
                .as_deref()
                .map_or_else(SVector::zeros, SVector::from_column_slice),
        }
    }

    /// Control period [s].
    #[must_use]
    pub fn control_period(&self) -> f64 {
        1.0 / self.scenario.control.rate_hz
    }

    /// Simulated duration of a run [s].
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.scenario
            .run
            .duration
            .unwrap_or(match &self.scenario.trajectory {
                TrajectoryConfig::Screw { duration, .. } => *duration,
                TrajectoryConfig::Hold { .. } => 10.0,
            })
    }

    /// The controller settings on `chain` (for the initial tip pose of a hold).
    pub fn settings<const N: usize>(&self, chain: &Chain<N>) -> Result<Settings<N>, ConfigError> {
        let c = &self.scenario.control;
        let gains = Gains {
            kp: c.kp.vector(),
            kv: c.kv.vector(),
        };
        let law = match c.law {
            LawKind::Coupled => Law::Coupled(gains),
            LawKind::Decoupled => Law::Decoupled(gains),
        };
        let initial = self.initial_state::<N>();
        let trajectory = match &self.scenario.trajectory {
            TrajectoryConfig::Screw {
                duration,
                theta_start,
                theta_end,
                line_point,
                line_direction,
                pitch,
                start_position,
                start_rpy,
            } => {
                let start =
                    udq::from_position_rotation(Vector3::from(*start_position), rpy(start_rpy));
                let screw = ScrewMotion::new(
                    Vector3::from(*line_point),
                    Vector3::from(*line_direction),
                    *pitch,
                    start,
                    (*theta_start, *theta_end),
                    *duration,
                )
                .map_err(|e| self.invalid("trajectory", e.to_string()))?;
                Trajectory::Screw(screw)
            }
            TrajectoryConfig::Hold { position, rpy: r } => {
                let here = chain.forward_kinematics(&initial.q);
                let p = position.map_or_else(|| udq::position(&here), Vector3::from);
                let rot = r.as_ref().map_or_else(|| here.rotation(), rpy);
                Trajectory::Hold(udq::from_position_rotation(p, rot))
            }
        };
        let null_space = c.null_space.as_ref().map(|ns| NullSpaceTask {
            rest: ns
                .rest
                .as_deref()
                .map_or(initial.q, SVector::from_column_slice),
            kp: ns.kp,
            kd: ns.kd,
        });
        Ok(Settings {
            law,
            trajectory,
            damping: c.damping,
            null_space,
            limits: SafetyLimits {
                velocity_scale: c.limits.velocity_scale,
                position_margin: c.limits.position_margin,
            },
        })
    }
}

fn rpy(r: &[f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(r[0], r[1], r[2])
}
