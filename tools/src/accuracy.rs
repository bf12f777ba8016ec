//! The simulator's step against a reference: the same scenario in-process with each
//! integrator and physics rate, its speed (simulated s per wall s, one thread), Table 1's
//! figures and their deviation from the reference run's, and the largest distance between
//! the two runs' tips.

use crate::closed_loop::{self, RunError};
use controller::metrics::{TrackingStats, TrackingSummary};
use plant::sim::integrator::SimError;
use scenario::IntegratorKind;
use scenario::Scenario;
use serde::Serialize;
use std::fmt::Write as _;
use std::time::Instant;

/// An integrator at a physics rate, written `rk4@1000` or `euler_trapezoid@200`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// The integrator.
    pub integrator: IntegratorKind,
    /// Physics rate [Hz].
    pub physics_rate_hz: f64,
}

/// The reference: RK4 at 1 kHz, the scenarios' default.
pub const REFERENCE: Choice = Choice {
    integrator: IntegratorKind::Rk4,
    physics_rate_hz: 1000.0,
};

/// The documented fast choice for throughput runs (`docs/performance.md`, `rac sweep`):
/// one linear-acceleration step per control period (200 Hz), two ABA calls per tick
/// instead of twenty, implicit in the joint damping; Table 1 near the reference's on the
/// exact model as under the declared mismatch. The one-call Euler steps are faster but
/// first order: close enough under the mismatch, whose tracking errors are large, not on
/// the exact model, whose are 1e-4 m. Explicit 5 ms steps diverge with the URDF's damping
/// (stiff for the light wrist joints): RK4 below 500 Hz and explicit Euler at 200 Hz.
pub const FAST: Choice = Choice {
    integrator: IntegratorKind::LinearAcceleration,
    physics_rate_hz: 200.0,
};

/// The choices `rac accuracy` compares by default, the reference first.
pub const DEFAULT_CHOICES: &str = "rk4@1000,rk4@500,rk4@200,semi_implicit_euler@1000,semi_implicit_euler@200,euler_trapezoid@1000,euler_trapezoid@200,linear_acceleration@200";

/// Parses an integrator name as the scenario file writes it (`rk4`, `semi_implicit_euler`,
/// `euler_trapezoid`, `linear_acceleration`): by the file's own deserializer, so the names
/// are defined once, on [`IntegratorKind`].
///
/// # Errors
/// A message naming the accepted values.
pub fn parse_integrator(s: &str) -> Result<IntegratorKind, String> {
    use serde::Deserialize as _;
    use serde::de::IntoDeserializer as _;
    IntegratorKind::deserialize(s.into_deserializer())
        .map_err(|e: serde::de::value::Error| e.to_string())
}

/// An integrator's name as the scenario file writes it.
#[must_use]
pub fn integrator_name(i: IntegratorKind) -> &'static str {
    match i {
        IntegratorKind::Rk4 => "rk4",
        IntegratorKind::SemiImplicitEuler => "semi_implicit_euler",
        IntegratorKind::EulerTrapezoid => "euler_trapezoid",
        IntegratorKind::LinearAcceleration => "linear_acceleration",
    }
}

impl std::fmt::Display for Choice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}@{}",
            integrator_name(self.integrator),
            self.physics_rate_hz
        )
    }
}

impl std::str::FromStr for Choice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (integrator, rate) = s
            .split_once('@')
            .ok_or_else(|| format!("expected INTEGRATOR@RATE_HZ like rk4@1000, got '{s}'"))?;
        let physics_rate_hz = rate
            .parse::<f64>()
            .map_err(|_| format!("'{s}': the rate is not a number"))?;
        Ok(Self {
            integrator: parse_integrator(integrator)?,
            physics_rate_hz,
        })
    }
}

/// Parses a comma-separated list of choices.
///
/// # Errors
/// A message naming the first bad entry.
pub fn parse_choices(s: &str) -> Result<Vec<Choice>, String> {
    s.split(',').map(|c| c.trim().parse()).collect()
}

impl Choice {
    /// The scenario with this integrator and rate, checked.
    ///
    /// # Errors
    /// [`RunError::Config`] if the rate is out of range for the scenario.
    pub fn apply(&self, base: &Scenario) -> Result<Scenario, RunError> {
        let mut s = base.clone();
        s.plant.integrator = self.integrator;
        s.plant.physics_rate_hz = self.physics_rate_hz;
        s.check()?;
        Ok(s)
    }
}

/// One choice measured against the reference.
#[derive(Clone, Debug, Serialize)]
pub struct Measured {
    /// `integrator@rate`.
    pub choice: String,
    /// Speed of the in-process loop, best of the repeats [simulated s per wall s].
    pub sim_per_wall: f64,
    /// Table 1's figures.
    pub summary: TrackingSummary,
    /// Deviation from the reference's RMSE pos, StD pos, RMSE orient, StD orient [%].
    pub deviation_pct: [f64; 4],
    /// Largest ‖p − p_ref‖ of the tips over the run, tick by tick [m].
    pub max_tip_deviation_m: f64,
    /// Whether a control fault ended the run early.
    pub fault: Option<String>,
    /// When and why the simulation diverged (then every figure is NaN, `null` in JSON).
    pub diverged: Option<String>,
}

