//! Physics cost per 200 Hz control tick (one `Driver::step` of 5 ms under a held torque,
//! G(q₀)) on the paper's Baxter arm: the project's simulator (ABA, RK4 at 1 kHz) beside
//! the MuJoCo plant with RK4, Euler and implicitfast at 1 ms, and with stops and contact
//! on (`configs/scenarios/paper_mujoco.toml`).
//!
//! `cargo bench -p mujoco-plant --features mujoco --bench physics`
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use criterion::{Criterion, criterion_group, criterion_main};
use mujoco_plant::driver::MujocoDriver;
use mujoco_plant::robot::Robot;
use nalgebra::SVector;
use plant::driver::Driver;
use plant::sim::SimDriver;
use scenario::Scenario;
use scenario::mujoco::{Integrator, MujocoConfig};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

const N: usize = 7;
const PERIOD: f64 = 0.005;

fn scenario(name: &str) -> Scenario {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/scenarios")
        .join(name);
    Scenario::load(&file).unwrap()
}

/// G(q₀) on the scenario's chain: the arm stays near q₀.
fn hold_torque(s: &Scenario) -> SVector<f64, N> {
    let chain = s.chain::<N>().unwrap();
    let q0 = s.initial_state::<N>().q;
    chain.dynamics(&chain.kinematics(&q0)).gravity_torques()
}

/// Ticks of one run from q₀ before a fresh driver (1 s: the arm, held by G(q₀) alone,
/// stays in the workspace; Euler diverges within a minute of free motion).
const RUN_TICKS: u64 = 200;

/// Torque mode under τ, fresh drivers from `make` every [`RUN_TICKS`] (set-up untimed).
fn tick<D: Driver<N>>(c: &mut Criterion, name: &str, make: impl Fn() -> D, tau: SVector<f64, N>) {
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut left = iters;
            while left > 0 {
                let mut driver = make();
                driver.leave_safe_mode().unwrap();
                driver.write(&tau).unwrap();
                let n = left.min(RUN_TICKS);
                let start = Instant::now();
                for _ in 0..n {
                    driver.step(black_box(PERIOD)).unwrap();
                    black_box(driver.read());
                }
                total += start.elapsed();
                left -= n;
            }
            total
        });
    });
}

fn mujoco<'a>(s: &'a Scenario, config: &MujocoConfig) -> impl Fn() -> MujocoDriver<N> + 'a {
    let robot = Robot::build(s, config).unwrap();
    let chain = s.chain::<N>().unwrap();
    move || MujocoDriver::new(robot.clone(), s, chain.clone(), 1.0, 1.0)
}

fn physics_per_tick(c: &mut Criterion) {
    let s = scenario("paper.toml");
    let tau = hold_torque(&s);
    let sim = || SimDriver::<N>::from_scenario(&s, 1.0, 1.0).unwrap();
    tick(c, "tick_5ms/simulator_rk4_1ms", sim, tau);
    for integrator in [Integrator::Rk4, Integrator::Euler, Integrator::Implicitfast] {
        let mut config = MujocoConfig::resolve(&s).unwrap();
        config.integrator = integrator;
        let name = format!("tick_5ms/mujoco_{integrator:?}_1ms").to_lowercase();
        tick(c, &name, mujoco(&s, &config), tau);
    }
    let s = scenario("paper_mujoco.toml");
    let config = MujocoConfig::resolve(&s).unwrap();
    tick(
        c,
        "tick_5ms/mujoco_rk4_1ms_stops_contact",
        mujoco(&s, &config),
        tau,
    );
}

criterion_group!(benches, physics_per_tick);
criterion_main!(benches);
