//! The runs of a sweep: every (law, K_p, K_v) point of the grid under every draw, on
//! `threads` threads that take run indices from one atomic counter and write each result
//! into its own slot. A run's result depends on its index alone, so the results are the
//! same for any thread count.

use crate::closed_loop::{self, RunError, RunFigures};
use crate::sweep::config::SweepConfig;
use crate::sweep::draws;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use scenario::MismatchConfig;
use scenario::Scenario;
use scenario::{Gain, LawKind};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One gain point of one law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// The law.
    pub law: LawKind,
    /// Index of K_p on its axis.
    pub kp_index: usize,
    /// Index of K_v on its axis.
    pub kv_index: usize,
    /// K_p [1/s²], every axis.
    pub kp: f64,
    /// K_v [1/s], every axis.
    pub kv: f64,
}

/// One finished run.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// Index of its point in [`Sweep::points`].
    pub point: usize,
    /// Index of its draw in [`Sweep::draws`].
    pub draw: usize,
    /// Its figures, or why the simulation failed.
    pub outcome: Result<RunFigures, String>,
}

/// A sweep ready to run: its settings, the scenario, the points and the draws.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The settings.
    pub config: SweepConfig,
    /// The scenario with the sweep's integrator, rate and duration.
    pub base: Scenario,
    /// Every law's grid, law by law, K_p-major.
    pub points: Vec<Point>,
    /// The mismatch of each draw.
    pub draws: Vec<MismatchConfig>,
}

impl Sweep {
    /// The points and draws of `config` on `base`.
    #[must_use]
    pub fn new(config: SweepConfig, mut base: Scenario) -> Self {
        base.plant.integrator = config.plant.integrator;
        base.plant.physics_rate_hz = config.plant.physics_rate_hz;
        base.run.duration = Some(config.duration);
        let (kps, kvs) = (config.grid.kp.values(), config.grid.kv.values());
        let mut points = Vec::with_capacity(config.laws.len() * kps.len() * kvs.len());
        for &law in &config.laws {
            for (kp_index, &kp) in kps.iter().enumerate() {
                for (kv_index, &kv) in kvs.iter().enumerate() {
                    points.push(Point {
                        law,
                        kp_index,
                        kv_index,
                        kp,
                        kv,
                    });
                }
            }
        }
        let draws = (0..config.draws)
            .map(|i| draws::draw(&config.mismatch, config.seed, i))
            .collect();
        Self {
            config,
            base,
            points,
            draws,
        }
    }

    /// Runs in total.
    #[must_use]
    pub fn runs(&self) -> usize {
        self.points.len() * self.draws.len()
    }

    /// Run `index`: point `index / draws`, draw `index % draws`.
    #[must_use]
    pub fn run_one(&self, index: usize) -> RunRecord {
        let (point, draw) = (index / self.draws.len(), index % self.draws.len());
        let p = self.points[point];
        let mut s = self.base.clone();
        s.control.law = p.law;
        s.control.kp = Gain::Uniform(p.kp);
        s.control.kv = Gain::Uniform(p.kv);
        s.plant.mismatch = self.draws[draw].clone();
        let window = (self.config.window_from, self.config.duration);
        let outcome = s
            .check()
            .map_err(RunError::from)
            .and_then(|()| closed_loop::run_figures(&s, window))
            .map_err(|e| e.to_string());
        RunRecord {
            point,
            draw,
            outcome,
        }
    }

    /// Every run on `threads` threads (at least one), in index order; a progress bar with
    /// its ETA on stderr when `progress` (and stderr is a terminal).
    #[must_use]
    pub fn run_all(&self, threads: usize, progress: bool) -> Vec<RunRecord> {
        self.run_range(0..self.runs(), threads, progress)
    }

    /// The runs of `range` (a shard of the sweep, [`crate::sweep::shard`]) likewise, in
    /// index order.
    #[must_use]
    pub fn run_range(
        &self,
        range: std::ops::Range<usize>,
        threads: usize,
        progress: bool,
    ) -> Vec<RunRecord> {
        let (first, n) = (range.start, range.len());
        let bar = if progress {
            ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr())
        } else {
            ProgressBar::hidden()
        };
        if let Ok(style) = ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs, {per_sec}, ETA {eta_precise}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        let slots: Vec<OnceLock<RunRecord>> = (0..n).map(|_| OnceLock::new()).collect();
        let next = AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..threads.clamp(1, n.max(1)) {
                scope.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        let _ = slots[i].set(self.run_one(first + i));
                        bar.inc(1);
                    }
                });
            }
        });
        bar.finish_and_clear();
        slots
            .into_iter()
            .map(|s| {
                s.into_inner()
                    .expect("every index is claimed by one thread")
            })
            .collect()
    }
}
