//! What a sweep gives: each gain point's figures over the draws, each law's best gains
//! under the criterion (flagged when on the grid's edge), Table 1 there with its spread,
//! the CSV of every run and the JSON for scripts.

use crate::sweep::config::{Criterion, Figure};
use crate::sweep::runner::{Point, RunRecord, Sweep};
use crate::table1::law_name;
use serde::Serialize;
use std::fmt::Write as _;

/// Mean, standard deviation, least and largest of one figure over the draws.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std: f64,
    /// Least.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl Spread {
    fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Self {
            mean,
            std: var.sqrt(),
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// One gain point over its draws (the figures of the runs that finished).
#[derive(Clone, Debug, Serialize)]
pub struct PointSummary {
    /// `coupled` or `decoupled`.
    pub law: &'static str,
    /// K_p [1/s²].
    pub kp: f64,
    /// K_v [1/s].
    pub kv: f64,
    /// Index of K_p on its axis.
    pub kp_index: usize,
    /// Index of K_v on its axis.
    pub kv_index: usize,
    /// RMSE of the orientation error [rad].
    pub rmse_orient_rad: Spread,
    /// StD of the orientation error [rad].
    pub std_orient_rad: Spread,
    /// RMSE of the position error [m].
    pub rmse_pos_m: Spread,
    /// StD of the position error [m].
    pub std_pos_m: Spread,
    /// Largest |τᵢ| inside the window [N·m or N].
    pub window_max_torque_nm: Spread,
    /// Largest |τᵢ| over the whole run [N·m or N].
    pub max_torque_nm: Spread,
    /// Fraction of ticks with some torque saturated.
    pub saturated_fraction: Spread,
    /// Runs ended by a fault or a failed simulation.
    pub failed_runs: usize,
    /// Whether every draw ran without fault and within the criterion's limits.
    pub feasible: bool,
}

/// A law's best gain point.
#[derive(Clone, Debug, Serialize)]
pub struct Best {
    /// `coupled` or `decoupled`.
    pub law: &'static str,
    /// Index of the point in [`SweepReport::points`], if any point is feasible.
    pub point: Option<usize>,
    /// Whether K_p or K_v is the first or last of its axis (the optimum may lie beyond).
    pub on_edge: bool,
    /// Feasible points of this law.
    pub feasible_points: usize,
}

/// The sweep's results.
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    /// Every gain point.
    pub points: Vec<PointSummary>,
    /// Each law's best.
    pub best: Vec<Best>,
}

fn summarize(sweep: &Sweep, index: usize, p: &Point, runs: &[RunRecord]) -> PointSummary {
    let c = &sweep.config.criterion;
    let ok: Vec<_> = runs
        .iter()
        .filter_map(|r| r.outcome.as_ref().ok().filter(|f| f.fault.is_none()))
        .collect();
    let of = |f: &dyn Fn(&crate::closed_loop::RunFigures) -> f64| {
        Spread::of(&ok.iter().map(|r| f(r)).collect::<Vec<_>>())
    };
    let saturated_fraction =
        of(&|r| r.summary.saturated_ticks as f64 / r.summary.ticks.max(1) as f64);
    let window_max_torque_nm = of(&|r| r.window_max_torque_nm);
    let failed_runs = runs.len() - ok.len();
    debug_assert!(runs.iter().all(|r| r.point == index));
    PointSummary {
        law: law_name(p.law),
        kp: p.kp,
        kv: p.kv,
        kp_index: p.kp_index,
        kv_index: p.kv_index,
        rmse_orient_rad: of(&|r| r.summary.rmse_orient_rad),
        std_orient_rad: of(&|r| r.summary.std_orient_rad),
        rmse_pos_m: of(&|r| r.summary.rmse_pos_m),
        std_pos_m: of(&|r| r.summary.std_pos_m),
        max_torque_nm: of(&|r| r.summary.max_torque_nm),
        feasible: failed_runs == 0
            && saturated_fraction.max <= c.max_saturated_fraction
            && window_max_torque_nm.max <= c.max_window_torque_nm
            && ok
                .iter()
                .all(|r| r.summary.rmse_orient_rad.is_finite() && r.summary.rmse_pos_m.is_finite()),
        window_max_torque_nm,
        saturated_fraction,
        failed_runs,
    }
}

