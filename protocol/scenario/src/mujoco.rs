//! `[mujoco]`: what the MuJoCo plant adds to the scenario's robot
//! and how it integrates. Every key is optional; without the section the MuJoCo plant runs
//! the same rigid bodies as the simulator (`[plant]`'s integrator and rate), with no stops,
//! no contact and no joint losses. Unknown keys are refused, and every error names the
//! file and the key.
//!
//! ```toml
//! [mujoco]
//! mjcf = "../robots/my_arm.xml"  # optional: an MJCF instead of the scenario's URDF
//! integrator = "rk4"             # euler | implicit | implicitfast | rk4 (default: [plant]'s)
//! timestep = 0.001               # [s] (default: 1 / plant.physics_rate_hz)
//! limits = false                 # joint range stops (soft constraints)
//! contact = false                # contact between the arm and the scene's boxes
//! damping = false                # the model's joint damping (URDF <dynamics damping>)
//! frictionloss = false           # the model's friction loss (URDF <dynamics friction>)
//! armature = false               # the model's armature (an MJCF's; URDF has none)
//! [[mujoco.box]]                 # scene additions, fixed in the world (the URDF's root frame)
//! name = "table"
//! pos = [0.6, -0.4, -0.25]       # centre [m]
//! half_size = [0.4, 0.4, 0.02]   # [m]
//! ```

use crate::check::Range;
use crate::plant::{IntegratorKind, MismatchConfig};
use crate::{ConfigError, Scenario};
use serde::Deserialize;
use std::path::PathBuf;

/// MuJoCo's integrators (`mjtIntegrator`).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Semi-implicit Euler (velocities first; damping implicit).
    Euler,
    /// Implicit in velocity, with the derivatives of all forces.
    Implicit,
    /// Implicit in velocity, without the Coriolis derivatives.
    Implicitfast,
    /// Classical fourth-order Runge-Kutta.
    Rk4,
}

impl Integrator {
    /// MuJoCo's integrator closest to the simulator's `[plant].integrator`: RK4 for RK4,
    /// else Euler, for the simulator's one- and two-call steps alike: like them, MuJoCo's
    /// Euler takes the joint damping implicitly (explicit steps of a control period diverge
    /// with the URDF's damping in the simulator, `plant/tests/integrator.rs`).
    #[must_use]
    pub fn like(plant: IntegratorKind) -> Self {
        match plant {
            IntegratorKind::Rk4 => Self::Rk4,
            IntegratorKind::SemiImplicitEuler
            | IntegratorKind::EulerTrapezoid
            | IntegratorKind::LinearAcceleration => Self::Euler,
        }
    }
}

/// One `[[mujoco.box]]`: a box fixed in the world.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SceneBox {
    /// Its name in the MuJoCo model (geom name).
    pub name: String,
    /// Centre in the world frame (the URDF's root link) [m].
    pub pos: [f64; 3],
    /// Half-extents along the world axes [m].
    pub half_size: [f64; 3],
}

/// `[mujoco]` as written (every key optional).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MujocoSection {
    /// An MJCF instead of the scenario's URDF, relative to the scenario file.
    pub mjcf: Option<PathBuf>,
    /// MuJoCo's integrator; the one closest to `plant.integrator` when absent.
    pub integrator: Option<Integrator>,
    /// MuJoCo's time step [s]; 1 / `plant.physics_rate_hz` when absent.
    pub timestep: Option<f64>,
    /// Joint range stops.
    #[serde(default)]
    pub limits: bool,
    /// Contact between the arm and the scene's boxes.
    #[serde(default)]
    pub contact: bool,
    /// The model's joint damping.
    #[serde(default)]
    pub damping: bool,
    /// The model's friction loss.
    #[serde(default)]
    pub frictionloss: bool,
    /// The model's armature.
    #[serde(default)]
    pub armature: bool,
    /// Boxes fixed in the world.
    #[serde(default, rename = "box")]
    pub boxes: Vec<SceneBox>,
}

