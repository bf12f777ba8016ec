//! A sweep split into deterministic shards, run anywhere (other processes, other machines:
//! `rac sweep --shard K/N`, the Python package's Ray tasks) and merged back into the same
//! runs, so that `runs.csv`, `summary.json` and `pareto.png` come out byte for byte as
//! from one local run.
//!
//! Shard K of N holds the runs `K·R/N .. (K+1)·R/N` of the sweep's R runs (contiguous, in
//! index order; a run's result depends on its index alone, [`Sweep::run_one`]). Its file
//! is CSV: a first line `# rac sweep shard {…}` naming the shard and the sweep it belongs
//! to (the settings and draws of `summary.json`, the laws, the run count), then one row
//! per run with every figure a merge needs, floats as their shortest round-trip text (NaN
//! and infinities included) and the fault, if any, as JSON, so nothing is lost.

use crate::closed_loop::RunFigures;
use crate::sweep::report::{self, SweepReport};
use crate::sweep::runner::{RunRecord, Sweep};
use controller::fault::Fault;
use controller::metrics::TrackingSummary;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Shard `index` of `count` (from 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShardSpec {
    /// Which shard, `0..count`.
    pub index: usize,
    /// Shards in all, ≥ 1.
    pub count: usize,
}

impl std::str::FromStr for ShardSpec {
    type Err = String;

    /// `K/N` with 0 ≤ K < N.
    fn from_str(s: &str) -> Result<Self, String> {
        let parsed = s
            .split_once('/')
            .and_then(|(k, n)| Some((k.trim().parse().ok()?, n.trim().parse().ok()?)));
        match parsed {
            Some((index, count)) if index < count => Ok(Self { index, count }),
            _ => Err(format!(
                "expected K/N with 0 <= K < N (shard K of N, from 0), got '{s}'"
            )),
        }
    }
}

impl std::fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl ShardSpec {
    /// The run indices of this shard among `runs`.
    #[must_use]
    pub fn range(&self, runs: usize) -> Range<usize> {
        let at = |k: usize| (k as u128 * runs as u128 / self.count as u128) as usize;
        at(self.index)..at(self.index + 1)
    }

    /// The shard's file name: `shard-K-of-N.csv`.
    #[must_use]
    pub fn file_name(&self) -> String {
        format!("shard-{}-of-{}.csv", self.index, self.count)
    }
}

/// Why shards do not merge into the sweep.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    /// The first line is not a shard's.
    #[error("{file}: not a sweep shard (its first line is not '# rac sweep shard {{…}}')")]
    NotAShard {
        /// The shard's name.
        file: String,
    },
    /// The shard belongs to another sweep (other settings, draws, laws or overrides).
    #[error(
        "{file}: a shard of another sweep (settings, draws, laws or run count differ from this sweep's: same config file and overrides expected)"
    )]
    OtherSweep {
        /// The shard's name.
        file: String,
    },
    /// A row cannot be read.
    #[error("{file}: line {line}: {reason}")]
    Row {
        /// The shard's name.
        file: String,
        /// Line number, from 1.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A run appears twice.
    #[error("{file}: run {run} appears twice (in this shard or another)")]
    Duplicate {
        /// The shard's name.
        file: String,
        /// The run index.
        run: usize,
    },
    /// Runs no shard holds.
    #[error("{missing} of the sweep's {runs} runs are in no shard (the first: run {first})")]
    Missing {
        /// How many.
        missing: usize,
        /// The sweep's runs.
        runs: usize,
        /// The lowest missing index.
        first: usize,
    },
}

/// The sweep's identity in a shard's first line.
#[derive(Serialize)]
struct Identity {
    shard: String,
    runs: [usize; 2],
    total_runs: usize,
    laws: Vec<&'static str>,
    sweep: serde_json::Value,
}

const MARK: &str = "# rac sweep shard ";

fn identity(sweep: &Sweep, spec: ShardSpec) -> Identity {
    let r = spec.range(sweep.runs());
    let empty = SweepReport {
        points: Vec::new(),
        best: Vec::new(),
    };
    Identity {
        shard: spec.to_string(),
        runs: [r.start, r.end],
        total_runs: sweep.runs(),
        laws: sweep
            .config
            .laws
            .iter()
            .map(|&l| crate::table1::law_name(l))
            .collect(),
        sweep: serde_json::from_str(&report::to_json(sweep, &empty))
            .unwrap_or_else(|e| unreachable!("the sweep's JSON parses: {e}")),
    }
}

/// A fault as a shard file's JSON cell (`controller::fault::Fault`'s serde form).
#[derive(Serialize, Deserialize)]
struct FaultJson(Fault);

