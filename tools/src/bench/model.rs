//! `model`: ns per call of the robot model on the scenario's chain (FK, J, J̇·q̇, H, C·q̇ + G,
//! RNEA, ABA and one controller tick's model terms), in this process, no IPC.
//!
//! Each quantity is evaluated from the joint state (nothing cached between calls) at fixed-seed
//! random states, cycled. A sample times a batch of calls; the median and 90th percentile of
//! the samples' per-call averages are reported. Nothing is allocated per call. Pinocchio's side
//! of the same measurement is `tools/reference/pinocchio/run.sh`, which draws the same states.

use super::*;
use ::model::chain::Chain;
use ::scenario::Scenario;
use nalgebra::SVector;
use plant::sim::aba::ArticulatedBodies;
use std::f64::consts::PI;
use std::hint::black_box;

/// `rac-bench model` settings.
#[derive(Clone, Debug, Serialize)]
pub struct ModelConfig {
    /// Scenario file (its chain is measured).
    pub scenario: PathBuf,
    /// Joint states drawn and cycled through by every quantity.
    pub states: u32,
    /// Calls per sample.
    pub batch: u32,
    /// Samples per quantity.
    pub samples: u32,
    /// Seed of the xorshift64 generator of the states (not 0).
    pub seed: u64,
    /// CPU the measuring thread is pinned to, if any.
    pub core: Option<usize>,
}

/// Time per call of one quantity [ns].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Timing {
    /// Fastest sample's per-call average [ns]: the least disturbed by other work.
    pub min_ns: f64,
    /// Median of the samples' per-call averages [ns].
    pub median_ns: f64,
    /// 90th percentile of the samples' per-call averages [ns].
    pub p90_ns: f64,
}

/// One measured quantity.
#[derive(Clone, Debug, Serialize)]
pub struct Quantity {
    /// Short name (`fk`, `jacobian`, …), the key pinocchio's side uses too.
    pub name: &'static str,
    /// What one call computes, from which inputs.
    pub computes: &'static str,
    /// Its time per call [ns].
    #[serde(flatten)]
    pub timing: Timing,
}

/// Values at the first state, so that another implementation can confirm it evaluated the
/// same model at the same state.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    /// τ = RNEA(q, q̇, q̈) [N·m or N].
    pub rnea_tau0: Vec<f64>,
    /// J̇·q̇ of the tip, screw form in the base frame, [angular rad/s²; linear m/s²].
    pub jdot_qd0: [f64; 6],
}

/// `rac-bench model`'s report.
#[derive(Clone, Debug, Serialize)]
pub struct ModelReport {
    /// What it ran on.
    pub machine: Machine,
    /// The settings.
    pub config: ModelConfig,
    /// Base link → tip link of the chain.
    pub chain: String,
    /// Joints of the chain.
    pub dof: usize,
    /// Values at the first state.
    pub check: Check,
    /// Every quantity, in the order measured.
    pub quantities: Vec<Quantity>,
}

impl ModelReport {
    /// The human-readable table.
    #[must_use]
    pub fn human(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "rac-bench model: ns per call of the model, {} ({} joints)\n{}\n",
            self.chain,
            self.dof,
            self.machine.header()
        );
        let _ = writeln!(
            s,
            "settings: {} states (seed {}), {} samples of {} calls per quantity, {}\n",
            c.states,
            c.seed,
            c.samples,
            c.batch,
            c.core
                .map_or_else(|| "not pinned".to_owned(), |k| format!("pinned to CPU {k}"))
        );
        let _ = writeln!(
            s,
            "{:<18}{:>10}{:>10}{:>10}  computes",
            "quantity", "min ns", "p50 ns", "p90 ns"
        );
        for q in &self.quantities {
            let _ = writeln!(
                s,
                "{:<18}{:>10.1}{:>10.1}{:>10.1}  {}",
                q.name, q.timing.min_ns, q.timing.median_ns, q.timing.p90_ns, q.computes
            );
        }
        s
    }
}

/// Times the model of `config.scenario`'s chain.
///
/// # Errors
/// [`BenchError::Setup`] if the scenario does not load, its chain has an unsupported joint
/// count, or the thread cannot be pinned to `config.core`.
pub fn model_timing(machine: Machine, config: ModelConfig) -> Result<ModelReport, BenchError> {
    let scenario =
        Scenario::load(&config.scenario).map_err(|e| BenchError::Setup(e.to_string()))?;
    let dof = scenario.chain.dof();
    let (check, quantities) = ::model::with_dof!(
        dof,
        measure(&scenario, &config),
        otherwise Err(BenchError::Setup(format!(
            "{}: the chain has {dof} joints; rac-bench model measures 1 to {}",
            config.scenario.display(),
            protocol::MAX_JOINTS
        )))
    )?;
    Ok(ModelReport {
        machine,
        chain: format!("{} → {}", scenario.robot.base, scenario.robot.tip),
        config,
        dof,
        check,
        quantities,
    })
}

/// One joint state: positions, velocities, accelerations and τ = RNEA(q, q̇, q̈) (the input
/// of ABA).
struct State<const N: usize> {
    q: SVector<f64, N>,
    qd: SVector<f64, N>,
    qdd: SVector<f64, N>,
    tau: SVector<f64, N>,
}