/// `[mujoco]`, checked, with its defaults filled in from `[plant]`.
#[derive(Clone, Debug, PartialEq)]
pub struct MujocoConfig {
    /// The MJCF to load, resolved against the scenario's directory; `None`: the URDF.
    pub mjcf: Option<PathBuf>,
    /// The integrator.
    pub integrator: Integrator,
    /// MuJoCo's time step [s]: the largest physics step.
    pub timestep: f64,
    /// Joint range stops on.
    pub limits: bool,
    /// Contact between the arm and the scene on.
    pub contact: bool,
    /// The model's joint damping on.
    pub damping: bool,
    /// The model's friction loss on.
    pub frictionloss: bool,
    /// The model's armature on.
    pub armature: bool,
    /// Boxes fixed in the world.
    pub boxes: Vec<SceneBox>,
}

/// `mujoco.timestep` [s].
pub const TIMESTEP: Range = Range::closed(1e-5, 0.1, "s");
/// Each coordinate of `mujoco.box[i].pos` [m].
pub const BOX_POS: Range = Range::closed(-100.0, 100.0, "m");
/// Each of `mujoco.box[i].half_size` [m].
pub const BOX_HALF_SIZE: Range = Range::closed(1e-4, 100.0, "m");

impl MujocoConfig {
    /// `[mujoco]` of `scenario` (every default if absent), with the defaults that come from
    /// `[plant]` filled in, checked.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn resolve(scenario: &Scenario) -> Result<Self, ConfigError> {
        let s = scenario.mujoco.clone().unwrap_or_default();
        let plant = &scenario.plant;
        let dir = scenario
            .file
            .parent()
            .map(PathBuf::from)
            .unwrap_or_default();
        let config = Self {
            mjcf: s.mjcf.map(|f| dir.join(f)),
            integrator: s
                .integrator
                .unwrap_or_else(|| Integrator::like(plant.integrator)),
            timestep: s.timestep.unwrap_or(1.0 / plant.physics_rate_hz),
            limits: s.limits,
            contact: s.contact,
            damping: s.damping,
            frictionloss: s.frictionloss,
            armature: s.armature,
            boxes: s.boxes,
        };
        config.check(scenario)?;
        Ok(config)
    }

    /// Checks every value (after a change, too).
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self, s: &Scenario) -> Result<(), ConfigError> {
        s.range("mujoco.timestep", self.timestep, TIMESTEP)?;
        let period = s.control_period();
        if self.timestep > period * (1.0 + 1e-12) {
            return Err(s.key("mujoco.timestep").invalid(format!(
                "expected at most the control period 1/control.rate_hz = {period} s (one physics step or more per period), got {}",
                self.timestep
            )))?;
        }
        if let Some(f) = &self.mjcf
            && !f.is_file()
        {
            return Err(s
                .key("mujoco.mjcf")
                .invalid(format!("expected an MJCF file, {} is none", f.display())))?;
        }
        for (i, b) in self.boxes.iter().enumerate() {
            if b.name.is_empty() {
                return Err(s
                    .key(&format!("mujoco.box[{i}].name"))
                    .invalid("expected a name, got an empty one"))?;
            }
            if self.boxes[..i].iter().any(|o| o.name == b.name) {
                return Err(s.key(&format!("mujoco.box[{i}].name")).invalid(format!(
                    "expected a unique name, {:?} is used twice",
                    b.name
                )))?;
            }
            s.each(&format!("mujoco.box[{i}].pos"), &b.pos, BOX_POS)?;
            s.each(
                &format!("mujoco.box[{i}].half_size"),
                &b.half_size,
                BOX_HALF_SIZE,
            )?;
        }
        Ok(())
    }

    /// Refuses a declared `[plant.mismatch]`: the MuJoCo plant applies none (its joint
    /// losses are its own keys), so a file that declares one cannot mean the same run there.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming `plant.mismatch`.
    pub fn refuse_mismatch(s: &Scenario) -> Result<(), ConfigError> {
        if s.plant.mismatch != MismatchConfig::default() {
            return Err(s.key("plant.mismatch").invalid(
                "the MuJoCo plant applies no declared mismatch; expected none, got one (its joint losses are mujoco.damping and mujoco.frictionloss)",
            ))?;
        }
        Ok(())
    }

    /// Physics steps per second [Hz].
    #[must_use]
    pub fn physics_rate_hz(&self) -> f64 {
        1.0 / self.timestep
    }
}