/// One run of a shard file.
#[derive(Serialize, Deserialize)]
struct ShardRow {
    run: usize,
    /// `ok`, `fault` (a control fault ended it early) or `failed` (no figures).
    status: String,
    fault_t: f64,
    fault: String,
    error: String,
    window_max_torque_nm: f64,
    rmse_pos_m: f64,
    std_pos_m: f64,
    rmse_orient_rad: f64,
    std_orient_rad: f64,
    final_pos_err_m: f64,
    final_orient_err_rad: f64,
    max_torque_nm: f64,
    ticks: u64,
    saturated_ticks: u64,
    position_limit_ticks: u64,
    velocity_limit_ticks: u64,
}

impl ShardRow {
    fn of(sweep: &Sweep, index: usize, r: &RunRecord) -> Self {
        let draws = sweep.draws.len();
        debug_assert_eq!(index, r.point * draws + r.draw);
        let (figures, status, fault_t, fault, error) = match &r.outcome {
            Ok(f) => match f.fault {
                None => (Some(f), "ok", 0.0, String::new(), String::new()),
                Some((t, fault)) => (
                    Some(f),
                    "fault",
                    t,
                    serde_json::to_string(&FaultJson(fault))
                        .unwrap_or_else(|e| unreachable!("a fault serialises: {e}")),
                    String::new(),
                ),
            },
            Err(e) => (None, "failed", 0.0, String::new(), e.clone()),
        };
        let s = figures.map(|f| f.summary).unwrap_or_default();
        Self {
            run: index,
            status: status.to_owned(),
            fault_t,
            fault,
            error,
            window_max_torque_nm: figures.map_or(0.0, |f| f.window_max_torque_nm),
            rmse_pos_m: s.rmse_pos_m,
            std_pos_m: s.std_pos_m,
            rmse_orient_rad: s.rmse_orient_rad,
            std_orient_rad: s.std_orient_rad,
            final_pos_err_m: s.final_pos_err_m,
            final_orient_err_rad: s.final_orient_err_rad,
            max_torque_nm: s.max_torque_nm,
            ticks: s.ticks,
            saturated_ticks: s.saturated_ticks,
            position_limit_ticks: s.position_limit_ticks,
            velocity_limit_ticks: s.velocity_limit_ticks,
        }
    }

    fn record(self, draws: usize) -> Result<RunRecord, String> {
        let summary = TrackingSummary {
            rmse_pos_m: self.rmse_pos_m,
            std_pos_m: self.std_pos_m,
            rmse_orient_rad: self.rmse_orient_rad,
            std_orient_rad: self.std_orient_rad,
            final_pos_err_m: self.final_pos_err_m,
            final_orient_err_rad: self.final_orient_err_rad,
            max_torque_nm: self.max_torque_nm,
            ticks: self.ticks,
            saturated_ticks: self.saturated_ticks,
            position_limit_ticks: self.position_limit_ticks,
            velocity_limit_ticks: self.velocity_limit_ticks,
        };
        let figures = |fault| RunFigures {
            summary,
            window_max_torque_nm: self.window_max_torque_nm,
            fault,
        };
        let outcome = match self.status.as_str() {
            "ok" => Ok(figures(None)),
            "fault" => {
                let FaultJson(fault) = serde_json::from_str(&self.fault)
                    .map_err(|e| format!("fault: expected a fault as JSON: {e}"))?;
                Ok(figures(Some((self.fault_t, fault))))
            }
            "failed" => Err(self.error),
            other => {
                return Err(format!(
                    "status: expected ok, fault or failed, got '{other}'"
                ));
            }
        };
        Ok(RunRecord {
            point: self.run / draws,
            draw: self.run % draws,
            outcome,
        })
    }
}

/// Runs shard `spec` of `sweep` on `threads` threads.
#[must_use]
pub fn run(sweep: &Sweep, spec: ShardSpec, threads: usize, progress: bool) -> Vec<RunRecord> {
    sweep.run_range(spec.range(sweep.runs()), threads, progress)
}

/// The shard file of `records` (shard `spec`'s runs, in index order).
///
/// # Errors
/// The CSV writer's message.
pub fn to_csv(sweep: &Sweep, spec: ShardSpec, records: &[RunRecord]) -> Result<Vec<u8>, String> {
    let head = serde_json::to_string(&identity(sweep, spec)).map_err(|e| e.to_string())?;
    let mut out = format!("{MARK}{head}\n").into_bytes();
    let mut w = csv::Writer::from_writer(&mut out);
    let first = spec.range(sweep.runs()).start;
    for (i, r) in records.iter().enumerate() {
        w.serialize(ShardRow::of(sweep, first + i, r))
            .map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())?;
    Ok(out)
}

