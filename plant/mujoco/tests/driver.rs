//! The MuJoCo driver on its own (no processes): it keeps the driver contract the
//! protocol side relies on. A period advances the plant time by exactly that much; the
//! safe hold keeps the arm at the pose where it was entered; a step MuJoCo cannot take
//! (it resets its state on a huge acceleration) is an error that leaves the state and
//! the time as they were; a non-finite torque is refused; the loop's calls make no
//! allocation (Rust's, counted here; MuJoCo's own `mj_step` works in its preallocated
//! arena).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

#[cfg(not(feature = "mujoco"))]
#[test]
fn skipped_without_the_mujoco_feature() {
    assert!(
        !test_support::on_ci(),
        "the MuJoCo tests must run on CI: cargo test --all-features"
    );
    eprintln!("skipped: MuJoCo driver tests need --features mujoco (tools/setup installs MuJoCo)");
}

#[cfg(feature = "mujoco")]
#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use mujoco_plant::driver::MujocoDriver;
    use mujoco_plant::robot::Robot;
    use nalgebra::SVector;
    use plant::driver::{Driver, DriverFault, SafeMode};
    use plant::sim::integrator::SimError;
    use scenario::Scenario;
    use scenario::mujoco::MujocoConfig;
    use test_support::paper;

    fn driver() -> MujocoDriver<7> {
        driver_of(&paper())
    }

    fn driver_of(file: &std::path::Path) -> MujocoDriver<7> {
        let s = Scenario::load(file).unwrap();
        let config = MujocoConfig::resolve(&s).unwrap();
        let robot = Robot::build(&s, &config).unwrap();
        MujocoDriver::new(robot, &s, s.chain().unwrap(), 1.0, 1.0)
    }

    #[test]
    fn the_safe_hold_keeps_the_pose_and_time_advances_by_whole_periods() {
        let mut d = driver();
        let q0 = d.read().actual.q;
        d.enter_safe_mode(SafeMode::Hold).unwrap();
        for _ in 0..400 {
            d.step(0.005).unwrap();
        }
        let r = d.read();
        assert_eq!(r.time_ns, 2_000_000_000);
        let moved = (r.actual.q - q0).amax();
        assert!(moved < 0.02, "held within {moved} rad over 2 s");
        assert!(d.applied_torque().unwrap().iter().all(|t| t.is_finite()));
        // Without the hold (zero torque) the arm falls: the hold did the work.
        let mut free = driver();
        free.leave_safe_mode().unwrap();
        free.write(&SVector::zeros()).unwrap();
        for _ in 0..100 {
            free.step(0.005).unwrap();
        }
        assert!((free.read().actual.q - q0).amax() > 0.1);
    }

    #[test]
    fn a_step_mujoco_cannot_take_leaves_the_state_and_the_time() {
        let mut d = driver();
        d.leave_safe_mode().unwrap();
        d.write(&SVector::zeros()).unwrap();
        d.step(0.005).unwrap();
        let before = d.read();
        let mut tau = SVector::<f64, 7>::zeros();
        tau[6] = 1e15; // finite, but an acceleration MuJoCo refuses (and resets on)
        d.write(&tau).unwrap();
        let err = d.step(0.005).unwrap_err();
        assert_eq!(err, DriverFault::Simulation(SimError::Diverged));
        let after = d.read();
        assert_eq!(after.actual, before.actual, "state put back");
        assert_eq!(after.time_ns, before.time_ns, "time not advanced");
        tau[6] = f64::NAN;
        d.write(&tau).unwrap();
        assert_eq!(
            d.step(0.005).unwrap_err(),
            DriverFault::Simulation(SimError::NonFiniteTorque { joint: 6 })
        );
        // It goes on from there once the torque is sane again.
        d.write(&SVector::zeros()).unwrap();
        d.step(0.005).unwrap();
        assert_eq!(d.read().time_ns, before.time_ns + 5_000_000);
    }

    /// Every call of the plant loop, in torque mode and in the safe modes, with stops and
    /// contact on (the arm running into the block of `paper_mujoco.toml`).
    #[test]
    fn the_loop_calls_do_not_allocate() {
        let mut d = driver_of(&test_support::repo("configs/scenarios/paper_mujoco.toml"));
        let mut tau = SVector::<f64, 7>::zeros();
        tau[0] = -20.0;
        let ((), n) = test_support::alloc::count(|| {
            d.leave_safe_mode().unwrap();
            for k in 0..600 {
                let r = d.read();
                if k == 400 {
                    d.enter_safe_mode(SafeMode::Damp).unwrap();
                }
                if k < 400 {
                    d.write(&tau).unwrap();
                }
                d.step(0.005).unwrap();
                std::hint::black_box((r, d.applied_torque()));
            }
        });
        assert_eq!(n, 0, "allocations in 600 ticks");
        assert!(
            d.events().contact.steps_in_contact > 0
                || d.events().stops.iter().any(|h| h.entries > 0),
            "{:?}",
            d.events()
        );
    }
}
