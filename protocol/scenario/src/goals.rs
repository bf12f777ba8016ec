//! `[goals]`: what goals sent at run time may ask (`protocol/RUNTIME.md`, "Goals"):
//! whether they are accepted at all, the workspace box their positions must lie in, the
//! largest and the default limits of their motion, the stream timeout, and how near the
//! tip must be to a goal when its motion ends for it to count as reached.
//!
//! ```toml
//! [goals]
//! accept = true                       # default true
//! workspace_min = [-1.0, -1.5, -0.5]  # [m], base frame; default ±2 m
//! workspace_max = [1.2, 0.5, 1.0]
//! stream_timeout = 0.25               # [s]
//! tolerance = [0.005, 0.05]           # [m, rad]: the tip at a goal's end, else Aborted
//! [goals.max]                         # [translation, rotation]; each key optional
//! velocity = [0.5, 1.0]               # [m/s, rad/s]
//! acceleration = [2.0, 4.0]           # [m/s², rad/s²]
//! jerk = [20.0, 40.0]                 # [m/s³, rad/s³]
//! [goals.default]                     # what a goal's 0 takes; at most the maxima
//! velocity = [0.1, 0.3]
//! ```

use crate::check::Range;
use crate::{ConfigError, Scenario};
use serde::Deserialize;

/// `[goals]` as written (every key optional).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalsSection {
    /// Accept goals at all.
    #[serde(default)]
    pub accept: Option<bool>,
    /// The workspace box's lower corner [m], base frame.
    #[serde(default)]
    pub workspace_min: Option<[f64; 3]>,
    /// Its upper corner [m].
    #[serde(default)]
    pub workspace_max: Option<[f64; 3]>,
    /// A stream without a setpoint for this long ends [s].
    #[serde(default)]
    pub stream_timeout: Option<f64>,
    /// The goal tolerance [position m, orientation rad].
    #[serde(default)]
    pub tolerance: Option<[f64; 2]>,
    /// `[goals.max]`.
    #[serde(default)]
    pub max: LimitsTable,
    /// `[goals.default]`.
    #[serde(default)]
    pub default: LimitsTable,
}

/// `[goals.max]` or `[goals.default]`: each [translation, rotation].
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsTable {
    /// [m/s, rad/s].
    #[serde(default)]
    pub velocity: Option<[f64; 2]>,
    /// [m/s², rad/s²].
    #[serde(default)]
    pub acceleration: Option<[f64; 2]>,
    /// [m/s³, rad/s³].
    #[serde(default)]
    pub jerk: Option<[f64; 2]>,
}

/// Velocity, acceleration and jerk bounds, each [translation, rotation].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// [m/s, rad/s].
    pub velocity: [f64; 2],
    /// [m/s², rad/s²].
    pub acceleration: [f64; 2],
    /// [m/s³, rad/s³].
    pub jerk: [f64; 2],
}

/// `[goals]` with its defaults filled in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalsConfig {
    /// Accept goals at all (default true).
    pub accept: bool,
    /// The workspace box's lower corner [m], base frame.
    pub workspace_min: [f64; 3],
    /// Its upper corner [m].
    pub workspace_max: [f64; 3],
    /// A stream without a setpoint for this long ends [s].
    pub stream_timeout: f64,
    /// The goal tolerance: when a goal's motion ends, the tip's error from it (position
    /// [m], orientation [rad]) at most this for `Reached`, else `Aborted` (`GoalTolerance`).
    pub tolerance: [f64; 2],
    /// The largest limits a goal may ask for.
    pub max: Limits,
    /// The limits of a goal that gives none (its 0s).
    pub default: Limits,
}

/// The maxima when `[goals.max]` gives none.
pub const DEFAULT_MAX: Limits = Limits {
    velocity: [0.5, 1.0],
    acceleration: [2.0, 4.0],
    jerk: [20.0, 40.0],
};
/// The defaults when `[goals.default]` gives none (each at most the maximum in use).
pub const DEFAULT_DEFAULT: Limits = Limits {
    velocity: [0.1, 0.3],
    acceleration: [0.5, 1.0],
    jerk: [5.0, 10.0],
};
/// The workspace when `[goals]` gives none: ±2 m about the base on each axis.
pub const DEFAULT_WORKSPACE: [[f64; 3]; 2] = [[-2.0; 3], [2.0; 3]];
/// `goals.stream_timeout` when absent [s].
pub const DEFAULT_STREAM_TIMEOUT: f64 = 0.25;
/// `goals.tolerance` when absent [m, rad]: `control.limits`' defaults for the run's end.
pub const DEFAULT_TOLERANCE: [f64; 2] = [0.005, 0.05];