impl Measured {
    /// The largest of the four deviations [%]; infinite for a run that diverged or a
    /// deviation that is not a number (a figure of zero, say).
    #[must_use]
    pub fn worst_deviation_pct(&self) -> f64 {
        if self.diverged.is_some() || self.deviation_pct.iter().any(|d| d.is_nan()) {
            return f64::INFINITY;
        }
        self.deviation_pct.iter().fold(0.0, |m, d| d.abs().max(m))
    }

    /// A choice whose simulation failed at `t` [s].
    fn diverged(choice: &Choice, window: (f64, f64), t: f64, why: &SimError) -> Self {
        Self {
            choice: choice.to_string(),
            sim_per_wall: f64::NAN,
            summary: TrackingStats::new(window.0, window.1).summary(),
            deviation_pct: [f64::NAN; 4],
            max_tip_deviation_m: f64::NAN,
            fault: None,
            diverged: Some(format!("t = {t} s: {why}")),
        }
    }
}

/// Table 1's four figures: RMSE pos, StD pos, RMSE orient, StD orient.
fn table1(s: &TrackingSummary) -> [f64; 4] {
    [
        s.rmse_pos_m,
        s.std_pos_m,
        s.rmse_orient_rad,
        s.std_orient_rad,
    ]
}

/// Runs `base` with each choice (the first is the reference), `repeats` timed runs each,
/// Table 1 over t ∈ (from, end] [s]. A choice whose simulation diverges is measured as
/// such.
///
/// # Errors
/// [`RunError`] of the first run that cannot be made, or the reference's divergence.
pub fn measure(
    base: &Scenario,
    choices: &[Choice],
    from: f64,
    repeats: u32,
) -> Result<Vec<Measured>, RunError> {
    let mut reference: Option<(closed_loop::RunLog, [f64; 4])> = None;
    let mut out = Vec::with_capacity(choices.len());
    for c in choices {
        let s = c.apply(base)?;
        let mut best = f64::INFINITY;
        let mut log = None;
        for _ in 0..repeats.max(1) {
            let t0 = Instant::now();
            let l = match closed_loop::run(&s) {
                Err(RunError::Sim { t, source }) if reference.is_some() => {
                    out.push(Measured::diverged(c, (from, s.duration()), t, &source));
                    break;
                }
                run => run?,
            };
            best = best.min(t0.elapsed().as_secs_f64());
            log = Some(l);
        }
        let Some(log) = log else {
            continue;
        };
        let summary = log.summary((from, s.duration()));
        let figures = table1(&summary);
        let (deviation_pct, max_tip_deviation_m) = match &reference {
            None => ([0.0; 4], 0.0),
            Some((r, rf)) => (
                std::array::from_fn(|i| 100.0 * (figures[i] - rf[i]) / rf[i]),
                log.rows
                    .iter()
                    .zip(&r.rows)
                    .map(|(a, b)| {
                        let d: f64 = (0..3).map(|i| (a.actual[i] - b.actual[i]).powi(2)).sum();
                        d.sqrt()
                    })
                    .fold(0.0, f64::max),
            ),
        };
        out.push(Measured {
            choice: c.to_string(),
            sim_per_wall: log.rows.len() as f64 * log.period / best,
            summary,
            deviation_pct,
            max_tip_deviation_m,
            fault: log.fault.map(|(t, f)| format!("t = {t:.3} s: {f}")),
            diverged: None,
        });
        if reference.is_none() {
            reference = Some((log, figures));
        }
    }
    Ok(out)
}

/// The comparison as a table.
#[must_use]
pub fn to_table(m: &[Measured]) -> String {
    let mut out = format!(
        "{:<26}{:>10}{:>11}{:>11}{:>11}{:>11}{:>9}{:>9}{:>9}{:>9}{:>12}\n",
        "integrator@Hz",
        "sim-s/s",
        "RMSE pos",
        "StD pos",
        "RMSE ori",
        "StD ori",
        "Δ rp %",
        "Δ sp %",
        "Δ ro %",
        "Δ so %",
        "max Δtip m"
    );
    for r in m {
        if let Some(why) = &r.diverged {
            let _ = writeln!(out, "{:<26}diverges at {why}", r.choice);
            continue;
        }
        let f = table1(&r.summary);
        let d = r.deviation_pct;
        let _ = writeln!(
            out,
            "{:<26}{:>10.1}{:>11.3e}{:>11.3e}{:>11.3e}{:>11.3e}{:>9.2}{:>9.2}{:>9.2}{:>9.2}{:>12.2e}{}",
            r.choice,
            r.sim_per_wall,
            f[0],
            f[1],
            f[2],
            f[3],
            d[0],
            d[1],
            d[2],
            d[3],
            r.max_tip_deviation_m,
            r.fault
                .as_deref()
                .map_or(String::new(), |f| format!("  fault {f}"))
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_integrator_name_parses_back_to_its_integrator() {
        for kind in [
            IntegratorKind::Rk4,
            IntegratorKind::SemiImplicitEuler,
            IntegratorKind::EulerTrapezoid,
            IntegratorKind::LinearAcceleration,
        ] {
            assert_eq!(parse_integrator(integrator_name(kind)), Ok(kind));
        }
        let err = parse_integrator("rk5").unwrap_err();
        assert!(
            err.contains("rk5") && err.contains("linear_acceleration"),
            "{err}"
        );
    }
}
