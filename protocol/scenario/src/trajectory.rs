//! `[trajectory]`: the desired tip motion, in the chain's base frame.

use crate::check::Range;
use crate::{ConfigError, Scenario};
use model::number::Number;
use nalgebra::Vector3;
use serde::Deserialize;
use std::path::{Path, PathBuf};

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
    /// Hold the tip where the plant's first state puts it and wait for goals.
    Idle {},
    /// Through a list of poses, planned as screw motions (the same planner as goals), from
    /// the tip pose of `[initial]`: `waypoints` here, or the timed poses of a CSV `file`.
    Waypoints {
        /// Blend the segments instead of stopping at each waypoint.
        #[serde(default)]
        blend: bool,
        /// A CSV file of timed poses (`t,x,y,z,qw,qx,qy,qz`, t [s] from the start, growing),
        /// relative to the scenario file.
        #[serde(default)]
        file: Option<PathBuf>,
        /// The poses, in order (at most [`MAX_WAYPOINTS`]).
        #[serde(default)]
        waypoints: Vec<WaypointConfig>,
    },
}

/// One pose of `trajectory.waypoints` (or one row of its CSV file).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WaypointConfig {
    /// Position [m], base frame.
    pub position: [f64; 3],
    /// Orientation as URDF roll, pitch, yaw [rad] (or `quaternion`).
    #[serde(default)]
    pub rpy: Option<[f64; 3]>,
    /// Orientation as a unit quaternion (w, x, y, z) (or `rpy`).
    #[serde(default)]
    pub quaternion: Option<[f64; 4]>,
    /// How long the segment to it takes [s]; absent: as fast as `[goals.default]`'s
    /// limits allow (a timed one is planned within `[goals.max]`'s).
    #[serde(default)]
    pub duration: Option<f64>,
}

/// Most waypoints a trajectory or a goal holds (the planner's queue).
pub const MAX_WAYPOINTS: usize = 16;

/// How far from 1 a quaternion's norm may be.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// The header of a CSV file of timed poses.
pub const CSV_HEADER: [&str; 8] = ["t", "x", "y", "z", "qw", "qx", "qy", "qz"];

/// A list of poses that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {reason}")]
pub struct WaypointsError {
    /// The file.
    pub file: PathBuf,
    /// What is wrong, naming the line, row or key.
    pub reason: String,
}

/// Reads the poses of `file`: CSV of timed poses (by its `.csv` extension), else TOML
/// with `blend` (optional) and `[[waypoints]]` tables as in the scenario. Returns the
/// poses and `blend`.
///
/// # Errors
/// [`WaypointsError`] naming the file and the line or key.
pub fn read_waypoints(file: &Path) -> Result<(Vec<WaypointConfig>, bool), WaypointsError> {
    let bad = |reason: String| WaypointsError {
        file: file.to_owned(),
        reason,
    };
    let text = model::file::read_text(file).map_err(|e| bad(e.to_string()))?;
    if file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
    {
        return parse_csv(&text).map(|w| (w, false)).map_err(bad);
    }
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct List {
        #[serde(default)]
        blend: bool,
        waypoints: Vec<WaypointConfig>,
    }
    let list: List = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    Ok((list.waypoints, list.blend))
}

/// The timed poses of a CSV text: a header [`CSV_HEADER`], then rows whose times grow from
/// above 0; each row's duration is its time minus the one before (the first: its time).
fn parse_csv(text: &str) -> Result<Vec<WaypointConfig>, String> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = reader.headers().map_err(|e| format!("line 1: {e}"))?;
    if header.iter().ne(CSV_HEADER) {
        return Err(format!(
            "line 1: expected the header {}, got {}",
            CSV_HEADER.join(","),
            header.iter().collect::<Vec<_>>().join(",")
        ));
    }
    let mut out = Vec::new();
    let mut before = 0.0f64;
    for (i, record) in reader.records().enumerate() {
        let line = i + 2;
        let record = record.map_err(|e| format!("line {line}: {e}"))?;
        let mut v = [0.0f64; 8];
        for (k, (dst, field)) in v.iter_mut().zip(record.iter()).enumerate() {
            *dst = field.parse().map_err(|_| {
                format!(
                    "line {line}: {}: expected a number, got {field:?}",
                    CSV_HEADER[k]
                )
            })?;
        }
        let t = v[0];
        if !(t.is_finite() && t > before) {
            return Err(format!(
                "line {line}: t = {t} s, expected a finite time after {before} s"
            ));
        }
        out.push(WaypointConfig {
            position: [v[1], v[2], v[3]],
            rpy: None,
            quaternion: Some([v[4], v[5], v[6], v[7]]),
            duration: Some(t - before),
        });
        before = t;
    }
    Ok(out)
}

impl WaypointConfig {
    /// Checks the position, exactly one orientation (RPY in range, or a unit quaternion)
    /// and the duration of waypoint `i` (0-based) of `key`.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key and the waypoint.
    pub fn check(&self, s: &Scenario, key: &str, i: usize) -> Result<(), ConfigError> {
        let at = |what: &str| format!("{key}[{i}].{what}");
        s.each(&at("position"), &self.position, POSITION)?;
        match (&self.rpy, &self.quaternion) {
            (Some(r), None) => s.each(&at("rpy"), r, ANGLE)?,
            (None, Some(q)) => {
                s.finite(&at("quaternion"), q)?;
                let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                if (norm - 1.0).abs() > UNIT_TOLERANCE {
                    return Err(s.key(&at("quaternion")).invalid(format!(
                        "expected a unit quaternion (w, x, y, z), norm 1 within {UNIT_TOLERANCE}, got norm {norm}"
                    )))?;
                }
            }
            _ => {
                return Err(s
                    .key(&format!("{key}[{i}]"))
                    .invalid("expected exactly one of rpy and quaternion"))?;
            }
        }
        if let Some(d) = self.duration {
            s.range(&at("duration"), d, TRAJECTORY_DURATION)?;
        }
        Ok(())
    }
}

