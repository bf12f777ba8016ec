//! Checks of setting values (std): every value a process takes from a file or a flag is
//! checked against a [`Range`], and a refusal names where the value came from (a flag on
//! the command line, or a key of a file) and what was expected.
//!
//! ```
//! use scenario::check::{Origin, Range};
//! const RATE: Range = Range::above(0.0, 100_000.0, "Hz");
//! let err = Origin::flag("--sensor-rate-hz").check(-1.0, RATE).unwrap_err();
//! assert_eq!(
//!     err.to_string(),
//!     "command line: --sensor-rate-hz: expected a finite number > 0 and ≤ 100000 Hz, got -1"
//! );
//! ```

use core::fmt;
use model::number::Number;
use std::path::PathBuf;

/// Where a value was given.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// A flag on the command line, e.g. `--duration`.
    Flag(String),
    /// A key of a file, dotted for nested tables, e.g. `control.kp`.
    Key {
        /// The file.
        file: PathBuf,
        /// The key.
        key: String,
    },
}

impl Origin {
    /// A command-line flag (`--name`).
    #[must_use]
    pub fn flag(flag: &str) -> Self {
        Self::Flag(flag.to_owned())
    }

    /// A key of `file`.
    #[must_use]
    pub fn key(file: impl Into<PathBuf>, key: &str) -> Self {
        Self::Key {
            file: file.into(),
            key: key.to_owned(),
        }
    }

    /// A refusal of the value given here.
    #[must_use]
    pub fn invalid(&self, reason: impl Into<String>) -> Invalid {
        Invalid {
            origin: self.clone(),
            reason: reason.into(),
        }
    }

    /// `v` if it is inside `range`.
    ///
    /// # Errors
    /// [`Invalid`] naming this origin, the range and the value.
    pub fn check(&self, v: f64, range: Range) -> Result<f64, Invalid> {
        if range.contains(v) {
            Ok(v)
        } else {
            Err(self.invalid(range.refusal(v)))
        }
    }
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Flag(flag) => write!(f, "command line: {flag}"),
            Self::Key { file, key } => write!(f, "{}: {key}", file.display()),
        }
    }
}

/// A value refused, with where it was given and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{origin}: {reason}")]
pub struct Invalid {
    /// Where the value was given.
    pub origin: Origin,
    /// What was expected and what was found.
    pub reason: String,
}

/// An interval of accepted finite values, with its unit for messages and, where the range
/// is not obvious, why (the refusal says it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lowest value.
    pub min: f64,
    /// Whether `min` itself is refused.
    pub min_exclusive: bool,
    /// Highest value (accepted).
    pub max: f64,
    /// Unit, e.g. `"Hz"`; empty for plain numbers.
    pub unit: &'static str,
    /// Why the range is what it is, for the refusal; empty when plain.
    pub why: &'static str,
}

impl Range {
    /// `min ≤ v ≤ max`.
    #[must_use]
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            min_exclusive: false,
            max,
            unit,
            why: "",
        }
    }

    /// `min < v ≤ max`.
    #[must_use]
    pub const fn above(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            min_exclusive: true,
            max,
            unit,
            why: "",
        }
    }

    /// The same range, its refusal saying `why`.
    #[must_use]
    pub const fn because(self, why: &'static str) -> Self {
        Self { why, ..self }
    }

    /// True if `v` is finite and inside.
    #[must_use]
    pub fn contains(&self, v: f64) -> bool {
        let above_min = if self.min_exclusive {
            v > self.min
        } else {
            v >= self.min
        };
        v.is_finite() && above_min && v <= self.max
    }

    /// What a refusal of `v` says.
    #[must_use]
    pub fn refusal(&self, v: f64) -> String {
        let op = if self.min_exclusive { ">" } else { "≥" };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let why = if self.why.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.why)
        };
        format!(
            "expected a finite number {op} {} and ≤ {}{unit}, got {}{why}",
            Number(self.min),
            Number(self.max),
            Number(v)
        )
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_exclusive { '(' } else { '[' };
        write!(f, "{open}{}, {}]", Number(self.min), Number(self.max))?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_nan_and_infinity_are_judged_as_documented() {
        let r = Range::above(0.0, 10.0, "s");
        assert!(!r.contains(0.0) && r.contains(1e-300) && r.contains(10.0));
        assert!(!r.contains(10.000001) && !r.contains(f64::NAN) && !r.contains(f64::INFINITY));
        let c = Range::closed(0.0, 10.0, "");
        assert!(c.contains(0.0) && !c.contains(-1e-300));
        assert_eq!(r.to_string(), "(0, 10] s");
        assert_eq!(c.to_string(), "[0, 10]");
    }

    #[test]
    fn a_refusal_names_the_file_and_key_or_the_flag() {
        let key = Origin::key("a/b.toml", "control.rate_hz");
        assert_eq!(
            key.check(0.0, Range::above(0.0, 1e5, "Hz"))
                .unwrap_err()
                .to_string(),
            "a/b.toml: control.rate_hz: expected a finite number > 0 and ≤ 100000 Hz, got 0"
        );
        assert_eq!(
            Origin::flag("--core").invalid("no").to_string(),
            "command line: --core: no"
        );
        let why = Range::above(0.0, 1e5, "").because("no feedback at 0");
        assert_eq!(
            key.check(1e-300, Range::closed(0.1, 10.0, ""))
                .unwrap_err()
                .reason,
            "expected a finite number ≥ 0.1 and ≤ 10, got 1e-300"
        );
        assert_eq!(
            key.check(0.0, why).unwrap_err().reason,
            "expected a finite number > 0 and ≤ 100000, got 0 (no feedback at 0)"
        );
    }
}
