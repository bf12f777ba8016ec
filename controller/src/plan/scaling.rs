//! A time scaling s(t): piecewise-constant jerk, as a jerk-limited profile is, evaluated
//! exactly (each phase a cubic). Plain data: `Copy`, fixed size, no allocation.

/// The state of a path parameter at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PathState {
    /// s.
    pub s: f64,
    /// ṡ [1/s].
    pub rate: f64,
    /// s̈ [1/s²].
    pub accel: f64,
    /// s⃛ [1/s³] (of the phase the instant is in).
    pub jerk: f64,
}

/// Most phases a scaling has: a two-phase brake and the seven phases of a profile.
pub const MAX_PHASES: usize = 9;

/// One constant-jerk phase: the state at its start and its length.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub(crate) struct Phase {
    pub(crate) duration: f64,
    pub(crate) start: PathState,
}

/// s(t) from a start time on: constant-jerk phases, then at rest at the last phase's end.
/// Before the start time it gives the initial state (at rest for a profile from rest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaling {
    start_time: f64,
    phases: [Phase; MAX_PHASES],
    count: usize,
    /// Start of the phase where the final deceleration begins, from `start_time` [s].
    decel: f64,
    end: f64,
    rest: f64,
}

impl Scaling {
    /// s at rest at `s` from `t0` [s] on.
    #[must_use]
    pub fn rest(t0: f64, s: f64) -> Self {
        Self {
            start_time: t0,
            phases: [Phase::default(); MAX_PHASES],
            count: 0,
            decel: 0.0,
            end: 0.0,
            rest: s,
        }
    }

    /// From phases (skipping empty ones), starting at `t0` [s] and ending at rest at
    /// `rest`. `decel` is the index of the first phase of the final deceleration.
    pub(crate) fn from_phases(
        t0: f64,
        phases: impl Iterator<Item = Phase>,
        decel: usize,
        rest: f64,
    ) -> Self {
        let mut out = Self::rest(t0, rest);
        let mut elapsed = 0.0;
        for (i, p) in phases.enumerate() {
            if i == decel {
                out.decel = elapsed;
            }
            if p.duration > 0.0 && out.count < MAX_PHASES {
                out.phases[out.count] = p;
                out.count += 1;
                elapsed += p.duration;
            }
        }
        out.end = elapsed;
        if decel >= MAX_PHASES {
            out.decel = elapsed;
        }
        out
    }

    /// When the scaling starts [s].
    #[must_use]
    pub fn start_time(&self) -> f64 {
        self.start_time
    }

    /// When it comes to rest [s].
    #[must_use]
    pub fn end_time(&self) -> f64 {
        self.start_time + self.end
    }

    /// When its final deceleration begins [s] (the end time for a scaling at rest).
    #[must_use]
    pub fn deceleration_time(&self) -> f64 {
        self.start_time + self.decel
    }

    /// s where it comes to rest.
    #[must_use]
    pub fn final_value(&self) -> f64 {
        self.rest
    }

    /// The state at time `t` [s].
    #[must_use]
    pub fn at(&self, t: f64) -> PathState {
        let mut tau = t - self.start_time;
        if self.count == 0 || tau >= self.end {
            return PathState {
                s: self.rest,
                ..PathState::default()
            };
        }
        if tau <= 0.0 {
            return PathState {
                jerk: 0.0,
                ..self.phases[0].start
            };
        }
        for p in &self.phases[..self.count] {
            if tau < p.duration {
                return integrate(&p.start, tau);
            }
            tau -= p.duration;
        }
        integrate(&self.phases[self.count - 1].start, 0.0)
    }
}

/// The state `dt` [s] into a phase of constant jerk starting at `p`.
fn integrate(p: &PathState, dt: f64) -> PathState {
    let j = p.jerk;
    PathState {
        s: p.s + dt * (p.rate + dt * (p.accel / 2.0 + dt * j / 6.0)),
        rate: p.rate + dt * (p.accel + dt * j / 2.0),
        accel: p.accel + dt * j,
        jerk: j,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phase(duration: f64, s: f64, rate: f64, accel: f64, jerk: f64) -> Phase {
        Phase {
            duration,
            start: PathState {
                s,
                rate,
                accel,
                jerk,
            },
        }
    }

    #[test]
    fn phases_are_cubics_joined_end_to_end() {
        // Jerk +1 for 1 s from rest, then −1 for 1 s: s = 1/6 then 1/6 + 1/2 + 1/2 − 1/6.
        let a = phase(1.0, 0.0, 0.0, 0.0, 1.0);
        let end = integrate(&a.start, 1.0);
        assert_eq!((end.s, end.rate, end.accel), (1.0 / 6.0, 0.5, 1.0));
        let b = phase(1.0, end.s, end.rate, end.accel, -1.0);
        let done = integrate(&b.start, 1.0);
        let sc = Scaling::from_phases(
            2.0,
            [a, phase(0.0, 9.0, 9.0, 9.0, 9.0), b].into_iter(),
            2,
            done.s,
        );
        assert_eq!(sc.end_time(), 4.0);
        assert_eq!(sc.deceleration_time(), 3.0);
        assert_eq!(sc.at(1.0), PathState::default());
        assert_eq!(sc.at(3.0).accel, 1.0);
        assert!((sc.at(3.5).s - integrate(&b.start, 0.5).s).abs() < 1e-15);
        assert_eq!(
            sc.at(9.0),
            PathState {
                s: done.s,
                ..PathState::default()
            }
        );
        assert_eq!(Scaling::rest(0.0, 0.3).at(5.0).s, 0.3);
    }
}
