//! A sweep file (`configs/sweeps/*.toml`): the scenario, the simulator's step, the gain
//! grid, the declared mismatch distributions, the draws and their seed, and the criterion.
//! Unknown keys are refused; every error names the file and the key.

use scenario::ConfigError;
use scenario::IntegratorKind;
use scenario::LawKind;
use scenario::Scenario;
use scenario::check::{Origin, Range};
use scenario::control::GAIN;
use scenario::plant as ps;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A sweep file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// The scenario file, relative to the sweep file.
    pub scenario: PathBuf,
    /// Seed of the mismatch draws.
    pub seed: u64,
    /// Mismatch draws per gain point.
    pub draws: usize,
    /// Simulated duration of each run [s].
    pub duration: f64,
    /// Start of Table 1's window [s]; it ends with the run.
    pub window_from: f64,
    /// The laws compared.
    pub laws: Vec<LawKind>,
    /// The simulator's step for every run.
    pub plant: StepConfig,
    /// The gain grid.
    pub grid: GridConfig,
    /// The declared mismatch distributions.
    pub mismatch: MismatchDistributions,
    /// How the best gains are chosen.
    pub criterion: Criterion,
}

/// `[plant]`: the integrator and physics rate of every run (`docs/performance.md`).
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepConfig {
    /// `rk4`, `semi_implicit_euler`, `euler_trapezoid` or `linear_acceleration`.
    pub integrator: IntegratorKind,
    /// Physics rate [Hz].
    pub physics_rate_hz: f64,
}

/// `[grid]`: K_p and K_v (uniform over the six axes), each a range of points.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// K_p [1/s²].
    pub kp: Axis,
    /// K_v [1/s].
    pub kv: Axis,
}

/// One axis of the grid: `points` values from `from` to `to`, both included.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values, at least 1.
    pub points: usize,
    /// Spacing.
    #[serde(default)]
    pub scale: Scale,
}

/// Spacing of an axis.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Evenly spaced logarithms.
    #[default]
    Log,
    /// Evenly spaced values.
    Linear,
}

impl Axis {
    /// The axis' values, `from` first.
    #[must_use]
    pub fn values(&self) -> Vec<f64> {
        let n = self.points;
        (0..n)
            .map(|i| {
                let f = if n > 1 {
                    i as f64 / (n - 1) as f64
                } else {
                    0.0
                };
                match self.scale {
                    Scale::Linear => self.from + f * (self.to - self.from),
                    Scale::Log => self.from * (self.to / self.from).powf(f),
                }
            })
            .collect()
    }
}

/// A declared value: fixed, or uniform in `[low, high]`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(untagged, expecting = "a number, or [low, high] for a uniform draw")]
pub enum Spread {
    /// Always this value.
    Fixed(f64),
    /// Uniform in [low, high].
    Uniform([f64; 2]),
}

/// A declared whole number: fixed, or uniform over `low..=high`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "a whole number, or [low, high] for a uniform draw"
)]
pub enum WholeSpread {
    /// Always this value.
    Fixed(usize),
    /// Uniform over low..=high.
    Uniform([usize; 2]),
}

/// `[mismatch]`: the `[plant.mismatch]` keys, each fixed or drawn; absent keys are off.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MismatchDistributions {
    /// Probability in [0, 1] that a draw applies the URDF's joint damping and friction
    /// (1: every draw).
    #[serde(default)]
    pub joint_losses: f64,
    /// Factor on the plant's link masses.
    #[serde(default)]
    pub mass_scale: Option<Spread>,
    /// Factor on the plant's link rotational inertias.
    #[serde(default)]
    pub inertia_scale: Option<Spread>,
    /// Unmodelled tip payload [kg].
    #[serde(default)]
    pub payload_mass: Option<Spread>,
    /// Its centre of mass in the tip frame [m].
    #[serde(default)]
    pub payload_com: [f64; 3],
    /// Standard deviation of the noise on measured q [rad or m].
    #[serde(default)]
    pub noise_q_std: Option<Spread>,
    /// Standard deviation of the noise on measured q̇ [rad/s or m/s].
    #[serde(default)]
    pub noise_qd_std: Option<Spread>,
    /// Measurement delay [control ticks].
    #[serde(default)]
    pub delay_ticks: Option<WholeSpread>,
}

/// `[criterion]`: the best gains of a law minimise the mean of `minimise` over the draws
/// among the gain points where every draw ran without fault and within the limits.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criterion {
    /// The figure to minimise.
    pub minimise: Figure,
    /// Largest fraction of a run's ticks with some torque saturated, in [0, 1].
    pub max_saturated_fraction: f64,
    /// Largest |τᵢ| allowed inside Table 1's window [N·m or N] (after the start-up
    /// transient, which saturates at the effort limits).
    pub max_window_torque_nm: f64,
}