fn criterion_value(p: &PointSummary, c: &Criterion) -> f64 {
    match c.minimise {
        Figure::RmseOrient => p.rmse_orient_rad.mean,
        Figure::RmsePos => p.rmse_pos_m.mean,
    }
}

/// Summarises the runs (in index order, as [`Sweep::run_all`] gives them).
#[must_use]
pub fn report(sweep: &Sweep, runs: &[RunRecord]) -> SweepReport {
    let draws = sweep.draws.len();
    let points: Vec<PointSummary> = sweep
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| summarize(sweep, i, p, &runs[i * draws..(i + 1) * draws]))
        .collect();
    let (nkp, nkv) = (sweep.config.grid.kp.points, sweep.config.grid.kv.points);
    let best = sweep
        .config
        .laws
        .iter()
        .map(|&law| {
            let name = law_name(law);
            let mine = || {
                points
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| p.law == name && p.feasible)
            };
            let point = mine()
                .min_by(|(_, a), (_, b)| {
                    criterion_value(a, &sweep.config.criterion)
                        .total_cmp(&criterion_value(b, &sweep.config.criterion))
                })
                .map(|(i, _)| i);
            let on_edge = point.is_some_and(|i| {
                let p = &points[i];
                (nkp > 1 && (p.kp_index == 0 || p.kp_index == nkp - 1))
                    || (nkv > 1 && (p.kv_index == 0 || p.kv_index == nkv - 1))
            });
            Best {
                law: name,
                point,
                on_edge,
                feasible_points: mine().count(),
            }
        })
        .collect();
    SweepReport { points, best }
}

/// One row of `runs.csv`.
#[derive(Serialize)]
struct CsvRow<'a> {
    law: &'static str,
    kp: f64,
    kv: f64,
    draw: usize,
    joint_losses: bool,
    mass_scale: f64,
    inertia_scale: f64,
    payload_mass: f64,
    noise_q_std: f64,
    noise_qd_std: f64,
    delay_ticks: usize,
    rmse_pos_m: f64,
    std_pos_m: f64,
    rmse_orient_rad: f64,
    std_orient_rad: f64,
    final_pos_err_m: f64,
    final_orient_err_rad: f64,
    max_torque_nm: f64,
    window_max_torque_nm: f64,
    ticks: u64,
    saturated_ticks: u64,
    position_limit_ticks: u64,
    velocity_limit_ticks: u64,
    status: &'static str,
    fault: &'a str,
}