/// Every run of `sweep` from its shard files (`(name, bytes)`, any order, any split), in
/// index order: what [`Sweep::run_all`] gives.
///
/// # Errors
/// [`ShardError`] naming the shard and what is wrong.
pub fn merge(sweep: &Sweep, shards: &[(String, Vec<u8>)]) -> Result<Vec<RunRecord>, ShardError> {
    let runs = sweep.runs();
    let draws = sweep.draws.len();
    let mut slots: Vec<Option<RunRecord>> = (0..runs).map(|_| None).collect();
    for (file, bytes) in shards {
        let file = file.clone();
        let text =
            std::str::from_utf8(bytes).map_err(|_| ShardError::NotAShard { file: file.clone() })?;
        let (head, body) = text.split_once('\n').unwrap_or((text, ""));
        let id: Identity = head
            .strip_prefix(MARK)
            .and_then(|h| serde_json::from_str::<serde_json::Value>(h).ok())
            .and_then(|v| Some((v.get("shard")?.as_str()?.parse().ok()?, v)))
            .and_then(|(spec, v): (ShardSpec, _)| {
                let mine = identity(sweep, spec);
                (serde_json::to_value(&mine).ok()? == v).then_some(mine)
            })
            .ok_or_else(|| {
                if head.starts_with(MARK) {
                    ShardError::OtherSweep { file: file.clone() }
                } else {
                    ShardError::NotAShard { file: file.clone() }
                }
            })?;
        let expected = id.runs[0]..id.runs[1];
        let mut reader = csv::Reader::from_reader(body.as_bytes());
        let mut count = 0;
        for (k, row) in reader.deserialize::<ShardRow>().enumerate() {
            let line = k + 3;
            let bad = |reason: String| ShardError::Row {
                file: file.clone(),
                line,
                reason,
            };
            let row = row.map_err(|e| bad(e.to_string()))?;
            if !expected.contains(&row.run) {
                return Err(bad(format!(
                    "run {} is outside this shard's runs {expected:?}",
                    row.run
                )));
            }
            let run = row.run;
            if slots[run].is_some() {
                return Err(ShardError::Duplicate { file, run });
            }
            slots[run] = Some(row.record(draws).map_err(bad)?);
            count += 1;
        }
        if count != expected.len() {
            return Err(ShardError::Row {
                file,
                line: count + 2,
                reason: format!(
                    "{count} runs, expected {} ({expected:?}): the file is cut short",
                    expected.len()
                ),
            });
        }
    }
    if let Some(first) = slots.iter().position(Option::is_none) {
        return Err(ShardError::Missing {
            missing: slots.iter().filter(|s| s.is_none()).count(),
            runs,
            first,
        });
    }
    Ok(slots.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::config::SweepConfig;
    use std::path::Path;

    fn small() -> Sweep {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sweep/small.toml");
        let (config, base) = SweepConfig::load(&file).expect("small sweep loads");
        Sweep::new(config, base)
    }

    /// Records with everything a run can end in: figures, NaN figures (nothing measured),
    /// infinities, every kind of fault, a failed simulation; not run, made up.
    fn made_up(sweep: &Sweep) -> Vec<RunRecord> {
        use controller::fault::Stage;
        let faults = [
            Fault::NonFiniteState {
                joint: 3,
                q: 0.25,
                qd: f64::INFINITY,
            },
            Fault::NonFinite {
                stage: Stage::Solve,
            },
            Fault::JointVelocityLimit {
                joint: 6,
                qd: -4.5,
                limit: 4.0,
            },
            Fault::JointPositionLimit {
                joint: 0,
                q: -3.25,
                lower: -3.05,
                upper: 3.05,
            },
            Fault::StaleState { age_us: 12_345 },
            Fault::ClaimLost { session: u64::MAX },
            Fault::PlantFault { flags: 0xdead },
            Fault::ForeignSession { session: 7 },
            Fault::FutureState { ahead_us: 1 },
            Fault::ImplausibleState {
                joint: 2,
                q: -1e300,
                qd: 0.1 + 0.2,
            },
            Fault::StateSequence {
                previous: 9,
                got: 9,
            },
            Fault::ContactForce {
                force_n: 100.5,
                limit_n: 100.0,
            },
            Fault::ContactSaturated {
                ms: 250,
                force_n: 1e-3,
            },
            Fault::ContactSpeed {
                joint: 6,
                qd: -7.82,
                limit: 7.5,
            },
        ];
        let draws = sweep.draws.len();
        (0..sweep.runs())
            .map(|i| {
                let x = 1.0 / (i as f64 + 3.0);
                let summary = TrackingSummary {
                    rmse_pos_m: if i % 5 == 1 { f64::NAN } else { x * 1e-3 },
                    std_pos_m: x.sqrt(),
                    rmse_orient_rad: if i % 7 == 2 { f64::INFINITY } else { x * x },
                    std_orient_rad: -0.0,
                    final_pos_err_m: x.exp(),
                    final_orient_err_rad: 5e-324,
                    max_torque_nm: 1e308,
                    ticks: i as u64 * 3,
                    saturated_ticks: i as u64,
                    position_limit_ticks: 1,
                    velocity_limit_ticks: u64::MAX,
                };
                let outcome = match i % 4 {
                    3 => Err(format!(
                        "simulation failed at t = {x} s: \"quoted\", commas\nand a newline"
                    )),
                    2 => Ok(RunFigures {
                        summary,
                        window_max_torque_nm: x,
                        fault: Some((x * 10.0, faults[i % faults.len()])),
                    }),
                    _ => Ok(RunFigures {
                        summary,
                        window_max_torque_nm: x * 7.0,
                        fault: None,
                    }),
                };
                RunRecord {
                    point: i / draws,
                    draw: i % draws,
                    outcome,
                }
            })
            .collect()
    }

    fn files(sweep: &Sweep, runs: &[RunRecord]) -> (Vec<u8>, String) {
        let report = report::report(sweep, runs);
        (
            report::to_csv(sweep, runs).unwrap(),
            report::to_json(sweep, &report),
        )
    }

    fn shards(sweep: &Sweep, runs: &[RunRecord], count: usize) -> Vec<(String, Vec<u8>)> {
        (0..count)
            .map(|index| {
                let spec = ShardSpec { index, count };
                let r = spec.range(sweep.runs());
                (spec.file_name(), to_csv(sweep, spec, &runs[r]).unwrap())
            })
            .collect()
    }

    #[test]
    fn the_shards_cover_every_run_once_in_order() {
        for runs in [0, 1, 5, 36, 4000, 40_001] {
            for count in [1, 2, 3, 7, 64] {
                let mut next = 0;
                for index in 0..count {
                    let r = ShardSpec { index, count }.range(runs);
                    assert_eq!(r.start, next, "{runs} runs, shard {index}/{count}");
                    assert!(r.len() <= runs.div_ceil(count));
                    next = r.end;
                }
                assert_eq!(next, runs);
            }
        }
    }

    #[test]
    fn shard_specs_parse_k_of_n_and_refuse_the_rest() {
        assert_eq!("2/5".parse(), Ok(ShardSpec { index: 2, count: 5 }));
        for bad in ["5/5", "0/0", "1", "-1/3", "a/b", "1/2/3", ""] {
            let e = bad.parse::<ShardSpec>().unwrap_err();
            assert!(e.contains("K/N"), "{bad}: {e}");
        }
    }

    #[test]
    fn merged_shards_give_the_same_files_as_the_runs_themselves() {
        let sweep = small();
        let runs = made_up(&sweep);
        let want = files(&sweep, &runs);
        for count in [1, 2, 5, sweep.runs()] {
            let mut parts = shards(&sweep, &runs, count);
            parts.reverse();
            let merged = merge(&sweep, &parts).unwrap();
            assert!(files(&sweep, &merged) == want, "{count} shards");
        }
    }

    #[test]
    fn shards_that_do_not_make_up_the_sweep_are_refused_by_name() {
        let sweep = small();
        let runs = made_up(&sweep);
        let parts = shards(&sweep, &runs, 3);
        let err = |parts: &[(String, Vec<u8>)]| merge(&sweep, parts).unwrap_err().to_string();

        let e = err(&parts[..2]);
        assert!(
            e.contains("12 of the sweep's 36 runs are in no shard (the first: run 24)"),
            "{e}"
        );
        let e = err(&[parts[0].clone(), parts[0].clone()]);
        assert!(
            e.starts_with("shard-0-of-3.csv: run 0 appears twice"),
            "{e}"
        );

        let mut other = small();
        other.config.seed += 1;
        other = Sweep::new(other.config, other.base);
        let e = merge(&other, &parts).unwrap_err().to_string();
        assert!(
            e.starts_with("shard-0-of-3.csv: a shard of another sweep"),
            "{e}"
        );

        let e = err(&[("runs.csv".into(), b"law,kp\n".to_vec())]);
        assert!(e.starts_with("runs.csv: not a sweep shard"), "{e}");

        let (name, bytes) = &parts[1];
        let text = String::from_utf8(bytes.clone()).unwrap();
        let cut: String = text.lines().take(5).map(|l| format!("{l}\n")).collect();
        let e = err(&[(name.clone(), cut.into_bytes())]);
        assert!(
            e.contains("3 runs, expected 12 (12..24): the file is cut short"),
            "{e}"
        );

        let bad = text.replacen(",ok,", ",maybe,", 1);
        let e = err(&[(name.clone(), bad.into_bytes())]);
        assert!(
            e.contains("status: expected ok, fault or failed, got 'maybe'"),
            "{e}"
        );
    }
}
