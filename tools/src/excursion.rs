//! Where a run's joints left their URDF limits, joint by joint: how many ticks, when, how
//! far, against which range, and why that happens on the paper's scenario. Table 1's
//! limit counts ("ticks beyond q limits") are whole-run counts of ticks with any joint
//! beyond; these say which joints, so that a reader is not left with "3421 of 4001".

use model::{Joint, JointKind};
use record::Row;

/// One joint's ticks beyond its position or velocity limit (the spans and `farthest` are
/// NaN, `null` in JSON, where there are no such ticks).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Excursion {
    /// The joint's name.
    pub joint: String,
    /// Its unit: `rad` (revolute) or `m` (prismatic).
    pub unit: &'static str,
    /// Its position range [lower, upper] (rad or m).
    pub range: (f64, f64),
    /// Its velocity limit (rad/s or m/s; 0: none).
    pub velocity_limit: f64,
    /// Ticks with q outside the range.
    pub position_ticks: u64,
    /// The first and last time [s] of those.
    pub position_span: (f64, f64),
    /// The q farthest outside the range (rad or m).
    pub farthest: f64,
    /// Ticks with |q̇| above the velocity limit.
    pub velocity_ticks: u64,
    /// The first and last time [s] of those.
    pub velocity_span: (f64, f64),
    /// The largest |q̇| (rad/s or m/s).
    pub fastest: f64,
}

/// The joints of `joints` (names beside them) that left a limit in `rows`, base → tip.
#[must_use]
pub fn excursions(rows: &[Row], names: &[String], joints: &[Joint]) -> Vec<Excursion> {
    names
        .iter()
        .zip(joints)
        .enumerate()
        .filter_map(|(j, (name, joint))| {
            let l = joint.limits;
            let mut e = Excursion {
                joint: name.clone(),
                unit: match joint.kind {
                    JointKind::Revolute => "rad",
                    JointKind::Prismatic => "m",
                },
                range: (l.lower, l.upper),
                velocity_limit: l.velocity,
                position_ticks: 0,
                position_span: (f64::NAN, f64::NAN),
                farthest: f64::NAN,
                velocity_ticks: 0,
                velocity_span: (f64::NAN, f64::NAN),
                fastest: 0.0,
            };
            let mut worst = 0.0;
            for r in rows {
                let (q, qd) = (r.q[j], r.qd[j]);
                let outside = (l.lower - q).max(q - l.upper);
                if outside > 0.0 {
                    e.position_ticks += 1;
                    e.position_span = span(e.position_span, r.t);
                    if outside > worst {
                        (worst, e.farthest) = (outside, q);
                    }
                }
                if l.velocity > 0.0 && qd.abs() > l.velocity {
                    e.velocity_ticks += 1;
                    e.velocity_span = span(e.velocity_span, r.t);
                    e.fastest = e.fastest.max(qd.abs());
                }
            }
            (e.position_ticks + e.velocity_ticks > 0).then_some(e)
        })
        .collect()
}

fn span((first, last): (f64, f64), t: f64) -> (f64, f64) {
    (
        if first.is_nan() { t } else { first },
        if last.is_nan() { t } else { last.max(t) },
    )
}

/// "±3.054" for a symmetric range, else "−1.571…2.094".
fn range_text((lo, hi): (f64, f64)) -> String {
    if (lo + hi).abs() < 1e-9 * hi.abs().max(1.0) {
        format!("±{}", num(hi))
    } else {
        format!("{}…{}", num(lo), num(hi))
    }
}

