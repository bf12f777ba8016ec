//! Limits of a planned motion, in the tip frame, and what they become on a path parameter.
//!
//! A [`MotionLimits`] bounds, for the motion of the tip alone along one screw path
//! x(s) = x₀ ⊗ exp(s·ξ/2) (ξ the body screw, [`super::ScrewPath`]):
//! - velocity: the tip twist in the tip frame, V = ṡ·ξ: its translational magnitude
//!   |ṡ·ξ_lin| [m/s] (the speed of the tip point) and its rotational magnitude |ṡ·ξ_ang|
//!   [rad/s];
//! - acceleration: the time derivative of that twist in the tip frame, V̇ = s̈·ξ:
//!   |s̈·ξ_lin| [m/s²] and |s̈·ξ_ang| [rad/s²];
//! - jerk: its second time derivative in the tip frame, V̈ = s⃛·ξ: |s⃛·ξ_lin| [m/s³] and
//!   |s⃛·ξ_ang| [rad/s³].
//!
//! For a pure translation V̇ and V̈ are the tip point's acceleration and jerk. Along a
//! screw that also turns, the tip point's acceleration in B has in addition the
//! centripetal part ṡ²·(ξ_ang × ξ_lin) seen in the tip frame, which these limits do not
//! bound (it is zero when the tip lies on the screw's axis or the rotation is about the
//! direction of travel); the angular acceleration and jerk are exactly V̇_ang and V̈_ang.

/// A translational [m/s^k] and a rotational [rad/s^k] bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// Bound on the translational magnitude [m/s, m/s² or m/s³].
    pub translation: f64,
    /// Bound on the rotational magnitude [rad/s, rad/s² or rad/s³].
    pub rotation: f64,
}

impl Bound {
    /// Both bounds.
    #[must_use]
    pub const fn new(translation: f64, rotation: f64) -> Self {
        Self {
            translation,
            rotation,
        }
    }

    /// True when both are finite and > 0.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        [self.translation, self.rotation]
            .iter()
            .all(|x| x.is_finite() && *x > 0.0)
    }

    /// True when neither exceeds the same part of `max`.
    #[must_use]
    pub fn within(&self, max: &Bound) -> bool {
        self.translation <= max.translation && self.rotation <= max.rotation
    }

    fn scaled(&self, k: f64) -> Self {
        Self::new(self.translation * k, self.rotation * k)
    }

    /// The largest rate of a path parameter whose screw has translational magnitude
    /// `lin` [m] and rotational magnitude `ang` [rad] per unit of it: min(b_t/lin, b_r/ang),
    /// infinite when both are zero.
    fn on_path(&self, lin: f64, ang: f64) -> f64 {
        let per = |bound: f64, size: f64| {
            if size > 0.0 {
                bound / size
            } else {
                f64::INFINITY
            }
        };
        per(self.translation, lin).min(per(self.rotation, ang))
    }
}

/// Velocity, acceleration and jerk bounds of a motion (see the module's definition).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Tip twist [m/s; rad/s].
    pub velocity: Bound,
    /// Its first time derivative in the tip frame [m/s²; rad/s²].
    pub acceleration: Bound,
    /// Its second time derivative in the tip frame [m/s³; rad/s³].
    pub jerk: Bound,
}

impl MotionLimits {
    /// The same limits times `k` (k > 0).
    #[must_use]
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            velocity: self.velocity.scaled(k),
            acceleration: self.acceleration.scaled(k),
            jerk: self.jerk.scaled(k),
        }
    }

    /// True when every bound is finite and > 0.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.velocity.is_valid() && self.acceleration.is_valid() && self.jerk.is_valid()
    }

    /// The limits on the parameter s of a screw with translational magnitude `lin` [m] and
    /// rotational magnitude `ang` [rad] per unit s; `None` when both are zero (no motion).
    #[must_use]
    pub fn on_path(&self, lin: f64, ang: f64) -> Option<PathLimits> {
        if !(lin > 0.0 || ang > 0.0) {
            return None;
        }
        Some(PathLimits {
            velocity: self.velocity.on_path(lin, ang),
            acceleration: self.acceleration.on_path(lin, ang),
            jerk: self.jerk.on_path(lin, ang),
        })
    }
}

/// Limits on a path parameter s: |ṡ| [1/s], |s̈| [1/s²], |s⃛| [1/s³].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathLimits {
    /// Largest |ṡ|.
    pub velocity: f64,
    /// Largest |s̈|.
    pub acceleration: f64,
    /// Largest |s⃛|.
    pub jerk: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> MotionLimits {
        MotionLimits {
            velocity: Bound::new(0.2, 0.5),
            acceleration: Bound::new(1.0, 2.0),
            jerk: Bound::new(10.0, 20.0),
        }
    }

    #[test]
    fn the_tighter_of_translation_and_rotation_bounds_the_parameter() {
        // 0.4 m and 0.1 rad per unit s: translation binds velocity (0.2/0.4 < 0.5/0.1).
        let p = limits().on_path(0.4, 0.1).unwrap();
        assert_eq!(p.velocity, 0.5);
        assert_eq!(p.acceleration, 2.5);
        assert_eq!(p.jerk, 25.0);
        // A pure rotation of 2 rad: only the rotational bounds count.
        let p = limits().on_path(0.0, 2.0).unwrap();
        assert_eq!((p.velocity, p.acceleration, p.jerk), (0.25, 1.0, 10.0));
        assert_eq!(limits().on_path(0.0, 0.0), None);
    }

    #[test]
    fn validity_and_comparison() {
        assert!(limits().is_valid());
        let mut bad = limits();
        bad.jerk.rotation = f64::NAN;
        assert!(!bad.is_valid());
        bad.jerk.rotation = 0.0;
        assert!(!bad.is_valid());
        assert!(limits().velocity.within(&Bound::new(0.2, 0.6)));
        assert!(!limits().velocity.within(&Bound::new(0.1, 0.6)));
        assert_eq!(limits().scaled(0.5).velocity, Bound::new(0.1, 0.25));
    }
}