/// xorshift64 (Marsaglia): uniform in [0, 1). `bench.cpp` draws its states with the same one.
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` states: q uniform within the joint limits clipped to [−π, π], q̇ in [−1, 1], q̈ in
/// [−2, 2], drawn in that order, state by state.
fn states<const N: usize>(chain: &Chain<N>, n: u32, seed: u64) -> Vec<State<N>> {
    let mut rng = XorShift(seed);
    let limits = chain.limits();
    (0..n)
        .map(|_| {
            let q = SVector::from_fn(|i, _| {
                let (lo, hi) = (limits[i].lower.max(-PI), limits[i].upper.min(PI));
                lo + (hi - lo) * rng.next()
            });
            let qd = SVector::from_fn(|_, _| 2.0 * rng.next() - 1.0);
            let qdd = SVector::from_fn(|_, _| 2.0 * (2.0 * rng.next() - 1.0));
            let tau = chain
                .dynamics(&chain.kinematics(&q))
                .inverse_dynamics(&qd, &qdd);
            State { q, qd, qdd, tau }
        })
        .collect()
}

/// Per-call time of `f` over `states`, cycled: one warm-up pass, then `samples` samples of
/// `batch` calls each.
fn time<S, R>(
    states: &[S],
    batch: u32,
    samples: &mut Vec<f64>,
    n_samples: u32,
    mut f: impl FnMut(&S) -> R,
) -> Timing {
    for s in states {
        black_box(f(black_box(s)));
    }
    samples.clear();
    let mut k = 0;
    for _ in 0..n_samples {
        let t0 = Instant::now();
        for _ in 0..batch {
            black_box(f(black_box(&states[k])));
            k = if k + 1 == states.len() { 0 } else { k + 1 };
        }
        samples.push(t0.elapsed().as_nanos() as f64 / f64::from(batch));
    }
    samples.sort_by(f64::total_cmp);
    let n = samples.len();
    Timing {
        min_ns: samples[0],
        median_ns: samples[n / 2],
        p90_ns: samples[(n * 9 / 10).min(n - 1)],
    }
}

fn measure<const N: usize>(
    scenario: &Scenario,
    c: &ModelConfig,
) -> Result<(Check, Vec<Quantity>), BenchError> {
    let setup = |e: ::scenario::ConfigError| BenchError::Setup(e.to_string());
    let chain = scenario.chain::<N>().map_err(setup)?;
    let aba = ArticulatedBodies::new(&chain);
    let states = states(&chain, c.states.max(1), c.seed);
    let kin0 = chain.kinematics(&states[0].q);
    let check = Check {
        rnea_tau0: states[0].tau.iter().copied().collect(),
        jdot_qd0: kin0.jdot_qd(&states[0].qd).to_vector().into(),
    };

    let (_guard, shortfalls) = rt::thread::apply(&RtOptions {
        core: c.core,
        priority: None,
        lock_memory: false,
        cpu_latency_zero: false,
    });
    if let Some(s) = shortfalls.first() {
        return Err(BenchError::Setup(format!("--core: {}", s.reason)));
    }
    let (batch, n) = (c.batch.max(1), c.samples.max(1));
    let mut samples = Vec::with_capacity(n as usize);
    let q = |name, computes, timing| Quantity {
        name,
        computes,
        timing,
    };
    Ok((
        check,
        vec![
            q(
                "fk",
                "tip pose (unit dual quaternion) from q: Chain::forward_kinematics",
                time(&states, batch, &mut samples, n, |s| {
                    chain.forward_kinematics(&s.q)
                }),
            ),
            q(
                "jacobian",
                "screws and body poses from q, then the 6×N screw Jacobian in B",
                time(&states, batch, &mut samples, n, |s| {
                    chain.kinematics(&s.q).jacobian()
                }),
            ),
            q(
                "jdot_qd",
                "screws and body poses from q, then J̇·q̇ (screw form, in B)",
                time(&states, batch, &mut samples, n, |s| {
                    chain.kinematics(&s.q).jdot_qd(&s.qd)
                }),
            ),
            q(
                "mass_matrix",
                "kinematics + body inertias from q, then H by CRBA (full symmetric matrix)",
                time(&states, batch, &mut samples, n, |s| {
                    let kin = chain.kinematics(&s.q);
                    chain.dynamics(&kin).mass_matrix()
                }),
            ),
            q(
                "coriolis_gravity",
                "kinematics + inertias from q, then C·q̇ and G apart in one RNEA pass (q̈ = 0)",
                time(&states, batch, &mut samples, n, |s| {
                    let kin = chain.kinematics(&s.q);
                    chain.dynamics(&kin).bias_forces(&s.qd)
                }),
            ),
            q(
                "rnea",
                "kinematics + inertias from q, then τ(q, q̇, q̈) by RNEA",
                time(&states, batch, &mut samples, n, |s| {
                    let kin = chain.kinematics(&s.q);
                    chain.dynamics(&kin).inverse_dynamics(&s.qd, &s.qdd)
                }),
            ),
            q(
                "aba",
                "q̈ from (q, q̇, τ) by the articulated-body algorithm (plant's ABA)",
                time(&states, batch, &mut samples, n, |s| {
                    aba.forward_dynamics(&s.q, &s.qd, &s.tau)
                }),
            ),
            q(
                "per_tick",
                "one tick's model terms, Chain::terms: pose, J, J·q̇, J̇·q̇, H, C·q̇, G",
                time(&states, batch, &mut samples, n, |s| {
                    chain.terms(&s.q, &s.qd)
                }),
            ),
        ],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_lie_within_the_limits_and_repeat_with_the_seed() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let s = Scenario::load(&root.join("configs/scenarios/paper.toml")).unwrap();
        let chain = s.chain::<7>().unwrap();
        let (a, b) = (states(&chain, 16, 1), states(&chain, 16, 1));
        for (x, y) in a.iter().zip(&b) {
            assert_eq!((x.q, x.qd, x.qdd, x.tau), (y.q, y.qd, y.qdd, y.tau));
            for (q, l) in x.q.iter().zip(chain.limits()) {
                assert!((l.lower..=l.upper).contains(q));
            }
            assert!(x.qd.amax() <= 1.0 && x.qdd.amax() <= 2.0);
        }
    }
}