/// A Table 1 figure to minimise.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Figure {
    /// RMSE of the orientation error angle [rad].
    RmseOrient,
    /// RMSE of the position error [m].
    RmsePos,
}

/// `draws` [1, 10000].
const DRAWS: Range = Range::closed(1.0, 10_000.0, "draws");
/// `duration` [s].
const DURATION: Range = Range::above(0.0, 3600.0, "s");
/// Points per grid axis.
const POINTS: Range = Range::closed(1.0, 1000.0, "points");
/// `criterion.max_saturated_fraction`.
const FRACTION: Range = Range::closed(0.0, 1.0, "");
/// `criterion.max_window_torque_nm` [N·m].
const TORQUE: Range = Range::above(0.0, 1e6, "N·m or N");
/// Probability of joint losses.
const PROBABILITY: Range = Range::closed(0.0, 1.0, "");

impl SweepConfig {
    /// Reads and checks a sweep file and the scenario it names.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn load(file: &Path) -> Result<(Self, Scenario), ConfigError> {
        let config: Self = scenario::read_toml(file)?;
        config.check(file)?;
        let scenario = Scenario::load(
            &file
                .parent()
                .unwrap_or(Path::new("."))
                .join(&config.scenario),
        )?;
        Ok((config, scenario))
    }

    /// Checks every value's range (after an override from the command line, too);
    /// errors name `file` and the key.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self, file: &Path) -> Result<(), ConfigError> {
        let at = |key: &str| Origin::key(file, key);
        at("draws").check(self.draws as f64, DRAWS)?;
        at("duration").check(self.duration, DURATION)?;
        if !(self.window_from.is_finite()
            && self.window_from >= 0.0
            && self.window_from < self.duration)
        {
            return Err(at("window_from").invalid(format!(
                "expected a time in [0, duration = {} s), got {}",
                self.duration, self.window_from
            )))?;
        }
        if self.laws.is_empty() {
            return Err(at("laws").invalid("expected at least one of coupled, decoupled"))?;
        }
        at("plant.physics_rate_hz").check(self.plant.physics_rate_hz, ps::PHYSICS_RATE)?;
        for (name, axis) in [("grid.kp", &self.grid.kp), ("grid.kv", &self.grid.kv)] {
            at(&format!("{name}.points")).check(axis.points as f64, POINTS)?;
            let bound = if axis.scale == Scale::Log {
                Range::above(0.0, GAIN.max, "")
            } else {
                GAIN
            };
            at(&format!("{name}.from")).check(axis.from, bound)?;
            at(&format!("{name}.to")).check(axis.to, bound)?;
        }
        let m = &self.mismatch;
        let spreads = [
            ("mismatch.mass_scale", m.mass_scale, ps::SCALE),
            ("mismatch.inertia_scale", m.inertia_scale, ps::SCALE),
            ("mismatch.payload_mass", m.payload_mass, ps::PAYLOAD_MASS),
            ("mismatch.noise_q_std", m.noise_q_std, ps::NOISE_Q),
            ("mismatch.noise_qd_std", m.noise_qd_std, ps::NOISE_QD),
        ];
        for (key, spread, range) in spreads {
            check_spread(&at(key), spread, range)?;
        }
        at("mismatch.joint_losses").check(m.joint_losses, PROBABILITY)?;
        for c in m.payload_com {
            at("mismatch.payload_com").check(c, ps::PAYLOAD_COM)?;
        }
        if let Some(d) = m.delay_ticks {
            let (low, high) = match d {
                WholeSpread::Fixed(v) => (v, v),
                WholeSpread::Uniform([l, h]) => (l, h),
            };
            if low > high || high > ps::MAX_DELAY_TICKS {
                return Err(at("mismatch.delay_ticks").invalid(format!(
                    "expected low ≤ high ≤ {} ticks, got [{low}, {high}]",
                    ps::MAX_DELAY_TICKS
                )))?;
            }
        }
        let c = &self.criterion;
        at("criterion.max_saturated_fraction").check(c.max_saturated_fraction, FRACTION)?;
        at("criterion.max_window_torque_nm").check(c.max_window_torque_nm, TORQUE)?;
        Ok(())
    }
}

/// Checks both ends of a spread against `range`, and low ≤ high.
fn check_spread(at: &Origin, spread: Option<Spread>, range: Range) -> Result<(), ConfigError> {
    match spread {
        None => Ok(()),
        Some(Spread::Fixed(v)) => Ok(at.check(v, range).map(|_| ())?),
        Some(Spread::Uniform([low, high])) => {
            at.check(low, range)?;
            at.check(high, range)?;
            if low > high {
                return Err(at.invalid(format!(
                    "expected [low, high] with low ≤ high, got [{low}, {high}]"
                )))?;
            }
            Ok(())
        }
    }
}