/// `runs.csv`: one row per run.
///
/// # Errors
/// The CSV writer's message.
pub fn to_csv(sweep: &Sweep, runs: &[RunRecord]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in runs {
        let p = &sweep.points[r.point];
        let m = &sweep.draws[r.draw];
        let (figures, status, fault) = match &r.outcome {
            Ok(f) => match f.fault {
                None => (Some(f), "ok", String::new()),
                Some((t, fault)) => (Some(f), "fault", format!("t = {t:.3} s: {fault}")),
            },
            Err(e) => (None, "failed", e.clone()),
        };
        let s = figures.map(|f| f.summary).unwrap_or_default();
        w.serialize(CsvRow {
            law: law_name(p.law),
            kp: p.kp,
            kv: p.kv,
            draw: r.draw,
            joint_losses: m.joint_losses,
            mass_scale: m.mass_scale,
            inertia_scale: m.inertia_scale,
            payload_mass: m.payload_mass,
            noise_q_std: m.noise_q_std,
            noise_qd_std: m.noise_qd_std,
            delay_ticks: m.delay_ticks,
            rmse_pos_m: s.rmse_pos_m,
            std_pos_m: s.std_pos_m,
            rmse_orient_rad: s.rmse_orient_rad,
            std_orient_rad: s.std_orient_rad,
            final_pos_err_m: s.final_pos_err_m,
            final_orient_err_rad: s.final_orient_err_rad,
            max_torque_nm: s.max_torque_nm,
            window_max_torque_nm: figures.map_or(0.0, |f| f.window_max_torque_nm),
            ticks: s.ticks,
            saturated_ticks: s.saturated_ticks,
            position_limit_ticks: s.position_limit_ticks,
            velocity_limit_ticks: s.velocity_limit_ticks,
            status,
            fault: &fault,
        })
        .map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// `summary.json`: the settings, every point and each law's best (nothing that depends on
/// the machine or the thread count).
#[must_use]
pub fn to_json(sweep: &Sweep, report: &SweepReport) -> String {
    let c = &sweep.config;
    serde_json::json!({
        "settings": {
            "scenario": c.scenario,
            "seed": c.seed,
            "draws": c.draws,
            "duration_s": c.duration,
            "window_s": [c.window_from, c.duration],
            "integrator": crate::accuracy::integrator_name(c.plant.integrator),
            "physics_rate_hz": c.plant.physics_rate_hz,
            "kp": c.grid.kp.values(),
            "kv": c.grid.kv.values(),
            "criterion": {
                "minimise": c.criterion.minimise,
                "max_saturated_fraction": c.criterion.max_saturated_fraction,
                "max_window_torque_nm": c.criterion.max_window_torque_nm,
            },
        },
        "draws": sweep.draws.iter().map(|m| serde_json::json!({
            "joint_losses": m.joint_losses,
            "mass_scale": m.mass_scale,
            "inertia_scale": m.inertia_scale,
            "payload_mass": m.payload_mass,
            "payload_com": m.payload_com,
            "noise_q_std": m.noise_q_std,
            "noise_qd_std": m.noise_qd_std,
            "noise_seed": m.noise_seed,
            "delay_ticks": m.delay_ticks,
        })).collect::<Vec<_>>(),
        "best": report.best.iter().map(|b| serde_json::json!({
            "law": b.law,
            "on_edge": b.on_edge,
            "feasible_points": b.feasible_points,
            "point": b.point.map(|i| &report.points[i]),
        })).collect::<Vec<_>>(),
        "points": report.points,
    })
    .to_string()
}

fn spread(s: &Spread) -> String {
    format!(
        "{:.3e} ± {:.1e} [{:.2e}, {:.2e}]",
        s.mean, s.std, s.min, s.max
    )
}

/// The human report: each law's best gains, Table 1 there over the draws, and how the
/// laws compare.
#[must_use]
pub fn to_text(sweep: &Sweep, report: &SweepReport) -> String {
    let c = &sweep.config;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "best gains: least mean {} over {} draws, among points with no fault, saturated fraction ≤ {}, window |τ| ≤ {} N·m",
        match c.criterion.minimise {
            Figure::RmseOrient => "orientation RMSE",
            Figure::RmsePos => "position RMSE",
        },
        c.draws,
        c.criterion.max_saturated_fraction,
        c.criterion.max_window_torque_nm
    );
    for b in &report.best {
        let Some(i) = b.point else {
            let _ = writeln!(out, "\n{}: no feasible gain point in the grid", b.law);
            continue;
        };
        let p = &report.points[i];
        let _ = writeln!(
            out,
            "\n{}: K_p = {:.4}, K_v = {:.4}{}  ({} of {} points feasible)",
            b.law,
            p.kp,
            p.kv,
            if b.on_edge {
                "  ON THE GRID'S EDGE"
            } else {
                ""
            },
            b.feasible_points,
            c.grid.kp.points * c.grid.kv.points
        );
        let _ = writeln!(out, "  Table 1 over the draws: mean ± std [min, max]");
        let _ = writeln!(out, "  RMSE orient (rad)   {}", spread(&p.rmse_orient_rad));
        let _ = writeln!(out, "  StD orient (rad)    {}", spread(&p.std_orient_rad));
        let _ = writeln!(out, "  RMSE pos (m)        {}", spread(&p.rmse_pos_m));
        let _ = writeln!(out, "  StD pos (m)         {}", spread(&p.std_pos_m));
        let _ = writeln!(
            out,
            "  window max |τ| (N·m) {}",
            spread(&p.window_max_torque_nm)
        );
        let _ = writeln!(
            out,
            "  saturated fraction  {}",
            spread(&p.saturated_fraction)
        );
    }
    let best: Vec<_> = report
        .best
        .iter()
        .filter_map(|b| b.point.map(|i| (b.law, &report.points[i])))
        .collect();
    if let [(a, pa), (b, pb)] = best[..] {
        let ratio = |x: f64, y: f64| if x <= y { (a, y / x) } else { (b, x / y) };
        let (o, or) = ratio(pa.rmse_orient_rad.mean, pb.rmse_orient_rad.mean);
        let (q, pr) = ratio(pa.rmse_pos_m.mean, pb.rmse_pos_m.mean);
        let _ = writeln!(
            out,
            "\nat each law's best gains, under the same draws: {o} tracks orientation {or:.2}× better (mean RMSE), {q} position {pr:.2}× better"
        );
    }
    out
}