/// `trajectory.duration` [s].
pub const TRAJECTORY_DURATION: Range = Range::closed(0.1, 3600.0, "s");
/// Every coordinate of `trajectory.line_point`, `start_position`, `position` [m].
pub const POSITION: Range = Range::closed(-100.0, 100.0, "m");
/// `trajectory.theta_start`, `theta_end` [rad]: the screw's angle, which may turn many
/// times over a long motion.
pub const ANGLE: Range = Range::closed(-1000.0, 1000.0, "rad");
/// Each of `trajectory.start_rpy`, `rpy` [rad]: the angles of one orientation, as URDF
/// `<origin rpy>` (`model::urdf::bounds::ANGLE_RAD`: every rotation has angles within ±π,
/// and ten radians leaves every spelling of one within a turn).
pub const RPY: Range = Range::closed(
    -model::urdf::bounds::ANGLE_RAD,
    model::urdf::bounds::ANGLE_RAD,
    "rad",
);
/// The length `trajectory.line_direction` must have at least. It is normalised, so its
/// length does not matter, except that a vector this short is zero written with rounding
/// noise (2e-9 is a typo of 0), whose direction is the noise's; the same rule as URDF
/// `<axis>` (`model::urdf::bounds::AXIS_LENGTH`).
pub const DIRECTION_LENGTH: f64 = model::urdf::bounds::AXIS_LENGTH;
/// `trajectory.pitch` [m/rad].
pub const PITCH: Range = Range::closed(-100.0, 100.0, "m/rad");

impl TrajectoryConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first value out of range.
    pub fn check(&self, s: &Scenario) -> Result<(), ConfigError> {
        match self {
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
                s.range("trajectory.duration", *duration, TRAJECTORY_DURATION)?;
                s.range("trajectory.theta_start", *theta_start, ANGLE)?;
                s.range("trajectory.theta_end", *theta_end, ANGLE)?;
                s.each("trajectory.line_point", line_point, POSITION)?;
                s.each("trajectory.line_direction", line_direction, POSITION)?;
                let length = Vector3::from(*line_direction).norm();
                if length < DIRECTION_LENGTH {
                    return Err(s.key("trajectory.line_direction").invalid(format!(
                        "expected a direction of length ≥ {DIRECTION_LENGTH} (it is normalised; a shorter one is zero up to rounding), got length {}",
                        Number(length)
                    )))?;
                }
                s.range("trajectory.pitch", *pitch, PITCH)?;
                s.each("trajectory.start_position", start_position, POSITION)?;
                s.each("trajectory.start_rpy", start_rpy, RPY)
            }
            TrajectoryConfig::Hold { position, rpy } => {
                if let Some(p) = position {
                    s.each("trajectory.position", p, POSITION)?;
                }
                if let Some(r) = rpy {
                    s.each("trajectory.rpy", r, RPY)?;
                }
                Ok(())
            }
            TrajectoryConfig::Idle {} => Ok(()),
            TrajectoryConfig::Waypoints { waypoints, .. } => {
                if waypoints.is_empty() || waypoints.len() > MAX_WAYPOINTS {
                    return Err(s.key("trajectory.waypoints").invalid(format!(
                        "expected 1 to {MAX_WAYPOINTS} waypoints (here or in trajectory.file), got {}",
                        waypoints.len()
                    )))?;
                }
                for (i, w) in waypoints.iter().enumerate() {
                    w.check(s, "trajectory.waypoints", i)?;
                }
                Ok(())
            }
        }
    }

    /// Reads `trajectory.file` (relative to `scenario`, the scenario file) into the
    /// waypoints, which must then not be given as well.
    ///
    /// # Errors
    /// [`ConfigError::Read`] for the file, [`ConfigError::Invalid`] for both given.
    pub fn resolve(self, scenario: &Path) -> Result<Self, ConfigError> {
        let TrajectoryConfig::Waypoints {
            blend,
            file: Some(file),
            waypoints,
        } = self
        else {
            return Ok(self);
        };
        if !waypoints.is_empty() {
            return Err(
                crate::check::Origin::key(scenario, "trajectory.file").invalid(
                    "give the waypoints in the file or under trajectory.waypoints, not both",
                ),
            )?;
        }
        let path = scenario.parent().unwrap_or(Path::new(".")).join(&file);
        let (waypoints, _) = read_waypoints(&path).map_err(|e| ConfigError::Read {
            file: scenario.to_owned(),
            reason: format!("trajectory.file: {e}"),
        })?;
        Ok(TrajectoryConfig::Waypoints {
            blend,
            file: Some(path),
            waypoints,
        })
    }

    /// The motion's own duration [s] when `run.duration` gives none: the screw motion's; a
    /// hold or idle: 10 s; waypoints: their given durations plus 5 s (the planner times
    /// the others).
    #[must_use]
    pub fn duration(&self) -> f64 {
        match self {
            Self::Screw { duration, .. } => *duration,
            Self::Hold { .. } | Self::Idle {} => 10.0,
            Self::Waypoints { waypoints, .. } => {
                waypoints.iter().filter_map(|w| w.duration).sum::<f64>() + 5.0
            }
        }
    }
}