/// Each coordinate of `goals.workspace_min`, `workspace_max` [m].
pub const WORKSPACE: Range = Range::closed(-100.0, 100.0, "m");
/// `goals.stream_timeout` [s].
pub const STREAM_TIMEOUT: Range = Range::closed(0.01, 60.0, "s");
/// Each of `goals.tolerance` [m or rad].
pub const TOLERANCE: Range = Range::above(0.0, 10.0, "m or rad");
/// Each of `goals.max.velocity`, `goals.default.velocity` [m/s or rad/s].
pub const VELOCITY: Range = Range::above(0.0, 100.0, "m/s or rad/s");
/// Each of `goals.*.acceleration` [m/s² or rad/s²].
pub const ACCELERATION: Range = Range::above(0.0, 1000.0, "m/s² or rad/s²");
/// Each of `goals.*.jerk` [m/s³ or rad/s³].
pub const JERK: Range = Range::above(0.0, 100_000.0, "m/s³ or rad/s³");

impl LimitsTable {
    fn resolve(&self, defaults: &Limits) -> Limits {
        Limits {
            velocity: self.velocity.unwrap_or(defaults.velocity),
            acceleration: self.acceleration.unwrap_or(defaults.acceleration),
            jerk: self.jerk.unwrap_or(defaults.jerk),
        }
    }
}

impl Limits {
    /// The three pairs with their keys' last segment and ranges.
    fn named(&self) -> [(&'static str, [f64; 2], Range); 3] {
        [
            ("velocity", self.velocity, VELOCITY),
            ("acceleration", self.acceleration, ACCELERATION),
            ("jerk", self.jerk, JERK),
        ]
    }

    /// `self` with every entry at most `max`'s.
    fn at_most(&self, max: &Limits) -> Self {
        let min = |a: [f64; 2], b: [f64; 2]| [a[0].min(b[0]), a[1].min(b[1])];
        Self {
            velocity: min(self.velocity, max.velocity),
            acceleration: min(self.acceleration, max.acceleration),
            jerk: min(self.jerk, max.jerk),
        }
    }
}

impl GoalsSection {
    /// The section with its defaults filled in (a `[goals.default]` left out takes the
    /// built-in defaults, lowered to the maxima where they are above them).
    #[must_use]
    pub fn resolve(&self) -> GoalsConfig {
        let max = self.max.resolve(&DEFAULT_MAX);
        let default = self.default.resolve(&DEFAULT_DEFAULT.at_most(&max));
        GoalsConfig {
            accept: self.accept.unwrap_or(true),
            workspace_min: self.workspace_min.unwrap_or(DEFAULT_WORKSPACE[0]),
            workspace_max: self.workspace_max.unwrap_or(DEFAULT_WORKSPACE[1]),
            stream_timeout: self.stream_timeout.unwrap_or(DEFAULT_STREAM_TIMEOUT),
            tolerance: self.tolerance.unwrap_or(DEFAULT_TOLERANCE),
            max,
            default,
        }
    }

    /// Checks every value's range, the box's corners in order and the defaults within
    /// the maxima.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key.
    pub fn check(&self, s: &Scenario) -> Result<(), ConfigError> {
        let g = self.resolve();
        s.each("goals.workspace_min", &g.workspace_min, WORKSPACE)?;
        s.each("goals.workspace_max", &g.workspace_max, WORKSPACE)?;
        if let Some(axis) = (0..3).find(|&i| g.workspace_min[i] >= g.workspace_max[i]) {
            return Err(s.key("goals.workspace_max").invalid(format!(
                "value {axis} is {}, expected above goals.workspace_min's {}",
                g.workspace_max[axis], g.workspace_min[axis]
            )))?;
        }
        s.range("goals.stream_timeout", g.stream_timeout, STREAM_TIMEOUT)?;
        s.each("goals.tolerance", &g.tolerance, TOLERANCE)?;
        for (table, limits) in [("max", &g.max), ("default", &g.default)] {
            for (name, pair, range) in limits.named() {
                s.each(&format!("goals.{table}.{name}"), &pair, range)?;
            }
        }
        for ((name, d, _), (_, m, _)) in g.default.named().into_iter().zip(g.max.named()) {
            if let Some(i) = (0..2).find(|&i| d[i] > m[i]) {
                return Err(s.key(&format!("goals.default.{name}")).invalid(format!(
                    "value {i} is {}, above goals.max.{name}'s {}",
                    d[i], m[i]
                )))?;
            }
        }
        Ok(())
    }
}