/// Four significant digits, a true minus sign.
fn num(v: f64) -> String {
    let s = crate::table1::number(v);
    match s.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

/// The name of a joint's row in a table: `right_e0 (±3.054)` (q) or
/// `right_e1 (1.5 rad/s)` (q̇).
#[must_use]
pub fn row_label(e: &Excursion, velocity: bool) -> String {
    match velocity {
        false => format!("{} ({})", e.joint, range_text(e.range)),
        true => format!("{} ({} {}/s)", e.joint, num(e.velocity_limit), e.unit),
    }
}

/// A table cell: the ticks beyond the limit and the farthest value, `3283 to 10.65`, or
/// `—` for none.
#[must_use]
pub fn cell(e: Option<&Excursion>, velocity: bool) -> String {
    match e {
        Some(e) if !velocity && e.position_ticks > 0 => {
            format!("{} to {}", e.position_ticks, num(e.farthest))
        }
        Some(e) if velocity && e.velocity_ticks > 0 => {
            format!("{} to {}", e.velocity_ticks, num(e.fastest))
        }
        _ => "—".into(),
    }
}

/// One run's excursions, a line each: which joint, which limit, how many ticks, when and
/// how far.
#[must_use]
pub fn lines(excursions: &[Excursion]) -> Vec<String> {
    let mut out = Vec::new();
    for e in excursions.iter().filter(|e| e.position_ticks > 0) {
        out.push(format!(
            "{}: q outside {} {} on {} ticks in {}…{} s, reaching {} {}",
            e.joint,
            range_text(e.range),
            e.unit,
            e.position_ticks,
            num(e.position_span.0),
            num(e.position_span.1),
            num(e.farthest),
            e.unit
        ));
    }
    for e in excursions.iter().filter(|e| e.velocity_ticks > 0) {
        out.push(format!(
            "{}: |q̇| above {} {}/s on {} ticks in {}…{} s, reaching {} {}/s",
            e.joint,
            num(e.velocity_limit),
            e.unit,
            e.velocity_ticks,
            num(e.velocity_span.0),
            num(e.velocity_span.1),
            num(e.fastest),
            e.unit
        ));
    }
    out
}

/// Why joints leave their limits, a few short lines: the counts are the URDF's limits
/// against the measured q and q̇, which the controller does not enforce (nor the project's
/// simulator, if `simulated`); without a null-space task (`null_space` false), as in the
/// paper, a redundant arm's self-motion is undamped (`docs/results.md`, "Redundancy"),
/// which is how the paper's scenario (`paper`) leaves Baxter's ranges.
#[must_use]
pub fn why(null_space: bool, simulated: bool, paper: bool) -> String {
    let mut out = String::from(if simulated {
        "Beyond limits: the measured q and q̇ against the URDF's limits, counted, not enforced\n(the project's simulator has no joint stops; `[mujoco]` stops and a real arm's do)."
    } else {
        "Beyond limits: the measured q and q̇ against the URDF's limits, counted, not enforced\nby the controller."
    });
    if !null_space {
        out.push_str(
            "\nWithout a null-space task (as in the paper; `[control.null_space]` adds one) the arm's\nself-motion is undamped and drifts joints out of range while the tip tracks",
        );
        out.push_str(if paper {
            ": the paper's\ntrajectory leaves Baxter's ranges this way."
        } else {
            "."
        });
        out.push_str(" See docs/results.md, \"Redundancy\".");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::run;
    use scenario::Scenario;

    /// The paper's run: the counts add up to Table 1's, and the joints named are the ones
    /// whose recorded q is outside the URDF's range.
    #[test]
    fn the_papers_run_leaves_the_ranges_of_the_joints_named() {
        let s = Scenario::load("../configs/scenarios/paper.toml".as_ref()).unwrap();
        let log = run(&s).unwrap();
        let summary = log.summary((0.0, 20.0));
        let joints = &s.chain.joints;
        let ex = excursions(&log.rows, &log.joints, joints);
        let names: Vec<&str> = ex
            .iter()
            .filter(|e| e.position_ticks > 0)
            .map(|e| e.joint.as_str())
            .collect();
        assert!(
            names.contains(&"right_e0") && names.contains(&"right_w0"),
            "{names:?}"
        );
        let most = ex.iter().map(|e| e.position_ticks).max().unwrap();
        assert!(most <= summary.position_limit_ticks);
        let total: u64 = ex.iter().map(|e| e.position_ticks).sum();
        assert!(total >= summary.position_limit_ticks);
        for e in &ex {
            let j = log.joints.iter().position(|n| *n == e.joint).unwrap();
            let outside = log
                .rows
                .iter()
                .filter(|r| r.q[j] < e.range.0 || r.q[j] > e.range.1)
                .count() as u64;
            assert_eq!(outside, e.position_ticks, "{}", e.joint);
            assert!(e.farthest < e.range.0 || e.farthest > e.range.1 || e.position_ticks == 0);
        }
        let e0 = ex.iter().find(|e| e.joint == "right_e0").unwrap();
        assert_eq!(row_label(e0, false), "right_e0 (±3.054)");
        assert_eq!(row_label(e0, true), "right_e0 (1.5 rad/s)");
        assert!(cell(Some(e0), false).starts_with(&format!("{} to ", e0.position_ticks)));
        assert_eq!(cell(None, false), "—");
        let text = lines(&ex).join("\n");
        assert!(text.contains("right_e0: q outside ±3.054 rad on"), "{text}");
        assert!(why(false, true, true).contains("docs/results.md"));
        assert!(why(false, true, true).contains("the paper's\ntrajectory leaves"));
        assert!(!why(false, true, false).contains("paper's\ntrajectory"));
        assert!(!why(true, false, false).contains("null-space"));
    }

    #[test]
    fn ranges_read_as_ranges() {
        assert_eq!(range_text((-3.05417993878, 3.05417993878)), "±3.054");
        assert_eq!(
            range_text((-std::f64::consts::FRAC_PI_2, 2.094)),
            "−1.571…2.094"
        );
    }
}
