//! Where `rac teleop`'s setpoints come from: a scripted circle, or lines of standard input
//! (`x y z qw qx qy qz`, optionally followed by the twist and the acceleration, or one
//! JSON object a line).
//!
//! Frames and units: positions [m], unit quaternions (w, x, y, z), twists as ω [rad/s]
//! then the tip point's ṗ [m/s], accelerations as ω̇ [rad/s²] then p̈ [m/s²], in the axes
//! of the stream's [`Frame`](protocol::client_to_controller::Frame) (see
//! `protocol/RUNTIME.md`, "Goals").

use core::f64::consts::TAU;
use protocol::client_to_controller::GoalPose;

/// One setpoint as a source gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// The pose.
    pub pose: GoalPose,
    /// Its twist, if the source knows it.
    pub twist: Option<[f64; 6]>,
    /// Its acceleration, if the source knows it.
    pub accel: Option<[f64; 6]>,
}

/// The plane a circle lies in: its first and second axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Plane {
    /// x then y.
    Xy,
    /// y then z.
    Yz,
    /// z then x.
    Zx,
}

impl Plane {
    const fn axes(self) -> (usize, usize) {
        match self {
            Self::Xy => (0, 1),
            Self::Yz => (1, 2),
            Self::Zx => (2, 0),
        }
    }
}

/// A circle of `radius` [m] run once every `period` [s] in `plane`, starting at the
/// stream's anchor (offset 0 at t = 0: the centre is `radius` along the plane's first
/// axis' negative direction), orientation kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Radius [m].
    pub radius: f64,
    /// Time of one turn [s].
    pub period: f64,
    /// The plane.
    pub plane: Plane,
}

impl Circle {
    /// The offset from the anchor at time `t` [s] after the stream's start, with the
    /// circle's exact twist and acceleration (ω = 0, the orientation is kept).
    #[must_use]
    pub fn at(&self, t: f64) -> Setpoint {
        let w = TAU / self.period;
        let (s, c) = (w * t).sin_cos();
        let (a, b) = self.plane.axes();
        let r = self.radius;
        let mut position = [0.0; 3];
        position[a] = r * (c - 1.0);
        position[b] = r * s;
        let mut twist = [0.0; 6];
        twist[3 + a] = -r * w * s;
        twist[3 + b] = r * w * c;
        let mut accel = [0.0; 6];
        accel[3 + a] = -r * w * w * c;
        accel[3 + b] = -r * w * w * s;
        Setpoint {
            pose: GoalPose {
                position,
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            twist: Some(twist),
            accel: Some(accel),
        }
    }
}

/// A setpoint as one JSON object (unknown keys refused).
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonSetpoint {
    position: [f64; 3],
    orientation: [f64; 4],
    twist: Option<[f64; 6]>,
    accel: Option<[f64; 6]>,
}

/// What a line of standard input must be, for messages.
pub const LINE_FORMAT: &str = "7 numbers `x y z qw qx qy qz` (13 with the twist `wx wy wz \
vx vy vz`, 19 with the acceleration too) or a JSON object {\"position\":[x,y,z],\
\"orientation\":[w,x,y,z],\"twist\":[6 numbers]?,\"accel\":[6 numbers]?}";

/// Parses one line of standard input: `Ok(None)` for a blank line or a `#` comment.
///
/// # Errors
/// A message saying what the line holds and what was expected (the caller names the line).
pub fn parse_line(line: &str) -> Result<Option<Setpoint>, String> {
    let line = line.trim();
    if line.is_empty() || line.starts_with('#') {
        return Ok(None);
    }
    if line.starts_with('{') {
        let j: JsonSetpoint =
            serde_json::from_str(line).map_err(|e| format!("{e}; expected {LINE_FORMAT}"))?;
        return Ok(Some(Setpoint {
            pose: GoalPose {
                position: j.position,
                orientation: j.orientation,
            },
            twist: j.twist,
            accel: j.accel,
        }));
    }
    let mut v = Vec::with_capacity(19);
    for (i, word) in line.split_whitespace().enumerate() {
        v.push(word.parse::<f64>().map_err(|_| {
            format!(
                "field {} is '{word}', not a number; expected {LINE_FORMAT}",
                i + 1
            )
        })?);
    }
    let six = |at: usize| {
        let mut m = [0.0; 6];
        m.copy_from_slice(&v[at..at + 6]);
        m
    };
    let (twist, accel) = match v.len() {
        7 => (None, None),
        13 => (Some(six(7)), None),
        19 => (Some(six(7)), Some(six(13))),
        n => return Err(format!("{n} numbers; expected {LINE_FORMAT}")),
    };
    Ok(Some(Setpoint {
        pose: GoalPose {
            position: [v[0], v[1], v[2]],
            orientation: [v[3], v[4], v[5], v[6]],
        },
        twist,
        accel,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_circle_starts_at_the_anchor_and_its_twist_is_its_derivative() {
        let c = Circle {
            radius: 0.05,
            period: 2.0,
            plane: Plane::Yz,
        };
        assert_eq!(c.at(0.0).pose.position, [0.0; 3]);
        // A quarter turn: a radius along the second axis, one back along the first.
        let q = c.at(0.5).pose.position;
        assert!((q[1] + 0.05).abs() < 1e-12 && (q[2] - 0.05).abs() < 1e-12 && q[0] == 0.0);
        // Central differences of the position and the twist (step 1e-6 s).
        let h = 1e-6;
        for t in [0.0, 0.3, 1.7] {
            let (a, b, m) = (c.at(t - h), c.at(t + h), c.at(t));
            for i in 0..3 {
                let v = (b.pose.position[i] - a.pose.position[i]) / (2.0 * h);
                let acc = (b.twist.unwrap()[3 + i] - a.twist.unwrap()[3 + i]) / (2.0 * h);
                assert!((v - m.twist.unwrap()[3 + i]).abs() < 1e-7, "{t} {i}");
                assert!((acc - m.accel.unwrap()[3 + i]).abs() < 1e-6, "{t} {i}");
            }
        }
    }

    #[test]
    fn lines_and_json_parse_and_bad_lines_say_what_was_expected() {
        let s = parse_line("0.1 0.2 0.3 1 0 0 0").unwrap().unwrap();
        assert_eq!(s.pose.position, [0.1, 0.2, 0.3]);
        assert_eq!((s.twist, s.accel), (None, None));
        let s = parse_line("0 0 0 1 0 0 0  0 0 0 0.1 0 0").unwrap().unwrap();
        assert_eq!(s.twist, Some([0.0, 0.0, 0.0, 0.1, 0.0, 0.0]));
        let s = parse_line(r#"{"position":[1,2,3],"orientation":[0,1,0,0],"accel":[0,0,0,0,0,1]}"#)
            .unwrap()
            .unwrap();
        assert_eq!(s.pose.orientation, [0.0, 1.0, 0.0, 0.0]);
        assert_eq!(s.accel, Some([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]));
        assert_eq!(parse_line("  # a comment").unwrap(), None);
        assert_eq!(parse_line("").unwrap(), None);
        let e = parse_line("0 0 0 1 0 0").unwrap_err();
        assert!(e.starts_with("6 numbers; expected 7 numbers"), "{e}");
        let e = parse_line("0 0 zero 1 0 0 0").unwrap_err();
        assert!(e.starts_with("field 3 is 'zero', not a number"), "{e}");
        let e =
            parse_line(r#"{"position":[1,2,3],"orientation":[1,0,0,0],"speed":1}"#).unwrap_err();
        assert!(e.contains("unknown field `speed`"), "{e}");
    }
}
